"""How far an identification reference swings the load, predicted before it moves, and the
amplitude that keeps the predicted swing a margin inside the swing limit.

The prediction is the pendulum of the simplified model (sim/linear.py, eqs. (2), (4)), driven
by the trolley and jib as they follow the reference through the identification PD's tracking
loops, with the swing undamped (on the safe side of the PD's light swing damping) and the
second-order pulls of the rotating jib's frame:

    L φ̈ + g φ = ẍ − r γ̇² − 2L γ̇ θ̇ − L γ̈ θ        L θ̈ + g θ = −r γ̈ − 2 ẋ γ̇

with r the largest radius the trolley reaches (the Coriolis terms taken with either sign,
the worse kept). On the simulated crane it bounds the trolley's swing with room to spare (the
paper's (39) designed to 0.30 rad swung 0.21 rad) and the slew's closely (its (41) designed
alone to 0.30 rad swung 0.29 rad; with the Coriolis terms taken as their magnitude, a pull
rectified off the swing's resonance, the prediction had been 12 % short: 0.34 rad). The
paper's reference (39) at its printed 0.6 m swings a 0.9 m pendulum by 0.27-0.34 rad on its
own (its 3 s sine alone by 0.18 rad in steady state, and the start at speed or a fade-in
excites the free swing); a swing left
over from the move to the start adds to that, and the daemon's runs reached 0.37-0.49 rad
against a 0.5 rad limit (measured again: 0.31 rad from rest, 0.40 rad on a 0.19 rad swing
left over from the run before). The leftover swing is added here as a free oscillation of the
amplitude measured over the last swing period, and the reference is shrunk (never grown)
until the predicted peak is at most SWING_FRACTION of the limit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.signal import bilinear, lfilter

from antiswing.control.excitation import KD_V_S_PER_M, KP_V_PER_M
from antiswing.errors import InfeasibleError

SWING_FRACTION = 0.6        # the predicted peak swing may reach this share of the limit
# the reference's acceleration may ask this share of what a drive gives at the voltage limit:
# a saturated drive leaves its reference behind, then catches up harder, and the swing
# predicted of the reference no longer holds (the paper's (41) asks 150 % of the slew drive)
ACCEL_FRACTION = 0.7
DT = 0.01                   # [s] the prediction's step: the control tick
_BISECTIONS = 20           # the scale to 1e-6


def pendulum_response(accel: np.ndarray, dt: float, cable_length_m: float,
                      gravity_ms2: float) -> np.ndarray:
    """φ(t) of L φ̈ + g φ = a(t) from rest, a held over each step (the exact zero-order-hold
    discretisation of 1/(s² + ω0²), ω0² = g/L: b = (1 − cos ω0·dt)/ω0²·[0, 1, 1],
    a = [1, −2 cos ω0·dt, 1])."""
    w2 = gravity_ms2 / cable_length_m
    c = math.cos(math.sqrt(w2) * dt)
    b = (1.0 - c) / w2 * np.array([0.0, 1.0, 1.0])
    return lfilter(b, [1.0, -2.0 * c, 1.0], np.asarray(accel, float) / cable_length_m)


@dataclasses.dataclass(frozen=True)
class SwingDesign:
    """A reference scaled for the swing limit, with what the linear pendulum predicts of it."""

    motion: object
    scale: float                 # the reference's amplitude as asked, times this
    predicted_peak_rad: float    # linear prediction of the largest |φ| or |θ|, leftover included
    limit_rad: float
    leftover_rad: float

    def describe(self) -> dict:
        return {"shape": self.motion.shape, "scale": self.scale,
                "predicted_peak_swing_rad": round(self.predicted_peak_rad, 4),
                "swing_max_rad": self.limit_rad, "swing_fraction": SWING_FRACTION,
                "leftover_swing_rad": round(self.leftover_rad, 4)}


def tracked(reference: np.ndarray, gain: float) -> np.ndarray:
    """The axis' position following `reference` through the identification PD's loop
    K(kd s + kp)/(s² + K kd s + K kp), K the drive's acceleration per volt (the friction fed
    forward cancels the nominal friction), from rest at the reference's start."""
    b, a = bilinear([gain * KD_V_S_PER_M, gain * KP_V_PER_M],
                    [1.0, gain * KD_V_S_PER_M, gain * KP_V_PER_M], fs=1.0 / DT)
    start = reference[0]
    return start + lfilter(b, a, reference - start)


def drive_gains(crane, radius: float) -> tuple[float, float]:
    """Each drive's acceleration per volt: the trolley's Kmx, the slew's Kmγ at `radius`
    (the trolley and load add (M + m) r² to the jib's inertia)."""
    return (crane.motor_gain_x, crane.motor_gain_gamma * crane.jib_inertia_kgm2
            / (crane.jib_inertia_kgm2 + (crane.trolley_mass_kg + crane.load_mass_kg)
               * radius ** 2))


