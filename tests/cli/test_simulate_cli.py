"""`antiswing simulate --inputs`: open-loop replay to a recording, and its refusals."""

import json
import subprocess
import sys

import numpy as np
import pytest

from antiswing.cli import main
from antiswing.config import default_config, save_config
from antiswing.recording import read_recording


@pytest.fixture
def config_file(tmp_path):
    path = tmp_path / "crane.json"
    save_config(default_config(), path)
    return path


def write_inputs(path, rows, header="t,u_x,u_gamma,x,gamma"):
    path.write_text(header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return path


def test_replay_writes_a_recording_that_starts_where_the_inputs_say(tmp_path, config_file):
    t = np.arange(0, 3.0, 0.01)
    u_x = np.where(t < 1.0, 3.0, 0.0)
    rows = [(f"{ti:.2f}", ux, 0.0, 0.3, 0.1) for ti, ux in zip(t, u_x)]
    inputs = write_inputs(tmp_path / "u.csv", rows)
    out = tmp_path / "rec.csv"
    assert main(["simulate", "--config", str(config_file), "--inputs", str(inputs),
                 "--out", str(out), "--sensors", "ideal"]) == 0
    rec = read_recording(out)
    assert len(rec) == len(t)
    assert rec["x"][0] == pytest.approx(0.3) and rec["gamma"][0] == pytest.approx(0.1)
    assert rec["x"][-1] > 0.5  # the trolley moved out
    assert rec["phi"][5] > 0   # and the load trailed it: φ > 0 first (docs/formats.md §2)
    np.testing.assert_allclose(rec["u_x"], u_x)
    assert (rec.config.crane, rec.config.friction_x) == (default_config().crane, default_config().friction_x)
    assert json.loads(out.with_suffix(".json").read_text())["recording"]["driver"] == "sim"


def test_replay_with_hoisting_follows_the_length_column(tmp_path, config_file):
    t = np.arange(0, 2.0, 0.01)
    L = 0.9 - 0.2 * t / 2.0
    rows = [(f"{ti:.2f}", 0.0, 0.0, Li) for ti, Li in zip(t, L)]
    inputs = write_inputs(tmp_path / "u.csv", rows, header="t,u_x,u_gamma,L")
    out = tmp_path / "rec.csv"
    assert main(["simulate", "--config", str(config_file), "--inputs", str(inputs),
                 "--out", str(out)]) == 0
    np.testing.assert_allclose(read_recording(out)["L"], L, atol=1e-6)


def test_effects_and_realistic_sensors_show_in_the_recording(tmp_path, config_file):
    rows = [(f"{k * 0.01:.2f}", 2.0, 0.0, 0.3, 0.0) for k in range(100)]
    inputs = write_inputs(tmp_path / "u.csv", rows)
    out = tmp_path / "rec.csv"
    assert main(["simulate", "--config", str(config_file), "--inputs", str(inputs),
                 "--out", str(out), "--effects", "sensor_offset:phi"]) == 0
    rec = read_recording(out)
    assert rec["phi"][0] == pytest.approx(0.006, abs=3e-4)  # offset, within one swing count
    assert rec.meta["effects"] == ["sensor_offset:phi"]
    # the sidecar is the parameter file in force: replaying it reproduces the plant
    assert rec.config.effects == {"sensor_offset:phi": {"offset": 0.006}}


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "antiswing.cli", *args], capture_output=True,
                          text=True, timeout=120)


def test_bad_inputs_exit_1_with_one_line_naming_the_problem(tmp_path, config_file):
    inputs = write_inputs(tmp_path / "u.csv", [(0.0, 1.0, 0.0, 0, 0), (0.01, "oops", 0, 0, 0)])
    result = run_cli("simulate", "--config", str(config_file), "--inputs", str(inputs),
                     "--out", str(tmp_path / "r.csv"))
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "line 3" in lines[0] and "u_x" in lines[0]
    assert not (tmp_path / "r.csv").exists()


def test_unknown_effect_and_missing_config_are_refused(tmp_path, config_file):
    inputs = write_inputs(tmp_path / "u.csv", [(0.0, 1.0, 0.0, 0, 0), (0.01, 1.0, 0, 0, 0)])
    args = ["simulate", "--inputs", str(inputs), "--out", str(tmp_path / "r.csv")]
    assert main(args + ["--config", str(config_file), "--effects", "gremlins"]) == 2
    assert main(args) == 2  # no --config and no sidecar beside the inputs


def test_usage_errors_exit_2():
    assert run_cli("simulate", "--inputs").returncode == 2
    assert run_cli("simulate", "--help").returncode == 0
