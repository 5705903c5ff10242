"""Physics outside the vocabulary: diagnose says an effect is missing, where and what it
follows, and never calls it noise; with nothing hidden it says the model predicts to the floor."""

import json

import numpy as np
import pytest
from wb_cases import COGGING_PITCH_M, PHI_SCALE, cogging

from antiswing.ident import synth, unexplained, workbench
from antiswing.ident.series import from_columns

NOISE_WORDS = "what remains is the sensor noise"


@pytest.fixture(scope="module")
def cogged(config):
    """Leadscrew cogging: 0.35 m/s² peak every 8 cm of travel, a force no effect has."""
    return from_columns(synth.generate(config, disturbance=cogging(config), seed=3), config,
                        source="synthetic")


@pytest.fixture(scope="module")
def phi_high(config):
    """The swing encoder reads 10 % high: the recording's φ column rescaled."""
    columns = synth.generate(config, seed=3)
    columns["phi"] = PHI_SCALE * columns["phi"]
    return from_columns(columns, config, source="synthetic")


@pytest.fixture(scope="module")
def cogged_doc(cogged):
    return workbench.diagnose(cogged)


@pytest.fixture(scope="module")
def phi_doc(phi_high):
    return workbench.diagnose(phi_high)


def _honest(doc):
    assert doc["normalised_error"] > unexplained.FLOOR_MULTIPLE * doc["noise_floor"]
    assert NOISE_WORDS not in doc["verdict"] and "noise floor" not in doc["verdict"][:40]
    assert "missing" in doc["verdict"] and "not noise" in doc["verdict"]
    missing = json.loads(json.dumps(doc))["unexplained"]  # what `--json` prints
    assert missing is not None and missing["proposal"]["term"].startswith(
        (f"term:{missing['channel']}:", f"sensor:{missing['channel']}:"))
    workbench.model_specs([missing["proposal"]["term"]])  # what --model accepts as it is
    assert missing["times_floor"] > unexplained.FLOOR_MULTIPLE
    assert set(missing["depends_on"]) <= set(unexplained.variables_names())
    return missing


def test_cogging_is_a_trolley_force_that_follows_the_position(cogged_doc):
    missing = _honest(cogged_doc)
    assert missing["channel"] == "x"
    assert missing["depends_on"][0] == "x"
    assert "trolley force that repeats every" in missing["signature"]
    assert "independent of speed and direction" in missing["signature"]
    assert "conservative" in missing["signature"]


def test_cogging_wavelength_is_read_from_the_spectrum_against_position(cogged_doc):
    import re

    text = cogged_doc["unexplained"]["signature"]
    wavelength = float(re.search(r"every (\d+\.\d+) m", text).group(1))
    assert abs(wavelength - COGGING_PITCH_M) <= 0.005


def test_swing_encoder_scale_error_is_found_on_phi(phi_doc):
    import re

    missing = _honest(phi_doc)
    assert missing["channel"] == "phi"
    assert missing["depends_on"][0] == "phi"
    assert "sensor scale error" in missing["signature"]
    percent = float(re.search(r"about (\d+) % high", missing["signature"]).group(1))
    assert abs(percent - 100 * (PHI_SCALE - 1)) <= 3


def test_swing_scale_error_proposal_is_a_reading_that_brings_the_floor(phi_doc, phi_high):
    """A reading off by a factor is proposed as a sensor term, not a force (as a φ torque
    following ẍ it left 4.7× the floor): added with --model as it is, the reading's scale comes
    out near the truth and the held-out error within 2× the noise floor."""
    term = phi_doc["unexplained"]["proposal"]["term"]
    assert term.startswith("sensor:phi:(1 + k)*phi; k=") and term.endswith("[-0.9,4]")
    fitted = workbench.fit_document(phi_high, workbench.model_specs([term]))
    k = fitted["params"]["sensor:phi:(1 + k)*phi.k"]
    assert abs(k["value"] - (PHI_SCALE - 1)) < 0.01 and k["stderr"] < 0.01
    assert fitted["ladder"][-1]["normalised_error"] < 2.0 * phi_doc["noise_floor"]


def test_nothing_hidden_means_nothing_unexplained(clean, recordings):
    for series in (clean, recordings(seed=11)):
        doc = workbench.diagnose(series)
        assert doc["unexplained"] is None and doc["missing"] == []
        assert doc["file_values"] is None    # nothing to explain: the file is not refitted
        assert NOISE_WORDS in doc["verdict"]


def test_the_floor_decides_the_wording():
    assert unexplained.predicts_to_floor(0.019, 0.01, white=True)
    assert not unexplained.predicts_to_floor(0.021, 0.01, white=True)
    assert not unexplained.predicts_to_floor(0.012, 0.01, white=False)


def test_explained_share_catches_a_relation_a_correlation_misses():
    """A force that repeats along the travel has no correlation with x but its binned mean
    curve explains it; noise explains nothing after the bias correction."""
    rng = np.random.default_rng(0)
    x = rng.uniform(0.4, 0.8, 3000)
    force = np.sin(2 * np.pi * x / 0.08) + 0.1 * rng.normal(size=x.size)
    assert abs(np.corrcoef(x, force)[0, 1]) < 0.2
    assert unexplained.explained_share(x, force) > 0.8  # 6 bins a period: sinc² ≈ 0.9
    assert abs(unexplained.explained_share(x, rng.normal(size=x.size))) < 0.02


def test_spatial_period_finds_the_wavelength_and_its_amplitude():
    x = np.linspace(0.3, 0.9, 4000)
    wavelength, share, amplitude = unexplained.spatial_period(x, 0.2 * np.cos(2 * np.pi * x
                                                                               / 0.05))
    assert abs(wavelength - 0.05) < 0.001 and share > 0.8 and abs(amplitude - 0.2) < 0.03


def test_a_faint_residual_is_said_to_be_faint_not_given_a_form(clean):
    """Prediction error above the floor but no equation standing out (here: forced through
    analyse on the plain run) gives no invented physics."""
    from antiswing.ident import diagnose as dg
    from antiswing.ident.objective import channel_spread
    from antiswing.ident.predict import windows

    model = workbench.base_model(clean)
    wins = windows(clean, 1.0)
    _, pred = dg.base_scores(clean, model, wins, channel_spread(clean, wins))
    missing = unexplained.analyse(clean, model, wins, pred, np.full(4, 3.0))
    assert max(missing["equation_excess"].values()) < unexplained.MIN_EXCESS
    assert missing["signature"].startswith("no equation's residual stands out")


def test_cogging_is_not_put_on_the_parameter_file(cogged_doc):
    """The file is right: refitting its values does not explain a force it lacks."""
    assert not cogged_doc["file_values"]["significant"], cogged_doc["file_values"]
    assert "calibrate" not in cogged_doc["verdict"]
