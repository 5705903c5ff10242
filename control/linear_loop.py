"""Fast closed loop on the normalised linear model (6)-(7), for rule mapping and fuzzy tuning.

x″ = V, φ″ + aφ = x″ in τ = t/T and x/L; V = Kp e + Kd e′ + Vs(φ, φ′), held over each control step
(exact zero-order-hold discretisation), clipped at the drive's limit. The swing law sees the exact
states: this loop studies the laws themselves; the encoder-fed controller objects are tested on
the nonlinear plant. Batched over runs and compiled with numba: many runs per design step.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg
from numba import njit

from antiswing.control.damping import A_SWING, KD_DEFAULT, KP_DEFAULT
from antiswing.control.fuzzy import FuzzyLaw, peaks
from antiswing.control.trajectory import from_times

LAW_NONE, LAW_DELAY, LAW_DELAY2, LAW_SWING_PD, LAW_FUZZY = range(5)
STEP = 0.005        # normalised control step (10 ms on a crane with T ≈ 2 s)


@dataclasses.dataclass(frozen=True)
class Law:
    """A swing law as numbers the compiled loop understands."""

    kind: int
    k_del: float = 0.0
    tau_del: float = 0.0
    kp_swing: float = 0.0
    kd_swing: float = 0.0
    fuzzy: FuzzyLaw | None = None

    def arrays(self):
        scalars = np.array([self.k_del, round(self.tau_del / STEP), self.kp_swing, self.kd_swing,
                            0.0, 0.0, 0.0])
        if self.fuzzy is None:
            return scalars, np.zeros(7), np.zeros((7, 7))
        f = self.fuzzy
        scalars[4:] = f.k_phi, f.k_phid, f.k_v
        p = peaks(f.a, f.b)
        return scalars, p, p[np.asarray(f.rules, dtype=int)]


def _discretise(h: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.zeros((4, 4))
    a[0, 1] = a[2, 3] = 1.0
    a[3, 2] = -A_SWING
    b = np.array([0.0, 1.0, 0.0, 1.0])
    big = np.zeros((5, 5))
    big[:4, :4], big[:4, 4] = a * h, b * h
    e = scipy.linalg.expm(big)
    return e[:4, :4].copy(), e[:4, 4].copy()


@njit(cache=True)
def _fuzzy(p, centres, x1, x2):
    x1 = min(max(x1, -1.0), 1.0)
    x2 = min(max(x2, -1.0), 1.0)
    i = min(max(np.searchsorted(p, x1, side="right"), 1), 6) - 1
    j = min(max(np.searchsorted(p, x2, side="right"), 1), 6) - 1
    wi = (x1 - p[i]) / (p[i + 1] - p[i])
    wj = (x2 - p[j]) / (p[j + 1] - p[j])
    return ((1 - wi) * ((1 - wj) * centres[i, j] + wj * centres[i, j + 1])
            + wi * ((1 - wj) * centres[i + 1, j] + wj * centres[i + 1, j + 1]))


@njit(cache=True)
def _swing_action(kind, s, p, centres, hist, k, kp, kd):
    phi, rate = hist[k, 2], hist[k, 3]
    lag = max(k - int(s[1]), 0)   # before the start the swing was what it was at τ = 0
    if kind == LAW_DELAY:
        return s[0] * hist[lag, 2]
    if kind == LAW_DELAY2:
        return -s[0] * (kp * hist[lag, 2] + kd * hist[lag, 3])
    if kind == LAW_SWING_PD:
        return s[2] * phi + s[3] * rate
    if kind == LAW_FUZZY:
        return s[6] * _fuzzy(p, centres, s[4] * phi, s[5] * rate)
    return 0.0


@njit(cache=True)
def _run(ad, bd, states0, refs, kind, s, p, centres, kp, kd, v_limit, out, actions):
    for r in range(states0.shape[0]):
        hist = out[r]
        hist[0] = states0[r]
        for k in range(refs.shape[1]):
            vs = _swing_action(kind, s, p, centres, hist, k, kp, kd)
            v = kp * (refs[r, k, 0] - hist[k, 0]) + kd * (refs[r, k, 1] - hist[k, 1]) + vs
            v = min(max(v, -v_limit), v_limit)
            actions[r, k] = vs
            for i in range(4):
                acc = bd[i] * v
                for j in range(4):
                    acc += ad[i, j] * hist[k, j]
                hist[k + 1, i] = acc


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One run: a rest-to-rest transfer of `distance` (in cable lengths) with the timing of (43),
    starting from an initial swing (rad) and swing rate (rad per normalised time)."""

    distance: float = 0.0
    phi0: float = 0.0
    phi_rate0: float = 0.0
    t_accel: float = 0.5
    t_final: float = 1.0


