"""Request bodies of the daemon's REST API: every number finite and in range, nothing coerced.

Models are strict (a string is not a number, `true` is not 1) and forbid unknown keys (a typo
such as `x_mm` is an error, not a silently ignored field). Ranges here are the sanity bounds of
a laboratory crane; the soft travel limits of the config are checked when a motion is planned.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,120}$"


def bounded(low: float, high: float, doc: str, *, exclusive_low: bool = False):
    limits = {"gt": low} if exclusive_low else {"ge": low}
    return Annotated[float, Field(allow_inf_nan=False, le=high, description=doc, **limits)]


class Body(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid")


RecordName = Annotated[str, Field(pattern=NAME_PATTERN, description="recording name (no suffix)")]


class ManeuverBody(Body):
    """A point-to-point move of the paper (30), relative to where the crane stands. Timing is
    either `dt_s` + `tf_s` (Δt, tf of eqs. 43-44, both axes) or `vmax_*` + `amax_*` per axis;
    the default is the paper's Δt = T/2 with tf = T (translation) or 2T (rotation)."""

    kind: Literal["translate", "rotate", "combined"]
    x_m: bounded(-10.0, 10.0, "trolley distance Z_x [m]") | None = None
    gamma_rad: bounded(-2 * math.pi, 2 * math.pi, "slew angle Z_gamma [rad]") | None = None
    dt_s: bounded(0.0, 60.0, "acceleration time Δt [s]", exclusive_low=True) | None = None
    tf_s: bounded(0.0, 120.0, "final time tf [s]", exclusive_low=True) | None = None
    vmax_x: bounded(0.0, 5.0, "trolley speed limit [m/s]", exclusive_low=True) | None = None
    amax_x: bounded(0.0, 50.0, "trolley acceleration [m/s²]", exclusive_low=True) | None = None
    vmax_gamma: bounded(0.0, 5.0, "slew rate limit [rad/s]", exclusive_low=True) | None = None
    amax_gamma: bounded(0.0, 50.0, "slew acceleration [rad/s²]",
                        exclusive_low=True) | None = None
    settle_s: bounded(0.0, 120.0, "time recorded after arrival [s] (default 3T)") | None = None
    record: RecordName | None = None


class IdentifyBody(Body):
    """A PD-stabilised run on the paper's persistently exciting references (39), (41)."""

    axes: list[Literal["x", "gamma"]] = Field(default_factory=lambda: ["x"], min_length=1,
                                              max_length=2)
    duration_s: bounded(1.0, 600.0, "duration [s]") = 24.0
    record: RecordName | None = None


class JogBody(Body):
    """Move at a rate for `hold_s`; send again before it runs out to keep moving."""

    x_dot: bounded(-0.5, 0.5, "trolley rate [m/s]") = 0.0
    gamma_dot: bounded(-1.0, 1.0, "slew rate [rad/s]") = 0.0
    hold_s: bounded(0.0, 1.0, "how long this rate holds [s]", exclusive_low=True) = 0.3


class StopBody(Body):
    kind: Literal["emergency", "protective"] = "emergency"
    reason: Annotated[str, Field(max_length=200)] = "operator"


# A controller parameter: a number, a switch (friction_compensation) or a fuzzy rule table.
ParamValue = Union[Annotated[float, Field(allow_inf_nan=False)], bool,
                   Annotated[list[Annotated[list[Annotated[str, Field(max_length=4)]],
                                            Field(max_length=7)]], Field(max_length=7)]]


class ControllerBody(Body):
    """A controller of daemon/controllers.py by name, with its parameters (docs/controllers.md)."""

    name: Annotated[str, Field(min_length=1, max_length=40)]
    params: dict[Annotated[str, Field(max_length=40)], ParamValue] = Field(
        default_factory=dict, max_length=32)


class CraneBody(Body):
    """Crane parameters that change between runs in the lab."""

    cable_length_m: bounded(0.05, 50.0, "cable length L [m]") | None = None
    load_mass_kg: bounded(0.0, 1.0e4, "load mass m [kg]", exclusive_low=True) | None = None


class RecordBody(Body):
    name: RecordName | None = None
    notes: Annotated[str, Field(max_length=2000)] | None = None


class LeaseBody(Body):
    client: Annotated[str, Field(min_length=1, max_length=80)]
    ttl_s: bounded(1.0, 3600.0, "seconds without a command before the lease lapses") = 30.0


class WorkbenchBody(Body):
    """A model workbench operation on a recording (docs/workbench.md)."""

    model: Annotated[str, Field(max_length=500, description="effects NAME[:AXIS],…")] = ""
    horizon_s: bounded(0.0, 600.0, "prediction horizon [s]", exclusive_low=True) = 1.0


class FrictionBody(Body):
    """The paper's least-squares friction estimate (23)-(25) on one drive of a recording."""

    axis: Literal["x", "gamma"] = "x"
    zero_band: bounded(0.0, 10.0, "velocity band left out [m/s or rad/s]",
                       exclusive_low=True) | None = None
