"""The encoder model against the paper's hardware numbers (section 5), worked out here by hand."""

import json
import math

import numpy as np
import pytest

from antiswing.errors import InputError
from antiswing.sim import layout as ix
from antiswing.sim.sensors import CHANNELS, Sensors

# Independent arithmetic from the paper's text: 0.5 in = 12.7 mm of travel per motor turn,
# 2000 lines x 4 edges = 8000 counts per motor turn; the jib turns once per 45 motor turns;
# the swing encoders give 6000 x 4 = 24000 counts per turn.
X_STEP_M = 12.7e-3 / 8000                  # 1.5875 um
GAMMA_STEP_RAD = math.radians(360 / 360000)  # 0.001 degree
SWING_STEP_RAD = math.radians(360 / 24000)   # 0.015 degree
STEPS = {"x": X_STEP_M, "gamma": GAMMA_STEP_RAD, "phi": SWING_STEP_RAD, "theta": SWING_STEP_RAD}
STATE_INDEX = {"x": ix.X, "gamma": ix.GAMMA, "phi": ix.PHI, "theta": ix.THETA}


def ramp_states(channel: str, start: float, stop: float, n: int) -> np.ndarray:
    states = np.zeros((n, ix.N_STATE))
    states[:, ix.L] = 0.9
    states[:, STATE_INDEX[channel]] = np.linspace(start, stop, n)
    return states


@pytest.mark.parametrize("channel", CHANNELS)
def test_quantisation_step_is_the_hardware_resolution(channel):
    step = STEPS[channel]
    states = ramp_states(channel, -7.3 * step, 53.1 * step, 6001)  # ~0.01 count per sample
    measured = Sensors("realistic").measure_many(states)[:, CHANNELS.index(channel)]
    jumps = np.diff(measured)
    jumps = jumps[jumps != 0]
    assert len(jumps) == 61           # floor goes from -8 to 53 counts
    np.testing.assert_allclose(jumps, step, rtol=1e-9)
    others = np.delete(Sensors("realistic").measure_many(states), CHANNELS.index(channel), axis=1)
    assert not others.any()


def test_one_motor_turn_is_8000_counts_and_one_jib_turn_360000():
    sensors = Sensors("realistic")
    for channel, travel, counts in (("x", 12.7e-3, 8000), ("gamma", 2 * math.pi, 360000),
                                    ("phi", 2 * math.pi, 24000)):
        # start half a count in, so that no reading sits on a floating-point count boundary
        start = 0.5 * STEPS[channel]
        states = ramp_states(channel, start, start + travel, 2)
        reading = sensors.measure_many(states)[:, CHANNELS.index(channel)]
        assert round((reading[1] - reading[0]) / STEPS[channel]) == counts
        assert reading[1] - reading[0] == pytest.approx(travel, rel=1e-9)


def test_single_edge_decoding_is_four_times_coarser():
    x1 = Sensors("realistic", edges_per_line=1).resolutions
    for channel in CHANNELS:
        assert x1[channel] == pytest.approx(4 * STEPS[channel], rel=1e-12)


def test_realistic_reading_is_the_floor_of_the_displacement():
    rng = np.random.default_rng(3)
    states = np.zeros((500, ix.N_STATE))
    states[:, :4] = rng.uniform(-1, 1, (500, 4))
    error = states[:, :4] - Sensors("realistic").measure_many(states)
    resolution = np.array([STEPS[c] for c in CHANNELS])
    assert np.all(error >= -1e-12 * np.abs(states[:, :4]).max())
    assert np.all(error < resolution * (1 + 1e-9))


def test_ideal_mode_is_the_identity():
    rng = np.random.default_rng(0)
    states = rng.normal(size=(100, ix.N_STATE))
    measured = Sensors("ideal").measure_many(states)
    assert np.array_equal(measured, states[:, [ix.X, ix.GAMMA, ix.PHI, ix.THETA]])
    assert Sensors().measure(states[7]) == tuple(states[7, :4])


@pytest.mark.parametrize("sigma", [0.3, 2.0])
def test_noise_has_the_requested_standard_deviation(sigma):
    state = np.zeros(ix.N_STATE)
    state[ix.X] = 1000.5 * X_STEP_M    # mid-count, so quantisation adds nothing
    sensors = Sensors("realistic", noise_counts=sigma, seed=11)
    readings = sensors.measure_many(np.tile(state, (20000, 1)))[:, 0]
    counts = readings / X_STEP_M
    assert np.std(counts) == pytest.approx(sigma, rel=0.03)
    assert np.mean(counts) == pytest.approx(1000.0, abs=4 * sigma / math.sqrt(20000))


