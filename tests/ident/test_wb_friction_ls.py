"""The paper's friction LS (23)-(25) recovers the friction of a simulated crane of known friction."""

import numpy as np
import pytest

from antiswing.config import paper_config
from antiswing.errors import IdentificationError
from antiswing.ident import friction_ls, synth
from antiswing.ident.series import from_columns


@pytest.fixture(scope="module")
def paper_run():
    """A PD run on the references (39), (41) of the crane with the paper's friction (40), (42)."""
    return synth.generate_series(paper_config(), seconds=30.0, seed=5)


@pytest.mark.parametrize("axis", ["x", "gamma"])
def test_recovers_the_papers_asymmetric_friction(paper_run, axis):
    truth = paper_config().friction(axis)
    doc = friction_ls.identify(paper_run, axis)
    got = doc["params"]
    assert got["coulomb_pos_v"] == pytest.approx(truth.c_pos, abs=0.06)
    assert got["coulomb_neg_v"] == pytest.approx(truth.c_neg, abs=0.06)
    assert got["viscous_pos_vs"] == pytest.approx(truth.b_pos, abs=0.2)
    assert got["viscous_neg_vs"] == pytest.approx(truth.b_neg, abs=0.2)
    assert doc["fit_percent"] > 80.0
    assert set(doc["params"]) == {"coulomb_pos_v", "coulomb_neg_v", "viscous_pos_vs",
                                  "viscous_neg_vs"}


def test_the_linearised_model_alone_would_misread_the_coupling(paper_run):
    """Why y uses the full model: the jib's Coriolis and inertia terms are as large as its
    friction. Dropping them (y = γ̈/Kmγ − u, the bare eq. (23)) biases the viscous terms."""
    crane = paper_run.config.crane
    k = slice(6, len(paper_run) - 6)
    y = paper_run.ydd[k, 1] / crane.motor_gain_gamma - paper_run.u[k, 1]
    v = paper_run.yd[k, 1]
    eta, xi = v > 0.02, v < -0.02
    Phi = np.column_stack([-v * eta, -v * xi, -1.0 * eta, 1.0 * xi])[eta | xi]
    naive, *_ = np.linalg.lstsq(Phi, y[eta | xi], rcond=None)
    full = friction_ls.identify(paper_run, "gamma")["params"]
    truth = paper_config().friction("gamma")
    assert abs(naive[0] - truth.b_pos) > 3 * abs(full["viscous_pos_vs"] - truth.b_pos)


def test_a_drive_that_never_moves_is_refused(config):
    t = np.arange(0.0, 6.0, 0.01)
    zero = np.zeros_like(t)
    series = from_columns({"t": t, "x": zero + 0.5, "gamma": zero, "phi": zero, "theta": zero,
                           "u_x": zero, "u_gamma": zero}, config)
    with pytest.raises(IdentificationError, match="x drive moves outside the zero band"):
        friction_ls.identify(series, "x")
    with pytest.raises(IdentificationError, match="axis must be x or gamma"):
        friction_ls.identify(series, "phi")
