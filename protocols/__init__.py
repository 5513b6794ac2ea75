"""Formation protocols of swarm-des: event-driven robot behaviours on the kernel's API."""
