"""Collective decision making: probabilistic consensus on a fixed network or a loop."""
