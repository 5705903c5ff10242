"""The board emulator: its firmware against the plant and the paper's encoders, its watchdog,
and the real pseudo-terminal it sits behind."""

import os
import select
import time

import numpy as np
import pytest

from antiswing.cli import main
from antiswing.config import default_config
from antiswing.drivers import protocol as wire
from antiswing.drivers.emulator import BoardEmulator, BoardFirmware
from antiswing.errors import InputError
from antiswing.sim import layout as ix
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.plant import as_inputs, simulate
from antiswing.sim.sensors import Sensors, encoder_resolutions

PERIOD = 0.01


class Host:
    """Talks to a BoardFirmware frame by frame in board time (step mode)."""

    def __init__(self, paced=False, sensors="realistic"):
        self.model = CraneModel.from_config(default_config())
        self.board = BoardFirmware(self.model, Sensors(mode=sensors), start={"x": 0.3},
                                   paced=paced)
        self.seq = 0
        self.decoder = wire.Decoder()

    def send(self, message, raw=None):
        data = raw if raw is not None else wire.encode(message, self.seq)
        self.seq = (self.seq + 1) % 256
        replies = self.decoder.feed(self.board.receive(data, self.board.plant.time))
        return [f.message for f in replies]

    def poll(self):
        (report,) = self.send(wire.Poll())
        return report


def test_hello_is_answered_with_the_board_description():
    (info,) = Host().send(wire.Hello())
    assert info == wire.Info(reply_to=0, version=wire.PROTOCOL_VERSION, flags=0,
                             edges_per_line=4, period_us=10_000, watchdog_ms=50)


def test_commands_drive_the_plant_and_the_encoders_report_whole_counts():
    host = Host()
    assert host.send(wire.Enable(50)) == [wire.Ack(0, wire.MsgType.ENABLE)]
    dac = [(wire.volts_to_dac(4.0), wire.volts_to_dac(-2.5))] * 40
    reports = []
    for dx, dg in dac:
        assert host.send(wire.Command(dx, dg)) == []
        reports.append(host.poll())
    volts = np.array([[wire.dac_to_volts(dx), wire.dac_to_volts(dg)] for dx, dg in dac])
    states = simulate(host.model.params(), host.model.initial_state(x=0.3),
                      as_inputs(volts[:, 0], volts[:, 1]))[1:]
    res = encoder_resolutions(4)
    # an incremental encoder reports floor(displacement / resolution)
    assert [r.x for r in reports] == list(np.floor(states[:, ix.X] / res["x"]).astype(int))
    assert [r.gamma for r in reports] == list(np.floor(states[:, ix.GAMMA] / res["gamma"])
                                              .astype(int))
    assert [r.tick for r in reports] == list(range(1, 41))
    assert reports[-1].x * res["x"] > 0.3 + 0.01      # +4 V drives the trolley toward +x
    assert reports[-1].gamma < 0                        # -2.5 V slews toward -gamma
    assert all(r.status == wire.STATUS_ENABLED and (r.dac_x, r.dac_gamma) == dac[0]
               for r in reports)


def test_watchdog_holds_a_command_for_its_time_then_zeroes_and_latches():
    host = Host(sensors="ideal")
    host.send(wire.Enable(50))
    host.send(wire.Command(wire.volts_to_dac(5.0), 0))
    applied = []
    for _ in range(8):
        report = host.poll()
        applied.append(host.board.applied_v[0])
    # 50 ms at 10 ms per period: five periods on the command, then the outputs are zero
    assert applied[:4] == [pytest.approx(5.0, abs=1e-3)] * 4 and applied[4:] == [0.0] * 4
    assert report.status == wire.STATUS_WATCHDOG and (report.dac_x, report.dac_gamma) == (0, 0)
    held = np.array([wire.dac_to_volts(wire.volts_to_dac(5.0))] * 5 + [0.0] * 3)
    states = simulate(host.model.params(), host.model.initial_state(x=0.3), as_inputs(held, 0.0))
    np.testing.assert_allclose(host.board.plant.state, states[-1], atol=1e-12)
    # latched: commands are refused, a Disable does not clear it, only an Enable does
    (nack,) = host.send(wire.Command(1000, 0))
    assert nack.code == wire.NackCode.NOT_ENABLED and host.board.applied_v == (0.0, 0.0)
    host.send(wire.Disable())
    assert host.poll().status == wire.STATUS_WATCHDOG
    host.send(wire.Enable(50))
    assert host.poll().status == wire.STATUS_ENABLED


