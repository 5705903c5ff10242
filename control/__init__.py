"""control: the paper's control theory (laws, trajectories, damping and fuzzy design, the
maneuvers); offline code, it imports nothing of the service."""
