"""Fixtures of the console's tests: one real daemon for the session, a free port."""

from __future__ import annotations

import pytest
from console_harness import RunningDaemon, free_port, stop_process


@pytest.fixture(scope="session")
def daemon(tmp_path_factory):
    running = RunningDaemon(tmp_path_factory.mktemp("daemon"))
    yield running
    stop_process(running.proc)


@pytest.fixture
def fresh_daemon(daemon):
    """The shared daemon, left without a latched stop and with its drives off afterwards."""
    yield daemon
    daemon.make_safe()


@pytest.fixture
def unused_port() -> int:
    return free_port()
