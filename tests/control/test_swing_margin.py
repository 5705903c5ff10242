"""The identification reference's swing, predicted and kept inside a margin of the limit.

The prediction is checked against the closed-form response of a linear pendulum to a sinusoidal
support acceleration started at rest, and the designed excitation against the full nonlinear
simulated crane under the identification PD (a swing of up to 0.1 rad left over at the start).
"""

import math

import numpy as np
import pytest

from antiswing.config import default_config
from antiswing.control import closed_loop, swing_margin
from antiswing.control.excitation import (Excitation, IdentificationPD, Shaped, speed_sweep,
                                          steps, swing_decay)
from antiswing.errors import InfeasibleError
from antiswing.sim.crane_model import CraneModel

CONFIG = default_config()
CRANE = CONFIG.crane
LIMIT = CONFIG.limits.swing_max_rad
TARGET = swing_margin.SWING_FRACTION * LIMIT
MID = 0.625                                   # mid-travel of the default soft limits


def test_pendulum_response_is_the_closed_form_of_a_sine_started_at_rest():
    # L φ̈ + g φ = −A ω² sin ωt from rest: φ = K (sin ωt − (ω/ω0) sin ω0 t),
    # K = −A ω² / (L (ω0² − ω²))
    length, g, amplitude, w = 0.9, 9.81, 0.1, 2.0
    w0 = math.sqrt(g / length)
    dt = 0.001
    t = np.arange(0.0, 12.0, dt)
    phi = swing_margin.pendulum_response(-amplitude * w * w * np.sin(w * t), dt, length, g)
    k = -amplitude * w * w / (length * (w0 * w0 - w * w))
    exact = k * (np.sin(w * t) - (w / w0) * np.sin(w0 * t))
    # the input held over each step lags it by dt/2
    assert np.max(np.abs(phi - exact)) < 0.01 * np.max(np.abs(exact))


def test_free_swing_from_a_displacement_is_the_small_swing_period():
    # a trolley step of d swings the load by d/L at the period 2π√(L/g)
    dt, d = 0.001, 0.02
    x = np.where(np.arange(0, 10.0, dt) >= 1.0, d, 0.0)
    phi = swing_margin.pendulum_response(np.gradient(np.gradient(x, dt), dt), dt,
                                         CRANE.cable_length_m, CRANE.gravity_ms2)
    assert np.max(np.abs(phi)) == pytest.approx(d / CRANE.cable_length_m, rel=0.02)
    crossings = np.flatnonzero(np.diff(np.sign(phi[1200:])) != 0) * dt
    assert np.mean(np.diff(crossings)) * 2 == pytest.approx(CRANE.swing_period_s, rel=0.01)


def peak_swing(motion, start_phi: float = 0.0) -> float:
    run = closed_loop.run(CraneModel.from_config(CONFIG), IdentificationPD(CONFIG), motion,
                          motion.duration + 3 * CRANE.swing_period_s,
                          start={"x": MID, "phi": start_phi})
    return float(np.max(np.abs(run.measured[:, 2:4])))


@pytest.mark.parametrize("leftover", [0.0, 0.1])
def test_the_papers_excitation_is_shrunk_until_its_swing_keeps_the_margin(leftover):
    paper = Excitation(MID, 0.0, 24.0, ("x",))
    design = swing_margin.design(paper, CRANE, LIMIT, leftover)
    assert 0.3 < design.scale < 1.0               # (39) at 0.6 m is predicted above the target
    assert design.predicted_peak_rad == pytest.approx(TARGET, abs=1e-4)
    assert design.motion.ax == pytest.approx(0.6 * design.scale)
    assert peak_swing(design.motion, leftover) < TARGET


def test_a_gentle_shape_is_left_as_asked_and_a_swinging_load_is_refused():
    slow = Shaped(MID, 0.0, "x", "speed_sweep", speed_sweep([0.02, 0.04]))
    design = swing_margin.design(slow, CRANE, LIMIT)
    assert design.scale == 1.0 and design.motion is slow
    with pytest.raises(InfeasibleError, match="already swings 0.310 rad"):
        swing_margin.design(slow, CRANE, LIMIT, leftover_rad=0.31)


def test_slewing_alone_keeps_the_margin_on_the_simulated_crane():
    # the slew's Coriolis pull taken as its magnitude predicted 0.30 rad where the plant swung
    # 0.34 rad (measured 2026-12-21); taken with either sign, 0.30 rad against 0.29 rad
    design = swing_margin.design(Excitation(MID, 0.0, 24.0, ("gamma",)), CRANE, LIMIT)
    assert design.predicted_peak_rad == pytest.approx(TARGET, abs=1e-4)
    assert 0.9 * TARGET < peak_swing(design.motion) < TARGET


def test_the_slew_is_asked_no_more_than_its_drive_gives():
    # (41) at 2 rad asks 5 rad/s² of the jib, 150 % of what 10 V gives at mid-jib
    assert swing_margin.accel_scale(Excitation(MID, 0.0, 24.0, ("gamma",)), CRANE) < 0.5


@pytest.mark.parametrize("shape, table", [
    ("steps", steps(0.03)),
    ("swing_decay", swing_decay([0.1, 0.3], CRANE.cable_length_m, CRANE.gravity_ms2)),
    # the damping-vs-drag experiment: the large swing first, a small one 5 s after it
    ("swing_decay", swing_decay([0.3, 0.1], CRANE.cable_length_m, CRANE.gravity_ms2, 2, 5.0))])
def test_the_separating_shapes_keep_the_margin_on_the_simulated_crane(shape, table):
    design = swing_margin.design(Shaped(MID, 0.0, "x", shape, table), CRANE, LIMIT)
    assert design.predicted_peak_rad <= TARGET + 1e-9
    assert peak_swing(design.motion) < TARGET
