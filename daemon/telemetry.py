"""Telemetry fan-out: one frame per tick to every WebSocket client, never slowing the tick.

The tick hands its frame over with one call_soon_threadsafe (the control loop runs in its own
thread); everything else happens on the web event loop: the frame is encoded once per format
(not once per client) and appended to each client's bounded queue. A client that cannot keep
up loses its oldest frames, counted, and is told how many; the others never wait for it.
"""

from __future__ import annotations

import asyncio
import collections
import json
import math
import threading
from typing import Any

import msgpack

FORMATS = ("json", "msgpack")
# The slowest stream: a frame every 10 s. Any rate in (0, 0.1) would be a connection that
# (nearly) never sends; 1e-300 Hz was accepted and waited for tick 1e302.
MIN_RATE_HZ = 0.1


def encode(frame: dict[str, Any], fmt: str) -> bytes | str:
    if fmt == "msgpack":
        return msgpack.packb(frame, use_bin_type=True)
    return json.dumps(frame, separators=(",", ":"), allow_nan=False)


class Subscriber:
    """One client's queue: at most `maxlen` frames, the oldest dropped first."""

    def __init__(self, every: int, fmt: str, maxlen: int) -> None:
        self.every, self.fmt = every, fmt
        self.queue: collections.deque = collections.deque(maxlen=maxlen)
        self.ready = asyncio.Event()
        self.dropped = 0
        self.reported_dropped = 0
        self.sent = 0

    def push(self, data) -> None:
        if len(self.queue) == self.queue.maxlen:
            self.dropped += 1
        self.queue.append(data)
        self.ready.set()

    async def next_batch(self) -> list:
        """Every queued frame (waiting for at least one)."""
        while not self.queue:
            self.ready.clear()
            await self.ready.wait()
        batch = list(self.queue)
        self.queue.clear()
        return batch


class TelemetryHub:
    """Subscribers live on one event loop (`bind`); `publish` may be called from any thread."""

    def __init__(self, rate_hz: float = 100.0) -> None:
        self.rate_hz = rate_hz
        self.subscribers: set[Subscriber] = set()
        self.frames = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._loop_thread: int | None = None

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop, self._loop_thread = loop, threading.get_ident()

    def subscribe(self, rate_hz: float | None = None, fmt: str = "json",
                  maxlen: int = 200) -> Subscriber:
        if fmt not in FORMATS:
            raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
        rate = self.rate_hz if rate_hz is None else rate_hz
        if not (math.isfinite(rate) and MIN_RATE_HZ <= rate <= self.rate_hz):
            raise ValueError(f"rate must be in [{MIN_RATE_HZ:g}, {self.rate_hz:g}] Hz, "
                             f"got {rate_hz:g}")
        sub = Subscriber(max(1, round(self.rate_hz / rate)), fmt, maxlen)
        self.subscribers.add(sub)
        return sub

    def unsubscribe(self, sub: Subscriber) -> None:
        self.subscribers.discard(sub)

    def publish(self, frame: dict[str, Any]) -> None:
        loop = self._loop
        if loop is None or not self.subscribers:
            self.frames += 1
            return
        if threading.get_ident() == self._loop_thread:
            self._fanout(frame)
        else:
            try:
                loop.call_soon_threadsafe(self._fanout, frame)
            except RuntimeError:   # the web loop has closed (shutdown): nobody is listening
                self._loop = None

    def _fanout(self, frame: dict[str, Any]) -> None:
        self.frames += 1
        encoded: dict[str, Any] = {}
        seq = frame.get("seq", self.frames)
        for sub in tuple(self.subscribers):
            if seq % sub.every:
                continue
            if sub.fmt not in encoded:
                encoded[sub.fmt] = encode(frame, sub.fmt)
            sub.push(encoded[sub.fmt])

    def describe(self) -> dict:
        subs = tuple(self.subscribers)
        return {"clients": len(subs), "frames": self.frames,
                "dropped": sum(s.dropped for s in subs),
                "per_client": [{"rate_hz": self.rate_hz / s.every, "format": s.fmt,
                                "sent": s.sent, "dropped": s.dropped, "queued": len(s.queue)}
                               for s in subs]}
