"""A simulated interface board behind a pseudo-terminal: the board's firmware run on the sim plant.

`BoardFirmware` is what the board's microcontroller does, free of I/O: it decodes host frames,
drives its DACs into the plant, samples the encoders once per period and answers in frames.
Its watchdog zeroes the outputs and switches the amplifiers off when no valid Command arrived
for `watchdog_ms` while enabled, and stays tripped until the next Enable: a host that stalls or
a cable that breaks never leaves the crane moving. `BoardEmulator` puts a firmware behind a pty
pair and runs it in a thread, either paced by the monotonic clock (a report every period) or
stepping on demand (each Poll advances one period, for tests that must not depend on timing).
"""

from __future__ import annotations

import collections
import dataclasses
import os
import selectors
import threading
import time
import tty
from typing import Sequence

import numpy as np

from antiswing.config import CraneConfig, default_config
from antiswing.drivers import protocol as wire
from antiswing.errors import DriverError, InputError
from antiswing.realtime import request_fifo
from antiswing.sim.crane_model import CraneModel
from antiswing.sim.effects import EffectSpec
from antiswing.sim.plant import CONTROL_DT, Plant
from antiswing.sim.sensors import CHANNELS, Sensors

DEFAULT_WATCHDOG_MS = 50
MAX_WATCHDOG_MS = 1000
SELECT_EARLY_S = 0.0015  # the selector wakes the board this early; it sleeps the rest exactly
TX_BACKLOG_LIMIT = 4096   # bytes the board queues for a host that does not read; then it drops
REALTIME_PRIORITY = 11    # SCHED_FIFO level: one above the daemon's control thread, as a
                          # board's timer interrupt would preempt the host
APPLIED_LOG = 100_000     # Commands the board remembers having applied (for audits)


@dataclasses.dataclass(frozen=True)
class BoardSnapshot:
    """What an oscilloscope on the board would show (for tests and diagnostics)."""

    tick: int
    time_s: float
    applied_v: tuple[float, float]   # what the amplifiers drive the motors with
    enabled: bool
    watchdog_tripped: bool
    rx_errors: int
    last_rx_error: str
    state: np.ndarray                # the plant's exact state
    commands_applied: int = 0        # valid Commands that set the outputs
    rx_stale: int = 0                # frames dropped as repeated or overtaken
    tripped_at: float | None = None  # board time the watchdog last tripped


