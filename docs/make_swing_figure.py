"""Draws docs/figures/swing.png, the README's picture of a simulated swing.

Shows: the trolley pushed out along the jib while the jib slews, through the full nonlinear
plant with the default crane; left, the load and trolley paths seen from above; right, the
in-plane swing φ and out-of-plane swing θ against time. Run: .venv/bin/python docs/make_swing_figure.py
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from antiswing.config import default_config
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.model import load_position
from antiswing.sim.plant import as_inputs, simulate


def main() -> None:
    config = default_config()
    model = CraneModel.from_config(config)
    t = np.arange(0.0, 8.0, 0.01)
    u_x = np.where(t < 0.8, 2.5, 0.0) - np.where((t >= 0.8) & (t < 1.6), 2.5, 0.0)
    u_g = np.where(t < 1.5, 2.6, 0.0) - np.where((t >= 1.5) & (t < 3.0), 2.6, 0.0)
    states = simulate(model.params(), model.initial_state(x=0.4), as_inputs(u_x, u_g))[:-1]
    x, gamma = states[:, ix.X], states[:, ix.GAMMA]
    load = np.array([load_position(s[ix.X], s[ix.PHI], s[ix.THETA], s[ix.L]) for s in states])
    # jib frame -> ground frame, seen from above
    load_xy = np.stack([load[:, 0] * np.cos(gamma) - load[:, 1] * np.sin(gamma),
                        load[:, 0] * np.sin(gamma) + load[:, 1] * np.cos(gamma)], axis=1)
    fig, (top, swing) = plt.subplots(1, 2, figsize=(10, 4.2))
    top.plot(x * np.cos(gamma), x * np.sin(gamma), label="trolley")
    top.plot(load_xy[:, 0], load_xy[:, 1], label="load", lw=0.8)
    for k in (0, len(t) - 1):
        top.plot([0, 1.2 * np.cos(gamma[k])], [0, 1.2 * np.sin(gamma[k])], "k-", lw=2, alpha=0.3)
    top.set_aspect("equal")
    top.set_xlabel("ground x [m]")
    top.set_ylabel("ground y [m]")
    top.set_title("seen from above (jib drawn at start and end)")
    top.legend()
    swing.plot(t, np.degrees(states[:, ix.PHI]), label="φ in-plane")
    swing.plot(t, np.degrees(states[:, ix.THETA]), label="θ out-of-plane")
    swing.set_xlabel("t [s]")
    swing.set_ylabel("swing [deg]")
    swing.set_title("positive u_x pulse: φ > 0 first; positive u_γ: θ < 0 first")
    swing.legend()
    fig.tight_layout()
    out = Path(__file__).with_name("figures") / "swing.png"
    fig.savefig(out, dpi=80)
    print(out)


if __name__ == "__main__":
    main()
