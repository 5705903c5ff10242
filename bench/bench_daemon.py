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
import base64
import json
import os
import platform
import selectors
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

PERIOD = 0.01
CLIENT_PROCESSES = 2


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


# --- WebSocket clients (run in child processes) ------------------------------------------------
# A lean client: handshake, then parse the server's (unmasked) frames straight off the socket and
# read only the `wall` time stamp. A full client library decoding JSON costs ~0.1 ms a frame;
# 2000 frames a second of that would take the whole 2-core machine and measure the clients.
def _handshake(url: str) -> socket.socket:
    host_port, _, path = url.removeprefix("ws://").partition("/")
    host, _, port = host_port.partition(":")
    sock = socket.create_connection((host, int(port)))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall((f"GET /{path} HTTP/1.1\r\nHost: {host_port}\r\nUpgrade: websocket\r\n"
                  f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                  "Sec-WebSocket-Version: 13\r\n\r\n").encode())
    reply = b""
    while b"\r\n\r\n" not in reply:
        reply += sock.recv(4096)
    if b" 101 " not in reply.split(b"\r\n", 1)[0]:
        raise SystemExit(f"WebSocket handshake refused: {reply[:80]!r}")
    sock.setblocking(False)
    return sock, reply.split(b"\r\n\r\n", 1)[1]


def _frames(buffer: bytearray):
    """(opcode, payload) of the complete frames at the front of `buffer` (consumed)."""
    out = []
    while len(buffer) >= 2:
        size, offset = buffer[1] & 0x7F, 2
        if size == 126:
            if len(buffer) < 4:
                break
            size, offset = int.from_bytes(buffer[2:4], "big"), 4
        elif size == 127:
            if len(buffer) < 10:
                break
            size, offset = int.from_bytes(buffer[2:10], "big"), 10
        if len(buffer) < offset + size:
            break
        out.append((buffer[0] & 0x0F, bytes(buffer[offset:offset + size])))
        del buffer[:offset + size]
    return out


def _pong(sock: socket.socket, payload: bytes) -> None:
    """Answer the server's keep-alive ping (uvicorn closes a silent client after 40 s)."""
    mask = os.urandom(4)
    body = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    sock.setblocking(True)
    sock.sendall(bytes([0x8A, 0x80 | len(payload)]) + mask + body)
    sock.setblocking(False)


def _wall(payload: bytes) -> float | None:
    at = payload.find(b'"wall":')
    if at < 0:
        return None
    end = payload.find(b",", at)
    return float(payload[at + 7:end])


def run_clients(url: str, n: int, start: float, end: float) -> dict:
    # Where permitted, the clients run at the daemon's raised priority: the machine's other
    # load should not queue the frames they time (their own scheduling is not the daemon's).
    try:
        os.setpriority(os.PRIO_PROCESS, 0, -10)
    except (PermissionError, OSError):
        pass
    selector = selectors.DefaultSelector()
    for i in range(n):
        sock, rest = _handshake(url)
        selector.register(sock, selectors.EVENT_READ, [bytearray(rest), 0])
    latencies: list[float] = []
    while time.time() < end:
        for key, _ in selector.select(timeout=0.5):
            buffer = key.data[0]
            buffer += key.fileobj.recv(1 << 16)
            now = time.time()
            for opcode, payload in _frames(buffer):
                if opcode == 0x9:
                    _pong(key.fileobj, payload)
                    continue
                wall = _wall(payload)
                if wall is not None and start <= now < end:
                    latencies.append(now - wall)
                    key.data[1] += 1
    counts = [key.data[1] for key in selector.get_map().values()]
    for key in list(selector.get_map().values()):
        key.fileobj.close()
    return {"latencies": latencies, "counts": counts}


# --- the daemon under load --------------------------------------------------------------------
def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start_daemon(workdir: Path, *extra: str,
                 command: tuple[str, ...] = (sys.executable, "-m", "antiswing.cli", "daemon")
                 ) -> tuple[subprocess.Popen, str, dict]:
    """`command` (by default `antiswing daemon`) with --port, --data-dir, --token-file."""
    import httpx

    from antiswing.daemon.server import free_port

    port = free_port()
    log = open(workdir / "daemon.log", "w")
    proc = subprocess.Popen([*command, "--port", str(port),
                             "--data-dir", str(workdir / "data"),
                             "--token-file", str(workdir / "token"), *extra],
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


def _spawn(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, *args], stdout=subprocess.PIPE, text=True)


def run_daemon_under_load(seconds: float, clients: int, rest_rate: float,
                          realtime: bool = True) -> dict:
    import httpx

    with tempfile.TemporaryDirectory() as tmp:
        proc, url, auth = start_daemon(Path(tmp), *([] if realtime else ["--no-realtime"]))
        try:
            httpx.post(url + "/api/driver/enable", headers=auth).raise_for_status()
            start = time.time() + 3.0             # time for every client to connect
            end = start + seconds
            ws_url = url.replace("http", "ws") + "/api/telemetry"
            shares = [clients // CLIENT_PROCESSES + (i < clients % CLIENT_PROCESSES)
                      for i in range(CLIENT_PROCESSES)]
            children = [_spawn("--clients-only", ws_url, str(n), str(start), str(end))
                        for n in shares if n]
            time.sleep(max(0.0, start - time.time()))
            httpx.post(url + "/api/loop/reset-stats", headers=auth).raise_for_status()
            beside = _spawn("--baseline-only", "--seconds", str(seconds))
            cpu0, t0 = cpu_seconds(proc.pid), time.monotonic()
            statuses: list[int] = []
            asyncio.run(_rest(url, auth, rest_rate, end, statuses))
            cpu = (cpu_seconds(proc.pid) - cpu0) / (time.monotonic() - t0)
            loop = httpx.get(url + "/api/status").json()["loop"]
            results = [json.loads(child.communicate()[0]) for child in children]
            baseline = json.loads(beside.communicate()[0])
        finally:
            proc.terminate()
            proc.wait(20)
    return {"latencies": np.concatenate([r["latencies"] for r in results]),
            "counts": sum((r["counts"] for r in results), []), "statuses": statuses,
            "loop": loop, "cpu": cpu, "baseline_under_load": baseline}


# --- report -----------------------------------------------------------------------------------
def machine() -> str:
    model = next((line.split(":", 1)[1].strip() for line in
                  Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("model name")),
                 platform.processor())
    return (f"{os.cpu_count()} cores, {model}, Python {platform.python_version()}, "
            f"load average {os.getloadavg()[0]:.2f}")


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
    parser.add_argument("--clients-only", nargs=4, metavar=("URL", "N", "START", "END"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.baseline_only:
        late = asyncio_baseline(args.seconds)
        print(json.dumps({"p99": ms(late, 99), "p50": ms(late, 50), "max": late.max() * 1e3}))
        return
    if args.clients_only:
        url, n, start, end = args.clients_only
        print(json.dumps(run_clients(url, int(n), float(start), float(end))))
        return
    print(f"machine: {machine()}")
    base = asyncio_baseline(args.seconds)
    spin = spin_baseline(args.seconds)
    result = run_daemon_under_load(args.seconds, args.clients, args.rest_rate,
                                   realtime=not args.no_realtime)
    report(args, base, spin, result)


if __name__ == "__main__":
    main()
