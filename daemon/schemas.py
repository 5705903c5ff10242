"""Request bodies of the daemon's REST API: every number finite and in range, nothing coerced.

Models are strict (a string is not a number, `true` is not 1) and forbid unknown keys (a typo
such as `x_mm` is an error, not a silently ignored field). Ranges here are the sanity bounds of
a laboratory crane; the soft travel limits of the config are checked when a motion is planned.
Free text a client sends (a stop reason, a lease's client name) is bounded in length and has its
control characters escaped: it reaches log lines and the status, where a newline or a NUL
would forge or break a line.

A body is read only after the route's guard has accepted the token (`parsed`): FastAPI reads
body parameters before it runs any dependency, so an anonymous client could make the daemon
parse whatever it sends before being told 401.
"""

from __future__ import annotations

import inspect
import math
from typing import Annotated, Any, Literal

from fastapi import Depends, Request
from fastapi.exceptions import RequestValidationError
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError
from starlette.requests import ClientDisconnect

from antiswing.control import excitation
from antiswing.errors import InputError
from antiswing.recording import NAME_PATTERN



def bounded(low: float, high: float, doc: str, *, exclusive_low: bool = False):
    limits = {"gt": low} if exclusive_low else {"ge": low}
    return Annotated[float, Field(allow_inf_nan=False, le=high, description=doc, **limits)]


def printable(text: str, keep: str = "") -> str:
    """`text` with every non-printable character (newline, NUL, U+2028 …) but those in `keep`
    written as its escape (`\\n`, `\\x00`, `\\u2028`): one client string, one line."""
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() or ch in keep
                   else ch.encode("unicode_escape").decode("ascii") for ch in text)


def client_text(max_length: int, min_length: int = 0, keep: str = ""):
    """A client's free text: at most `max_length` characters as sent, control characters
    escaped (see `printable`)."""
    return Annotated[str, Field(min_length=min_length, max_length=max_length),
                     AfterValidator(lambda text: printable(text, keep))]


