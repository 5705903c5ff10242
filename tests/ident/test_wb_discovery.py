"""Physics outside the vocabulary in lab-like closed-loop runs: diagnose finds where it is and
what it follows, discovery proposes its form, and the proposal added with --model brings the
held-out error to the noise floor with coefficients near the truth.

The hidden physics (tests/ident/wb_cases.py) acts on the simulated plant through drive volts
or the plant's own mass matrix, never through the user-term compiler under test.
"""

import re

import numpy as np
import pytest
from wb_cases import (COGGING_ACC_MS2, COGGING_PITCH_M, DRAG_PER_M, GUST_N, GUST_PERIOD_S,
                      SPRING_PER_S2, SPRING_REST_M, cable_drag, cogging, energy_chain, gust)

from antiswing.ident import diagnose as dg
from antiswing.ident import synth, unexplained, workbench
from antiswing.ident.objective import channel_spread, normalised_error
from antiswing.ident.predict import DEFAULT_HORIZON_S, windows
from antiswing.ident.series import from_columns

HIDDEN = {"cogging": cogging, "cable_drag": cable_drag, "energy_chain": energy_chain,
          "gust": gust}
# (channel, variable that must lead depends_on)
WHERE = {"cogging": ("x", "x"), "cable_drag": ("x", "x_dot"), "energy_chain": ("x", "x"),
         "gust": ("phi", "t")}


@pytest.fixture(scope="module")
def diagnosed(config):
    """name -> (series, the part of diagnose's document about the unexplained: its
    `unexplained`, `noise_floor` and `normalised_error`), each made on first use (the ranking
    of the vocabulary, diagnose's costly part, is tested elsewhere)."""
    cache = {}

    def get(name):
        if name not in cache:
            series = from_columns(synth.generate(config, disturbance=HIDDEN[name](config),
                                                 seed=5), config, source="synthetic")
            model = workbench.base_model(series)
            wins = windows(series, DEFAULT_HORIZON_S)
            spread = channel_spread(series, wins)
            sse, pred = dg.base_scores(series, model, wins, spread)
            error = normalised_error(sse.sum())
            missing, floor, _ = workbench.unexplained_part(series, model, wins, spread, pred,
                                                           error)
            cache[name] = series, {"unexplained": missing, "noise_floor": floor,
                                   "normalised_error": error}
        return cache[name]

    return get


@pytest.mark.parametrize("name", list(HIDDEN))
def test_the_verdict_is_honest_and_points_at_the_right_place(diagnosed, name):
    _, doc = diagnosed(name)
    missing = doc["unexplained"]
    assert missing is not None and doc["normalised_error"] > 2 * doc["noise_floor"]
    channel, lead = WHERE[name]
    assert missing["channel"] == channel
    assert missing["depends_on"][0] == lead
    assert missing["proposal"] is not None
    assert missing["proposal"]["error_reduction"] > 0.3


def _added(diagnosed, name):
    """The proposal added with --model: fitted values and held-out error over the floor."""
    series, doc = diagnosed(name)
    term = doc["unexplained"]["proposal"]["term"]
    fitted = workbench.fit_document(series, workbench.model_specs([term]))
    label = workbench.model_specs([term])[0].label
    values = {key[len(label) + 1:]: entry["value"] for key, entry in fitted["params"].items()}
    ratio = fitted["ladder"][-1]["normalised_error"] / doc["noise_floor"]
    return term, values, ratio


def test_cogging_proposal_is_a_sine_of_the_travel_near_the_truth(diagnosed):
    term, values, ratio = _added(diagnosed, "cogging")
    assert re.match(r"term:x:a\*sin\(2\*pi\*x/w \+ p\)", term)
    assert abs(values["a"] - COGGING_ACC_MS2) < 0.05
    assert abs(values["w"] - COGGING_PITCH_M) < 0.002
    assert ratio < 2.0


def test_cable_drag_proposal_is_quadratic_in_the_speed(diagnosed):
    term, values, ratio = _added(diagnosed, "cable_drag")
    assert "abs(x_dot)*x_dot" in term
    assert abs(values["k1"] + DRAG_PER_M) < 0.15 * DRAG_PER_M
    assert ratio < 2.0