class BoardFirmware:
    """The board's behaviour: frames in, frames out, one plant step per sampling period."""

    def __init__(self, model: CraneModel, sensors: Sensors, *, start: dict[str, float],
                 period_s: float = CONTROL_DT, paced: bool = True,
                 watchdog_ms: int = DEFAULT_WATCHDOG_MS) -> None:
        self.model, self.sensors, self.period_s, self.paced = model, sensors, period_s, paced
        self.plant = Plant(model.params(), model.initial_state(**start), dt=period_s)
        self.default_watchdog_ms = watchdog_ms
        self.watchdog_s = watchdog_ms / 1000.0
        self.enabled = False
        self.watchdog_tripped = False
        self.dac = (0, 0)
        self.last_command_at = 0.0
        self.tripped_at: float | None = None
        # every Command applied, as (seq, dac_x, dac_gamma): what a host can audit against
        # what it sent (a corrupted frame that got through would show up here)
        self.applied: collections.deque = collections.deque(maxlen=APPLIED_LOG)
        self.commands_applied = 0
        # in order: a repeated or overtaken Command (or Enable) is never acted on
        self.decoder = wire.Decoder(in_order=True)
        self._tx_seq = 0
        self._resolution = np.array([sensors.resolutions[name] for name in CHANNELS])

    @property
    def applied_v(self) -> tuple[float, float]:
        if not self.enabled:
            return 0.0, 0.0
        return wire.dac_to_volts(self.dac[0]), wire.dac_to_volts(self.dac[1])

    def _send(self, message: wire.Message) -> bytes:
        frame = wire.encode(message, self._tx_seq)
        self._tx_seq = (self._tx_seq + 1) % 256
        return frame

    # --- receiving -------------------------------------------------------------------------
    def receive(self, data: bytes, now: float) -> bytes:
        """Act on the host's bytes at board time `now`; returns the board's answers."""
        out = bytearray()
        for frame in self.decoder.feed(data):
            out += self._handle(frame, now)
        return bytes(out)

    def _handle(self, frame: wire.Frame, now: float) -> bytes:
        msg, seq = frame.message, frame.seq
        if isinstance(msg, wire.Hello):
            flags = wire.INFO_PACED if self.paced else 0
            return self._send(wire.Info(seq, wire.PROTOCOL_VERSION, flags,
                                        self.sensors.edges_per_line,
                                        round(self.period_s * 1e6), self.default_watchdog_ms))
        if isinstance(msg, wire.Enable):
            if not 1 <= msg.watchdog_ms <= MAX_WATCHDOG_MS:
                return self._nack(seq, msg, wire.NackCode.BAD_VALUE)
            self.enabled, self.watchdog_tripped, self.dac = True, False, (0, 0)
            self.watchdog_s, self.last_command_at = msg.watchdog_ms / 1000.0, now
        elif isinstance(msg, wire.Disable):
            self.enabled, self.dac = False, (0, 0)
        elif isinstance(msg, wire.Command):
            if not self.enabled:
                return self._nack(seq, msg, wire.NackCode.NOT_ENABLED)
            self.dac, self.last_command_at = (msg.dac_x, msg.dac_gamma), now
            self.applied.append((seq, msg.dac_x, msg.dac_gamma))
            self.commands_applied += 1
            return b""   # a command is answered by the next report, not by an ack
        elif isinstance(msg, wire.Poll):
            return self.tick(now) if not self.paced else self.report()
        else:
            return self._nack(seq, msg, wire.NackCode.UNEXPECTED)
        return self._send(wire.Ack(seq, msg.TYPE))

    def _nack(self, seq: int, msg: wire.Message, code: wire.NackCode) -> bytes:
        return self._send(wire.Nack(seq, msg.TYPE, code))

    # --- sampling --------------------------------------------------------------------------
    def tick(self, now: float) -> bytes:
        """One sampling period: watchdog, outputs held over the period, then the report."""
        self._watchdog(now)
        self.plant.step(*self.applied_v)
        # a board without a clock is at the end of the period now: the report must say whether
        # the watchdog expires at that instant
        self._watchdog(now if self.paced else self.plant.time)
        return self.report()

    def _watchdog(self, now: float) -> None:
        # 1e-9: in step mode `now` is a multiple of the period; rounding must not delay a trip
        if self.enabled and now - self.last_command_at >= self.watchdog_s - 1e-9:
            self.enabled, self.watchdog_tripped, self.dac = False, True, (0, 0)
            self.tripped_at = now

    def watchdog_deadline(self) -> float | None:
        """When the watchdog expires unless a Command comes first (None while disabled): a
        paced board's timer trips it then, not at the next period."""
        return self.last_command_at + self.watchdog_s if self.enabled else None

    check_watchdog = _watchdog

    def counts(self) -> list[int]:
        measured = self.model.measure(np.asarray([self.sensors.measure(self.plant.state)]))[0]
        return [int(c) for c in np.rint(measured / self._resolution)]

    def report(self) -> bytes:
        status = (wire.STATUS_ENABLED if self.enabled else 0) \
            | (wire.STATUS_WATCHDOG if self.watchdog_tripped else 0)
        dac = self.dac if self.enabled else (0, 0)
        return self._send(wire.Report(self.plant.steps % 2**32, *self.counts(), *dac, status,
                                      self.decoder.errors % 65536))

    def snapshot(self) -> BoardSnapshot:
        return BoardSnapshot(self.plant.steps, self.plant.time, self.applied_v, self.enabled,
                             self.watchdog_tripped, self.decoder.errors, self.decoder.last_error,
                             self.plant.state.copy(), self.commands_applied,
                             self.decoder.stale, self.tripped_at)


