"""Recordings: exact round trips, every bad input refused by line and column, crash safety."""

import json
import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from antiswing.config import default_config, paper_config
from antiswing.errors import MissingColumnError, RecordingError
from antiswing.recording import (REQUIRED_COLUMNS, RecordingWriter, read_inputs,
                                     read_recording, sidecar_path, write_recording)
from antiswing.sim import layout as ix
from antiswing.sim.sensors import Sensors

HEADER = "t,x,gamma,phi,theta,u_x,u_gamma"


def sample_columns(n=200, seed=0):
    rng = np.random.default_rng(seed)
    states = np.zeros((n, ix.N_STATE))
    states[:, :4] = rng.uniform(-1, 1, (n, 4))
    measured = Sensors("realistic").measure_many(states)   # quantised: must survive exactly
    columns = {"t": 0.01 * np.arange(n), "x": measured[:, 0], "gamma": measured[:, 1],
               "phi": measured[:, 2], "theta": measured[:, 3],
               "u_x": rng.normal(size=n), "u_gamma": rng.normal(size=n),
               "L": np.full(n, 0.9), "x_ref": rng.normal(size=n)}
    columns["x_ref"][::7] = math.nan                          # extras may have no value
    return columns


def write_csv(tmp_path, text, name="rec.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def rows(*lines):
    return HEADER + "\n" + "\n".join(lines) + "\n"


# --- round trips ------------------------------------------------------------------------------

def test_write_then_read_is_exact(tmp_path):
    columns = sample_columns()
    path = write_recording(tmp_path / "r.csv", columns, paper_config(), {"driver": "sim"})
    rec = read_recording(path)
    assert rec.columns == tuple(columns)
    for name, values in columns.items():
        np.testing.assert_array_equal(rec[name], values)     # bit for bit, NaN where NaN
    assert rec.config.to_dict()["friction"] == paper_config().to_dict()["friction"]
    assert rec.config.crane == paper_config().crane
    assert rec.meta["driver"] == "sim" and rec.meta["rows"] == len(rec) == 200
    assert "start_time" in rec.meta and "end_time" in rec.meta
    np.testing.assert_array_equal(rec.t, columns["t"])


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.0e3, 1.0e3),
                          st.floats(allow_nan=True, allow_infinity=True)),
                min_size=2, max_size=20))
def test_any_double_round_trips(tmp_path_factory, values):
    """Any double of a plausible x, and any double at all in a column of the user's own."""
    path = tmp_path_factory.mktemp("h") / "r.csv"
    n = len(values)
    columns = {name: np.zeros(n) for name in REQUIRED_COLUMNS}
    columns["t"] = np.arange(n, dtype=float)
    columns["x"] = np.array([v[0] for v in values])
    columns["extra"] = np.array([v[1] for v in values])
    write_recording(path, columns, None)
    rec = read_recording(path)
    np.testing.assert_array_equal(rec["x"], columns["x"])
    np.testing.assert_array_equal(rec["extra"], columns["extra"])


def test_writer_rows_round_trip_and_sidecar_tracks_the_session(tmp_path):
    path = tmp_path / "live.csv"
    with RecordingWriter(path, default_config(), extra_columns=("x_ref",),
                         meta={"controller": "pd", "notes": "bench test"}) as writer:
        opened = json.loads(sidecar_path(path).read_text())
        assert "start_time" in opened["recording"] and "end_time" not in opened["recording"]
        assert opened["crane"]["cable_length_m"] == 0.9
        for k in range(5):
            writer.write({"t": 0.01 * k, "x": 0.1 * k, "gamma": 0.0, "phi": 1e-3, "theta": 0,
                          "u_x": 1.5, "u_gamma": -0.25, **({"x_ref": 0.5} if k % 2 else {})})
    rec = read_recording(path)
    assert rec.meta["rows"] == 5 and rec.meta["controller"] == "pd"
    assert rec.meta["columns"] == list(REQUIRED_COLUMNS) + ["x_ref"]
    np.testing.assert_array_equal(rec["x"], 0.1 * np.arange(5))
    assert np.isnan(rec["x_ref"][0]) and rec["x_ref"][1] == 0.5
    assert rec.config.crane == default_config().crane


