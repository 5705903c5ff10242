"""The control beat: absolute deadlines, overrun accounting, error handling, statistics."""

import asyncio

import numpy as np
import pytest

from antiswing.daemon.loop import ControlLoop, FastClock, RunningStats


class ScriptedClock:
    """Virtual time in which each step costs a scripted amount of time (to provoke overruns)."""

    def __init__(self, costs):
        self.t, self.costs, self.deadlines = 0.0, list(costs), []

    def now(self):
        return self.t

    async def wait_until(self, deadline):
        self.deadlines.append(deadline)
        self.t = max(self.t, deadline)

    def spend(self):
        self.t += self.costs.pop(0) if self.costs else 0.0


def run_loop(clock, n, step=None, on_error=None):
    async def default_step(k):
        clock.spend()
    loop = ControlLoop(step or default_step, clock, 0.01, on_error=on_error)
    asyncio.run(loop.run(max_ticks=n))
    return loop


def test_deadlines_are_absolute_and_do_not_drift():
    # every tick takes 7 ms: a relative "sleep 10 ms after the work" loop would tick every 17 ms
    clock = ScriptedClock([0.007] * 100)
    loop = run_loop(clock, 100)
    np.testing.assert_allclose(clock.deadlines, np.arange(100) * 0.01, atol=1e-12)
    assert loop.overruns == 0 and loop.missed_ticks == 0


def test_overrun_is_counted_and_the_missed_deadlines_skipped():
    # tick 3 takes 35 ms: it ends 25 ms past deadline 4, so deadlines 4 and 5 are skipped
    clock = ScriptedClock([0.001] * 3 + [0.035] + [0.001] * 10)
    loop = run_loop(clock, 8)
    assert loop.overruns == 1 and loop.missed_ticks == 2
    assert clock.deadlines[3:5] == pytest.approx([0.03, 0.06])
    assert loop.lateness.max == pytest.approx(0.005)   # tick 4 starts 5 ms after deadline 6


def test_a_failing_tick_is_reported_and_the_loop_goes_on():
    seen, clock = [], FastClock()

    async def step(k):
        if k == 2:
            raise RuntimeError("boom")

    async def on_error(exc):
        seen.append(str(exc))

    loop = run_loop(clock, 5, step=step, on_error=on_error)
    assert seen == ["boom"] and loop.errors == 1 and loop.tick == 5


def test_stop_ends_the_loop_after_the_current_tick():
    clock = FastClock()

    async def step(k):
        if k == 9:
            loop.stop()

    loop = ControlLoop(step, clock, 0.01)
    asyncio.run(loop.run())
    assert loop.tick == 10 and not loop.running


def test_running_stats_against_known_values():
    stats = RunningStats(window=1000)
    for value in range(1, 101):          # 1 … 100 ms
        stats.add(value * 1e-3)
    summary = stats.summary()
    assert summary["min"] == pytest.approx(1.0) and summary["max"] == pytest.approx(100.0)
    assert summary["mean"] == pytest.approx(50.5)
    assert summary["p99"] == pytest.approx(99.01)   # linear interpolation between 99 and 100
    assert RunningStats().summary()["p99"] is None


def test_running_stats_p99_covers_the_recent_window_only():
    stats = RunningStats(window=100)
    for _ in range(100):
        stats.add(1.0)
    for _ in range(100):
        stats.add(0.0)
    assert stats.summary(scale=1)["p99"] == 0.0 and stats.max == 1.0


def test_a_tick_started_more_than_a_period_late_is_counted_and_stats_reset():
    class LateClock(ScriptedClock):
        async def wait_until(self, deadline):
            await super().wait_until(deadline)
            if len(self.deadlines) == 3:
                self.t += 0.012           # the OS woke the loop 12 ms late once

    clock = LateClock([0.001] * 10)
    loop = run_loop(clock, 6)
    assert loop.late_ticks == 1 and loop.stats()["late_ticks"] == 1
    loop.reset_stats()
    assert loop.stats()["late_ticks"] == 0 and loop.stats()["lateness_ms"]["count"] == 0
