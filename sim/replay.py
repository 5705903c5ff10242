"""Open-loop replay of recorded commands through the full nonlinear plant (`simulate --inputs`)."""

from __future__ import annotations

import numpy as np

from antiswing.errors import RecordingError
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.plant import CONTROL_DT, simulate


def zero_order_hold(t_samples: np.ndarray, values: np.ndarray, t_grid: np.ndarray) -> np.ndarray:
    """Value held from each sample until the next one, read at the grid times."""
    index = np.searchsorted(t_samples, t_grid + 1e-9, side="right") - 1
    return values[np.clip(index, 0, len(values) - 1)]


def hoist_accelerations(L: np.ndarray, dt: float) -> tuple[float, float, np.ndarray]:
    """Initial length, initial rate and per-step accelerations for a length profile on the grid.

    The rate follows the profile's central differences and the acceleration is held between
    them, so the integrated length is the trapezoidal integral of the profile's slope: smooth,
    and without the oscillation of forcing every sample exactly."""
    if len(L) < 2:
        return float(L[0]), 0.0, np.zeros(0)
    rate = np.gradient(L, dt)
    return float(L[0]), float(rate[0]), np.diff(rate) / dt


def replay(model: CraneModel, t: np.ndarray, u_x: np.ndarray, u_gamma: np.ndarray,
           x0: float = 0.0, gamma0: float = 0.0, cable_length: np.ndarray | None = None,
           dt: float = CONTROL_DT) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Simulate commands sampled at times t (held until the next sample) on a dt grid from t[0]
    to t[-1], starting at rest at x0, gamma0; returns (grid times (N,), the commands held on the
    grid (N, 2), states (N, N_STATE)); the last row repeats the last command."""
    if len(t) < 2:
        raise RecordingError("inputs need at least two rows")
    steps = int(np.floor((t[-1] - t[0]) / dt + 1e-9))
    grid = t[0] + dt * np.arange(steps + 1)
    u_grid_x = zero_order_hold(t, u_x, grid[:-1])
    u_grid_g = zero_order_hold(t, u_gamma, grid[:-1])
    state0 = model.initial_state(x=x0, gamma=gamma0)
    L_ddot = np.zeros(steps)
    if cable_length is not None:
        if np.any(~np.isfinite(cable_length)) or np.any(cable_length <= 0):
            raise RecordingError("column L must hold positive cable lengths")
        profile = np.interp(grid, t, cable_length)
        nominal_offset = state0[ix.L] - model.config.crane.cable_length_m  # cable_length effect
        state0[ix.L], state0[ix.LD], L_ddot = hoist_accelerations(profile, dt)
        state0[ix.L] += nominal_offset
    inputs = np.stack([u_grid_x, u_grid_g, L_ddot], axis=-1)
    commands = np.vstack([inputs[:, :2], inputs[-1:, :2]])
    return grid, commands, simulate(model.params(), state0, inputs, dt=dt)
