"""swarm-des: discrete-event simulation of self-organising robot swarms."""

__version__ = "0.1.0"
