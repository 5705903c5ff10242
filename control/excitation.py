"""The paper's persistently exciting references (39), (41) for identification runs, written once:
the daemon's identification run and the workbench's synthetic recordings both follow them.

    x_ref(t) = x0 + Ax·s(t),   γ_ref(t) = γ0 + Aγ·s(t),   s(t) = −0.4 sin(2πt/3) + 0.3 sin(2πt/4)

with Ax = 0.6 m, Aγ = 2 rad as printed (smaller amplitudes keep a weaker crane's drives out of
saturation). IdentificationPD is the controller a lab stabilises such a run with. An optional
fade-in (smoothstep over `ramp_s`) starts the reference at rest, so
the first tick is not a velocity jump that sets the load swinging by itself.

The look-alike effects of the workbench (ident/evidence.py) differ where (39) does not go,
so three more shapes are tabulated (Shaped): constant-speed passes (friction against speed),
random reference steps (a drive's response to a step: a delay shifts it, a lag rounds it,
backlash holds it back) and resonant swing-ups to a large and a small amplitude, each followed
by a free decay (damping against drag). control/swing_margin.py scales any of them so the
load's predicted swing keeps a margin from the daemon's limit.
"""

from __future__ import annotations

import math

import numpy as np

from antiswing.control import paper_numbers as paper
from antiswing.control.contracts import Measurement, Reference, Voltages
from antiswing.control.friction_comp import FrictionCompensator
from antiswing.control.laws.base import LawBase, Scaling
from antiswing.errors import InputError

# The identification PD's gains are SI: with Kmx = 1 m/s²/V the trolley's error loop is
# critically damped at ωn = 10 rad/s.
KP_V_PER_M, KD_V_S_PER_M = 100.0, 20.0
K_SWING_X_V_S_PER_RAD = 4.0
PEAK = sum(abs(amplitude) for amplitude, _ in paper.EXCITATION_TERMS)   # |s(t)| ≤ 0.7


def shape(t):
    """s(t) and its rate ds/dt, for a time [s] or an array of them."""
    value = rate = 0.0
    for amplitude, period in paper.EXCITATION_TERMS:
        w = 2.0 * math.pi / period
        value = value + amplitude * np.sin(w * t)
        rate = rate + amplitude * w * np.cos(w * t)
    return value, rate


def smoothstep(r):
    """3r² − 2r³: from 0 to 1 over r in [0, 1] with zero slope at both ends."""
    return r * r * (3.0 - 2.0 * r)


def faded_shape(t, ramp_s: float):
    """s(t) faded in over `ramp_s` seconds (0: no fade) and its rate."""
    value, rate = shape(t)
    if ramp_s <= 0.0:
        return value, rate
    r = np.clip(np.asarray(t, dtype=float) / ramp_s, 0.0, 1.0)
    fade, fade_rate = smoothstep(r), 6.0 * r * (1.0 - r) / ramp_s
    return fade * value, fade * rate + fade_rate * value


class Excitation:
    """Motion following (39), (41) about (x0, γ0) for `duration` seconds on the given axes,
    then holding where the reference ended."""

    kind = "identification"

    def __init__(self, x0: float, gamma0: float, duration: float, axes: tuple[str, ...],
                 amplitude_x: float = paper.EXCITATION_AMPLITUDE_X_M,
                 amplitude_gamma: float = paper.EXCITATION_AMPLITUDE_GAMMA_RAD,
                 ramp_s: float = 0.0) -> None:
        self.x0, self.gamma0, self.duration, self.ramp_s = x0, gamma0, duration, ramp_s
        self.axes, self.shape, self.scale = tuple(axes), "paper", 1.0
        self.ax = amplitude_x if "x" in axes else 0.0
        self.ag = amplitude_gamma if "gamma" in axes else 0.0

    def rescaled(self, scale: float) -> "Excitation":
        """The same excitation with both amplitudes times `scale`."""
        smaller = Excitation(self.x0, self.gamma0, self.duration, self.axes, self.ax * scale,
                             self.ag * scale, self.ramp_s)
        smaller.scale = self.scale * scale
        return smaller

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x_ref, x_ref_dot, γ_ref, γ_ref_dot) at an array of times (the offline loops)."""
        t = np.asarray(t, dtype=float)
        s, v = faded_shape(np.minimum(t, self.duration), self.ramp_s)
        moving = t < self.duration
        return (self.x0 + self.ax * s, self.ax * v * moving,
                self.gamma0 + self.ag * s, self.ag * v * moving)

    def reference(self, t: float) -> Reference:
        s, v = faded_shape(min(t, self.duration), self.ramp_s)
        moving = t < self.duration
        return Reference(self.x0 + self.ax * float(s), self.gamma0 + self.ag * float(s),
                         self.ax * float(v) * moving, self.ag * float(v) * moving)

    def done(self, t: float) -> bool:
        return t >= self.duration

    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, gamma_min, gamma_max) the reference can visit."""
        return (self.x0 - PEAK * self.ax, self.x0 + PEAK * self.ax,
                self.gamma0 - PEAK * self.ag, self.gamma0 + PEAK * self.ag)


