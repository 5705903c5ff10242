"""No zombie runs: every command that takes the crane off a run's motion ends the run, aborted
with its reason; the others are refused and leave the run to finish."""

import asyncio
import json

import pytest

from daemon_harness import AUTH, api, make_service, ticks, until
from run_checks import check_bookkeeping

MANEUVER = {"kind": "translate", "x_m": 0.4}


def run(coro):
    return asyncio.run(coro)


async def start_maneuver(service, client):
    await client.post("/api/driver/enable", headers=AUTH)
    response = await client.post("/api/maneuver", headers=AUTH, json=MANEUVER)
    assert response.status_code == 200, response.text
    await until(lambda: service.last_reference is not None
                and service.last_reference.x_dot > 0.1, service)
    return response.json()


ENDING = [
    ("post", "/api/reset", None, "reset during the run"),
    ("post", "/api/driver/enable", None, "enabled again"),
    ("post", "/api/driver/disable", None, "drives disabled"),
    ("post", "/api/estop", {"kind": "protective", "reason": "r"}, "protective stop"),
    ("post", "/api/estop", {"kind": "emergency", "reason": "r"}, "emergency stop"),
]


@pytest.mark.parametrize("method, path, body, reason", ENDING)
def test_a_command_that_replaces_the_runs_motion_ends_the_run(tmp_path, method, path, body,
                                                              reason):
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            started = await start_maneuver(service, client)
            answer = await getattr(client, method)(path, headers=AUTH, json=body)
            await ticks(service, 2)
            check_bookkeeping(service)
            last = service.runs.find(started["id"]).describe()
            # the crane is free for the next maneuver once the stop (if any) is cleared
            await client.post("/api/reset", headers=AUTH)
            await client.post("/api/driver/enable", headers=AUTH)
            await ticks(service, 300)
            again = await client.post("/api/maneuver", headers=AUTH,
                                      json={"kind": "translate", "x_m": -0.1})
            check_bookkeeping(service)
            return started, answer, last, again

    started, answer, last, again = run(scenario())
    assert answer.status_code == 200, answer.text
    assert last["status"] == "aborted" and reason in last["reason"]
    service.recorder.wait()
    sidecar = json.loads((tmp_path / f"{started['recording']}.json").read_text())
    assert reason in sidecar["recording"]["error"]
    assert again.status_code == 200, again.text


REFUSED = [
    ("put", "/api/controller", {"name": "pd", "params": {}}),
    ("put", "/api/crane", {"cable_length_m": 0.8}),
    ("post", "/api/jog", {"x_dot": 0.1}),
    ("post", "/api/maneuver", {"kind": "translate", "x_m": 0.1}),
    ("post", "/api/identify", {"axes": ["gamma"], "duration_s": 2.0}),
    ("post", "/api/recordings", {"name": "manual"}),
    ("post", "/api/recordings/stop", None),
]


@pytest.mark.parametrize("method, path, body", REFUSED)
def test_a_command_that_would_replace_the_runs_motion_is_refused(tmp_path, method, path, body):
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            started = await start_maneuver(service, client)
            answer = await getattr(client, method)(path, headers=AUTH, json=body)
            check_bookkeeping(service)
            await until(lambda: service.runs.active is None, service)
            return started, answer, service.runs.find(started["id"]).describe()

    started, answer, last = run(scenario())
    assert answer.status_code == 409, answer.text
    assert last["status"] == "done"


def test_a_lost_link_and_a_crashed_tick_end_the_run(tmp_path):
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            first = await start_maneuver(service, client)
            service.driver.cut_link()
            await ticks(service, 3)
            check_bookkeeping(service)
            await client.post("/api/reset", headers=AUTH)
            second = await start_maneuver(service, client)

            class Broken:
                def reset(self):
                    pass

                def update(self, t, measurement, reference):
                    raise ArithmeticError("controller bug")

            service.controller = Broken()
            await ticks(service, 3)
            check_bookkeeping(service)
            return [service.runs.find(r["id"]).describe() for r in (first, second)]

    first, second = run(scenario())
    assert first["status"] == "aborted" and "link lost" in first["reason"]
    assert second["status"] == "aborted" and "controller bug" in second["reason"]
