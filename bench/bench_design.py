"""Benchmark: what a grid of 125 `PUT /api/controller` costs the 100 Hz tick, with the design in
a thread of the daemon (the baseline, how it was) and in the design worker process (now).

Each phase starts a daemon on the simulated crane in its own process (real uvicorn on
127.0.0.1, the control thread as `antiswing daemon` runs it; the two differ only in where
PUT /api/controller designs), enables the drives, designs once to warm up, restarts the loop's
statistics, then sends the grid one PUT after the other: 5 tracking-PD kp x 5 kd x 5 laws
(pd, swing_pd, delay, delay2, swing_pd with friction compensation), each anti-swing law
designed for its tracking PD by the damping search (seconds each for delay and delay2).
Prints, per phase, the deadlines skipped (missed ticks; target 0), overruns, ticks started
more than a period late, tick lateness p99/max, and the PUTs' median latency; then the ratio
of the worker's figures to the thread baseline's.

    .venv/bin/python bench/bench_design.py [--grid 5] [--no-realtime]
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_daemon import machine, start_daemon   # noqa: E402  (the loop benchmark's helpers)

MODES = ("thread", "process")


def serve(args) -> None:
    """The daemon of one phase (child process): as `antiswing daemon` builds and serves it,
    apart from where it designs controllers."""
    import uvicorn

    from antiswing.commands.daemon import WEB_NICE
    from antiswing.config import default_config
    from antiswing.daemon.lease import load_or_create_token
    from antiswing.daemon.server import WS_IMPL, build, make_service

    try:   # the web side's priority, as `antiswing daemon` asks for it
        os.setpriority(os.PRIO_PROCESS, 0, WEB_NICE)
    except (PermissionError, OSError):
        pass
    token, _ = load_or_create_token(args.token_file)
    service = make_service(default_config(), args.data_dir, "sim", sensors="realistic")
    if args.serve == "thread":   # the baseline: the design in a thread of the daemon, as it was
        async def in_thread(name, params, config):
            return await asyncio.to_thread(service.build_controller, name, params, config)
        service.designer = in_thread
    app, _ = build(service, token, realtime=not args.no_realtime)
    uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=args.port, log_level="warning",
                                  ws=WS_IMPL)).run()


# The laws of the grid: each PUT designs its swing law for the tracking PD it names (the damping
# search of control/damping.py: a few seconds for delay and delay2, a tenth for swing_pd).
LAWS = ({"name": "pd", "params": {}}, {"name": "swing_pd", "params": {}},
        {"name": "delay", "params": {}}, {"name": "delay2", "params": {}},
        {"name": "swing_pd", "params": {"friction_compensation": True}})


def grid(n: int) -> list[dict]:
    """n tracking-PD kp x n kd x the laws (5 x 5 x 5 = 125 PUTs)."""
    kps, kds = np.linspace(60.0, 140.0, n), np.linspace(12.0, 28.0, n)
    return [{"name": law["name"], "params": {**law["params"], "kp": float(kp), "kd": float(kd)}}
            for kp, kd, law in itertools.product(kps, kds, LAWS)]


def phase(mode: str, bodies: list[dict], realtime: bool) -> dict:
    import httpx

    with tempfile.TemporaryDirectory() as tmp:
        proc, url, auth = start_daemon(
            Path(tmp), *([] if realtime else ["--no-realtime"]),
            command=(sys.executable, __file__, "--serve", mode))
        try:
            with httpx.Client(base_url=url, headers=auth, timeout=120) as client:
                client.post("/api/driver/enable").raise_for_status()
                client.put("/api/controller", json={"name": "swing_pd", "params": {}})
                client.post("/api/loop/reset-stats").raise_for_status()
                latencies, statuses = [], []
                t0 = time.perf_counter()
                for body in bodies:
                    t = time.perf_counter()
                    statuses.append(client.put("/api/controller", json=body).status_code)
                    latencies.append(time.perf_counter() - t)
                wall = time.perf_counter() - t0
                loop = client.get("/api/status").json()["loop"]
        finally:
            proc.terminate()
            proc.wait(20)
    return {"loop": loop, "latencies": np.array(latencies), "statuses": statuses, "wall": wall}


def report(mode: str, r: dict) -> None:
    loop, late = r["loop"], r["loop"]["lateness_ms"]
    ok = sum(s == 200 for s in r["statuses"])
    print(f"design in a {mode:7s}: {len(r['statuses'])} PUTs ({ok} accepted) in {r['wall']:.1f} s, "
          f"median {np.median(r['latencies']) * 1e3:.0f} ms each; {late['count']} ticks: "
          f"missed ticks (deadlines skipped) {loop['missed_ticks']}, overruns {loop['overruns']}, "
          f"started > 1 period late {loop['late_ticks']}, lateness p99 {late['p99']:.3f} ms, "
          f"max {late['max']:.2f} ms (control thread "
          f"{'SCHED_FIFO' if loop['realtime'] else 'not real-time'})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=5, help="values per gain (default 5: 125)")
    parser.add_argument("--no-realtime", action="store_true",
                        help="control thread without SCHED_FIFO (as where it is not permitted)")
    parser.add_argument("--serve", choices=MODES, help=argparse.SUPPRESS)
    parser.add_argument("--port", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--data-dir", help=argparse.SUPPRESS)
    parser.add_argument("--token-file", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        serve(args)
        return
    print(f"machine: {machine()}")
    bodies = grid(args.grid)
    results = {mode: phase(mode, bodies, not args.no_realtime) for mode in MODES}
    for mode in MODES:
        report(mode, results[mode])
    before, after = results["thread"]["loop"], results["process"]["loop"]
    for key in ("missed_ticks", "overruns", "late_ticks"):
        ratio = after[key] / before[key] if before[key] else float("nan")
        print(f"  {key}: worker process {after[key]} vs thread {before[key]} "
              f"(ratio {ratio:.3f}; target 0 missed)")
    print(f"  lateness max: worker {after['lateness_ms']['max']:.2f} ms vs thread "
          f"{before['lateness_ms']['max']:.2f} ms")


if __name__ == "__main__":
    main()