def test_an_exception_inside_the_writer_is_noted_in_the_sidecar(tmp_path):
    path = tmp_path / "r.csv"
    with pytest.raises(ZeroDivisionError):
        with RecordingWriter(path, None) as writer:
            writer.write(dict.fromkeys(REQUIRED_COLUMNS, 0.0))
            1 / 0
    meta = json.loads(sidecar_path(path).read_text())["recording"]
    assert meta["rows"] == 1 and "ZeroDivisionError" in meta["error"]


# --- the writer refuses bad rows and loses nothing ----------------------------------------------

GOOD_ROW = {"t": 0.0, "x": 0.1, "gamma": 0.2, "phi": 0.0, "theta": 0.0, "u_x": 0.0, "u_gamma": 0.0}


@pytest.mark.parametrize("change, named", [
    ({"x": None}, "'x'"),
    ({"phi": "abc"}, "'phi'"),
    ({"gamma": math.nan}, "'gamma'"),
    ({"u_x": math.inf}, "'u_x'"),
    ({"speed": 1.0}, "'speed'"),
    ({"t": 0.0}, "'t' must increase"),
    ({"t": -1.0}, "'t' must increase"),
])
def test_writer_refuses_a_bad_row_and_keeps_the_rest(tmp_path, change, named):
    path = tmp_path / "r.csv"
    with RecordingWriter(path, None) as writer:
        writer.write(GOOD_ROW)
        bad = {**GOOD_ROW, "t": 0.01, **change}
        if change.get("x", 0) is None:
            del bad["x"]
        with pytest.raises(RecordingError, match=named):
            writer.write(bad)
        writer.write({**GOOD_ROW, "t": 0.02})
    rec = read_recording(path)
    np.testing.assert_array_equal(rec.t, [0.0, 0.02])


def test_the_disk_sync_runs_off_the_writing_thread_even_when_rows_pause(tmp_path, monkeypatch):
    calls = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: calls.append(threading.current_thread())
                        or real_fsync(fd))
    writer = RecordingWriter(tmp_path / "r.csv", None, sync_interval_s=0.02)
    opened = len(calls)                                  # the header is synced at open
    writer.write(GOOD_ROW)
    deadline = time.monotonic() + 10.0
    while len(calls) == opened and time.monotonic() < deadline:
        time.sleep(0.01)                                 # no further rows: a pause
    assert len(calls) > opened
    assert all(thread is not threading.main_thread() for thread in calls[opened:])
    writer.close()


def test_writer_refuses_writes_after_close(tmp_path):
    writer = RecordingWriter(tmp_path / "r.csv", None)
    writer.close()
    writer.close()                                       # idempotent
    with pytest.raises(RecordingError, match="closed"):
        writer.write(GOOD_ROW)


@pytest.mark.parametrize("extras, named", [
    (("x",), "duplicate column 'x'"),
    (("ref", "ref"), "duplicate column 'ref'"),
    (("a,b",), "'a,b'"),
    (("",), "invalid column name ''"),
    ((" L",), "' L'"),
])
def test_writer_refuses_bad_column_names(tmp_path, extras, named):
    with pytest.raises(RecordingError, match=named):
        RecordingWriter(tmp_path / "r.csv", None, extra_columns=extras)
    assert not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize("interval", [0.0, -0.1, 1.5, math.nan])
def test_writer_refuses_a_sync_interval_beyond_a_second(tmp_path, interval):
    with pytest.raises(RecordingError, match="sync_interval_s"):
        RecordingWriter(tmp_path / "r.csv", None, sync_interval_s=interval)


def test_writer_refuses_a_csv_named_like_its_sidecar(tmp_path):
    with pytest.raises(RecordingError, match=r"\.json"):
        RecordingWriter(tmp_path / "r.json", None)


def test_writer_refuses_metadata_json_cannot_hold(tmp_path):
    with pytest.raises(RecordingError, match="JSON"):
        RecordingWriter(tmp_path / "r.csv", None, meta={"when": object()})


def test_writer_names_an_unwritable_place(tmp_path):
    with pytest.raises(RecordingError, match="no_such_dir"):
        RecordingWriter(tmp_path / "no_such_dir" / "r.csv", None)
    (tmp_path / "taken.csv").mkdir()                     # a directory where the CSV should go
    with pytest.raises(RecordingError, match="cannot write recording .*taken.csv"):
        RecordingWriter(tmp_path / "taken.csv", None)
    assert not (tmp_path / "taken.json").exists()         # no sidecar left without its CSV


