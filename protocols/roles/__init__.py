"""One-to-one role assignment on a fixed network, and in loop order around a ring."""
