"""Serial protocol: CRC parameters, golden frames derived by hand, streaming decoder fuzzing."""

import struct

from hypothesis import given
from hypothesis import strategies as st

from drivers import serial_protocol as sp
from drivers.messages import ClearFaults, Command, Estop, Heartbeat, Telemetry


def crc16_xmodem_bitwise(data: bytes) -> int:
    """CRC-16/XMODEM from its parameters (poly 0x1021, init 0, no reflection, no xorout)."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def test_crc_is_xmodem():
    assert crc16_xmodem_bitwise(b"123456789") == 0x31C3  # the catalogue's check value
    assert sp.crc16(b"123456789") == 0x31C3
    assert sp.crc16(b"\x0e\x34\x12") == crc16_xmodem_bitwise(b"\x0e\x34\x12")


def test_estop_golden_frame():
    # payload: type 02, seq 0005 -> 05 00, CRC of 02 05 00 (big-endian) = 91 95
    assert crc16_xmodem_bitwise(bytes.fromhex("020500")) == 0x9195
    # COBS: the zero at offset 2 splits [02 05] and [91 95]: 03 02 05 03 91 95, then 00
    assert sp.encode(Estop(), seq=5) == bytes.fromhex("03 0205 03 9195 00")


def test_clear_faults_golden_frame():
    assert crc16_xmodem_bitwise(bytes.fromhex("180500")) == 0x1537
    assert sp.encode(ClearFaults(), seq=5) == bytes.fromhex("03 1805 03 1537 00")


def test_command_golden_frame():
    # type 0e, seq 1234 -> 34 12, v_pitch 12500 mV d4 30, v_yaw -3800 mV 28 f1, flags 01
    payload = bytes.fromhex("0e 3412 d430 28f1 01")
    assert crc16_xmodem_bitwise(payload) == 0x1A25
    # no zero in payload + CRC (10 bytes): a single COBS block, code 0x0b (10 + 1)
    assert sp.encode(Command(0x1234, 12.5, -3.8, True)) == bytes.fromhex(
        "0b 0e3412d43028f1011a25 00"
    )


def test_telemetry_golden_frame():
    # type 09, seq 0105 -> 05 01, tick 70000 = 0x00011170 -> 70 11 01 00, pitch -5 ->
    # fb ff ff ff, yaw -1 -> ff ff ff ff, status 03, faults 02
    payload = bytes.fromhex("09 0501 70110100 fbffffff ffffffff 03 02")
    crc = crc16_xmodem_bitwise(payload)
    assert crc == 0xB32E
    # the only zero is at offset 6 (tick's top byte): blocks [09 05 01 70 11 01] (code 07)
    # and [fb ff ff ff ff ff ff ff 03 02 b3 2e] (12 bytes, code 0d)
    expected = bytes.fromhex("07 090501701101 0d fbffffffffffffff0302b32e 00")
    assert sp.encode(Telemetry(70000, -5, -1, 3, 2), seq=0x0105) == expected


def test_heartbeat_golden_frame():
    # type 01, seq 0005, state 01, faults 00, last cmd 0007, rx errors 0003, decim 01, ver 01
    payload = bytes.fromhex("01 0500 01 00 0700 0300 01 01")
    assert crc16_xmodem_bitwise(payload) == 0x2D67
    expected = bytes.fromhex("03 0105 02 01 02 07 02 03 05 0101 2d67 00")
    assert sp.encode(Heartbeat(1, 0, 7, 3, 1), seq=5) == expected


def test_decoder_reads_golden_frames():
    d = sp.FrameDecoder()
    out = d.feed(bytes.fromhex("0b0e3412d43028f1011a250003020503919500"))
    assert out == [(0x1234, Command(0x1234, 12.5, -3.8, True)), (5, Estop())]


def test_decoder_counts_each_kind_of_bad_frame():
    d = sp.FrameDecoder()
    good = sp.encode(Estop(), seq=1)
    bad_crc = bytearray(good)
    bad_crc[1] ^= 0x01  # the type byte: still valid COBS, CRC no longer matches
    bad_type = _frame(bytes([0x7F, 2, 0]))
    bad_len = _frame(bytes([sp.TYPE_ESTOP, 3, 0, 0xAA]))
    d.feed(good + bytes(bad_crc) + b"\x05\x01\x00" + bad_type + bad_len + b"\xff" * 300 + b"\x00")
    s = d.stats
    assert (s.frames, s.bad_crc, s.bad_cobs, s.unknown_type, s.bad_length) == (1, 1, 1, 1, 2)
    assert d.feed(sp.encode(Estop(), seq=2)) == [(2, Estop())]


def _frame(payload: bytes) -> bytes:
    from cobs import cobs

    return cobs.encode(payload + struct.pack(">H", crc16_xmodem_bitwise(payload))) + b"\x00"


def test_decoder_counts_sequence_gaps():
    d = sp.FrameDecoder()
    for seq in (1, 2, 5, 6):
        d.feed(sp.encode(Estop(), seq=seq))
    assert (d.stats.seq_gaps, d.stats.frames_missed) == (1, 2)


def test_unsynced_decoder_skips_to_the_first_zero():
    d = sp.FrameDecoder(synced=False)
    frame = sp.encode(Estop(), seq=1)
    assert d.feed(frame[3:] + frame) == [(1, Estop())]
    assert d.stats.bad_frames == 0 and d.stats.skipped_bytes == len(frame) - 4


messages = st.one_of(
    st.builds(Estop),
    st.builds(ClearFaults),
    st.builds(
        Telemetry,
        st.integers(0, 2**32 - 1),
        st.integers(-(2**31), 2**31 - 1),
        st.integers(-(2**31), 2**31 - 1),
        st.integers(0, 255),
        st.integers(0, 255),
    ),
    st.builds(
        Heartbeat,
        st.integers(0, 2),
        st.integers(0, 255),
        st.integers(0, 0xFFFF),
        st.integers(0, 0xFFFF),
        st.integers(1, 255),
    ),
)


@given(st.binary(max_size=600), st.integers(1, 64))
def test_decoder_never_raises_on_garbage(data, chunk):
    d = sp.FrameDecoder()
    for i in range(0, len(data), chunk):
        for _, m in d.feed(data[i : i + chunk]):
            assert m is not None
    assert len(d._buf) <= sp.MAX_ENCODED_LENGTH


@given(st.binary(max_size=300), st.lists(messages, min_size=1, max_size=8), st.integers(1, 40))
def test_valid_frames_after_garbage_are_decoded(garbage, msgs, chunk):
    d = sp.FrameDecoder()
    stream = garbage + b"\x00" + b"".join(sp.encode(m, seq=i) for i, m in enumerate(msgs))
    got = []
    for i in range(0, len(stream), chunk):
        got += d.feed(stream[i : i + chunk])
    assert [m for _, m in got[-len(msgs) :]] == msgs
