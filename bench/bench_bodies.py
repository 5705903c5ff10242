"""Benchmark: large request bodies neither stall the 100 Hz loop nor delay an e-stop.

`antiswing daemon` on the simulated crane (its own process, real uvicorn on 127.0.0.1, started
as bench_daemon.py does), measured three times in this run: alone (the baseline); while 6
clients send 10 MB JSON bodies (an object of 700 000 keys) back to back: two with
Content-Length to /api/lease, two chunked to /api/maneuver without a token, two chunked to
/api/controller with it; and while the same 6 clients send the same requests with 1.4 kB
bodies (the second baseline: the same flood of requests, nothing large). In each phase: missed
ticks (started more than a period late, and deadlines skipped; target 0 under load), tick
lateness p99, and the latency of e-stops sent while the trolley jogs, from the POST to the first
telemetry frame with zero drive output (target <= 2 ticks under load). The clients run in their
own process at the lowest priority: on one machine their sending would otherwise compete with
the daemon for the CPU, which a remote client does not. Prints the phases and their ratios.

    .venv/bin/python bench/bench_bodies.py [--seconds 20] [--estops 10] [--megabytes 10]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_daemon import PERIOD, _frames, _handshake, _pong, machine, ms, start_daemon  # noqa: E402

# (method, path, chunked, with the token)
SMALL_MB = 0.0015     # the second baseline's bodies: 105 keys, 1.4 kB, within the bound
CLIENTS = (("POST", "/api/lease", False, False), ("POST", "/api/lease", False, False),
           ("POST", "/api/maneuver", True, False), ("POST", "/api/maneuver", True, False),
           ("PUT", "/api/controller", True, True), ("PUT", "/api/controller", True, True))


# --- the load: raw sockets, so that the client side costs next to nothing ----------------------
def big_body(megabytes: float) -> bytes:
    """An object of 70 000 keys a megabyte (10 MB: the 700 000 keys of the issue)."""
    keys = max(1, int(70_000 * megabytes))
    return json.dumps({f"k{i}": i for i in range(keys)}).encode()


def _request(port: int, method: str, path: str, chunked: bool, token: str | None,
             body: bytes) -> tuple:
    """One request with `body`; (status, response bytes, seconds). The server may answer and
    close before the body is sent: that is the point, not an error."""
    head = [f"{method} {path} HTTP/1.1", f"Host: 127.0.0.1:{port}",
            "Content-Type: application/json",
            "Connection: close"]
    head += ["Transfer-Encoding: chunked"] if chunked else [f"Content-Length: {len(body)}"]
    head += [f"Authorization: Bearer {token}"] if token else []
    start = time.perf_counter()
    with socket.create_connection(("127.0.0.1", port)) as sock:
        try:
            sock.sendall(("\r\n".join(head) + "\r\n\r\n").encode())
            step = 1 << 16
            for at in range(0, len(body), step):
                piece = body[at:at + step]
                sock.sendall(b"%x\r\n%s\r\n" % (len(piece), piece) if chunked else piece)
            if chunked:
                sock.sendall(b"0\r\n\r\n")
        except (BrokenPipeError, ConnectionResetError):
            pass
        reply = b""
        try:
            while chunk := sock.recv(1 << 16):
                reply += chunk
        except ConnectionResetError:
            pass
    status = int(reply.split(b" ", 2)[1]) if reply.startswith(b"HTTP/") else 0
    return status, len(reply), time.perf_counter() - start


def run_load(port: int, token: str, megabytes: float, end: float) -> dict:
    os.nice(19)
    body, results = big_body(megabytes), []

    def client(method, path, chunked, with_token):
        while time.time() < end:
            results.append((path, *_request(port, method, path, chunked,
                                             token if with_token else None, body)))

    threads = [threading.Thread(target=client, args=spec) for spec in CLIENTS]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return {"requests": results}


# --- the measurement ---------------------------------------------------------------------------
class Telemetry(threading.Thread):
    """Every frame's (seq, wall, u_x, mode), read off a lean WebSocket client."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.sock, rest = _handshake(url.replace("http", "ws") + "/api/telemetry")
        self.buffer, self.frames, self.running = bytearray(rest), [], True

    def stop(self) -> None:
        """Leave, so that the daemon's shutdown need not wait for this connection."""
        self.running = False
        self.join()
        self.sock.close()

    def run(self) -> None:
        self.sock.setblocking(True)
        self.sock.settimeout(0.5)
        while self.running:
            try:
                self.buffer += self.sock.recv(1 << 16)
            except TimeoutError:
                continue
            for opcode, payload in _frames(self.buffer):
                if opcode == 0x9:
                    _pong(self.sock, payload)
                    self.sock.settimeout(0.5)        # _pong leaves it non-blocking
                elif opcode == 0x1:
                    frame = json.loads(payload)
                    if "seq" in frame:
                        self.frames.append((frame["seq"], frame["wall"], frame["u_x"],
                                            frame["mode"]))


def estop_latency(client, telemetry: Telemetry, auth: dict, direction: int) -> float:
    """Jog, e-stop, and the seconds from the POST to the first frame with zero output."""
    client.post("/api/reset", headers=auth).raise_for_status()
    client.post("/api/driver/enable", headers=auth).raise_for_status()
    client.post("/api/jog", headers=auth, json={"x_dot": 0.2 * direction, "hold_s": 1.0}) \
        .raise_for_status()
    time.sleep(0.3)
    seen = len(telemetry.frames)
    sent = time.time()
    client.post("/api/estop", json={"reason": "bench"}).raise_for_status()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        for seq, wall, u_x, mode in telemetry.frames[seen:]:
            if wall >= sent and u_x == 0 and mode == "emergency_stop":
                return wall - sent
        time.sleep(0.005)
    raise SystemExit("no frame with zero output within 10 s of the e-stop")


