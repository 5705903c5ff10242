"""Residual analysis: correlation tests like MATLAB's resid, and friction curves as shapes."""

import numpy as np
import pytest

from antiswing.ident import residuals
from antiswing.ident.predict import windows
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.effects import get, make_spec


def test_correlation_matches_numpy_and_white_noise_stays_in_the_band():
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=2000), rng.normal(size=2000)
    lags = np.arange(-5, 6)
    ours = residuals.correlation(a, b, lags)
    full = np.correlate(a - a.mean(), b - b.mean(), "full") / (len(a) * a.std() * b.std())
    centre = len(a) - 1
    assert np.allclose(ours, full[centre + lags])
    doc = residuals.resid(rng.normal(size=(4000, 4)), rng.normal(size=(4000, 2)))
    outside = [entry["outside_band"] for entry in doc["autocorrelation"].values()]
    assert max(outside) <= 0.08  # 99 % band: about 1 lag in 100 outside by chance
    assert doc["band_99"] == np.float64(2.576 / np.sqrt(4000)).round(12) or \
        abs(doc["band_99"] - 2.576 / np.sqrt(4000)) < 1e-12


def test_a_delayed_copy_of_the_input_shows_at_its_lag():
    rng = np.random.default_rng(3)
    u = rng.normal(size=(3000, 2))
    e = np.zeros((3000, 4))
    e[7:, 0] = u[:-7, 0]  # residual of x follows u_x seven samples later
    doc = residuals.resid(e + 0.1 * rng.normal(size=e.shape), u)
    cross = doc["cross_correlation"]["x~u_x"]
    assert doc["cross_lags"][int(np.argmax(cross["values"]))] == 7


def test_stribeck_residual_rises_toward_zero_speed(config, recordings):
    """The base model misses friction that grows toward rest: the residual trolley force
    (against the motion) is larger at low speed than at high speed."""
    hidden = make_spec(get("stribeck_friction"), "x", {"static_excess_v": 1.0,
                                                       "stribeck_speed": 0.05})
    series = recordings([hidden])
    curve = residuals.against_states(series, CraneModel.from_config(config))["x_force_v~x_dot"]
    speed, force = np.abs(curve["at"]), np.array(curve["mean"]) * -np.sign(curve["at"])
    slow, fast = force[speed < 0.08], force[speed > 0.15]
    assert slow.size and fast.size and slow.mean() > fast.mean() + 0.2


def _window_errors(series, model):
    from antiswing.ident.objective import Free, Objective, channel_spread

    wins = windows(series, 1.0)
    objective = Objective(series, model, Free(()), wins, channel_spread(series, wins))
    pred, sse = objective.evaluate(np.zeros(0))
    return wins, (pred - objective.measured) * objective.weight, sse


def test_regime_shares_and_worst_windows(config, recordings):
    series = recordings([make_spec(get("stiction"), "x", {"excess_v": 0.8})])
    model = CraneModel.from_config(config)
    wins, errors, sse = _window_errors(series, model)
    out = residuals.regimes(series, wins, errors)
    for entry in out.values():
        assert 0.0 <= entry["time_share"] <= 1.0 and 0.0 <= entry["error_share"] <= 1.0
    # stiction holds the trolley at reversals: the model goes wrong there
    assert out["reversal"]["concentration"] > 2.0
    wins, errors, _ = _window_errors(recordings(), model)
    clean = residuals.regimes(recordings(), wins, errors)
    assert clean["reversal"]["concentration"] < 0.5 * out["reversal"]["concentration"]
    worst = residuals.worst_windows(series, *_window_errors(series, model)[::2])
    assert worst[0]["error_share"] >= worst[1]["error_share"] >= worst[2]["error_share"]
    assert worst[0]["error_share"] == pytest.approx(max(sse) / sse.sum())


def test_horizon_errors_are_white_only_when_nothing_is_missing(config, recordings):
    model = CraneModel.from_config(config)
    _, clean_errors, _ = _window_errors(recordings(seconds=60.0), model)
    tilted = recordings([make_spec(get("rail_tilt"), "x", {"tilt_rad": 0.01})], seconds=60.0)
    _, tilted_errors, _ = _window_errors(tilted, model)
    assert residuals.whiteness(clean_errors[:, -1, :])["white"]
    assert not residuals.whiteness(tilted_errors[:, -1, :])["white"]
