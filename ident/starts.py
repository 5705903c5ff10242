"""Physical starting values read off the residual, for effects whose fit has local minima.

A friction bump along the travel is the one such effect in the vocabulary: its place enters
nonlinearly, and a bump started far from the tight spot can fit the tail of a wide bump
instead. The residual drive force against position shows the spot directly.
"""

from __future__ import annotations

import numpy as np

from antiswing.ident.objective import Free
from antiswing.ident.predict import STANDSTILL
from antiswing.ident.residuals import binned, equation_residuals
from antiswing.ident.series import Series
from antiswing.sim.crane_model import CraneModel

BUMP_BINS = 16


def _bump(series: Series, base: CraneModel, axis: str, residual: np.ndarray) -> dict:
    c = 0 if axis == "x" else 1
    moving = np.abs(series.yd[:, c]) > STANDSTILL
    if moving.sum() < 2 * BUMP_BINS:
        return {}  # the drive hardly moved: no friction curve to read, keep the plain start
    # friction opposes motion: the residual force times −sign(v) is the missing friction
    missing = -residual[moving, c] * np.sign(series.yd[moving, c])
    curve = binned(series.y[moving, c], missing, BUMP_BINS)
    at, level = np.array(curve["at"]), np.array(curve["mean"])
    level = level - np.median(level)
    peak = int(np.argmax(level))
    above = at[level > 0.5 * level[peak]]
    width = max(0.5 * (above.max() - above.min()), np.diff(at).min(initial=0.01), 0.01)
    return {"bump_v": float(level[peak]), "position": float(at[peak]), "width": float(width)}


_HINTS = {"position_dependent_friction": _bump}


def physical_starts(series: Series, base: CraneModel, free: Free) -> list[np.ndarray]:
    """Starting vectors θ from the residual for the effects that have a hint (may be empty)."""
    if not any(spec.effect.name in _HINTS for spec in free.specs):
        return []
    residual = equation_residuals(series, base)
    values = []
    for spec in free.specs:
        hint = _HINTS.get(spec.effect.name)
        guess = hint(series, base, spec.axis, residual) if hint else {}
        for param in spec.effect.params:
            value = guess.get(param.name, spec.values[param.name])
            values.append(float(np.clip(value, param.low, param.high)))
    return [np.array(values)]
