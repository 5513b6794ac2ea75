"""Centralised lock-step engines of the same rules.

Test oracles and baselines: they read the whole network at once, so no robot ever runs them.
"""
