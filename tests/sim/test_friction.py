"""Drive friction of the plant (Coulomb, viscous, direction-dependent, stiction; Karnopp
stick-slip) against closed-form solutions of a drive with no load on it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from antiswing.config import config_from_dict, default_config, paper_config
from antiswing.sim import layout as ix
from antiswing.sim.integrator import derivative
from antiswing.sim.linear import linear_params, linear_rhs
from antiswing.sim.plant import as_inputs, simulate

DT = 0.01
L0 = 0.9
# axis: (position index, velocity index, radius of the trolley during the run). Slewing runs
# put the trolley on the axis (x = 0), where the jib's inertia is J0 alone and no centrifugal
# force acts on it, unless a load is hung on the jib.
AXES = {"x": (ix.X, ix.XD, 0.5), "gamma": (ix.GAMMA, ix.GAMMAD, 0.0)}
NO_LOAD = 1e-9  # kg: the load's forces on the drive are 1e-9 of the drive's own


def _config(axis, **friction):
    """The default crane with the given friction keys on one axis (the other as default)."""
    data = default_config().to_dict()
    data["friction"][axis] = friction
    return config_from_dict(data)


def _gain(config, axis):
    return config.crane.motor_gain_x if axis == "x" else config.crane.motor_gain_gamma


def _run(config, axis, u, steps=300, v0=0.0, load=NO_LOAD, radius=None, **swing):
    """Drive one axis with a constant voltage u; (position, velocity, mode, states)."""
    pos, vel, x0 = AXES[axis]
    p = ix.base_params(config)
    p[ix.M_LOAD] = load
    s = ix.initial_state(L0, x=x0 if radius is None else radius, **swing)
    s[vel], s[ix.MODE_X + pos] = v0, np.sign(v0)
    column = np.full(steps, float(u))
    inputs = as_inputs(column, 0.0) if axis == "x" else as_inputs(np.zeros(steps), column)
    return _columns(simulate(p, s, inputs), axis)


def _columns(states, axis):
    pos, vel, _ = AXES[axis]
    return states[:, pos], states[:, vel], states[:, ix.MODE_X + pos], states


def _slipping(km, u, coulomb, viscous, v0, t, direction):
    """Closed form of v̇ = Km (u − d·c − b v) while slipping in direction d: (position, v)."""
    rate = km * viscous
    v_end = (u - direction * coulomb) / viscous
    decay = np.exp(-rate * t)
    return v_end * t + (v0 - v_end) * (1.0 - decay) / rate, v_end + (v0 - v_end) * decay


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_push_below_breakaway_does_not_creep(axis, direction):
    config = paper_config()
    level = config.friction(axis).s_pos if direction > 0 else config.friction(axis).s_neg
    position, velocity, mode, _ = _run(config, axis, 0.98 * level * direction)
    assert np.all(position == position[0]) and np.all(velocity == 0.0) and np.all(mode == 0.0)


@pytest.mark.parametrize("axis,swing", [("x", {"phi": 0.05}), ("gamma", {"theta": 0.05})])
def test_a_swinging_load_below_breakaway_does_not_walk_the_drive(axis, swing):
    position, velocity, mode, _ = _run(default_config(), axis, 0.5, steps=400, load=0.6,
                                    radius=0.5, **swing)
    assert np.all(position == position[0]) and np.all(velocity == 0.0) and np.all(mode == 0.0)


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("direction", [1.0, -1.0])
@pytest.mark.parametrize("excess", [0.3, 0.9])
def test_slipping_drive_follows_the_closed_form(axis, direction, excess):
    """Paper friction (40), (42): each direction with its own Coulomb and viscous levels."""
    config = paper_config()
    fr = config.friction(axis)
    coulomb, viscous, breakaway = ((fr.c_pos, fr.b_pos, fr.s_pos) if direction > 0
                                   else (fr.c_neg, fr.b_neg, fr.s_neg))
    u = direction * (max(coulomb, breakaway) + excess)
    position, velocity, _, _ = _run(config, axis, u)
    t = np.arange(len(position)) * DT
    x_ref, v_ref = _slipping(_gain(config, axis), u, coulomb, viscous, 0.0, t, direction)
    assert np.all(np.sign(velocity[1:]) == direction)
    np.testing.assert_allclose(velocity, v_ref, atol=1e-6)
    np.testing.assert_allclose(position - position[0], x_ref, atol=1e-6)


def test_direction_dependent_levels_act_in_the_right_direction():
    """Paper trolley: 1.1 V breaks away forward (1.0 V) but not backward (1.2 V)."""
    config = paper_config()
    forward = _run(config, "x", 1.1, steps=50)
    backward = _run(config, "x", -1.1, steps=50)
    assert forward[1][-1] > 0.0 and np.all(backward[1] == 0.0)


@pytest.mark.parametrize("axis", AXES)
def test_viscous_friction_scales_with_speed(axis):
    """Steady speed under u: u = c + b v, a straight line of slope b through (0, c)."""
    config = _config(axis, coulomb_v=0.8, viscous_vs=2.0)
    pushes = np.array([1.0, 1.5, 2.5])
    steady = np.array([_run(config, axis, u, steps=1500)[1][-1] for u in pushes])
    slope, intercept = np.polyfit(steady, pushes, 1)
    assert slope == pytest.approx(2.0, rel=1e-6) and intercept == pytest.approx(0.8, rel=1e-6)


@pytest.mark.parametrize("axis", AXES)
def test_moving_drive_decelerates_and_stops_without_chatter(axis):
    config = _config(axis, coulomb_v=0.9, viscous_vs=1.5)
    km, v0 = _gain(config, axis), 0.3
    position, velocity, mode, _ = _run(config, axis, 0.0, steps=200, v0=v0)
    stop_time = math.log(1.0 + 1.5 * v0 / 0.9) / (km * 1.5)
    stop_at, _ = _slipping(km, 0.0, 0.9, 1.5, v0, stop_time, 1.0)
    stopped = np.flatnonzero(velocity == 0.0)[0]
    assert abs(stopped * DT - stop_time) <= DT
    assert np.all(velocity[:stopped] > 0.0)
    assert np.all(velocity[stopped:] == 0.0) and np.all(mode[stopped:] == 0.0)
    assert np.all(position[stopped:] == position[stopped])
    assert position[stopped] - position[0] == pytest.approx(stop_at, abs=2e-5)


@pytest.mark.parametrize("axis", AXES)
def test_drive_stops_for_good_under_a_swinging_load(axis):
    """The load, set swinging by the braking, keeps pushing; the stuck drive holds still."""
    position, velocity, mode, states = _run(default_config(), axis, 0.0, steps=500, v0=0.3,
                                            load=0.6, radius=0.5)
    stopped = np.flatnonzero(velocity == 0.0)[0]
    assert stopped < 150 and np.all(velocity[:stopped] > 0.0)
    assert np.all(velocity[stopped:] == 0.0) and np.all(mode[stopped:] == 0.0)
    assert np.all(position[stopped:] == position[stopped])
    swing = states[stopped:, ix.PHI if axis == "x" else ix.THETA]
    assert np.ptp(swing) > 0.02  # the load did swing and push after the stop


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_stiction_above_coulomb_is_the_breakaway_level(axis, direction):
    key = "stiction_pos_v" if direction > 0 else "stiction_neg_v"
    config = _config(axis, coulomb_v=0.9, viscous_vs=1.5, **{key: 1.3})
    km, t = _gain(config, axis), np.arange(301) * DT
    held = _run(config, axis, 1.2 * direction)
    assert np.all(held[1] == 0.0)
    # once broken away, or already moving, only Coulomb (0.9 V) resists, not stiction
    breaking = _run(config, axis, 1.4 * direction)
    np.testing.assert_allclose(breaking[1], _slipping(km, 1.4 * direction, 0.9, 1.5, 0.0, t,
                                                   direction)[1], atol=1e-6)
    moving = _run(config, axis, 1.2 * direction, v0=0.01 * direction)
    np.testing.assert_allclose(moving[1], _slipping(km, 1.2 * direction, 0.9, 1.5,
                                                 0.01 * direction, t, direction)[1], atol=1e-6)


def test_breakaway_with_a_hanging_load_starts_at_km_times_excess_voltage():
    """At the instant of breakaway the load hangs plumb, so it exerts no force on the trolley:
    ẍ = Km (u − c) exactly, whatever the load mass."""
    config = paper_config()
    p = ix.base_params(config)
    s = ix.initial_state(L0, x=0.5)
    s[ix.MODE_X] = 1.0
    xdd = derivative(s, 1.6, 0.0, 0.0, p)[ix.XD]
    assert xdd == pytest.approx(config.crane.motor_gain_x * (1.6 - 0.9), rel=1e-12)


def test_trolley_with_its_load_follows_the_small_swing_model_with_friction():
    """Slipping forward, (1)-(2) with the friction voltage c + b ẋ subtracted from u is linear;
    the nonlinear plant agrees with it to the order of the swing squared (φ ≈ 0.03 rad)."""
    config = _config("x", coulomb_v=0.9, viscous_vs=1.5)
    u, c, b = 1.2, 0.9, 1.5
    states = simulate(ix.base_params(config), ix.initial_state(L0, x=0.5),
                      as_inputs(np.full(150, u), 0.0))
    params = linear_params(config)

    def rhs(t, s):
        return linear_rhs(t, s, (u - c - b * s[4], 0.0), params)

    t = np.arange(len(states)) * DT
    ref = solve_ivp(rhs, (0.0, t[-1]), [0.5, 0, 0, 0, 0, 0, 0, 0], t_eval=t, method="DOP853",
                    rtol=1e-11, atol=1e-13).y
    swing = np.max(np.abs(ref[2]))
    assert 0.01 < swing < 0.05
    for row, index in ((0, ix.X), (2, ix.PHI)):
        excursion = np.ptp(ref[row])
        assert np.max(np.abs(states[:, index] - ref[row])) < swing ** 2 * excursion
