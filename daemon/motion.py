"""Reference generators the loop follows: hold, maneuver, jog, excitation, protective stop.

A motion maps time since its start to a Reference (positions and rates of x and γ) and says
when it is finished. Motions are immutable once built except Jog, whose velocity the operator
renews; a jog that is not renewed within its `hold_s` stops by itself (a stale jog command must
never keep the crane moving).
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple


class Reference(NamedTuple):
    x: float
    gamma: float
    x_dot: float = 0.0
    gamma_dot: float = 0.0


class Hold:
    """Stay at a point."""

    kind = "hold"

    def __init__(self, x: float, gamma: float) -> None:
        self.point = Reference(x, gamma)

    def reference(self, t: float) -> Reference:
        return self.point

    def done(self, t: float) -> bool:
        return False


class Maneuver:
    """Follow one point-to-point profile per axis (control.trajectory.BangBang, starting at t = 0);
    finished `settle_s` after the slower axis arrives, so the recording holds the residual swing."""

    def __init__(self, kind: str, x, gamma, settle_s: float = 0.0) -> None:
        self.kind, self.x, self.gamma = kind, x, gamma
        self.duration = max(x.t_final, gamma.t_final)
        self.settle_s = settle_s

    def reference(self, t: float) -> Reference:
        (x, xd, _), (g, gd, _) = self.x.at(t), self.gamma.at(t)
        return Reference(x, g, xd, gd)

    def done(self, t: float) -> bool:
        return t >= self.duration + self.settle_s


class Excitation:
    """The paper's persistently exciting references (39), (41) about the starting point."""

    kind = "identification"

    def __init__(self, x0: float, gamma0: float, duration: float, axes: tuple[str, ...],
                 amplitude_x: float = 0.6, amplitude_gamma: float = 2.0) -> None:
        self.x0, self.gamma0, self.duration = x0, gamma0, duration
        self.ax = amplitude_x if "x" in axes else 0.0
        self.ag = amplitude_gamma if "gamma" in axes else 0.0

    @staticmethod
    def shape(t: float) -> tuple[float, float]:
        """−0.4 sin(2πt/3) + 0.3 sin(2πt/4) and its time derivative."""
        w3, w4 = 2 * math.pi / 3, 2 * math.pi / 4
        return (-0.4 * math.sin(w3 * t) + 0.3 * math.sin(w4 * t),
                -0.4 * w3 * math.cos(w3 * t) + 0.3 * w4 * math.cos(w4 * t))

    def reference(self, t: float) -> Reference:
        s, v = self.shape(min(t, self.duration))
        moving = t < self.duration
        return Reference(self.x0 + self.ax * s, self.gamma0 + self.ag * s,
                         self.ax * v * moving, self.ag * v * moving)

    def done(self, t: float) -> bool:
        return t >= self.duration

    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, gamma_min, gamma_max) the reference visits (the shape peaks at ±0.7)."""
        return (self.x0 - 0.7 * self.ax, self.x0 + 0.7 * self.ax,
                self.gamma0 - 0.7 * self.ag, self.gamma0 + 0.7 * self.ag)


class Jog:
    """Move at an operator-set rate; stops (holds) when not renewed within `hold_s`."""

    kind = "jog"

    def __init__(self, start: Reference, x_dot: float, gamma_dot: float, hold_s: float,
                 bounds: tuple[float, float, float, float]) -> None:
        self.x, self.gamma = start.x, start.gamma
        self.bounds = bounds
        self._t = 0.0
        self.x_dot = self.gamma_dot = self.expires = 0.0
        self.renew(x_dot, gamma_dot, hold_s, now=0.0)

    def renew(self, x_dot: float, gamma_dot: float, hold_s: float, now: float) -> None:
        self._advance(now)
        self.x_dot, self.gamma_dot, self.expires = x_dot, gamma_dot, now + hold_s

    def _advance(self, t: float) -> None:
        """Integrate the rate up to t; it counts only until the jog expires."""
        dt = max(0.0, min(t, self.expires) - self._t)
        self._t = max(self._t, t)
        x_min, x_max, g_min, g_max = self.bounds
        self.x = min(max(self.x + self.x_dot * dt, x_min), x_max)
        self.gamma = min(max(self.gamma + self.gamma_dot * dt, g_min), g_max)

    def reference(self, t: float) -> Reference:
        self._advance(t)
        moving = t < self.expires
        return Reference(self.x, self.gamma, self.x_dot if moving else 0.0,
                         self.gamma_dot if moving else 0.0)

    def done(self, t: float) -> bool:
        return False


class Decelerate:
    """Protective stop: bring the reference's rates to zero at a fixed deceleration, then hold."""

    kind = "protective_stop"

    def __init__(self, start: Reference, decel_x: float, decel_gamma: float) -> None:
        self.start = start
        self.x = self._axis(start.x, start.x_dot, decel_x)
        self.gamma = self._axis(start.gamma, start.gamma_dot, decel_gamma)

    @staticmethod
    def _axis(p0: float, v0: float, decel: float) -> Callable[[float], tuple[float, float]]:
        stop_t = abs(v0) / decel

        def at(t: float) -> tuple[float, float]:
            t = min(t, stop_t)
            a = -math.copysign(decel, v0)
            return p0 + v0 * t + 0.5 * a * t * t, (v0 + a * t if t < stop_t else 0.0)
        return at

    def reference(self, t: float) -> Reference:
        (x, xd), (g, gd) = self.x(t), self.gamma(t)
        return Reference(x, g, xd, gd)

    def done(self, t: float) -> bool:
        return False
