"""Property-based sequences of commands on the running daemon: crane changes during runs, and
two clients whose commands interleave. No sequence may get a server error (5xx), and the run
bookkeeping stays consistent after every command (a running run is the one the crane follows
and the one being recorded; nothing else is "running")."""

import asyncio

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from daemon_harness import AUTH, api, make_service, ticks
from test_runs_end import check_bookkeeping

pytestmark = pytest.mark.slow

ACTIONS = st.one_of(
    st.tuples(st.just("maneuver"), st.floats(-0.7, 0.7)),
    st.tuples(st.just("crane"), st.one_of(st.none(), st.floats(0.3, 2.0)),
              st.one_of(st.none(), st.floats(0.05, 5.0), st.just(1.0e4))),
    st.tuples(st.just("ticks"), st.integers(1, 400)),
    st.tuples(st.just("estop"), st.sampled_from(["emergency", "protective"])),
    st.tuples(st.just("reset")),
    st.tuples(st.just("enable")),
    st.tuples(st.just("disable")),
    st.tuples(st.just("jog"), st.floats(-0.5, 0.5)),
    st.tuples(st.just("controller"), st.floats(20.0, 200.0)),
    st.tuples(st.just("identify"), st.floats(1.0, 4.0)),
)

FUZZ = settings(max_examples=12, deadline=None, derandomize=True,
                suppress_health_check=list(HealthCheck))


async def perform(client, service, action) -> int | None:
    """Send one action; the HTTP status (None for waiting)."""
    kind, *args = action
    if kind == "ticks":
        await ticks(service, args[0])
        return None
    if kind == "maneuver":
        r = await client.post("/api/maneuver", headers=AUTH,
                              json={"kind": "translate", "x_m": args[0]})
    elif kind == "crane":
        body = {k: v for k, v in zip(("cable_length_m", "load_mass_kg"), args) if v is not None}
        r = await client.put("/api/crane", headers=AUTH, json=body or {"cable_length_m": 0.9})
    elif kind == "estop":
        r = await client.post("/api/estop", json={"kind": args[0], "reason": "fuzz"})
    elif kind in ("reset", "enable", "disable"):
        path = "/api/reset" if kind == "reset" else f"/api/driver/{kind}"
        r = await client.post(path, headers=AUTH)
    elif kind == "jog":
        r = await client.post("/api/jog", headers=AUTH, json={"x_dot": args[0], "hold_s": 0.5})
    elif kind == "controller":
        r = await client.put("/api/controller", headers=AUTH,
                             json={"name": "pd", "params": {"kp": args[0]}})
    else:
        r = await client.post("/api/identify", headers=AUTH,
                              json={"axes": ["gamma"], "duration_s": args[0]})
    assert r.status_code < 500, (action, r.status_code, r.text)
    return r.status_code


@FUZZ
@given(st.lists(ACTIONS, min_size=1, max_size=10))
def test_crane_changes_during_runs_never_break_the_daemon(tmp_path_factory, actions):
    service = make_service(tmp_path_factory.mktemp("fuzz"), start={"x": 0.6})

    async def scenario():
        async with api(service) as client:
            await client.post("/api/driver/enable", headers=AUTH)
            await client.post("/api/maneuver", headers=AUTH,
                              json={"kind": "translate", "x_m": 0.3})
            for action in actions:
                await perform(client, service, action)
                check_bookkeeping(service)
            status = await client.get("/api/status")
            assert status.status_code == 200
            return service.loop.errors

    assert asyncio.run(scenario()) == 0


@FUZZ
@given(st.lists(ACTIONS, min_size=1, max_size=8), st.lists(ACTIONS, min_size=1, max_size=8))
def test_two_clients_interleaving_keep_the_bookkeeping_consistent(tmp_path_factory, first,
                                                                   second):
    service = make_service(tmp_path_factory.mktemp("fuzz2"), start={"x": 0.6})

    async def client_sequence(client, actions):
        for action in actions:
            await perform(client, service, action)
            check_bookkeeping(service)

    async def scenario():
        async with api(service) as alice, api_client(service) as bob:
            await alice.post("/api/driver/enable", headers=AUTH)
            await asyncio.gather(client_sequence(alice, first), client_sequence(bob, second))
            await ticks(service, 10)
            check_bookkeeping(service)
            return service.loop.errors

    assert asyncio.run(scenario()) == 0


def api_client(service):
    """A second HTTP client on the same running service (its own connection pool)."""
    import httpx

    from antiswing.daemon.app import create_app
    from daemon_harness import TOKEN

    transport = httpx.ASGITransport(app=create_app(service, TOKEN))
    return httpx.AsyncClient(transport=transport, base_url="http://daemon")
