"""The plant API: batch, stepping and one-shot simulation agree; effects change what they claim."""

import math

import numpy as np
import pytest

from antiswing.config import default_config
from antiswing.errors import ConfigError, InputError, SimulationError
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.effects import get, make_spec, parse_effects, registry
from antiswing.sim.plant import Plant, as_inputs, simulate, simulate_batch

CONFIG = default_config()


def square_inputs(steps=300):
    t = np.arange(steps) * 0.01
    return as_inputs(3.0 * (t < 0.8) - 3.0 * ((t >= 0.8) & (t < 1.6)), 2.0 * (t < 1.0))


def test_stepping_a_plant_equals_one_shot_simulation():
    p = CraneModel(CONFIG).params()
    state0 = ix.initial_state(0.9, x=0.4)
    inputs = square_inputs()
    states = simulate(p, state0, inputs)
    plant = Plant(p, state0)
    stepped = np.array([plant.step(*row).copy() for row in inputs])
    np.testing.assert_array_equal(stepped, states[1:])
    assert plant.time == pytest.approx(3.0)


def test_batch_rows_equal_single_runs():
    base = CraneModel(CONFIG).params()
    P = np.repeat(base[None], 3, axis=0)
    P[1, ix.M_LOAD] = 1.5
    P[2, ix.FRIC_X + ix.F_CP] = 0.0
    inputs = square_inputs(200)
    state0 = ix.initial_state(0.9, x=0.4)
    batch = simulate_batch(P, state0, inputs)
    for row in range(3):
        np.testing.assert_allclose(batch[row], simulate(P[row], state0, inputs), rtol=0, atol=1e-12)
    assert not np.allclose(batch[0], batch[1])


def test_divergence_is_reported_not_returned():
    p = CraneModel(CONFIG).params()
    p[ix.M_LOAD] = np.nan
    with pytest.raises(SimulationError, match="diverged"):
        simulate(p, ix.initial_state(0.9), square_inputs(10))


def test_input_delay_shifts_the_motion_by_the_delay():
    inputs = square_inputs(100)
    inputs[:, ix.U_G] = 0.0  # the slew drive is not delayed and would couple into x
    state0 = ix.initial_state(0.9, x=0.4)
    plain = simulate(CraneModel(CONFIG).params(), state0, inputs)
    delayed_model = CraneModel(CONFIG, tuple(parse_effects("input_delay:x")))
    delayed = simulate(delayed_model.params(), state0, inputs)
    shift = 3  # the typical delay, 30 ms, is three control steps
    np.testing.assert_allclose(delayed[shift + 1:60, ix.X], plain[1:60 - shift, ix.X], atol=1e-12)


def test_voltage_saturation_caps_the_acceleration():
    model = CraneModel(CONFIG, (make_spec(get("voltage_saturation"), "x", {"level_v": 2.0}),))
    p = model.params()
    p = ix.frictionless(p)
    p[ix.M_LOAD] = 1e-6  # a negligible load: the trolley is a pure double integrator
    states = simulate(p, ix.initial_state(0.9, x=0.4), as_inputs(np.full(50, 8.0), 0.0))
    # ẍ = Kmx·min(u, 2 V) = 2 m/s², so x − x0 = t²
    assert states[-1, ix.X] - 0.4 == pytest.approx(0.25, rel=1e-4)


def test_cable_length_effect_changes_the_initial_length():
    model = CraneModel(CONFIG, tuple(parse_effects("cable_length")))
    assert model.initial_state()[ix.L] == pytest.approx(0.9 + 0.06)


def test_sensor_offset_shifts_only_its_channel():
    model = CraneModel(CONFIG, tuple(parse_effects("sensor_offset:phi")))
    measured = model.measure(np.zeros((5, 4)))
    assert np.all(measured[:, 2] == 0.006) and np.all(measured[:, [0, 1, 3]] == 0.0)


