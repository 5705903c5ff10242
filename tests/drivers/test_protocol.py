"""The wire protocol: CRC against its catalogue value, round trips, and every kind of corruption
refused without losing the frames around it."""

import struct

import pytest
from hypothesis import given, settings, strategies as st

from antiswing.drivers import protocol as wire
from antiswing.errors import ProtocolError

FIELD_RANGES = {"B": (0, 2**8 - 1), "H": (0, 2**16 - 1), "I": (0, 2**32 - 1),
                "h": (-2**15, 2**15 - 1), "i": (-2**31, 2**31 - 1)}
MESSAGE_TYPES = [wire.Hello, wire.Enable, wire.Disable, wire.Command, wire.Poll, wire.Info,
                 wire.Report, wire.Ack, wire.Nack]


def crc16_bitwise(data: bytes) -> int:
    """CRC-16/CCITT-FALSE computed bit by bit from its definition (poly 0x1021, init 0xFFFF)."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


@st.composite
def messages(draw, types=MESSAGE_TYPES):
    cls = draw(st.sampled_from(types))
    fields = [draw(st.integers(*FIELD_RANGES[code])) for code in cls.LAYOUT.format[1:]]
    return cls(*fields)


frames = st.tuples(messages(), st.integers(0, 255))


def decode_all(data: bytes) -> tuple[list[wire.Frame], wire.Decoder]:
    decoder = wire.Decoder()
    return decoder.feed(data), decoder


def test_crc_matches_the_catalogue_check_value():
    # CRC-16/CCITT-FALSE ("CRC-16/IBM-3740") of the ASCII digits 1..9 is 0x29B1
    assert wire.crc16(b"123456789") == 0x29B1 == crc16_bitwise(b"123456789")


@given(st.binary(max_size=64))
def test_crc_equals_the_bitwise_definition(data):
    assert wire.crc16(data) == crc16_bitwise(data)


def test_frame_layout_is_the_documented_one():
    raw = wire.encode(wire.Command(dac_x=1000, dac_gamma=-2), seq=5)
    body = bytes([4, 5, 0x04]) + struct.pack(">hh", 1000, -2)
    assert raw == bytes([0x7E]) + body + crc16_bitwise(body).to_bytes(2, "big")


@given(frames)
def test_every_message_round_trips(frame):
    message, seq = frame
    raw = wire.encode(message, seq)
    assert raw.count(wire.SYNC) == 1 and raw[0] == wire.SYNC   # stuffing hides every other 0x7E
    decoded, decoder = decode_all(raw)
    assert decoded == [wire.Frame(seq, message)]
    assert decoder.errors == 0 and decoder.pending == 0


@given(st.lists(frames, min_size=1, max_size=8), st.data())
def test_a_stream_decodes_the_same_however_it_is_split(items, data):
    stream = b"".join(wire.encode(m, s) for m, s in items)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=6)))
    decoder, out = wire.Decoder(), []
    for a, b in zip([0] + cuts, cuts + [len(stream)]):
        out += decoder.feed(stream[a:b])
    assert [(f.message, f.seq) for f in out] == items
    assert decoder.errors == 0


@given(frames, frames, st.data())
def test_a_flipped_bit_is_refused_and_the_next_frame_survives(bad, good, data):
    raw = bytearray(wire.encode(*bad))
    bit = data.draw(st.integers(0, 8 * len(raw) - 1))
    raw[bit // 8] ^= 1 << (bit % 8)
    decoded, decoder = decode_all(bytes(raw) + wire.encode(*good))
    assert decoded == [wire.Frame(good[1], good[0])]
    assert decoder.errors >= 1 and decoder.last_error


@given(frames, frames, st.data())
def test_a_truncated_frame_is_refused_and_the_next_frame_survives(cut, good, data):
    raw = wire.encode(*cut)
    keep = data.draw(st.integers(1, len(raw) - 1))
    decoded, decoder = decode_all(raw[:keep] + wire.encode(*good))
    assert decoded == [wire.Frame(good[1], good[0])]
    assert decoder.errors == 1 and "truncated" in decoder.last_error


@given(frames, frames, st.binary(min_size=1, max_size=40))
def test_garbage_between_frames_is_counted_and_skipped(first, second, garbage):
    stream = wire.encode(*first) + garbage + wire.encode(*second)
    decoded, decoder = decode_all(stream)
    assert decoded == [wire.Frame(first[1], first[0]), wire.Frame(second[1], second[0])]
    assert 1 <= decoder.errors <= garbage.count(wire.SYNC) + 1


def test_garbage_arriving_in_pieces_counts_once():
    decoder = wire.Decoder()
    for piece in (b"\x01\x02", b"\x03", b"\x04\x05"):
        assert decoder.feed(piece) == []
    assert decoder.feed(wire.encode(wire.Poll(), 1)) == [wire.Frame(1, wire.Poll())]
    assert decoder.errors == 1 and "outside any frame" in decoder.last_error


def _frame_with_valid_crc(length: int, seq: int, type_code: int, payload: bytes) -> bytes:
    body = bytes([length, seq, type_code]) + payload
    return bytes([wire.SYNC]) + wire._escape(body + wire.crc16(body).to_bytes(2, "big"))


@pytest.mark.parametrize("length, type_code, payload, reason", [
    (5, wire.MsgType.COMMAND, b"\x00\x01\x00\x02\x00", "wrong length 5 for COMMAND"),
    (3, wire.MsgType.COMMAND, b"\x00\x01\x00", "wrong length 3 for COMMAND"),
    (0, 0x42, b"", "unknown message type 0x42"),
])
def test_a_well_formed_frame_with_a_wrong_header_is_refused(length, type_code, payload, reason):
    good = wire.encode(wire.Command(7, 8), seq=3)
    decoded, decoder = decode_all(_frame_with_valid_crc(length, 2, type_code, payload) + good)
    assert decoded == [wire.Frame(3, wire.Command(7, 8))]
    assert decoder.errors == 1 and reason in decoder.last_error


def test_a_bad_crc_is_named_in_the_error():
    raw = bytearray(wire.encode(wire.Command(100, 200), seq=9))
    raw[-1] ^= 0x01
    decoded, decoder = decode_all(bytes(raw))
    assert decoded == [] and "CRC mismatch in COMMAND frame seq 9" in decoder.last_error


@given(st.binary(max_size=300))
@settings(max_examples=200)
def test_arbitrary_bytes_never_raise(noise):
    decoder = wire.Decoder()
    decoder.feed(noise)
    assert decoder.pending <= len(noise)


def test_gaps_in_the_peer_sequence_are_counted():
    stream = b"".join(wire.encode(wire.Poll(), seq) for seq in (254, 255, 0, 3))
    decoded, decoder = decode_all(stream)
    assert [f.seq for f in decoded] == [254, 255, 0, 3]
    assert decoder.missed == 2 and decoder.errors == 0


def test_dac_counts_span_plus_minus_ten_volts_and_saturate():
    assert wire.volts_to_dac(10.0) == 32767 and wire.volts_to_dac(-10.0) == -32767
    assert wire.volts_to_dac(25.0) == 32767 and wire.volts_to_dac(-1e9) == -32767
    assert wire.volts_to_dac(0.0) == 0
    assert wire.dac_to_volts(wire.volts_to_dac(3.3)) == pytest.approx(3.3, abs=10 / 32767 / 2)
    assert wire.dac_to_volts(-32768) == -10.0


def test_encoding_a_field_out_of_range_names_the_message():
    with pytest.raises(ProtocolError, match="cannot encode COMMAND"):
        wire.encode(wire.Command(40000, 0), seq=0)
    with pytest.raises(ProtocolError, match="sequence number must be 0..255"):
        wire.encode(wire.Poll(), seq=256)


def test_in_order_decoding_drops_repeated_and_overtaken_frames_and_a_hello_restarts_it():
    seqs = [10, 11, 11, 9, 12, 200, 3]
    stream = b"".join(wire.encode(wire.Command(s, 0), s) for s in seqs)
    decoder = wire.Decoder(in_order=True)
    assert [f.seq for f in decoder.feed(stream)] == [10, 11, 12]   # 200 is 188 behind 12...
    assert decoder.stale == 4 and decoder.missed == 0
    # ... and a new session's Hello, from any seq, starts the sequence afresh
    assert [f.seq for f in decoder.feed(wire.encode(wire.Hello(), 0)
                                        + wire.encode(wire.Poll(), 1))] == [0, 1]
    plain = wire.Decoder()
    assert [f.seq for f in plain.feed(stream)] == seqs and plain.missed == 2 + 58
