"""Bad files and bad numbers on the command line: one line on stderr, exit 1 or 2, never a
traceback; and no numpy/scipy warning in the output of the workbench commands."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from antiswing.cli import main
from antiswing.recording import read_recording, write_recording


def cli(*args, warnings_are_errors=False):
    flags = ["-W", "error"] if warnings_are_errors else []
    return subprocess.run([sys.executable, *flags, "-m", "antiswing.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def excited(tmp_path_factory):
    """A small identification run made by `antiswing model excite`, and a planar copy of it
    (no slew, as on a gantry crane): the copy drives the evidence sentences to their empty
    cases (no motion toward −γ), where numpy warned "Mean of empty slice"."""
    folder = tmp_path_factory.mktemp("excite")
    result = cli("model", "excite", "--seconds", "8", "--seed", "4", "--out",
                 folder / "run.csv", warnings_are_errors=True)
    assert result.returncode == 0, result.stderr
    recording = read_recording(folder / "run.csv")
    columns = dict(recording.data)
    for name in ("gamma", "u_gamma", "theta", "gamma_ref"):
        columns[name] = np.zeros_like(columns[name])
    write_recording(folder / "planar.csv", columns, recording.config)
    return folder


COMMANDS = [("model", "compare"), ("model", "diagnose"),
            # a short horizon's windows left the unexplained-error analysis no sample
            ("model", "diagnose", "--horizon", "0.25"),
            ("model", "fit", "--model", "asymmetric_friction:x,rail_tilt:x"),
            ("identify", "friction", "--axis", "x")]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["run", "planar"])
@pytest.mark.parametrize("command", COMMANDS, ids=" ".join)
def test_workbench_commands_run_clean_under_python_W_error(excited, name, command):
    result = cli(*command[:2], excited / f"{name}.csv", *command[2:], "--json",
                 warnings_are_errors=True)
    assert result.returncode == 0, result.stderr
    assert "Warning" not in result.stderr and "Traceback" not in result.stderr
    # what stderr holds is the workbench's own progress, one "antiswing model: ..." per line
    assert all(line.startswith("antiswing ") for line in result.stderr.splitlines())
    json.loads(result.stdout)


# --- bad files, one line each -------------------------------------------------------------------

def _copy(folder, name, source, sidecar=None):
    path = folder / f"{name}.csv"
    path.write_bytes(source.read_bytes())
    side = source.with_suffix(".json").read_bytes() if sidecar is None else sidecar
    path.with_suffix(".json").write_bytes(side)
    return path


def _set_cell(path, line, column, value):
    lines = path.read_text().split("\n")
    cells = lines[line - 1].split(",")
    cells[lines[0].split(",").index(column)] = value
    lines[line - 1] = ",".join(cells)
    path.write_text("\n".join(lines))


@pytest.fixture(scope="module")
def bad(excited, tmp_path_factory):
    folder = tmp_path_factory.mktemp("bad")
    run = excited / "run.csv"
    _copy(folder, "deep", run, b"[" * 100_000 + b"]" * 100_000)
    _copy(folder, "badjson", run, b'{"crane": ')
    _copy(folder, "alist", run, b"[1, 2]")
    _copy(folder, "binary", run, b"\x89PNG\r\n\x1a\n\xff")
    for column in ("x", "u_x"):
        _set_cell(_copy(folder, f"huge_{column}", run), 101, column, "1e308")
    sidecar = json.loads(run.with_suffix(".json").read_text())
    sidecar["effects"] = {"wobble:x": {"amplitude": 1.0}}
    _copy(folder, "effects", run, json.dumps(sidecar).encode())
    (folder / "folder.csv").mkdir()
    os.mkfifo(folder / "pipe.csv")
    (folder / "deep_config.json").write_text('{"crane": ' + "{" * 50_000)
    return folder


BAD = [  # file, words of the one line
    ("deep", "deep.json: not valid JSON: nested more than 32 levels deep at line 1 column 33"),
    ("badjson", "badjson.json: not valid JSON: Expecting value at line 1 column 11"),
    ("alist", "alist.json: the sidecar must be a JSON object"),
    ("binary", "binary.json line 1: not UTF-8 text"),
    ("huge_x", "huge_x.csv line 101, column 'x': 1e+308 m is beyond the plausible magnitude"),
    ("huge_u_x", "huge_u_x.csv line 101, column 'u_x': 1e+308 V is beyond the plausible"),
    ("effects", "effects.csv: the parameter file's effects section: unknown effect 'wobble'"),
    ("folder", "folder.csv: not a regular file (it is a directory)"),
    ("pipe", "pipe.csv: not a regular file (it is a named pipe (FIFO))"),
]
WORKBENCH = [["model", "compare"], ["model", "diagnose"], ["model", "fit", "--model", "stiction"],
             ["identify", "friction"]]


@pytest.mark.parametrize("name, words", BAD, ids=[b[0] for b in BAD])
@pytest.mark.parametrize("command", WORKBENCH, ids=lambda c: " ".join(c[:2]))
def test_a_bad_recording_is_one_line_and_exit_1(capsys, bad, name, words, command):
    argv = [*command[:2], str(bad / f"{name}.csv"), *command[2:]]
    assert main(argv) == 1
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and words in err, err


@pytest.mark.parametrize("argv", [
    ["model", "compare", "{run}", "--config", "{bad}/deep_config.json"],
    ["identify", "friction", "{run}", "--config", "{bad}/deep_config.json"],
    ["simulate", "--maneuver", "translate", "--config", "{bad}/deep_config.json", "--out",
     "{bad}/out.csv"],
    ["simulate", "--inputs", "{bad}/deep.csv", "--out", "{bad}/out.csv"],
    ["model", "excite", "--config", "{bad}/deep_config.json", "--out", "{bad}/out.csv"],
])
def test_a_deep_config_or_sidecar_is_one_line_for_every_command(capsys, bad, excited, argv):
    argv = [a.format(run=excited / "run.csv", bad=bad) for a in argv]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "nested more than 32 levels deep" in err, err


@pytest.mark.parametrize("argv, words", [
    (["model", "excite", "--seconds", "1e9", "--out", "{out}"],
     "--seconds must be within 5-600 s, got 1e+09"),
    (["model", "excite", "--seconds", "nan", "--out", "{out}"],
     "--seconds must be within 5-600 s, got nan"),
    (["model", "excite", "--seed", "-5", "--out", "{out}"],
     "--seed must be a non-negative integer, got -5"),
    (["simulate", "--maneuver", "translate", "--config", "{run_json}", "--seed", "-5", "--out",
      "{out}"], "--seed must be a non-negative integer, got -5"),
    (["model", "compare", "{run}", "--horizon", "1e-9"],
     "--horizon = 1e-09 s is shorter than the 11 samples (0.11 s) the workbench smooths over"),
    # a traceback from scipy's filter before the check
    (["model", "diagnose", "{run}", "--horizon", "0.1"],
     "--horizon = 0.1 s is shorter than the 11 samples (0.11 s) the workbench smooths over"),
])
def test_numbers_out_of_range_are_usage_errors_in_one_line(capsys, excited, tmp_path, argv,
                                                           words):
    """--seconds 1e9 asked for 745 GiB (MemoryError), --seed -5 was a numpy ValueError."""
    out_path = tmp_path / "out.csv"
    argv = [a.format(run=excited / "run.csv", run_json=excited / "run.json", out=out_path)
            for a in argv]
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and words in err, err
    assert not out_path.exists()


def test_excite_help_states_the_bound_on_seconds(capsys):
    with pytest.raises(SystemExit):
        main(["model", "--help"])
    assert "5-600 s" in " ".join(capsys.readouterr().out.split())


# --- recordings named after the options -----------------------------------------------------------

def test_recordings_may_follow_the_options(capsys, excited):
    """`model compare --json REC.csv REC2.csv` reads as `model compare REC.csv REC2.csv --json`
    (argparse alone left the recordings after an option unrecognised)."""
    run, planar = excited / "run.csv", excited / "planar.csv"
    assert main(["model", "compare", str(run), str(planar), "--json"]) == 0
    before = json.loads(capsys.readouterr().out)
    assert main(["model", "compare", "--json", str(run), "--horizon", "1", str(planar)]) == 0
    after = json.loads(capsys.readouterr().out)
    assert after["fit_percent"] == before["fit_percent"]
    assert len(after["recordings"]) == 2


def test_an_unknown_option_after_the_recording_is_still_refused(capsys, excited):
    with pytest.raises(SystemExit) as stop:
        main(["model", "compare", "--json", str(excited / "run.csv"), "--bogus"])
    assert stop.value.code == 2
    assert "unrecognized arguments: " in capsys.readouterr().err
