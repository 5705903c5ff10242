"""`antiswing demo`: a simulated transfer of the load, printed as a table and saved as a plot."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.params import default_config, load_config
from antiswing.sim.plant import CONTROL_DT, as_inputs, simulate


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo", help="simulate a shaped trolley transfer and show what the crane did",
        description="Moves the trolley by --distance with a zero-vibration shaped bang-bang "
                    "acceleration (two half-period-spaced pulses, friction fed forward), through "
                    "the full nonlinear plant; prints the motion and writes a plot.")
    parser.add_argument("--config", type=Path, default=None, help="crane parameter file")
    parser.add_argument("--distance", type=float, default=0.5, help="transfer distance [m]")
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    parser.set_defaults(func=run)


def shaped_transfer(config, distance: float, accel: float = 0.4):
    """Commands of a rest-to-rest transfer whose acceleration pulses are each split in two half a
    swing period apart (a ZV input shaper), so the swing they excite cancels."""
    crane = config.crane
    half_period = crane.swing_period_s / 2.0
    pulse = math.sqrt(abs(distance) / accel)  # bang-bang: accelerate, decelerate, each `pulse` s
    total = 2.0 * pulse + half_period + 2.0 * crane.swing_period_s
    t = np.arange(0.0, total, CONTROL_DT)
    bang = np.where(t < pulse, 1.0, 0.0) - np.where((t >= pulse) & (t < 2 * pulse), 1.0, 0.0)
    shifted = np.interp(t - half_period, t, bang, left=0.0)
    acceleration = math.copysign(accel, distance) * 0.5 * (bang + shifted)
    velocity = np.cumsum(acceleration) * CONTROL_DT
    velocity[t >= 2.0 * pulse + half_period] = 0.0  # at rest: no friction to feed forward
    fr = config.friction("x")
    friction = np.where(velocity > 1e-4, fr.c_pos + fr.b_pos * velocity,
                        np.where(velocity < -1e-4, -fr.c_neg + fr.b_neg * velocity, 0.0))
    # volts: the paper's motor model ẍ = Kmx·u, plus the friction to cancel (eq. 22)
    return t, acceleration / crane.motor_gain_x + friction


def run(args: argparse.Namespace) -> int:
    config = load_config(args.config) if args.config else default_config()
    t, u_x = shaped_transfer(config, args.distance)
    model = CraneModel.from_config(config)
    x0 = config.limits.x_min_m + 0.1
    states = simulate(model.params(), model.initial_state(x=x0), as_inputs(u_x, 0.0))
    print(f"shaped transfer of {args.distance} m, cable {config.crane.cable_length_m} m, "
          f"swing period {config.crane.swing_period_s:.2f} s", file=sys.stderr)
    print(f"{'t [s]':>7} {'u_x [V]':>8} {'x [m]':>8} {'phi [deg]':>10}")
    for k in range(0, len(t), 25):
        print(f"{t[k]:7.2f} {u_x[k]:8.3f} {states[k, ix.X]:8.4f} "
              f"{math.degrees(states[k, ix.PHI]):10.3f}")
    tail = states[-int(config.crane.swing_period_s / CONTROL_DT):]
    print(f"moved {states[-1, ix.X] - x0:.4f} m; residual swing "
          f"{math.degrees(np.abs(tail[:, ix.PHI]).max()):.3f} deg", file=sys.stderr)
    args.out.mkdir(parents=True, exist_ok=True)
    figure = args.out / "demo.png"
    plot(t, u_x, states, figure)
    print(f"plot: {figure}", file=sys.stderr)
    return 0


def plot(t, u_x, states, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    axes[0].plot(t, u_x)
    axes[0].set_ylabel("u_x [V]")
    axes[1].plot(t, states[:-1, ix.X])
    axes[1].set_ylabel("x [m]")
    axes[2].plot(t, np.degrees(states[:-1, ix.PHI]))
    axes[2].set_ylabel("φ [deg]")
    axes[2].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
