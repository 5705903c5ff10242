"""Bang-bang trajectories (eq. 30): exact arrival, limits, symmetry, refusals."""

import math

import numpy as np
import pytest

from antiswing.control.trajectory import from_limits, from_times
from antiswing.errors import InfeasibleError, InputError

PERIOD = 2 * math.pi * math.sqrt(0.9 / 9.81)


def test_paper_translation_reaches_z_exactly_at_tf():
    traj = from_times(0.75, PERIOD / 2, PERIOD, start=0.2)
    pos, vel, acc = traj.sample(np.array([traj.t_final, traj.t_final + 5.0]))
    assert traj.t_final == pytest.approx(PERIOD)
    np.testing.assert_allclose(pos, 0.95, atol=1e-12)
    np.testing.assert_allclose(vel, 0.0, atol=1e-12)
    # derived from (30): Vmax = Z/(tf - Δt), amax = Vmax/Δt
    assert traj.v_peak == pytest.approx(0.75 / (PERIOD / 2))
    assert traj.a_max == pytest.approx(traj.v_peak / (PERIOD / 2))


def test_velocity_and_acceleration_integrate_to_the_position():
    traj = from_limits(1.3, v_max=0.5, a_max=0.9)
    t = np.linspace(-0.5, traj.t_final + 0.5, 200001)
    pos, vel, acc = traj.sample(t)
    dt = t[1] - t[0]
    vel_from_acc = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:] + acc[:-1])) * dt])
    pos_from_vel = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1])) * dt])
    np.testing.assert_allclose(vel_from_acc, vel, atol=2e-4)
    np.testing.assert_allclose(pos_from_vel, pos, atol=2e-4)


def test_limits_respected_and_eq30_final_time():
    traj = from_limits(1.3, v_max=0.5, a_max=0.9)
    _, vel, acc = traj.sample(np.linspace(0, traj.t_final, 5001))
    assert np.abs(vel).max() <= 0.5 + 1e-12
    assert np.abs(acc).max() <= 0.9 + 1e-12
    assert traj.t_final == pytest.approx(1.3 / 0.5 + 0.5 / 0.9)


def test_profile_is_symmetric():
    traj = from_times(-0.6, 0.4, 1.5)
    t = np.linspace(0.0, traj.t_final, 1001)
    _, vel, acc = traj.sample(t)
    _, vel_back, acc_back = traj.sample(traj.t_final - t)
    np.testing.assert_allclose(vel, vel_back, atol=1e-12)
    inner = slice(1, -1)   # the pulse edges are half-open intervals
    np.testing.assert_allclose(acc[inner], -acc_back[inner], atol=1e-12)
    assert vel.min() < 0   # negative distance moves negative


def test_short_move_becomes_the_triangle():
    traj = from_limits(0.1, v_max=1.0, a_max=1.0)
    assert traj.v_peak == pytest.approx(math.sqrt(0.1))
    assert traj.t_final == pytest.approx(2 * math.sqrt(0.1))


@pytest.mark.parametrize("kwargs, match", [
    ({"distance": 1.0, "t_accel": 0.6, "t_final": 1.0}, "more than half"),
    ({"distance": 1.0, "t_accel": 0.0, "t_final": 1.0}, "t_accel must be positive"),
    ({"distance": 1.0, "t_accel": 0.2, "t_final": 1.0, "v_limit": 0.5}, "peak velocity"),
    ({"distance": 1.0, "t_accel": 0.2, "t_final": 1.0, "a_limit": 1.0}, "acceleration"),
])
def test_infeasible_requests_are_refused_with_the_reason(kwargs, match):
    with pytest.raises(InfeasibleError, match=match):
        from_times(**kwargs)


@pytest.mark.parametrize("bad", [math.nan, math.inf, "far"])
def test_non_finite_distance_is_an_input_error(bad):
    with pytest.raises(InputError, match="distance"):
        from_limits(bad, 1.0, 1.0)


def test_scalar_sample_matches_vector_sample():
    traj = from_times(0.75, 0.9, 1.9)
    for t in (0.0, 0.5, 1.0, 1.85, 3.0):
        assert traj.at(t) == pytest.approx(tuple(float(v[0]) for v in traj.sample([t])))