@pytest.mark.parametrize("edit, named", [
    (lambda c: c.pop("theta"), "theta"),
    (lambda c: c.update(x=c["x"][:-1]), "'x' has shape"),
    (lambda c: c.update(phi=np.ones((200, 2))), "'phi' has shape"),
    (lambda c: c["u_x"].__setitem__(17, math.nan), "row 17, column 'u_x'"),
    (lambda c: c["t"].__setitem__(30, c["t"][29]), "row 30: t"),
    (lambda c: [c.__setitem__(k, v[:1]) for k, v in list(c.items())], "at least 2 rows"),
])
def test_write_recording_refuses_bad_columns(tmp_path, edit, named):
    columns = sample_columns()
    edit(columns)
    with pytest.raises(RecordingError, match=named):
        write_recording(tmp_path / "r.csv", columns, None)
    assert not (tmp_path / "r.csv").exists()


# --- the reader: every defect named by line and column ------------------------------------------

@pytest.mark.parametrize("text, message", [
    ("", "empty file"),
    ("\n\n", "empty file"),
    ("t,x,gamma,u_x\n0,0,0,0\n", "missing required columns: phi, theta, u_gamma"),
    ("0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n", "header row is missing"),
    (HEADER + ",x\n", "duplicate column 'x'"),
    (HEADER + ",,L\n", "column 8 of the header has no name"),
    (rows("0,0,0,0,0,0,0", "0.01,0,zero,0,0,0,0", "0.02,0,0,0,0,0,0"),
     "line 3, column 'gamma': not a number: 'zero'"),
    (rows("0,0,0,0,0,0,0", "0.01,0,0,0,,0,0"), "line 3, column 'theta': not a number: ''"),
    (rows("0,0,0,0,0,0,0", "0.01,1_000,0,0,0,0,0"), "line 3, column 'x': not a number"),
    (rows("0,0,0,0,0,0,0", "0.01,0,0,0,0,0,0 # note"), "line 3, column 'u_gamma': not a"),
    (rows("0,0,0,0,0,0,0", "0.01,0,0,nan,0,0,0"), "line 3, column 'phi': must be finite"),
    (rows("0,0,0,0,0,0,0", "0.01,0,0,0,0,-inf,0"), "line 3, column 'u_x': must be finite"),
    (rows("0,0,0,0,0,0,0", "0.01,0,0,0,0,0", "0.02,0,0,0,0,0,0"),
     "line 3: 6 fields, the header has 7"),
    (rows("0,0,0,0,0,0,0", "0.01,0,0,0,0,0,0,9", "0.02,0,0,0,0,0,0"), "line 3: 8 fields"),
    (rows("0,0,0,0,0,0,0", "0.02,0,0,0,0,0,0", "0.01,0,0,0,0,0,0"), "line 4: t = 0.01 does not"),
    (rows("0,0,0,0,0,0,0", "0,0,0,0,0,0,0"), "line 3: t = 0.0 does not increase"),
    (rows("0,0,0,0,0,0,0"), "at least 2 rows, it has 1"),
    (HEADER + "\n", "at least 2 rows, it has 0"),
    (HEADER, "at least 2 rows, it has 0"),
])
def test_reader_refuses_with_the_place_named(tmp_path, text, message):
    path = write_csv(tmp_path, text)
    with pytest.raises(RecordingError, match=message) as info:
        read_recording(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("column, cell, words", [
    ("x", "1e308", "line 3, column 'x': 1e+308 m is beyond the plausible magnitude 1000 m"),
    ("u_x", "-1e308", "line 3, column 'u_x': -1e+308 V is beyond the plausible magnitude"),
    ("t", "1e11", "line 3, column 't': 1e+11 s is beyond"),
    ("gamma", "2e4", "line 3, column 'gamma': 20000 rad is beyond"),
    ("phi", "12.5", "line 3, column 'phi': 12.5 rad is beyond the plausible magnitude 3.14159 "
                    "rad (a swing beyond half a turn is not a swing; degrees?)"),
    ("theta", "-3.2", "line 3, column 'theta': -3.2 rad is beyond"),
])
def test_a_value_beyond_any_crane_is_refused_by_line_and_column(tmp_path, column, cell, words):
    """One cell of 1e308 made the workbench's squares overflow (inf, then NaN, then a
    LinAlgError): a magnitude no crane can have is refused where it stands."""
    cells = ["0.01", "0", "0", "0", "0", "0", "0"]
    cells[REQUIRED_COLUMNS.index(column)] = cell
    path = write_csv(tmp_path, rows("0,0,0,0,0,0,0", ",".join(cells)))
    with pytest.raises(RecordingError, match=re.escape(words)):
        read_recording(path)


def test_known_extra_columns_are_bounded_too_and_unknown_ones_are_not(tmp_path):
    path = write_csv(tmp_path, "t,x,gamma,phi,theta,u_x,u_gamma,L,wall\n"
                               "0,0,0,0,0,0,0,0.9,1e300\n0.01,0,0,0,0,0,0,5e3,1e300\n")
    with pytest.raises(RecordingError, match="line 3, column 'L': 5000 m is beyond"):
        read_recording(path)
    path.write_text(path.read_text().replace("5e3", "0.9"))
    assert read_recording(path)["wall"][0] == 1e300   # a column of the user's: theirs to fill


def test_the_writer_refuses_an_implausible_row_and_keeps_the_rest(tmp_path):
    path = tmp_path / "w.csv"
    row = {"t": 0.0, "x": 0.1, "gamma": 0.0, "phi": 0.0, "theta": 0.0, "u_x": 0.0, "u_gamma": 0.0}
    with RecordingWriter(path, None) as writer:
        writer.write(row)
        with pytest.raises(RecordingError, match=re.escape("column 'x': 1e+300 m is beyond")):
            writer.write({**row, "t": 0.01, "x": 1e300})
        writer.write({**row, "t": 0.02})
    assert len(read_recording(path)) == 2


@pytest.mark.parametrize("kind", ["directory", "fifo"])
@pytest.mark.parametrize("which", ["csv", "sidecar"])
def test_a_directory_or_fifo_named_like_a_recording_is_refused_without_blocking(
        tmp_path, kind, which):
    path = good_csv(tmp_path) if which == "sidecar" else tmp_path / "rec.csv"
    target = sidecar_path(path) if which == "sidecar" else path
    os.mkdir(target) if kind == "directory" else os.mkfifo(target)   # a FIFO nobody writes
    words = "a directory" if kind == "directory" else "a named pipe"
    with pytest.raises(RecordingError, match=f"rec.{'json' if which == 'sidecar' else 'csv'}: "
                                             f"not a regular file \\(it is {words}"):
        read_recording(path)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(RecordingError, match="nope.csv: no such file"):
        read_recording(tmp_path / "nope.csv")


def test_non_utf8_is_named_by_line(tmp_path):
    path = tmp_path / "r.csv"
    path.write_bytes(rows("0,0,0,0,0,0,0", "0.01,0,0,0,0,0,0").encode() + b"\xff\xfe,1\n")
    with pytest.raises(RecordingError, match="line 4: not UTF-8"):
        read_recording(path)


def test_blank_lines_crlf_and_bom_are_tolerated_and_line_numbers_stay_true(tmp_path):
    text = "\ufeff" + HEADER + ",L\r\n0,0,0,0,0,0,0,0.9\r\n\r\n0.01,0,0,0,0,0,0,0.9\r\n"
    rec = read_recording(write_csv(tmp_path, text))
    assert len(rec) == 2 and rec.columns[0] == "t"
    bad = HEADER + "\n0,0,0,0,0,0,0\n\n\n0.01,0,0,0,0,0,x\n"
    with pytest.raises(RecordingError, match="line 5, column 'u_gamma'"):
        read_recording(write_csv(tmp_path, bad))


def test_unknown_columns_are_kept_and_missing_ones_named(tmp_path):
    rec = read_recording(write_csv(tmp_path, "motor_temp," + HEADER + "\n"
                                   "41.5,0,0,0,0,0,0,0\n41.6,0.01,1,0,0,0,0,0\n"))
    np.testing.assert_array_equal(rec["motor_temp"], [41.5, 41.6])
    assert "motor_temp" in rec and "L" not in rec
    with pytest.raises(MissingColumnError, match="no column 'L'.*motor_temp") as info:
        rec["L"]
    assert isinstance(info.value, KeyError)


def test_jitter_and_gaps_in_t_are_fine(tmp_path):
    rec = read_recording(write_csv(tmp_path, rows("0,0,0,0,0,0,0", "0.0113,0,0,0,0,0,0",
                                                  "5.0,0,0,0,0,0,0")))
    np.testing.assert_array_equal(rec.t, [0.0, 0.0113, 5.0])


# --- a crash leaves a torn last line: dropped with a warning, only there -----------------------

def test_torn_last_line_is_dropped_with_a_warning(tmp_path):
    path = write_csv(tmp_path, rows("0,0,0,0,0,0,0", "0.01,0,0,0,0,0,0") + "0.02,0,0.1")
    with pytest.warns(RuntimeWarning, match="line 4: incomplete last line dropped") as record:
        rec = read_recording(path)
    assert len(rec) == 2
    assert record[0].filename == __file__                  # the warning points at the caller


def test_trailing_whitespace_without_newline_is_not_a_torn_line(tmp_path):
    path = write_csv(tmp_path, rows("0,0,0,0,0,0,0", "0.01,0,0,0,0,0,0") + "  ")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(read_recording(path)) == 2


def test_a_torn_line_in_the_middle_is_an_error(tmp_path):
    path = write_csv(tmp_path, rows("0,0,0,0,0,0,0", "0.01,0,0.1", "0.02,0,0,0,0,0,0"))
    with pytest.raises(RecordingError, match="line 3: 3 fields"):
        read_recording(path)


def test_an_unterminated_whole_last_line_is_kept_in_a_hand_written_file(tmp_path):
    path = write_csv(tmp_path, rows("0,0,0,0,0,0,0") + "0.01,0,0,0,0,0,0.5")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_recording(path)["u_gamma"][-1] == 0.5


def test_an_unfinished_recording_drops_its_unterminated_line_even_if_it_parses(tmp_path):
    # the writer never closed (no end_time): "0.5" may be the first digits of "0.5123"
    path = tmp_path / "r.csv"
    writer = RecordingWriter(path, None)
    writer.write(GOOD_ROW)
    writer.write({**GOOD_ROW, "t": 0.01})
    writer._file.write("0.02,0.1,0.2,0,0,0,0.5")
    writer._file.flush()
    with pytest.warns(RuntimeWarning, match="line 4"):
        rec = read_recording(path)
    assert len(rec) == 2
    writer.close()


KILLED_WRITER = textwrap.dedent("""
    import sys, time
    from antiswing.config import default_config
    from antiswing.recording import RecordingWriter
    writer = RecordingWriter(sys.argv[1], default_config(), extra_columns=("wall", "L"))
    k = 0
    while True:
        writer.write({"t": 0.01 * k, "x": 1e-3 * k, "gamma": 0.5, "phi": 0.001, "theta": -0.002,
                      "u_x": 1.25, "u_gamma": -0.5, "wall": time.time(), "L": 0.9})
        print(k, flush=True)          # acknowledged: write() has returned
        k += 1
        time.sleep(0.01)
""")


def test_a_writer_killed_mid_run_leaves_a_readable_file(tmp_path):
    path = tmp_path / "killed.csv"
    child = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(path)],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "0"    # the first row is written
        time.sleep(2.5)
        killed_at = time.time()
        os.kill(child.pid, signal.SIGKILL)
        acknowledged = [int(line) for line in child.stdout.read().split()]
    finally:
        child.kill()
        child.wait()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # a torn last line is allowed
        rec = read_recording(path)
    assert len(rec) > max(acknowledged, default=0)        # every acknowledged row is there
    assert rec["wall"][-1] > killed_at - 1.0               # at most the last second is lost
    assert len(rec) > 100
    assert rec.config.crane == default_config().crane
    assert "end_time" not in rec.meta                      # the sidecar shows it never closed


