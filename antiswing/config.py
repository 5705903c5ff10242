"""The crane parameter file of docs/formats.md §1: load, validate, save.

Every value is read and range-checked here, once; unknown keys are errors with the key's name
(and a hint when the key looks like a known one in other units), never silently ignored.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
from pathlib import Path
from typing import Any

from antiswing.errors import ConfigError
from antiswing.files import parse_json, read_regular

GRAVITY = 9.81

# name: (minimum, maximum, unit, default or None when required). Bounds are inclusive unless
# the minimum is exclusive (listed in _EXCLUSIVE_MIN): a cable of length 0 is not a crane.
CRANE_FIELDS: dict[str, tuple[float, float, str, float | None]] = {
    "cable_length_m": (0.0, 50.0, "m", None),
    "load_mass_kg": (0.0, 1.0e4, "kg", None),
    "trolley_mass_kg": (0.0, 1.0e4, "kg", None),
    "jib_inertia_kgm2": (0.0, 1.0e6, "kg m^2", None),
    "motor_gain_x": (0.0, 1.0e3, "m/s^2/V", None),
    "motor_gain_gamma": (0.0, 1.0e3, "rad/s^2/V", None),
    "voltage_limit_v": (0.0, 1.0e3, "V", None),
    "gravity_ms2": (0.0, 30.0, "m/s^2", GRAVITY),
}
_EXCLUSIVE_MIN = {"cable_length_m", "load_mass_kg", "trolley_mass_kg", "jib_inertia_kgm2",
                  "motor_gain_x", "motor_gain_gamma", "voltage_limit_v", "gravity_ms2"}

FRICTION_FIELDS: dict[str, tuple[float, float, str, float | None]] = {
    "coulomb_v": (0.0, 1.0e3, "V", None),
    "viscous_vs": (0.0, 1.0e4, "V s/m or V s/rad", None),
    "coulomb_pos_v": (0.0, 1.0e3, "V", math.nan),
    "coulomb_neg_v": (0.0, 1.0e3, "V", math.nan),
    "viscous_pos_vs": (0.0, 1.0e4, "V s/m or V s/rad", math.nan),
    "viscous_neg_vs": (0.0, 1.0e4, "V s/m or V s/rad", math.nan),
    "stiction_v": (0.0, 1.0e3, "V", math.nan),
    "stiction_pos_v": (0.0, 1.0e3, "V", math.nan),
    "stiction_neg_v": (0.0, 1.0e3, "V", math.nan),
    "zero_band": (1.0e-9, 1.0, "m/s or rad/s", 1.0e-4),
}

# Soft travel limits (an extension of §1): the daemon refuses motion that would leave them.
LIMIT_FIELDS: dict[str, tuple[float, float, str, float | None]] = {
    "x_min_m": (-100.0, 100.0, "m", 0.05),
    "x_max_m": (-100.0, 100.0, "m", 1.20),
    "gamma_min_rad": (-20.0, 20.0, "rad", -math.pi),
    "gamma_max_rad": (-20.0, 20.0, "rad", math.pi),
    "swing_max_rad": (0.0, 1.5, "rad", 0.5),
}

_TOP_LEVEL = {"crane", "friction", "limits", "effects", "recording"}
_AXES = ("x", "gamma")


@dataclasses.dataclass(frozen=True)
class AxisFriction:
    """Friction of one drive, in the volts that cancel it (paper eq. 18)."""

    coulomb_v: float
    viscous_vs: float
    coulomb_pos_v: float = math.nan
    coulomb_neg_v: float = math.nan
    viscous_pos_vs: float = math.nan
    viscous_neg_vs: float = math.nan
    stiction_v: float = math.nan
    stiction_pos_v: float = math.nan
    stiction_neg_v: float = math.nan
    zero_band: float = 1.0e-4

    def _or(self, value: float, fallback: float) -> float:
        return fallback if math.isnan(value) else value

    @property
    def c_pos(self) -> float:
        """Coulomb level [V] while moving in the positive direction."""
        return self._or(self.coulomb_pos_v, self.coulomb_v)

    @property
    def c_neg(self) -> float:
        """Coulomb level [V] (a magnitude) while moving in the negative direction."""
        return self._or(self.coulomb_neg_v, self.coulomb_v)

    @property
    def b_pos(self) -> float:
        return self._or(self.viscous_pos_vs, self.viscous_vs)

    @property
    def b_neg(self) -> float:
        return self._or(self.viscous_neg_vs, self.viscous_vs)

    @property
    def s_pos(self) -> float:
        """Breakaway level [V] for motion starting in the positive direction."""
        return self._or(self.stiction_pos_v, self._or(self.stiction_v, self.c_pos))

    @property
    def s_neg(self) -> float:
        return self._or(self.stiction_neg_v, self._or(self.stiction_v, self.c_neg))

    def to_dict(self) -> dict[str, float]:
        out = {"coulomb_v": self.coulomb_v, "viscous_vs": self.viscous_vs}
        for field in dataclasses.fields(self)[2:]:
            value = getattr(self, field.name)
            if not (isinstance(value, float) and math.isnan(value)):
                out[field.name] = value
        if out.get("zero_band") == 1.0e-4:
            del out["zero_band"]
        return out


@dataclasses.dataclass(frozen=True)
class Crane:
    """Rigid-body parameters of the crane (docs/formats.md §1 `crane`)."""

    cable_length_m: float
    load_mass_kg: float
    trolley_mass_kg: float
    jib_inertia_kgm2: float
    motor_gain_x: float
    motor_gain_gamma: float
    voltage_limit_v: float
    gravity_ms2: float = GRAVITY

    @property
    def swing_period_s(self) -> float:
        """Small-swing period T = 2π√(L/g)."""
        return 2.0 * math.pi * math.sqrt(self.cable_length_m / self.gravity_ms2)

    def to_dict(self) -> dict[str, float]:
        out = dataclasses.asdict(self)
        if out["gravity_ms2"] == GRAVITY:
            del out["gravity_ms2"]
        return out


@dataclasses.dataclass(frozen=True)
class Limits:
    """Soft travel limits used by the daemon's safety layer."""

    x_min_m: float = 0.05
    x_max_m: float = 1.20
    gamma_min_rad: float = -math.pi
    gamma_max_rad: float = math.pi
    swing_max_rad: float = 0.5


