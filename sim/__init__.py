"""sim: the simulated crane's physics (nonlinear equations, effects, integrator, sensors, plant)."""
