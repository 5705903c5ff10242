"""Safety: latched stops, limits, and the safe state on every failure path."""

import asyncio
import json
import math

import pytest

from antiswing.config import Limits, config_from_dict, default_config
from antiswing.daemon.safety import Safety, StopKind
from antiswing.drivers.base import DriverState, Sample, Status
from antiswing.errors import InfeasibleError, SafetyError
from antiswing.sim import layout as ix
from daemon_harness import AUTH, api, frames, make_service, running, ticks, until


def run(coro):
    return asyncio.run(coro)


def sample(x=0.5, gamma=0.0, phi=0.0, theta=0.0):
    return Sample(0.0, x, gamma, phi, theta, 0.9, Status.LINK_OK)


def test_stops_latch_and_emergency_overrides_protective():
    safety = Safety(Limits())
    assert safety.trip(StopKind.PROTECTIVE, "swing")
    assert not safety.trip(StopKind.PROTECTIVE, "again")
    assert safety.trip(StopKind.EMERGENCY, "button")
    assert not safety.trip(StopKind.PROTECTIVE, "weaker")
    assert safety.kind is StopKind.EMERGENCY and safety.reason == "button"
    with pytest.raises(SafetyError, match="emergency stop latched \\(button\\)"):
        safety.require_clear("jog")
    safety.reset()
    safety.require_clear("jog")


def test_limit_violation_is_edge_triggered_with_a_margin():
    safety = Safety(Limits(x_max_m=1.2), margin_x_m=0.02)
    assert safety.violation(sample(x=1.21)) is None          # inside the trip margin
    kind, reason = safety.violation(sample(x=1.25))
    assert kind is StopKind.EMERGENCY and "x = 1.2500" in reason
    assert safety.violation(sample(x=1.26)) is None          # still outside: no new trip
    assert safety.violation(sample(x=1.0)) is None
    assert safety.violation(sample(phi=0.6))[0] is StopKind.PROTECTIVE
    assert safety.violation(sample(theta=float("nan")))[0] is StopKind.EMERGENCY


def test_output_guard_and_travel_check():
    safety = Safety(Limits(x_min_m=0.05, x_max_m=1.2))
    assert safety.guard_output(sample(x=1.2), 3.0, 1.0) == (0.0, 1.0)
    assert safety.guard_output(sample(x=1.2), -3.0, 1.0) == (-3.0, 1.0)   # back inside is fine
    assert safety.guard_output(sample(x=0.04), -3.0, 0.0) == (0.0, 0.0)
    with pytest.raises(InfeasibleError, match="x_m: .*1.3000"):
        safety.check_travel(0.3, 1.3, 0.0, 0.0)


async def moving(service, client):
    await client.post("/api/driver/enable", headers=AUTH)
    response = await client.post("/api/maneuver", headers=AUTH,
                                 json={"kind": "translate", "x_m": 0.6})
    assert response.status_code == 200, response.text
    await until(lambda: service.last_reference.x_dot > 0.2, service)
    return response.json()["recording"]


def test_estop_during_a_maneuver_zeroes_the_output_at_the_next_tick(tmp_path):
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            name = await moving(service, client)
            sub = service.telemetry.subscribe(maxlen=10_000)
            await ticks(service, 3)
            last_seq = service.seq
            service.stop_now(StopKind.EMERGENCY, "test")
            await ticks(service, 200)
            refused = await client.post("/api/jog", headers=AUTH, json={"x_dot": 0.1})
            return name, frames(sub), last_seq, refused, service.driver.true_state

    name, got, last_seq, refused, state = run(scenario())
    by_seq = {f["seq"]: f for f in got}
    assert by_seq[last_seq]["u_x"] != 0.0 and by_seq[last_seq]["stop"] is None
    after = [f for f in got if f["seq"] > last_seq]
    assert after[0]["seq"] == last_seq + 1
    assert all(f["u_x"] == 0.0 and f["u_gamma"] == 0.0 for f in after)
    assert all(f["stop"] == "emergency" and f["mode"] == "emergency_stop" for f in after)
    assert state[ix.VX_APPLIED] == 0.0                     # the plant really gets no drive
    assert refused.status_code == 409
    sidecar = json.loads((tmp_path / f"{name}.json").read_text())
    assert "emergency stop" in sidecar["recording"]["error"]


