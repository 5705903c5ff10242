"""Turn a maneuver or identification request into a motion, refusing what cannot be done.

Everything is checked before anything moves: the timing must describe a bang-bang move that
exists (eq. 30), its acceleration must be within what the drive can give at the voltage limit,
every point the reference visits must be inside the soft travel limits, and at every point the
crane must be able to stop inside them at the protective stop's deceleration (a move that
brakes harder than that into a limit would trip the stopping-distance check of daemon/safety
halfway through its deceleration).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from antiswing.config import CraneConfig
from antiswing.control import excitation, swing_margin
from antiswing.control import paper_numbers as paper
from antiswing.control import trajectory
from antiswing.daemon.motion import Excitation, Maneuver
from antiswing.daemon.safety import Safety
from antiswing.errors import InfeasibleError, InputError

_AXIS_FIELD = {"x": "x_m", "gamma": "gamma_rad"}
_NEEDS = {"translate": ("x",), "rotate": ("gamma",), "combined": ("x", "gamma")}


def _profile(axis: str, req: Mapping[str, Any], start: float, period: float, a_limit: float):
    distance = req.get(_AXIS_FIELD[axis])
    vmax, amax = req.get(f"vmax_{axis}"), req.get(f"amax_{axis}")
    try:
        if vmax is not None or amax is not None:
            if vmax is None or amax is None:
                raise InputError(f"vmax_{axis} and amax_{axis} go together; give both or neither")
            if amax > a_limit:
                raise InfeasibleError(f"amax_{axis} = {amax:g} is above what the drive gives at "
                                      f"the voltage limit ({a_limit:.4g})")
            return trajectory.from_limits(distance, vmax, amax, start)
        dt_s, tf_s = req.get("dt_s"), req.get("tf_s")
        if (dt_s is None) != (tf_s is None):
            raise InputError("dt_s and tf_s go together; give both or neither")
        if dt_s is None:
            # the paper's (43)-(44), given in swing periods
            dt_s, tf_s = (k * period for k in paper.TIMING[axis])
        return trajectory.from_times(distance, dt_s, tf_s, start, a_limit=a_limit)
    except InfeasibleError as exc:
        raise InfeasibleError(f"{_AXIS_FIELD[axis]}: {exc}") from None


def plan_maneuver(req: Mapping[str, Any], x0: float, gamma0: float, config: CraneConfig,
                  safety: Safety) -> Maneuver:
    """A maneuver from the measured position (x0, γ0); raises naming the offending field."""
    kind = req["kind"]
    if kind not in _NEEDS:
        raise InputError(f"kind must be one of {', '.join(_NEEDS)}, got {kind!r}")
    crane = config.crane
    period = crane.swing_period_s
    req = dict(req)
    for axis in ("x", "gamma"):
        field = _AXIS_FIELD[axis]
        if axis in _NEEDS[kind] and req.get(field) is None:
            raise InputError(f"{field} is required for a {kind} maneuver")
        if axis not in _NEEDS[kind]:
            if req.get(field):
                raise InputError(f"{field} makes no sense for a {kind} maneuver")
            req[field] = 0.0
    limits = {"x": crane.motor_gain_x * crane.voltage_limit_v,
              "gamma": crane.motor_gain_gamma * crane.voltage_limit_v}
    px = _profile("x", req, x0, period, limits["x"])
    pg = _profile("gamma", req, gamma0, period, limits["gamma"])
    safety.check_travel(min(x0, px.end), max(x0, px.end), min(gamma0, pg.end),
                        max(gamma0, pg.end))
    for axis, profile, decel in zip(("x", "gamma"), (px, pg), safety.stop_decel):
        _check_room_to_stop(axis, profile, decel, safety)
    settle = req.get("settle_s")
    settle = 3.0 * period if settle is None else settle
    return Maneuver(kind, px, pg, settle_s=settle)


def _check_room_to_stop(axis: str, profile, decel: float, safety: Safety) -> None:
    """The farthest stop point of the reference is where it starts to brake, if it brakes harder
    than `decel`: end + v²/2 · (1/decel − 1/amax) beyond the end."""
    if not profile.distance or profile.a_max <= decel:
        return
    extra = profile.v_peak ** 2 / 2.0 * (1.0 / decel - 1.0 / profile.a_max)
    reach = profile.end + math.copysign(extra, profile.distance)
    x_min, x_max, g_min, g_max = safety.bounds()
    lo, hi, margin = (x_min, x_max, safety.margin_x) if axis == "x" else \
        (g_min, g_max, safety.margin_gamma)
    if not lo - margin <= reach <= hi + margin:
        raise InfeasibleError(
            f"{_AXIS_FIELD[axis]}: braking at {profile.a_max:.4g} into the soft limit leaves no "
            f"room for a protective stop at {decel:.4g} (from full speed it would stop at "
            f"{reach:.4f}, outside [{lo}, {hi}]): lower amax_{axis} or stop further from the "
            "limit")


def plan_identification(req: Mapping[str, Any], x0: float, gamma0: float, safety: Safety,
                        config: CraneConfig):
    """The excitation about the current position, refused if it leaves the limits: the
    paper's (39), (41) on the requested axes, or a shape of `excitation` (control/excitation)
    on the one axis requested. Its swing is designed afterwards (design_identification)."""
    axes = tuple(req.get("axes") or ("x",))
    for axis in axes:
        if axis not in ("x", "gamma"):
            raise InputError(f"axes: unknown axis {axis!r} (x, gamma)")
    duration = req.get("duration_s")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration_s must be positive, got {duration}")
    shape = req.get("excitation") or {"shape": "paper"}
    if shape["shape"] == "paper":
        motion = Excitation(x0, gamma0, duration or 24.0, axes)
    else:
        if len(axes) != 1:
            raise InputError(f"axes: a {shape['shape']} excitation moves one axis, got "
                             f"{', '.join(axes)}")
        motion = excitation.shaped(shape, axes[0], x0, gamma0, duration, config.crane)
    x_lo, x_hi, g_lo, g_hi = motion.extent()
    safety.check_travel(x_lo, x_hi, g_lo, g_hi, field_x="axes", field_gamma="axes")
    return motion


def design_identification(motion, config: CraneConfig, leftover_swing_rad: float
                          ) -> swing_margin.SwingDesign:
    """The planned excitation scaled so the load's predicted swing, with the swing left over
    now, stays within swing_margin.SWING_FRACTION of the limit (numpy over the whole run: off
    the control tick)."""
    return swing_margin.design(motion, config.crane, config.limits.swing_max_rad,
                               leftover_swing_rad)
