"""The slewing gear's backlash (a kernel extension for the workbench): dead band, then contact."""

import math

import numpy as np
import pytest

from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.effects import get, make_spec
from antiswing.sim.effects.backlash import MOTOR_INERTIA_RATIO
from antiswing.sim.plant import as_inputs, simulate

DEAD_BAND = 0.02


def _model(config, dead_band=DEAD_BAND):
    return CraneModel.from_config(config, [make_spec(get("backlash"), "gamma",
                                                     {"dead_band_rad": dead_band})])


def test_the_motor_crosses_half_the_play_before_the_jib_moves(config):
    """From the middle of the dead band, a constant u accelerates only the motor side,
    a = Kmγ·u/ratio: the jib starts after √(2·(band/2)/a) (to two 1 ms sub-steps)."""
    model = _model(config)
    u = 3.0
    steps = 200
    out = simulate(model.params(), model.initial_state(x=0.6),
                   as_inputs(np.zeros(steps), np.full(steps, u)), dt=0.001, substeps=1)
    first = np.flatnonzero(np.abs(out[:, ix.GAMMAD]) > 0)[0] * 0.001
    expected = math.sqrt(2 * (DEAD_BAND / 2) / (config.crane.motor_gain_gamma * u
                                                / MOTOR_INERTIA_RATIO))
    assert first == pytest.approx(expected, abs=0.002)
    assert out[-1, ix.GEAR_G] == pytest.approx(DEAD_BAND / 2)  # resting on the flank


def test_after_a_reversal_the_jib_coasts_as_if_the_drive_were_off(config):
    """While the motor crosses the play the jib feels friction only: its motion equals that of
    a run whose drive is switched off at the reversal, until the far flank is reached."""
    model = _model(config)
    forward = np.full(50, 4.0)
    reversed_ = np.concatenate([forward, np.full(50, -4.0)])
    coasting = np.concatenate([forward, np.zeros(50)])
    runs = [simulate(model.params(), model.initial_state(x=0.6),
                     as_inputs(np.zeros(100), u), dt=0.001, substeps=1)
            for u in (reversed_, coasting)]
    crossing = math.sqrt(2 * DEAD_BAND / (config.crane.motor_gain_gamma * 4.0
                                          / MOTOR_INERTIA_RATIO))
    inside = 50 + int(0.8 * crossing / 0.001)
    assert np.allclose(runs[0][:inside, ix.GAMMAD], runs[1][:inside, ix.GAMMAD], atol=1e-12)
    # and once across, the reversed drive brakes the jib harder than friction alone
    assert runs[0][-1, ix.GAMMAD] < runs[1][-1, ix.GAMMAD] - 0.01


def test_no_play_leaves_the_gear_state_alone(config):
    model = CraneModel.from_config(config)
    out = simulate(model.params(), model.initial_state(x=0.6),
                   as_inputs(np.zeros(50), np.full(50, 3.0)))
    assert not out[:, ix.GEAR_G:ix.GEAR_GD + 1].any()
    assert np.flatnonzero(np.abs(out[:, ix.GAMMAD]) > 0)[0] == 1
