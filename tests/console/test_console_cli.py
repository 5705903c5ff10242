"""`antiswing console` and `antiswing up`: refusals by name before anything starts; `up` whole."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import httpx
import pytest
from console_harness import free_port, isolated_env, stop_process

from antiswing.cli import main
from antiswing.commands.console import read_token


def _fails(argv: list[str], capsys) -> tuple[int, str]:
    status = main(argv)
    return status, capsys.readouterr().err


@pytest.mark.parametrize("argv, status, named", [
    (["console", "--api", "localhost:8000"], 2, "--api"),
    (["console", "--port", "0"], 2, "--port"),
    (["console", "--port", "70000"], 2, "--port"),
    (["console", "--token", "abc", "--token-file", "t"], 2, "--token"),
    (["up", "--api-port", "0"], 2, "--api-port"),
    (["up", "--port", "-1"], 2, "--port"),
])
def test_bad_options_are_refused_by_name(argv, status, named, capsys):
    code, err = _fails(argv, capsys)
    assert code == status and named in err and err.count("\n") == 1


def test_a_missing_or_empty_token_file_is_an_error_naming_it(tmp_path, capsys):
    code, err = _fails(["console", "--token-file", str(tmp_path / "nope")], capsys)
    assert code == 1 and "nope" in err and "does not exist" in err
    empty = tmp_path / "empty"
    empty.write_text("\n")
    code, err = _fails(["console", "--token-file", str(empty)], capsys)
    assert code == 1 and "empty" in err


def test_without_a_token_file_the_console_runs_read_only(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path))
    assert read_token(None) is None
    (tmp_path / "antiswing").mkdir()
    (tmp_path / "antiswing" / "token").write_text("s3cret-token-value-long-enough\n")
    assert read_token(None) == "s3cret-token-value-long-enough"


def _read_until(proc: subprocess.Popen, prefix: str, timeout_s: float = 60.0) -> list[str]:
    lines, deadline = [], time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if line.startswith(prefix):
            return lines
    raise AssertionError(f"no {prefix!r} line; got {lines}")


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _start_up(tmp_path, preexec_fn=None) -> tuple[subprocess.Popen, int, int]:
    api_port, console_port = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "antiswing.cli", "up", "--api-port",
                             str(api_port), "--port", str(console_port),
                             "--log-level", "error"],    # a quiet daemon cannot fill the pipe
                            env=isolated_env(tmp_path), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=preexec_fn)
    return proc, api_port, console_port


def _gone(url: str, timeout_s: float = 15.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            httpx.get(url, timeout=1)
        except httpx.HTTPError:
            return True
        time.sleep(0.2)
    return False


@pytest.mark.integration
@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL],
                         ids=["SIGTERM", "SIGINT", "SIGKILL"])
def test_up_serves_daemon_and_console_and_the_daemon_never_outlives_it(tmp_path, how):
    # SIGINT arrives as for a background job of a non-interactive shell: ignored at start-up,
    # which Python then keeps unless the program installs its own handler (as `up` must)
    proc, api_port, console_port = _start_up(
        tmp_path, _ignore_sigint if how == signal.SIGINT else None)
    try:
        lines = "".join(_read_until(proc, "antiswing console:"))
        api, console = f"http://127.0.0.1:{api_port}", f"http://127.0.0.1:{console_port}"
        assert api in lines and console in lines and "token:" in lines
        assert httpx.get(f"{api}/api/status", timeout=3).json()["driver"]["name"] == "sim"
        assert "<html" in httpx.get(console, timeout=3).text.lower()
        proc.send_signal(how)
        assert proc.wait(20) == (-signal.SIGKILL if how == signal.SIGKILL else 0)
        assert _gone(f"{api}/api/status")    # even a killed `up` takes its daemon along
        if how != signal.SIGKILL:
            assert "Traceback" not in proc.stderr.read()  # a clean, safe shutdown
    finally:
        stop_process(proc)


@pytest.mark.integration
@pytest.mark.slow
def test_up_ends_with_an_error_when_its_daemon_dies(tmp_path):
    proc, api_port, console_port = _start_up(tmp_path)
    try:
        _read_until(proc, "antiswing console:")
        children = open(f"/proc/{proc.pid}/task/{proc.pid}/children").read().split()
        assert len(children) == 1
        os.kill(int(children[0]), signal.SIGKILL)
        assert proc.wait(20) == 1
        assert "the daemon exited" in proc.stderr.read()
    finally:
        stop_process(proc)