# --- the sidecar --------------------------------------------------------------------------------

def good_csv(tmp_path):
    return write_csv(tmp_path, rows("0,0,0,0,0,0,0", "0.01,0,0,0,0,0,0"))


@pytest.mark.parametrize("sidecar, message", [
    ("{not json", "not valid JSON: .* line 1 column 2"),
    ("[1, 2]", "must be a JSON object"),
    ('{"recording": 3}', "'recording' must be a JSON object"),
    ('{"crane": {"cable_length_m": 0.9}, "friction": {}}', "crane.load_mass_kg"),
    ('{"friction": {}}', "missing required section 'crane'"),
    (json.dumps({**default_config().to_dict(), "camera": 1}), "unknown key .*camera"),
])
def test_bad_sidecar_is_an_error_naming_the_field(tmp_path, sidecar, message):
    path = good_csv(tmp_path)
    sidecar_path(path).write_text(sidecar)
    with pytest.raises(RecordingError, match=message) as info:
        read_recording(path)
    assert "rec.json" in str(info.value)


@pytest.mark.parametrize("sidecar, message", [
    ("[" * 50_000 + "]" * 50_000, "nested more than 32 levels deep at line 1 column 33"),
    ('{"recording": {"notes": ' + "[" * 40 + "]" * 40 + "}}", "nested more than 32 levels"),
    ('{"recording": {"rows": ' + "7" * 5000 + "}}", None),
    ('{"recording": {}}\n\n  {', "not valid JSON: Extra data at line 3 column 3"),
])
def test_a_sidecar_no_parser_should_choke_on_is_refused_or_read(tmp_path, sidecar, message):
    """Deep nesting raised RecursionError; a 5000-digit integer a ValueError without a place."""
    path = good_csv(tmp_path)
    sidecar_path(path).write_text(sidecar)
    if message is None:
        assert read_recording(path).meta["rows"] == math.inf
        return
    with pytest.raises(RecordingError, match=message) as info:
        read_recording(path)
    assert "rec.json" in str(info.value)


