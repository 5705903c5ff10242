"""The interface board's wire protocol: frames, CRC, message encoding and an incremental decoder.

A frame on the wire is a sync byte 0x7E followed by the escaped body

    length (1) | seq (1) | type (1) | payload (length) | CRC-16/CCITT-FALSE (2, big-endian)

The CRC covers length, seq, type and payload. Inside the body, 0x7E and 0x7D are sent as 0x7D
followed by the byte XOR 0x20 (HDLC byte stuffing), so a sync byte can only ever start a frame:
after any corruption the decoder resynchronises at the next 0x7E and a damaged frame can never
swallow the one after it. Every message type has a fixed payload length, so a wrong length is
refused from the header alone. docs/wire_protocol.md has the tables.
"""

from __future__ import annotations

import binascii
import dataclasses
import enum
import struct
from typing import ClassVar

from antiswing.errors import ProtocolError

SYNC = 0x7E
ESCAPE = 0x7D
ESCAPE_XOR = 0x20
HEADER_SIZE = 3          # length, seq, type
CRC_SIZE = 2
PROTOCOL_VERSION = 1

DAC_FULL_SCALE_V = 10.0  # a DAC count of ±DAC_MAX_COUNT is ±10 V
DAC_MAX_COUNT = 32767

# Board status bits (Report.status)
STATUS_ENABLED = 0x01    # amplifiers on, DAC outputs drive the motors
STATUS_WATCHDOG = 0x02   # the watchdog tripped; latched until the next Enable
# Info.flags
INFO_PACED = 0x01        # the board samples on its own clock and streams reports;
                         # without it, each Poll advances the board by one period


class MsgType(enum.IntEnum):
    HELLO = 0x01
    ENABLE = 0x02
    DISABLE = 0x03
    COMMAND = 0x04
    POLL = 0x05
    INFO = 0x81
    REPORT = 0x82
    ACK = 0x83
    NACK = 0x84


class NackCode(enum.IntEnum):
    NOT_ENABLED = 1      # a Command while the amplifiers are off
    BAD_VALUE = 2        # a field out of its documented range
    UNEXPECTED = 3       # a message only the board sends


_MESSAGES: dict[int, type] = {}


def _message(msg_type: MsgType, layout: str):
    """Register a message dataclass with its type code and big-endian payload layout."""
    def decorate(cls):
        cls = dataclasses.dataclass(frozen=True, slots=True)(cls)
        cls.TYPE, cls.LAYOUT = msg_type, struct.Struct(">" + layout)
        _MESSAGES[msg_type] = cls
        return cls
    return decorate


class Message:
    TYPE: ClassVar[MsgType]
    LAYOUT: ClassVar[struct.Struct]

    def payload(self) -> bytes:
        values = [getattr(self, field.name) for field in dataclasses.fields(self)]
        try:
            return self.LAYOUT.pack(*values)
        except struct.error as exc:
            raise ProtocolError(f"cannot encode {self.TYPE.name}: {exc} (fields {values})") from exc


# --- host -> board --------------------------------------------------------------------------
@_message(MsgType.HELLO, "")
class Hello(Message):
    """Who are you? Answered by Info."""


@_message(MsgType.ENABLE, "H")
class Enable(Message):
    """Amplifiers on, watchdog armed with `watchdog_ms` (1..1000); clears a tripped watchdog."""
    watchdog_ms: int


@_message(MsgType.DISABLE, "")
class Disable(Message):
    """Outputs to zero, amplifiers off."""


@_message(MsgType.COMMAND, "hh")
class Command(Message):
    """DAC outputs in counts of ±10 V full scale; renews the watchdog."""
    dac_x: int
    dac_gamma: int


@_message(MsgType.POLL, "")
class Poll(Message):
    """Send a Report now (a board without its own clock first advances one period)."""


# --- board -> host --------------------------------------------------------------------------
@_message(MsgType.INFO, "BBBBIH")
class Info(Message):
    reply_to: int        # seq of the Hello answered
    version: int
    flags: int           # INFO_* bits
    edges_per_line: int  # quadrature decoding: counts per encoder line (1, 2 or 4)
    period_us: int       # sampling period
    watchdog_ms: int     # default watchdog time


@_message(MsgType.REPORT, "IiiiihhBH")
class Report(Message):
    tick: int            # sampling periods since power-on
    x: int               # encoder counts
    gamma: int
    phi: int
    theta: int
    dac_x: int           # the outputs applied during the period that starts now
    dac_gamma: int
    status: int          # STATUS_* bits
    rx_errors: int       # corrupted frames the board has received (wraps at 65536)


@_message(MsgType.ACK, "BB")
class Ack(Message):
    reply_to: int
    of_type: int


@_message(MsgType.NACK, "BBB")
class Nack(Message):
    reply_to: int
    of_type: int
    code: int


@dataclasses.dataclass(frozen=True, slots=True)
class Frame:
    seq: int
    message: Message


def volts_to_dac(volts: float) -> int:
    """DAC counts of a voltage, saturating at ±10 V as the converter does."""
    counts = round(volts / DAC_FULL_SCALE_V * DAC_MAX_COUNT)
    return max(-DAC_MAX_COUNT, min(DAC_MAX_COUNT, counts))