def test_watchdog_time_comes_from_the_enable():
    host = Host()
    host.send(wire.Enable(100))
    host.send(wire.Command(3000, 3000))
    statuses = [host.poll().status for _ in range(11)]
    assert statuses[:9] == [wire.STATUS_ENABLED] * 9     # reports at 10 … 90 ms
    assert statuses[9:] == [wire.STATUS_WATCHDOG] * 2    # at 100 ms it expired


def test_a_command_frame_with_a_bad_crc_is_dropped_and_counted():
    host = Host()
    host.send(wire.Enable(50))
    host.send(wire.Command(1000, 0))
    host.poll()
    raw = bytearray(wire.encode(wire.Command(30000, 0), seq=9))
    raw[4] ^= 0x10
    assert host.send(None, raw=bytes(raw)) == []
    report = host.poll()
    assert report.rx_errors == 1 and report.dac_x == 1000
    assert "CRC mismatch" in host.board.snapshot().last_rx_error
    for _ in range(5):   # the good command is no longer renewed: the watchdog stops the crane
        report = host.poll()
    assert report.status == wire.STATUS_WATCHDOG and host.board.applied_v == (0.0, 0.0)


@pytest.mark.parametrize("message, code", [
    (wire.Command(100, 100), wire.NackCode.NOT_ENABLED),
    (wire.Enable(0), wire.NackCode.BAD_VALUE),
    (wire.Enable(1001), wire.NackCode.BAD_VALUE),
    (wire.Ack(0, 1), wire.NackCode.UNEXPECTED),
])
def test_refused_requests_are_nacked_and_change_nothing(message, code):
    host = Host()
    (nack,) = host.send(message)
    assert nack == wire.Nack(0, message.TYPE, code)
    assert not host.board.enabled and host.board.applied_v == (0.0, 0.0)


def test_paced_board_answers_a_poll_without_advancing():
    host = Host(paced=True)
    assert host.poll().tick == 0 and host.poll().tick == 0


def test_bad_emulator_options_are_refused():
    with pytest.raises(InputError, match="watchdog_ms"):
        BoardEmulator(watchdog_ms=0)
    with pytest.raises(InputError, match="period_s"):
        BoardEmulator(period_s=0.0)


# --- behind a real pseudo-terminal ---------------------------------------------------------
def read_frames(fd, decoder, seconds):
    frames, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        if select.select([fd], [], [], max(0.0, end - time.monotonic()))[0]:
            frames += decoder.feed(os.read(fd, 4096))
    return frames


@pytest.fixture
def paced_board():
    with BoardEmulator(paced=True) as emulator:
        fd = os.open(emulator.device, os.O_RDWR | os.O_NOCTTY)
        try:
            yield emulator, fd
        finally:
            os.close(fd)


def test_a_paced_board_streams_reports_on_its_pty(paced_board):
    emulator, fd = paced_board
    assert os.isatty(fd)
    decoder = wire.Decoder()
    reports = [f.message for f in read_frames(fd, decoder, 0.3)]
    ticks = [r.tick for r in reports]
    assert len(reports) >= 5 and ticks == sorted(set(ticks))
    assert decoder.errors == 0