def test_a_binary_sidecar_is_refused_by_line(tmp_path):
    path = good_csv(tmp_path)
    sidecar_path(path).write_bytes(b'{"recording":\n {"notes": "\x89PNG\xff"}}')
    with pytest.raises(RecordingError, match="rec.json line 2: not UTF-8 text"):
        read_recording(path)


def test_bad_sidecar_value_names_the_field(tmp_path):
    path = good_csv(tmp_path)
    doc = default_config().to_dict()
    doc["crane"]["cable_length_m"] = -1
    sidecar_path(path).write_text(json.dumps(doc))
    with pytest.raises(RecordingError, match="crane.cable_length_m"):
        read_recording(path)


def test_no_sidecar_or_metadata_only_means_no_config(tmp_path):
    path = good_csv(tmp_path)
    assert read_recording(path).config is None and read_recording(path).meta == {}
    sidecar_path(path).write_text('{"recording": {"notes": "hand-made"}}')
    rec = read_recording(path)
    assert rec.config is None and rec.meta == {"notes": "hand-made"}


# --- input files for `simulate --inputs` ---------------------------------------------------------

def test_inputs_need_only_time_and_voltages(tmp_path):
    path = write_csv(tmp_path, "t,u_x,u_gamma,x,gamma,L\n0,1,0,0.3,0.1,0.9\n0.5,0,-1,nan,nan,0.8\n")
    inputs = read_inputs(path)
    np.testing.assert_array_equal(inputs["u_gamma"], [0, -1])
    assert inputs["x"][0] == 0.3 and inputs["gamma"][0] == 0.1
    np.testing.assert_array_equal(inputs["L"], [0.9, 0.8])


