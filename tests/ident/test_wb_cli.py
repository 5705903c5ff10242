"""`antiswing model …` and `antiswing identify friction` on recording files (docs/formats.md §3)."""

import json

import numpy as np
import pytest

from antiswing.cli import main
from antiswing.ident import synth
from antiswing.recording import write_recording
from antiswing.sim.effects import get, make_spec

CHANNELS = {"x", "gamma", "phi", "theta"}


@pytest.fixture(scope="module")
def tilted(tmp_path_factory, config):
    """A recording with a hidden rail tilt; the sidecar holds the plain parameter file."""
    path = tmp_path_factory.mktemp("wb") / "tilted.csv"
    hidden = [make_spec(get("rail_tilt"), "x", {"tilt_rad": 0.02})]
    write_recording(path, synth.generate(config, hidden, seconds=20.0, seed=8), config,
                    {"notes": "hidden rail tilt"})
    return path


def run_json(capsys, *argv):
    code = main(list(argv) + ["--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def test_compare_prints_the_contract_document(capsys, tilted):
    doc = run_json(capsys, "model", "compare", str(tilted))
    assert doc["model"] == [] and doc["horizon_s"] == 1.0
    assert set(doc["fit_percent"]) == CHANNELS and set(doc["rms"]) == CHANNELS
    assert doc["free_run"]["fit_percent"]["x"] < doc["fit_percent"]["x"]


def test_diagnose_names_the_tilt_and_fit_shows_the_ladder(capsys, tilted, tmp_path):
    doc = run_json(capsys, "model", "diagnose", str(tilted), "--plots", str(tmp_path))
    assert doc["missing"][0] == "rail_tilt:x"
    first = doc["candidates"][0]
    assert {"effect", "axis", "error_reduction", "fit_percent_after", "significant",
            "evidence"} <= set(first)
    reductions = [c["error_reduction"] for c in doc["candidates"]]
    assert reductions == sorted(reductions, reverse=True)
    assert {"resid", "against_states", "regimes", "worst_windows"} <= set(doc["residuals"])
    fit = run_json(capsys, "model", "fit", str(tilted), "--model", "rail_tilt:x",
                   "--plots", str(tmp_path))
    assert fit["params"]["rail_tilt:x.tilt_rad"]["value"] == pytest.approx(0.02, abs=0.001)
    assert [step["model"] for step in fit["ladder"]] == [[], ["rail_tilt:x"]]
    assert fit["params"]["rail_tilt:x.tilt_rad"]["stderr"] > 0
    assert [step["model"] for step in fit["ladder"]] == [[], ["rail_tilt:x"]]
    for name in ("diagnose_prediction", "diagnose_residuals", "diagnose_candidates",
                 "fit_ladder"):
        assert (tmp_path / f"{name}.png").stat().st_size > 1000


def test_identify_friction_prints_the_contract_document(capsys, tilted):
    doc = run_json(capsys, "identify", "friction", str(tilted), "--axis", "x")
    assert doc["axis"] == "x"
    assert set(doc["params"]) == {"coulomb_pos_v", "coulomb_neg_v", "viscous_pos_vs",
                                  "viscous_neg_vs"}
    # a tilt pulling toward +x reads as less friction going out than coming back
    assert doc["params"]["coulomb_pos_v"] < doc["params"]["coulomb_neg_v"]
    assert np.isfinite(doc["fit_percent"])


def test_effects_lists_the_vocabulary(capsys):
    doc = run_json(capsys, "model", "effects")
    names = {entry["effect"] for entry in doc["effects"]}
    assert {"rail_tilt", "stiction", "swing_drag", "input_delay", "cable_length"} <= names


@pytest.mark.parametrize("argv, code, message", [
    (["model", "fit", "{rec}"], 2, "needs --model"),
    (["model", "compare", "{rec}", "--horizon", "0"], 2, "--horizon must be a positive"),
    (["model", "compare", "{rec}", "--horizon", "15"], 2, "fewer than two windows"),
    (["model", "compare", "{rec}", "--model", "rail_tilt:z"], 2, "not 'z'"),
    (["model", "compare", "{rec}", "--model", "wobble"], 2, "unknown effect 'wobble'"),
    (["model", "compare", "{missing}"], 1, "no such file"),
    (["model", "diagnose"], 2, "needs a recording"),
    (["model", "excite", "--seconds", "20"], 2, "needs --out"),
    (["identify", "friction", "{rec}", "--zero-band", "-1"], 2, "--zero-band must be"),
])
def test_usage_and_runtime_errors_are_one_line(capsys, tilted, tmp_path, argv, code, message):
    argv = [a.format(rec=tilted, missing=tmp_path / "none.csv") for a in argv]
    assert main(argv) == code
    out, err = capsys.readouterr()
    assert out == "" and message in err and len(err.strip().splitlines()) == 1


def test_a_recording_without_a_column_is_refused(capsys, tmp_path, config):
    cols = synth.generate(config, seconds=6.0)
    path = tmp_path / "no_theta.csv"
    write_recording(path, cols, config)
    text = path.read_text().splitlines()
    header = text[0].split(",")
    drop = header.index("theta")
    path.write_text("\n".join(",".join(c for i, c in enumerate(line.split(",")) if i != drop)
                              for line in text) + "\n")
    assert main(["model", "compare", str(path)]) == 1
    assert "theta" in capsys.readouterr().err


def test_excite_writes_a_blind_identification_run(capsys, tmp_path):
    out = tmp_path / "runs" / "blind.csv"
    assert main(["model", "excite", "--hidden", "rail_tilt", "--seconds", "12",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    sidecar = json.loads(out.with_suffix(".json").read_text())
    assert "effects" not in sidecar and "tilt" not in json.dumps(sidecar)
    doc = run_json(capsys, "model", "diagnose", str(out))
    assert doc["missing"][:1] == ["rail_tilt:x"]


def test_an_effect_of_the_parameter_file_is_refitted_not_doubled(capsys, tmp_path, config):
    """The sidecar says tilt 0.01 rad, the crane has 0.02: listing rail_tilt refits it."""
    from antiswing.config import config_from_dict

    hidden = [make_spec(get("rail_tilt"), "x", {"tilt_rad": 0.02})]
    data = config.to_dict()
    data["effects"] = {"rail_tilt:x": {"tilt_rad": 0.01}}
    path = tmp_path / "believed.csv"
    write_recording(path, synth.generate(config, hidden, seconds=12.0, seed=2),
                    config_from_dict(data))
    compare = run_json(capsys, "model", "compare", str(path))
    assert compare["model"] == ["rail_tilt:x"]          # the file's belief is the model
    fit = run_json(capsys, "model", "fit", str(path), "--model", "rail_tilt:x")
    assert fit["model"] == ["rail_tilt:x"]
    assert fit["params"]["rail_tilt:x.tilt_rad"]["value"] == pytest.approx(0.02, abs=0.001)
    assert [step["model"] for step in fit["ladder"]] == [[], ["rail_tilt:x"]]


def _still_recording(path, config, moving_channel=None):
    t = np.arange(0.0, 10.0, 0.01)
    cols = {name: np.zeros_like(t) for name in ("x", "gamma", "phi", "theta", "u_x", "u_gamma")}
    cols["t"], cols["x"] = t, np.full_like(t, 0.5)
    if moving_channel:
        cols[moving_channel] = 0.2 * np.sin(t)
    write_recording(path, cols, config)
    return path


@pytest.mark.parametrize("action", ["compare", "diagnose"])
def test_a_recording_where_nothing_moves_is_refused_in_one_line(capsys, tmp_path, config,
                                                                action):
    path = _still_recording(tmp_path / "still.csv", config)
    assert main(["model", action, str(path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing moves" in err[0]


def test_a_channel_that_never_changed_has_no_fit_percent(capsys, tmp_path, config):
    """Fit percent is undefined for a constant channel: null, not a perfect 100 %."""
    path = _still_recording(tmp_path / "slew.csv", config, moving_channel="gamma")
    doc = run_json(capsys, "model", "compare", str(path))
    assert doc["fit_percent"]["x"] is None and doc["fit_percent"]["phi"] is None
    assert doc["fit_percent"]["gamma"] is not None
