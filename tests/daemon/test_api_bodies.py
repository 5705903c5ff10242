"""Request bodies and refusals: bounded before they are read, read only after the token, every
refusal in the {"error", "field"} format, client text kept to one log line."""

import asyncio
import json
import logging

import httpx
import pytest

from antiswing.daemon.app import create_app
from antiswing.daemon.bodylimit import MAX_BODY_BYTES
from antiswing.daemon.loop import RealClock
from antiswing.daemon.server import BackgroundServer
from daemon_harness import AUTH, TOKEN, api, make_service, ticks

CHUNK = 1 << 16
JSON = {"content-type": "application/json"}


class Chunks:
    """A body sent in 64 KiB pieces (chunked, no Content-Length) that counts what was read."""

    def __init__(self, total: int) -> None:
        self.total, self.sent = total, 0

    async def __aiter__(self):
        while self.sent * CHUNK < self.total:
            self.sent += 1
            yield b"[" * CHUNK


def run(coro):
    return asyncio.run(coro)


def assert_refusal(response, status, field=...):
    """The project's refusal: status, {"error": why, "field": what (checked when given)}."""
    assert response.status_code == status, response.text
    body = response.json()
    assert isinstance(body["error"], str) and body["error"] and "field" in body, body
    assert field is ... or body["field"] == field, body
    return body


@pytest.mark.parametrize("method, path, headers", [
    ("POST", "/api/lease", {}),                        # a token route, no token
    ("POST", "/api/maneuver", {}),
    ("PUT", "/api/controller", AUTH),
    ("POST", "/api/recordings", AUTH),
])
def test_body_declared_over_the_bound_is_refused_unread(tmp_path, method, path, headers):
    service = make_service(tmp_path)
    body = Chunks(10_000_000)

    async def scenario():
        async with api(service) as client:
            return await client.request(method, path, content=body, headers={
                **headers, **JSON, "content-length": str(body.total)})

    response = run(scenario())
    refusal = assert_refusal(response, 413, field=None)
    assert "Content-Length 10000000" in refusal["error"] and str(MAX_BODY_BYTES) in refusal["error"]
    assert response.headers["connection"] == "close"
    assert body.sent == 0                              # not one byte read


def test_chunked_body_over_the_bound_is_refused_once_past_it(tmp_path):
    service = make_service(tmp_path)
    body = Chunks(10_000_000)

    async def scenario():
        async with api(service) as client:
            return await client.post("/api/maneuver", content=body, headers={**AUTH, **JSON})

    refusal = assert_refusal(run(scenario()), 413)
    assert "bytes arrived" in refusal["error"]
    assert body.sent == 1                               # the first 64 KiB passed the bound


@pytest.mark.parametrize("path", ["/api/maneuver", "/api/lease", "/api/jog",
                                  "/api/recordings/any/model/fit", "/api/recordings/any/friction"])
def test_token_route_without_token_answers_401_before_reading_the_body(tmp_path, path):
    service = make_service(tmp_path)
    body = Chunks(10_000_000)

    async def scenario():
        async with api(service) as client:
            missing = await client.post(path, content=body, headers=JSON)
            wrong = await client.post(path, content=b"{not json", headers={
                **JSON, "authorization": "Bearer wrong"})
            return missing, wrong

    missing, wrong = run(scenario())
    assert_refusal(missing, 401)
    assert_refusal(wrong, 403, field="Authorization")   # the token first, the body after
    assert body.sent == 0


@pytest.mark.parametrize("declared", [True, False])
def test_estop_with_an_oversized_body_still_latches_an_emergency_stop(tmp_path, declared):
    service = make_service(tmp_path)
    body = Chunks(10_000_000)
    headers = {**JSON, "content-length": str(body.total)} if declared else JSON

    async def scenario():
        async with api(service) as client:
            response = await client.post("/api/estop", content=body, headers=headers)
            await ticks(service, 2)
            return response, (await client.get("/api/status")).json()

    response, status = run(scenario())
    assert response.status_code == 200, response.text
    assert response.json()["latched"] and response.json()["kind"] == "emergency"
    assert str(MAX_BODY_BYTES) in response.json()["note"]
    assert status["mode"] == "emergency_stop" and status["output"]["u_x"] == 0
    assert body.sent <= 1


