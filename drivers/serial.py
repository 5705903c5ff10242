"""The crane on a serial line: the interface board's wire protocol spoken over pyserial-asyncio.

The transport's receive callback decodes the board's frames as they come: reports (the encoders,
once per board period) and the answers to requests. read() never makes the control tick wait
for the board when a report it has not returned yet is already here: it returns that one at
once (the one before the newest after a late tick, so that the next tick finds one waiting too).
Only when none is here does it wait, at most `sample_timeout_periods` board periods: a silent
board is a lost link (FAULT), never a stale or repeated sample. With a board that has no clock
of its own (the emulator's step mode) read() polls it, which advances it one period. The board's
watchdog is armed on enable; if it ever trips, or the board drops its amplifiers, the driver
faults: the operator re-enables. docs/wire_protocol.md says why not poll-on-demand.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import errno
import itertools
import logging
import os
import statistics

import serial
import serial_asyncio_fast

from antiswing.drivers import protocol as wire
from antiswing.drivers.base import Driver, DriverState, Sample, Status
from antiswing.errors import ConfigError, DriverError, ProtocolError
from antiswing.sim.params import CraneConfig, default_config
from antiswing.sim.sensors import encoder_resolutions

log = logging.getLogger("antiswing.drivers.serial")

DEFAULT_BAUDRATE = 250_000     # a 37-byte report at 100 Hz uses 15 % of it
REPLY_TIMEOUT_S = 0.25
BEHIND_MARGIN_PERIODS = 0.05  # see SerialDriver._take


def _open_failure(exc: Exception) -> str:
    """Why a device would not open, in a few words (pyserial repeats the errno twice)."""
    code = getattr(exc, "errno", None)
    if code in (errno.EAGAIN, errno.EWOULDBLOCK):
        return "in use by another process (it holds the port's lock)"
    return os.strerror(code) if code else str(exc)


def _name(kind, value: int) -> str:
    """An enum member's name, or the raw code of one this driver does not know."""
    try:
        return kind(value).name
    except ValueError:
        return f"0x{value:02x}"


class _BoardLink(asyncio.Protocol):
    """Decodes the board's bytes in the transport's own callback: a report is dispatched the
    moment the event loop sees its bytes, with no reader task to schedule in between."""

    def __init__(self, driver: "SerialDriver") -> None:
        self.driver = driver
        self.closed = asyncio.get_running_loop().create_future()

    def data_received(self, data: bytes) -> None:
        for frame in self.driver.decoder.feed(data):
            self.driver._dispatch(frame)

    def connection_lost(self, exc: Exception | None) -> None:
        if not self.closed.done():
            self.closed.set_result(None)
        self.driver._lose(f"driver serial: link to {self.driver.device} lost: "
                          f"{exc or 'the device closed the link'}")


