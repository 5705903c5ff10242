"""Fail once, cleanly: a driver or plant that cannot go on puts the daemon in FAULT a single
time; the loop keeps beating, the driver is left alone until a reset re-opens it; repeated
errors are rate-limited in the log. Real ticks on the virtual clock, no sleeping."""

import asyncio
import json
import logging

import pytest

from antiswing.config import default_config
from antiswing.daemon.logthrottle import LogThrottle
from antiswing.daemon.loop import ControlLoop, FastClock
from antiswing.daemon.service import CraneService
from antiswing.drivers.sim import SimDriver
from daemon_harness import AUTH, api, frames, make_service, ticks, until

HEAVY = default_config().replace_crane(load_mass_kg=10_000.0)


def run(coro):
    return asyncio.run(coro)


def fault_lines(caplog):
    return [r for r in caplog.records if r.levelno >= logging.ERROR]


def tracebacks(caplog):
    return [r for r in caplog.records if r.exc_info]


def test_a_diverging_plant_faults_once_and_the_loop_keeps_beating(tmp_path, caplog):
    # a 10 t load on a 2 kg trolley, swinging 0.2 rad: the integrator cannot follow it (the
    # state is no longer finite within a few steps), as after the PUT /api/crane
    service = make_service(tmp_path, config=HEAVY, start={"x": 0.6, "phi": 0.2})

    service.cmd_record_start("r1", None)   # recording from the first tick

    async def scenario():
        async with api(service) as client:
            sub = service.telemetry.subscribe(maxlen=10_000)
            await until(lambda: service.fault is not None, service, max_ticks=500)
            seq_at_fault = service.seq
            await ticks(service, 300)
            status = (await client.get("/api/status")).json()
            return status, frames(sub), seq_at_fault

    with caplog.at_level(logging.INFO, logger="antiswing"):
        status, got, seq_at_fault = run(scenario())
    assert status["mode"] == "fault" and "diverged" in status["fault"]["reason"]
    assert status["stop"]["kind"] == "emergency"    # (first for x far outside its limits)
    assert status["driver"]["state"] == "fault"
    assert status["output"] == {"u_x": 0.0, "u_gamma": 0.0}
    assert status["loop"]["errors"] == 0            # a driver fault, not a crashed tick
    assert len(fault_lines(caplog)) == 1 and "FAULT" in fault_lines(caplog)[0].message
    assert len(tracebacks(caplog)) <= 1
    # the beat goes on: a frame every tick, measurements null, flagged as fault
    after = [f for f in got if f["seq"] > seq_at_fault]
    assert len(after) >= 300 and all(f["x"] is None and f["mode"] == "fault" for f in after)
    assert all(f["flags"] & 4 for f in after)
    sidecar = json.loads((tmp_path / "r1.json").read_text())
    assert "diverged" in sidecar["recording"]["error"]


def test_reset_reopens_the_failed_driver_and_it_runs_again(tmp_path, caplog):
    service = make_service(tmp_path, config=HEAVY, start={"x": 0.6, "phi": 0.2})

    async def scenario():
        async with api(service) as client:
            await until(lambda: service.fault is not None, service, max_ticks=500)
            refused = await client.post("/api/driver/enable", headers=AUTH)
            # back to a crane the simulation can follow, then re-open it
            lighter = await client.put("/api/crane", headers=AUTH, json={"load_mass_kg": 0.6})
            reset = await client.post("/api/reset", headers=AUTH)
            await ticks(service, 50)
            enabled = await client.post("/api/driver/enable", headers=AUTH)
            await ticks(service, 50)
            return refused, lighter, reset, enabled, (await client.get("/api/status")).json()

    with caplog.at_level(logging.INFO, logger="antiswing"):
        refused, lighter, reset, enabled, status = run(scenario())
    assert refused.status_code == 409 and "POST /api/reset" in refused.json()["error"]
    assert lighter.status_code == 200, lighter.text     # drives off: taken at any time
    assert reset.status_code == 200 and "diverged" in reset.json()["fault"]["reason"]
    assert enabled.status_code == 200, enabled.text
    assert status["mode"] == "hold" and status["fault"] is None
    assert status["sample"]["x"] == pytest.approx(0.6, abs=1e-3)   # restarted at its start
    assert len(fault_lines(caplog)) == 1


