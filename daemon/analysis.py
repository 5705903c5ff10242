"""Model workbench and friction identification on stored recordings, in a worker process.

A diagnose takes seconds of numba and numpy work that holds the GIL for long stretches; in a
thread of the daemon it would stall the control tick, whatever its priority. One spawned worker
process does it instead (started on first use, kept for the next), one job at a time in order
of arrival, and the web side awaits it. Three bounds keep one job from holding up the rest:

- at most `max_queued` jobs wait behind the running one; one more is refused at once
  (AnalysisBusyError, 503 "busy") instead of waiting for minutes;
- a job running longer than `timeout_s` (counted from when the worker takes it) has its
  worker process killed, and the next job gets a fresh one (AnalysisTimeoutError, 503);
- a job whose caller gives up (its asyncio task is cancelled, or its HTTP client closes the
  connection) leaves the queue, or, when it is already running, is stopped the same way:
  nobody waits for a result nobody wants.

A job submitted with `on_progress` gets a `progress` callback in the worker; each message it
passes ("candidate 3/14: stiction:x") comes back over the pipe ahead of the result and is handed
to `on_progress` in the dispatcher thread (daemon/jobs.py keeps it for the page that polls).
"""

from __future__ import annotations

import asyncio
import collections
import concurrent.futures
import json
import multiprocessing
import os
import signal
import threading
import time
from pathlib import Path
from typing import Awaitable, Callable

from antiswing.daemon.workers import die_with_parent
from antiswing.errors import (AnalysisBusyError, AnalysisCancelledError, AnalysisCrashedError,
                              AnalysisTimeoutError, ConfigError)
from antiswing.jsonready import json_ready
from antiswing.sim.effects import load_folders, loaded_folders

# Four waiting jobs are a minute or two of diagnoses on a 2-core machine: more means a client
# is hammering the worker, and the operator's own request should not queue behind it.
MAX_QUEUED = 4
# A diagnose of a 60 s recording takes 10-20 s on a loaded 2-core machine and a fresh worker
# loads numba's cached kernels in a few more; five minutes is far beyond any sound job.
TIMEOUT_S = 300.0
# The worker yields the CPU to the daemon's own threads: a web thread preempted by it while
# holding the GIL makes the control thread (SCHED_FIFO, but in need of the GIL) wait. Measured
# on the loaded 2-core machine (bench/bench_model_tab.py): a diagnose at nice 0 cost 24-25 missed
# ticks in 30 s, at nice 10 8; a job on an otherwise idle machine runs as fast either way.
# Beside other busy processes at nice 0 (a second test process, a build) a niced worker gets a
# tenth of a core and a 7 s diagnose takes minutes: ANTISWING_WORKER_NICE=0 lifts it there.
DEFAULT_WORKER_NICE = 10
NICE_VARIABLE = "ANTISWING_WORKER_NICE"


def worker_nice() -> int:
    """The niceness the workers add: DEFAULT_WORKER_NICE, or the environment's 0..19."""
    text = os.environ.get(NICE_VARIABLE, "").strip()
    if not text:
        return DEFAULT_WORKER_NICE
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 19:
        raise ConfigError(f"{NICE_VARIABLE}={text!r}: expected a whole number from 0 to 19")
    return value


WORKER_NICE = worker_nice()
_POLL_S = 0.05   # how often the dispatcher looks for a time-out or a cancel while a job runs
_WATCH_S = 0.5   # how often a waiting request asks whether its client is still there
Gone = Callable[[], Awaitable[bool]] | None
_PROGRESS, _DONE = "progress", "done"   # the two kinds of message a worker sends back
_MAX_PROGRESS = 200                     # characters of one progress message


def _serve(conn, parent_pid: int, effects_dirs: tuple[str, ...] = ()) -> None:
    """The worker process: run each (fn, args, with_progress) it receives; send back
    (_PROGRESS, text) for each progress message, then (_DONE, ok, result or error).
    `effects_dirs`: the users' effect folders the daemon loaded (`--effects-dir`), loaded here
    too so that jobs know the daemon's vocabulary; a folder that no longer loads (a module
    edited since the daemon started) fails every job with the loader's message."""
    # Ctrl-C in the daemon's terminal reaches the whole process group; the daemon decides.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # an idle worker sees the daemon's end as the pipe's end, but one in the middle of a
    # diagnose would compute for minutes for nobody
    die_with_parent(parent_pid)
    os.nice(WORKER_NICE)
    try:
        load_folders(effects_dirs)
        broken = None
    except ConfigError as exc:
        broken = exc

    def progress(text: str) -> None:
        conn.send((_PROGRESS, str(text)[:_MAX_PROGRESS]))

    while True:
        try:
            fn, args, with_progress = conn.recv()
        except (EOFError, OSError):
            return
        try:
            if broken is not None:
                raise broken
            reply = (_DONE, True, fn(*args, progress=progress) if with_progress else fn(*args))
        except Exception as exc:   # the caller gets every failure; the worker lives on
            reply = (_DONE, False, exc)
        try:
            conn.send(reply)
        except Exception as exc:   # a result or an error that does not pickle
            conn.send((_DONE, False, AnalysisCrashedError(
                f"the analysis result could not be sent back: {type(exc).__name__}: {exc}")))