@pytest.mark.parametrize("text, message", [
    ("t,u_x\n0,1\n1,2\n", "missing required columns: u_gamma"),
    ("t,u_x,u_gamma\n0,1,0\n0,1,0\n", "line 3: t = 0.0"),
    ("t,u_x,u_gamma\n0,1,0\n1,nan,0\n", "line 3, column 'u_x': must be finite"),
    ("t,u_x,u_gamma,x\n0,1,0,nan\n1,1,0,0.2\n", "line 2, column 'x': the start position"),
    ("t,u_x,u_gamma,L\n0,1,0,0.9\n\n1,1,0,0\n", "line 4, column 'L': the cable length"),
    ("t,u_x,u_gamma\n0,1,0\n", "at least 2 rows"),
])
def test_bad_inputs_are_refused_with_the_place_named(tmp_path, text, message):
    with pytest.raises(RecordingError, match=message):
        read_inputs(write_csv(tmp_path, text))


@settings(max_examples=150, deadline=None)
@given(st.text(alphabet="0123456789.,-+e nai\n\r#_x", max_size=300))
def test_any_text_is_read_or_refused_cleanly(tmp_path_factory, body):
    path = tmp_path_factory.mktemp("fuzz") / "r.csv"
    path.write_text(HEADER + "\n" + body, encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            rec = read_recording(path)
        except RecordingError:
            return
    assert len(rec) >= 2 and np.all(np.diff(rec.t) > 0)
    assert all(np.isfinite(rec[name]).all() for name in REQUIRED_COLUMNS)
