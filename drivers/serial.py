"""The crane on a serial line: the interface board's wire protocol spoken over pyserial-asyncio.

The transport's receive callback decodes the board's frames as they come: reports (the encoders,
once per board period) and the answers to requests. Nothing the control tick calls waits for a
paced board: read() returns a report it has not returned yet when one is here, and otherwise an
estimate from the last two (drivers/report_buffer.py: the read phase is re-acquired after any
lost, late or corrupted report); `sample_timeout_periods` periods without a new report is a lost
link (FAULT). enable() and safe_stop() send their request and return; the answer is checked as
it comes (a missing Enable ack faults at a later read, a Disable the board's reports contradict
is sent again, and the board's watchdog stops the crane whatever the host does). reset_fault()
on a link whose device hung up opens the device again at once and runs the handshake
(Hello/Info, Disable, a first report) as a task on the driver's event loop: the driver stays in
FAULT until it succeeds, and enable() meanwhile is refused. With a board that has no clock of
its own (the emulator's step mode) read() polls it, which advances it one period, and waits for
that Poll's report, sending the Poll again each period none came. docs/wire_protocol.md says
why not poll-on-demand.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import dataclasses
import errno
import itertools
import logging
import os

import serial
import serial_asyncio_fast

from antiswing.config import CraneConfig, default_config
from antiswing.drivers import protocol as wire
from antiswing.drivers.base import Driver, DriverState, Sample, Status
from antiswing.drivers.report_buffer import Received, ReportBuffer
from antiswing.errors import ConfigError, ConflictError, DriverError, ProtocolError
from antiswing.sim.sensors import encoder_resolutions

log = logging.getLogger("antiswing.drivers.serial")

DEFAULT_BAUDRATE = 250_000     # a 37-byte report at 100 Hz uses 15 % of it
REPLY_TIMEOUT_S = 0.25
# Three periods without a new report is a lost link. Two would fault on two reports lost in a
# row, once every ~100 s at 1 % loss; three happens once per ~28 h at 1 % loss, and still
# reports a silent board within 30-40 ms, before its own watchdog (50 ms) acts.
LINK_LOST_PERIODS = 3.0
ENABLE_RETRY_PERIODS = 3       # an Enable unanswered this long is sent again (lost on the way)
SENT_LOG = 100_000             # Commands remembered as (seq, dac_x, dac_gamma), for audits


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
        if self.driver._link is not self:   # a link replaced by a re-open: nothing of it counts
            return
        for frame in self.driver.decoder.feed(data):
            self.driver._dispatch(frame)

    def connection_lost(self, exc: Exception | None) -> None:
        if not self.closed.done():
            self.closed.set_result(None)
        if self.driver._link is self:
            self.driver._lose(f"driver serial: link to {self.driver.device} lost: "
                              f"{exc or 'the device closed the link'}")


@dataclasses.dataclass
class _Enabling:
    futures: list        # one per Enable sent
    deadline: float      # no Ack by then: FAULT
    sent_at: float       # the latest Enable


def _retrieve(future: asyncio.Future) -> None:
    """A request nobody awaits may fail (a Nack, a link lost): its error is read elsewhere."""
    if not future.cancelled():
        future.exception()


class SerialDriver(Driver):
    name = "serial"

    def __init__(self, config: CraneConfig | None = None, *, device: str,
                 baudrate: int = DEFAULT_BAUDRATE, watchdog_ms: int = 50,
                 sample_timeout_periods: float = LINK_LOST_PERIODS,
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
        self.period_s = 0.01   # until the board's Info says
        self.decoder = wire.Decoder(in_order=True)
        self.nacks = 0
        self.read_waits = 0      # reads that waited for a report (polls; a first report)
        self.disable_resent = 0  # Disables sent again: the board's reports still showed it on
        self.polls_resent = 0    # Polls to a stepping board sent again: no report came
        self.reopens = self.reopen_failures = 0   # re-opens after a hang-up started, failed
        self._reopening: asyncio.Task | None = None
        # every Command sent, as (seq, dac_x, dac_gamma): to audit what the board applied
        self.sent_commands: collections.deque = collections.deque(maxlen=SENT_LOG)
        self._reset_link()

    def _reset_link(self) -> None:
        self._writer: serial_asyncio_fast.SerialTransport | None = None
        self._link: _BoardLink | None = None
        self._lost = ""
        self._seq = itertools.count()
        self._pending: dict[int, asyncio.Future] = {}
        self.buffer = ReportBuffer(self.period_s)
        self._armed_after = None   # reports numbered above this must show the amplifiers on
        self._enabling: _Enabling | None = None   # an Enable awaiting its Ack
        self._disabling: asyncio.Future | None = None
        self._disable_at: int | None = None   # reports received when the last Disable went
        self._report_event = asyncio.Event()

    # --- link ----------------------------------------------------------------------------------
    async def _open(self) -> None:
        await self._connect()
        try:
            await self._handshake()
        except DriverError:
            await self._close()
            raise

    async def _connect(self) -> None:
        """Open the device; waits for the OS, never for the board (so a tick may call it)."""
        self._reset_link()
        self.decoder = wire.Decoder(in_order=True)
        try:
            # pyserial opens with O_NONBLOCK, so this does not wait for a carrier or a board;
            # done here rather than in create_serial_connection's executor thread, so that
            # opening does not suspend the caller (connection_for_serial has no await)
            port = serial.serial_for_url(self.device, baudrate=self.baudrate, exclusive=True)
            self._writer, self._link = await serial_asyncio_fast.connection_for_serial(
                asyncio.get_running_loop(), lambda: _BoardLink(self), port)
            # whatever the board sent while nobody listened is stale
            port.reset_input_buffer()
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DriverError(f"driver serial: cannot open {self.device}: "
                              f"{_open_failure(exc)}") from exc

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
        self.buffer = ReportBuffer(self.period_s)
        self.resolutions = encoder_resolutions(info.edges_per_line)
        await self._request(wire.Disable())
        if info.flags & wire.INFO_PACED:
            await self._wait_for_report()   # a read always has a report to start from

    async def _close(self) -> None:
        if self._writer is not None:
            if self._disabling is not None and not self._lost:
                # closing is not a tick: the board has a moment to confirm the Disable
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(asyncio.shield(self._disabling), self.reply_timeout_s)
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
            if self.buffer.add(msg, asyncio.get_running_loop().time()):
                self._report_event.set()
                self._confirm_disabled(msg)
            return
        future = self._pending.pop(getattr(msg, "reply_to", -1), None)
        if isinstance(msg, wire.Nack):
            self.nacks += 1
            reason = (f"the board refused {_name(wire.MsgType, msg.of_type)}: "
                      f"{_name(wire.NackCode, msg.code)}")
            log.warning("%s", reason)
            if future is not None and not future.done():
                future.set_exception(ProtocolError(f"driver serial: {reason}"))
            return
        if future is not None and not future.done():
            future.set_result(msg)
        if self._enabling is not None and future in self._enabling.futures:
            # frames are handled in the order they arrive: every report from now on was
            # sampled after the board switched the amplifiers on
            self._armed_after = self.buffer.received

    def _confirm_disabled(self, report: wire.Report) -> None:
        """Two reports after a Disable that still show the amplifiers on: it was lost on the
        way (or its Ack was): send it again. Nothing here waits."""
        if self._disable_at is None or self.state is DriverState.ENABLED or self._lost:
            return
        if not report.status & wire.STATUS_ENABLED:
            self._disable_at = None
        elif self.buffer.received - self._disable_at >= 2:
            self.disable_resent += 1
            self._send_disable()

    def _check_link(self) -> None:
        if self._lost:
            raise DriverError(self._lost)
        if self._writer is None:
            raise DriverError(f"driver serial: the link to {self.device} is closed")
        if self._writer.is_closing():   # closed under us (a hang-up; connection_lost next)
            raise DriverError(f"driver serial: link to {self.device} lost: the device failed")

    def _send(self, message: wire.Message) -> int:
        self._check_link()
        seq = next(self._seq) % 256
        self._writer.write(wire.encode(message, seq))
        return seq

    def _post(self, message: wire.Message) -> asyncio.Future:
        """Send a request whose answer nobody waits for here: the future resolves with it."""
        future = asyncio.get_running_loop().create_future()
        future.add_done_callback(_retrieve)
        self._pending[self._send(message)] = future
        return future

    async def _request(self, message: wire.Message, expect: type = wire.Ack) -> wire.Message:
        """Send a request and wait for the board's answer to it, of type `expect` (opening
        only: never from a tick)."""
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

    def _send_disable(self) -> None:
        self._disable_at = self.buffer.received
        self._disabling = self._post(wire.Disable())

    # --- lifecycle hooks -----------------------------------------------------------------------
    async def _enable(self) -> None:
        """Send Enable and return: its Ack arms the report checks when it comes; reads send it
        again while none came (a frame lost on the way); a refusal, or no Ack within
        `reply_timeout_s`, faults the next read."""
        self._disable_at = self._armed_after = None
        now = asyncio.get_running_loop().time()
        self._enabling = _Enabling([], now + self.reply_timeout_s, now)
        self._send_enable()

    def _send_enable(self) -> None:
        self._enabling.futures.append(self._post(wire.Enable(self.watchdog_ms)))
        self._enabling.sent_at = asyncio.get_running_loop().time()

    async def _safe_stop(self) -> None:
        """Send Disable and return: the tick never waits for its Ack (a Disable the reports
        contradict is sent again; the board's watchdog stops the crane in any case)."""
        self._armed_after = self._enabling = None
        if self._reopening is not None:
            return   # the re-open's handshake sends a Disable: the amplifiers are off on opening
        if self._lost or self._writer is None or self._writer.is_closing():
            return   # nothing to send it on: the board's own watchdog stops the crane
        self._send_disable()

    async def enable(self) -> None:
        if self._reopening is not None:
            raise ConflictError(f"driver serial: cannot enable: the board link to {self.device} "
                                "is being re-opened; enable again once the driver is disabled "
                                "(no longer in fault)")
        await super().enable()

    async def close(self) -> None:
        await self._stop_reopening()
        await super().close()

    async def reset_fault(self) -> None:
        """Leave FAULT without waiting for the board (it is called from a tick). A link that is
        still open (a board that went silent, a watchdog that tripped) is kept: a Hello
        restarts the board's view of the host's sequence, and the next read faults again if the
        board is still silent. A link that was lost is dropped and the device opened again at
        once (DriverError now if it cannot be: a device that is gone); the handshake runs in
        the background (`reopening`): FAULT until the board has answered, then OPEN; FAULT with
        the reason if it does not answer. A second call while it runs changes nothing."""
        if self.state is not DriverState.FAULT or self._reopening is not None:
            return
        if not (self._lost or self._writer is None or self._writer.is_closing()):
            self.decoder.restart()
            self._post(wire.Hello())
            self._state, self.fault_reason = DriverState.OPEN, ""
            return
        self.reopens += 1
        self._drop_link()
        try:
            await self._connect()
        except DriverError as exc:
            self._reopen_failed(exc)
            raise
        self._reopening = asyncio.get_running_loop().create_task(
            self._reopen(), name=f"re-open {self.device}")

    @property
    def reopening(self) -> bool:
        """A re-open after a hang-up is under way (the driver is in FAULT meanwhile)."""
        return self._reopening is not None

    def _drop_link(self) -> None:
        """Let go of a lost link without waiting for it: its callbacks no longer count."""
        if self._writer is not None:
            self._writer.close()
        self._fail_pending("the link was dropped to re-open it")
        self._writer = self._link = None

    async def _reopen(self) -> None:
        try:
            await self._handshake()
        except (DriverError, OSError) as exc:
            await self._close()
            self._reopen_failed(exc)
        else:
            self._state, self.fault_reason = DriverState.OPEN, ""
            log.info("driver serial: link to %s re-opened", self.device)
        finally:
            self._reopening = None

    def _reopen_failed(self, exc: Exception) -> None:
        self.reopen_failures += 1
        self.fault_reason = f"driver serial: re-opening the link failed: {exc}"
        log.warning("%s", self.fault_reason)

    async def _stop_reopening(self) -> None:
        task = self._reopening
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
            self._reopening = None

    # --- I/O -------------------------------------------------------------------------------------
    async def _read(self) -> Sample:
        self._check_link()   # a hang-up is seen by the read, not by the write after it
        self._check_enable()
        if not self.info.flags & wire.INFO_PACED:
            return await self._polled_sample()
        if not self.buffer.has_new():
            await self._drain()
        if self._lost:
            raise DriverError(self._lost)
        now = asyncio.get_running_loop().time()
        got = self.buffer.take(now)
        if got is not None:
            return self._report_sample(got)
        silent = self.buffer.silent_for(now)
        if silent > self.sample_timeout_periods * self.period_s:
            raise DriverError(f"driver serial: no report from the board on {self.device} for "
                              f"{silent * 1000:.0f} ms, more than "
                              f"{self.sample_timeout_periods:g} periods: link lost")
        t, counts = self.buffer.estimate(now)
        return self._sample(t, counts, self.buffer.newest.report.status, Status.ESTIMATED)

    async def _polled_sample(self) -> Sample:
        """A board without a clock: each Poll advances it one period and answers a report. Its
        time is the host's polls, so the read waits for the answer to its own Poll (a report
        that came before it answers an older one), sending the Poll again each period none
        came: the Poll or its report was lost on the way (a report lost costs the board one
        extra period; the time in the samples shows it)."""
        before = self.buffer.received
        self._send(wire.Poll())
        self.read_waits += 1
        await self._wait_for_report(after=before, resend=wire.Poll())
        if self._lost:
            raise DriverError(self._lost)
        return self._report_sample(self.buffer.take(asyncio.get_running_loop().time(),
                                                    paced=False))

    def _check_enable(self) -> None:
        enabling = self._enabling
        if enabling is None:
            return
        answered = [f for f in enabling.futures if f.done()]
        refused = [f.exception() for f in answered if f.exception() is not None]
        now = asyncio.get_running_loop().time()
        if refused and len(refused) == len(answered):
            self._enabling = None
            raise DriverError(f"driver serial: enable failed: {refused[0]}")
        if answered:
            self._enabling = None
        elif now > enabling.deadline:
            self._enabling = None
            raise DriverError(f"driver serial: the board did not acknowledge ENABLE within "
                              f"{self.reply_timeout_s * 1000:g} ms")
        elif now - enabling.sent_at >= ENABLE_RETRY_PERIODS * self.period_s:
            self._send_enable()

    async def _drain(self) -> None:
        """Let the transport decode bytes the OS already holds: a report that came while the
        caller kept the event loop busy (the daemon's clock spins before each tick) is here."""
        for _ in range(3):   # the task's own turn comes first, the transport's callback next
            try:
                pending = self._writer.serial.in_waiting
            except (serial.SerialException, OSError, AttributeError, TypeError):
                # a link going down (the transport closes the port in an executor before it
                # calls connection_lost: fd None, a TypeError): connection_lost says why
                return
            if self.buffer.has_new() or not pending:
                return
            await asyncio.sleep(0)

    async def _wait_for_report(self, after: int = 0,
                               resend: wire.Message | None = None) -> None:
        """Until a report numbered above `after` is here (at opening, and for a stepping
        board), sending `resend` again each period none came; FAULT past the time-out."""
        timeout = self.sample_timeout_periods * self.period_s
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        while self.buffer.received <= after and not self._lost:
            left = deadline - loop.time()
            if left <= 0:
                raise DriverError(f"driver serial: no report from the board on {self.device} "
                                  f"within {timeout * 1000:g} ms (link lost?)")
            self._report_event.clear()
            try:
                await asyncio.wait_for(self._report_event.wait(),
                                       left if resend is None else min(left, self.period_s))
            except asyncio.TimeoutError:
                if resend is not None and loop.time() < deadline:
                    self.polls_resent += 1
                    self._send(resend)

    def _report_sample(self, got: Received) -> Sample:
        self._check_board(got)
        report = got.report
        return self._sample(got.tick * self.period_s,
                            (report.x, report.gamma, report.phi, report.theta), report.status)

    def _sample(self, t: float, counts, board_status: int, extra: Status = Status(0)) -> Sample:
        flags = self.status() | extra
        if board_status & wire.STATUS_WATCHDOG:
            flags |= Status.WATCHDOG
        res = self.resolutions
        x, gamma, phi, theta = counts
        return Sample(t, x * res["x"], gamma * res["gamma"], phi * res["phi"],
                      theta * res["theta"], self.config.crane.cable_length_m, flags)

    def _check_board(self, got: Received) -> None:
        if self.state is not DriverState.ENABLED or self._armed_after is None \
                or got.number <= self._armed_after:
            return
        if got.report.status & wire.STATUS_WATCHDOG:
            raise DriverError(f"driver serial: the board's watchdog tripped (no command within "
                              f"{self.watchdog_ms} ms): amplifiers off until re-enabled")
        if not got.report.status & wire.STATUS_ENABLED:
            raise DriverError("driver serial: the board switched its amplifiers off")

    async def _write(self, u_x: float, u_gamma: float) -> None:
        dac = (wire.volts_to_dac(u_x), wire.volts_to_dac(u_gamma))
        seq = self._send(wire.Command(*dac))
        self.sent_commands.append((seq, *dac))

    # --- diagnostics -----------------------------------------------------------------------------
    def reconfigure(self, config: CraneConfig) -> None:
        # not refused here: the service has switched to `config` already; the DAC saturates
        if config.crane.voltage_limit_v > wire.DAC_FULL_SCALE_V:
            log.warning("voltage_limit_v = %g V: the board's DAC saturates at ±%g V",
                        config.crane.voltage_limit_v, wire.DAC_FULL_SCALE_V)
        self.config = config

    @property
    def last_report(self) -> wire.Report | None:
        newest = self.buffer.newest
        return newest.report if newest else None

    @property
    def last_report_at(self) -> float:
        """When the newest report arrived, on the monotonic clock (the event loop's time)."""
        newest = self.buffer.newest
        return newest.arrived_at if newest else 0.0

    @property
    def read_behind(self) -> int:
        return self.buffer.behind

    def link_stats(self) -> dict:
        """Frames decoded and refused on the host side, how reads went, what the board said."""
        board = self.last_report
        return {**self.decoder.stats(), "nacks": self.nacks, "read_waits": self.read_waits,
                "read_behind": self.buffer.behind, "read_estimated": self.buffer.estimated,
                "reports_stale": self.buffer.stale, "disable_resent": self.disable_resent,
                "polls_resent": self.polls_resent, "reopens": self.reopens,
                "reopen_failures": self.reopen_failures,
                "board_rx_errors": board.rx_errors if board else None,
                "board_status": board.status if board else None}
