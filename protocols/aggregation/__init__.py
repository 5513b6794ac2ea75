"""Aggregation: dormant robots wake and gather into one network, line or loop."""