def _swing_parts(motion, duration: float, crane):
    """Unit-scale swings of the reference: φ from the trolley (linear in the scale), φ from
    the slew's centripetal and Coriolis pulls and θ from the trolley's Coriolis pull
    (quadratic; each (2, N): the Coriolis pull with either sign), and θ from the slew's
    tangential acceleration (linear). The quadratic terms are those of the load's motion in
    the rotating jib's frame (r γ̇², 2L γ̇ θ̇ + L γ̈ θ, 2 ẋ γ̇); under slewing alone the
    Coriolis terms more than double the centripetal pull's φ (0.15 rad alone, 0.36 rad with
    them, for (41) at the scale that swung the plant 0.34 rad)."""
    t = np.arange(int(round(duration / DT)) + 1) * DT
    x, _, gamma, _ = motion.sample(t)
    radius = float(np.max(np.abs(x)))
    gain_x, gain_gamma = drive_gains(crane, radius)
    x, gamma = tracked(x, gain_x), tracked(gamma, gain_gamma)
    cable_length_m, gravity_ms2 = crane.cable_length_m, crane.gravity_ms2
    x_rate = np.gradient(x, DT)                      # of the position: a reference step counts
    x_acc = np.gradient(x_rate, DT)
    gamma_rate = np.gradient(gamma, DT)
    gamma_acc = np.gradient(gamma_rate, DT)
    respond = lambda accel: pendulum_response(accel, DT, cable_length_m, gravity_ms2)  # noqa
    theta = respond(-radius * gamma_acc)
    theta_rate = np.gradient(theta, DT)
    L = cable_length_m
    coriolis = 2.0 * L * gamma_rate * theta_rate + L * gamma_acc * theta
    # each sign in turn, not |term|: the pull oscillates near the swing frequency and drives
    # it at resonance, and its rectified magnitude did not (for (41) alone, 0.27 rad
    # predicted against 0.34 rad simulated; with either sign 0.36 rad)
    phi_second = np.stack([respond(-radius * gamma_rate ** 2 - sign * coriolis)
                           for sign in (1.0, -1.0)])
    theta_second = np.stack([respond(sign * 2.0 * x_rate * gamma_rate) for sign in (1.0, -1.0)])
    return respond(x_acc), phi_second, theta, theta_second


def predicted_peak(parts, scale: float, leftover: float) -> float:
    """The largest |φ| or |θ| at `scale`, the second-order pulls taken at their worse sign."""
    phi_x, phi_second, theta, theta_second = parts
    phi = scale * phi_x + scale * scale * phi_second
    return float(max(np.max(np.abs(phi)),
                     np.max(np.abs(scale * theta + scale * scale * theta_second)))) + leftover


def accel_scale(motion, crane) -> float:
    """The largest scale (at most 1) at which the reference's feedforward acceleration (of its
    rate: a step's is the feedback's business) stays within ACCEL_FRACTION of each drive's
    authority at the voltage limit (the slew's at the largest radius, load included)."""
    # while it moves: the rate's jump to rest at the end is a step too
    t = np.arange(int(math.ceil(motion.duration / DT))) * DT
    x, x_rate, _, gamma_rate = motion.sample(t)
    authority = [gain * crane.voltage_limit_v
                 for gain in drive_gains(crane, float(np.max(np.abs(x))))]
    scale = 1.0
    for rate, most in zip((x_rate, gamma_rate), authority):
        peak = float(np.max(np.abs(np.gradient(rate, DT)))) if len(rate) > 1 else 0.0
        if peak > 0.0:
            scale = min(scale, ACCEL_FRACTION * most / peak)
    return scale


def design(motion, crane, limit_rad: float, leftover_rad: float = 0.0,
           settle_s: float | None = None) -> SwingDesign:
    """`motion` (with `sample`, `duration` and `rescaled`) shrunk until its acceleration is
    within the drives' reach (accel_scale) and the linear pendulum's peak swing over the run
    and `settle_s` after it (default: three swing periods; the free swing it leaves goes on)
    plus the leftover is at most SWING_FRACTION · limit_rad."""
    target = SWING_FRACTION * limit_rad
    if leftover_rad >= target:
        raise InfeasibleError(f"axes: the load already swings {leftover_rad:.3f} rad, more than "
                              f"the {target:.3f} rad ({SWING_FRACTION:.0%} of swing_max_rad) an "
                              "identification run may reach: let the swing decay first")
    settle = 3.0 * crane.swing_period_s if settle_s is None else settle_s
    parts = _swing_parts(motion, motion.duration + settle, crane)
    scale = accel_scale(motion, crane)
    if predicted_peak(parts, scale, leftover_rad) > target:
        low, high = 0.0, scale            # the peak grows with the scale: bisect
        for _ in range(_BISECTIONS):
            mid = 0.5 * (low + high)
            low, high = (mid, high) if predicted_peak(parts, mid, leftover_rad) <= target \
                else (low, mid)
        scale = low
    return SwingDesign(motion.rescaled(scale) if scale != 1.0 else motion, scale,
                       predicted_peak(parts, scale, leftover_rad), limit_rad, leftover_rad)
