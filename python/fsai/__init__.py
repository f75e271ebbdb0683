"""fsai: an autonomous racing stack and simulator for the Formula Student AI ADS-DV car."""

__version__ = "0.1.0"
