"""One sentence of evidence per effect, in physical words, and how to tell look-alikes apart."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from antiswing.ident.predict import STANDSTILL
from antiswing.sim.effects import EffectSpec

_DRIVE = {"x": ("trolley", "force", "m/s", "m"), "gamma": ("jib", "torque", "rad/s", "rad")}
_SWING = {"phi": "in-plane swing φ", "theta": "out-of-plane swing θ"}


@dataclasses.dataclass(frozen=True)
class Observed:
    """What the data show of the model as it stands: its equation residual (N, 4) (residuals.
    equation_residuals) and the regimes where its prediction error is created."""

    residual: np.ndarray
    regimes: dict

    def concentration(self, regime: str) -> float:
        value = self.regimes.get(regime, {}).get("concentration")
        return float(value) if value is not None else float("nan")


def _mean(values: np.ndarray, unit: str, where: str) -> str:
    """'+0.12 V toward +x', or what the recording lacks: a mean of no samples is no number
    (numpy would say nan and warn "Mean of empty slice")."""
    return f"{values.mean():+.2f} {unit} {where}" if values.size else f"no samples {where}"


def _missing_friction(series, residual, axis):
    """Per moving sample: (speed, missing friction [V]) — the residual drive force of the base
    model against the motion (friction the model lacks is a force against the motion)."""
    c = 0 if axis == "x" else 1
    v = series.yd[:, c]
    moving = np.abs(v) > STANDSTILL
    return v[moving], -residual[moving, c] * np.sign(v[moving])


def _asymmetric(spec, series, seen):
    part, what, _, _ = _DRIVE[spec.axis]
    dc, db = spec.values["delta_coulomb_v"], spec.values["delta_viscous_vs"]
    more = "+" if dc > 0 else "−"
    v, missing = _missing_friction(series, seen.residual, spec.axis)
    return (f"residual {part} friction differs with the direction of motion (measured: "
            f"{_mean(missing[v > 0], 'V', f'moving toward +{spec.axis}')}, "
            f"{_mean(missing[v < 0], 'V', f'toward −{spec.axis}')}): Coulomb level "
            f"{abs(2 * dc):.2f} V and viscous {abs(2 * db):.2f} V/unit higher moving toward "
            f"{more}{spec.axis}: friction is direction-dependent, eq. (18)")


def _stiction(spec, series, seen):
    part = _DRIVE[spec.axis][0]
    return (f"the {part} stays stuck at reversals longer than the model lets it (the model's "
            f"error arises at standstill {seen.concentration('standstill'):.1f}× and at "
            f"reversals {seen.concentration('reversal'):.1f}× as often as their share of time): "
            f"it breaks away only {spec.values['excess_v']:.2f} V above the Coulomb level, then "
            f"friction drops at once: stiction, eqs. (19)-(20)")


def _stribeck(spec, series, seen):
    part, what, unit, _ = _DRIVE[spec.axis]
    scale = spec.values["stribeck_speed"]
    v, missing = _missing_friction(series, seen.residual, spec.axis)
    slow, fast = missing[np.abs(v) < scale], missing[np.abs(v) > 3 * scale]
    measured = (f" (measured: {slow.mean():+.2f} V below {scale:.2g} {unit}, "
                f"{fast.mean():+.2f} V above {3 * scale:.2g} {unit})"
                if slow.size and fast.size else "")
    return (f"residual {part} {what} rises toward zero speed{measured}: friction is "
            f"{spec.values['static_excess_v']:.2f} V above Coulomb at rest and falls over "
            f"{scale:.3g} {unit}: friction falls with speed, Stribeck")


def _position(spec, series, seen):
    part, what, _, unit = _DRIVE[spec.axis]
    return (f"residual {part} {what} peaks at one place along the travel: "
            f"{spec.values['bump_v']:+.2f} V of extra friction at {spec.values['position']:.3g} "
            f"{unit} over ±{spec.values['width']:.3g} {unit}: friction varies along the travel "
            f"(wear or a tight spot)")


def _tilt(spec, series, seen):
    tilt = spec.values["tilt_rad"]
    crane = series.config.crane
    # gravity along the tilted jib pulls on trolley and load alike; the drive pushes M only
    volts = ((crane.trolley_mass_kg + crane.load_mass_kg) / crane.trolley_mass_kg
             * crane.gravity_ms2 * math.sin(tilt) / crane.motor_gain_x)
    toward = "+x (outward)" if tilt > 0 else "−x (inward)"
    v = series.yd[:, 0]
    force = seen.residual[:, 0]
    return (f"residual trolley force is a constant {volts:+.2f} V toward {toward} whatever the "
            f"speed and direction (measured: {_mean(force[v > STANDSTILL], 'V', 'moving out')}, "
            f"{_mean(force[v < -STANDSTILL], 'V', 'moving in')}): gravity pulls along a jib tilted "
            f"by {math.degrees(tilt):.2f}°")


def _damping(spec, series, seen):
    c = spec.values["damping_per_s"]
    half = 2.0 * math.log(2.0) / c if c > 0 else math.inf
    return (f"the {_SWING[spec.axis]} loses energy the model keeps: a residual torque "
            f"proportional to the swing rate, c = {c:.3g} 1/s (free amplitude halves in "
            f"{half:.0f} s): linear swing damping")


def _drag(spec, series, seen):
    k = spec.values["drag_per_rad"]
    return (f"the {_SWING[spec.axis]} residual grows with the square of the swing rate "
            f"(k = {k:.3g} 1/rad): large swings decay faster than small ones, aerodynamic drag")


def _delay(spec, series, seen):
    part = _DRIVE[spec.axis][0]
    return (f"the {part} responds to the command {1000 * spec.values['delay_s']:.0f} ms late, "
            f"with the response's shape unchanged: a transport delay in the drive")


def _lag(spec, series, seen):
    part = _DRIVE[spec.axis][0]
    return (f"the {part}'s acceleration rises over {1000 * spec.values['tau_s']:.0f} ms after a "
            f"command step instead of at once: a first-order lag of the drive")


def _saturation(spec, series, seen):
    part = _DRIVE[spec.axis][0]
    axis = 0 if spec.axis == "x" else 1
    level = spec.values["level_v"]
    share = float(np.mean(np.abs(series.u[:, axis]) > level))
    return (f"above {level:.2f} V the {part}'s push stops growing with the command "
            f"({100 * share:.0f} % of the samples are above): the amplifier clips")


def _offset(spec, series, seen):
    offset = spec.values["offset"]
    unit = "m" if spec.axis == "x" else "rad"
    return (f"the {spec.axis} measurement is shifted by a constant {offset:+.4g} {unit}: the "
            f"model's rest position and the measured one differ all the time (encoder "
            f"initialisation)")


def _cable(spec, series, seen):
    nominal = series.config.crane.cable_length_m
    real = nominal + spec.values["delta_m"]
    g = series.config.crane.gravity_ms2
    return (f"the swing period is {2 * math.pi * math.sqrt(real / g):.3f} s, not the nominal "
            f"{2 * math.pi * math.sqrt(nominal / g):.3f} s: the cable is {real:.3f} m long, not "
            f"{nominal:.3f} m")


def _backlash(spec, series, seen):
    return (f"after each reversal of the slewing command (where the model's error arises "
            f"{seen.concentration('reversal'):.1f}× as often as their share of time) the jib "
            f"coasts for a moment with no "
            f"drive torque: the gear has {1000 * spec.values['dead_band_rad']:.1f} mrad of play "
            f"that the motor must cross first (backlash)")


_SENTENCES = {
    "asymmetric_friction": _asymmetric, "stiction": _stiction, "stribeck_friction": _stribeck,
    "position_dependent_friction": _position, "rail_tilt": _tilt, "swing_damping": _damping,
    "swing_drag": _drag, "input_delay": _delay, "motor_lag": _lag,
    "voltage_saturation": _saturation, "sensor_offset": _offset, "cable_length": _cable,
    "backlash": _backlash,
}


def sentence(spec: EffectSpec, series, seen: Observed) -> str:
    """The evidence for a fitted effect, quoting the fit and, where it shows directly, what
    the data show of the model as it stands; effects without a sentence say their physics."""
    writer = _SENTENCES.get(spec.effect.name)
    return writer(spec, series, seen) if writer else spec.effect.physics


# Pairs that predict alike on ordinary closed-loop data, the experiment that separates them in
# words, and as the identification run that does it (POST /api/identify: an excitation shape of
# control/excitation.py): fn(axis, fitted values by effect name) -> request.
def _speed_passes(factors, default_speed):
    def request(axis, fitted):
        # about the fitted Stribeck speed where there is one: friction against speed is told
        # apart below, at and above it
        scale = fitted.get("stribeck_friction", {}).get("stribeck_speed") or default_speed[axis]
        speeds = sorted({round(min(max(f * scale, 0.001), 0.5), 4) for f in factors})
        return {"axes": [axis], "excitation": {"shape": "speed_sweep", "speeds": speeds}}
    return request


def _steps(axis, fitted):
    return {"axes": [axis], "excitation": {"shape": "steps",
                                           "size": 0.03 if axis == "x" else 0.05}}


def _swing_amplitudes(*amplitudes, **timing):
    def request(axis, fitted):
        return {"axes": ["x"], "excitation": {"shape": "swing_decay",
                                              "amplitudes_rad": list(amplitudes), **timing}}
    return request


_EXPERIMENTS = {
    frozenset({"rail_tilt", "asymmetric_friction"}): (
        "while the trolley keeps moving a tilt and direction-dependent friction add the same "
        "constant force; release the trolley at rest with the drive off (a tilt makes it drift "
        "or needs a holding voltage of one sign) or move at two constant speeds each way",
        _speed_passes((2.5, 5.0), {"x": 0.04, "gamma": 0.1})),
    frozenset({"stiction", "stribeck_friction"}): (
        "move at slow constant speeds, 0.5-4× the Stribeck speed, each way: Stribeck friction "
        "falls continuously over the Stribeck speed, stiction only at breakaway",
        _speed_passes((0.5, 1.0, 2.0, 4.0), {"x": 0.04, "gamma": 0.1})),
    frozenset({"motor_lag", "input_delay"}): (
        "step the voltage (reference steps, rich in high frequencies): a delay shifts the "
        "response unchanged, a lag rounds its start", _steps),
    frozenset({"swing_damping", "swing_drag"}): (
        "let the load swing freely from a large amplitude, then from a small one: linear "
        "damping takes the same share of the swing each period at every amplitude, drag a "
        "larger share of a larger swing",
        # the large swing first: a 12-20 s run that began small never reached the large one
        # (the swing margin scales both down alike, to 60 % of swing_max_rad at most)
        _swing_amplitudes(0.3, 0.1, cycles=2, decay_s=5.0)),
    frozenset({"backlash", "input_delay"}): (
        "step the slewing reference back and forth from rest: a delay shifts every response "
        "by the same time, backlash lets the motor cross the play before the jib moves and "
        "the jib run on into it at each reversal", _steps),
    frozenset({"cable_length", "sensor_offset"}): (
        "measure the free swing period at rest: only the cable length changes it",
        _swing_amplitudes(0.15)),
}


def _names(label_a: str, label_b: str) -> frozenset:
    return frozenset({label_a.split(":")[0], label_b.split(":")[0]})


def tell_apart(label_a: str, label_b: str) -> str:
    known = _EXPERIMENTS.get(_names(label_a, label_b))
    return known[0] if known else (f"{label_a} and {label_b} predict alike on this recording: "
                                   "record the regime where they differ (rest, slow motion, "
                                   "another amplitude)")


def separating_request(label_a: str, label_b: str, fitted: dict | None = None) -> dict:
    """The identification run (a POST /api/identify body) that tells `label_a` from `label_b`:
    the shape their pair needs on the drive they act on (swing effects: the trolley), or
    the paper's excitation of that drive where no shape is known. `fitted`: label -> the
    fitted values of each candidate (a Stribeck speed sets the passes' speeds)."""
    axis = next((label.split(":")[1] for label in (label_a, label_b)
                 if label.split(":")[1:] and label.split(":")[1] in ("x", "gamma")), "x")
    by_effect = {label.split(":")[0]: values for label, values in (fitted or {}).items()
                 if label in (label_a, label_b)}
    known = _EXPERIMENTS.get(_names(label_a, label_b))
    return known[1](axis, by_effect) if known else {"axes": [axis]}