@dataclasses.dataclass(frozen=True)
class CraneConfig:
    """A whole parameter file: crane, friction per axis, soft limits, optional plant effects."""

    crane: Crane
    friction_x: AxisFriction
    friction_gamma: AxisFriction
    limits: Limits = Limits()
    effects: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)
    recording: dict[str, Any] = dataclasses.field(default_factory=dict)

    def friction(self, axis: str) -> AxisFriction:
        return {"x": self.friction_x, "gamma": self.friction_gamma}[axis]

    def replace_crane(self, **changes: float) -> "CraneConfig":
        """A copy with some crane fields changed (validated like a file would be)."""
        data = self.to_dict()
        data["crane"].update(changes)
        return config_from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "crane": self.crane.to_dict(),
            "friction": {"x": self.friction_x.to_dict(), "gamma": self.friction_gamma.to_dict()},
        }
        if self.limits != Limits():
            out["limits"] = dataclasses.asdict(self.limits)
        if self.effects:
            out["effects"] = {k: dict(v) for k, v in self.effects.items()}
        if self.recording:
            out["recording"] = dict(self.recording)
        return out


def _unknown_key_message(where: str, key: str, known: dict[str, Any]) -> str:
    message = f"unknown key {where}.{key}"
    stem = key.rsplit("_", 1)[0]
    hints = [k for k in known if k.rsplit("_", 1)[0] == stem and k != key]
    hints = hints or difflib.get_close_matches(key, list(known), n=1)
    if hints:
        unit = known[hints[0]][2] if isinstance(known[hints[0]], tuple) else ""
        message += f" (did you mean {hints[0]!r}" + (f" in {unit}" if unit else "") + "?)"
    return message


def _number(where: str, value: Any, spec: tuple[float, float, str, float | None],
            exclusive_min: bool) -> float:
    low, high, unit, _ = spec
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where} must be a number in {unit}, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{where} must be finite, got {value}")
    below = value <= low if exclusive_min else value < low
    if below or value > high:
        bracket = "(" if exclusive_min else "["
        raise ConfigError(f"{where} = {value} {unit} is outside {bracket}{low}, {high}]")
    return value


def _section(where: str, data: Any, fields: dict[str, tuple[float, float, str, float | None]],
             exclusive: set[str] = frozenset()) -> dict[str, float]:
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a JSON object, got {type(data).__name__}")
    for key in data:
        if key not in fields:
            raise ConfigError(_unknown_key_message(where, key, fields))
    out: dict[str, float] = {}
    for key, spec in fields.items():
        if key in data:
            out[key] = _number(f"{where}.{key}", data[key], spec, key in exclusive)
        elif spec[3] is None:
            raise ConfigError(f"missing required key {where}.{key} [{spec[2]}]")
        else:
            out[key] = spec[3]
    return out


def _effects_section(data: Any) -> dict[str, dict[str, float]]:
    if not isinstance(data, dict):
        raise ConfigError("effects must be a JSON object of NAME[:AXIS] -> {param: value}")
    out = {}
    for name, values in data.items():
        if not isinstance(values, dict):
            raise ConfigError(f"effects.{name} must be a JSON object of parameters")
        for key, value in values.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ConfigError(f"effects.{name}.{key} must be a finite number, got {value!r}")
        out[str(name)] = {str(k): float(v) for k, v in values.items()}
    return out


def _check_breakaway(where: str, fr: AxisFriction) -> None:
    """A drive at rest holds at least as hard as it slides: breakaway ≥ Coulomb, per direction."""
    for direction, breakaway, coulomb in (("pos", fr.s_pos, fr.c_pos), ("neg", fr.s_neg, fr.c_neg)):
        if breakaway < coulomb:
            key = f"stiction_{direction}_v" if not math.isnan(
                getattr(fr, f"stiction_{direction}_v")) else "stiction_v"
            raise ConfigError(f"{where}.{key} = {breakaway} V is below the Coulomb level "
                              f"{coulomb} V of that direction (breakaway cannot be weaker than "
                              "sliding friction)")


