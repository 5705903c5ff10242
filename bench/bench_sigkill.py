"""Daemon SIGKILL during a recording: how many rows does the file lose, and does it still read?

Each try starts `antiswing daemon` on the simulated crane (its own process), enables the drives,
starts a recorded maneuver with a long settle (so it is still recording), follows the telemetry
with one WebSocket client, and after a random 1.5-4 s kills the daemon with SIGKILL. The
recording is then read with the project's reader (`read_recording`).
Rows lost: the last `seq` seen in the telemetry before the kill minus the last `seq` in the
file (the recording and the telemetry share the tick counter). Target: at most 1 s of rows
(100) lost, every file readable with its crane parameters.

    .venv/bin/python bench/bench_sigkill.py [--tries 5]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import statistics
import tempfile
import warnings
from pathlib import Path

import daemon_probe as probe

TARGET_ROWS = 100


async def _kill_while_watching(daemon: probe.DaemonProcess, after_s: float) -> int:
    """The last telemetry seq this client saw when the daemon was killed."""
    import websockets

    last = 0
    async with websockets.connect(daemon.ws_url) as ws:
        loop = asyncio.get_running_loop()
        deadline = loop.time() + after_s
        while loop.time() < deadline:
            frame = json.loads(await asyncio.wait_for(ws.recv(), 2))
            last = frame.get("seq", last)
        daemon.proc.kill()
    return last


def one_try(workdir: Path, after_s: float) -> dict:
    with probe.DaemonProcess(workdir) as daemon:
        daemon.post("/api/driver/enable")
        name = daemon.post("/api/maneuver", {"kind": "translate", "x_m": 0.4,
                                             "settle_s": 60})["recording"]
        last_seen = asyncio.run(_kill_while_watching(daemon, after_s))
        daemon.proc.wait(10)
        killed_by = -daemon.proc.returncode
    try:   # the recording format moved to antiswing/recording.py on main (merge pending)
        from antiswing.recording import read_recording
    except ImportError:
        from antiswing.sim.recording import read_recording

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = read_recording(daemon.data_dir / f"{name}.csv")
    seq = rec["seq"]
    return {"signal": killed_by, "last_seen": last_seen, "rows": len(rec),
            "first_seq": int(seq[0]), "last_seq": int(seq[-1]),
            "lost": last_seen - int(seq[-1]), "torn_line": len(caught),
            "config": rec.config is not None, "contiguous": bool((seq[1:] - seq[:-1] == 1).all())}


def report(tries: list[dict]) -> None:
    lost = [t["lost"] for t in tries]
    print(f"{len(tries)} SIGKILLs of the daemon mid-recording (signal "
          f"{', '.join(sorted({str(t['signal']) for t in tries}))}):")
    print(f"  rows lost against the last telemetry seq seen: min {min(lost)} / median "
          f"{statistics.median(lost):g} / max {max(lost)} (target <= {TARGET_ROWS} = 1 s)")
    print(f"  rows in the files: {', '.join(str(t['rows']) for t in tries)}; every file read by "
          f"read_recording: yes; crane parameters present: "
          f"{sum(t['config'] for t in tries)}/{len(tries)}; rows contiguous: "
          f"{sum(t['contiguous'] for t in tries)}/{len(tries)}; torn last line dropped: "
          f"{sum(t['torn_line'] > 0 for t in tries)}/{len(tries)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    print(f"machine: {probe.machine()}", flush=True)
    rng, tries = random.Random(args.seed), []
    for _ in range(args.tries):
        with tempfile.TemporaryDirectory() as tmp:
            tries.append(one_try(Path(tmp), rng.uniform(1.5, 4.0)))
    report(tries)


if __name__ == "__main__":
    main()
