"""Plots of the console: the live telemetry window and a finished run's recording (uPlot charts)."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

from antiswing.recording import Recording, read_recording

DEG = 180.0 / math.pi
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")
MAX_POINTS = 1500       # a chart of a long run is decimated to this many samples


def column(frames: list[dict], key: str, scale: float = 1.0) -> np.ndarray:
    """One telemetry field over `frames` (absent or null → NaN), times `scale`."""
    values = [frame.get(key) for frame in frames]
    return np.array([math.nan if v is None else v * scale for v in values], dtype=float)


def with_fallback(values: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """`values` where known, else `fallback`: uPlot cannot draw NaN, and where the daemon holds
    no reference (drives off) the reference is, in effect, wherever the crane is."""
    return np.where(np.isnan(values), fallback, values)


def decimated(values: np.ndarray, max_points: int = MAX_POINTS) -> np.ndarray:
    """Every k-th sample so at most `max_points` remain; the last sample is always kept."""
    step = max(1, math.ceil(len(values) / max_points))
    if step == 1:
        return values
    return np.append(values[:-1:step], values[-1])


def arrival_time(t: np.ndarray, *references: np.ndarray) -> float:
    """When the reference stopped moving: the last change of any reference (t[0] if none)."""
    last = 0
    for ref in references:
        moving = np.flatnonzero(np.abs(np.diff(ref)) > 1e-9)
        if moving.size:
            last = max(last, int(moving[-1]) + 1)
    return float(t[last])


def swing_summary(recording: Recording) -> dict[str, float]:
    """Peak swing over the run and residual swing after arrival (docs/formats.md §3 names), in deg."""
    t, phi, theta = recording.t, recording["phi"], recording["theta"]
    refs = [recording[name] for name in ("x_ref", "gamma_ref") if name in recording]
    refs = [np.nan_to_num(ref, nan=0.0) for ref in refs]
    t_arrive = arrival_time(t, *refs)
    after = t >= t_arrive
    return {"arrival_s": t_arrive - float(t[0]),
            "peak_swing_deg": DEG * float(np.max(np.hypot(phi, theta))),
            "residual_swing_deg": DEG * float(np.max(np.hypot(phi[after], theta[after])))}


def recording_from_csv(csv_text: str, name: str = "recording") -> Recording:
    """Parse a recording fetched from the daemon with the project's own strict reader."""
    with tempfile.TemporaryDirectory(prefix="antiswing-console-") as folder:
        path = Path(folder) / f"{name}.csv"
        path.write_text(csv_text, encoding="utf-8")
        return read_recording(path)


def _chart(gui, title: str, labels: tuple[str, ...], height: int = 170):
    series = ({"label": "t [s]"},) + tuple(
        {"label": label, "stroke": COLORS[i % len(COLORS)], "width": 1.5}
        for i, label in enumerate(labels))
    empty = tuple(np.zeros(1) for _ in range(len(labels) + 1))
    return gui.add_uplot(empty, series, title=title, height=height,
                         scales={"x": {"time": False, "auto": True}},
                         legend={"show": True})


class LivePlots:
    """The last `window_s` seconds of telemetry: trolley, slew, swing."""

    CHARTS = (("Trolley x [m]", ("x", "x_ref"), 1.0, ("x", "x_ref")),
              ("Slew γ [deg]", ("gamma", "gamma_ref"), DEG, ("γ", "γ_ref")),
              ("Swing [deg]", ("phi", "theta"), DEG, ("φ", "θ")))

    def __init__(self, gui, window_s: float = 20.0) -> None:
        self.window_s = window_s
        self.charts = [_chart(gui, title, labels) for title, _, _, labels in self.CHARTS]

    def update(self, frames: list[dict]) -> None:
        if len(frames) < 2:
            return
        t = column(frames, "t")
        keep = t >= t[-1] - self.window_s
        t = t[keep] - t[-1]   # seconds before now: the newest sample sits at 0
        frames = [f for f, k in zip(frames, keep) if k]
        for chart, (_, (first, second), scale, _) in zip(self.charts, self.CHARTS):
            measured = column(frames, first, scale)
            chart.data = (t, measured, with_fallback(column(frames, second, scale), measured))


class ResultPlots:
    """A recording's position, slew, swing and voltages against time."""

    CHARTS = (("Trolley x [m]", ("x", "x_ref"), 1.0),
              ("Slew γ [deg]", ("gamma", "gamma_ref"), DEG),
              ("Swing [deg]", ("phi", "theta"), DEG),
              ("Commands [V]", ("u_x", "u_gamma"), 1.0))

    def __init__(self, gui) -> None:
        self.charts = [_chart(gui, title, keys) for title, keys, _ in self.CHARTS]

    def show(self, recording: Recording) -> None:
        t = decimated(recording.t - recording.t[0])
        for chart, (_, (first, second), scale) in zip(self.charts, self.CHARTS):
            measured = recording[first]
            other = recording[second] if second in recording else np.full_like(measured, np.nan)
            chart.data = (t, decimated(measured) * scale,
                          decimated(with_fallback(other, measured)) * scale)
