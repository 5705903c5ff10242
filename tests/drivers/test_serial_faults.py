"""The serial driver through the fault-injecting proxy, on real pseudo-terminals, against the
paced board emulator: lost, repeated, corrupted and delayed frames, a frozen board, a lost
Disable. What is asserted is behaviour (reads that waited, estimates, faults, what the board
applied), never a duration."""

import asyncio
import contextlib
import math
import time

import pytest

from antiswing.config import default_config
from antiswing.daemon.loop import RealClock
from antiswing.drivers.base import DriverState, Status
from antiswing.drivers.emulator import BoardEmulator
from antiswing.drivers.fault_proxy import FaultProxy
from antiswing.drivers.serial import SerialDriver
from antiswing.errors import DriverError

P = 0.01
# a shared machine stalls a test process now and then: where the test is not about the link's
# time-out, neither the board's watchdog nor the driver's may read a stall as a lost link
PATIENT = {"watchdog_ms": 1000, "sample_timeout_periods": 20}


@contextlib.contextmanager
def proxied_board(seed=1, **emulator):
    with BoardEmulator(paced=True, **emulator) as board, \
            FaultProxy(board.device, seed=seed) as proxy:
        yield board, proxy


async def connected(proxy, enable=True, **kw):
    driver = SerialDriver(default_config(), device=proxy.device, **{**PATIENT, **kw})
    await driver.open()
    if enable:
        await driver.enable()
    return driver


async def ticking(driver, ticks, before=None):
    """The daemon's beat: on absolute deadlines (missed ones skipped), read then write a small
    command that differs every tick. Returns the samples and the error that ended it, if any."""
    clock, samples = RealClock(), []
    start = time.perf_counter() + 0.005
    k = 0
    for i in range(ticks):
        await clock.wait_until(start + k * P)
        k = max(k + 1, int((time.perf_counter() - start) / P) + 1)
        if before is not None:
            before(i)
        try:
            samples.append(await driver.read())
        except DriverError as exc:
            return samples, exc
        if driver.state is DriverState.ENABLED:
            await driver.write(0.3 * math.sin(i / 7), 0.2 * math.cos(i / 5))
    return samples, None


def runs_without_suspending(coro):
    """Step a coroutine once: True if it finished (returned or raised) without waiting."""
    try:
        coro.send(None)
    except StopIteration:
        return True
    except Exception:   # noqa: BLE001 - raising at once is finishing without a wait too
        return True
    coro.close()
    return False


def applied_only_what_was_sent(applied, sent) -> bool:
    """Every command the board applied is one the host sent, in the order sent, none twice."""
    remaining = iter(sent)
    return all(any(cmd == s for s in remaining) for cmd in applied)


def estimated(samples):
    return sum(bool(s.flags & Status.ESTIMATED) for s in samples)


def with_a_change_at_tick_50(ticks, direction, **change):
    """Tick through the proxy; at tick 50 apply `change` to one direction's faults."""
    with proxied_board() as (board, proxy):
        def at(i):
            if i == 50:
                for name, value in change.items():
                    setattr(getattr(proxy, direction), name, value)

        async def scenario():
            driver = await connected(proxy)
            samples, error = await ticking(driver, ticks, at)
            stats = driver.link_stats()
            await driver.close()
            return samples, error, stats

        return (*asyncio.run(scenario()), proxy)


def test_one_lost_report_is_one_estimate_and_no_read_waits_after_it():
    samples, error, stats, proxy = with_a_change_at_tick_50(150, "to_host", drop_next=1)
    assert error is None and proxy.stats()["to_host"].dropped == 1
    # before the fix, every read after the lost report waited for the board's next one
    assert stats["read_waits"] == 0
    assert estimated(samples[40:]) >= 1 and estimated(samples[-60:]) <= 3   # a stall or two
    assert all(b.t > a.t for a, b in zip(samples, samples[1:]))


@pytest.mark.parametrize("faults", [
    {"drop": 0.03}, {"corrupt": 0.03}, {"duplicate": 0.1}, {"flip_rate": 1e-3},
], ids=lambda f: next(iter(f)))
def test_a_few_percent_of_bad_frames_both_ways_never_make_a_read_wait_or_fault(faults):
    with proxied_board(seed=4) as (board, proxy):
        async def scenario():
            driver = await connected(proxy)
            for direction in (proxy.to_host, proxy.to_board):
                for name, value in faults.items():
                    setattr(direction, name, value)
            samples, error = await ticking(driver, 300)
            stats = driver.link_stats()
            sent = list(driver.sent_commands)
            await driver.close()
            return samples, error, stats, sent

        samples, error, stats, sent = asyncio.run(scenario())
        applied = list(board.firmware.applied)
    to_host = proxy.stats()["to_host"]
    assert error is None, error
    assert stats["read_waits"] == 0
    lost = to_host.dropped + to_host.corrupted
    assert estimated(samples) <= lost + 15        # a loaded machine delays a few more
    assert all(b.t > a.t for a, b in zip(samples, samples[1:]))
    assert applied_only_what_was_sent(applied, sent) and len(applied) > 0.8 * len(sent)
    if "duplicate" in faults:
        assert stats["stale"] > 0 and board.snapshot().rx_stale > 0


def test_byte_flips_at_1e_2_never_make_the_board_apply_a_command_the_host_did_not_send():
    with proxied_board(seed=5) as (board, proxy):
        async def scenario():
            driver = await connected(proxy, sample_timeout_periods=50)
            proxy.to_host.flip_rate = proxy.to_board.flip_rate = 1e-2
            samples, error = await ticking(driver, 300)
            stats, sent = driver.link_stats(), list(driver.sent_commands)
            await driver.close()
            return error, stats, sent

        error, stats, sent = asyncio.run(scenario())
        applied, snapshot = list(board.firmware.applied), board.snapshot()
    assert error is None and stats["errors"] > 20 and snapshot.rx_errors > 5
    assert applied_only_what_was_sent(applied, sent)


