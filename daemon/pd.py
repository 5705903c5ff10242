"""The tracking PD of eq. (27) on x and γ: the daemon's built-in controller.

Used when daemon.controllers (the full controller library) is not installed. Rates are
estimated by backward differences of the measured positions, as the paper's 100 Hz
implementation does; the gains are the paper's critically damped Kp = 100, Kd = 2√Kp = 20.
"""

from __future__ import annotations

import math

from antiswing.errors import InputError

DEFAULTS = {"kp_x": 100.0, "kd_x": 20.0, "kp_gamma": 100.0, "kd_gamma": 20.0}


class TrackingPD:
    name = "pd"

    def __init__(self, config=None, **params: float) -> None:
        unknown = set(params) - set(DEFAULTS)
        if unknown:
            raise InputError(f"unknown pd parameter(s) {', '.join(sorted(unknown))} "
                             f"(known: {', '.join(DEFAULTS)})")
        self.params = {**DEFAULTS, **{k: float(v) for k, v in params.items()}}
        for key, value in self.params.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"pd parameter {key} must be finite and >= 0, got {value}")
        self.reset()

    def reset(self) -> None:
        self._last: tuple[float, float, float] | None = None

    def update(self, t: float, measurement, reference) -> tuple[float, float]:
        x, gamma = measurement.x, measurement.gamma
        x_dot = gamma_dot = 0.0
        if self._last is not None and t > self._last[0]:
            dt = t - self._last[0]
            x_dot, gamma_dot = (x - self._last[1]) / dt, (gamma - self._last[2]) / dt
        self._last = (t, x, gamma)
        p = self.params
        u_x = p["kp_x"] * (reference.x - x) + p["kd_x"] * (reference.x_dot - x_dot)
        u_gamma = p["kp_gamma"] * (reference.gamma - gamma) \
            + p["kd_gamma"] * (reference.gamma_dot - gamma_dot)
        return u_x, u_gamma


def make_controller(name: str, config=None, **params: float):
    """The controller registry the daemon uses when daemon.controllers is absent."""
    if name != TrackingPD.name:
        raise InputError(f"unknown controller {name!r} (available: pd)")
    return TrackingPD(config, **params)


CONTROLLERS = (TrackingPD.name,)
