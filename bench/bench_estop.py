"""E-stop latency: from `POST /api/estop` to the first tick whose output is zero, mid-maneuver.

`antiswing daemon` on the simulated crane (its own process, real uvicorn on 127.0.0.1) runs a
maneuver while 20 lean WebSocket clients take the telemetry at full rate; one more client (this
process) keeps every frame. Each try starts a maneuver, waits a random 0.3-1.0 s, sends the
e-stop and then reads, from the daemon's own telemetry:

- the tick the request arrived in: the last frame stamped (`wall`) before the stop latched
  (`since` in the e-stop's answer, taken by the handler as it latches), and, from the client's
  side, the last frame stamped before the request was sent;
- the first frame after it with u_x = u_gamma = 0 (and that every later frame stays zero).

Latency in ticks is the difference of the two frames' `seq`; in milliseconds, the zero frame's
stamp minus `since` (or minus the send time). Target: at most 2 ticks. Then the stop is reset,
the drives re-enabled and the next try starts.

    .venv/bin/python bench/bench_estop.py [--tries 20] [--clients 20]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import statistics
import tempfile
import time

import daemon_probe as probe

SETTLED_FRAMES = 20   # frames checked after the zero one: the output must stay zero


class Telemetry:
    """Every frame of one WebSocket client, as (seq, wall, u_x, u_gamma, stop)."""

    def __init__(self) -> None:
        self.frames: list[tuple] = []

    async def follow(self, ws_url: str) -> None:
        import websockets

        async with websockets.connect(ws_url, max_queue=None) as ws:
            async for message in ws:
                f = json.loads(message)
                if "seq" in f:
                    self.frames.append((f["seq"], f["wall"], f["u_x"], f["u_gamma"], f["stop"]))

    async def wait_for(self, predicate, timeout_s: float = 5.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate(self.frames):
            if time.monotonic() > deadline:
                raise TimeoutError("the telemetry never showed what the try waited for")
            await asyncio.sleep(0.005)


def _zero(frame) -> bool:
    return frame[2] == 0.0 and frame[3] == 0.0


def latency(frames: list[tuple], since: float, sent: float) -> dict:
    """One try's figures from the frames around it (see the module docstring)."""
    arrived = max(f for f in frames if f[1] <= since)
    before_send = max(f for f in frames if f[1] <= sent)
    after = [f for f in frames if f[0] > arrived[0]]
    first_zero = next(i for i, f in enumerate(after) if _zero(f))
    zero = after[first_zero]
    return {"ticks": zero[0] - arrived[0], "ms": (zero[1] - since) * 1e3,
            "ticks_from_send": zero[0] - before_send[0], "ms_from_send": (zero[1] - sent) * 1e3,
            "moving_before": not _zero(arrived),
            "held": all(_zero(f) and f[4] == "emergency"
                        for f in after[first_zero:first_zero + SETTLED_FRAMES])}


async def one_try(http, auth: dict, telemetry: Telemetry, rng: random.Random) -> dict:
    status = (await http.get("/api/status")).json()
    if status["stop"]["latched"]:
        (await http.post("/api/reset", headers=auth)).raise_for_status()
    if status["driver"]["state"] != "enabled":
        (await http.post("/api/driver/enable", headers=auth)).raise_for_status()
    x = (await http.get("/api/status")).json()["sample"]["x"]
    body = {"kind": "translate", "x_m": -0.4 if x > 0.6 else 0.4, "settle_s": 5.0}
    (await http.post("/api/maneuver", headers=auth, json=body)).raise_for_status()
    await asyncio.sleep(rng.uniform(0.3, 1.0))
    sent = time.time()
    answer = (await http.post("/api/estop", json={"reason": "bench_estop"})).json()
    answered = time.time()
    since = answer["since"]
    await telemetry.wait_for(lambda fs: sum(1 for f in fs if f[1] > since and _zero(f))
                             > SETTLED_FRAMES)
    run = (await http.get("/api/status")).json()["run"]["last"]
    return {**latency(telemetry.frames, since, sent), "run": run["status"],
            "reason": run["reason"], "ms_answer": (answered - sent) * 1e3}


async def measure(url: str, ws_url: str, auth: dict, tries: int, clients: int,
                  seed: int = 1) -> dict:
    """`tries` e-stops mid-maneuver with `clients` full-rate clients connected."""
    import httpx

    crowd = probe.spawn_clients(ws_url, clients, time.time(), float("inf"))
    telemetry = Telemetry()
    follower = asyncio.create_task(telemetry.follow(ws_url))
    rng, results = random.Random(seed), []
    try:
        async with httpx.AsyncClient(base_url=url, timeout=10) as http:
            await telemetry.wait_for(lambda fs: len(fs) > 10)
            deadline = time.monotonic() + 30
            while (await http.get("/api/status")).json()["telemetry"]["clients"] <= clients:
                if time.monotonic() > deadline:   # every client connected before the first try
                    raise TimeoutError(f"{clients} clients did not connect within 30 s")
                await asyncio.sleep(0.1)
            for _ in range(tries):
                results.append(await one_try(http, auth, telemetry, rng))
            clients_seen = (await http.get("/api/status")).json()["telemetry"]["clients"]
    finally:
        follower.cancel()
        crowd_report = probe.stop_clients(crowd)
    seqs = [f[0] for f in telemetry.frames]
    return {"tries": results, "clients_connected": clients_seen - 1, "crowd": crowd_report,
            "gaps": sum(b - a - 1 for a, b in zip(seqs, seqs[1:]))}


def spread(values) -> str:
    return f"min {min(values):g} / median {statistics.median(values):g} / max {max(values):g}"


def report(r: dict) -> None:
    tries = r["tries"]
    ticks, ms = [t["ticks"] for t in tries], [round(t["ms"], 2) for t in tries]
    print(f"{len(tries)} e-stops mid-maneuver, {r['clients_connected']} other WebSocket clients "
          "connected at full rate:")
    print(f"  ticks from the stop latching to the first zero-output tick: {spread(ticks)} "
          f"(target <= 2)")
    print(f"  milliseconds, same: {spread(ms)}")
    print(f"  from the client sending the request: ticks {spread([t['ticks_from_send'] for t in tries])}"
          f", ms {spread([round(t['ms_from_send'], 2) for t in tries])}; the answer came after "
          f"{spread([round(t['ms_answer'], 2) for t in tries])} ms")
    print(f"  moving before the stop: {sum(t['moving_before'] for t in tries)}/{len(tries)}; output "
          f"held at zero for the next {SETTLED_FRAMES} frames: {sum(t['held'] for t in tries)}/"
          f"{len(tries)}; runs aborted: {sum(t['run'] == 'aborted' for t in tries)}/{len(tries)}")
    counts = r["crowd"]["counts"]
    print(f"  the other clients received {min(counts)}-{max(counts)} frames each; frames missing "
          f"from the measuring client's stream: {r['gaps']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=int, default=20)
    parser.add_argument("--clients", type=int, default=20)
    args = parser.parse_args()
    print(f"machine: {probe.machine()}", flush=True)
    with tempfile.TemporaryDirectory() as tmp, probe.DaemonProcess(tmp) as daemon:
        report(asyncio.run(measure(daemon.url, daemon.ws_url, daemon.auth, args.tries,
                                   args.clients)))


if __name__ == "__main__":
    main()
