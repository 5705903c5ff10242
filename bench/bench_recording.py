"""Benchmark of recordings and sensors: reading 60 s x 100 Hz x 12 columns (target well under
50 ms) against a plain csv-module reader, the live writer's cost per row against an unsynced
file write, and the encoder model per sample.

Run: .venv/bin/python bench/bench_recording.py
"""

from __future__ import annotations

import csv
import tempfile
import time
from pathlib import Path

import numpy as np

from antiswing.config import default_config
from antiswing.recording import (REQUIRED_COLUMNS, RecordingWriter, read_recording,
                                     write_recording)
from antiswing.sim import layout as ix
from antiswing.sim.sensors import Sensors

ROWS = 60 * 100
EXTRAS = ("L", "x_ref", "gamma_ref", "u_x_applied", "u_gamma_applied")


def best_of(fn, repeats=7) -> float:
    """Smallest wall time of several runs [s]: the least disturbed by the other jobs."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def sample_columns() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    states = np.zeros((ROWS, ix.N_STATE))
    states[:, :4] = np.cumsum(rng.normal(0, 1e-3, (ROWS, 4)), axis=0)
    measured = Sensors("realistic", noise_counts=0.5, seed=1).measure_many(states)
    columns = {"t": 0.01 * np.arange(ROWS)}
    columns.update(zip(("x", "gamma", "phi", "theta"), measured.T))
    columns["u_x"], columns["u_gamma"] = rng.normal(size=(2, ROWS))
    for name in EXTRAS:
        columns[name] = rng.normal(size=ROWS)
    return columns


def csv_module_reader(path: Path) -> dict[str, np.ndarray]:
    """The baseline: the standard library's csv reader and float() per cell."""
    with open(path, newline="") as handle:
        reader = csv.reader(handle)
        names = next(reader)
        values = [[float(cell) for cell in row] for row in reader]
    table = np.array(values)
    return {name: table[:, i] for i, name in enumerate(names)}


def bench_read(folder: Path) -> None:
    path = write_recording(folder / "r.csv", sample_columns(), default_config())
    ours = best_of(lambda: read_recording(path))
    baseline = best_of(lambda: csv_module_reader(path))
    bare = best_of(lambda: np.loadtxt(path, delimiter=",", skiprows=1))
    print(f"read {ROWS} rows x {len(REQUIRED_COLUMNS) + len(EXTRAS)} columns "
          f"({path.stat().st_size / 1e6:.2f} MB): read_recording {ours * 1e3:.1f} ms "
          f"(target < 50 ms: {'met' if ours < 0.05 else 'MISSED'}); baseline csv module + "
          f"float() {baseline * 1e3:.1f} ms, ratio {baseline / ours:.2f}x; bare np.loadtxt "
          f"without validation {bare * 1e3:.1f} ms, ratio {bare / ours:.2f}x")
    write = best_of(lambda: write_recording(folder / "w.csv", sample_columns(), None), 3)
    print(f"write_recording of the same: {write * 1e3:.1f} ms")


def bench_writer(folder: Path) -> None:
    rows = [dict(zip(REQUIRED_COLUMNS + EXTRAS, values))
            for values in np.random.default_rng(1).normal(scale=0.3, size=(2000, 12)).tolist()]
    for k, row in enumerate(rows):
        row["t"] = 0.01 * k

    def live():
        with RecordingWriter(folder / "live.csv", None, EXTRAS) as writer:
            for row in rows:
                writer.write(row)

    def unsynced():
        with open(folder / "plain.csv", "w") as handle:
            for row in rows:
                handle.write(",".join(repr(float(v)) for v in row.values()) + "\n")

    ours, baseline = best_of(live, 3) / len(rows), best_of(unsynced, 3) / len(rows)
    print(f"RecordingWriter.write: {ours * 1e6:.1f} us/row (validated, flushed each row, "
          f"fsync in a background thread), plain buffered write {baseline * 1e6:.1f} us/row, "
          f"ratio {ours / baseline:.1f}x; at 100 Hz that is {ours * 100 * 100:.3f} % of a core")


def bench_sensors() -> None:
    sensors = Sensors("realistic", noise_counts=0.5, seed=0)
    state = np.zeros(ix.N_STATE)
    one = best_of(lambda: [sensors.measure(state) for _ in range(1000)]) / 1000
    states = np.zeros((ROWS, ix.N_STATE))
    many = best_of(lambda: sensors.measure_many(states))
    print(f"Sensors.measure: {one * 1e6:.1f} us/sample; measure_many of {ROWS} states "
          f"{many * 1e3:.2f} ms ({many / ROWS * 1e9:.0f} ns/sample, "
          f"{one / (many / ROWS):.0f}x cheaper per sample than one at a time)")


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        bench_read(Path(folder))
        bench_writer(Path(folder))
    bench_sensors()


if __name__ == "__main__":
    main()
