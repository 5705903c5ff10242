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

from antiswing.daemon.damping import A_SWING, KD_DEFAULT, KP_DEFAULT
from antiswing.daemon.fuzzy import FuzzyLaw, peaks
from antiswing.daemon.trajectory import from_times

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