def simulate(law: Law, scenarios, duration: float = 6.0, kp: float = KP_DEFAULT,
             kd: float = KD_DEFAULT, v_limit: float = math.inf):
    """(τ (K+1,), states (R, K+1, 4) of x, x′, φ, φ′, swing actions Vs (R, K), references)."""
    steps = int(round(duration / STEP))
    tau = np.arange(steps + 1) * STEP
    refs = np.zeros((len(scenarios), steps, 2))
    states0 = np.zeros((len(scenarios), 4))
    for r, sc in enumerate(scenarios):
        if sc.distance:
            pos, vel, _ = from_times(sc.distance, sc.t_accel, sc.t_final).sample(tau[:-1])
            refs[r, :, 0], refs[r, :, 1] = pos, vel
        states0[r, 2], states0[r, 3] = sc.phi0, sc.phi_rate0
    ad, bd = _discretise(STEP)
    scalars, p, centres = law.arrays()
    out = np.zeros((len(scenarios), steps + 1, 4))
    actions = np.zeros((len(scenarios), steps))
    _run(ad, bd, states0, refs, law.kind, scalars, p, centres, kp, kd,
         min(v_limit, 1e300), out, actions)
    return tau, out, actions, refs


# --- the sampled loop as a matrix: what the stability check of controller_spec.py uses -----------
PLANT, X_PREV, X_RATE, PHI_RATE, RATE_DELAYED, HISTORY = 0, 4, 5, 6, 7, 8
TRACKING_STATES = [0, 1, X_PREV, X_RATE]    # states the trolley's PD loop lives on


def _controller_step(z: np.ndarray, law: Law, kp: float, kd: float, step: float, alpha: float,
                     lag: int, frac: float, ad: np.ndarray, bd: np.ndarray) -> np.ndarray:
    """One 100 Hz tick of the encoder-fed controller (controllers.CraneController with no
    reference) on the normalised linear plant, for states as columns of z: linear, so the
    closed-loop matrix is this step applied to the identity. History holds φ of the last
    `lag` + 1 ticks; RATE_DELAYED the filtered φ rate of tick k − lag − 1 (what the delay
    line stores beside φ)."""
    plant, history = z[:4], z[HISTORY:]
    x, phi = plant[0], plant[2]
    x_rate = (1 - alpha) * z[X_RATE] + alpha * (x - z[X_PREV]) / step
    phis = np.vstack([phi[None], history])            # φ of ticks k, k − 1, …, k − lag − 1
    phi_rate = (1 - alpha) * z[PHI_RATE] + alpha * (phi - phis[1]) / step
    rate_lagged = (1 - alpha) * z[RATE_DELAYED] + alpha * (phis[lag] - phis[lag + 1]) / step
    delayed = frac * phis[lag + 1] + (1 - frac) * phis[lag]     # DelayLine's interpolation
    delayed_rate = frac * z[RATE_DELAYED] + (1 - frac) * rate_lagged
    if law.kind == LAW_DELAY:
        swing = law.k_del * delayed
    elif law.kind == LAW_DELAY2:
        swing = -law.k_del * (kp * delayed + kd * delayed_rate)
    elif law.kind == LAW_SWING_PD:
        swing = law.kp_swing * phi + law.kd_swing * phi_rate
    else:
        swing = 0.0 * phi
    action = -kp * x - kd * x_rate + swing
    out = np.empty_like(z)
    out[:4] = ad @ plant + bd[:, None] * action[None]
    out[X_PREV], out[X_RATE], out[PHI_RATE], out[RATE_DELAYED] = x, x_rate, phi_rate, rate_lagged
    out[HISTORY:] = phis[:-1]
    return out


def sampled_roots(law: Law, kp: float, kd: float, step: float, rate_filter: float,
                  max_history: int = 256) -> np.ndarray:
    """Closed-loop poles, as continuous-time equivalents s = ln(z)/step (normalised), of the
    controller as it runs: sampled every `step`, rates from the filtered backward difference
    (time constant `rate_filter`), the delay line interpolating between samples. With no swing
    law the swing mode is the open-loop one (φ feeds nothing back): only the tracking modes
    are returned. `law.kind` LAW_FUZZY is not linear: pass its linearisation (a swing PD).

    The matrix has a row per tick of delay; eigenvalues cost its cube (7 s for the 1400 ticks
    of τdel = T on a 50 m cable). A delay longer than `max_history` ticks is modelled at the
    coarser step τdel/max_history instead (below 0.004 T). Measured on 5 and 50 m cables for
    delays of 0.12-0.9 T: ζ moves by at most 0.0004, always to the less damped side."""
    if law.kind == LAW_FUZZY:
        raise ValueError("linearise the fuzzy law first (controller_spec.fuzzy_equivalents)")
    delayed = law.kind in (LAW_DELAY, LAW_DELAY2)
    if delayed:
        step = max(step, law.tau_del / max_history)
    delay = law.tau_del / step if delayed else 0.0
    lag = int(math.floor(delay))
    frac = delay - lag
    ad, bd = _discretise(step)
    alpha = step / (rate_filter + step)
    size = HISTORY + lag + 1
    with np.errstate(all="ignore"):
        matrix = _controller_step(np.eye(size), law, kp, kd, step, alpha, lag, frac, ad, bd)
        if law.kind == LAW_NONE:
            matrix = matrix[np.ix_(TRACKING_STATES, TRACKING_STATES)]
        z = np.linalg.eigvals(matrix)
        return np.log(z.astype(complex)) / step
