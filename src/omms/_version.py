"""The version of omms (the ground floor: anything may import it, it imports nothing)."""

__version__ = "0.1.0"