def test_protective_stop_decelerates_and_holds(tmp_path):
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            await moving(service, client)
            response = await client.post("/api/estop", json={"kind": "protective"})
            sub = service.telemetry.subscribe(maxlen=10_000)
            await ticks(service, 300)
            return response, frames(sub), service.driver.state

    response, got, state = run(scenario())
    assert response.json()["kind"] == "protective"
    assert state is DriverState.ENABLED                      # held under control, not dropped
    assert all(f["mode"] == "protective_stop" for f in got)
    speeds = [abs(f["x_ref_dot"]) for f in got]
    # 0.5 * Kmx * Vmax = 5 m/s² brings any speed of this move to rest well within 0.2 s
    assert speeds[0] > 0 and max(speeds[20:]) == 0.0
    assert max(f["x"] for f in got[100:]) - min(f["x"] for f in got[100:]) < 0.005


def test_lost_driver_link_means_emergency_stop_and_aborted_run(tmp_path):
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            name = await moving(service, client)
            sub = service.telemetry.subscribe(maxlen=1000)
            service.driver.cut_link()
            await ticks(service, 5)
            status = (await client.get("/api/status")).json()
            return name, status, frames(sub)

    name, status, got = run(scenario())
    assert got[-1]["mode"] == "fault" and got[-1]["x"] is None and got[-1]["flags"] == 4
    assert [f["seq"] for f in got] == list(range(got[0]["seq"], got[0]["seq"] + len(got)))
    assert status["mode"] == "fault" and status["driver"]["state"] == "fault"
    assert "link lost" in status["stop"]["reason"]
    assert status["run"]["last"]["status"] == "aborted"
    assert "link lost" in json.loads((tmp_path / f"{name}.json").read_text())["recording"]["error"]


def test_exception_in_the_loop_puts_the_crane_in_safe_state(tmp_path):
    service = make_service(tmp_path)

    class Broken:
        def reset(self):
            pass

        def update(self, t, measurement, reference):
            raise ZeroDivisionError("controller bug")

    async def scenario():
        async with api(service) as client:
            await client.post("/api/driver/enable", headers=AUTH)
            await ticks(service, 5)
            service.controller = Broken()
            await ticks(service, 5)
            return (await client.get("/api/status")).json()

    status = run(scenario())
    assert status["mode"] == "fault" and "controller bug" in status["stop"]["reason"]
    assert "ZeroDivisionError" in status["fault"]["reason"]
    assert status["driver"]["state"] == "open" and status["loop"]["errors"] == 1


@pytest.mark.parametrize("start, kind", [({"x": 1.25}, "emergency"),
                                         ({"x": 0.5, "phi": 0.6}, "protective")])
def test_measured_state_outside_the_limits_stops_the_crane(tmp_path, start, kind):
    service = make_service(tmp_path, start=start)

    async def scenario():
        async with api(service) as client:
            await client.post("/api/driver/enable", headers=AUTH)
            await ticks(service, 3)
            return (await client.get("/api/status")).json()

    assert run(scenario())["stop"]["kind"] == kind


def test_shutdown_leaves_the_driver_safe_and_the_recording_closed(tmp_path):
    service = make_service(tmp_path)

    async def scenario():
        async with running(service):
            await service.call(service.cmd_enable)
            name = (await service.call(service.cmd_maneuver,
                                       {"kind": "translate", "x_m": 0.5}))["recording"]
            await ticks(service, 50)
        return name

    name = run(scenario())
    assert service.driver.state is DriverState.CLOSED
    sidecar = json.loads((tmp_path / f"{name}.json").read_text())
    assert sidecar["recording"]["error"] == "daemon shut down"
    assert sidecar["recording"]["rows"] > 40


@pytest.mark.parametrize("body", ['{"kind": "panic"}', "not json", '{"reason": 5}', ""])
def test_estop_with_an_unreadable_body_still_stops_the_crane(tmp_path, body):
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            return await client.post("/api/estop", content=body,
                                     headers={"content-type": "application/json"})

    response = run(scenario())
    assert response.status_code == 200 and response.json()["latched"]
    assert response.json()["kind"] == "emergency"
    assert (response.json()["note"] is None) == (body == "")


# --- stopping distance ------------------------------------------------------------------------
def moving_safety(v, x_end, a=5.0, n=20, dt=0.01, limits=None):
    """A Safety fed `n` samples of a trolley at constant speed v arriving at x_end."""
    safety = Safety(limits or Limits(x_min_m=0.05, x_max_m=1.2), stop_decel=(a, 1.0))
    found = None
    for k in range(n):
        t = k * dt
        x = x_end - v * (n - 1 - k) * dt
        found = safety.violation(Sample(t, x, 0.0, 0.0, 0.0, 0.9, Status.LINK_OK)) or found
    return safety, found, Sample((n - 1) * dt, x_end, 0.0, 0.0, 0.0, 0.9, Status.LINK_OK)


