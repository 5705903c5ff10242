"""Planning motions for the API: the paper's timing, limits, and the motions themselves."""

import math

import numpy as np
import pytest

from antiswing.config import default_config
from antiswing.daemon.motion import Decelerate, Excitation, Jog, Reference
from antiswing.daemon.planning import plan_identification, plan_maneuver
from antiswing.daemon.safety import Safety
from antiswing.errors import InfeasibleError, InputError

CONFIG = default_config()
T = CONFIG.crane.swing_period_s
SAFETY = Safety(CONFIG.limits)


def test_default_translation_is_the_papers_43():
    """Zx = 0.75 m with Δt = T/2, tf = T: Vmax = Z/(tf − Δt) = 1.5/T, amax = Vmax/Δt = 3/T²."""
    m = plan_maneuver({"kind": "translate", "x_m": 0.75}, 0.3, 0.0, CONFIG, SAFETY)
    assert m.x.v_peak == pytest.approx(1.5 / T) and m.x.a_max == pytest.approx(3 / T ** 2)
    assert m.duration == pytest.approx(T) and m.settle_s == pytest.approx(3 * T)
    assert m.reference(0.0).x == pytest.approx(0.3)
    assert m.reference(T).x == pytest.approx(1.05) and m.reference(T).x_dot == 0.0
    assert m.reference(0.5 * T).x_dot == pytest.approx(1.5 / T)


def test_default_rotation_is_the_papers_44():
    """Zγ = 90° with Δt = T/2, tf = 2T: Vmax = (π/2)/(1.5 T), amax = Vmax/(T/2)."""
    m = plan_maneuver({"kind": "rotate", "gamma_rad": math.pi / 2}, 0.5, 0.0, CONFIG, SAFETY)
    vmax = (math.pi / 2) / (1.5 * T)
    assert m.gamma.v_peak == pytest.approx(vmax) and m.gamma.a_max == pytest.approx(2 * vmax / T)
    assert m.duration == pytest.approx(2 * T)
    assert m.reference(2 * T).gamma == pytest.approx(math.pi / 2)
    assert m.reference(2 * T).x == pytest.approx(0.5)      # the trolley stays put


def test_limits_timing_and_combined_move():
    m = plan_maneuver({"kind": "combined", "x_m": 0.2, "gamma_rad": -0.5, "vmax_x": 0.2,
                       "amax_x": 0.5, "vmax_gamma": 0.3, "amax_gamma": 0.6},
                      0.5, 0.0, CONFIG, SAFETY)
    assert m.x.t_final == pytest.approx(0.2 / 0.2 + 0.2 / 0.5)      # eq. (30)
    assert m.gamma.t_final == pytest.approx(0.5 / 0.3 + 0.3 / 0.6)
    assert m.duration == pytest.approx(max(m.x.t_final, m.gamma.t_final))


@pytest.mark.parametrize("req, error, words", [
    ({"kind": "translate", "x_m": 0.95}, InfeasibleError, "x_m: the trolley"),
    ({"kind": "translate", "x_m": 0.2, "vmax_x": 0.2}, InputError, "amax_x"),
    ({"kind": "translate", "x_m": 0.2, "vmax_x": 0.2, "amax_x": 20.0}, InfeasibleError,
     "amax_x"),
    ({"kind": "rotate", "gamma_rad": 0.5, "x_m": 0.1}, InputError, "x_m"),
    ({"kind": "combined", "x_m": 0.1}, InputError, "gamma_rad"),
])
def test_refused_plans_name_the_field(req, error, words):
    with pytest.raises(error, match=words):
        plan_maneuver(req, 0.3, 0.0, CONFIG, SAFETY)


def test_identification_needs_room_for_the_excitation():
    motion = plan_identification({"axes": ["x", "gamma"], "duration_s": 12}, 0.6, 0.0, SAFETY,
                                 CONFIG)
    t = np.linspace(0, 12, 1201)
    xs = [motion.reference(tk).x for tk in t]
    lo, hi, _, _ = motion.extent()
    assert lo <= min(xs) and max(xs) <= hi and hi - lo == pytest.approx(0.84)
    with pytest.raises(InfeasibleError, match="axes"):
        plan_identification({"axes": ["x"]}, 0.3, 0.0, SAFETY, CONFIG)


def test_excitation_rate_is_the_derivative_of_its_shape():
    e = Excitation(0.6, 0.0, 24.0, ("x",))
    h = 1e-6
    for t in (0.3, 1.7, 5.2):
        numeric = (e.reference(t + h).x - e.reference(t - h).x) / (2 * h)
        assert e.reference(t).x_dot == pytest.approx(numeric, rel=1e-6)


def test_decelerate_stops_at_the_kinematic_distance_and_holds():
    stop = Decelerate(Reference(0.5, 1.0, 0.4, -0.2), decel_x=2.0, decel_gamma=1.0)
    end = stop.reference(10.0)
    assert end.x == pytest.approx(0.5 + 0.4 ** 2 / (2 * 2.0))         # v²/(2a)
    assert end.gamma == pytest.approx(1.0 - 0.2 ** 2 / (2 * 1.0))
    assert end.x_dot == 0.0 and end.gamma_dot == 0.0
    assert stop.reference(0.1).x_dot == pytest.approx(0.4 - 0.2)


def test_jog_moves_stops_when_not_renewed_and_stays_inside_bounds():
    jog = Jog(Reference(1.1, 0.0), x_dot=0.5, gamma_dot=0.0, hold_s=0.5,
              bounds=(0.05, 1.2, -3.0, 3.0))
    xs = [jog.reference(k * 0.01).x for k in range(100)]
    assert max(xs) == pytest.approx(1.2)                  # clamped at the soft limit
    jog.renew(-0.5, 0.0, 0.2, now=1.0)
    assert jog.reference(1.1).x == pytest.approx(1.15)
    assert jog.reference(1.3).x == pytest.approx(1.10)   # 0.2 s at −0.5 m/s from t = 1.0
    assert jog.reference(2.0).x == pytest.approx(1.10)   # expired at t = 1.2: holds


def test_a_move_that_brakes_into_a_limit_harder_than_a_stop_can_is_refused():
    # 2 m/s braked at 9 m/s² to end at 1.15 m: a protective stop (5 m/s²) from the start of
    # the braking would need 0.4 m, not 0.22 m, and stop at 1.15 + 0.178 = 1.33 m
    req = {"kind": "translate", "x_m": 0.85, "vmax_x": 2.0, "amax_x": 9.0}
    with pytest.raises(InfeasibleError, match="x_m: braking at 9 .* would stop at 1.327"):
        plan_maneuver(req, 0.3, 0.0, CONFIG, Safety.for_config(CONFIG))
    # the same braking far from the limit, or gentler braking into it, is fine
    plan_maneuver({**req, "x_m": 0.5}, 0.3, 0.0, CONFIG, Safety.for_config(CONFIG))
    plan_maneuver({**req, "amax_x": 4.0}, 0.3, 0.0, CONFIG, Safety.for_config(CONFIG))
