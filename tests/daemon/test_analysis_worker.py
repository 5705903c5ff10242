"""The analysis worker on its own: order, errors, queue limit, time-out, crash, close (jobs are
standard-library calls, which the spawned worker can import like the daemon's own)."""

import os
import time

import pytest

from antiswing.daemon.analysis import AnalysisWorker
from antiswing.errors import (AnalysisBusyError, AnalysisCancelledError, AnalysisCrashedError,
                              AnalysisTimeoutError)


@pytest.fixture()
def worker():
    w = AnalysisWorker(max_queued=1, timeout_s=60.0)
    yield w
    w.close()


def _until(predicate, limit_s=60.0):
    deadline = time.monotonic() + limit_s     # a guard against hanging, not a timing bound
    while not predicate():
        assert time.monotonic() < deadline
        time.sleep(0.01)


def test_results_and_errors_come_back_and_the_worker_lives_on(worker):
    assert worker.submit(divmod, 7, 2).future.result() == (3, 1)
    with pytest.raises(ValueError, match="invalid literal"):
        worker.submit(int, "x").future.result()
    assert worker.submit(abs, -2).future.result() == 2 and worker.replaced == 0


def test_one_job_more_than_the_queue_holds_is_refused_at_once(worker):
    running = worker.submit(time.sleep, 30)
    _until(lambda: worker.running)
    waiting = worker.submit(abs, -1)
    with pytest.raises(AnalysisBusyError, match="1 job waiting already \\(at most 1\\)"):
        worker.submit(abs, -1)
    waiting.abandon()                      # a job that left the queue no longer counts
    assert worker.submit(abs, -3) is not None
    running.abandon()                      # the running one is killed, not waited for
    with pytest.raises(AnalysisCancelledError):
        running.future.result()
    assert worker.replaced == 1


def test_a_job_over_its_time_out_is_killed_and_the_next_gets_a_fresh_worker(worker):
    worker.submit(abs, 0).future.result()
    first = worker.pid
    worker.timeout_s = 0.3
    with pytest.raises(AnalysisTimeoutError, match="longer than 0.3 s"):
        worker.submit(time.sleep, 30).future.result()
    assert worker.replaced == 1
    worker.timeout_s = 60.0                # a fresh worker's start counts in its first job
    assert worker.submit(abs, -5).future.result() == 5 and worker.pid != first


def test_a_worker_that_dies_mid_job_is_reported_and_replaced(worker):
    with pytest.raises(AnalysisCrashedError, match="died during the job \\(exit code 3\\)"):
        worker.submit(os._exit, 3).future.result()
    assert worker.submit(abs, -4).future.result() == 4


def test_close_fails_what_waits_and_stops_what_runs(worker):
    running = worker.submit(time.sleep, 30)
    _until(lambda: worker.running)
    waiting = worker.submit(abs, -1)
    worker.close()
    for job in (running, waiting):
        with pytest.raises(AnalysisCancelledError):
            job.future.result()
    with pytest.raises(AnalysisCancelledError, match="closed"):
        worker.submit(abs, -1)