def config_from_dict(data: Any) -> CraneConfig:
    """Validate a parsed parameter file and build the config; raises ConfigError naming the field."""
    if not isinstance(data, dict):
        raise ConfigError("parameter file must be a JSON object with 'crane' and 'friction'")
    for key in data:
        if key not in _TOP_LEVEL:
            raise ConfigError(_unknown_key_message("(top level)", key, dict.fromkeys(_TOP_LEVEL, "")))
    for key in ("crane", "friction"):
        if key not in data:
            raise ConfigError(f"missing required section {key!r}")
    crane = Crane(**_section("crane", data["crane"], CRANE_FIELDS, _EXCLUSIVE_MIN))
    friction = data["friction"]
    if not isinstance(friction, dict):
        raise ConfigError("friction must be a JSON object with 'x' and 'gamma'")
    for key in friction:
        if key not in _AXES:
            raise ConfigError(_unknown_key_message("friction", key, dict.fromkeys(_AXES, "")))
    axes = {}
    for axis in _AXES:
        if axis not in friction:
            raise ConfigError(f"missing required section friction.{axis}")
        axes[axis] = AxisFriction(**_section(f"friction.{axis}", friction[axis], FRICTION_FIELDS))
        _check_breakaway(f"friction.{axis}", axes[axis])
    limits = Limits(**_section("limits", data.get("limits", {}), LIMIT_FIELDS))
    if limits.x_min_m >= limits.x_max_m:
        raise ConfigError(f"limits.x_min_m ({limits.x_min_m}) must be below limits.x_max_m")
    if limits.gamma_min_rad >= limits.gamma_max_rad:
        raise ConfigError("limits.gamma_min_rad must be below limits.gamma_max_rad")
    recording = data.get("recording", {})
    if not isinstance(recording, dict):
        raise ConfigError("recording must be a JSON object")
    return CraneConfig(crane, axes["x"], axes["gamma"], limits,
                       _effects_section(data.get("effects", {})), dict(recording))


def loads_config(text: str, source: str = "<string>") -> CraneConfig:
    try:
        # NaN and Infinity parse (Python's json allows them) so that the range check below
        # refuses them with the field's name
        data = parse_json(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{source}: not valid JSON: {exc.msg} at line {exc.lineno} "
                          f"column {exc.colno}") from exc
    try:
        return config_from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def load_config(path: str | Path) -> CraneConfig:
    """Read and validate a parameter file (docs/formats.md §1)."""
    path = Path(path)
    try:
        raw = read_regular(path)
    except OSError as exc:
        raise ConfigError(f"cannot read parameter file {path}: {exc.strerror}") from exc
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ConfigError(f"{path} line {line}: not UTF-8 text") from exc
    return loads_config(text, str(path))


def save_config(config: CraneConfig, path: str | Path) -> None:
    """Write a parameter file atomically (a crash never leaves half a file)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(config.to_dict(), indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)


def paper_config() -> CraneConfig:
    """The lab crane of docs/formats.md §1 with the paper's identified friction (40), (42)."""
    return config_from_dict({
        "crane": {"cable_length_m": 0.9, "load_mass_kg": 0.6, "trolley_mass_kg": 2.0,
                  "jib_inertia_kgm2": 1.2, "motor_gain_x": 1.0, "motor_gain_gamma": 0.6,
                  "voltage_limit_v": 10.0},
        "friction": {
            "x": {"coulomb_v": 0.9, "viscous_vs": 1.5, "coulomb_pos_v": 0.9,
                  "coulomb_neg_v": 1.2, "viscous_pos_vs": 1.5, "viscous_neg_vs": 6.0,
                  "stiction_pos_v": 1.0, "stiction_neg_v": 1.2},
            "gamma": {"coulomb_v": 0.7, "viscous_vs": 1.5, "coulomb_pos_v": 0.7,
                      "coulomb_neg_v": 0.6, "viscous_pos_vs": 1.5, "viscous_neg_vs": 0.05,
                      "stiction_pos_v": 0.7, "stiction_neg_v": 0.6},
        },
    })


def default_config() -> CraneConfig:
    """The example parameter file of docs/formats.md §1 verbatim (symmetric friction)."""
    return config_from_dict({
        "crane": {"cable_length_m": 0.9, "load_mass_kg": 0.6, "trolley_mass_kg": 2.0,
                  "jib_inertia_kgm2": 1.2, "motor_gain_x": 1.0, "motor_gain_gamma": 0.6,
                  "voltage_limit_v": 10.0},
        "friction": {"x": {"coulomb_v": 0.9, "viscous_vs": 1.5},
                     "gamma": {"coulomb_v": 1.17, "viscous_vs": 0.083}},
    })
