"""Reusable robot-side building blocks.

Reliable links, echo waves, ring tokens, silence watches, group-size trees and the reliable
announce: pieces that several stages share, each usable on its own.
"""
