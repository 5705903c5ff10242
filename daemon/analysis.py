"""Model workbench and friction identification on stored recordings, in a worker process.

A diagnose takes seconds of numba and numpy work that holds the GIL for long stretches; in a
thread of the daemon it would stall the control tick, whatever its priority. One spawned worker
process does it instead (started on first use, kept for the next), and the web side awaits it.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import multiprocessing
from pathlib import Path

from antiswing.jsonready import json_ready

_pool: concurrent.futures.ProcessPoolExecutor | None = None


def _executor() -> concurrent.futures.ProcessPoolExecutor:
    global _pool
    if _pool is None:
        # spawn, not fork: a fork of a process with a running control thread inherits its locks
        _pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=1, mp_context=multiprocessing.get_context("spawn"))
    return _pool


def shutdown() -> None:
    global _pool
    if _pool is not None:
        _pool.shutdown(wait=False, cancel_futures=True)
        _pool = None


def _workbench(action: str, path: str, model: str, horizon_s: float) -> dict:
    from antiswing.ident.workbench import on_recording
    return json_ready(on_recording(action, path, model, horizon_s))


def friction_job(path: str, axis: str, zero_band: float | None = None) -> dict:
    """The friction estimate of one drive (runs in the worker)."""
    from antiswing.ident import friction_ls, series
    return json_ready(friction_ls.identify(series.load(path), axis, zero_band))


def _effects() -> dict:
    from antiswing.ident.workbench import effects_document
    return json_ready(effects_document())


def submit(fn, *args) -> concurrent.futures.Future:
    """Run fn(*args) in the worker; for callers outside an event loop."""
    return _executor().submit(fn, *args)


async def _run(fn, *args) -> dict:
    try:
        return await asyncio.get_running_loop().run_in_executor(_executor(), fn, *args)
    except concurrent.futures.BrokenExecutor:
        shutdown()   # a crashed worker is replaced on the next request
        raise


async def workbench(action: str, path: Path, model: str, horizon_s: float) -> dict:
    """`model compare|diagnose|fit` on a recording: the CLI's --json document."""
    return await _run(_workbench, action, str(path), model, horizon_s)


async def friction(path: Path, axis: str, zero_band: float | None) -> dict:
    """`identify friction` on a recording: the paper's least-squares estimate (23)-(25)."""
    return await _run(friction_job, str(path), axis, zero_band)


async def effects() -> dict:
    """The effect vocabulary (CONTRACTS §4) with parameters, units and bounds; cheap, so in a
    thread of the daemon rather than the worker."""
    return await asyncio.to_thread(_effects)
