"""Benchmark: the serial link under faults, through the fault-injecting pty proxy.

Three measurements, each against the board emulator on real pseudo-terminals:
1. corrupted, lost, repeated and delayed frames: the daemon's loop (CraneService in its control
   thread, RealClock, maneuvers back and forth) on `antiswing board-emulator --audit` through a
   fault proxy (each in its own process, as a board and a cable share no GIL with the host),
   per fault setting: frames refused by host and board, reads estimated, reads that
   waited, overruns, faults, and Commands the board applied that the host did not send (the
   board's audit against the driver's log; target 0). Baseline: the same run with no faults.
2. a board that goes silent (both directions cut at a random instant) under the same loop:
   time to the first telemetry frame flagged FAULT (target <= 40 ms), then recovery: the link
   comes back, the crane must stay stopped (board amplifiers off, outputs zero, no motion) until
   the operator resets and re-enables, after which it holds where it is.
3. the board's watchdog: `antiswing daemon --driver serial` (its own process) runs a maneuver
   on an emulated board in this process; the daemon is killed with SIGKILL mid-maneuver: time
   until the board's outputs are zero (target <= its watchdog period, 50 ms).

    .venv/bin/python bench/bench_serial_faults.py [--seconds 10] [--silences 10] [--kills 3]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import signal
import tempfile
import time
from pathlib import Path

import numpy as np

from antiswing.config import default_config
from antiswing.daemon.control_thread import ControlThread
from antiswing.daemon.loop import RealClock
from antiswing.daemon.service import CraneService
from antiswing.drivers import protocol as wire
from antiswing.drivers.base import DriverState, Status
from antiswing.drivers.emulator import BoardEmulator
from antiswing.drivers.fault_proxy import ProxyProcess
from antiswing.drivers.serial import SerialDriver
from bench_serial import board_emulator   # this script's folder is on sys.path

PERIOD = 0.01
SETTINGS = [   # (label, faults applied in both directions, from the start of the measurement)
    ("none (baseline)", {}),
    ("byte flips 1e-4", {"flip_rate": 1e-4}),
    ("byte flips 1e-3", {"flip_rate": 1e-3}),
    ("byte flips 1e-2", {"flip_rate": 1e-2}),
    ("1 % frames dropped", {"drop": 0.01}),
    ("1 % frames corrupted", {"corrupt": 0.01}),
    ("1 % frames duplicated", {"duplicate": 0.01}),
    ("+5 ms latency", {"delay_s": 0.005}),
]


def applied_not_sent(applied: list, sent: list) -> int:
    """Commands the board applied that are not, in order, among those the host sent."""
    remaining, foreign = iter(sent), 0
    for command in applied:
        if not any(command == s for s in remaining):
            foreign += 1
            remaining = iter(sent)   # keep auditing the rest
    return foreign


def call(service: CraneService, fn, *args, timeout: float = 5.0):
    """Run a command on the control thread and wait for its result (as the REST layer does)."""
    return service.submit(fn, *args).result(timeout)


def maneuvering(service: CraneService, until: float) -> list[str]:
    """Maneuvers back and forth while the drives are up (a refused one is simply retried);
    after a fault, the operator's reset and re-enable. Returns the faults' reasons."""
    sign, faults = 1, []
    while time.monotonic() < until:
        time.sleep(0.1)
        if service.driver.state is DriverState.FAULT:
            faults.append(service.driver.fault_reason)
            with contextlib.suppress(Exception):
                call(service, service.cmd_reset)
                call(service, service.cmd_enable)
        elif service.runs.active is None and service.driver.state is DriverState.ENABLED:
            with contextlib.suppress(Exception):
                call(service, service.cmd_maneuver,
                     {"kind": "translate", "x_m": 0.25 * sign, "record": False})
                sign = -sign
    return faults


def with_fault_frames(service: CraneService) -> list:
    """Record (time, flags) of every telemetry frame the service publishes."""
    frames, publish = [], service.telemetry.publish

    def spy(frame):
        frames.append((time.monotonic(), frame["flags"]))
        publish(frame)
    service.telemetry.publish = spy
    return frames


@contextlib.contextmanager
def daemon_loop(driver: SerialDriver, data_dir: Path):
    """The daemon's control loop in its own thread (SCHED_FIFO where permitted), drives on."""
    service = CraneService(driver, default_config(), data_dir, clock=RealClock())
    thread = ControlThread(service)
    thread.start()
    try:
        call(service, service.cmd_enable)
        yield service
    finally:
        thread.stop()