def test_a_latency_that_appears_mid_run_costs_an_estimate_not_a_waiting_chain():
    samples, error, stats, _ = with_a_change_at_tick_50(200, "to_host", delay_s=0.005)
    assert error is None and stats["read_waits"] == 0
    assert estimated(samples[-100:]) <= 3


def test_a_frozen_board_faults_and_nothing_the_tick_calls_waits_for_it():
    with proxied_board() as (board, proxy):
        async def scenario():
            driver = await connected(proxy, sample_timeout_periods=3)
            await ticking(driver, 20)

            def freeze(i):
                if i == 0:
                    proxy.to_host.silent = proxy.to_board.silent = True
            samples, error = await ticking(driver, 20, freeze)
            reason = driver.fault_reason
            stop_at_once = runs_without_suspending(driver.safe_stop())
            reason_after_stop = driver.fault_reason
            reset_at_once = runs_without_suspending(driver.reset_fault())
            enable_at_once = runs_without_suspending(driver.enable())
            state = driver.state
            _, error_again = await ticking(driver, 5)
            await driver.close()
            return (samples, error, reason, stop_at_once, reason_after_stop, reset_at_once,
                    enable_at_once, state, error_again)

        (samples, error, reason, stop_at_once, reason_after_stop, reset_at_once,
         enable_at_once, state, error_again) = asyncio.run(scenario())
    assert isinstance(error, DriverError) and "more than 3 periods" in reason
    # the reads between the freeze and the fault ran on estimates (fewer if the machine stalled)
    assert len(samples) <= 4 and all(s.flags & Status.ESTIMATED for s in samples[1:])
    assert stop_at_once and reason_after_stop == reason   # the first reason is kept
    assert reset_at_once and enable_at_once and state is DriverState.ENABLED
    assert "no report" in str(error_again)                 # still frozen: faults again


def test_a_disable_lost_on_the_way_is_sent_again_until_the_board_shows_it_off():
    with proxied_board() as (board, proxy):
        async def scenario():
            driver = await connected(proxy)
            await ticking(driver, 20)
            await asyncio.sleep(0.005)          # the last Command is through the proxy
            proxy.to_board.drop_next = 1
            await driver.safe_stop()
            await ticking(driver, 10)           # reads go on (the daemon's loop reads)
            snapshot, resent = board.snapshot(), driver.disable_resent
            await driver.close()
            return snapshot, resent

        snapshot, resent = asyncio.run(scenario())
    assert proxy.stats()["to_board"].dropped == 1 and resent >= 1
    # off by the Disable sent again, not by the watchdog (1000 ms here)
    assert not snapshot.enabled and not snapshot.watchdog_tripped


def test_when_the_link_returns_the_crane_stays_stopped_until_enabled_again():
    with proxied_board(watchdog_ms=50) as (board, proxy):
        async def scenario():
            driver = await connected(proxy, watchdog_ms=50, sample_timeout_periods=3)
            await ticking(driver, 20)
            proxy.to_host.silent = proxy.to_board.silent = True
            _, error = await ticking(driver, 20)
            await driver.safe_stop()
            proxy.to_host.silent = proxy.to_board.silent = False
            await asyncio.sleep(0.3)            # the link is back; nobody re-enabled
            stopped = board.snapshot()
            await driver.reset_fault()
            await driver.enable()
            _, error_after = await ticking(driver, 20)
            running = board.snapshot()
            await driver.close()
            return error, stopped, error_after, running

        error, stopped, error_after, running = asyncio.run(scenario())
    assert isinstance(error, DriverError)
    # stopped by the watchdog, or by the Disable sent again once the reports came back
    assert not stopped.enabled and stopped.applied_v == (0.0, 0.0)
    assert error_after is None and running.enabled and not running.watchdog_tripped


def test_the_daemon_publishes_the_fault_within_the_ticks_of_three_periods_and_keeps_beating(
        tmp_path):
    from antiswing.daemon.service import CraneService

    with proxied_board() as (board, proxy):
        driver = SerialDriver(default_config(), device=proxy.device, watchdog_ms=1000)
        service = CraneService(driver, default_config(), tmp_path, clock=RealClock())
        frames, publish = [], service.telemetry.publish
        service.telemetry.publish = lambda frame: (frames.append(
            (service.loop.tick, frame["flags"])), publish(frame))

        async def scenario():
            task = asyncio.create_task(service.run(max_ticks=160))
            while service.loop.tick < 5:
                await asyncio.sleep(0.001)
            await service.call(service.cmd_enable)
            while service.loop.tick < 60:
                await asyncio.sleep(0.001)
            silenced = service.loop.tick
            proxy.to_host.silent = proxy.to_board.silent = True
            await task
            return silenced

        silenced = asyncio.run(scenario())
    first = next(tick for tick, flags in frames if flags & Status.FAULT)
    # three periods without a report and the phase of the ticks: at most five ticks, and the
    # fault frame comes in the tick that saw it (no waiting for the board's Disable ack)
    assert first - silenced <= 5
    assert all(flags & Status.ESTIMATED for tick, flags in frames if silenced < tick < first)
    assert sum(tick > first for tick, _ in frames) >= 80          # the loop kept beating
    # a safe stop that waited for the silent board's Disable ack cost 25 ticks here (a loaded
    # machine's stall costs some too)
    assert service.loop.missed_ticks < 20
    assert driver.fault_reason.startswith("driver serial: no report")
    assert service.status()["driver"]["fault"] == driver.fault_reason
