"""Benchmark of the plant integrator (issue 2): speed vs real time, accuracy and speed against
scipy's solve_ivp on the same equations, and a batch of 256 parameter sets.

Run: .venv/bin/python bench/bench_sim.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from scipy.integrate import solve_ivp

from antiswing.config import default_config
from antiswing.sim import layout as ix
from antiswing.sim.integrator import derivative
from antiswing.sim.plant import CONTROL_DT, simulate, simulate_batch

SECONDS = 20.0


def test_case():
    """A 20 s run with large swings, slewing and a trolley moving out and back: commands are a
    few square pulses, friction viscous only (smooth), so solve_ivp has a well-posed reference."""
    config = default_config()
    p = ix.base_params(config)
    for block in (ix.FRIC_X, ix.FRIC_G):  # keep viscous friction, drop the non-smooth levels
        for offset in (ix.F_CP, ix.F_CN, ix.F_SP, ix.F_SN):
            p[block + offset] = 0.0
    steps = int(SECONDS / CONTROL_DT)
    t = np.arange(steps) * CONTROL_DT
    u_x = 2.0 * np.sign(np.sin(2 * np.pi * t / 5.0)) * (t < 15)
    u_g = 1.5 * np.sign(np.sin(2 * np.pi * t / 7.0)) * (t < 14)
    inputs = np.stack([u_x, u_g, np.zeros(steps)], axis=-1)
    state0 = ix.initial_state(config.crane.cable_length_m, x=0.6, phi=0.2, theta=-0.1)
    return p, state0, inputs


def solve_ivp_run(p, state0, inputs, rtol, atol):
    """solve_ivp restarted at every control step (the right way to integrate a held input)."""
    state = np.array(state0)
    out = [state.copy()]
    for u_x, u_g, l_dd in inputs:
        sol = solve_ivp(lambda t, s: derivative(s, u_x, u_g, l_dd, p), (0.0, CONTROL_DT), state,
                        method="RK45", rtol=rtol, atol=atol)
        state = sol.y[:, -1]
        out.append(state.copy())
    return np.array(out)


def error_of(states, reference):
    """Largest deviation over the run in the positions x [m], γ, φ, θ [rad]."""
    return float(np.abs(states[:, :4] - reference[:, :4]).max())


def timed(fn, repeat=5):
    best = np.inf
    result = None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats, smaller batch")
    args = parser.parse_args()
    p, state0, inputs = test_case()
    simulate(p, state0, inputs[:10])  # JIT warm-up, not timed
    print(f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
          f"python {platform.python_version()}")

    reference = solve_ivp_run(p, state0, inputs, rtol=1e-9, atol=1e-12)
    print(f"\n20 s run, 100 Hz control, RK4 sub-steps (reference: solve_ivp RK45 rtol 1e-9)")
    print(f"{'sub-steps':>9} {'time [ms]':>10} {'x real time':>12} {'max error':>10}")
    for n_sub in (1, 2, 4):
        seconds, states = timed(lambda: simulate(p, state0, inputs, substeps=n_sub))
        print(f"{n_sub:9d} {seconds * 1e3:10.2f} {SECONDS / seconds:12.0f} "
              f"{error_of(states, reference):10.2e}")

    start = time.perf_counter()
    ivp = solve_ivp_run(p, state0, inputs, rtol=1e-6, atol=1e-9)
    ivp_seconds = time.perf_counter() - start
    ivp_error = error_of(ivp, reference)
    # the cheapest sub-step count whose error is no worse than solve_ivp's
    for n_sub in (1, 2, 4, 8, 16):
        seconds, states = timed(lambda: simulate(p, state0, inputs, substeps=n_sub))
        if error_of(states, reference) <= ivp_error:
            break
    print(f"\nsolve_ivp RK45 rtol 1e-6: {ivp_seconds * 1e3:.0f} ms, error {ivp_error:.2e}")
    print(f"RK4 x{n_sub} at matched accuracy: {seconds * 1e3:.2f} ms, error "
          f"{error_of(states, reference):.2e}; speed ratio {ivp_seconds / seconds:.0f}x")

    batch = 32 if args.quick else 256
    rng = np.random.default_rng(0)
    P = np.repeat(p[None, :], batch, axis=0)
    P[:, ix.M_LOAD] *= rng.uniform(0.5, 2.0, batch)
    P[:, ix.M_TROLLEY] *= rng.uniform(0.8, 1.2, batch)
    states0 = np.repeat(state0[None, :], batch, axis=0)
    states0[:, ix.L] = rng.uniform(0.4, 1.5, batch)
    simulate_batch(P[:2], states0[:2], inputs[:10])  # warm-up
    seconds, _ = timed(lambda: simulate_batch(P, states0, inputs), repeat=3)
    print(f"\nbatch of {batch} parameter sets x 20 s (2 sub-steps, {os.cpu_count()} cores): "
          f"{seconds:.3f} s ({batch * SECONDS / seconds:.0f} x real time in total)")


if __name__ == "__main__":
    main()
