"""Safety: the latched stops, the soft travel limits, and the guard on every drive output.

Two stops, after IEC 60204-1's categories. An *emergency* stop (category 0) zeroes the drive
output at the next tick and disables the amplifiers. A *protective* stop (category 2) ramps the
reference's rates to zero and holds position under control. Both are latched: motion commands
are refused until an explicit reset. An emergency stop overrides a protective one, never the
other way round.

Limits are checked twice: a planned motion that would leave the soft limits is refused before
it starts (InfeasibleError naming the limit), and each measured sample is checked against the
limits widened by a trip margin (a tracking overshoot of a few millimetres is not a fault). The
trip is edge-triggered: once reset, the operator can move the crane back inside.
"""

from __future__ import annotations

import enum
import threading
import time

from antiswing.drivers.base import Sample
from antiswing.errors import InfeasibleError, SafetyError
from antiswing.sim.params import Limits


class StopKind(str, enum.Enum):
    EMERGENCY = "emergency"
    PROTECTIVE = "protective"


class Safety:
    def __init__(self, limits: Limits, margin_x_m: float = 0.02,
                 margin_gamma_rad: float = 0.05) -> None:
        self.limits = limits
        self.margin_x, self.margin_gamma = margin_x_m, margin_gamma_rad
        self._lock = threading.Lock()   # trip() is called from the web thread and the tick
        self.kind: StopKind | None = None
        self.reason = ""
        self.since: float | None = None
        self.trips = 0
        self._outside_kind: StopKind | None = None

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
        (or to a violation of a stronger kind)."""
        found = self._outside(sample)
        was, self._outside_kind = self._outside_kind, found[0] if found else None
        return found if found is not None and found[0] is not was else None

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

    def guard_output(self, sample: Sample, u_x: float, u_gamma: float) -> tuple[float, float]:
        """No drive output that pushes further out once a soft limit is passed."""
        lim = self.limits
        if (sample.x >= lim.x_max_m and u_x > 0) or (sample.x <= lim.x_min_m and u_x < 0):
            u_x = 0.0
        if (sample.gamma >= lim.gamma_max_rad and u_gamma > 0) or \
                (sample.gamma <= lim.gamma_min_rad and u_gamma < 0):
            u_gamma = 0.0
        return u_x, u_gamma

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
