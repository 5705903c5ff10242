"""Telemetry over a real uvicorn on 127.0.0.1 with real WebSocket clients, in real time."""

import asyncio
import base64
import json
import os
import socket
import time

import msgpack
import pytest
import websockets

from antiswing.daemon.loop import RealClock
from antiswing.daemon.server import BackgroundServer
from antiswing.daemon.telemetry import TelemetryHub
from daemon_harness import TOKEN, make_service

pytestmark = pytest.mark.integration


async def collect(url, seconds, decode=json.loads):
    got = []
    async with websockets.connect(url) as ws:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            got.append(decode(await asyncio.wait_for(ws.recv(), 2)))
    return got


def stall(host, port, path):
    """A WebSocket client that completes the handshake and then never reads (tiny buffer)."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((host, port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall((f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                  f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                  "Sec-WebSocket-Version: 13\r\n\r\n").encode())
    assert b" 101 " in sock.recv(1024)
    return sock


def rate_and_gaps(frames):
    seqs = [f["seq"] for f in frames if "seq" in f]
    gaps = sum(b - a - 1 for a, b in zip(seqs, seqs[1:]))
    return seqs, gaps


def test_full_rate_and_lower_rate_clients_with_a_stalled_one(tmp_path):
    service = make_service(tmp_path, clock=RealClock())
    with BackgroundServer(service, TOKEN) as server:
        ws_url = server.url.replace("http", "ws") + "/api/telemetry"

        async def clients():
            alone = await collect(ws_url, 1.5)
            stalled = [stall(server.host, server.port, "/api/telemetry?queue=20")
                       for _ in range(3)]
            together = await asyncio.gather(
                collect(ws_url, 1.5), collect(ws_url, 1.5),
                collect(ws_url + "?rate=10&format=msgpack", 1.5, msgpack.unpackb))
            status = json.loads(await asyncio.to_thread(lambda: __import__("httpx").get(
                server.url + "/api/status").text))
            for sock in stalled:
                sock.close()
            return alone, together, status

        alone, (a, b, tenth), status = asyncio.run(clients())

    for got in (alone, a, b):
        seqs, gaps = rate_and_gaps(got)
        assert gaps == 0                       # every tick, in order
        assert 100 <= len(seqs) <= 165         # 1.5 s at 100 Hz, with slack for a shared machine
    seqs, gaps = rate_and_gaps(tenth)
    assert all((s2 - s1) == 10 for s1, s2 in zip(seqs, seqs[1:])) and 9 <= len(seqs) <= 17
    assert status["telemetry"]["clients"] == 3     # the stalled ones, still subscribed


@pytest.mark.slow
def test_stalled_client_drops_its_oldest_frames_while_another_keeps_full_rate(tmp_path):
    service = make_service(tmp_path, clock=RealClock())
    with BackgroundServer(service, TOKEN) as server:
        ws_url = server.url.replace("http", "ws") + "/api/telemetry"
        sock = stall(server.host, server.port, "/api/telemetry?queue=20")

        async def watch():
            got, start = [], time.monotonic()
            async with websockets.connect(ws_url) as ws:
                while not service.telemetry.describe()["dropped"]:
                    got.append(json.loads(await asyncio.wait_for(ws.recv(), 2)))
                    assert time.monotonic() - start < 25, "the stalled client never dropped"
                for _ in range(100):
                    got.append(json.loads(await asyncio.wait_for(ws.recv(), 2)))
            return got, time.monotonic() - start

        got, elapsed = asyncio.run(watch())
        sock.setblocking(False)
        received = b""
        try:
            while True:
                received += sock.recv(1 << 20)
        except BlockingIOError:
            pass
        sock.close()
    seqs, gaps = rate_and_gaps(got)
    assert gaps == 0 and len(seqs) >= 0.8 * 100 * elapsed
    assert service.telemetry.frames > len(seqs)


@pytest.mark.parametrize("query, named", [
    ("rate=1e-300", "rate"),          # accepted once, and then waited for tick 1e302
    ("rate=0", "rate"),
    ("rate=nan", "rate"),
    ("rate=101", "rate"),
    ("rate=fast", "rate"),
    ("queue=0", "queue"),
    ("queue=many", "queue"),
    ("format=xml", "format"),
])
def test_bad_stream_parameter_closes_with_a_reason_naming_it(tmp_path, query, named):
    service = make_service(tmp_path, clock=RealClock())
    with BackgroundServer(service, TOKEN) as server:
        url = server.url.replace("http", "ws") + "/api/telemetry?" + query

        async def connect():
            async with websockets.connect(url) as ws:
                with pytest.raises(websockets.ConnectionClosed) as closed:
                    await asyncio.wait_for(ws.recv(), 5)
                return closed.value.rcvd

        received = asyncio.run(connect())
    assert received.code == 1008 and received.reason.startswith(named)


def test_slowest_rate_is_a_frame_every_ten_seconds():
    hub = TelemetryHub(rate_hz=100.0)
    assert hub.subscribe(0.1).every == 1000 and hub.subscribe(100.0).every == 1
    with pytest.raises(ValueError, match="rate must be in \\[0.1, 100\\] Hz"):
        hub.subscribe(0.09)


def test_messages_from_a_client_are_ignored_without_a_traceback(tmp_path, caplog):
    """A binary message made receive_text() raise: one 49-line traceback per message, from
    anyone who may connect. Whatever a client sends is now ignored and it keeps its stream."""
    service = make_service(tmp_path, clock=RealClock())
    with BackgroundServer(service, TOKEN) as server:
        url = server.url.replace("http", "ws") + "/api/telemetry?rate=50"

        async def chatty():
            async with websockets.connect(url) as ws:
                for message in (b"\x00\xff binary", "text", b""):
                    await ws.send(message)
                return [json.loads(await asyncio.wait_for(ws.recv(), 2)) for _ in range(10)]

        with caplog.at_level("ERROR"):
            frames = asyncio.run(chatty())
    assert len(frames) == 10 and all("seq" in f for f in frames)
    assert not [r for r in caplog.records if r.levelname == "ERROR"], caplog.text


def test_a_client_that_takes_nothing_for_long_is_cut_off_and_its_subscription_ends(
        tmp_path, monkeypatch):
    """uvicorn's keep-alive closed such a client only behind its unsent frames, which it never
    read: the subscription stayed for good (counted in status, its frames encoded and dropped)."""
    from antiswing.daemon import app as app_module

    monkeypatch.setattr(app_module, "STALLED_SEND_S", 1.0)
    service = make_service(tmp_path, clock=RealClock())
    with BackgroundServer(service, TOKEN) as server:
        sock = stall(server.host, server.port, "/api/telemetry?queue=20")
        deadline = time.monotonic() + 15
        seen = 0
        while time.monotonic() < deadline:
            clients = service.telemetry.describe()["clients"]
            seen = max(seen, clients)
            if seen and clients == 0:
                break
            time.sleep(0.1)
        left = service.telemetry.describe()["clients"]
        sock.close()
    assert seen == 1 and left == 0
