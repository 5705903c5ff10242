"""Benchmark: what a grid of 125 `PUT /api/controller` costs the 100 Hz tick, with the design in
a thread of the daemon (the baseline, how it was) and in the design worker process (now).

Each phase starts a daemon on the simulated crane in its own process (real uvicorn on
127.0.0.1, the control thread as `antiswing daemon` runs it; the two differ only in where
PUT /api/controller designs), enables the drives, designs once to warm up, restarts the loop's
statistics, then sends the grid one PUT after the other: a swing-PD law (whose gains the
daemon designs by a root search for each tracking PD) over 5 kp x 5 kd x 5 rate filters.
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
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_daemon import machine   # noqa: E402  (the same machine line as the loop benchmark)

MODES = ("thread", "process")


def serve(port: int, workdir: str, mode: str, realtime: bool) -> None:
    """The daemon of one phase (child process): as `antiswing daemon` builds it."""
    import uvicorn

    from antiswing.commands.daemon import WEB_NICE
    from antiswing.daemon.lease import load_or_create_token
    from antiswing.daemon.server import WS_IMPL, build, make_service
    from antiswing.sim.params import default_config

    try:   # the web side's priority, as `antiswing daemon` asks for it
        os.setpriority(os.PRIO_PROCESS, 0, WEB_NICE)
    except (PermissionError, OSError):
        pass
    token, _ = load_or_create_token(Path(workdir) / "token")
    service = make_service(default_config(), Path(workdir) / "data", "sim", sensors="realistic")
    if mode == "thread":   # the baseline: the design in a thread of the daemon, as it was
        async def in_thread(name, params, config):
            return await asyncio.to_thread(service.build_controller, name, params, config)
        service.designer = in_thread
    app, _ = build(service, token, realtime=realtime)
    uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning",
                                  ws=WS_IMPL)).run()


def start(workdir: Path, mode: str, realtime: bool):
    import httpx

    from antiswing.daemon.server import free_port

    port = free_port()
    log = open(workdir / "daemon.log", "w")
    proc = subprocess.Popen([sys.executable, __file__, "--serve", str(port), str(workdir), mode,
                             "rt" if realtime else "no-rt"],
                            stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            httpx.get(url + "/api/status", timeout=1)
            break
        except httpx.TransportError:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"daemon did not start; see {workdir / 'daemon.log'}")
            time.sleep(0.2)
    token = (workdir / "token").read_text().strip()
    return proc, url, {"Authorization": f"Bearer {token}"}


def grid(n: int) -> list[dict]:
    kps, kds = np.linspace(60.0, 140.0, n), np.linspace(12.0, 28.0, n)
    filters = np.linspace(0.01, 0.03, n)
    return [{"name": "swing_pd", "params": {"kp": float(kp), "kd": float(kd),
                                            "rate_filter_s": float(f)}}
            for kp, kd, f in itertools.product(kps, kds, filters)]


def phase(mode: str, bodies: list[dict], realtime: bool) -> dict:
    import httpx

    with tempfile.TemporaryDirectory() as tmp:
        proc, url, auth = start(Path(tmp), mode, realtime)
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
    parser.add_argument("--serve", nargs=4, metavar=("PORT", "DIR", "MODE", "RT"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        port, workdir, mode, rt = args.serve
        serve(int(port), workdir, mode, rt == "rt")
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