class _Job:
    """One call waiting for, or running in, the worker."""

    def __init__(self, fn, args: tuple, on_progress: Callable[[str], None] | None = None) -> None:
        self.fn, self.args, self.on_progress = fn, args, on_progress
        self.future: concurrent.futures.Future = concurrent.futures.Future()
        self.abandoned = threading.Event()

    def abandon(self) -> None:
        """The caller no longer wants the result: drop it from the queue, or stop it."""
        if not self.future.cancel():
            self.abandoned.set()


class AnalysisWorker:
    """A queue of jobs in front of one worker process, drained by one dispatcher thread."""

    def __init__(self, max_queued: int = MAX_QUEUED, timeout_s: float = TIMEOUT_S) -> None:
        self.max_queued, self.timeout_s = max_queued, timeout_s
        self.replaced = 0              # worker processes killed (time-out, cancel, crash)
        self._context = multiprocessing.get_context("spawn")   # a fork would inherit the
        self._queue: collections.deque[_Job] = collections.deque()   # control thread's locks
        self._wake = threading.Condition()
        self._process = self._conn = None
        self._running: _Job | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._dispatch, name="analysis-dispatch",
                                        daemon=True)
        self._thread.start()

    @property
    def pid(self) -> int | None:
        return self._process.pid if self._process is not None else None

    @property
    def running(self) -> bool:
        """A job is in the worker now."""
        return self._running is not None

    def submit(self, fn, *args, on_progress: Callable[[str], None] | None = None) -> _Job:
        """Queue fn(*args); AnalysisBusyError when `max_queued` jobs already wait. With
        `on_progress`, fn is called with a `progress` keyword too, whose messages reach
        on_progress (in the dispatcher thread) while the job runs."""
        with self._wake:
            if self._closed:
                raise AnalysisCancelledError("the analysis worker is closed")
            waiting = sum(not job.future.cancelled() for job in self._queue)
            if waiting >= self.max_queued:
                raise AnalysisBusyError(f"analysis worker busy: {waiting} job"
                                        f"{'s' if waiting != 1 else ''} waiting already (at most "
                                        f"{self.max_queued}); try again when one has finished")
            job = _Job(fn, args, on_progress)
            self._queue.append(job)
            self._wake.notify()
        return job

    def close(self) -> None:
        """Cancel what waits, stop what runs, end the worker process (the dispatcher does:
        it alone touches the process)."""
        stopped = AnalysisCancelledError("the analysis was cancelled: the daemon shuts down")
        with self._wake:
            self._closed = True
            for job in self._queue:    # an error, not a cancel: callers in threads expect one
                if not job.future.done():
                    job.future.set_exception(stopped)
            self._queue.clear()
            self._wake.notify()
        self._thread.join(10.0)

    def _next(self) -> _Job | None:
        with self._wake:
            while not self._queue and not self._closed:
                self._wake.wait()
            return None if self._closed else self._queue.popleft()

    def _dispatch(self) -> None:
        try:
            while (job := self._next()) is not None:
                if not job.future.set_running_or_notify_cancel():
                    continue                       # cancelled while it waited
                self._running = job
                try:
                    result = self._call(job)
                except BaseException as exc:       # noqa: BLE001 - every outcome to the caller
                    job.future.set_exception(exc)
                else:
                    job.future.set_result(result)
                finally:
                    self._running = None
        finally:
            self._stop_process()

    def _call(self, job: _Job):
        conn = self._connection()
        try:
            conn.send((job.fn, job.args, job.on_progress is not None))
        except OSError as exc:                     # the worker died while it was idle
            self._replace()
            raise AnalysisCrashedError(f"the analysis worker was gone ({exc}); a new one "
                                       "starts with the next job") from exc
        deadline = time.monotonic() + self.timeout_s
        while True:
            # looked at before each message too: a job that reports progress all the time
            # must still be stoppable
            if job.abandoned.is_set() or self._closed:
                self._replace()
                raise AnalysisCancelledError("the analysis was cancelled before it finished")
            if time.monotonic() > deadline:
                self._replace()
                raise AnalysisTimeoutError(
                    f"the analysis ran longer than {self.timeout_s:g} s and was stopped (its "
                    "worker process was killed; the next job starts a fresh one)")
            if not conn.poll(_POLL_S):
                continue
            message = self._receive(conn)
            if message[0] == _DONE:
                _, ok, value = message
                if ok:
                    return value
                raise value
            if job.on_progress is not None:
                job.on_progress(message[1])

    def _receive(self, conn):
        try:
            return conn.recv()
        except (EOFError, OSError) as exc:
            self._process.join(1.0)
            code = self._process.exitcode
            self._replace()
            raise AnalysisCrashedError(f"the analysis worker died during the job (exit code "
                                       f"{code}); a new one starts with the next job") from exc

    def _connection(self):
        if self._process is None or not self._process.is_alive():
            self._stop_process()
            parent, child = self._context.Pipe()
            process = self._context.Process(target=_serve,
                                            args=(child, os.getpid(), tuple(loaded_folders())),
                                            daemon=True, name="antiswing-analysis")
            try:
                process.start()
            except OSError as exc:
                raise AnalysisCrashedError(f"cannot start the analysis worker: {exc}") from exc
            finally:
                child.close()
            self._process, self._conn = process, parent
        return self._conn

    def _replace(self) -> None:
        """Kill the worker in the middle of a job; the next job starts a fresh one (started
        lazily: a spawn costs a second of CPU the daemon may not need again)."""
        self.replaced += 1
        self._stop_process()

    def _stop_process(self) -> None:
        process, conn, self._process, self._conn = self._process, self._conn, None, None
        if process is not None:
            process.kill()
            process.join(5.0)
        if conn is not None:
            conn.close()