def dac_to_volts(counts: int) -> float:
    return max(-DAC_MAX_COUNT, min(DAC_MAX_COUNT, counts)) * DAC_FULL_SCALE_V / DAC_MAX_COUNT


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection."""
    return binascii.crc_hqx(data, 0xFFFF)


def _escape(body: bytes) -> bytes:
    # ESCAPE first: the escapes that the second replacement inserts must stay as they are
    return body.replace(b"\x7d", b"\x7d\x5d").replace(b"\x7e", b"\x7d\x5e")


def encode(message: Message, seq: int) -> bytes:
    """The wire bytes of one frame."""
    if not 0 <= seq <= 255:
        raise ProtocolError(f"sequence number must be 0..255, got {seq}")
    payload = message.payload()
    body = bytes((len(payload), seq, message.TYPE)) + payload
    return bytes((SYNC,)) + _escape(body + crc16(body).to_bytes(2, "big"))


class _Corrupt(Exception):
    """A frame candidate is refused (internal to the decoder: counted, never raised out)."""


def _check_header(length: int, type_code: int) -> None:
    cls = _MESSAGES.get(type_code)
    if cls is None:
        raise _Corrupt(f"unknown message type 0x{type_code:02x}")
    if length != cls.LAYOUT.size:
        raise _Corrupt(f"wrong length {length} for {cls.TYPE.name} (expected {cls.LAYOUT.size})")


def _unescape_frame(data: bytearray, start: int, end: int) -> tuple[bytes | None, int]:
    """Unescape the body from data[start:end] until the length field says it is complete.

    Returns (body, index after it), or (None, end) when the bytes run out first."""
    out = bytearray()
    need = HEADER_SIZE
    i = start
    while len(out) < need:
        if i >= end:
            return None, end
        byte = data[i]
        i += 1
        if byte == ESCAPE:
            if i >= end:
                return None, end
            byte = data[i] ^ ESCAPE_XOR
            i += 1
            if byte not in (SYNC, ESCAPE):
                raise _Corrupt(f"invalid escape 0x7d 0x{byte ^ ESCAPE_XOR:02x}")
        out.append(byte)
        if len(out) == HEADER_SIZE:
            _check_header(out[0], out[2])
            need = HEADER_SIZE + out[0] + CRC_SIZE
    return bytes(out), i


def _parse(body: bytes) -> Frame:
    length, seq, type_code = body[0], body[1], body[2]
    content, crc = body[:HEADER_SIZE + length], int.from_bytes(body[-CRC_SIZE:], "big")
    if crc16(content) != crc:
        raise _Corrupt(f"CRC mismatch in {MsgType(type_code).name} frame seq {seq}")
    cls = _MESSAGES[type_code]
    return Frame(seq, cls(*cls.LAYOUT.unpack(content[HEADER_SIZE:])))


class Decoder:
    """Incremental frame decoder: feed it bytes as they come, get the frames that completed.

    Nothing corrupted is ever returned. `errors` counts refused stretches of the stream (a frame
    failing its checks, bytes outside any frame), `last_error` says why the latest was refused,
    `missed` counts frames missing from the peer's sequence numbers. With `in_order`, a frame
    whose seq is not ahead of the last one returned (by 1..127: a repeated frame, or one that
    was overtaken) is dropped and counted in `stale`: a delayed Command or Enable must never
    act after a newer frame did. A Hello starts the sequence afresh (a new session: the host
counts from 0 again), as does `restart()`."""

    def __init__(self, in_order: bool = False) -> None:
        self._buf = bytearray()
        self.in_order = in_order
        self.frames = 0
        self.errors = 0
        self.last_error = ""
        self.missed = 0
        self.stale = 0
        self._next_seq: int | None = None
        # inside a refused stretch: the bytes up to the next sync belong to it, not counted again
        self._skipping = False

    @property
    def pending(self) -> int:
        """Bytes held while waiting for the rest of a frame."""
        return len(self._buf)

    def _refuse(self, reason: str) -> None:
        self.errors += 1
        self.last_error = reason

    def feed(self, data: bytes) -> list[Frame]:
        buf = self._buf
        buf += data
        frames: list[Frame] = []
        while buf:
            start = buf.find(SYNC)
            if start != 0:
                dropped = len(buf) if start < 0 else start
                if not self._skipping:
                    self._refuse(f"{dropped} byte(s) outside any frame")
                self._skipping = start < 0
                del buf[:dropped]
                continue
            self._skipping = False
            end = buf.find(SYNC, 1)
            end = len(buf) if end < 0 else end
            try:
                body, used = _unescape_frame(buf, 1, end)
                if body is None:
                    if end == len(buf):
                        break           # wait for the rest
                    raise _Corrupt(f"truncated frame ({end - 1} byte(s) before the next sync)")
                frame = self._accept(_parse(body))
                if frame is not None:
                    frames.append(frame)
            except _Corrupt as exc:
                self._refuse(str(exc))
                used = end
                self._skipping = end == len(buf)
            del buf[:used]
        return frames

    def _accept(self, frame: Frame) -> Frame | None:
        if isinstance(frame.message, Hello):
            self._next_seq = None   # a Hello opens a session: its sender counts from anywhere
        if self._next_seq is not None:
            gap = (frame.seq - self._next_seq) % 256
            if gap >= 128 and self.in_order:   # behind the last frame: repeated or overtaken
                self.stale += 1
                return None
            self.missed += gap if gap < 128 else 0
        self._next_seq = (frame.seq + 1) % 256
        self.frames += 1
        return frame

    def restart(self) -> None:
        """Forget the peer's sequence: the next frame starts it afresh."""
        self._next_seq = None

    def stats(self) -> dict:
        return {"frames": self.frames, "errors": self.errors, "last_error": self.last_error,
                "missed": self.missed, "stale": self.stale}
