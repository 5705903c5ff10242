"""Sensor terms: `sensor:CHANNEL:EXPRESSION[; NAME=START[LOW,HIGH]; …]`, a reading that is not
the truth.

A force term (`term:`, ident/terms.py) adds physics to an equation of motion. A sensor term
says what a sensor makes of the true state instead: the CHANNEL reading equals EXPRESSION
evaluated on the true positions x, gamma, phi, theta (`sensor:phi:(1+k)*phi` for a swing
encoder whose scale is off by k, `sensor:x:x + c*sin(2*pi*x/w)` for an eccentric encoder
wheel). A reading's error is no force: put as one, a swing encoder reading 10 % high was
proposed as a φ torque following the trolley's acceleration and left 4.7× the noise floor, as
no force makes the swing's amplitude wrong without changing its period.

The formula is read, checked and compiled as a force term's (the same syntax, refusals and
stack machine, sim/terms_kernel.evaluate_rows); it may read the positions only, and must read
its own channel's (what the reading is made of). The prediction maps each window's simulated
true state through the reading (the `adjust_measurement` hook, as a sensor offset does), and
each window restarts from the true state the readings say: `true_readings` inverts the whole
measurement path (offsets included) by Newton's method on the readings, and the rates and
accelerations through its Jacobian (exact for a scale or an offset, first order otherwise).
Its parameters are then fitted, given standard errors, laddered and plotted like an effect's.
"""

from __future__ import annotations

import re

import numpy as np

from antiswing.errors import InputError
from antiswing.ident import terms
from antiswing.sim.effects.base import CHANNELS, Effect
from antiswing.sim.terms_kernel import VARIABLES, evaluate_rows

PREFIX = "sensor:"
NEWTON_STEPS = 8          # a scale or an offset takes one; a gently curved reading two or three
NEWTON_TOL = 1e-12        # in the readings' units (rad, m)
DIFF_STEP = 1e-6          # relative finite-difference step of the Jacobian
# a proposed reading scale (1 + k) may lie between a tenth and five times the truth
SCALE_BOUNDS = (-0.9, 4.0)
SINGULAR = 1e-9           # |det J| below this: the reading no longer tells the truth apart


class SensorTerm(Effect):
    """A user sensor term: the `channel` reading as a formula of the true positions."""

    smooth = True   # a formula: fitted with fine finite differences (fitting.py)

    def __init__(self, channel: str, text: str, expr, params):
        self.channel, self.text, self.expr = channel, text, expr
        self.column = CHANNELS.index(channel)
        self.name = f"{PREFIX}{channel}:{text}"
        self.axes = ()
        self.params = params
        self.physics = (f"user sensor term: the {channel} reading is {text}, of the true "
                        "positions")
        self.program = []
        terms.emit(expr, self.program)

    def adjust_measurement(self, measured, axis, values):
        rows = np.ascontiguousarray(measured.reshape(-1, 4), dtype=float)
        out = np.empty(len(rows))
        evaluate_rows(np.array(terms.program_code(self.program, values)), len(self.program),
                      rows, out)
        measured[..., self.column] = out.reshape(measured.shape[:-1])


def parse_sensor(text: str):
    """The effect spec of one `sensor:CHANNEL:EXPRESSION[; …]` at its starting values; a
    mistake is an InputError of one line naming where it is."""
    channel, formula, expr, params = terms.parse_parts(text, PREFIX, CHANNELS)
    label = f"{PREFIX}{channel}:{formula}"
    for symbol in sorted(expr.free_symbols, key=lambda s: s.name):
        if symbol.name in VARIABLES and symbol.name not in CHANNELS:
            at = re.search(rf"\b{re.escape(symbol.name)}\b", formula)
            raise InputError(f"{label}: a reading is made of the positions "
                             f"({', '.join(CHANNELS)}), not {symbol.name}, at character "
                             f"{at.start() + 1 if at else 1} of the expression")
    if channel not in {s.name for s in expr.free_symbols}:
        raise InputError(f"{label}: the expression must contain {channel}, the true value the "
                         f"{channel} reading is made of")
    return terms.compiled(SensorTerm, PREFIX, channel, formula, expr, params)


def has_sensor_terms(model) -> bool:
    return any(isinstance(spec.effect, SensorTerm) for spec in model.effects)


def _jacobian(model, q: np.ndarray, m: np.ndarray) -> np.ndarray:
    """(n, 4, 4) ∂reading_i/∂q_j of the measurement path, forward differences."""
    J = np.empty((len(q), 4, 4))
    for j in range(4):
        h = DIFF_STEP * np.maximum(1.0, np.abs(q[:, j]))
        shifted = q.copy()
        shifted[:, j] += h
        J[:, :, j] = (model.measure(shifted) - m) / h[:, None]
    # a reading that no longer tells the truth apart (a trial scale of zero): keep the readings
    bad = ~np.isfinite(J).all(axis=(1, 2))
    bad[~bad] = np.abs(np.linalg.det(J[~bad])) < SINGULAR
    J[bad] = np.eye(4)
    return J


def true_readings(model, y: np.ndarray, *rates: np.ndarray) -> tuple[np.ndarray, ...]:
    """(true positions, and each of `rates` (n, 4) as true rates) from readings y (n, 4)
    through the model's measurement path inverted. Without a sensor term the path is the
    offsets (model.measure of zero) and the rates pass as they are."""
    if not has_sensor_terms(model):
        return (y - model.measure(np.zeros((1, 4)))[0], *rates)
    q = np.array(y, dtype=float)
    for _ in range(NEWTON_STEPS):
        m = model.measure(q)
        step = np.linalg.solve(_jacobian(model, q, m), (y - m)[..., None])[..., 0]
        step = np.where(np.isfinite(step), step, 0.0)
        q += step
        if np.abs(step).max(initial=0.0) <= NEWTON_TOL:
            break
    J = _jacobian(model, q, model.measure(q))
    return (q, *(np.linalg.solve(J, r[..., None])[..., 0] for r in rates))


def true_accelerations(series, model, at: np.ndarray | None = None) -> np.ndarray:
    """(n, 4) the accelerations the readings say (samples `at`, default all): the measured
    ones through the inverted measurement path."""
    at = np.arange(len(series)) if at is None else at
    if not has_sensor_terms(model):
        return series.ydd[at]
    return true_readings(model, series.y[at], series.ydd[at])[1]


def scale_term(channel: str, gain: float) -> str:
    """The `sensor:` string of a reading (1 + k) times the truth, k starting at `gain`."""
    low, high = SCALE_BOUNDS
    k = min(max(gain, low), high)
    return f"{PREFIX}{channel}:(1 + k)*{channel}; k={k:.6g}[{low:g},{high:g}]"
