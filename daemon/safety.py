"""Safety: the latched stops, the soft travel limits, and the guard on every drive output.

Two stops, after IEC 60204-1's categories. An *emergency* stop (category 0) zeroes the drive
output at the next tick and disables the amplifiers. A *protective* stop (category 2) ramps the
reference's rates to zero and holds position under control. Both are latched: motion commands
are refused until an explicit reset. An emergency stop overrides a protective one, never the
other way round.

Limits are checked three ways: a planned motion that would leave the soft limits is refused
before it starts (InfeasibleError naming the limit); each measured sample is checked against the
limits widened by a trip margin (a tracking overshoot of a few millimetres is not a fault); and
the point where the drive would come to rest is checked too. That last check is what makes a
soft limit hold at speed: a trolley at 3 m/s needs 0.9 m to stop at the protective stop's
5 m/s², so a limit that trips only when crossed is 0.9 m too late. A trolley that can no longer
stop inside a limit at the protective stop's deceleration trips that stop (the drive brakes it:
an emergency stop would cut the drive and let it coast), and the output guard never pushes
toward a limit the drive could no longer stop before. The trips are edge-triggered: once
reset, the operator can move the crane back inside.

The same measurements say whether the crane is at rest, which a new crane configuration needs
(a controller redesigned for another load, switched in under a swinging one, is how a 10 t load
setting drove the trolley into its end stops).
"""

from __future__ import annotations

import collections
import enum
import math
import threading
import time

import numpy as np

from antiswing.config import CraneConfig, Limits
from antiswing.control.laws import Differentiator
from antiswing.drivers.base import Sample
from antiswing.errors import ConflictError, InfeasibleError, SafetyError

# A protective stop decelerates at this fraction of the drive's authority (Km · V_limit): the
# rest of the voltage is left to the feedback that makes the crane follow the ramp.
STOP_AUTHORITY = 0.5
# "At rest" over the last swing period: the drives moved less than this, and the load swings
# with less than this amplitude (half its peak-to-peak, so a swing-encoder offset does not count).
REST_TRAVEL_X_M = 0.005
REST_TRAVEL_GAMMA_RAD = 0.01
REST_SWING_RAD = 0.02


class StopKind(str, enum.Enum):
    EMERGENCY = "emergency"
    PROTECTIVE = "protective"


class MotionEstimate:
    """Rates of the measured trolley and jib positions (the controller's filtered backward
    difference) and the samples of the last `window_s`, for the rest check."""

    def __init__(self, window_s: float, rate_filter_s: float = 0.02) -> None:
        self.window_s = window_s
        self._rate_x, self._rate_gamma = Differentiator(rate_filter_s), \
            Differentiator(rate_filter_s)
        self.recent: collections.deque = collections.deque()
        self.reset()

    def reset(self) -> None:
        """Forget the past (a re-opened driver may report from elsewhere, on a new clock)."""
        self._rate_x.reset()
        self._rate_gamma.reset()
        self.recent.clear()
        self.x_dot = self.gamma_dot = 0.0
        self._t: float | None = None

    def add(self, s: Sample) -> None:
        if not s.is_finite() or (self._t is not None and s.t <= self._t):
            return
        self._t = s.t
        self.x_dot = self._rate_x.update(s.t, s.x)
        self.gamma_dot = self._rate_gamma.update(s.t, s.gamma)
        self.recent.append((s.t, s.x, s.gamma, s.phi, s.theta))
        while self.recent[0][0] < s.t - self.window_s:
            self.recent.popleft()

    def covered_s(self) -> float:
        return self.recent[-1][0] - self.recent[0][0] if self.recent else 0.0

    def spans(self) -> tuple[float, float, float]:
        """Travel of x and γ over the window, and the swing amplitude (max of φ, θ)."""
        window = np.asarray(self.recent)
        ptp = np.ptp(window, axis=0)
        return float(ptp[1]), float(ptp[2]), float(max(ptp[3], ptp[4]) / 2.0)


