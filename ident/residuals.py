"""Where the model fails: residual correlations, residual against the states, regimes, noise floor."""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.signal import savgol_filter

from antiswing.ident.estimate import clean_path, excess_noise
from antiswing.ident.fitting import model_accelerations
from antiswing.ident.predict import STANDSTILL, Windows, predict_windows, restart_states
from antiswing.ident.sensor_terms import true_accelerations
from antiswing.ident.series import (CHANNELS, SMOOTH_ORDER, SMOOTH_WINDOW, Series,
                                    from_columns, smooth_stretches)
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.model import rigid_body
from antiswing.sim.sensors import encoder_resolutions

RESOLUTION = encoder_resolutions()
MAX_LAG = 25
BAND_Z = 2.576  # two-sided 99 % of a normal: MATLAB resid's confidence band
WHITE_LAGS = 10
BINS = 8
EDGE_SAMPLES = 6  # smoothed accelerations are one-sided there


def correlation(a: np.ndarray, b: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """Normalised cross-correlation r_ab(τ) = Σ a(t) b(t−τ) / (N σ_a σ_b) at the given lags."""
    a, b = a - a.mean(), b - b.mean()
    norm = len(a) * a.std() * b.std()
    out = np.empty(len(lags))
    for i, lag in enumerate(lags):
        if lag >= 0:
            out[i] = np.dot(a[lag:], b[:len(b) - lag])
        else:
            out[i] = np.dot(a[:lag], b[-lag:])
    return out / norm if norm > 0 else np.zeros(len(lags))


def resid(errors: np.ndarray, inputs: np.ndarray, channels=CHANNELS) -> dict:
    """MATLAB-resid-like tests on (N, 4) residuals and (N, 2) inputs, lags to ±MAX_LAG, for the
    measured `channels` and the inputs that vary (a planar rig's u_gamma is constant zero)."""
    n = len(errors)
    band = BAND_Z / np.sqrt(n)
    lags = np.arange(0, MAX_LAG + 1)
    cross_lags = np.arange(-MAX_LAG, MAX_LAG + 1)
    out = {"band_99": float(band), "lags": lags.tolist(), "cross_lags": cross_lags.tolist(),
           "autocorrelation": {}, "cross_correlation": {}}
    varying = [(j, u) for j, u in enumerate(("u_x", "u_gamma")) if np.ptp(inputs[:, j]) > 0]
    for c, name in _only(channels):
        auto = correlation(errors[:, c], errors[:, c], lags)
        out["autocorrelation"][name] = {
            "values": auto.round(4).tolist(),
            "outside_band": float(np.mean(np.abs(auto[1:]) > band))}
        for j, u_name in varying:
            cross = correlation(errors[:, c], inputs[:, j], cross_lags)
            out["cross_correlation"][f"{name}~{u_name}"] = {
                "values": cross.round(4).tolist(),
                "outside_band": float(np.mean(np.abs(cross) > band))}
    return out


def _only(channels) -> list[tuple[int, str]]:
    """(index, name) of the given channels, in CHANNELS order."""
    return [(c, name) for c, name in enumerate(CHANNELS) if name in channels]


def whiteness(errors: np.ndarray, max_lag: int = WHITE_LAGS, channels=CHANNELS) -> dict:
    """Whiteness of the horizon-ahead prediction errors: the error at the end of each window
    (W, 4), one value per window. With the right model they are independent (each comes from
    its own restart's noise); a missing effect makes them follow the operating cycle. White
    when no channel has more than one lag of 1..max_lag outside the 99 % band."""
    lags = np.arange(1, max(2, min(max_lag, len(errors) // 4) + 1))
    band = BAND_Z / np.sqrt(len(errors))
    out = {"lags": lags.tolist(), "band_99": float(band), "channels": {}}
    for c, name in _only(channels):
        auto = correlation(errors[:, c], errors[:, c], lags)
        out["channels"][name] = {"values": auto.round(4).tolist(),
                                 "lags_outside_band": int(np.sum(np.abs(auto) > band))}
    out["white"] = all(entry["lags_outside_band"] <= 1 for entry in out["channels"].values())
    return out


@njit(cache=True)
def _generalised(states, acc, p, out):
    A = np.empty((4, 4))
    b = np.empty(4)
    for k in range(states.shape[0]):
        rigid_body(states[k, 0:4], states[k, 5:9], states[k, ix.L], states[k, ix.LD], 0.0, p,
                   A, b)
        for i in range(4):
            total = 0.0
            for j in range(4):
                total += A[i, j] * acc[k, j]
            out[k, i] = total


def generalised_forces(series: Series, model: CraneModel, matched: bool = False
                       ) -> np.ndarray:
    """(N, 4) the generalised force (mass matrix times missing acceleration) each equation of
    motion lacks at the measured states: a missing force shows in its own equation only (a
    trolley force leaves the swing equations alone, though it changes the swing's
    acceleration). `matched`: the model's accelerations pass the smoothing the measured ones
    had."""
    p = model.params()
    acc = model_accelerations(series, model)
    if matched:
        acc = savgol_filter(acc, SMOOTH_WINDOW, SMOOTH_ORDER, axis=0)
    miss = true_accelerations(series, model) - acc  # readings through sensor terms inverted
    states = restart_states(series, model, p, np.arange(len(series)))
    forces = np.empty_like(miss)
    _generalised(states, np.ascontiguousarray(miss), p, forces)
    return forces


def equation_residuals(series: Series, model: CraneModel) -> np.ndarray:
    """(N, 4) what the model misses at each measured state: the residual drive force in volts
    for x and γ (force over M·Kmx, torque over J₀·Kmγ) and the residual swing accelerations."""
    p = model.params()
    out = series.ydd - model_accelerations(series, model)
    forces = generalised_forces(series, model)
    out[:, 0] = forces[:, 0] / (p[ix.M_TROLLEY] * p[ix.KMX])
    out[:, 1] = forces[:, 1] / (p[ix.J0] * p[ix.KMG])
    return out


def binned(x: np.ndarray, y: np.ndarray, bins: int = BINS) -> dict:
    """Mean of y in equal-count bins of x (a shape, robust to outliers at the ends)."""
    edges = np.unique(np.quantile(x, np.linspace(0, 1, bins + 1)))
    which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
    centres, means = [], []
    for i in range(len(edges) - 1):
        sel = which == i
        if sel.any():
            centres.append(float(np.mean(x[sel])))
            means.append(float(np.mean(y[sel])))
    return {"at": centres, "mean": means}


def against_states(series: Series, model: CraneModel) -> dict:
    """Residual drive force against speed and position, swing residual against swing angle and
    rate, jib residual against slew rate: a friction curve or a drag law shows as a shape."""
    r = equation_residuals(series, model)
    keep = slice(EDGE_SAMPLES, len(series) - EDGE_SAMPLES)
    r, y, yd = r[keep], series.y[keep], series.yd[keep]
    shapes = {
        "x_force_v~x_dot": binned(yd[:, 0], r[:, 0]),
        "x_force_v~x": binned(y[:, 0], r[:, 0] * np.sign(yd[:, 0])),
        "gamma_torque_v~gamma_dot": binned(yd[:, 1], r[:, 1]),
        "gamma_torque_v~gamma": binned(y[:, 1], r[:, 1] * np.sign(yd[:, 1])),
        "phi_acc~phi": binned(y[:, 2], r[:, 2]),
        "phi_acc~phi_dot": binned(yd[:, 2], r[:, 2]),
        "theta_acc~theta": binned(y[:, 3], r[:, 3]),
        "theta_acc~theta_dot": binned(yd[:, 3], r[:, 3]),
    }
    # an unmeasured channel has no residual to show (its "measurement" is a placeholder)
    return {key: shape for key, shape in shapes.items()
            if key.split("_")[0] in series.measured_names}


def regimes(series: Series, wins: Windows, errors: np.ndarray) -> dict:
    """Share of the error's creation against share of time in each operating regime; a
    concentration above 1 means the model fails there. `errors` (W, H, 4) are the weighted
    prediction errors of the windows; what the model gets wrong at an instant is the error's
    acceleration there (the error itself keeps growing for the rest of the window)."""
    created = savgol_filter(errors, SMOOTH_WINDOW, SMOOTH_ORDER, deriv=2, axis=1)
    energy_w = (created ** 2).sum(axis=2)
    energy_w[:, :EDGE_SAMPLES] = energy_w[:, -EDGE_SAMPLES:] = 0.0  # one-sided smoothing
    energy = np.zeros(len(series))
    keep = np.zeros(len(series), dtype=bool)
    idx = wins.samples()
    energy[idx] = energy_w
    keep[idx[:, EDGE_SAMPLES:-EDGE_SAMPLES]] = True
    yd, y = series.yd, series.y
    sign = np.sign(yd[:, :2])
    flips = np.zeros((len(series), 2), dtype=bool)
    flips[1:] = (sign[1:] * sign[:-1]) < 0
    near_flip = np.array([np.convolve(flips[:, a], np.ones(21), "same") > 0 for a in (0, 1)]).T
    swing = np.hypot(y[:, 2], y[:, 3])
    masks = {
        "reversal": near_flip.any(axis=1),
        "standstill": (np.abs(yd[:, :2]) < STANDSTILL).any(axis=1),
        "high_slew_rate": np.abs(yd[:, 1]) > np.quantile(np.abs(yd[:, 1]), 0.75),
        "large_swing": swing > np.quantile(swing, 0.75),
    }
    if not series.measured[1]:
        del masks["high_slew_rate"]  # no slew rate was measured
    total = max(energy[keep].sum(), 1e-300)
    out = {}
    for name, mask in masks.items():
        mask = mask & keep
        time_share = float(mask.sum() / keep.sum())
        error_share = float(energy[mask].sum() / total)
        out[name] = {"time_share": time_share, "error_share": error_share,
                     "concentration": error_share / time_share if time_share > 0 else None}
    return out


def worst_windows(series: Series, wins: Windows, window_sse: np.ndarray, count: int = 3
                  ) -> list[dict]:
    order = np.argsort(window_sse)[::-1][:count]
    share = window_sse / max(window_sse.sum(), 1e-300)
    return [{"t_start": float(series.t[wins.starts[i]]),
             "t_end": float(series.t[wins.starts[i] + wins.length]),
             "error_share": float(share[i])} for i in order]


def noise_floor(series: Series, model: CraneModel, wins: Windows, spread: np.ndarray,
                seed: int = 0) -> float:
    """The normalised error a perfect model would still show here (channel_floors combined
    as normalised_error combines channels)."""
    return float(np.sqrt((channel_floors(series, model, wins, spread, seed) ** 2).sum() / 4.0))


def channel_floors(series: Series, model: CraneModel, wins: Windows, spread: np.ndarray,
                   seed: int = 0) -> np.ndarray:
    """(4,) per channel, the NRMSE a perfect model would still show here: the model predicts each
    window once from the smoothed path (a noise-free stand-in for the truth) and once from that
    path re-measured by the paper's encoders (quantisation, random phase, the reading noise
    estimated from the data); the difference, plus the measurement error itself, is what sensor
    noise alone costs."""
    twins = noise_twins(series, seed)
    clean, noisy = (predict_windows(twin, [model], wins)[0] for twin in twins)
    idx = wins.samples()
    err = (noisy - clean - (twins[1].y - twins[0].y)[idx]) / spread
    return np.sqrt((err ** 2).reshape(-1, 4).sum(axis=0))


def noise_twins(series: Series, seed: int = 0) -> tuple[Series, Series]:
    """The smoothed path (a noise-free stand-in for the truth) and that path re-measured by
    the paper's encoders (quantisation, random phase, the reading noise estimated from the
    data): what differs between the two is sensor noise alone."""
    smooth = clean_path(series, smooth_stretches(series.y, series.gap_after))
    rng = np.random.default_rng(seed)
    q = np.array([RESOLUTION[c] for c in CHANNELS])
    counts = np.floor(smooth / q + rng.random(4)) + rng.normal(0.0, _noise_counts(series, smooth),
                                                               smooth.shape)
    # a noisy sensor's own noise (a camera's swing angle), restarts estimated through it
    noisy = counts * q + excess_noise(series, smooth.shape, rng)
    return with_channels(series, smooth), with_channels(series, noisy)


def with_channels(series: Series, y: np.ndarray) -> Series:
    columns = {"t": series.t, "u_x": series.u[:, 0], "u_gamma": series.u[:, 1], "L": series.L}
    columns.update({c: y[:, i] for i, c in enumerate(CHANNELS)})
    return from_columns(columns, series.config, source="noise twin")


def _noise_counts(series: Series, smooth: np.ndarray) -> float:
    """Reading noise beyond quantisation, in counts: the jitter about the smoothed path
    `smooth` of the smoothest channel (drives jerk with the controller's reaction; a free swing
    does not)."""
    q = np.array([RESOLUTION[c] for c in CHANNELS])
    # of the measured channels: an unmeasured one is a constant, with no noise at all
    rough = float(np.min((np.std(series.y - smooth, axis=0) / q)[series.measured]))
    return float(np.sqrt(max(rough ** 2 - 1.0 / 12.0, 0.0)))
