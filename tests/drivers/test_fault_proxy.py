"""The fault-injecting proxy itself: it cuts the stream into the frames the decoder would see,
and does to them exactly what its faults say, on real pseudo-terminals."""

import os
import random
import select
import time
import tty

import pytest

from antiswing.drivers import protocol as wire
from antiswing.drivers.fault_proxy import FaultProxy, _Direction, Faults, frame_end
from antiswing.errors import DriverError

REPORT = wire.Report(1, 0x7E7E, 0x7D, 0, 0, 0, 0, 1, 0)   # escapes in the body


def test_frame_end_follows_the_length_field_through_escapes():
    frame = wire.encode(REPORT, seq=0x7E)
    assert len(frame) > 4 + REPORT.LAYOUT.size + 2        # stuffing made it longer
    assert frame_end(frame + b"\x7e\x05") == len(frame)
    assert frame_end(frame[:-1]) is None                   # wait for the rest
    assert frame_end(frame[:6] + frame) == 6               # truncated: ends at the next sync
    assert frame_end(b"\x01\x02\x7e\x03") == 2             # garbage up to the next sync


def direction(**faults):
    return _Direction(Faults(**faults), random.Random(3))


def test_faults_are_applied_per_frame_and_counted():
    frames = [wire.encode(wire.Command(k, -k), seq=k) for k in range(200)]
    lossy = direction(drop=0.1, duplicate=0.1)
    lossy.take(b"".join(frames), now=0.0)
    lossy.release(now=0.0)
    decoder = wire.Decoder()
    got = [f.seq for f in decoder.feed(bytes(lossy.out))]
    stats = lossy.stats
    assert stats.frames == 200 and 5 < stats.dropped < 40 and 5 < stats.duplicated < 40
    assert len(got) == 200 - stats.dropped + stats.duplicated and decoder.errors == 0

    noisy = direction(flip_rate=0.01)
    noisy.take(b"".join(frames), now=0.0)
    noisy.release(now=0.0)
    decoder = wire.Decoder()
    decoded = decoder.feed(bytes(noisy.out))
    assert noisy.stats.corrupted > 10 and decoder.errors >= noisy.stats.corrupted // 2
    assert all(f.message == wire.Command(f.seq, -f.seq) for f in decoded)   # none forged


def test_a_delay_holds_every_frame_in_order():
    late = direction(delay_s=0.005)
    late.take(wire.encode(wire.Poll(), 1) + wire.encode(wire.Poll(), 2), now=1.0)
    assert late.release(now=1.004) == pytest.approx(1.005) and not late.out
    late.release(now=1.005)
    assert [f.seq for f in wire.Decoder().feed(bytes(late.out))] == [1, 2]


def read_for(fd, seconds):
    data, end = b"", time.monotonic() + seconds
    while time.monotonic() < end:
        if select.select([fd], [], [], 0.01)[0]:
            data += os.read(fd, 4096)
    return data


def test_on_ptys_it_forwards_both_ways_and_a_silent_direction_passes_nothing():
    board_master, board_slave = os.openpty()
    tty.setraw(board_slave)
    try:
        with FaultProxy(os.ttyname(board_slave), seed=1) as proxy:
            host = os.open(proxy.device, os.O_RDWR | os.O_NOCTTY)
            tty.setraw(host)
            os.write(host, wire.encode(wire.Hello(), 0))
            assert wire.Decoder().feed(read_for(board_master, 0.1))[0].message == wire.Hello()
            os.write(board_master, wire.encode(REPORT, 9))
            assert wire.Decoder().feed(read_for(host, 0.1))[0].message == REPORT
            proxy.to_host.silent = True
            os.write(board_master, wire.encode(REPORT, 10))
            assert read_for(host, 0.1) == b""
            assert proxy.stats()["to_host"].dropped == 1
            os.close(host)
    finally:
        os.close(board_master)
        os.close(board_slave)


def test_a_hang_up_disconnects_the_host_and_a_new_pty_takes_the_links_path(tmp_path):
    board_master, board_slave = os.openpty()
    tty.setraw(board_slave)
    link = tmp_path / "ttyBOARD"
    try:
        with FaultProxy(os.ttyname(board_slave), seed=1, link=link) as proxy:
            assert proxy.device == str(link) and os.path.islink(link)
            before = os.readlink(link)
            host = os.open(proxy.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
            tty.setraw(host)
            proxy.hang_up()
            # the old end is disconnected: readable, and reading it fails or finds nothing
            assert select.select([host], [], [], 1.0)[0]
            with pytest.raises(OSError):
                if os.read(host, 64) == b"":
                    raise OSError("end of file")
            os.close(host)
            assert os.readlink(link) != before and proxy.hang_ups == 1
            host = os.open(proxy.device, os.O_RDWR | os.O_NOCTTY)   # the replugged device
            tty.setraw(host)
            os.write(board_master, wire.encode(REPORT, 9))
            assert wire.Decoder().feed(read_for(host, 0.1))[0].message == REPORT
            os.close(host)
        assert not os.path.lexists(link)
    finally:
        os.close(board_master)
        os.close(board_slave)


def test_a_hang_up_needs_a_link():
    board_master, board_slave = os.openpty()
    try:
        with FaultProxy(os.ttyname(board_slave)) as proxy, pytest.raises(DriverError, match="link"):
            proxy.hang_up()
    finally:
        os.close(board_master)
        os.close(board_slave)
