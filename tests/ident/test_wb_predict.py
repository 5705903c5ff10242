"""Horizon prediction against closed-form facts: a pendulum's period, a double integrator."""

import math

import numpy as np
import pytest

from antiswing.config import config_from_dict
from antiswing.ident.predict import (applied_voltage, fit_percent, free_run, predict_windows,
                                     windows)
from antiswing.ident.series import from_columns
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel


def _series(config, t, x, gamma, phi, theta, u_x, u_gamma):
    return from_columns({"t": t, "x": x, "gamma": gamma, "phi": phi, "theta": theta,
                         "u_x": u_x, "u_gamma": u_gamma}, config)


def test_free_swing_of_a_held_trolley_has_the_pendulum_period(config):
    """Drives held by Coulomb friction, no command: φ = φ₀ cos(√(g/L) t) to O(φ₀²)."""
    L, g = config.crane.cable_length_m, config.crane.gravity_ms2
    t = np.arange(0.0, 8.0, 0.01)
    phi = 0.01 * np.cos(math.sqrt(g / L) * t)
    zero = np.zeros_like(t)
    series = _series(config, t, zero + 0.6, zero, phi, zero, zero, zero)
    model = CraneModel.from_config(config)
    wins = windows(series, 1.0)
    pred = predict_windows(series, [model], wins)[0]
    measured = series.y[wins.samples()]
    # 0.1 % of the amplitude: what the 11-sample smoothing of the restart rate leaves
    assert np.abs(pred[..., 2] - measured[..., 2]).max() < 1e-5
    assert np.abs(pred[..., 0] - 0.6).max() < 1e-12              # the trolley stays stuck


def test_constant_voltage_on_a_frictionless_trolley_is_a_parabola(config):
    """No friction, a feather-light load: ẍ = Km·u, and the load trails, φ → a/g > 0."""
    data = config.to_dict()
    data["crane"]["load_mass_kg"] = 1e-6
    data["friction"] = {a: {"coulomb_v": 0.0, "viscous_vs": 0.0} for a in ("x", "gamma")}
    light = config_from_dict(data)
    Km, g, L = light.crane.motor_gain_x, light.crane.gravity_ms2, light.crane.cable_length_m
    u = 0.05  # small: φ stays below 0.01 rad, where sin φ = φ to 2e-5
    a = Km * u
    t = np.arange(0.0, 5.0, 0.01)
    x = 0.2 + 0.5 * a * t ** 2
    phi = a / g * (1.0 - np.cos(math.sqrt(g / L) * t))
    zero = np.zeros_like(t)
    series = _series(light, t, x, zero, phi, zero, zero + u, zero)
    wins = windows(series, 1.0)
    pred = predict_windows(series, [CraneModel.from_config(light)], wins)[0]
    measured = series.y[wins.samples()]
    assert np.abs(pred[..., 0] - measured[..., 0]).max() < 1e-6
    assert np.abs(pred[..., 2] - measured[..., 2]).max() < 2e-3 * a / g


def test_delay_and_lag_of_the_input_path(config, clean):
    """A delay shifts the command by whole samples; a lag answers a step with 1 − e^(−t/τ)."""
    p = CraneModel.from_config(config).params()
    p[ix.DELAY_X] = 0.05
    p[ix.LAG_G] = 0.1
    step = clean.slice(0, 600)
    u = np.zeros_like(step.u)
    u[100:, :] = 1.0
    import dataclasses

    stepped = dataclasses.replace(step, u=u)
    applied = applied_voltage(stepped, p)
    assert np.flatnonzero(applied[:, 0])[0] == 105
    k = np.arange(100, 300)
    assert np.allclose(applied[k + 1, 1], 1.0 - np.exp(-(k + 1 - 100) * 0.01 / 0.1), atol=1e-12)


def test_fit_percent_is_100_for_a_perfect_and_0_for_the_mean_predictor():
    rng = np.random.default_rng(1)
    y = rng.normal(size=(500, 4))
    assert fit_percent(y, y) == pytest.approx(np.full(4, 100.0))
    assert fit_percent(y, np.broadcast_to(y.mean(axis=0), y.shape)) == pytest.approx(np.zeros(4))


def test_free_run_drifts_while_the_horizon_prediction_does_not(config, recordings):
    """A closed-loop recording replayed open-loop drifts (the reason for the horizon)."""
    from antiswing.sim.effects import get, make_spec

    series = recordings([make_spec(get("rail_tilt"), "x", {"tilt_rad": 0.02})])
    model = CraneModel.from_config(config)
    free = fit_percent(series.y, free_run(series, model))
    wins = windows(series, 1.0)
    horizon = fit_percent(series.y[wins.samples()].reshape(-1, 4),
                          predict_windows(series, [model], wins)[0].reshape(-1, 4))
    assert free[0] < 0.0 < horizon[0]


def test_a_hoisting_recording_is_predicted_with_its_cable_length(config):
    """The optional L column drives the model's cable length: with it a hoisting run is
    predicted as well as a fixed-length one; read as the nominal length it is not."""
    from antiswing.sim.replay import replay
    from antiswing.sim.sensors import Sensors

    t = np.arange(0.0, 12.0, 0.01)
    u_x = 1.5 * np.sign(np.sin(2 * np.pi * t / 3.0))
    L = 0.9 - 0.3 * np.sin(np.pi * t / 12.0) ** 2  # hoist up 0.3 m and back
    model = CraneModel.from_config(config)
    grid, held, states = replay(model, t, u_x, np.zeros_like(t), x0=0.6, cable_length=L)
    measured = Sensors("ideal").measure_many(states)
    columns = {"t": grid, "u_x": held[:, 0], "u_gamma": held[:, 1],
               **{c: measured[:, i] for i, c in enumerate(("x", "gamma", "phi", "theta"))}}
    with_L = from_columns({**columns, "L": np.interp(grid, t, L)}, config)
    without_L = from_columns(columns, config)
    fits = []
    for series in (with_L, without_L):
        wins = windows(series, 1.0)
        pred = predict_windows(series, [model], wins)[0]
        fits.append(fit_percent(series.y[wins.samples()].reshape(-1, 4), pred.reshape(-1, 4)))
    assert fits[0][2] > 99.0 and fits[1][2] < fits[0][2] - 5.0