# --- shapes that tell look-alike effects apart (ident/evidence.py names them) ---------------
SHAPE_DT = 0.01          # the tables' step: the control tick
TURN_S = 0.6             # a speed pass's reversal (smoothstep of the rate) [s]


def _from_rates(rates: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Offset and rate tables from pieces of a rate profile (trapezoidal integration)."""
    rate = np.concatenate(rates)
    offset = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * SHAPE_DT)])
    return offset, rate


def speed_sweep(speeds, pass_s: float = 2.0, rest_s: float = 0.5):
    """Constant-speed passes at each of `speeds` (axis units per second), centred on the
    start: half a pass out, a whole pass back through the start, half a pass out again, with
    smooth reversals (TURN_S) and a rest at the start between speeds: friction against speed,
    one speed at a time, each direction. The pass back is longer by TURN_S: the ramps from and
    to rest each move v·TURN_S/2 forward."""
    ramp = smoothstep(np.linspace(0.0, 1.0, int(round(TURN_S / SHAPE_DT))))
    half, back = int(round(pass_s / 2 / SHAPE_DT)), int(round((pass_s + TURN_S) / SHAPE_DT))
    pieces = []
    for v in speeds:
        pieces += [v * ramp, np.full(half, v), v * (1.0 - 2.0 * ramp), np.full(back, -v),
                   -v * (1.0 - 2.0 * ramp), np.full(half, v), v * (1.0 - ramp),
                   np.zeros(int(round(rest_s / SHAPE_DT)))]
    return _from_rates(pieces)


def steps(size: float = 0.03, dwell_s=(0.3, 1.2), count: int = 24, seed: int = 0):
    """Reference steps of ±`size` held for random dwells (a random binary signal: steps are
    rich in high frequencies, and random dwells keep them off the swing's resonance), back
    at the start at the end. The rate is zero: the feedback sees each step whole."""
    rng = np.random.default_rng(seed)
    levels = [size * (1 if k % 2 == 0 else -1) for k in range(count)] + [0.0]
    lengths = [int(round(d / SHAPE_DT)) for d in rng.uniform(*dwell_s, size=count + 1)]
    offset = np.concatenate([np.full(n, level) for n, level in zip(lengths, levels)])
    return offset, np.zeros_like(offset)


def swing_decay(amplitudes_rad, cable_length_m: float, gravity_ms2: float, cycles: int = 3,
                decay_s: float = 8.0):
    """For each target swing amplitude: move the trolley sinusoidally at the swing frequency
    for `cycles` periods, then hold for a free decay of `decay_s`. At resonance a trolley
    amplitude A grows the linear swing by πA/L per period, so A = φ·L/(π·cycles). The rate
    is a sine (x − x0 = A(1 − cos ω0t)): each swing-up starts and ends at rest, where a
    cosine rate jumped to full speed at the start and to rest at the end of it, and the
    jumps' transients outweighed the swing's own errors in a diagnosis of the run."""
    w0 = math.sqrt(gravity_ms2 / cable_length_m)
    t = np.arange(int(round(cycles * 2.0 * math.pi / w0 / SHAPE_DT))) * SHAPE_DT
    pieces = []
    for target in amplitudes_rad:
        a = target * cable_length_m / (math.pi * cycles)
        pieces += [a * w0 * np.sin(w0 * t), np.zeros(int(round(decay_s / SHAPE_DT)))]
    return _from_rates(pieces)


class Shaped:
    """A tabulated reference (offset, rate at SHAPE_DT) on one axis about (x0, γ0), scaled by
    `scale`, repeated until `duration` (each shape starts and ends at its start, at rest),
    then holding where it started."""

    kind = "identification"

    def __init__(self, x0: float, gamma0: float, axis: str, shape: str, table,
                 duration: float | None = None, scale: float = 1.0) -> None:
        self.x0, self.gamma0, self.axis, self.shape, self.scale = x0, gamma0, axis, shape, scale
        self.offset, self.rate = (np.asarray(column, dtype=float) * scale for column in table)
        self.period = len(self.offset) * SHAPE_DT
        self.duration = self.period if duration is None else duration

    def rescaled(self, scale: float) -> "Shaped":
        return Shaped(self.x0, self.gamma0, self.axis, self.shape,
                      (self.offset / self.scale, self.rate / self.scale), self.duration,
                      scale * self.scale)

    def _at(self, t):
        t = np.asarray(t, dtype=float)
        k = np.minimum(np.floor(np.mod(t, self.period) / SHAPE_DT).astype(int), len(self.offset) - 1)
        moving = t < self.duration
        return np.where(moving, self.offset[k], 0.0), np.where(moving, self.rate[k], 0.0)

    def sample(self, t):
        offset, rate = self._at(t)
        zero = np.zeros_like(offset)
        if self.axis == "x":
            return self.x0 + offset, rate, self.gamma0 + zero, zero
        return self.x0 + zero, zero, self.gamma0 + offset, rate

    def reference(self, t: float) -> Reference:
        x, xd, g, gd = (float(v) for v in self.sample(t))
        return Reference(x, g, xd, gd)

    def done(self, t: float) -> bool:
        return t >= self.duration

    def extent(self) -> tuple[float, float, float, float]:
        lo, hi = float(self.offset.min()), float(self.offset.max())
        if self.axis == "x":
            return self.x0 + lo, self.x0 + hi, self.gamma0, self.gamma0
        return self.x0, self.x0, self.gamma0 + lo, self.gamma0 + hi


SHAPES = {"speed_sweep": speed_sweep, "steps": steps, "swing_decay": swing_decay}


def shaped(request, axis: str, x0: float, gamma0: float, duration: float | None,
           crane) -> Shaped:
    """The Shaped reference an identify request's `excitation` ({"shape": …, its numbers};
    docs/formats.md) asks for on `axis`, from (x0, γ0). The numbers are the shape function's
    own arguments; what the request leaves out takes that function's default (the daemon's
    request schema reads its defaults from the same signatures)."""
    options = {key: value for key, value in request.items() if key != "shape"}
    name = request["shape"]
    if name not in SHAPES:
        raise InputError(f"excitation.shape: unknown shape {name!r} (paper, "
                         f"{', '.join(SHAPES)})")
    if name == "swing_decay":
        if axis != "x":
            raise InputError("axes: a swing_decay excitation moves the trolley (x)")
        options.update(cable_length_m=crane.cable_length_m, gravity_ms2=crane.gravity_ms2)
    return Shaped(x0, gamma0, axis, name, SHAPES[name](**options), duration)


class IdentificationPD(LawBase):
    """The PD that stabilises an identification run: tracking PD in volts per metre (radian),
    the nominal sliding friction fed forward on the reference velocity (22) so the drives pass
    reversals without stopping, and light damping of the in-plane swing rate [V per rad/s]
    (ζ ≈ 0.04, far from the anti-swing laws' 0.45) so the load does not swing up. Its gains are
    in SI, not normalised like the anti-swing laws': the run that identifies a crane must not
    depend on the crane numbers being identified. Through the weak slew drive the same swing
    feedback on θ made the swing worse in trials (θ is driven mostly by Coriolis terms 2ẋγ̇ near
    resonance), so it has none."""

    def __init__(self, config, kp: float = KP_V_PER_M, kd: float = KD_V_S_PER_M,
                 k_swing_x: float = K_SWING_X_V_S_PER_RAD, compensate: bool = True,
                 rate_filter_s: float = 0.02) -> None:
        comp = [FrictionCompensator.from_axis(config.friction(axis)) if compensate else None
                for axis in ("x", "gamma")]
        gains = {"kp_v_per_m": kp, "kd_v_s_per_m": kd, "k_swing_x": k_swing_x,
                 "friction_feedforward": compensate, "rate_filter_s": rate_filter_s}
        super().__init__("identification_pd", Scaling.from_config(config), rate_filter_s,
                         *comp, gains=gains)
        self.kp, self.kd, self.k_swing_x = kp, kd, k_swing_x

    def update(self, t, measurement: Measurement, reference: Reference) -> Voltages:
        t, m, rates = self._measure(t, measurement, reference)
        u_x = (self.kp * (reference.x - m.x) + self.kd * (reference.x_dot - rates["x"])
               + self.k_swing_x * rates["phi"])
        u_g = self.kp * (reference.gamma - m.gamma) + self.kd * (reference.gamma_dot
                                                                 - rates["gamma"])
        return self._finish(u_x, u_g, rates, reference, {})

    def _compensation(self, rates, u_x, u_gamma, reference):
        return (self.comp_x.sliding(reference.x_dot) if self.comp_x else 0.0,
                self.comp_gamma.sliding(reference.gamma_dot) if self.comp_gamma else 0.0)
