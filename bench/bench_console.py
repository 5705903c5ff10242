"""Bench: the console's per-frame work and its telemetry link, against named baselines.

Targets: posing the 3D crane for one telemetry frame far inside the 33 ms of a 30 Hz frame
(baseline: re-creating the moving nodes every frame); a live-plot redraw far inside its 250 ms
period; telemetry from a real daemon at 30 Hz arriving within a few ticks (baseline: the full
100 Hz stream).
Run: .venv/bin/python bench/bench_console.py
"""

from __future__ import annotations

import math
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import viser

from antiswing.console.client import DaemonClient, TelemetryStream, wait_until_up
from antiswing.console.plots import LivePlots
from antiswing.console.scene import CraneDimensions, CraneScene, load_in_jib

FRAME_BUDGET_MS = 1000 / 30


def frames(n: int) -> list[dict]:
    t = np.arange(n) * 0.03
    return [{"t": float(ti), "seq": i, "x": 0.3 + 0.2 * math.sin(ti), "gamma": 0.5 * ti,
             "phi": 0.1 * math.sin(4 * ti), "theta": 0.05 * math.cos(4 * ti), "L": 0.9,
             "x_ref": 0.3, "gamma_ref": None} for i, ti in enumerate(t)]


def rebuild(server, scene: CraneScene, frame: dict) -> None:
    """The baseline: draw the moving parts anew instead of moving them."""
    load = load_in_jib(frame["x"], frame["phi"], frame["theta"], frame["L"])
    s = server.scene
    s.add_frame("/jib", show_axes=False, wxyz=(math.cos(frame["gamma"] / 2), 0, 0,
                                               math.sin(frame["gamma"] / 2)),
                position=(0, 0, scene.dims.tower_height))
    s.add_box("/jib/trolley", dimensions=(0.10, 0.09, 0.04), position=(frame["x"], 0, 0))
    s.add_line_segments("/jib/cable", np.array([[[frame["x"], 0, 0], load]]), (40, 40, 40))
    s.add_icosphere("/jib/load", radius=0.04, position=load)


def time_per_call(fn, items) -> float:
    start = time.perf_counter()
    for item in items:
        fn(item)
    return (time.perf_counter() - start) / len(items) * 1e3


def bench_scene_and_plots() -> None:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = CraneScene(server.scene, CraneDimensions.for_crane(0.9, 1.2))
        data = frames(3000)

        def pose(frame):
            with server.atomic():
                scene.update(frame)
        pose(data[0])
        t_pose = time_per_call(pose, data)
        t_rebuild = time_per_call(lambda f: rebuild(server, scene, f), data[:1000])
        print(f"scene pose per frame: {t_pose * 1e3:.0f} us ({FRAME_BUDGET_MS / t_pose:.0f}x "
              f"inside the 33 ms frame); baseline re-creating nodes: {t_rebuild * 1e3:.0f} us, "
              f"x{t_rebuild / t_pose:.1f}")
        live = LivePlots(server.gui)
        window = frames(600)   # 20 s at 30 Hz
        t_plot = time_per_call(live.update, [window] * 50)
        print(f"live plots redraw (3 charts x 600 samples): {t_plot:.2f} ms "
              f"({250 / t_plot:.0f}x inside its 250 ms period)")
    finally:
        server.stop()


def stream_latency(client: DaemonClient, rate_hz: float, seconds: float) -> tuple[float, list]:
    stream = TelemetryStream(client.telemetry_url(rate_hz), keep=100_000)
    stream.start()
    while not stream.connected:
        time.sleep(0.01)
    latencies, seen, start = [], 0, time.monotonic()
    while time.monotonic() - start < seconds:
        history = stream.snapshot()
        now = time.time()
        latencies += [(now - f["wall"]) * 1e3 for f in history[seen:]]
        seen = len(history)
        time.sleep(0.002)
    stream.stop()
    return seen / seconds, latencies


def bench_telemetry(seconds: float = 4.0) -> None:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    with tempfile.TemporaryDirectory() as root:
        daemon = subprocess.Popen(
            [sys.executable, "-m", "antiswing.cli", "daemon", "--port", str(port),
             "--token-file", str(Path(root) / "token"), "--data-dir", root,
             "--log-level", "error"], stdout=subprocess.DEVNULL)
        try:
            client = DaemonClient(f"http://127.0.0.1:{port}")
            wait_until_up(client, 60)
            for rate, label in ((30.0, "console, ?rate=30"), (100.0, "baseline, full 100 Hz")):
                per_s, lat = stream_latency(client, rate, seconds)
                print(f"telemetry {label}: {per_s:.1f} frames/s, latency median "
                      f"{statistics.median(lat):.1f} ms, p99 {np.percentile(lat, 99):.1f} ms "
                      f"(the 100 Hz tick is 10 ms)")
            client.close()
        finally:
            daemon.terminate()
            daemon.wait(15)


if __name__ == "__main__":
    bench_scene_and_plots()
    bench_telemetry()
