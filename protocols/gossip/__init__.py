"""Max-id gossip: echo election with termination detection, and moving gossip."""
