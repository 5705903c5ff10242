"""The data folder as the daemon sees it: safe names, regular files only, sidecars refused
like the reader refuses them."""

import os

import pytest

from antiswing.daemon.recorder import Recorder, check_name
from antiswing.errors import InputError, RecordingError
from antiswing.recording import write_recording


@pytest.mark.parametrize("name", ["run\n", "run\r\n", "run\nevil", "\nrun", "../run", ".run",
                                  "run.csv", "run.json", "", "a" * 122, "run one", "run\x00"])
def test_check_name_refuses_anything_but_a_plain_name(name):
    with pytest.raises(InputError, match="recording name"):
        check_name(name)


@pytest.mark.parametrize("name", ["run", "20261215-120000-identify-2", "a.b_c-d", "a" * 121])
def test_check_name_accepts_plain_names(name):
    assert check_name(name) == name


def _recording(folder, name):
    columns = {c: [0.0, 0.0] for c in ("x", "gamma", "phi", "theta", "u_x", "u_gamma")}
    return write_recording(folder / f"{name}.csv", {"t": [0.0, 0.01], **columns}, None)


def test_only_regular_files_are_listed_and_opened(tmp_path):
    _recording(tmp_path, "good")
    (tmp_path / "folder.csv").mkdir()
    os.mkfifo(tmp_path / "pipe.csv")
    os.symlink(tmp_path / "good.csv", tmp_path / "link.csv")
    (tmp_path / ".hidden.csv").write_text("t\n")
    recorder = Recorder(tmp_path)
    assert [entry["name"] for entry in recorder.list()] == ["good"]
    assert recorder.path_of("good") == tmp_path / "good.csv"
    for name, kind in (("folder", "a directory"), ("pipe", "a named pipe"),
                       ("link", "a symbolic link")):
        with pytest.raises(RecordingError, match=f"recording '{name}' is not a regular file "
                                                 f"\\(it is {kind}"):
            recorder.path_of(name)
    with pytest.raises(FileNotFoundError, match="no recording named 'none'"):
        recorder.path_of("none")
    assert Recorder(tmp_path / "not-yet").list() == []


def test_the_sidecar_is_read_or_refused_like_the_reader_does(tmp_path):
    recorder = Recorder(tmp_path)
    assert "recording" in recorder.sidecar(_recording(tmp_path, "good").stem)
    _recording(tmp_path, "deep").with_suffix(".json").write_text("{" * 10_000)
    with pytest.raises(RecordingError, match="deep.json: not valid JSON: nested more than 32"):
        recorder.sidecar("deep")
    _recording(tmp_path, "none").with_suffix(".json").unlink()
    with pytest.raises(FileNotFoundError, match="recording 'none' has no sidecar"):
        recorder.sidecar("none")