def _force(term, values, **variables):
    """The fitted term's value at the given variables (sympy's numbers, not the kernel's)."""
    expr = workbench.model_specs([term])[0].effect.expr
    subs = {sym: values.get(sym.name, variables.get(sym.name, 0.0)) for sym in
            expr.free_symbols}
    return float(expr.subs(subs))


def test_energy_chain_proposal_is_a_spring_about_its_rest_point(diagnosed):
    term, values, ratio = _added(diagnosed, "energy_chain")
    for x in (0.45, 0.6, 0.75):  # the travel of the run
        truth = -SPRING_PER_S2 * (x - SPRING_REST_M)
        assert abs(_force(term, values, x=x) - truth) < 0.05, (term, values)
    slope = _force(term, values, x=0.75) - _force(term, values, x=0.45)
    assert abs(slope / 0.3 + SPRING_PER_S2) < 0.2 * SPRING_PER_S2
    assert ratio < 2.0


def test_gust_proposal_is_a_force_on_the_load_at_its_period(diagnosed, config):
    """The wind pushes the load: the swing (a torque F L over m L²) and, through the cable, the
    trolley. A φ term would leave the trolley's part (it ended at 6.6× the floor); the proposal
    is one force on the load (`term:load:`, per unit load mass), which acts in both. Added
    with --model as it is, its amplitude and period come out near the truth and the held-out
    error within 2× the noise floor."""
    _, doc = diagnosed("gust")
    term = doc["unexplained"]["proposal"]["term"]
    assert term.startswith("term:load:") and "t/T" in term
    term, values, ratio = _added(diagnosed, "gust")
    truth = GUST_N / config.crane.load_mass_kg
    assert abs(values["T"] - GUST_PERIOD_S) < 0.05
    for t in (1.0, 2.5, 4.0, 5.5):   # the fitted force against the true one over a period
        assert abs(_force(term, values, t=t) - truth * np.sin(2 * np.pi * t / GUST_PERIOD_S)
                   ) < 0.05 * truth, t
    assert ratio < 2.0


def test_a_faint_residual_gets_no_proposal(clean):
    """Forced through analyse on the plain run (error said to be 3× the floor): no equation
    stands out, so no form is invented."""
    model = workbench.base_model(clean)
    wins = windows(clean, DEFAULT_HORIZON_S)
    _, pred = dg.base_scores(clean, model, wins, channel_spread(clean, wins))
    missing = unexplained.analyse(clean, model, wins, pred, np.full(4, 3.0), propose=True)
    assert missing["proposal"] is None


def test_a_library_term_of_pure_noise_is_not_selected():
    """Sparse selection on held-out folds: a residual that is a clean sine of x plus noise
    keeps the sine and none of twenty noise columns."""
    from antiswing.ident.discovery import select

    rng = np.random.default_rng(0)
    n = 4000
    x = rng.uniform(0.4, 0.8, n)
    noise_cols = rng.normal(size=(n, 20))
    X = np.column_stack([np.sin(2 * np.pi * x / 0.08), noise_cols])
    y = 0.3 * X[:, 0] + 0.05 * rng.normal(size=n)
    coef = select(X, y, np.arange(n) % 4)
    assert np.flatnonzero(coef).tolist() == [0] and abs(coef[0] - 0.3) < 0.01


def test_a_term_without_parameters_is_a_fixed_force(diagnosed):
    """The true cogging written as a formula with numbers only: nothing to fit, and the
    held-out error of the ladder falls to the floor."""
    series, doc = diagnosed("cogging")
    fixed = f"term:x:{COGGING_ACC_MS2}*sin(2*pi*x/{COGGING_PITCH_M})"
    fitted = workbench.fit_document(series, workbench.model_specs([fixed]))
    assert fitted["params"] == {} and fitted["model"] == [fixed]
    assert fitted["ladder"][-1]["normalised_error"] < 2.0 * doc["noise_floor"]
    assert fitted["ladder"][0]["normalised_error"] > 10.0 * doc["noise_floor"]