def test_a_body_of_many_bad_keys_gets_a_bounded_error_body(tmp_path):
    service = make_service(tmp_path)
    keys = {f"k{i}": i for i in range(1500)}           # 16 KiB of unknown keys
    raw = json.dumps({"kind": "translate", "x_m": 0.1, **keys}).encode()[:MAX_BODY_BYTES - 2]
    raw = raw[:raw.rfind(b",")] + b"}"

    async def scenario():
        async with api(service) as client:
            return await client.post("/api/maneuver", content=raw, headers={**AUTH, **JSON})

    response = run(scenario())
    refusal = assert_refusal(response, 422, field="k0")
    assert len(refusal["detail"]) == 10 and refusal["more_errors"] > 1000
    assert len(response.content) < 2000


UNREADABLE = [
    pytest.param(b'{"kind": "translate", "x_m": 0.1\xff\xfe}', id="invalid-utf8"),
    pytest.param(b'{"client": "\xc3\x28"}', id="invalid-utf8-in-string"),
    pytest.param(b"[" * 5000 + b"]" * 5000, id="deep-nesting"),
    pytest.param(b'{"a":' * 2500 + b"1" + b"}" * 2500, id="deep-objects"),
    pytest.param(bytes(range(256)), id="binary"),
    pytest.param(b'{"x_m": ' + b"9" * 5000 + b"}", id="integer-of-5000-digits"),
    pytest.param(b"", id="empty"),
    pytest.param(b"\x00", id="nul"),
]


@pytest.mark.parametrize("raw", UNREADABLE)
@pytest.mark.parametrize("method, path", [("POST", "/api/maneuver"), ("POST", "/api/lease"),
                                          ("PUT", "/api/controller"), ("POST", "/api/jog")])
def test_unreadable_bodies_are_refused_in_the_format(tmp_path, method, path, raw):
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            return await client.request(method, path, content=raw, headers={**AUTH, **JSON})

    refusal = assert_refusal(run(scenario()), 422, field=None)
    assert refusal["error"].startswith("body: ")


@pytest.mark.parametrize("raw", UNREADABLE)
def test_estop_with_an_unreadable_body_still_stops(tmp_path, raw):
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            return await client.post("/api/estop", content=raw, headers=JSON)

    response = run(scenario())
    assert response.status_code == 200 and response.json()["latched"], response.text


def test_router_refusals_are_in_the_format(tmp_path):
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            return await client.get("/api/nowhere"), await client.delete("/api/status")

    missing, method = run(scenario())
    assert_refusal(missing, 404)
    assert_refusal(method, 405)
    assert "GET" in method.headers["allow"]


FORGED = "x\nERROR antiswing.daemon: FORGED\x00\r\u2028"


def test_client_text_cannot_forge_log_lines_or_carry_nul(tmp_path, caplog):
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            stop = await client.post("/api/estop", json={"kind": "protective", "reason": FORGED})
            lease = await client.post("/api/lease", headers=AUTH, json={"client": FORGED})
            other = await client.post("/api/driver/enable", headers=AUTH)
            return stop, lease, other, (await client.get("/api/status")).json()

    with caplog.at_level(logging.INFO, logger="antiswing"):
        stop, lease, other, status = run(scenario())
    escaped = "x\\nERROR antiswing.daemon: FORGED\\x00\\r\\u2028"
    assert stop.json()["reason"] == escaped and status["stop"]["reason"] == escaped
    assert lease.json()["client"] == escaped and status["lease"]["client"] == escaped
    holder = other.json()["error"]                                  # the 409 naming the holder
    assert "FORGED" in holder and not any(c in holder for c in "\n\r\x00\u2028")
    messages = [record.getMessage() for record in caplog.records]
    assert any(escaped in m for m in messages)
    assert not any(c in m for m in messages for c in "\n\r\x00\u2028")


def test_overlong_client_text_is_refused_naming_the_field(tmp_path):
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            return await client.post("/api/lease", headers=AUTH, json={"client": "a" * 81})

    assert_refusal(run(scenario()), 422, field="client")


