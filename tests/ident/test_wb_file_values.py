"""The parameter file's own values as the thing a model fails on: a recording read with a file
whose load mass and trolley motor gain are wrong is not diagnosed as an unknown force (a file
that is right but misses a force, tests/ident/test_wb_unexplained.py, is not told to
calibrate; nor is a file that predicts to the noise floor refitted)."""

from __future__ import annotations

import dataclasses
import re

import pytest
from antiswing.ident import synth, workbench
from antiswing.ident.series import from_columns

TRUE_LOAD_KG, TRUE_GAIN_X = 1.2, 1.15     # the file says 0.6 kg and 1.0


@pytest.fixture(scope="module")
def heavy_doc(config):
    """The crane's load is twice and its trolley drive 15 % stronger than its file says."""
    truth = dataclasses.replace(config, crane=dataclasses.replace(
        config.crane, load_mass_kg=TRUE_LOAD_KG, motor_gain_x=TRUE_GAIN_X))
    columns = synth.generate(truth, seconds=20.0, seed=3)
    return workbench.diagnose(from_columns(columns, config, source="synthetic"))


def test_a_wrong_file_is_said_to_be_wrong_with_the_values_it_should_have(heavy_doc, config):
    check = heavy_doc["file_values"]
    assert heavy_doc["missing"] == [] and heavy_doc["unexplained"] is not None
    assert check["significant"] and check["error_reduction"] > 0.5
    assert check["changed"]["crane.load_mass_kg"]["file"] == config.crane.load_mass_kg
    assert check["changed"]["crane.load_mass_kg"]["fitted"] == pytest.approx(TRUE_LOAD_KG,
                                                                            rel=0.05)
    assert check["changed"]["crane.motor_gain_x"]["fitted"] == pytest.approx(TRUE_GAIN_X,
                                                                            rel=0.03)
    # friction was right: not among the values said to be wrong
    assert not any(name.startswith("friction.") for name in check["changed"])
    verdict = heavy_doc["verdict"]
    assert verdict.startswith("the parameter file's own values may be what is wrong")
    assert "calibrate first" in verdict
    assert re.search(r"\(.*crane\.load_mass_kg 0\.6 → 1\.[12]\d*.*\): calibrate", verdict), verdict


@pytest.mark.parametrize("proposal, first", [(None, True), (0.3, True), (0.9, False)])
def test_the_larger_held_out_gain_leads_the_verdict(proposal, first):
    check = {"significant": True, "error_reduction": 0.6, "paired_t": 5.0,
             "changed": {"crane.motor_gain_x": {"file": 1.0, "fitted": 1.2}}}
    missing = {"channel": "x", "times_floor": 9.0, "depends_on": ["x"], "signature": "a force",
               "proposal": None if proposal is None else {"error_reduction": proposal}}
    white = {"white": False}
    verdict = workbench._verdict([], 0.1, 0.01, white, 1.0, missing, check)
    assert verdict.startswith("the parameter file's own values") is first
    assert ("less than the proposed term" in verdict) is (not first)
