"""Diagnose on recordings with a hidden effect: names it, and fitting it makes the error fall."""

import numpy as np
import pytest
from wb_cases import CASES

from antiswing.ident import diagnose as dg
from antiswing.ident import evidence, workbench
from antiswing.sim.effects import get, make_spec


def _label(candidate):
    return candidate["effect"] + (f":{candidate['axis']}" if candidate["axis"] else "")


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.label)
def test_diagnose_names_the_hidden_effect_and_fit_recovers_it(case, recordings):
    series = recordings([case.spec()], seconds=case.seconds, compensate=case.compensate)
    doc = workbench.diagnose(series)
    ranked = doc["candidates"]
    top = ranked[0]
    # first, or first among a reported look-alike pair
    assert case.label == _label(top) or case.label in top.get("lookalikes", []), \
        [(_label(c), round(c["error_reduction"], 3)) for c in ranked[:3]]
    mine = next(c for c in ranked if _label(c) == case.label)
    assert mine["significant"] and case.label in doc["missing"]
    assert mine["error_reduction"] >= 1.0 / 3.0          # held-out
    assert any(ch.isdigit() for ch in mine["evidence"])   # evidence quotes fitted numbers
    fitted = workbench.fit_document(series, [make_spec(get(case.effect), case.axis,
                                                       use="start")])
    for name, tolerance in case.tolerance.items():
        value = fitted["params"][f"{case.label}.{name}"]["value"]
        assert abs(value - case.values[name]) <= tolerance, (name, value)
    base, after = fitted["ladder"][0], fitted["ladder"][1]
    assert after["normalised_error"] <= (2.0 / 3.0) * base["normalised_error"]


def test_nothing_is_significant_when_nothing_is_missing(clean, recordings):
    """The null case, on two noise seeds: the best candidate's held-out gain stays below 3 %
    (the margin under MIN_REDUCTION that diagnose.py's docstring quotes)."""
    for series in (clean, recordings(seed=11)):
        doc = workbench.diagnose(series)
        assert doc["missing"] == []
        assert max(c["error_reduction"] for c in doc["candidates"]) < 0.03
        assert doc["verdict"].startswith("no effect is significant: the 1 s-ahead "
                                         "prediction errors are white")
        assert doc["residuals"]["horizon_whiteness"]["white"]
        # the model predicts to within twice what sensor noise alone costs
        assert doc["normalised_error"] < 2.0 * doc["noise_floor"]


def test_two_hidden_effects_are_found_one_after_the_other(recordings):
    hidden = [make_spec(get("rail_tilt"), "x", {"tilt_rad": 0.015}),
              make_spec(get("swing_damping"), "phi", {"damping_per_s": 0.15})]
    series = recordings(hidden)
    first = workbench.diagnose(series)
    assert first["missing"][0] == "rail_tilt:x"
    found = first["missing"][0]
    second = workbench.diagnose(series, workbench.model_specs(found))
    assert second["model"] == [found]
    assert second["missing"][0] == "swing_damping:phi"
    third = workbench.diagnose(series, workbench.model_specs("rail_tilt:x,swing_damping:phi"))
    assert third["missing"] == []


def _scored(label_sse, reduction):
    effect = get("rail_tilt") if label_sse[0].startswith("rail") else get("asymmetric_friction")
    item = dg.Scored(make_spec(effect, "x", use="start"), np.asarray(label_sse[1]),
                     np.zeros((1, 1, 4)), np.zeros(1), np.zeros(1))
    item.reduction, item.significant = reduction, True
    return item


def test_lookalikes_are_paired_only_when_neither_is_better_window_by_window():
    rng = np.random.default_rng(0)
    sse = rng.uniform(1.0, 2.0, 40)
    same = _scored(("rail_tilt", sse), 0.9), _scored(("asym", sse * rng.uniform(0.95, 1.05, 40)),
                                                     0.88)
    dg._mark_lookalikes(list(same))
    assert same[0].lookalikes == ["asymmetric_friction:x"]
    assert "tilt" in evidence.tell_apart("rail_tilt:x", "asymmetric_friction:x")
    better = _scored(("rail_tilt", sse), 0.9), _scored(("asym", sse * 1.5), 0.85)
    dg._mark_lookalikes(list(better))
    assert better[0].lookalikes == []


def test_evidence_quotes_a_measured_residual_that_agrees_with_the_fit(recordings):
    """The tilt's fitted force and the base model's measured residual force are independent
    readings of the same thing (one from the prediction-error fit, one from the equation
    residual at the measured states): they agree."""
    import re

    series = recordings([make_spec(get("rail_tilt"), "x", {"tilt_rad": 0.02})])
    doc = workbench.diagnose(series)
    text = next(c["evidence"] for c in doc["candidates"] if c["effect"] == "rail_tilt")
    fitted = float(re.search(r"constant ([+-]\d+\.\d+) V", text).group(1))
    measured = [float(v) for v in re.findall(r"([+-]\d+\.\d+) V moving", text)]
    assert len(measured) == 2
    assert all(abs(m - fitted) < 0.05 for m in measured)


def test_a_gap_in_the_recording_does_not_hide_the_effect(recordings, config):
    """Half a second lost mid-run: no window spans it and rates are smoothed on each side
    separately, so the tilt is still found."""
    from antiswing.ident.series import from_columns

    series = recordings([make_spec(get("rail_tilt"), "x", {"tilt_rad": 0.02})])
    keep = np.ones(len(series), dtype=bool)
    keep[1500:1550] = False
    columns = {"t": series.t[keep], "u_x": series.u[keep, 0], "u_gamma": series.u[keep, 1],
               **{c: series.y[keep, i] for i, c in enumerate(("x", "gamma", "phi", "theta"))}}
    gapped = from_columns(columns, config)
    assert gapped.gap_after.sum() == 1
    doc = workbench.diagnose(gapped)
    assert doc["missing"][:1] == ["rail_tilt:x"]
    assert doc["candidates"][0]["error_reduction"] > 0.8