def test_stop_point_is_the_kinematic_stopping_distance():
    safety, found, last = moving_safety(v=2.0, x_end=0.6)
    stop_x, _ = safety.stop_points(last)
    assert stop_x == pytest.approx(0.6 + 2.0 ** 2 / (2 * 5.0), abs=1e-3)   # x + v²/(2a)
    assert found is None
    safety, _, last = moving_safety(v=-2.0, x_end=0.6)
    assert safety.stop_points(last)[0] == pytest.approx(0.6 - 0.4, abs=1e-3)


def test_a_trolley_that_cannot_stop_before_the_limit_trips_a_protective_stop():
    # at 2 m/s and 5 m/s² it needs 0.4 m: past x = 0.82 it would stop beyond 1.2 + 0.02
    _, found, _ = moving_safety(v=2.0, x_end=0.85)
    kind, reason = found
    assert kind is StopKind.PROTECTIVE and "cannot stop inside" in reason
    assert "x = 0.8300" in reason and "would stop at 1.229" in reason
    _, found, _ = moving_safety(v=2.0, x_end=0.75)      # stops at 1.15: fine
    assert found is None
    _, found, _ = moving_safety(v=-2.0, x_end=0.5)      # away from x_max, stops at 0.1: fine
    assert found is None


def test_output_guard_does_not_push_toward_a_limit_it_cannot_stop_before():
    safety, _, last = moving_safety(v=2.0, x_end=0.85)
    assert safety.guard_output(last, 4.0, 0.0) == (0.0, 0.0)       # toward x_max: zeroed
    assert safety.guard_output(last, -4.0, 0.0) == (-4.0, 0.0)     # braking: passes
    safety, _, last = moving_safety(v=2.0, x_end=0.75)
    assert safety.guard_output(last, 4.0, 0.0) == (4.0, 0.0)       # it can still stop


def test_the_jib_has_its_stopping_distance_too():
    safety = Safety(Limits(gamma_min_rad=-1.0, gamma_max_rad=1.0), stop_decel=(5.0, 3.0))
    found = None
    for k in range(30):                 # 1.5 rad/s arriving at γ = 0.7: stops at 1.075 rad
        s = Sample(k * 0.01, 0.5, 0.7 - 1.5 * (29 - k) * 0.01, 0.0, 0.0, 0.9, Status.LINK_OK)
        found = safety.violation(s) or found
    assert found[0] is StopKind.PROTECTIVE and "gamma" in found[1]
    assert safety.guard_output(s, 0.0, 2.0) == (0.0, 0.0)


def test_stop_deceleration_comes_from_the_drive_authority():
    from antiswing.config import default_config

    config = default_config()
    crane = config.crane
    safety = Safety.for_config(config)
    assert safety.stop_decel == pytest.approx((0.5 * crane.motor_gain_x * crane.voltage_limit_v,
                                               0.5 * crane.motor_gain_gamma *
                                               crane.voltage_limit_v))
    assert safety.motion.window_s == pytest.approx(crane.swing_period_s)


def test_rest_check_names_what_moves():
    from antiswing.errors import ConflictError

    safety = Safety(Limits(), rest_window_s=1.0)
    with pytest.raises(ConflictError, match="not been measured at rest"):
        safety.require_at_rest("change the crane")
    for k in range(101):                # 1 s hanging still
        safety.violation(Sample(k * 0.01, 0.5, 0.0, 0.001, 0.0, 0.9, Status.LINK_OK))
    safety.require_at_rest("change the crane")
    for k in range(101, 202):           # then a 0.1 rad swing of period 1 s
        t = k * 0.01
        safety.violation(Sample(t, 0.5, 0.0, 0.1 * math.sin(2 * math.pi * t), 0.0, 0.9,
                                Status.LINK_OK))
    with pytest.raises(ConflictError, match="swing amplitude 0.1"):
        safety.require_at_rest("change the crane")


class Pushing:
    """A law gone wrong (like the one redesigned for a 10 t load under a 0.6 kg one): full
    voltage toward x_max whatever the crane does."""

    def reset(self):
        pass

    def update(self, t, measurement, reference):
        return 10.0, 0.0


def runaway(tmp_path, stop_decel=None):
    """Frames of the sim trolley pushed at 10 V from x = 0.3 toward the 1.2 m limit."""
    service = make_service(tmp_path)
    if stop_decel is not None:
        service.safety.stop_decel = stop_decel

    async def scenario():
        async with api(service) as client:
            await client.post("/api/driver/enable", headers=AUTH)
            await ticks(service, 5)
            sub = service.telemetry.subscribe(maxlen=10_000)
            service.controller = Pushing()
            await ticks(service, 400)
            return frames(sub), (await client.get("/api/status")).json()

    return run(scenario())