class Body(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid")


RecordName = Annotated[str, Field(pattern=f"^{NAME_PATTERN}$", description="recording name (no suffix)")]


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


def shape_default(shape: str, name: str):
    """The default of the shape function's argument `name` (control/excitation.py): one
    place for each default, which a request leaving the number out gets there too."""
    default = inspect.signature(excitation.SHAPES[shape]).parameters[name].default
    return list(default) if isinstance(default, tuple) else default


class PaperExcitation(Body):
    """The paper's references (39), (41)."""

    shape: Literal["paper"]


class SpeedSweepExcitation(Body):
    """Constant-speed passes out and back at each speed (friction against speed)."""

    shape: Literal["speed_sweep"]
    speeds: list[bounded(0.0, 1.0, "pass speed [m/s or rad/s]", exclusive_low=True)] = Field(
        min_length=1, max_length=12)
    pass_s: bounded(0.2, 20.0, "time at each speed, each way [s]") = shape_default(
        "speed_sweep", "pass_s")


class StepsExcitation(Body):
    """Reference steps of ±size held for random dwells (a drive's step response)."""

    shape: Literal["steps"]
    size: bounded(0.0, 0.2, "step size [m or rad]", exclusive_low=True) = shape_default(
        "steps", "size")
    dwell_s: Annotated[list[bounded(0.1, 5.0, "dwell [s]")],
                       Field(min_length=2, max_length=2)] = shape_default("steps", "dwell_s")
    count: Annotated[int, Field(ge=2, le=400)] = shape_default("steps", "count")
    seed: Annotated[int, Field(ge=0, le=2 ** 31)] = shape_default("steps", "seed")


class SwingDecayExcitation(Body):
    """Resonant swing-ups to each amplitude, each followed by a free decay."""

    shape: Literal["swing_decay"]
    amplitudes_rad: list[bounded(0.0, 1.0, "swing amplitude [rad]", exclusive_low=True)] = \
        Field(min_length=1, max_length=6)
    cycles: Annotated[int, Field(ge=1, le=20)] = shape_default("swing_decay", "cycles")
    decay_s: bounded(1.0, 60.0, "free decay after each swing-up [s]") = shape_default(
        "swing_decay", "decay_s")


Excitation = Annotated[PaperExcitation | SpeedSweepExcitation | StepsExcitation
                       | SwingDecayExcitation, Field(discriminator="shape")]


class IdentifyBody(Body):
    """A PD-stabilised run on the paper's persistently exciting references (39), (41), or on
    one of the shapes that tell look-alike effects apart (one axis). Its amplitude is scaled
    down where needed so the load's predicted swing stays inside a margin of the limit."""

    axes: list[Literal["x", "gamma"]] = Field(default_factory=lambda: ["x"], min_length=1,
                                              max_length=2)
    duration_s: bounded(1.0, 600.0, "duration [s] (default: 24 s, a shape's own length)"
                        ) | None = None
    excitation: Excitation | None = None
    record: RecordName | None = None


class JogBody(Body):
    """Move at a rate for `hold_s`; send again before it runs out to keep moving."""

    x_dot: bounded(-0.5, 0.5, "trolley rate [m/s]") = 0.0
    gamma_dot: bounded(-1.0, 1.0, "slew rate [rad/s]") = 0.0
    hold_s: bounded(0.0, 1.0, "how long this rate holds [s]", exclusive_low=True) = 0.3


class StopBody(Body):
    kind: Literal["emergency", "protective"] = "emergency"
    reason: client_text(200) = "operator"


class CraneBody(Body):
    """Crane parameters that change between runs in the lab."""

    cable_length_m: bounded(0.05, 50.0, "cable length L [m]") | None = None
    load_mass_kg: bounded(0.0, 1.0e4, "load mass m [kg]", exclusive_low=True) | None = None


class RecordBody(Body):
    name: RecordName | None = None
    notes: client_text(2000, keep="\n\t") | None = None      # several lines are fine


class LeaseBody(Body):
    client: client_text(80, min_length=1)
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


def parsed(model: type[BaseModel], optional: bool = False):
    """A dependency giving the request's body as `model`, read when it is resolved: list it
    after the route's guard (dependencies run in order) and the token is checked first.
    pydantic's own JSON parser reads it: invalid UTF-8, deep nesting, integers of thousands of
    digits are refusals like any other (the json module raised past FastAPI's handlers).
    `optional`: an empty body is the model's defaults."""

    async def body(request: Request) -> BaseModel:
        try:
            raw = await request.body()
        except ClientDisconnect:    # nobody will read the answer; no traceback in the log
            raise InputError("body: the client left before sending all of it") from None
        if optional and not raw.strip():
            return model()
        try:
            return model.model_validate_json(raw)
        except ValidationError as exc:
            refine = getattr(model, "refine_errors", None)   # a model that words its own
            errors = refine(exc) if refine else \
                exc.errors(include_url=False, include_context=False, include_input=False)
            raise RequestValidationError([{**e, "loc": ("body", *e["loc"])} for e in errors]) \
                from None

    return Depends(body)


def openapi_body(model: type[BaseModel], required: bool = True) -> dict:
    """The `openapi_extra` that documents a body read by `parsed` (FastAPI cannot see it)."""
    return {"requestBody": {"required": required, "content": {
        "application/json": {"schema": inlined(model.model_json_schema())}}}}


def inlined(schema: dict) -> dict:
    """A JSON schema with its `$defs` written out where they are referred to: a body schema
    sits inside the OpenAPI document, where `#/$defs/…` would point at the document's root.
    A discriminator keeps its property only: its mapping names those `$defs` (each member
    still says its tag as a `const`). The body models are not recursive."""
    defs = schema.get("$defs", {})

    def resolve(node: Any) -> Any:
        if isinstance(node, dict):
            ref = node.get("$ref", "")
            if ref.startswith("#/$defs/"):
                return resolve({**defs[ref.removeprefix("#/$defs/")],
                                **{k: v for k, v in node.items() if k != "$ref"}})
            out = {k: resolve(v) for k, v in node.items() if k != "$defs"}
            if isinstance(out.get("discriminator"), dict):
                out["discriminator"] = {"propertyName": out["discriminator"]["propertyName"]}
            return out
        if isinstance(node, list):
            return [resolve(item) for item in node]
        return node

    return resolve(schema)