class BoardEmulator:
    """A BoardFirmware behind a pseudo-terminal, run by a thread; a context manager.

    `start()` returns the device path a SerialDriver opens. `paced=False` makes the board step
    only when polled. `inject(raw)` puts raw bytes on the wire toward the host (corruption
    tests); `kill()` closes the board's end at once, as a board losing power would."""

    def __init__(self, config: CraneConfig | None = None, effects: Sequence[EffectSpec] = (), *,
                 paced: bool = True, period_s: float = CONTROL_DT,
                 watchdog_ms: int = DEFAULT_WATCHDOG_MS, sensors: str = "realistic",
                 noise_counts: float = 0.0, seed: int | None = None,
                 start: dict[str, float] | None = None, realtime: bool = False) -> None:
        if not 1 <= watchdog_ms <= MAX_WATCHDOG_MS:
            raise InputError(f"watchdog_ms must be in 1..{MAX_WATCHDOG_MS}, got {watchdog_ms}")
        if not period_s > 0:
            raise InputError(f"period_s must be > 0, got {period_s}")
        model = CraneModel.from_config(config or default_config(), tuple(effects))
        self.firmware = BoardFirmware(
            model, Sensors(mode=sensors, noise_counts=noise_counts, seed=seed),
            start=dict(start or {"x": 0.3}), period_s=period_s, paced=paced,
            watchdog_ms=watchdog_ms)
        # compile (or load) the plant kernel now, not on the first period
        Plant(self.firmware.plant.params, self.firmware.plant.state, dt=period_s).step(0.0, 0.0)
        self.device = ""
        self.tx_dropped = 0
        self.realtime = realtime   # ask for SCHED_FIFO; becomes False where it is not permitted
        self._lock = threading.Lock()
        self._tx = bytearray()
        self._master = self._slave = -1
        self._thread: threading.Thread | None = None
        self._wake_r, self._wake_w = -1, -1
        self._t0 = 0.0

    # --- lifecycle ---------------------------------------------------------------------------
    def start(self) -> str:
        self._master, self._slave = os.openpty()
        # raw line discipline: no echo, no CR/LF translation, no signals from the binary stream
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.device = os.ttyname(self._slave)
        # a byte on this pipe wakes the board's thread: to stop, or to send injected bytes
        self._wake_r, self._wake_w = os.pipe()
        self._stopping = False
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="board-emulator", daemon=True)
        self._thread.start()
        return self.device

    def stop(self) -> None:
        if self._thread is not None:
            self._stopping = True
            os.write(self._wake_w, b"x")
            self._thread.join(5.0)
            self._thread = None
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = self._wake_r = self._wake_w = -1

    kill = stop   # the host sees the same thing either way: its end of the pty hangs up

    def __enter__(self) -> "BoardEmulator":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # --- inspection and fault injection ------------------------------------------------------
    def snapshot(self) -> BoardSnapshot:
        with self._lock:
            return self.firmware.snapshot()

    def inject(self, raw: bytes) -> None:
        """Send raw bytes toward the host now, between whole frames."""
        with self._lock:
            self._tx += raw
        os.write(self._wake_w, b"w")

    def now(self) -> float:
        """Board time: the monotonic clock when paced, else the plant's own time."""
        if self.firmware.paced:
            return time.monotonic() - self._t0
        return self.firmware.plant.time

    # --- the board's main loop -----------------------------------------------------------------
    def _run(self) -> None:
        self._ask_realtime()
        selector = selectors.DefaultSelector()
        selector.register(self._master, selectors.EVENT_READ, "host")
        selector.register(self._wake_r, selectors.EVENT_READ, "wake")
        next_tick = self.firmware.period_s
        while True:
            # the selector rounds its time-out up to whole milliseconds: wake early, then sleep
            # the rest precisely, as a board's timer interrupt comes on time
            timeout = self._timeout(next_tick)
            if self._tx:   # a host slow to read: retry the write soon
                timeout = 0.001 if timeout is None else min(timeout, 0.001)
            for key, _ in selector.select(timeout):
                if key.data == "host":
                    self._receive()
                    continue
                os.read(self._wake_r, 64)
                if self._stopping:
                    selector.close()
                    return
            if self.firmware.paced:
                self._watchdog_if_due(selector)
                next_tick = self._tick_if_due(next_tick)
            self._flush()

    def _ask_realtime(self) -> None:
        if self.realtime:
            self.realtime = request_fifo(REALTIME_PRIORITY)

    def _timeout(self, next_tick: float) -> float | None:
        """Until the next period or the watchdog's expiry, less the selector's early wake."""
        if not self.firmware.paced:
            return None
        due = next_tick
        with self._lock:
            expiry = self.firmware.watchdog_deadline()
        if expiry is not None:
            due = min(due, expiry)
        return max(0.0, due - self.now() - SELECT_EARLY_S)

    def _watchdog_if_due(self, selector) -> None:
        """Trip the watchdog at its expiry, as a board's timer would; a Command that arrived
        while the thread slept toward it renews it instead."""
        with self._lock:
            expiry = self.firmware.watchdog_deadline()
        if expiry is None or expiry - self.now() > SELECT_EARLY_S:
            return
        time.sleep(max(0.0, expiry - self.now()))
        for key, _ in selector.select(0):
            if key.data == "host":
                self._receive()
        with self._lock:
            self.firmware.check_watchdog(self.now())

    def _tick_if_due(self, next_tick: float) -> float:
        """Run the period that is due, if one is; returns the next deadline."""
        if next_tick - self.now() > SELECT_EARLY_S:
            return next_tick
        time.sleep(max(0.0, next_tick - self.now()))
        with self._lock:
            self._queue(self.firmware.tick(self.now()))
        # deadlines stay on the k·period grid; missed periods are skipped, not replayed in a burst
        period = self.firmware.period_s
        return next_tick + period * (int((self.now() - next_tick) / period) + 1)

    def _receive(self) -> None:
        try:
            data = os.read(self._master, 4096)
        except BlockingIOError:
            return
        except OSError:   # EIO: no process holds the host end; nothing to hear
            time.sleep(0.001)
            return
        with self._lock:
            self._queue(self.firmware.receive(data, self.now()))

    def _queue(self, frames: bytes) -> None:
        if len(self._tx) + len(frames) > TX_BACKLOG_LIMIT:
            self.tx_dropped += 1   # the host is not reading: drop whole frames, like a UART FIFO
            return
        self._tx += frames

    def _flush(self) -> None:
        with self._lock:
            if not self._tx:
                return
            try:
                written = os.write(self._master, self._tx)
            except (BlockingIOError, OSError):
                return
            del self._tx[:written]


def open_emulator(*args, **kwargs) -> BoardEmulator:
    """A started BoardEmulator; DriverError if the OS has no pseudo-terminals to give."""
    emulator = BoardEmulator(*args, **kwargs)
    try:
        emulator.start()
    except OSError as exc:
        raise DriverError(f"cannot create a pseudo-terminal for the board emulator: {exc}") \
            from exc
    return emulator
