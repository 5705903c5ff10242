"""Telemetry fan-out: bounded queues, drop counting, decimation, encodings, thread hand-over."""

import asyncio
import json
import threading

import msgpack
import pytest

from antiswing.daemon.telemetry import TelemetryHub, encode


def frame(seq):
    return {"seq": seq, "t": seq * 0.01, "x": 0.5, "x_ref": None}


def test_slow_client_loses_its_oldest_frames_counted_and_others_lose_nothing():
    async def scenario():
        hub = TelemetryHub()
        hub.bind(asyncio.get_running_loop())
        slow, fast = hub.subscribe(maxlen=5), hub.subscribe(maxlen=1000)
        for seq in range(1, 21):
            hub.publish(frame(seq))
        return slow, fast

    slow, fast = asyncio.run(scenario())
    assert [json.loads(f)["seq"] for f in slow.queue] == [16, 17, 18, 19, 20]
    assert slow.dropped == 15
    assert [json.loads(f)["seq"] for f in fast.queue] == list(range(1, 21))
    assert fast.dropped == 0


def test_lower_rate_takes_every_nth_frame_and_msgpack_decodes_to_the_same():
    async def scenario():
        hub = TelemetryHub(rate_hz=100.0)
        hub.bind(asyncio.get_running_loop())
        tenth = hub.subscribe(rate_hz=10.0, fmt="msgpack")
        for seq in range(1, 31):
            hub.publish(frame(seq))
        return [msgpack.unpackb(f) for f in tenth.queue]

    assert asyncio.run(scenario()) == [frame(10), frame(20), frame(30)]


@pytest.mark.parametrize("kwargs, words", [({"rate_hz": 0.0}, "rate"),
                                           ({"rate_hz": 500.0}, "rate"),
                                           ({"rate_hz": float("nan")}, "rate"),
                                           ({"fmt": "xml"}, "format")])
def test_bad_subscription_is_refused(kwargs, words):
    with pytest.raises(ValueError, match=words):
        TelemetryHub().subscribe(**kwargs)


def test_publish_from_another_thread_arrives_in_order():
    async def scenario():
        hub = TelemetryHub()
        hub.bind(asyncio.get_running_loop())
        sub = hub.subscribe(maxlen=1000)
        worker = threading.Thread(target=lambda: [hub.publish(frame(s)) for s in range(1, 101)])
        worker.start()
        received = []
        while len(received) < 100:
            received += await asyncio.wait_for(sub.next_batch(), 5)
        worker.join()
        return [json.loads(f)["seq"] for f in received]

    assert asyncio.run(scenario()) == list(range(1, 101))


def test_json_frames_are_compact_and_refuse_nan():
    assert encode(frame(1), "json") == '{"seq":1,"t":0.01,"x":0.5,"x_ref":null}'
    with pytest.raises(ValueError):
        encode({"x": float("nan")}, "json")
