"""Bench: the model workbench on a 60 s, 100 Hz recording with a hidden effect.

Targets (issue 5): `diagnose` with every candidate of the vocabulary under 10 s on this 2-core
machine (aim 2 s); `compare` under 0.5 s; `identify friction` under 20 ms.
Baseline, run in the same process: one free simulation of the whole recording through the
plant (sim.plant.simulate), the least any model comparison must do; ratios are given against it.
Each figure is the best of a few runs (the machine is shared); the first, compiling call of
every kernel is made before timing.
Run: .venv/bin/python bench/bench_workbench.py
"""

from __future__ import annotations

import time

import numpy as np

from antiswing.config import default_config
from antiswing.ident import friction_ls, synth, workbench
from antiswing.ident.predict import restart_states
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.effects import get, make_spec
from antiswing.sim.plant import simulate

SECONDS = 60.0
TARGETS_S = {"diagnose": 10.0, "compare": 0.5, "identify friction": 0.020}


def best_of(repeats: int, work) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    config = default_config()
    hidden = [make_spec(get("stribeck_friction"), "x", {"static_excess_v": 1.0,
                                                        "stribeck_speed": 0.03})]
    series = synth.generate_series(config, hidden, seconds=SECONDS, seed=1)
    model = CraneModel.from_config(config)
    state0 = restart_states(series, model, model.params(), np.array([0]))[0]
    inputs = np.column_stack([series.u, np.zeros(len(series))])[:-1]

    def baseline():
        simulate(model.params(), state0, inputs)

    operations = {
        "compare": lambda: workbench.compare(series),
        "diagnose": lambda: workbench.diagnose(series),
        "identify friction": lambda: friction_ls.identify(series, "x"),
    }
    for work in (baseline, *operations.values()):  # compile / warm every kernel
        work()
    base = best_of(5, baseline)
    print(f"recording: {SECONDS:g} s at 100 Hz ({len(series)} samples), hidden "
          f"{hidden[0].label}, {len(workbench.dg.candidates(model))} candidates")
    print(f"baseline  free simulation of the recording: {1e3 * base:8.2f} ms")
    for name, work in operations.items():
        seconds = best_of(1 if name == "diagnose" else 5, work)
        target = TARGETS_S[name]
        verdict = "ok" if seconds < target else "OVER TARGET"
        print(f"{name:18s} {1e3 * seconds:9.1f} ms   {seconds / base:7.1f}x baseline   "
              f"target < {1e3 * target:g} ms: {verdict}")
    doc = workbench.diagnose(series)
    print(f"diagnose found: {doc['missing']} (hidden: {hidden[0].label})")


if __name__ == "__main__":
    main()