_worker: AnalysisWorker | None = None
_settings = {"max_queued": MAX_QUEUED, "timeout_s": TIMEOUT_S}
_guard = threading.Lock()


def worker() -> AnalysisWorker:
    """The daemon's analysis worker (made on first use)."""
    global _worker
    with _guard:
        if _worker is None:
            _worker = AnalysisWorker(**_settings)
        return _worker


def configure(max_queued: int | None = None, timeout_s: float | None = None) -> None:
    """Change the queue limit and the time-out (now and for workers made later)."""
    if max_queued is not None:
        _settings["max_queued"] = int(max_queued)
    if timeout_s is not None:
        _settings["timeout_s"] = float(timeout_s)
    with _guard:
        if _worker is not None:
            _worker.max_queued, _worker.timeout_s = _settings["max_queued"], _settings["timeout_s"]


def shutdown() -> None:
    """Cancel every job and end the worker process (the next job starts a new one)."""
    global _worker
    with _guard:
        current, _worker = _worker, None
    if current is not None:
        current.close()


def workbench_job(action: str, path: str, model: str | list[str], horizon_s: float,
                  progress: Callable[[str], None] | None = None) -> dict:
    """A workbench operation on a recording (runs in the worker): the CLI's --json document."""
    from antiswing.ident.workbench import on_recording
    return json_ready(on_recording(action, path, model, horizon_s, progress=progress))


def workbench_json(action: str, path: str, model: str | list[str], horizon_s: float,
                   progress: Callable[[str], None] | None = None) -> bytes:
    """workbench_job's document as JSON text (runs in the worker). A job's result is kept and
    served as these bytes: the daemon never builds, walks or serialises the document (a
    diagnose's is hundreds of thousands of objects, each gen-2 collection would walk them all
    with the GIL held, and encoding it takes tens of milliseconds of the GIL too)."""
    document = workbench_job(action, path, model, horizon_s, progress)
    return json.dumps(document, allow_nan=False, separators=(",", ":")).encode()


def crane_file_job(path: str, model: str | list[str], horizon_s: float) -> dict:
    """The parameter file a fit of `model` learns from a recording (runs in the worker)."""
    from antiswing.ident.workbench import learnt_parameters
    return json_ready(learnt_parameters(path, model, horizon_s))


def friction_job(path: str, axis: str, zero_band: float | None = None) -> dict:
    """The friction estimate of one drive (runs in the worker)."""
    from antiswing.ident import friction_ls, series
    return json_ready(friction_ls.identify(series.load(path), axis, zero_band))


def _effects() -> dict:
    from antiswing.ident.workbench import effects_document
    return json_ready(effects_document())


def submit(fn, *args) -> concurrent.futures.Future:
    """Run fn(*args) in the worker; for callers outside an event loop."""
    return worker().submit(fn, *args).future


async def run(fn, *args, gone: Gone = None):
    """Await fn(*args) in the worker. Cancelling the awaiting task cancels the job, and so does
    `gone()` turning true (an HTTP client that closed its connection: the server does not
    cancel a request handler for that), looked at every _WATCH_S."""
    job = worker().submit(fn, *args)
    result = asyncio.wrap_future(job.future)
    try:
        while gone is not None and not (await asyncio.wait({result}, timeout=_WATCH_S))[0]:
            if await gone():
                raise AnalysisCancelledError("the client went away; its analysis was stopped")
        return await result
    except (asyncio.CancelledError, AnalysisCancelledError):
        result.cancel()    # nobody will read the job's outcome: let it go unreported
        job.abandon()
        raise


async def workbench(action: str, path: Path, model: str | list[str], horizon_s: float,
                    gone: Gone = None) -> dict:
    """`model compare|diagnose|fit` on a recording: the CLI's --json document."""
    return await run(workbench_job, action, str(path), model, horizon_s, gone=gone)


async def friction(path: Path, axis: str, zero_band: float | None, gone: Gone = None) -> dict:
    """`identify friction` on a recording: the paper's least-squares estimate (23)-(25)."""
    return await run(friction_job, str(path), axis, zero_band, gone=gone)


async def effects() -> dict:
    """The effect vocabulary (docs/formats.md §4) with parameters, units and bounds; cheap, so in a
    thread of the daemon rather than the worker."""
    return await asyncio.to_thread(_effects)
