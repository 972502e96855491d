"""swarm_observer: watch and record a live drone swarm mission from Python (subscribe only)."""

__version__ = "0.1.0"