class Safety:
    def __init__(self, limits: Limits, margin_x_m: float = 0.02,
                 margin_gamma_rad: float = 0.05,
                 stop_decel: tuple[float, float] = (math.inf, math.inf),
                 rest_window_s: float = 2.0) -> None:
        self.limits = limits
        self.margin_x, self.margin_gamma = margin_x_m, margin_gamma_rad
        self.stop_decel = stop_decel
        self.motion = MotionEstimate(rest_window_s)
        self._lock = threading.Lock()   # trip() is called from the web thread and the tick
        self.kind: StopKind | None = None
        self.reason = ""
        self.since: float | None = None
        self.trips = 0
        self._outside_kind: StopKind | None = None

    @classmethod
    def for_config(cls, config: CraneConfig) -> "Safety":
        safety = cls(config.limits)
        safety.configure(config)
        return safety

    def configure(self, config: CraneConfig) -> None:
        """Take the stop deceleration and the rest window from (new) crane parameters."""
        crane = config.crane
        self.stop_decel = (STOP_AUTHORITY * crane.motor_gain_x * crane.voltage_limit_v,
                           STOP_AUTHORITY * crane.motor_gain_gamma * crane.voltage_limit_v)
        self.motion.window_s = crane.swing_period_s

    # --- the latch --------------------------------------------------------------------------
    @property
    def latched(self) -> bool:
        return self.kind is not None

    @property
    def emergency(self) -> bool:
        return self.kind is StopKind.EMERGENCY

    def trip(self, kind: StopKind, reason: str) -> bool:
        """Latch a stop; returns True when this changed the state (a new or a stronger stop)."""
        with self._lock:
            if self.kind is StopKind.EMERGENCY or self.kind is kind:
                return False
            self.kind, self.reason, self.since = kind, reason, time.time()
            self.trips += 1
            return True

    def reset(self) -> None:
        with self._lock:
            self.kind, self.reason, self.since = None, "", None

    def require_clear(self, action: str) -> None:
        if self.kind is not None:
            raise SafetyError(f"cannot {action}: {self.kind.value} stop latched ({self.reason}); "
                              "POST /api/reset first")

    def describe(self) -> dict:
        return {"latched": self.latched, "kind": self.kind.value if self.kind else None,
                "reason": self.reason or None, "since": self.since, "trips": self.trips}

    # --- limits on measured samples ----------------------------------------------------------
    def violation(self, sample: Sample) -> tuple[StopKind, str] | None:
        """A stop to latch for this sample, on the transition from inside the limits to outside
        (or to a violation of a stronger kind). Call once per sample: it tracks the rates."""
        self.motion.add(sample)
        found = self._outside(sample) or self._cannot_stop(sample)
        was, self._outside_kind = self._outside_kind, found[0] if found else None
        return found if found is not None and found[0] is not was else None

    def require_inside(self, sample: Sample, action: str) -> None:
        """Refuse a planned motion while the crane is outside a limit: the stop latched by
        crossing it is edge-triggered, so after a reset nothing would trip again while it
        stays outside (jogging back inside is still allowed)."""
        found = self._outside(sample)
        if found is not None:
            raise SafetyError(f"cannot {action}: {found[1]}; jog back inside or wait for the "
                              "swing to decay first")

    def _outside(self, s: Sample) -> tuple[StopKind, str] | None:
        lim = self.limits
        if not s.is_finite():
            return StopKind.EMERGENCY, "non-finite measurement"
        if not lim.x_min_m - self.margin_x <= s.x <= lim.x_max_m + self.margin_x:
            return StopKind.EMERGENCY, (f"x = {s.x:.4f} m outside the limits "
                                        f"[{lim.x_min_m}, {lim.x_max_m}] m")
        if not lim.gamma_min_rad - self.margin_gamma <= s.gamma <= lim.gamma_max_rad + \
                self.margin_gamma:
            return StopKind.EMERGENCY, (f"gamma = {s.gamma:.4f} rad outside the limits "
                                        f"[{lim.gamma_min_rad}, {lim.gamma_max_rad}] rad")
        if max(abs(s.phi), abs(s.theta)) > lim.swing_max_rad:
            return StopKind.PROTECTIVE, (f"swing phi = {s.phi:.3f}, theta = {s.theta:.3f} rad "
                                         f"beyond swing_max_rad = {lim.swing_max_rad}")
        return None

    def stop_points(self, s: Sample) -> tuple[float, float]:
        """Where x and γ would come to rest at the stop deceleration: p + v|v| / (2 a)."""
        m, (a_x, a_g) = self.motion, self.stop_decel
        return (s.x + m.x_dot * abs(m.x_dot) / (2.0 * a_x),
                s.gamma + m.gamma_dot * abs(m.gamma_dot) / (2.0 * a_g))

    def _cannot_stop(self, s: Sample) -> tuple[StopKind, str] | None:
        lim, m = self.limits, self.motion
        stop_x, stop_g = self.stop_points(s)
        if not lim.x_min_m - self.margin_x <= stop_x <= lim.x_max_m + self.margin_x:
            return StopKind.PROTECTIVE, (
                f"x = {s.x:.4f} m at {m.x_dot:+.3f} m/s cannot stop inside the limits "
                f"[{lim.x_min_m}, {lim.x_max_m}] m (it would stop at {stop_x:.4f} m)")
        if not lim.gamma_min_rad - self.margin_gamma <= stop_g <= lim.gamma_max_rad + \
                self.margin_gamma:
            return StopKind.PROTECTIVE, (
                f"gamma = {s.gamma:.4f} rad at {m.gamma_dot:+.3f} rad/s cannot stop inside the "
                f"limits [{lim.gamma_min_rad}, {lim.gamma_max_rad}] rad (it would stop at "
                f"{stop_g:.4f} rad)")
        return None

    def guard_output(self, sample: Sample, u_x: float, u_gamma: float) -> tuple[float, float]:
        """No drive output that pushes toward a soft limit the axis would not stop before
        (its stop point is at or past it), nor further out once it is passed."""
        lim = self.limits
        stop_x, stop_g = self.stop_points(sample)
        if (max(sample.x, stop_x) >= lim.x_max_m and u_x > 0) or \
                (min(sample.x, stop_x) <= lim.x_min_m and u_x < 0):
            u_x = 0.0
        if (max(sample.gamma, stop_g) >= lim.gamma_max_rad and u_gamma > 0) or \
                (min(sample.gamma, stop_g) <= lim.gamma_min_rad and u_gamma < 0):
            u_gamma = 0.0
        return u_x, u_gamma

    # --- at rest -------------------------------------------------------------------------------
    def require_at_rest(self, action: str) -> None:
        """Refuse (409) unless, over the last swing period, the drives stood still and the load
        hung (nearly) plumb."""
        m = self.motion
        if m.covered_s() < 0.95 * m.window_s:
            raise ConflictError(f"cannot {action}: the crane has not been measured at rest for a "
                                f"swing period ({m.window_s:.2f} s) yet")
        travel_x, travel_g, swing = m.spans()
        moving = [f"{name} {value:.4f} {unit}" for name, value, unit, limit in (
            ("trolley travel", travel_x, "m", REST_TRAVEL_X_M),
            ("jib travel", travel_g, "rad", REST_TRAVEL_GAMMA_RAD),
            ("swing amplitude", swing, "rad", REST_SWING_RAD)) if value > limit]
        if moving:
            raise ConflictError(
                f"cannot {action} while the crane moves ({', '.join(moving)} over the last "
                f"{m.window_s:.2f} s; at rest means under {REST_TRAVEL_X_M} m, "
                f"{REST_TRAVEL_GAMMA_RAD} rad and a swing under {REST_SWING_RAD} rad): wait, "
                "damp the swing, or POST /api/driver/disable first")

    # --- limits on planned motion ------------------------------------------------------------
    def check_travel(self, x_lo: float, x_hi: float, g_lo: float, g_hi: float,
                     field_x: str = "x_m", field_gamma: str = "gamma_rad") -> None:
        """Refuse a motion whose reference would visit a point outside the soft limits."""
        lim = self.limits
        if x_lo < lim.x_min_m - 1e-9 or x_hi > lim.x_max_m + 1e-9:
            raise InfeasibleError(f"{field_x}: the trolley would travel over [{x_lo:.4f}, "
                                  f"{x_hi:.4f}] m, outside the soft limits [{lim.x_min_m}, "
                                  f"{lim.x_max_m}] m")
        if g_lo < lim.gamma_min_rad - 1e-9 or g_hi > lim.gamma_max_rad + 1e-9:
            raise InfeasibleError(f"{field_gamma}: the jib would slew over [{g_lo:.4f}, "
                                  f"{g_hi:.4f}] rad, outside the soft limits "
                                  f"[{lim.gamma_min_rad}, {lim.gamma_max_rad}] rad")

    def bounds(self) -> tuple[float, float, float, float]:
        lim = self.limits
        return lim.x_min_m, lim.x_max_m, lim.gamma_min_rad, lim.gamma_max_rad
