"""Workbench jobs a page starts and then polls: queued, running with progress, done or failed,
or cancelled by the client (docs/daemon.md, "Workbench jobs").

A job is one call in the analysis worker (daemon/analysis.py) that nobody awaits over HTTP: the
POST answers at once with the job's id, and GET tells how far it got ("candidate 3/14:
stiction:x", parsed into step 3 of 14) and, once it ended, its result or its error. DELETE stops
it: a queued job leaves the queue, a running one has its worker process killed, so the next job
starts at once instead of behind a diagnose nobody wants. The last KEEP finished jobs are kept
for a page that fetches a result late; older ones are forgotten (404).
"""

from __future__ import annotations

import asyncio
import json
import logging
import re
import secrets
import threading
import time
from pathlib import Path
from typing import Any

from antiswing.daemon import analysis
from antiswing.daemon.refusals import STATUS, field_of, public
from antiswing.errors import (AnalysisCancelledError, ConfigError, ConflictError,
                              IdentificationError, InputError, RecordingError)

log = logging.getLogger(__name__)

KEEP = 20                # finished jobs kept for late readers
CANCEL_WAIT_S = 10.0     # how long DELETE waits for the worker to be stopped
_STEP = re.compile(r"(\d+)\s*/\s*(\d+)")
FINAL = ("done", "failed", "cancelled")


def parse_progress(text: str) -> dict[str, Any]:
    """{"step": k, "of": n, "text": text} from a workbench message; step and of are null for a
    message that counts nothing ("fitting stiction:x")."""
    found = _STEP.search(text)
    step, of = (int(found[1]), int(found[2])) if found else (None, None)
    return {"step": step, "of": of, "text": text}


BODY_FIELDS = ("action", "model", "horizon_s")


def error_document(exc: BaseException, data_dir: Path) -> dict[str, Any]:
    """A failed job's error in the refusal's terms: the message without server paths, the
    field it is about, the HTTP status the synchronous route would have answered."""
    if not isinstance(exc, Exception) or not any(isinstance(exc, t) for t, _ in STATUS):
        # a bug, not a refusal: the client sees its type only, the log has the traceback
        log.error("workbench job failed", exc_info=exc)
        return {"detail": f"internal error ({type(exc).__name__}); the daemon's log has it",
                "field": None, "status": 500}
    message = public(str(exc), data_dir)
    status = next(code for error_type, code in STATUS if isinstance(exc, error_type))
    return {"detail": message, "field": blamed_field(exc, message), "status": status}


def blamed_field(exc: BaseException, message: str) -> str | None:
    """The body field a message starts with ("horizon_s = 9 s leaves …"); else an effect the
    workbench does not know is the model's fault, data it cannot use the recording's."""
    first = message.split(maxsplit=1)[0].rstrip(":") if message.strip() else ""
    if first in BODY_FIELDS:
        return first
    if isinstance(exc, (InputError, ConfigError)):
        return "model"
    if isinstance(exc, (RecordingError, IdentificationError)):
        return "name"
    return field_of(message)


class Job:
    """One workbench job as the API shows it."""

    def __init__(self, job_id: str, action: str, recording: str, model: list[str],
                 horizon_s: float) -> None:
        self.id, self.action, self.recording = job_id, action, recording
        self.model, self.horizon_s = list(model), horizon_s
        self.created = time.time()
        self.state = "queued"
        self.progress: dict[str, Any] | None = None
        self.result: bytes | None = None     # the document as JSON text (analysis.workbench_json)
        self.error: dict | None = None
        self.work = None            # the analysis worker's job (its future)
        self.ended = threading.Event()

    def report(self, text: str) -> None:
        """A progress message from the worker (called in the dispatcher thread). A message
        that counts nothing ("comparing …") keeps the last count: a page polling the job
        between two messages still reads how far it got (k of n)."""
        self.state = "running"
        progress, last = parse_progress(text), self.progress
        if progress["step"] is None and last is not None and last["step"] is not None:
            progress = {**progress, "step": last["step"], "of": last["of"]}
        self.progress = progress

    def describe(self) -> dict[str, Any]:
        """Everything but the result."""
        if self.state == "queued" and self.work is not None and self.work.future.running():
            self.state = "running"
        return {"job": self.id, "action": self.action, "recording": self.recording,
                "model": self.model, "horizon_s": self.horizon_s, "state": self.state,
                "progress": self.progress, "error": self.error, "created": self.created}

    def document(self) -> bytes:
        """describe() and the result, as JSON text: the result's bytes are spliced in as the
        worker wrote them."""
        head = json.dumps(self.describe(), allow_nan=False).encode()
        return head[:-1] + b', "result": ' + (self.result or b"null") + b"}"


class JobBook:
    """The daemon's workbench jobs by id: started in the analysis worker, kept when finished."""

    def __init__(self, data_dir: Path, keep: int = KEEP) -> None:
        self.data_dir, self.keep = data_dir, keep
        self._jobs: dict[str, Job] = {}
        self._guard = threading.Lock()

    def start(self, action: str, path: Path, recording: str, model: list[str],
              horizon_s: float) -> Job:
        """Queue the workbench `action` on the recording at `path` (AnalysisBusyError when the
        worker's queue is full: nothing is recorded then)."""
        job = Job(secrets.token_hex(6), action, recording, model, horizon_s)
        # the list whole: a user term's formula may hold commas
        job.work = analysis.worker().submit(analysis.workbench_json, action, str(path),
                                            list(model), horizon_s, on_progress=job.report)
        job.work.future.add_done_callback(lambda future: self._ended(job, future))
        with self._guard:
            self._jobs[job.id] = job
            self._forget_old()
        return job

    def _ended(self, job: Job, future) -> None:
        if future.cancelled():
            job.state = "cancelled"
        elif future.exception() is not None:
            exc = future.exception()
            job.state = "cancelled" if isinstance(exc, AnalysisCancelledError) else "failed"
            job.error = error_document(exc, self.data_dir)
        else:
            job.result, job.state = future.result(), "done"
            if job.progress is not None and job.progress["of"]:
                job.progress = {**job.progress, "step": job.progress["of"]}
        job.ended.set()

    def _forget_old(self) -> None:
        finished = [j for j in self._jobs.values() if j.state in FINAL]
        for job in finished[:max(0, len(finished) - self.keep)]:
            del self._jobs[job.id]

    def get(self, job_id: str) -> Job:
        job = self._jobs.get(job_id)
        if job is None:
            raise FileNotFoundError(f"no job {job_id!r} (finished jobs are kept only for the "
                                    f"last {self.keep})")
        return job

    async def cancel(self, job_id: str) -> Job:
        """Stop a job; returns once its worker is stopped (ConflictError when it had ended)."""
        job = self.get(job_id)
        if job.state in FINAL:
            raise ConflictError(f"job {job_id} has already ended ({job.state})")
        job.work.abandon()
        await asyncio.to_thread(job.ended.wait, CANCEL_WAIT_S)
        if job.state != "cancelled":      # it finished just before the cancel reached it
            raise ConflictError(f"job {job_id} has already ended ({job.state})")
        return job

    def describe_all(self) -> list[dict[str, Any]]:
        """Every job kept, newest first, without results (they can be large)."""
        jobs = sorted(self._jobs.values(), key=lambda job: job.created, reverse=True)
        return [job.describe() for job in jobs]

