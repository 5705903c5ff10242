"""The paper's closed-loop maneuvers (43)-(44) on the simulated crane, and their figures of merit.

One 10 ms control step at a time: the plant (sim.plant.Plant, full nonlinear model with the
config's friction and any effects) is measured through the encoder model (sim.sensors), the
controller's update(t, measurement, reference) gives the volts, the plant holds them for the
step. Nothing here reads a clock: a maneuver is a pure function of its inputs.

Maneuvers (T the swing period of the config's cable): "translate" moves the trolley 0.75 m with
Δt = T/2, tf = T (43); "rotate" slews the jib 90° with Δt = T/2, tf = 2T (44) with the trolley
held at 0.95 m; "combined" does both at once.
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np

from antiswing.control.laws import make_controller
from antiswing.control.trajectory import from_times
from antiswing.errors import InputError
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.plant import CONTROL_DT, Plant
from antiswing.sim.sensors import Sensors

SWING_TOLERANCE_DEG = 0.5     # residual swing the tests and the settling time allow
X_TOLERANCE_M = 0.01
GAMMA_TOLERANCE_RAD = math.radians(1.0)


@dataclasses.dataclass(frozen=True)
class ManeuverSpec:
    name: str
    x_start: float
    x_distance: float
    gamma_distance: float
    x_timing: tuple[float, float] = (0.5, 1.0)      # (Δt, tf) in swing periods, eq. (43)
    gamma_timing: tuple[float, float] = (0.5, 2.0)  # eq. (44)

    def trajectories(self, period: float):
        x = from_times(self.x_distance, self.x_timing[0] * period, self.x_timing[1] * period,
                       start=self.x_start)
        gamma = from_times(self.gamma_distance, self.gamma_timing[0] * period,
                           self.gamma_timing[1] * period)
        return x, gamma

    def t_final(self, period: float) -> float:
        x, gamma = self.trajectories(period)
        return max(x.t_final, gamma.t_final)


MANEUVERS = {
    "translate": ManeuverSpec("translate", 0.2, 0.75, 0.0),
    "rotate": ManeuverSpec("rotate", 0.95, 0.0, math.pi / 2),
    "combined": ManeuverSpec("combined", 0.2, 0.75, math.pi / 2),
}


@dataclasses.dataclass
class ManeuverResult:
    spec: ManeuverSpec
    controller: str
    columns: dict[str, np.ndarray]     # recording columns (measured channels, volts, references)
    true_states: np.ndarray            # (K+1, N_STATE) plant states
    period: float

    def metrics(self) -> dict:
        """residual_swing_deg, settling_time_s, final_error (docs/formats.md §3 `maneuvers` entry)."""
        t, s = self.columns["t"], self.true_states
        x_target = self.spec.x_start + self.spec.x_distance
        gamma_target = self.spec.gamma_distance
        swing = np.degrees(np.maximum(np.abs(s[:, ix.PHI]), np.abs(s[:, ix.THETA])))
        after = t >= self.spec.t_final(self.period) + 3.0 * self.period
        inside = ((swing <= SWING_TOLERANCE_DEG)
                  & (np.abs(s[:, ix.X] - x_target) <= X_TOLERANCE_M)
                  & (np.abs(s[:, ix.GAMMA] - gamma_target) <= GAMMA_TOLERANCE_RAD))
        outside = np.nonzero(~inside)[0]
        if not len(outside):
            settling = 0.0
        elif outside[-1] == len(t) - 1:
            settling = None   # still outside the band at the end of the run
        else:
            settling = float(t[outside[-1] + 1])
        return {"controller": self.controller,
                "residual_swing_deg": float(swing[after].max()) if after.any() else None,
                "settling_time_s": settling,
                "final_error": {"x_m": float(s[-1, ix.X] - x_target),
                                "gamma_rad": float(s[-1, ix.GAMMA] - gamma_target)}}


def run_maneuver(config, maneuver: str, controller="fuzzy",
                 friction_compensation: bool = False, duration: float = 20.0, effects=(),
                 sensors: Sensors | None = None, **controller_params) -> ManeuverResult:
    """Run one maneuver closed-loop at 100 Hz; `sensors` defaults to realistic encoders.
    `controller` is a name for make_controller, or a controller object built elsewhere (the
    tests run laws the closed-loop check refuses, to show what it refused)."""
    if maneuver not in MANEUVERS:
        raise InputError(f"unknown maneuver {maneuver!r} (expected one of {', '.join(MANEUVERS)})")
    spec = MANEUVERS[maneuver]
    model = CraneModel.from_config(config, effects)
    period = config.crane.swing_period_s
    traj_x, traj_g = spec.trajectories(period)
    law = controller if not isinstance(controller, str) else make_controller(
        controller, config, friction_compensation=friction_compensation, **controller_params)
    sensors = Sensors("realistic") if sensors is None else sensors
    plant = Plant(model.params(), model.initial_state(x=spec.x_start))
    steps = int(round(duration / CONTROL_DT))
    t = np.arange(steps + 1) * CONTROL_DT
    xr, xr_dot, xr_ddot = traj_x.sample(t)
    gr, gr_dot, gr_ddot = traj_g.sample(t)
    states = np.empty((steps + 1, ix.N_STATE))
    measured = np.empty((steps + 1, 4))
    volts = np.empty((steps + 1, 2))
    for k in range(steps + 1):
        states[k] = plant.state
        meas = model.measure(np.array([sensors.measure(plant.state)]))[0]
        measured[k] = meas
        reference = {"x_ref": xr[k], "x_ref_dot": xr_dot[k], "x_ref_ddot": xr_ddot[k],
                     "gamma_ref": gr[k], "gamma_ref_dot": gr_dot[k], "gamma_ref_ddot": gr_ddot[k]}
        u = law.update(t[k], {"x": meas[0], "gamma": meas[1], "phi": meas[2], "theta": meas[3]},
                       reference)
        volts[k] = u
        if k < steps:
            plant.step(u.u_x, u.u_gamma)
    columns = {"t": t, "x": measured[:, 0], "gamma": measured[:, 1], "phi": measured[:, 2],
               "theta": measured[:, 3], "u_x": volts[:, 0], "u_gamma": volts[:, 1],
               "L": states[:, ix.L], "x_ref": xr, "gamma_ref": gr}
    return ManeuverResult(spec, law.name, columns, states, period)


def run_maneuver_command(args) -> int:
    """`antiswing simulate --maneuver …` (called by antiswing/commands/simulate.py)."""
    from antiswing.config import load_config
    from antiswing.recording import write_recording
    from antiswing.sim.effects import parse_effects

    config = load_config(args.config)
    controller = args.controller or "fuzzy"
    sensors = Sensors(getattr(args, "sensors", "realistic") or "realistic",
                      noise_counts=getattr(args, "noise_counts", 0.0) or 0.0,
                      seed=getattr(args, "seed", None))
    print(f"running maneuver {args.maneuver} with controller {controller}"
          f"{' + friction compensation' if args.friction_compensation else ''}", file=sys.stderr)
    result = run_maneuver(config, args.maneuver, controller, args.friction_compensation,
                          effects=parse_effects(getattr(args, "effects", "") or ""),
                          sensors=sensors)
    metrics = result.metrics()
    meta = {"driver": "sim", "controller": result.controller, "maneuver": args.maneuver,
            "sensors": sensors.to_dict(), "metrics": metrics}
    path = write_recording(args.out, result.columns, config, meta)
    settle = metrics["settling_time_s"]
    print(f"wrote {path}: residual swing {metrics['residual_swing_deg']:.3f} deg, settling "
          f"{'not reached' if settle is None else f'{settle:.2f} s'}, final error "
          f"x {metrics['final_error']['x_m'] * 1e3:.2f} mm, "
          f"gamma {math.degrees(metrics['final_error']['gamma_rad']):.3f} deg", file=sys.stderr)
    return 0