def test_a_runaway_trolley_is_stopped_pushing_before_the_limit(tmp_path):
    got, status = runaway(tmp_path / "a")
    trip = next(i for i, f in enumerate(got) if f["stop"] == "protective")
    assert "cannot stop inside" in status["stop"]["reason"] or status["stop"]["trips"] >= 2
    # tripped well before the limit, and from that tick on nothing pushed it further out
    assert got[trip]["x"] < 1.2 - 0.1
    assert all(f["u_x"] <= 0.0 for f in got[trip:])
    # the same run with a limit that only trips when crossed (the old soft limit)
    old, _ = runaway(tmp_path / "b", stop_decel=(math.inf, math.inf))
    reached = max(f["x"] for f in got if f["x"] is not None)
    reached_old = max(f["x"] for f in old if f["x"] is not None)
    assert reached < reached_old - 0.2


def test_crane_change_while_the_load_swings_is_refused_and_changes_nothing(tmp_path):
    """Issue: PUT /api/crane {"load_mass_kg": 10000} under a swinging load diverged the plant."""
    service = make_service(tmp_path, start={"x": 0.5, "phi": 0.15})

    async def scenario():
        async with api(service) as client:
            await client.post("/api/driver/enable", headers=AUTH)
            await ticks(service, 300)
            refused = await client.put("/api/crane", headers=AUTH,
                                       json={"load_mass_kg": 10000})
            await ticks(service, 300)
            return refused, (await client.get("/api/status")).json()

    refused, status = run(scenario())
    assert refused.status_code == 409 and "swing amplitude" in refused.json()["error"]
    assert status["crane"]["load_mass_kg"] == 0.6 and status["mode"] == "hold"
    assert status["stop"]["latched"] is False and status["loop"]["errors"] == 0


def test_crane_change_at_rest_or_with_the_drives_off_is_applied(tmp_path):
    service = make_service(tmp_path, start={"x": 0.5, "phi": 0.15})

    async def scenario():
        async with api(service) as client:
            off = await client.put("/api/crane", headers=AUTH, json={"cable_length_m": 0.7})
            await client.post("/api/driver/enable", headers=AUTH)
            during_jog = None
            await ticks(service, 5)
            await client.post("/api/jog", headers=AUTH, json={"x_dot": 0.05, "hold_s": 1.0})
            during_jog = await client.put("/api/crane", headers=AUTH,
                                          json={"cable_length_m": 0.8})
            return off, during_jog

    off, during_jog = run(scenario())
    assert off.status_code == 200 and off.json()["cable_length_m"] == 0.7
    assert during_jog.status_code == 409 and "jog" in during_jog.json()["error"]


def test_after_a_reset_no_move_starts_while_the_swing_is_still_beyond_its_limit(tmp_path):
    """The swing stop is edge-triggered: reset while the load still swings beyond
    swing_max_rad, and nothing would trip again; so a planned move is refused until the swing
    is back inside."""
    data = default_config().to_dict()
    data["limits"] = {"swing_max_rad": 0.05}
    # a swing encoder reading 0.1 rad off: the measured swing stays beyond the limit
    data["effects"] = {"sensor_offset:phi": {"offset": 0.1}}
    service = make_service(tmp_path, config=config_from_dict(data), start={"x": 0.5})

    async def scenario():
        async with api(service) as client:
            await ticks(service, 2)
            latched = service.safety.describe()
            await client.post("/api/reset", headers=AUTH)
            enabled = await client.post("/api/driver/enable", headers=AUTH)
            assert enabled.status_code == 200, enabled.text
            move = await client.post("/api/maneuver", headers=AUTH,
                                     json={"kind": "translate", "x_m": 0.2})
            ident = await client.post("/api/identify", headers=AUTH, json={"axes": ["x"]})
            return latched, move, ident, service.runs.active

    latched, move, ident, active = run(scenario())
    assert latched["kind"] == "protective" and "swing" in latched["reason"]
    for refused in (move, ident):
        assert refused.status_code == 409, refused.text
        assert "beyond swing_max_rad" in refused.json()["error"]
    assert active is None


def test_require_inside_names_the_limit():
    safety = Safety(Limits(x_min_m=0.05, x_max_m=1.2))
    with pytest.raises(SafetyError, match="x = 1.5000 m outside"):
        safety.require_inside(Sample(0.0, 1.5, 0.0, 0.0, 0.0, 0.9, Status(0)), "start a maneuver")
    safety.require_inside(Sample(0.0, 0.5, 0.0, 0.0, 0.0, 0.9, Status(0)), "start a maneuver")