def test_on_the_pty_the_watchdog_stops_a_crane_whose_host_went_quiet(paced_board):
    emulator, fd = paced_board
    decoder = wire.Decoder()
    os.write(fd, wire.encode(wire.Enable(50), 0) + wire.encode(wire.Command(16000, 0), 1))
    sent = time.monotonic()
    deadline = sent + 5.0
    while not emulator.snapshot().watchdog_tripped and time.monotonic() < deadline:
        read_frames(fd, decoder, 0.005)
    tripped_after = time.monotonic() - sent
    snapshot = emulator.snapshot()
    assert snapshot.watchdog_tripped and snapshot.applied_v == (0.0, 0.0)
    assert not snapshot.enabled
    assert tripped_after >= 0.045   # never before its time (then within a period of it)
    reports = [f.message for f in read_frames(fd, decoder, 0.1)]
    assert reports and all(r.status == wire.STATUS_WATCHDOG for r in reports)


def test_garbage_injected_toward_the_host_arrives_between_whole_frames(paced_board):
    emulator, fd = paced_board
    decoder = wire.Decoder()
    read_frames(fd, decoder, 0.05)
    emulator.inject(b"\x00\xff\x7e\x13\x37")
    frames = read_frames(fd, decoder, 0.1)
    assert frames and decoder.errors >= 1


@pytest.mark.parametrize("argv, status, message", [
    (["--watchdog-ms", "0"], 2, "--watchdog-ms must be in 1..1000, got 0"),
    (["--sensors", "ideal", "--noise-counts", "2"], 2, "--noise-counts needs --sensors realistic"),
    (["--effects", "no_such_effect"], 2, "unknown effect 'no_such_effect'"),
    (["--config", "/no/such/crane.json"], 1, "/no/such/crane.json"),
])
def test_board_emulator_command_refuses_bad_options(argv, status, message, capsys):
    assert main(["board-emulator", *argv]) == status
    captured = capsys.readouterr()
    assert message in captured.err and captured.out == ""


def test_the_board_applies_commands_in_order_only_and_logs_each_one():
    host = Host()
    host.send(wire.Enable(50))
    fresh = wire.encode(wire.Command(2000, 0), seq=5)
    overtaken = wire.encode(wire.Command(-9000, 0), seq=4)
    assert host.send(None, raw=fresh) == [] and host.send(None, raw=fresh) == []
    assert host.send(None, raw=overtaken) == []
    host.seq = 6
    assert host.poll().dac_x == 2000                      # neither the repeat nor the old one
    snapshot = host.board.snapshot()
    assert list(host.board.applied) == [(5, 2000, 0)] and snapshot.commands_applied == 1
    assert snapshot.rx_stale == 2


def test_a_delayed_enable_never_switches_the_amplifiers_back_on():
    host = Host()
    late_enable = wire.encode(wire.Enable(50), seq=10)
    host.send(None, raw=wire.encode(wire.Enable(50), seq=9))
    host.send(None, raw=wire.encode(wire.Disable(), seq=11))
    assert host.send(None, raw=late_enable) == []        # overtaken by the Disable: dropped
    assert not host.board.enabled and host.board.snapshot().rx_stale == 1


def test_a_paced_board_trips_its_watchdog_never_before_its_time(paced_board):
    emulator, fd = paced_board
    decoder = wire.Decoder()
    read_frames(fd, decoder, 0.013)   # somewhere inside a period
    os.write(fd, wire.encode(wire.Enable(25), 0) + wire.encode(wire.Command(16000, 0), 1))
    deadline = time.monotonic() + 5.0
    while not emulator.snapshot().watchdog_tripped and time.monotonic() < deadline:
        read_frames(fd, decoder, 0.005)
    snapshot = emulator.snapshot()
    # on the board's own clock, from the Command (its timer aims at the expiry itself; a
    # loaded machine may wake it late: bench/bench_serial_faults.py measures by how much)
    held = snapshot.tripped_at - emulator.firmware.last_command_at
    assert 0.025 - 1e-6 <= held <= 0.025 + PERIOD and snapshot.applied_v == (0.0, 0.0)
