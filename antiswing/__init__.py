"""antiswing: automation of laboratory tower and gantry cranes (Omar & Nayfeh 2005)."""

__version__ = "0.1.0"