def phase(url: str, auth: dict, telemetry: Telemetry, args, megabytes: float | None) -> dict:
    """One measurement; `megabytes`: the size of the 6 clients' bodies (None: no clients)."""
    import httpx

    with httpx.Client(base_url=url, timeout=30) as client:
        client.post("/api/loop/reset-stats", headers=auth).raise_for_status()
        end = time.time() + args.seconds
        loader = None
        if megabytes is not None:
            token = auth["Authorization"].split()[1]
            loader = subprocess.Popen([sys.executable, __file__, "--load-only",
                                       url.rsplit(":", 1)[1], token, str(megabytes),
                                       str(end)], stdout=subprocess.PIPE, text=True)
            time.sleep(1.0)                       # the bodies are flowing
        gap = (end - time.time() - 1.0) / args.estops
        latencies = []
        for k in range(args.estops):
            start = time.monotonic()
            latencies.append(estop_latency(client, telemetry, auth, (-1) ** k))
            time.sleep(max(0.0, gap - (time.monotonic() - start)))
        time.sleep(max(0.0, end - time.time()))
        status = client.get("/api/status", timeout=60).json()
    requests = json.loads(loader.communicate()[0])["requests"] if loader else []
    return {"loop": status["loop"], "estop_s": np.array(latencies), "requests": requests}


def report_phase(name: str, r: dict) -> None:
    loop, late = r["loop"], r["loop"]["lateness_ms"]
    lat = r["estop_s"]
    print(f"{name} (control thread {'SCHED_FIFO' if loop['realtime'] else 'not real-time'}): "
          f"{late['count']} ticks; missed ticks (started > 10 ms late) "
          f"{loop['late_ticks']}, deadlines skipped {loop['missed_ticks']}, overruns "
          f"{loop['overruns']}; lateness p99 {late['p99']:.3f} ms, max {late['max']:.2f} ms")
    print(f"  e-stop to zero output ({len(lat)} e-stops): median {ms(lat, 50):.2f} ms "
          f"({ms(lat, 50) / (PERIOD * 1e3):.2f} ticks), max {lat.max() * 1e3:.2f} ms "
          f"({math.ceil(lat.max() / PERIOD)} ticks)")
    if r["requests"]:
        statuses: dict = {}
        for path, status, _, _ in r["requests"]:
            statuses.setdefault(path, {}).setdefault(status, 0)
            statuses[path][status] += 1
        seconds = np.array([q[3] for q in r["requests"]])
        print(f"  load: {len(r['requests'])} bodies answered, statuses {statuses}; answer time "
              f"median {ms(seconds, 50):.1f} ms, max {seconds.max() * 1e3:.1f} ms; largest "
              f"answer {max(q[2] for q in r['requests'])} bytes")


def ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}" if b else ("1.00" if a == b else "inf (baseline 0)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="each phase (default 20)")
    parser.add_argument("--estops", type=int, default=10, help="e-stops per phase (default 10)")
    parser.add_argument("--megabytes", type=float, default=10.0, help="size of each body")
    parser.add_argument("--load-only", nargs=4, metavar=("PORT", "TOKEN", "MB", "END"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.load_only:
        port, token, megabytes, end = args.load_only
        print(json.dumps(run_load(int(port), token, float(megabytes), float(end))))
        return
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory() as tmp:
        proc, url, auth = start_daemon(Path(tmp))
        try:
            telemetry = Telemetry(url)
            telemetry.start()
            base = phase(url, auth, telemetry, args, None)
            loaded = phase(url, auth, telemetry, args, args.megabytes)
            small = phase(url, auth, telemetry, args, SMALL_MB)
            telemetry.stop()
            rss = next(line for line in Path(f"/proc/{proc.pid}/status").read_text()
                       .splitlines() if line.startswith("VmHWM"))
        finally:
            proc.terminate()
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                print("the daemon did not stop within 20 s of SIGTERM; its log ends:\n" +
                      "".join((Path(tmp) / "daemon.log").read_text().splitlines(True)[-15:]))
                proc.kill()
                proc.wait()
    report_phase("baseline, no load", base)
    report_phase(f"under 6 clients sending {args.megabytes:g} MB bodies", loaded)
    small_name = f"{len(big_body(SMALL_MB))}-byte bodies"
    report_phase(f"under the same 6 clients sending {small_name} (within the bound)", small)
    for name, b in (("no load", base), (small_name, small)):
        print(f"ratios {args.megabytes:g} MB bodies / {name}: missed ticks "
              f"{ratio(loaded['loop']['late_ticks'], b['loop']['late_ticks'])}, lateness p99 "
              f"{ratio(loaded['loop']['lateness_ms']['p99'], b['loop']['lateness_ms']['p99'])}, "
              f"e-stop median {ratio(ms(loaded['estop_s'], 50), ms(b['estop_s'], 50))}, "
              f"e-stop max {ratio(loaded['estop_s'].max(), b['estop_s'].max())}")
    print(f"daemon peak RSS: {rss.split(':', 1)[1].strip()}")


if __name__ == "__main__":
    main()