@pytest.mark.parametrize("name", sorted(registry()))
def test_every_effect_changes_a_closed_plant_or_its_measurement(name):
    """Switched on at typical values, each effect of the vocabulary changes the recorded run."""
    specs = tuple(parse_effects(name))
    base, changed = CraneModel(CONFIG), CraneModel(CONFIG, specs)
    state0 = base.initial_state(x=0.5, phi=0.05)
    t = np.arange(400) * 0.01
    inputs = as_inputs(2.5 * np.sin(2 * np.pi * t / 1.5), 2.5 * np.sin(2 * np.pi * t / 1.7))
    a = base.measure(simulate(base.params(), state0, inputs)[:, :4])
    b = changed.measure(simulate(changed.params(), changed.initial_state(x=0.5, phi=0.05),
                                 inputs)[:, :4])
    assert np.abs(a - b).max() > 1e-4, name


@pytest.mark.parametrize("text, words", [
    ("viscosity", "unknown effect 'viscosity'"),
    ("rail_tilt:gamma", "acts on x, not 'gamma'"),
    ("cable_length:x", "takes no axis"),
    ("stiction:x,stiction", "effect listed twice: stiction:x"),
])
def test_bad_effect_lists_are_refused(text, words):
    with pytest.raises(InputError, match=words):
        parse_effects(text)


def test_effect_parameters_are_range_checked():
    with pytest.raises(ConfigError, match=r"motor_lag.tau_s = -1.0 s is outside"):
        make_spec(get("motor_lag"), "x", {"tau_s": -1.0})
    with pytest.raises(ConfigError, match="has no parameter 'tau'"):
        make_spec(get("motor_lag"), "x", {"tau": 0.1})
    with pytest.raises(ConfigError, match="outside"):
        make_spec(get("motor_lag"), "x", {"tau_s": math.nan})


def tilted_model(tilt, extra=""):
    specs = (make_spec(get("rail_tilt"), "x", {"tilt_rad": tilt}),) + tuple(parse_effects(extra))
    return CraneModel(CONFIG, specs)


def test_rail_tilt_a_free_trolley_slides_like_a_block_on_an_incline():
    """Frictionless trolley and load on a jib whose tip is lower by α: the pair slides outward at
    g·sin α and the load stays square to the rail (the incline's classic result)."""
    tilt = 0.02
    p = ix.frictionless(tilted_model(tilt).params())
    states = simulate(p, ix.initial_state(0.9, x=0.3), as_inputs(np.zeros(150), 0.0))
    t = 1.5
    assert states[-1, ix.X] - 0.3 == pytest.approx(0.5 * 9.81 * math.sin(tilt) * t * t, rel=1e-6)
    assert np.abs(states[:, ix.PHI]).max() < 1e-9


def test_rail_tilt_a_held_trolley_lets_the_load_hang_plumb():
    """With the trolley stuck, the load settles hanging vertically: toward +x of a lowered tip,
    which is φ = −α in the trolley's frame."""
    tilt = 0.02
    model = tilted_model(tilt, "swing_damping:phi")
    p = model.params()
    p[ix.FRIC_X + ix.F_SP] = p[ix.FRIC_X + ix.F_SN] = 50.0  # hold the trolley
    p[ix.SWING_DAMP_PHI] = 2.0
    states = simulate(p, ix.initial_state(0.9, x=0.3), as_inputs(np.zeros(1500), 0.0))
    assert states[-1, ix.X] == 0.3
    assert states[-1, ix.PHI] == pytest.approx(-tilt, abs=1e-6)


def test_a_lag_far_below_one_sub_step_acts_as_no_lag_instead_of_diverging():
    lagged = CraneModel(CONFIG, (make_spec(get("motor_lag"), "x", {"tau_s": 1e-4}),))
    inputs = square_inputs(100)
    state0 = ix.initial_state(0.9, x=0.4)
    states = simulate(lagged.params(), state0, inputs)
    plain = simulate(CraneModel(CONFIG).params(), state0, inputs)
    np.testing.assert_allclose(states[:, :4], plain[:, :4], atol=1e-12)
