"""Shared set-up of the daemon tests: a service on the simulated crane, faster than real time."""

from __future__ import annotations

import asyncio
import contextlib
import json

import httpx

from antiswing.config import default_config
from antiswing.daemon import analysis
from antiswing.daemon.app import create_app
from antiswing.daemon.loop import FastClock
from antiswing.daemon.service import CraneService
from antiswing.drivers.sim import SimDriver

TOKEN = "test-token-0123456789abcdef"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def make_service(data_dir, config=None, start=None, sensors="ideal", clock=None, **kw):
    config = config or default_config()
    driver = SimDriver(config, sensors=sensors, start=start or {"x": 0.3})
    return CraneService(driver, config, data_dir, clock=clock or FastClock(), **kw)


@contextlib.asynccontextmanager
async def running(service):
    """The service ticking as a task of the current event loop (FastClock: as fast as it can)."""
    service.telemetry.bind(asyncio.get_running_loop())
    task = asyncio.create_task(service.run())
    while service.loop.tick == 0 and not task.done():
        await asyncio.sleep(0)
    try:
        yield service
    finally:
        service.stop()
        await task
        service.recorder.wait()
        analysis.shutdown()


@contextlib.asynccontextmanager
async def api(service):
    """An HTTP client on the app, in process (ASGI), with the service running."""
    async with running(service):
        transport = httpx.ASGITransport(app=create_app(service, TOKEN))
        async with httpx.AsyncClient(transport=transport, base_url="http://daemon") as client:
            yield client


async def until(predicate, service, max_ticks=20_000):
    """Yield to the loop until predicate() holds; fail after max_ticks ticks."""
    start = service.loop.tick
    while not predicate():
        if service.loop.tick - start > max_ticks:
            raise AssertionError(f"condition not met within {max_ticks} ticks")
        await asyncio.sleep(0)


async def ticks(service, n):
    """Let n more ticks run."""
    target = service.loop.tick + n
    await until(lambda: service.loop.tick >= target, service)


def frames(subscriber):
    """The decoded JSON frames waiting in a telemetry subscriber's queue."""
    return [json.loads(item) for item in subscriber.queue]
