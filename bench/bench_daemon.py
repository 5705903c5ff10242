"""Benchmark of the daemon's 100 Hz beat under load, against bare timing loops in the same run.

Baselines, each alone on the machine and in this run: a bare asyncio.sleep loop on absolute
deadlines, and a thread that sleeps then spins the last half millisecond. Then `antiswing
daemon` on the simulated crane (its own process, real uvicorn on 127.0.0.1) under 20 WebSocket
clients at full rate (lean clients in 2 processes that read only each frame's time stamp, so
that client-side decoding does not queue the frames it measures) plus 20 REST requests per second, while the asyncio baseline runs once more
beside it, under the same machine load. Prints the daemon's p99 tick lateness and its ratio to
both baselines (target <= 1.2), missed ticks (lateness over 10 ms; target 0), daemon CPU
(target < 30 % of one core) and tick-to-client telemetry latency (target p99 < 15 ms).

    .venv/bin/python bench/bench_daemon.py [--seconds 60] [--clients 20] [--rest-rate 20]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import daemon_probe as probe

PERIOD = probe.PERIOD_S
CLIENT_PROCESSES = 2

# Names other benchmarks import from this script (bench_bodies, bench_design,
# bench_serial_faults); they live in daemon_probe now.
machine, _frames, _handshake = probe.machine, probe._frames, probe.handshake


def _pong(sock, payload: bytes) -> None:
    probe._send_control(sock, 0xA, payload)


def start_daemon(workdir: Path, *extra: str, **options):
    """The daemon as (process, url, auth headers); see daemon_probe.DaemonProcess."""
    daemon = probe.DaemonProcess(Path(workdir), *extra, **options)
    return daemon.proc, daemon.url, daemon.auth


# --- bare timing loops ------------------------------------------------------------------------
async def _asyncio_loop(seconds: float) -> np.ndarray:
    start, late = time.perf_counter(), []
    for k in range(1, int(seconds / PERIOD) + 1):
        deadline = start + k * PERIOD
        await asyncio.sleep(max(0.0, deadline - time.perf_counter()))
        late.append(time.perf_counter() - deadline)
    return np.array(late)


def asyncio_baseline(seconds: float) -> np.ndarray:
    return asyncio.run(_asyncio_loop(seconds))


def spin_baseline(seconds: float, spin_s: float = 0.0005) -> np.ndarray:
    late: list[float] = []

    def body():
        start = time.perf_counter()
        for k in range(1, int(seconds / PERIOD) + 1):
            deadline = start + k * PERIOD
            remaining = deadline - time.perf_counter() - spin_s
            if remaining > 0:
                time.sleep(remaining)
            while time.perf_counter() < deadline:
                pass
            late.append(time.perf_counter() - deadline)

    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    return np.array(late)


# --- the daemon under load --------------------------------------------------------------------
async def _rest(url: str, auth: dict, rate: float, end: float, statuses: list) -> None:
    import httpx

    async with httpx.AsyncClient(base_url=url, timeout=5) as client:
        k, start = 0, time.perf_counter()
        while time.time() < end:
            if k % 4 == 3:   # every fourth request is a command through the control loop
                r = await client.post("/api/jog", headers=auth,
                                      json={"x_dot": 0.02 * (-1) ** (k // 4), "hold_s": 0.25})
            else:
                r = await client.get("/api/status")
            statuses.append(r.status_code)
            k += 1
            await asyncio.sleep(max(0.0, start + k / rate - time.perf_counter()))


def _baseline_beside(seconds: float) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, "--baseline-only", "--seconds",
                             str(seconds)], stdout=subprocess.PIPE, text=True)


def run_daemon_under_load(seconds: float, clients: int, rest_rate: float,
                          realtime: bool = True) -> dict:
    with tempfile.TemporaryDirectory() as tmp, \
            probe.DaemonProcess(Path(tmp), *([] if realtime else ["--no-realtime"])) as daemon:
        daemon.post("/api/driver/enable")
        start = time.time() + 3.0             # time for every client to connect
        end = start + seconds
        children = probe.spawn_clients(daemon.ws_url, clients, start, end, CLIENT_PROCESSES)
        time.sleep(max(0.0, start - time.time()))
        daemon.post("/api/loop/reset-stats")
        beside = _baseline_beside(seconds)
        cpu0, t0 = probe.cpu_seconds(daemon.pid), time.monotonic()
        statuses: list[int] = []
        asyncio.run(_rest(daemon.url, daemon.auth, rest_rate, end, statuses))
        cpu = (probe.cpu_seconds(daemon.pid) - cpu0) / (time.monotonic() - t0)
        loop = daemon.status()["loop"]
        received = probe.collect(children)
        baseline = json.loads(beside.communicate()[0])
    return {"latencies": np.array(received["latencies"]), "counts": received["counts"],
            "statuses": statuses, "loop": loop, "cpu": cpu, "baseline_under_load": baseline}


# --- report -----------------------------------------------------------------------------------
def ms(values, q: float) -> float:
    return float(np.percentile(values, q)) * 1e3 if len(values) else float("nan")


def report(args, base: np.ndarray, spin: np.ndarray, r: dict) -> None:
    print(f"baseline asyncio.sleep loop, alone: p50 {ms(base, 50):.3f} ms, "
          f"p99 {ms(base, 99):.3f} ms, max {base.max() * 1e3:.2f} ms")
    print(f"baseline thread sleep+spin 0.5 ms, alone: p50 {ms(spin, 50):.3f} ms, "
          f"p99 {ms(spin, 99):.3f} ms, max {spin.max() * 1e3:.2f} ms")
    loop, beside = r["loop"], r["baseline_under_load"]
    late = loop["lateness_ms"]
    print(f"daemon under {args.clients} WebSocket clients + {args.rest_rate:g} REST/s for "
          f"{args.seconds:g} s ({late['count']} ticks measured; control thread "
          f"{'SCHED_FIFO' if loop['realtime'] else 'not real-time'}):")
    print(f"  tick lateness: p99 {late['p99']:.3f} ms, mean {late['mean']:.3f} ms, max "
          f"{late['max']:.2f} ms; ratio of p99 to the asyncio baseline alone "
          f"{late['p99'] / ms(base, 99):.3f} (target <= 1.2)")
    print(f"  asyncio baseline run beside it under the same load: p99 {beside['p99']:.3f} ms, "
          f"max {beside['max']:.2f} ms; ratio {late['p99'] / beside['p99']:.3f}")
    print(f"  compute per tick: p99 {loop['compute_ms']['p99']:.3f} ms; overruns "
          f"{loop['overruns']}; missed ticks (started > 10 ms late) {loop['late_ticks']}, "
          f"deadlines skipped {loop['missed_ticks']} (target 0)")
    print(f"  daemon CPU: {r['cpu'] * 100:.1f} % of one core (target < 30 %)")
    lat, rates = r["latencies"], np.array(r["counts"]) / args.seconds
    print(f"  telemetry tick-to-client latency: p50 {ms(lat, 50):.2f} ms, p99 {ms(lat, 99):.2f} "
          f"ms, max {lat.max() * 1e3:.1f} ms (target p99 < 15 ms); per-client rate "
          f"{rates.min():.1f}-{rates.max():.1f} Hz")
    errors = sum(1 for s in r["statuses"] if s >= 500)
    print(f"  REST: {len(r['statuses'])} requests, {errors} server errors")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="each phase (default 60)")
    parser.add_argument("--clients", type=int, default=20)
    parser.add_argument("--rest-rate", type=float, default=20.0, help="REST requests per second")
    parser.add_argument("--no-realtime", action="store_true",
                        help="run the daemon without real-time priority (for comparison)")
    parser.add_argument("--baseline-only", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.baseline_only:
        late = asyncio_baseline(args.seconds)
        print(json.dumps({"p99": ms(late, 99), "p50": ms(late, 50), "max": late.max() * 1e3}))
        return
    print(f"machine: {probe.machine()}")
    base = asyncio_baseline(args.seconds)
    spin = spin_baseline(args.seconds)
    result = run_daemon_under_load(args.seconds, args.clients, args.rest_rate,
                                   realtime=not args.no_realtime)
    report(args, base, spin, result)


if __name__ == "__main__":
    main()
