"""sim/effects."""
