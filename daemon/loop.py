"""The control beat: an asyncio task ticking on absolute deadlines, measuring its own timing.

Deadlines are k·period from the start (never "now + period"), so a late tick does not push the
ones after it: the loop cannot drift. A tick that ends past the next deadline is an overrun:
counted, logged (rate-limited: on a loaded machine it can happen every tick), and the grid
skips the deadlines already missed instead of bursting to catch up (a burst of stale ticks
would only replay old commands). A tick that raises is handed to `on_error` (the service's
fault handling); the loop itself goes on beating.

Two clocks pace it. RealClock waits with asyncio.sleep for the coarse part (so the loop stays
responsive to other tasks on its event loop), then with a blocking nanosleep and a short spin for
the last millisecond: the selector's timeout is rounded up to whole milliseconds, which alone
makes asyncio.sleep up to 1 ms late. FastClock is virtual time: every wait returns at once,
so tests and simulations run as fast as the plant can be stepped.
"""

from __future__ import annotations

import asyncio
import logging
import math
import threading
import time
from typing import Awaitable, Callable

import numpy as np

from antiswing.daemon.logthrottle import LogThrottle

log = logging.getLogger("antiswing.daemon.loop")

PERIOD_S = 0.01


class RealClock:
    """Wall-clock pacing: asyncio sleep, nanosleep to `spin_s` before the deadline, then spin."""

    def __init__(self, coarse_margin_s: float = 0.002, spin_s: float = 0.0002) -> None:
        self.coarse_margin_s, self.spin_s = coarse_margin_s, spin_s

    now = staticmethod(time.perf_counter)

    async def wait_until(self, deadline: float) -> None:
        remaining = deadline - time.perf_counter()
        if remaining > self.coarse_margin_s:
            await asyncio.sleep(remaining - self.coarse_margin_s)
        remaining = deadline - time.perf_counter()
        if remaining > self.spin_s:
            time.sleep(remaining - self.spin_s)
        while time.perf_counter() < deadline:
            pass


class FastClock:
    """Virtual time that jumps to each deadline: the loop runs as fast as it can compute."""

    def __init__(self) -> None:
        self._now = 0.0

    def now(self) -> float:
        return self._now

    async def wait_until(self, deadline: float) -> None:
        self._now = max(self._now, deadline)
        await asyncio.sleep(0)   # let REST handlers and telemetry senders run between ticks


class RunningStats:
    """min/mean/max over the whole run and p99 over the last `window` values."""

    def __init__(self, window: int = 6000) -> None:
        self._ring = np.zeros(window)
        self.count = 0
        self.total = 0.0
        self.min = math.inf
        self.max = -math.inf

    def add(self, value: float) -> None:
        self._ring[self.count % self._ring.size] = value
        self.count += 1
        self.total += value
        self.min = min(self.min, value)
        self.max = max(self.max, value)

    def recent(self) -> np.ndarray:
        return self._ring[:min(self.count, self._ring.size)].copy()

    def summary(self, scale: float = 1e3) -> dict[str, float | int | None]:
        """In milliseconds by default; None before the first value (JSON has no NaN)."""
        if not self.count:
            return {"count": 0, "min": None, "mean": None, "max": None, "p99": None}
        return {"count": self.count, "min": self.min * scale,
                "mean": self.total / self.count * scale, "max": self.max * scale,
                "p99": float(np.percentile(self.recent(), 99)) * scale}


class ControlLoop:
    """Calls `step(k)` once per period on absolute deadlines until stop() is called."""

    def __init__(self, step: Callable[[int], Awaitable[None]], clock=None,
                 period_s: float = PERIOD_S,
                 on_error: Callable[[BaseException], Awaitable[None]] | None = None) -> None:
        self.step, self.clock, self.period = step, clock or RealClock(), period_s
        self.on_error = on_error
        self.throttle = LogThrottle(log)
        self.reset_stats()
        self.errors = 0
        self.tick = 0
        self._stop = threading.Event()
        self.running = False

    def reset_stats(self) -> None:
        """Start the timing statistics afresh (e.g. after start-up, before a measurement)."""
        self.lateness, self.jitter, self.compute = RunningStats(), RunningStats(), RunningStats()
        self.overruns = self.missed_ticks = self.late_ticks = 0

    def stop(self) -> None:
        """Thread-safe: the loop finishes its current tick and returns."""
        self._stop.set()

    async def run(self, max_ticks: int | None = None) -> None:
        self.running = True
        start = self.clock.now()
        index, previous = 0, None
        try:
            while not self._stop.is_set() and (max_ticks is None or self.tick < max_ticks):
                deadline = start + index * self.period
                await self.clock.wait_until(deadline)
                began = self.clock.now()
                self._measure_start(began, deadline, previous)
                previous = began
                t0 = time.perf_counter()
                await self._guarded_step()
                self.compute.add(time.perf_counter() - t0)
                index = self._next_index(start, index)
        finally:
            self.running = False

    def _measure_start(self, began: float, deadline: float, previous: float | None) -> None:
        lateness = max(0.0, began - deadline)
        self.lateness.add(lateness)
        if lateness > self.period:
            self.late_ticks += 1
        if previous is not None:
            self.jitter.add(abs(began - previous - self.period))

    async def _guarded_step(self) -> None:
        try:
            await self.step(self.tick)
        except Exception as exc:   # the loop outlives any one tick: it must keep the crane safe
            self.errors += 1
            await self._failed(exc)
        self.tick += 1

    async def _failed(self, exc: Exception) -> None:
        """Hand a failed tick to `on_error`, which reports it; without one (or when it fails
        too) log it, the same failure at most a few times (it may recur every tick)."""
        if self.on_error is not None:
            try:
                await self.on_error(exc)
                return
            except Exception as handler_exc:   # the handler's failure is worth a line too
                exc = handler_exc
        self.throttle.log(logging.ERROR, _failure_kind(exc), "tick %d failed: %r", self.tick,
                          exc, exc_info=exc)

    def _next_index(self, start: float, index: int) -> int:
        """The next deadline on the grid. A tick that ended past it is an overrun (counted,
        logged); deadlines more than a period behind are skipped and counted as missed."""
        late = self.clock.now() - (start + (index + 1) * self.period)
        if late <= 0.0:
            return index + 1
        self.overruns += 1
        missed = math.floor(late / self.period)
        self.missed_ticks += missed
        self.throttle.log(logging.WARNING, "overrun", "overrun at tick %d: ended %.2f ms past "
                          "the next deadline, %d tick(s) skipped", self.tick - 1, late * 1e3,
                          missed)
        return index + 1 + missed

    def stats(self) -> dict:
        return {"period_ms": self.period * 1e3, "ticks": self.tick, "overruns": self.overruns,
                "missed_ticks": self.missed_ticks, "late_ticks": self.late_ticks,
                "errors": self.errors,
                "lateness_ms": self.lateness.summary(), "jitter_ms": self.jitter.summary(),
                "compute_ms": self.compute.summary()}


def _failure_kind(exc: BaseException) -> tuple[str, str, int]:
    """What makes two failures "the same": the exception type and where it was raised."""
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    where = (tb.tb_frame.f_code.co_filename, tb.tb_lineno) if tb else ("", 0)
    return type(exc).__name__, *where
