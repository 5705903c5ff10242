"""`antiswing daemon` as a process: start-up banner, SIGKILL mid-run, SIGTERM shutdown."""

import os
import signal
import subprocess
import sys
import time
import warnings

import httpx
import pytest

from antiswing.daemon.server import free_port
from antiswing.recording import read_recording

pytestmark = pytest.mark.integration


class Daemon:
    def __init__(self, tmp_path):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.data = tmp_path / "data"
        self.token_file = tmp_path / "state" / "token"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "antiswing.cli", "daemon", "--port", str(self.port),
             "--data-dir", str(self.data), "--token-file", str(self.token_file)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while True:
            try:
                httpx.get(self.url + "/api/status", timeout=1)
                break
            except httpx.TransportError:
                assert self.proc.poll() is None, self.proc.stderr.read()
                assert time.monotonic() < deadline, "daemon did not start"
                time.sleep(0.2)
        self.token = self.token_file.read_text().strip()
        self.auth = {"Authorization": f"Bearer {self.token}"}

    def post(self, path, body=None):
        response = httpx.post(self.url + path, json=body, headers=self.auth, timeout=5)
        assert response.status_code == 200, response.text
        return response.json()

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(10)


@pytest.fixture
def daemon(tmp_path):
    d = Daemon(tmp_path)
    yield d
    d.kill()


def start_long_run(daemon):
    daemon.post("/api/driver/enable")
    return daemon.post("/api/maneuver", {"kind": "translate", "x_m": 0.5, "settle_s": 60})


def test_startup_prints_url_and_a_private_token(daemon):
    assert oct(daemon.token_file.stat().st_mode & 0o777) == "0o600"
    daemon.proc.send_signal(signal.SIGINT)
    out, _ = daemon.proc.communicate(timeout=15)
    assert daemon.url in out and daemon.token in out
    assert daemon.proc.returncode == 0


def test_sigkill_mid_run_leaves_a_recording_readable_to_the_last_second(daemon):
    name = start_long_run(daemon)["recording"]
    time.sleep(2.5)
    before = httpx.get(daemon.url + "/api/status").json()["sample"]["t"]
    daemon.proc.send_signal(signal.SIGKILL)
    daemon.proc.wait(10)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")       # a torn last line is dropped with a warning
        rec = read_recording(daemon.data / f"{name}.csv")
    assert rec.t[-1] >= before - 1.0
    assert len(rec.t) > 150 and rec.config is not None


def test_sigterm_stops_safely_and_closes_the_recording(daemon):
    name = start_long_run(daemon)["recording"]
    time.sleep(1.0)
    daemon.proc.send_signal(signal.SIGTERM)
    assert daemon.proc.wait(20) == 0
    rec = read_recording(daemon.data / f"{name}.csv")
    assert rec.meta["error"] == "daemon shut down" and rec.meta["rows"] == len(rec.t)


@pytest.mark.parametrize("argv, status, words", [
    (["daemon", "--driver", "serial"], 2, "needs --device"),
    (["daemon", "--device", "/dev/ttyUSB0"], 2, "--device is for --driver serial"),
    (["daemon", "--port", "70000"], 2, "--port"),
    (["daemon", "--sensors", "ideal", "--noise-counts", "2"], 2, "realistic"),
    (["daemon", "--effects", "nope"], 2, "unknown effect 'nope'"),
    (["daemon", "--config", "/nonexistent/crane.json"], 1, "/nonexistent/crane.json"),
])
def test_bad_command_lines_fail_before_anything_starts(tmp_path, capsys, argv, status, words):
    from antiswing.cli import main

    argv = argv + ["--token-file", str(tmp_path / "token"), "--data-dir", str(tmp_path / "d")]
    assert main(argv) == status
    assert words in capsys.readouterr().err


def test_a_missing_serial_board_is_one_line_and_exit_1(tmp_path):
    """The control loop cannot start without its board: the daemon stops serving and says why
    in one line (no uvicorn traceback, no exit 3)."""
    from antiswing.daemon.server import free_port

    result = subprocess.run(
        [sys.executable, "-m", "antiswing.cli", "daemon", "--driver", "serial",
         "--device", str(tmp_path / "no-such-tty"), "--port", str(free_port()),
         "--token-file", str(tmp_path / "token"), "--data-dir", str(tmp_path / "d")],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if "error" in line.lower()]
    assert len(errors) == 1 and "no-such-tty" in errors[0]