# --- 1. faults on the wire --------------------------------------------------------------------
def run_setting(faults: dict, seconds: float, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        audit = Path(tmp) / "audit.json"
        with board_emulator("--audit", str(audit)) as device, ProxyProcess(device, seed=seed) as proxy:
            driver = SerialDriver(default_config(), device=proxy.device)
            with daemon_loop(driver, Path(tmp) / "data") as service:
                proxy.set("both", **faults)
                call(service, service.loop.reset_stats)
                faults_seen = maneuvering(service, time.monotonic() + seconds)
                stats, loop = driver.link_stats(), service.loop.stats()
            sent, proxied = list(driver.sent_commands), proxy.stats()
        board = json.loads(audit.read_text())
    return {"stats": stats, "loop": loop, "faults": faults_seen, "board": board,
            "foreign": applied_not_sent([tuple(a) for a in board["applied"]], sent),
            "sent": len(sent), "proxy": proxied}


def report_settings(args) -> None:
    print(f"1. faults in both directions, the daemon's loop maneuvering, {args.seconds:g} s each")
    print(f"   {'setting':22s} {'refused host/board':>18s} {'stale h/b':>9s} "
          f"{'estimated':>9s} {'waits':>5s} {'overruns':>8s} {'applied, not sent':>17s}  faults")
    for k, (label, faults) in enumerate(SETTINGS):
        r = run_setting(faults, args.seconds, args.seed + k)
        s, b = r["stats"], r["board"]
        print(f"   {label:22s} {s['errors']:>8d} / {b['rx_errors']:<7d} "
              f"{s['stale']:>4d}/{b['rx_stale']:<4d} {s['read_estimated']:>9d} "
              f"{s['read_waits']:>5d} {r['loop']['overruns']:>8d} "
              f"{r['foreign']:>8d} of {b['commands_applied']:<5d}  {len(r['faults'])}")
        for reason in sorted(set(r["faults"])):
            print(f"      fault: {reason.split(': ', 1)[-1]}")


# --- 2. a silent board, and the way back -------------------------------------------------------
def one_silence(service, proxy, frames, rng) -> dict:
    time.sleep(rng.uniform(0.5, 0.5 + PERIOD))          # mid-maneuver, at a random phase
    cut = time.monotonic()
    proxy.set("both", silent=True)
    while service.driver.state is not DriverState.FAULT and time.monotonic() < cut + 2:
        time.sleep(0.001)
    time.sleep(0.05)
    first = next((t for t, flags in list(frames) if t > cut and flags & Status.FAULT), None)
    proxy.set("both", silent=False)
    time.sleep(1.0)                                     # the link is back; nobody re-enabled
    report = service.driver.last_report
    x_before = report.x
    time.sleep(0.5)
    x_after = service.driver.last_report.x
    stopped = (not report.status & wire.STATUS_ENABLED and (report.dac_x, report.dac_gamma)
               == (0, 0) and service.runs.active is None)
    call(service, service.cmd_reset)
    call(service, service.cmd_enable)
    x0 = service.last_sample.x
    time.sleep(1.0)
    held = service.runs.active is None and abs(service.last_sample.x - x0) < 0.005
    return {"to_fault_frame": None if first is None else first - cut, "stopped": stopped,
            "still": abs(x_after - x_before) * 1.5875e-6 < 0.001, "held": held}


def run_silences(count: int, seed: int) -> tuple[list[dict], dict]:
    rng = random.Random(seed)
    with tempfile.TemporaryDirectory() as tmp, \
            board_emulator() as device, \
            ProxyProcess(device, seed=seed) as proxy:
        driver = SerialDriver(default_config(), device=proxy.device)
        with daemon_loop(driver, Path(tmp) / "data") as service:
            frames = with_fault_frames(service)
            call(service, service.loop.reset_stats)
            results = []
            while len(results) < count:
                try:
                    call(service, service.cmd_maneuver, {"kind": "translate", "record": False,
                                                         "x_m": 0.2 * (-1) ** len(results)})
                except Exception as exc:   # noqa: BLE001 - a stop latched meanwhile: recover
                    print(f"   (maneuver refused: {exc}; reset and re-enable)")
                    call(service, service.cmd_reset)
                    call(service, service.cmd_enable)
                    continue
                results.append(one_silence(service, proxy, frames, rng))
            loop = service.loop.stats()
    return results, loop


def report_silences(args) -> None:
    results, loop = run_silences(args.silences, args.seed)
    times = [r["to_fault_frame"] * 1e3 for r in results if r["to_fault_frame"] is not None]
    print(f"2. silent board, {len(results)} times mid-maneuver (limit: 3 periods without a report)")
    if times:
        print(f"   silence -> first FAULT telemetry frame: min {min(times):.1f}, median "
              f"{np.median(times):.1f}, max {max(times):.1f} ms (target <= 40 ms); "
              f"no fault frame: {len(results) - len(times)}")
    print(f"   link back, not re-enabled: stayed stopped (amplifiers off, outputs 0, run ended) "
          f"{sum(r['stopped'] for r in results)}/{len(results)}, crane still "
          f"{sum(r['still'] for r in results)}/{len(results)}; after reset + enable: held "
          f"in place, no run resumed {sum(r['held'] for r in results)}/{len(results)}")
    print(f"   loop over the whole run: overruns {loop['overruns']}, missed {loop['missed_ticks']},"
          f" compute p99 {loop['compute_ms']['p99']:.3f} ms, max {loop['compute_ms']['max']:.3f} ms")


# --- 3. the board's watchdog when the host is killed ------------------------------------------
def kill_host_mid_maneuver(workdir: Path, board: BoardEmulator) -> dict:
    import httpx
    from bench_daemon import start_daemon   # this script's folder is on sys.path

    proc, url, auth = start_daemon(workdir, "--driver", "serial", "--device", board.device)
    try:
        httpx.post(url + "/api/driver/enable", headers=auth, timeout=5).raise_for_status()
        time.sleep(0.3)
        answer = httpx.post(url + "/api/maneuver", headers=auth, timeout=5,
                            json={"kind": "translate", "x_m": 0.3})
        if answer.status_code != 200:
            raise SystemExit(f"the daemon refused the maneuver: {answer.text}")
        time.sleep(0.6)
        driven = board.snapshot().applied_v
        os.kill(proc.pid, signal.SIGKILL)
        killed = board.now()
        while board.snapshot().enabled and board.now() < killed + 2.0:
            time.sleep(0.0002)
        zero = board.now()
        snapshot = board.snapshot()
        last_command = board.firmware.last_command_at
    finally:
        proc.kill()
        proc.wait(10)
    return {"driven_v": driven[0], "kill_to_zero": zero - killed,
            "command_to_trip": (snapshot.tripped_at or zero) - last_command,
            "tripped": snapshot.watchdog_tripped, "outputs": snapshot.applied_v}


def report_kills(args) -> None:
    print(f"3. board watchdog (50 ms): the daemon SIGKILLed mid-maneuver, {args.kills} times")
    rows = []
    for k in range(args.kills):
        with tempfile.TemporaryDirectory() as tmp, \
                BoardEmulator(paced=True, realtime=True, start={"x": 0.3}) as board:
            rows.append(kill_host_mid_maneuver(Path(tmp), board))
        r = rows[-1]
        print(f"   kill {k + 1}: driving {r['driven_v']:+.2f} V; outputs zero "
              f"{r['kill_to_zero'] * 1e3:.1f} ms after the kill, "
              f"{r['command_to_trip'] * 1e3:.1f} ms after the last Command; tripped "
              f"{r['tripped']}, outputs {r['outputs']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="per fault setting")
    parser.add_argument("--silences", type=int, default=10)
    parser.add_argument("--kills", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--only", choices=("faults", "silence", "watchdog"))
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if args.only in (None, "faults"):
        report_settings(args)
    if args.only in (None, "silence"):
        report_silences(args)
    if args.only in (None, "watchdog"):
        report_kills(args)


if __name__ == "__main__":
    main()