class SerialDriver(Driver):
    name = "serial"

    def __init__(self, config: CraneConfig | None = None, *, device: str,
                 baudrate: int = DEFAULT_BAUDRATE, watchdog_ms: int = 50,
                 sample_timeout_periods: float = 3.0,
                 reply_timeout_s: float = REPLY_TIMEOUT_S) -> None:
        super().__init__()
        if not isinstance(device, str) or not device:
            raise ConfigError(f"device must be a serial device path, got {device!r}")
        self.config = config or default_config()
        if self.config.crane.voltage_limit_v > wire.DAC_FULL_SCALE_V:
            raise ConfigError(f"crane.voltage_limit_v = {self.config.crane.voltage_limit_v:g} V "
                              f"exceeds the board's DAC range of ±{wire.DAC_FULL_SCALE_V:g} V")
        if not 1 <= watchdog_ms <= 1000:
            raise ConfigError(f"watchdog_ms must be in 1..1000, got {watchdog_ms}")
        if not sample_timeout_periods > 0 or not reply_timeout_s > 0:
            raise ConfigError("sample_timeout_periods and reply_timeout_s must be > 0")
        self.device, self.baudrate, self.watchdog_ms = device, baudrate, watchdog_ms
        self.sample_timeout_periods, self.reply_timeout_s = sample_timeout_periods, reply_timeout_s
        self.info: wire.Info | None = None
        self.decoder = wire.Decoder()
        self.nacks = 0
        self.last_report: wire.Report | None = None
        self.read_waits = 0     # reads that had to wait for a report: none new was here
        self.read_behind = 0    # reads that returned the report before the newest (see _take)
        self._reset_link()

    def _reset_link(self) -> None:
        self._writer: serial_asyncio_fast.SerialTransport | None = None
        self._link: _BoardLink | None = None
        self._lost = ""
        self._seq = itertools.count()
        self._pending: dict[int, asyncio.Future] = {}
        self._reports = 0        # reports received on this link
        self._previous_report: wire.Report | None = None   # the one before last_report
        self._last_at = 0.0      # event-loop time last_report arrived
        # its age when punctual reads took it: the caller's phase against the board
        self._punctual_ages: collections.deque[float] = collections.deque(maxlen=15)
        self._returned = 0       # of which read() has returned up to here
        self._armed_after = None  # reports after this index must show the amplifiers on
        self._report_event = asyncio.Event()

    # --- link ----------------------------------------------------------------------------------
    async def _open(self) -> None:
        self._reset_link()
        self.decoder = wire.Decoder()
        try:
            self._writer, self._link = await serial_asyncio_fast.create_serial_connection(
                asyncio.get_running_loop(), lambda: _BoardLink(self), self.device,
                baudrate=self.baudrate, exclusive=True)
            # whatever the board sent while nobody listened is stale
            self._writer.serial.reset_input_buffer()
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DriverError(f"driver serial: cannot open {self.device}: "
                              f"{_open_failure(exc)}") from exc
        try:
            await self._handshake()
        except DriverError:
            await self._close()
            raise

    async def _handshake(self) -> None:
        """Identify the board, take its period and encoder decoding, leave it disabled."""
        try:
            info = await self._request(wire.Hello(), expect=wire.Info)
        except DriverError as exc:
            raise DriverError(f"driver serial: no interface board answers on {self.device} "
                              f"({exc})") from exc
        if info.version != wire.PROTOCOL_VERSION:
            raise ProtocolError(f"driver serial: the board on {self.device} speaks protocol "
                                f"version {info.version}, this driver {wire.PROTOCOL_VERSION}")
        if info.period_us == 0 or info.edges_per_line not in (1, 2, 4):
            raise ProtocolError(f"driver serial: the board on {self.device} describes itself "
                                f"impossibly: period {info.period_us} us, "
                                f"{info.edges_per_line} edges per encoder line")
        self.info = info
        self.period_s = info.period_us / 1e6
        self.resolutions = encoder_resolutions(info.edges_per_line)
        await self._request(wire.Disable())
        if info.flags & wire.INFO_PACED:
            await self._align()

    async def _align(self) -> None:
        """Return half a period after a report: a caller that starts ticking now (the daemon
        does) reads midway between two reports, as far as can be from the jitter of both. A
        first read that had to wait would take the report of the tick after it instead, and
        so would every read after it."""
        await self._wait_for_report()
        loop = asyncio.get_running_loop()
        await asyncio.sleep(max(0.0, self._last_at + self.period_s / 2 - loop.time()))

    async def _close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(asyncio.shield(self._link.closed), 1.0)
        self._fail_pending("the link was closed")
        self._writer = self._link = None

    def _lose(self, reason: str) -> None:
        self._lost = self._lost or reason   # the first reason is the one that explains
        self._report_event.set()
        self._fail_pending(reason)

    def _fail_pending(self, reason: str) -> None:
        for future in self._pending.values():
            if not future.done():
                future.set_exception(DriverError(reason))
        self._pending.clear()

    def _dispatch(self, frame: wire.Frame) -> None:
        msg = frame.message
        if isinstance(msg, wire.Report):
            self._previous_report, self.last_report = self.last_report, msg
            self._last_at = asyncio.get_running_loop().time()
            self._reports += 1
            self._report_event.set()
            return
        future = self._pending.pop(getattr(msg, "reply_to", -1), None)
        if isinstance(msg, wire.Nack):
            self.nacks += 1
            reason = (f"the board refused {_name(wire.MsgType, msg.of_type)}: "
                      f"{_name(wire.NackCode, msg.code)}")
            log.warning("%s", reason)
            if future is not None and not future.done():
                future.set_exception(ProtocolError(f"driver serial: {reason}"))
        elif future is not None and not future.done():
            future.set_result(msg)

    def _send(self, message: wire.Message) -> int:
        if self._lost:
            raise DriverError(self._lost)
        if self._writer is None or self._writer.is_closing():
            raise DriverError(f"driver serial: the link to {self.device} is closed")
        seq = next(self._seq) % 256
        self._writer.write(wire.encode(message, seq))
        return seq

    async def _request(self, message: wire.Message, expect: type = wire.Ack) -> wire.Message:
        """Send a request and wait for the board's answer to it, of type `expect`."""
        future = asyncio.get_running_loop().create_future()
        seq = self._send(message)
        self._pending[seq] = future
        try:
            reply = await asyncio.wait_for(future, self.reply_timeout_s)
        except asyncio.TimeoutError:
            self._pending.pop(seq, None)
            raise DriverError(f"driver serial: the board did not answer {message.TYPE.name} "
                              f"within {self.reply_timeout_s * 1000:g} ms") from None
        if not isinstance(reply, expect):
            raise ProtocolError(f"driver serial: the board answered {message.TYPE.name} with "
                                f"{reply.TYPE.name}, expected {expect.TYPE.name}")
        return reply

    # --- lifecycle hooks -----------------------------------------------------------------------
    async def _enable(self) -> None:
        await self._request(wire.Enable(self.watchdog_ms))
        # frames are handled in the order they arrive: every report from now on was sampled
        # after the board switched the amplifiers on
        self._armed_after = self._reports

    async def _safe_stop(self) -> None:
        self._armed_after = None
        if self._lost or self._writer is None:
            return   # the board's own watchdog has already stopped the crane
        await self._request(wire.Disable())

    # --- I/O -------------------------------------------------------------------------------------
    async def _read(self) -> Sample:
        if not self.info.flags & wire.INFO_PACED:
            self._send(wire.Poll())
        report = await self._next_report()
        self._check_board(report)
        flags = self.status()
        if report.status & wire.STATUS_WATCHDOG:
            flags |= Status.WATCHDOG
        res = self.resolutions
        return Sample(report.tick * self.period_s, report.x * res["x"],
                      report.gamma * res["gamma"], report.phi * res["phi"],
                      report.theta * res["theta"], self.config.crane.cable_length_m, flags)

    async def _next_report(self) -> wire.Report:
        punctual = True
        if self._reports == self._returned and not self._lost:
            await self._drain()
        if self._reports == self._returned and not self._lost:
            self.read_waits += 1
            punctual = False
            await self._wait_for_report()
        if self._lost:
            raise DriverError(self._lost)
        return self._take(punctual)

    async def _drain(self) -> None:
        """Let the transport decode bytes the OS already holds: a report that came while the
        caller kept the event loop busy (the daemon's clock spins before each tick) is here."""
        for _ in range(3):   # the task's own turn comes first, the transport's callback next
            try:
                pending = self._writer.serial.in_waiting
            except (serial.SerialException, OSError, AttributeError):
                return   # a link going down: connection_lost says why
            if self._reports != self._returned or not pending:
                return
            await asyncio.sleep(0)

    async def _wait_for_report(self) -> None:
        timeout = self.sample_timeout_periods * self.period_s
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        while self._reports == self._returned and not self._lost:
            self._report_event.clear()
            try:
                await asyncio.wait_for(self._report_event.wait(), deadline - loop.time())
            except asyncio.TimeoutError:
                raise DriverError(f"driver serial: no sample from the board on {self.device} "
                                  f"within {timeout * 1000:g} ms (link lost?)") from None

    def _take(self, punctual: bool) -> wire.Report:
        """The newest report, or the one before it when a late read finds both new and the
        newest younger than a punctual read finds it: a late tick that took the newest would
        leave nothing new for the next, punctual one, which would wait for the board, and so
        every tick after it. Taking one period older data once keeps every later tick from
        waiting. The margin keeps the board's jitter from making it a habit; the median keeps
        one odd read from changing what "punctual" means."""
        new = self._reports - self._returned
        age = asyncio.get_running_loop().time() - self._last_at
        if new == 1 and punctual:
            self._punctual_ages.append(age)
        if new >= 2 and self.info.flags & wire.INFO_PACED and self._punctual_ages \
                and age < statistics.median(self._punctual_ages) \
                - BEHIND_MARGIN_PERIODS * self.period_s:
            self.read_behind += 1
            self._returned = self._reports - 1
            return self._previous_report
        self._returned = self._reports
        return self.last_report

    def _check_board(self, report: wire.Report) -> None:
        if self.state is not DriverState.ENABLED or self._armed_after is None \
                or self._returned <= self._armed_after:
            return
        if report.status & wire.STATUS_WATCHDOG:
            raise DriverError(f"driver serial: the board's watchdog tripped (no command within "
                              f"{self.watchdog_ms} ms): amplifiers off until re-enabled")
        if not report.status & wire.STATUS_ENABLED:
            raise DriverError("driver serial: the board switched its amplifiers off")

    async def _write(self, u_x: float, u_gamma: float) -> None:
        self._send(wire.Command(wire.volts_to_dac(u_x), wire.volts_to_dac(u_gamma)))

    # --- diagnostics -----------------------------------------------------------------------------
    def reconfigure(self, config: CraneConfig) -> None:
        # not refused here: the service has switched to `config` already; the DAC saturates
        if config.crane.voltage_limit_v > wire.DAC_FULL_SCALE_V:
            log.warning("voltage_limit_v = %g V: the board's DAC saturates at ±%g V",
                        config.crane.voltage_limit_v, wire.DAC_FULL_SCALE_V)
        self.config = config

    @property
    def last_report_at(self) -> float:
        """When the newest report arrived, on the monotonic clock (the event loop's time)."""
        return self._last_at

    def link_stats(self) -> dict:
        """Frames decoded and refused on the host side, and what the board last reported."""
        board = self.last_report
        return {**self.decoder.stats(), "nacks": self.nacks, "read_waits": self.read_waits,
                "read_behind": self.read_behind,
                "board_rx_errors": board.rx_errors if board else None,
                "board_status": board.status if board else None}
