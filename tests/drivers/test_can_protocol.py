"""CAN protocol: golden bytes derived by hand from PROTOCOL.md, and decoder fuzzing."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers import can_protocol as cp
from drivers.messages import ClearFaults, Command, Estop, Fault, Heartbeat, Status, Telemetry


def test_ids_follow_odrive_layout():
    # node 1: 0b000001 << 5 = 0x020, plus the 5-bit command id
    assert cp.arbitration_id(1, cp.CMD_HEARTBEAT) == 0x021
    assert cp.arbitration_id(1, cp.CMD_ESTOP) == 0x022
    assert cp.arbitration_id(1, cp.CMD_TELEMETRY) == 0x029
    assert cp.arbitration_id(1, cp.CMD_COMMAND) == 0x02E
    assert cp.arbitration_id(1, cp.CMD_CLEAR_FAULTS) == 0x038
    assert cp.arbitration_id(63, 31) == 0x7FF
    assert cp.split_id(0x7E9) == (63, 9)
    with pytest.raises(ValueError):
        cp.arbitration_id(64, 1)


def test_dbc_ids_are_the_command_ids():
    names = {m.frame_id: m.name for m in cp.database().messages}
    assert names == {1: "Heartbeat", 2: "Estop", 9: "Telemetry", 14: "Command", 24: "ClearFaults"}


def test_command_golden_bytes():
    # v_pitch 12.5 V = 12500 mV = 0x30D4 -> d4 30; v_yaw -3.8 V = -3800 = 0xF128 -> 28 f1;
    # seq 0x1234 -> 34 12; enable -> 01. DLC 7.
    arb, data = cp.encode(Command(0x1234, 12.5, -3.8, True), node_id=1)
    assert arb == 0x02E
    assert data == bytes.fromhex("d430 28f1 3412 01")
    assert cp.decode(arb, data) == Command(0x1234, 12.5, -3.8, True)


def test_command_voltage_is_limited_to_the_wire_range():
    _, data = cp.encode(Command(0, 100.0, -100.0, False))
    assert data == bytes.fromhex("ff7f 0080 0000 00")  # +32767 mV, -32768 mV


def test_telemetry_golden_bytes():
    # pitch -5 -> int16 fffb -> fb ff; yaw 0x012345 -> int24 45 23 01; tick 70000 wraps to
    # 70000 - 65536 = 4464 = 0x1170 -> 70 11; byte 7: enabled (bit 0) | watchdog (bit 4).
    m = Telemetry(tick=70000, pitch_counts=-5, yaw_counts=0x012345, status=1, faults=1)
    arb, data = cp.encode(m, node_id=2)
    assert arb == 0x049
    assert data == bytes.fromhex("fbff 452301 7011 11")
    back = cp.decode(arb, data, node_id=2)
    assert back == Telemetry(4464, -5, 0x012345, int(Status.ENABLED), int(Fault.WATCHDOG))


def test_telemetry_negative_yaw_wraps_in_24_bits():
    _, data = cp.encode(Telemetry(0, 0, -2, 0, 0))
    assert data[2:5] == bytes.fromhex("feffff")
    assert cp.decode(0x029, data).yaw_counts == -2


def test_heartbeat_golden_bytes():
    # state 2, faults estop (bit 9 -> byte 1 = 0x02), last seq 0x0102, rx errors 7,
    # decimation 1, protocol version 1.
    arb, data = cp.encode(Heartbeat(2, int(Fault.ESTOP), 0x0102, 7, 1, 1))
    assert arb == 0x021
    assert data == bytes.fromhex("02 02 0201 0700 01 01")
    assert cp.decode(arb, data) == Heartbeat(2, int(Fault.ESTOP), 0x0102, 7, 1, 1)


def test_empty_messages():
    assert cp.encode(Estop()) == (0x022, b"")
    assert cp.encode(ClearFaults()) == (0x038, b"")
    assert cp.decode(0x022, b"") == Estop()
    assert cp.decode(0x038, b"") == ClearFaults()


@pytest.mark.parametrize(
    ("arb", "data"),
    [
        (0x02E, bytes(8)),  # command with DLC 8
        (0x029, bytes(7)),  # short telemetry
        (0x022, b"\x00"),  # estop with data
        (0x02F, bytes(8)),  # unknown command id 0x0F
        (0x04E, bytes(7)),  # node 2's command, we are node 1
        (0x021, bytes.fromhex("0900000000000101")),  # heartbeat state 9
    ],
)
def test_bad_frames_raise_decode_error(arb, data):
    with pytest.raises(cp.CanDecodeError):
        cp.decode(arb, data)


@given(st.integers(0, 0x7FF), st.binary(max_size=8))
def test_decoder_never_raises_anything_else(arb, data):
    try:
        cp.decode(arb, data, node_id=None)
    except cp.CanDecodeError:
        pass


@given(
    st.integers(0, 0xFFFF),
    st.integers(-32768, 32767),
    st.integers(-32768, 32767),
    st.booleans(),
)
def test_command_round_trip(seq, mv_pitch, mv_yaw, enable):
    m = Command(seq, mv_pitch / 1000, mv_yaw / 1000, enable)
    assert cp.decode(*cp.encode(m)) == m
