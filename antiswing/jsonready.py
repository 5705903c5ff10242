"""Making results JSON-ready: numpy scalars to Python numbers, NaN and ±inf to null."""

from __future__ import annotations

import math

import numpy as np


def json_ready(value):
    """A copy of nested dicts/lists with numpy scalars as floats/ints and non-finite floats as
    None (JSON has no NaN: an undetermined value, e.g. a standard error, is reported as null)."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value