class FlakyDriver(SimDriver):
    """A driver with a bug: every read raises (not a DriverError) while `broken`."""

    broken = False
    reads = 0

    async def _read(self):
        self.reads += 1
        if self.broken:
            raise KeyError("channel 7")
        return await super()._read()


def flaky_service(data_dir):
    config = default_config()
    driver = FlakyDriver(config, sensors="ideal", start={"x": 0.3})
    return driver, CraneService(driver, config, data_dir, clock=FastClock())


def test_an_exception_in_every_tick_faults_once_with_one_traceback(tmp_path, caplog):
    driver, service = flaky_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            await client.post("/api/driver/enable", headers=AUTH)
            name = (await client.post("/api/maneuver", headers=AUTH, json={
                "kind": "translate", "x_m": 0.3})).json()["recording"]
            await ticks(service, 20)
            driver.broken = True
            await ticks(service, 500)
            status = (await client.get("/api/status")).json()
            jog = await client.post("/api/jog", headers=AUTH, json={"x_dot": 0.1})
            driver.broken = False
            reset = await client.post("/api/reset", headers=AUTH)
            await client.post("/api/driver/enable", headers=AUTH)
            await ticks(service, 20)
            return name, status, jog, reset, (await client.get("/api/status")).json()

    with caplog.at_level(logging.INFO, logger="antiswing"):
        name, status, jog, reset, after = run(scenario())
    assert status["mode"] == "fault" and "KeyError" in status["fault"]["reason"]
    assert status["loop"]["errors"] == 1 and status["run"]["last"]["status"] == "aborted"
    assert "KeyError" in status["run"]["last"]["reason"]
    assert status["driver"]["state"] == "open"          # safe-stopped: amplifiers off
    assert len(tracebacks(caplog)) == 1 and len(fault_lines(caplog)) == 1
    assert jog.status_code == 409
    assert reset.status_code == 200 and after["mode"] == "hold" and after["fault"] is None
    sidecar = json.loads((tmp_path / f"{name}.json").read_text())
    assert "KeyError" in sidecar["recording"]["error"]


def test_the_failed_driver_is_not_stepped_while_in_fault(tmp_path):
    driver, service = flaky_service(tmp_path)

    async def scenario():
        async with api(service):
            await ticks(service, 5)
            driver.broken = True
            await until(lambda: service.fault is not None, service)
            reads = driver.reads
            await ticks(service, 200)
            return driver.reads - reads

    assert run(scenario()) == 0


def test_a_thousand_identical_failures_give_a_bounded_number_of_lines(caplog):
    now = [0.0]
    throttle = LogThrottle(logging.getLogger("antiswing.test"), burst=3, window_s=10.0,
                           clock=lambda: now[0])
    with caplog.at_level(logging.INFO, logger="antiswing.test"):
        for k in range(1000):             # 100 per second for 10 s of virtual time
            throttle.log(logging.ERROR, "read", "read failed: %s", "timeout")
            now[0] += 0.01
        now[0] = 10.5                     # a new window
        throttle.log(logging.ERROR, "read", "read failed: %s", "timeout")
        throttle.log(logging.ERROR, "other", "something else")
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 3 + 1 + 1
    assert "997 more like it" in lines[3] and lines[4] == "something else"


def test_a_tick_that_keeps_failing_without_a_handler_is_rate_limited(caplog):
    async def step(k):
        raise RuntimeError("the same bug every tick")

    loop = ControlLoop(step, FastClock(), 0.01)
    with caplog.at_level(logging.INFO, logger="antiswing.daemon.loop"):
        asyncio.run(loop.run(max_ticks=1000))
    assert loop.errors == 1000 and loop.tick == 1000
    assert len(caplog.records) <= 4