def test_workbench_refusals_name_the_field_and_no_server_path(tmp_path):
    service = make_service(tmp_path)
    (tmp_path / "bad.csv").write_text("garbage\n1,2\n")

    async def scenario():
        async with api(service) as client:
            effect = await client.post("/api/recordings/bad/model/compare", headers=AUTH,
                                       json={"model": "wobble"})
            data = await client.post("/api/recordings/bad/friction", headers=AUTH)
            sidecar = await client.get("/api/recordings/bad/sidecar")
            return effect, data, sidecar

    effect, data, sidecar = run(scenario())
    assert "wobble" in assert_refusal(effect, 422, field="model")["error"]
    assert assert_refusal(data, 422, field="name")["error"].startswith("recording bad")
    assert "sidecar" in assert_refusal(sidecar, 404)["error"]
    for response in (effect, data, sidecar):
        assert str(tmp_path) not in response.text and "/" not in response.json()["error"]


@pytest.mark.integration
def test_ten_megabyte_bodies_over_a_real_server(tmp_path):
    service = make_service(tmp_path, clock=RealClock())
    big = json.dumps({f"k{i}": i for i in range(700_000)}).encode()

    def chunked():
        for at in range(0, len(big), CHUNK):
            yield big[at:at + CHUNK]

    with BackgroundServer(service, TOKEN) as server, httpx.Client(base_url=server.url,
                                                                  timeout=30) as client:
        declared = client.post("/api/lease", content=big, headers=JSON)
        anonymous = client.post("/api/maneuver", content=chunked(), headers=JSON)
        with_token = client.put("/api/controller", content=chunked(), headers={**AUTH, **JSON})
        stop = client.post("/api/estop", content=big, headers=JSON)
        status = client.get("/api/status").json()
    assert_refusal(declared, 413)
    assert_refusal(anonymous, 401)
    assert_refusal(with_token, 413)
    assert stop.status_code == 200 and status["stop"]["latched"]
    assert max(len(r.content) for r in (declared, anonymous, with_token, stop)) < 1000


def test_an_internal_error_is_answered_in_the_format_too(tmp_path):
    service = make_service(tmp_path)

    def broken():
        raise ZeroDivisionError("a bug")

    service.describe_controller = broken
    transport = httpx.ASGITransport(app=create_app(service, TOKEN), raise_app_exceptions=False)

    async def scenario():
        async with httpx.AsyncClient(transport=transport, base_url="http://daemon") as client:
            return await client.get("/api/controller")

    refusal = assert_refusal(run(scenario()), 500, field=None)
    assert "ZeroDivisionError" in refusal["error"] and "a bug" not in refusal["error"]


def test_a_response_before_the_body_was_read_closes_the_connection(tmp_path):
    """A 401 that never looked at a chunked body: the server must not parse the rest of it to
    keep the connection; an ordinary request keeps it."""
    service = make_service(tmp_path)

    async def scenario():
        async with api(service) as client:
            unread = await client.post("/api/maneuver", content=Chunks(10_000_000), headers=JSON)
            read = await client.post("/api/jog", headers=AUTH, json={"x_dot": 0.0})
            return unread, read

    unread, read = run(scenario())
    assert unread.status_code == 401 and unread.headers["connection"] == "close"
    assert read.status_code in (200, 409) and "connection" not in read.headers


def test_a_client_that_leaves_mid_body_is_no_server_error(tmp_path):
    service = make_service(tmp_path)
    messages = [{"type": "http.request", "body": b'{"kind": ', "more_body": True},
                {"type": "http.disconnect"}]
    sent = []

    async def receive():
        return messages.pop(0)

    async def send(message):
        sent.append(message)

    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST",
             "scheme": "http", "path": "/api/maneuver", "raw_path": b"/api/maneuver",
             "query_string": b"", "root_path": "", "server": ("daemon", 80),
             "client": ("127.0.0.1", 1),
             "headers": [(b"authorization", AUTH["Authorization"].encode()),
                         (b"transfer-encoding", b"chunked")]}

    async def scenario():
        async with api(service):
            await create_app(service, TOKEN)(scope, receive, send)

    run(scenario())
    assert sent[0]["status"] == 422


def test_server_paths_go_but_the_apis_own_routes_stay(tmp_path):
    from antiswing.daemon.refusals import public

    assert public(f"cannot read {tmp_path}/run.csv: no", tmp_path) == "cannot read recording run: no"
    assert public("cannot read /etc/antiswing/crane.json", tmp_path) == "cannot read crane.json"
    assert public("stop latched; POST /api/reset first", tmp_path) == \
        "stop latched; POST /api/reset first"