def test_seed_makes_noise_reproducible():
    states = np.zeros((50, ix.N_STATE))
    a = Sensors("realistic", noise_counts=1.0, seed=5).measure_many(states)
    b = Sensors("realistic", noise_counts=1.0, seed=5).measure_many(states)
    c = Sensors("realistic", noise_counts=1.0, seed=6).measure_many(states)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_random_phase_shifts_the_count_boundaries_but_not_the_step():
    sensors = Sensors("realistic", random_phase=True, seed=2)
    states = ramp_states("phi", 0.0, 20 * SWING_STEP_RAD, 4001)
    reading = sensors.measure_many(states)[:, 2]
    assert reading[0] == 0.0                       # the power-on position reads zero
    jumps = np.diff(reading)
    np.testing.assert_allclose(jumps[jumps != 0], SWING_STEP_RAD, rtol=1e-9)
    first_jump = states[np.flatnonzero(np.diff(reading))[0] + 1, ix.PHI]
    phase = 1.0 - first_jump / SWING_STEP_RAD      # fraction of a count already passed at zero
    assert 0.0 < phase < 1.0
    other = Sensors("realistic", random_phase=True, seed=3).measure_many(states)[:, 2]
    assert not np.array_equal(reading, other)


def test_offsets_are_added_to_their_channel_only():
    state = np.zeros(ix.N_STATE)
    state[ix.THETA] = 0.1
    sensors = Sensors("ideal", offsets={"phi": 0.004, "theta": -0.002})
    assert sensors.measure(state) == (0.0, 0.0, 0.004, 0.1 - 0.002)
    assert sensors.offsets == {"x": 0.0, "gamma": 0.0, "phi": 0.004, "theta": -0.002}


def test_measure_matches_measure_many_and_returns_floats():
    sensors = Sensors("realistic")
    state = np.zeros(ix.N_STATE)
    state[:4] = (0.31, -0.7, 0.02, -0.01)
    one = sensors.measure(state)
    assert all(type(v) is float for v in one)
    assert one == tuple(sensors.measure_many(state[None, :])[0])


def test_to_dict_is_json_and_describes_the_model():
    sensors = Sensors("realistic", noise_counts=0.5, seed=1, offsets={"phi": 0.001})
    doc = json.loads(json.dumps(sensors.to_dict()))
    assert doc["mode"] == "realistic" and doc["edges_per_line"] == 4
    assert doc["noise_counts"] == 0.5 and doc["offsets"]["phi"] == 0.001
    assert doc["resolutions"]["x"] == pytest.approx(X_STEP_M, rel=1e-12)


def test_from_dict_rebuilds_the_same_sensors():
    sensors = Sensors("realistic", noise_counts=0.5, seed=4, random_phase=True,
                      offsets={"theta": -0.003})
    states = np.random.default_rng(0).normal(size=(20, ix.N_STATE))
    again = Sensors.from_dict(json.loads(json.dumps(sensors.to_dict())))
    assert np.array_equal(again.measure_many(states), sensors.measure_many(states))
    with pytest.raises(InputError, match="'gain'"):
        Sensors.from_dict({"mode": "ideal", "gain": 2})


@pytest.mark.parametrize("kwargs, named", [
    ({"mode": "perfect"}, "mode"),
    ({"mode": "realistic", "edges_per_line": 3}, "edges_per_line"),
    ({"mode": "realistic", "noise_counts": -1.0}, "noise_counts"),
    ({"mode": "realistic", "noise_counts": math.nan}, "noise_counts"),
    ({"mode": "ideal", "noise_counts": 1.0}, "realistic"),
    ({"mode": "realistic", "offsets": {"psi": 0.1}}, "psi"),
    ({"mode": "realistic", "offsets": {"phi": math.inf}}, "offsets.phi"),
])
def test_bad_arguments_are_refused_by_name(kwargs, named):
    with pytest.raises(InputError, match=named):
        Sensors(**kwargs)


def test_wrong_state_shapes_are_refused():
    sensors = Sensors("realistic")
    with pytest.raises(InputError, match="shape"):
        sensors.measure(np.zeros(4))
    with pytest.raises(InputError, match="shape"):
        sensors.measure_many(np.zeros((3, 4)))
