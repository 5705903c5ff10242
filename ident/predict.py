"""Model prediction of measured channels: windows restarted from the measured state, free run.

A trolley and a jib are double integrators: a free simulation of a closed-loop recording
drifts away for reasons that say nothing about the physics (an unmodelled micro-volt integrates
to centimetres). The workbench therefore predicts over a horizon: the record is cut into
windows of `horizon_s`, each simulated from the measured state at its start with the measured
inputs. The default horizon is 1 s, about half the swing period of the lab crane (T = 1.9 s at
L = 0.9 m): long enough for a force error to show in the position (½·a·t² = 5 mm for a 0.01 m/s²
error) and in the swing it excites, short enough that the restart velocity's error (≈1 mm/s
from smoothed differentiation) stays below that. A noisy sensor's channel (a camera's swing
angle) restarts from an estimate instead (estimate.py: its restart position and rate fitted to
the window's first half, with the measured start as prior).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numba import njit, prange
from scipy.signal import lfilter

from antiswing.errors import IdentificationError
from antiswing.ident.estimate import restart_estimate, stretches
from antiswing.ident.sensor_terms import true_readings
from antiswing.ident.series import CHANNELS, Series
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.effects import Effect
from antiswing.sim.integrator import run
from antiswing.sim.plant import SUBSTEPS

DEFAULT_HORIZON_S = 1.0
MIN_CABLE_M = 0.05
PREROLL = 30  # samples simulated before a restart to settle the unmeasured gear play
# Below this smoothed speed a drive is restarted "stuck" and Karnopp's test decides whether it
# breaks away: ten times the rate noise that 11-sample smoothing leaves on encoder counts.
STANDSTILL = 2.0e-3


@dataclasses.dataclass(frozen=True)
class Windows:
    """Where the horizon windows of a series start and how long they run (samples)."""

    starts: np.ndarray
    length: int

    def samples(self) -> np.ndarray:
        """(W, H) indices of the predicted samples (each window's restart sample excluded)."""
        return self.starts[:, None] + 1 + np.arange(self.length)[None, :]


def windows(series: Series, horizon_s: float = DEFAULT_HORIZON_S) -> Windows:
    """Back-to-back windows of horizon_s covering the series, none spanning a gap: each
    stretch between gaps is tiled from its own first sample (tiling the whole series from
    sample 0 would lose up to a window after every gap, and every window of stretches
    shorter than two horizons, such as a logger's separate traverses)."""
    length = int(round(horizon_s / series.dt))
    if length < 1:
        raise IdentificationError(f"horizon_s = {horizon_s} is shorter than one sample")
    starts = np.concatenate([np.arange(first, end - length, length)
                             for first, end in stretches(series.gap_after)]).astype(int)
    if not starts.size:
        raise IdentificationError(f"no stretch of {horizon_s} s without a gap in the recording")
    return Windows(starts, length)


def applied_voltage(series: Series, p: np.ndarray) -> np.ndarray:
    """(N, 2) voltage acting on each drive by the model's input path: delayed, clipped, lagged."""
    out = np.empty_like(series.u)
    for axis, (delay, sat, lag) in enumerate(((ix.DELAY_X, ix.SAT_X, ix.LAG_X),
                                              (ix.DELAY_G, ix.SAT_G, ix.LAG_G))):
        shift = min(int(round(p[delay] / series.dt)), len(series.u))
        u = np.concatenate([np.zeros(shift), series.u[:len(series.u) - shift, axis]])
        u = np.clip(u, -p[sat], p[sat])
        if p[lag] > 0.0:
            a = np.exp(-series.dt / p[lag])
            # zero-order hold through 1/(τs+1): v[k] = a v[k-1] + (1-a) u[k-1]
            u = lfilter([0.0, 1.0 - a], [1.0, -a], u)
        out[:, axis] = u
    return out


def restart_states(series: Series, model: CraneModel, p: np.ndarray,
                   at: np.ndarray) -> np.ndarray:
    """Kernel states at samples `at` from the measurements, seen through the model's own
    measurement path (offsets removed, sensor terms inverted) and input path (lag state)."""
    states = np.zeros((len(at), ix.N_STATE))
    states[:, ix.X:ix.X + 4], states[:, ix.XD:ix.XD + 4] = true_readings(model, series.y[at],
                                                                          series.yd[at])
    states[:, ix.L] = series.L[at]
    states[:, ix.LD] = series.L_dot[at]
    states[:, ix.TIME] = series.t[at]
    applied = applied_voltage(series, p)
    states[:, ix.VX_APPLIED] = applied[at, 0]
    states[:, ix.VG_APPLIED] = applied[at, 1]
    for axis in (0, 1):
        v = states[:, ix.XD + axis]
        states[:, ix.MODE_X + axis] = np.where(np.abs(v) > STANDSTILL, np.sign(v), 0.0)
    # the gear's play is not measured: restart against the flank the drive pushes on (the
    # windowed prediction then settles it over a pre-roll, _gear_after_preroll)
    states[:, ix.GEAR_G] = p[ix.BACKLASH_G] * np.sign(applied[at, 1])
    for spec in model.effects:
        if type(spec.effect).adjust_state is not Effect.adjust_state:
            for row in states:
                spec.effect.adjust_state(row, spec.axis, spec.values)
    return states


def kernel_inputs(series: Series) -> np.ndarray:
    """(N, 3) kernel input rows: commands and the cable's acceleration."""
    return np.ascontiguousarray(np.column_stack([series.u, series.L_ddot]))


@njit(cache=True, parallel=True)
def _run_windows(P, S0, starts, length, inputs, dt, n_sub, out):
    """out[b, w, j] = positions j+1 steps after window w's restart, for parameter set b."""
    n_sets, n_win = S0.shape[0], S0.shape[1]
    for job in prange(n_sets * n_win):
        b, w = job // n_win, job % n_win
        state = S0[b, w].copy()
        buffer = np.empty((length, ix.N_STATE))
        run(state, P[b], inputs, starts[w], starts[w] + length, dt, n_sub, buffer)
        for j in range(length):
            for c in range(4):
                out[b, w, j, c] = buffer[j, c]


@njit(cache=True, parallel=True)
def _final_states(P, S0, starts, stops, inputs, dt, n_sub, out):
    """out[b, w] = state after running parameter set b from S0[b, w] over steps starts[w] to
    stops[w] (at most PREROLL of them)."""
    n_sets, n_win = S0.shape[0], S0.shape[1]
    for job in prange(n_sets * n_win):
        b, w = job // n_win, job % n_win
        state = S0[b, w].copy()
        buffer = np.empty((PREROLL, ix.N_STATE))
        run(state, P[b], inputs, starts[w], stops[w], dt, n_sub, buffer)
        out[b, w] = state


def _gear_after_preroll(series: Series, models: list[CraneModel], P: np.ndarray,
                        starts: np.ndarray) -> np.ndarray:
    """(B, W, 2) gear state at each restart: the play is not measured, so it is simulated over
    the PREROLL samples before the restart, from the flank the drive pushed on then. (It halves
    the backlash model's held-out error against restarting on the flank the drive pushes on.)"""
    pre = np.maximum(starts - PREROLL, 0)
    S_pre = np.stack([restart_states(series, m, p, pre) for m, p in zip(models, P)])
    final = np.empty_like(S_pre)
    _final_states(P, S_pre, pre.astype(np.int64), starts.astype(np.int64),
                  kernel_inputs(series), series.dt, SUBSTEPS, final)
    return final[:, :, ix.GEAR_G:ix.GEAR_GD + 1]


def predict_windows(series: Series, models: list[CraneModel], wins: Windows,
                    strict: bool = True) -> np.ndarray:
    """(B, W, H, 4) predicted measurements of every window for every model (one batch).
    A model that diverges is an error when `strict`, else its predictions are left non-finite
    for the caller to penalise (a fit's trial step may wander into an unstable corner)."""
    P = np.stack([m.params() for m in models])
    S0 = np.stack([restart_states(series, m, p, wins.starts) for m, p in zip(models, P)])
    if (P[:, ix.BACKLASH_G] > 0.0).any():
        S0[:, :, ix.GEAR_G:ix.GEAR_GD + 1] = _gear_after_preroll(series, models, P,
                                                                  wins.starts)
    # a trial cable length at or below zero is no pendulum (its mass matrix is singular)
    unphysical = S0[:, :, ix.L].min(axis=1) < MIN_CABLE_M
    S0[unphysical, :, ix.L] = series.config.crane.cable_length_m
    args = (wins.starts.astype(np.int64), wins.length, kernel_inputs(series), series.dt,
            SUBSTEPS)

    def simulate(S: np.ndarray) -> np.ndarray:
        out = np.empty((len(models), len(wins.starts), wins.length, 4))
        try:
            _run_windows(P, S, *args, out)
        except (ZeroDivisionError, SystemError):
            # a model swung through θ = ±90° (singular mass matrix): find which, one at a time
            for b in range(len(models)):
                try:
                    _run_windows(P[b:b + 1], S[b:b + 1], *args, out[b:b + 1])
                except (ZeroDivisionError, SystemError):
                    out[b] = np.nan
        for model, block in zip(models, out):
            block[:] = model.measure(block)
        return out

    # noisy channels restart from an estimated state, not from their differences (estimate.py)
    out = simulate(restart_estimate(series, wins.starts, wins.length, S0, simulate))
    out[unphysical] = np.nan
    if strict and not np.isfinite(out).all():
        raise IdentificationError("the model diverged on this recording (non-finite prediction)")
    return out


def free_run(series: Series, model: CraneModel) -> np.ndarray:
    """(N, 4) predicted measurements simulated from the first sample only."""
    p = model.params()
    state = restart_states(series, model, p, np.array([0]))[0]
    buffer = np.empty((len(series) - 1, ix.N_STATE))
    run(state, p, kernel_inputs(series), 0, len(series) - 1, series.dt, SUBSTEPS, buffer)
    predicted = np.vstack([series.y[:1], model.measure(buffer[:, :4])])
    if not np.isfinite(predicted).all():
        raise IdentificationError("the model diverged in free run on this recording")
    return predicted


def fit_percent(y: np.ndarray, y_hat: np.ndarray) -> np.ndarray:
    """Per channel 100·(1 − ‖y − ŷ‖/‖y − ȳ‖) over the rows given (docs/formats.md §3); NaN for a
    channel that never changed, where the fit is undefined (not a perfect 100 %)."""
    spread = np.linalg.norm(y - y.mean(axis=0), axis=0)
    error = np.linalg.norm(y - y_hat, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(spread > 0, 100.0 * (1.0 - error / spread), np.nan)


def channel_dict(values) -> dict[str, float | None]:
    """Channel name -> value; an undefined (NaN) value is None, JSON's null."""
    return {c: (float(v) if np.isfinite(v) else None) for c, v in zip(CHANNELS, values)}
