"""The hidden-effect cases of the workbench tests: what is hidden, at which values, how close
the fit must come (a module of its own so that tests import it by a name no other folder uses)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.effects import get, make_spec


@dataclasses.dataclass(frozen=True)
class Case:
    """A hidden effect, its true values (deliberately not the library's typical values, which
    would make recovery trivial for the grid), and how close the fit must come to them."""

    effect: str
    axis: str | None
    values: dict
    tolerance: dict           # parameter -> absolute tolerance
    seconds: float = 30.0
    compensate: bool = True   # the controller cancels the nominal friction

    @property
    def label(self) -> str:
        return self.effect if self.axis is None else f"{self.effect}:{self.axis}"

    def spec(self):
        return make_spec(get(self.effect), self.axis, self.values)


CASES = [
    Case("asymmetric_friction", "x", {"delta_coulomb_v": -0.25, "delta_viscous_vs": -1.0},
         {"delta_coulomb_v": 0.03, "delta_viscous_vs": 0.15}),
    Case("asymmetric_friction", "gamma", {"delta_coulomb_v": 0.3, "delta_viscous_vs": 0.3},
         {"delta_coulomb_v": 0.03, "delta_viscous_vs": 0.1}),
    Case("stiction", "x", {"excess_v": 0.8}, {"excess_v": 0.1}),
    # the jib passes its reversals without stopping while friction is compensated: only a
    # run without compensation shows its breakaway (see docs/workbench.md)
    Case("stiction", "gamma", {"excess_v": 1.0}, {"excess_v": 0.15}, seconds=40.0,
         compensate=False),
    Case("stribeck_friction", "x", {"static_excess_v": 1.0, "stribeck_speed": 0.03},
         {"static_excess_v": 0.1, "stribeck_speed": 0.01}),
    Case("stribeck_friction", "gamma", {"static_excess_v": 0.8, "stribeck_speed": 0.08},
         {"static_excess_v": 0.1, "stribeck_speed": 0.02}),
    Case("position_dependent_friction", "x", {"bump_v": 1.2, "position": 0.7, "width": 0.1},
         {"bump_v": 0.15, "position": 0.03, "width": 0.03}),
    Case("position_dependent_friction", "gamma", {"bump_v": 1.0, "position": 0.2, "width": 0.3},
         {"bump_v": 0.3, "position": 0.1, "width": 0.1}),
    Case("rail_tilt", "x", {"tilt_rad": 0.02}, {"tilt_rad": 0.001}),
    Case("swing_damping", "phi", {"damping_per_s": 0.12}, {"damping_per_s": 0.015}),
    Case("swing_damping", "theta", {"damping_per_s": 0.12}, {"damping_per_s": 0.015}),
    Case("swing_drag", "phi", {"drag_per_rad": 0.8}, {"drag_per_rad": 0.1}),
    Case("swing_drag", "theta", {"drag_per_rad": 0.8}, {"drag_per_rad": 0.1}),
    Case("input_delay", "x", {"delay_s": 0.04}, {"delay_s": 0.005}),
    Case("input_delay", "gamma", {"delay_s": 0.04}, {"delay_s": 0.005}),
    Case("motor_lag", "x", {"tau_s": 0.04}, {"tau_s": 0.004}),
    Case("motor_lag", "gamma", {"tau_s": 0.04}, {"tau_s": 0.004}),
    Case("voltage_saturation", "x", {"level_v": 2.0}, {"level_v": 0.05}),
    Case("voltage_saturation", "gamma", {"level_v": 3.0}, {"level_v": 0.05}),
    # a homing 3 cm off: x enters the dynamics only through the jib's inertia M x² and the
    # centrifugal x γ̇², so only an offset of that size clears the bar; the slew offset is
    # invisible (the dynamics do not depend on γ) and is not a case
    Case("sensor_offset", "x", {"offset": 0.03}, {"offset": 0.01}),
    Case("sensor_offset", "phi", {"offset": 0.008}, {"offset": 0.001}),
    Case("sensor_offset", "theta", {"offset": -0.008}, {"offset": 0.001}),
    Case("cable_length", None, {"delta_m": 0.05}, {"delta_m": 0.005}),
    # the play is not measured (it is simulated over a pre-roll before each restart): the
    # width comes out 5-25 % high
    Case("backlash", "gamma", {"dead_band_rad": 0.03}, {"dead_band_rad": 0.01}),
]


# Hidden physics outside the vocabulary (tests/ident/test_wb_unexplained.py): what the workbench
# cannot name but must not call noise.
COGGING_ACC_MS2 = 0.35   # peak trolley acceleration of the leadscrew cogging
COGGING_PITCH_M = 0.08   # it repeats every 8 cm of travel
PHI_SCALE = 1.10         # the swing encoder reads 10 % high


def cogging(config):
    """A plant disturbance (synth.generate's `disturbance`): the cogging force in drive volts
    at the trolley's true position (the drive gives motor_gain_x m/s² per volt)."""
    volts = COGGING_ACC_MS2 / config.crane.motor_gain_x

    def extra(state):
        return volts * math.sin(2.0 * math.pi * state[0] / COGGING_PITCH_M), 0.0

    return extra


# More physics outside the vocabulary (tests/ident/test_wb_discovery.py). Each is made here, by
# the plant's own equations, never through the user-term compiler it is meant to test.
DRAG_PER_M = 3.0         # a festoon cable dragging on the trolley: -c·|ẋ|ẋ [1/m]
SPRING_PER_S2 = 1.5      # an energy chain pulling the trolley home: -k (x - x0)
SPRING_REST_M = 0.3
GUST_N = 0.15            # a gusting wind on the load, F = F0 sin(2π t / P) along the jib
GUST_PERIOD_S = 7.0


def _volts(config, acceleration):
    """Drive volts whose force gives the trolley `acceleration` m/s² (as the plant's drive)."""
    return acceleration / config.crane.motor_gain_x


def cable_drag(config):
    """Quadratic drag on the trolley: a velocity-dependent cable pull."""
    def extra(state):
        v = state[ix.XD]
        return _volts(config, -DRAG_PER_M * abs(v) * v), 0.0

    return extra


def energy_chain(config):
    """A spring pulling the trolley toward x0 (an energy chain's stiffness)."""
    def extra(state):
        return _volts(config, -SPRING_PER_S2 * (state[ix.X] - SPRING_REST_M)), 0.0

    return extra


def gust(config):
    """A horizontal wind force on the load: its generalised forces are F·∂P_r/∂q (P_r the
    load's radial position, sim/model.py), turned into accelerations by the mass matrix."""
    from antiswing.sim.model import rigid_body

    p = CraneModel.from_config(config).params()

    def extra(state):
        A, b = np.empty((4, 4)), np.empty(4)
        rigid_body(state[ix.X:ix.L], state[ix.XD:ix.LD], state[ix.L], state[ix.LD], 0.0, p,
                   A, b)
        force = GUST_N * math.sin(2.0 * math.pi * state[ix.TIME] / GUST_PERIOD_S)
        phi, theta, L = state[ix.PHI], state[ix.THETA], state[ix.L]
        # ∂P_r/∂γ = −L sin θ: the load's tangential offset turns about the mast
        Q = force * np.array([1.0, -L * math.sin(theta), -L * math.cos(phi) * math.cos(theta),
                              L * math.sin(phi) * math.sin(theta)])
        return (0.0, 0.0, *np.linalg.solve(A, Q))

    return extra
