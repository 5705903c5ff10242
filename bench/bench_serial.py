"""Benchmark: what the serial driver costs the 100 Hz tick, against the simulated crane's driver.

Two measurements, both against `antiswing board-emulator` (its own process, as a board is its own
device: it shares no GIL with the host) paced at 100 Hz by its own clock on a real pty:
1. read() latency: a loop paced like the daemon's (absolute deadlines, RealClock) at a random
   phase against the board calls read() and write() each tick; prints the median and p99 of
   read(), how often it had to wait for a report or estimate one (none came in time), and how
   the board's ticks advanced.
2. the daemon's own loop (CraneService, RealClock, PD controller holding the crane), once with
   the serial driver and once with the sim driver in the same run: per-tick compute time
   (mean, p99, max), overruns, and the serial/sim ratios (target: compute p99 far below the
   10 ms period; the serial driver adds at most a fraction of a millisecond to it).

    .venv/bin/python bench/bench_serial.py [--seconds 10] [--phases 3] [--seed 1]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import random
import subprocess
import sys
import tempfile
import time

import numpy as np

from antiswing.config import default_config
from antiswing.daemon.loop import RealClock
from antiswing.daemon.service import CraneService
from antiswing.drivers.base import Status
from antiswing.drivers.serial import SerialDriver
from antiswing.drivers.sim import SimDriver

PERIOD = 0.01


async def read_latencies(device: str, ticks: int, phase_s: float) -> dict:
    """read() latency of a daemon-like loop whose deadlines sit `phase_s` after the board's."""
    # a shared machine can stall this process for tens of ms: that must not end the measurement
    driver = SerialDriver(default_config(), device=device, watchdog_ms=1000,
                          sample_timeout_periods=20)
    await driver.open()
    await driver.enable()
    clock, latencies, board_ticks = RealClock(), [], []
    # the board's instants, from a report's arrival (event-loop time is the monotonic clock,
    # which perf_counter shares on Linux)
    start = driver.last_report_at - time.monotonic() + time.perf_counter() + 2 * PERIOD + phase_s
    k = 0
    for _ in range(ticks):
        await clock.wait_until(start + k * PERIOD)
        # as the daemon's loop does: deadlines already missed are skipped, not burst through
        k = max(k + 1, int((time.perf_counter() - start) / PERIOD) + 1)
        began = time.perf_counter()
        sample = await driver.read()
        latencies.append(time.perf_counter() - began)
        if not sample.flags & Status.ESTIMATED:
            board_ticks.append(round(sample.t / PERIOD))
        await driver.write(0.0, 0.0)
    stats = driver.link_stats()
    await driver.close()
    steps = np.diff(board_ticks)
    return {"latency": np.array(latencies), "waits": stats["read_waits"],
            "behind": stats["read_behind"], "estimated": stats["read_estimated"],
            "steps_not_one": int(np.sum(steps != 1))}


def daemon_compute(driver, seconds: float) -> dict:
    """The daemon's tick loop on real time, holding the crane: its timing statistics."""
    with tempfile.TemporaryDirectory() as data_dir:
        service = CraneService(driver, default_config(), data_dir, clock=RealClock())

        async def scenario():
            task = asyncio.create_task(service.run(max_ticks=int(seconds / PERIOD)))
            while service.loop.tick < 5:
                await asyncio.sleep(0.001)
            await service.call(service.cmd_enable)
            service.loop.reset_stats()   # start-up (open, enable) is not the steady beat
            await task

        asyncio.run(scenario())
        stats = service.loop.stats()
        if isinstance(driver, SerialDriver):
            stats["link"] = {**driver.link_stats(), "fault": driver.fault_reason}
        return stats


@contextlib.contextmanager
def board_emulator(*options: str):
    """`antiswing board-emulator OPTIONS` in its own process: yields its device path."""
    proc = subprocess.Popen([sys.executable, "-m", "antiswing.cli", "board-emulator", *options],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        yield proc.stdout.readline().strip()
    finally:
        proc.terminate()
        proc.wait(10)


def ms(values: np.ndarray, q: float) -> float:
    return float(np.percentile(values, q)) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="per measurement")
    parser.add_argument("--phases", type=int, default=3, help="random phases for read()")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    ticks = int(args.seconds / PERIOD)

    print(f"1. read() latency, {ticks} ticks per phase, emulator paced at 100 Hz")
    with board_emulator() as device:
        for _ in range(args.phases):
            phase = rng.uniform(0.0, PERIOD)
            r = asyncio.run(read_latencies(device, ticks, phase))
            print(f"   phase {phase * 1e3:5.2f} ms: read median {ms(r['latency'], 50):.3f} ms, "
                  f"p99 {ms(r['latency'], 99):.3f} ms, max {r['latency'].max() * 1e3:.3f} ms; "
                  f"waited {r['waits']}/{ticks}, took the older of two {r['behind']}, "
                  f"estimated {r['estimated']}, "
                  f"board-tick steps != 1: {r['steps_not_one']}")

    print(f"2. daemon loop compute per tick, {args.seconds:g} s each")
    with board_emulator() as device:
        serial = daemon_compute(SerialDriver(default_config(), device=device), args.seconds)
    sim = daemon_compute(SimDriver(default_config()), args.seconds)
    for name, s in (("serial", serial), ("sim", sim)):
        c = s["compute_ms"]
        print(f"   {name:6s}: compute mean {c['mean']:.3f} ms, p99 {c['p99']:.3f} ms, "
              f"max {c['max']:.3f} ms; overruns {s['overruns']}, missed {s['missed_ticks']}")
    link = serial["link"]
    print(f"   serial reads that waited for the board: {link['read_waits']}, "
          f"took the older of two: {link['read_behind']}, estimated: {link['read_estimated']}; "
          f"fault: {link['fault'] or 'none'}")
    sc, mc = serial["compute_ms"], sim["compute_ms"]
    print(f"   serial/sim: mean x{sc['mean'] / mc['mean']:.2f}, p99 x{sc['p99'] / mc['p99']:.2f}"
          f" (serial p99 = {sc['p99'] / (PERIOD * 1e3) * 100:.1f} % of the period)")


if __name__ == "__main__":
    main()
