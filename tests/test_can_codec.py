"""The ADS-DV DBC and codec: round trips, signal limits, hand-computed frames, bad frames,
values fitted to their signals, and the bounded memory of bad identifiers."""

from __future__ import annotations

import logging
import math

import can
import pytest
from cantools.database.errors import EncodeError
from hypothesis import given, settings
from hypothesis import strategies as st

from fsai.can.codec import (
    AI2VCU_NAMES,
    Codec,
    ForbiddenIdError,
    check_tx,
    is_forbidden_tx,
    signal_range,
)

CODECS = {v: Codec(v) for v in ("2021", "2026")}


def _frame(frame_id: int, hex_data: str, extended: bool = False) -> can.Message:
    return can.Message(
        arbitration_id=frame_id, data=bytes.fromhex(hex_data), is_extended_id=extended
    )


def _values(signal) -> st.SearchStrategy[float]:
    if signal.is_float:
        return st.floats(signal.minimum, signal.maximum, width=32, allow_nan=False)
    lo = round(signal.minimum / signal.scale)
    hi = round(signal.maximum / signal.scale)
    return st.integers(lo, hi).map(lambda raw: raw * signal.scale)


def _message_values(codec: Codec, name: str) -> st.SearchStrategy[dict[str, float]]:
    message = codec.message(name)
    return st.fixed_dictionaries({s.name: _values(s) for s in message.signals})


@pytest.mark.parametrize("variant", ["2021", "2026"])
@pytest.mark.parametrize("name", CODECS["2021"].names)
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_round_trip_every_message(variant: str, name: str, data: st.DataObject) -> None:
    codec = CODECS[variant]
    values = data.draw(_message_values(codec, name))
    frame = codec.encode(name, values)
    assert len(frame.data) == codec.message(name).length
    decoded = codec.decode_checked(frame)
    assert decoded is not None and decoded.name == name
    for signal in codec.message(name).signals:
        tolerance = (
            1e-6 * max(1.0, abs(values[signal.name])) if signal.is_float else signal.scale / 2
        )
        assert decoded.signals[signal.name] == pytest.approx(values[signal.name], abs=tolerance)


@pytest.mark.parametrize("variant", ["2021", "2026"])
def test_every_signal_limit_encodes_and_one_step_beyond_raises(variant: str) -> None:
    codec = CODECS[variant]
    for name in codec.names:
        message = codec.message(name)
        for signal in message.signals:
            for limit in (signal.minimum, signal.maximum):
                decoded = codec.decode(
                    message.frame_id, codec.encode(name, {signal.name: limit}).data
                )
                assert decoded[signal.name] == pytest.approx(limit, abs=signal.scale / 2)
            raw_max = (2 ** (signal.length - (1 if signal.is_signed else 0))) - 1
            if not signal.is_float and signal.maximum < raw_max * signal.scale:
                with pytest.raises(EncodeError):
                    codec.encode(name, {signal.name: signal.maximum + signal.scale})


def test_vcu_status_example_from_the_bit_table() -> None:
    # 520#0106120000000000: byte 0 bit 0 handshake; byte 1 = 0x06: bits 9 (AS switch) and 10
    # (TS switch); byte 2 = 0x12: AS_STATE (16|4) = 2 AS_READY, AMI_STATE (20|4) = 1 ACCELERATION.
    d = CODECS["2021"].decode_checked(_frame(0x520, "0106120000000000"))
    assert d is not None and d.name == "VCU2AI_Status"
    s = d.signals
    assert (s["HANDSHAKE"], s["AS_SWITCH_STATUS"], s["TS_SWITCH_STATUS"]) == (1, 1, 1)
    assert (s["AS_STATE"], s["AMI_STATE"], s["GO_SIGNAL"], s["SHUTDOWN_REQUEST"]) == (2, 1, 0, 0)
    assert s["FAULT_STATUS"] == 0 and s["SHUTDOWN_CAUSE"] == 0


@pytest.mark.parametrize(
    ("name", "values", "hex_data"),
    [
        # handshake bit 0; MISSION_STATUS 12|2 = 2 -> byte 1 bits 4-5; DIRECTION 14|2 = 1 -> bit 6
        (
            "AI2VCU_Status",
            {"HANDSHAKE": 1, "MISSION_STATUS": 2, "DIRECTION_REQUEST": 1},
            "0160000000000000",
        ),
        # ESTOP_REQUEST bit 8 -> byte 1 = 0x01; VEH_SPEED_DEMAND 56|8 -> byte 7
        ("AI2VCU_Status", {"ESTOP_REQUEST": 1, "VEH_SPEED_DEMAND": 36}, "0001000000000024"),
        ("AI2VCU_Steer", {"STEER_REQUEST": -20.5}, "33ff"),  # -205 = 0xFF33, Intel
        (
            "AI2VCU_Drive_R",
            {"REAR_AXLE_TRQ_REQUEST": 195.0, "REAR_MOTOR_SPEED_MAX": 4000},
            "9e07a00f",
        ),
        ("AI2VCU_Brake", {"HYD_PRESS_F_REQ_pct": 100.0, "HYD_PRESS_R_REQ_pct": 0.5}, "c801"),
        ("VCU2AI_Speeds", {"FL_WHEEL_SPEED": 1250, "RR_WHEEL_SPEED": 1}, "e204000000000100"),
        ("VCU2AI_Brake", {"HYD_PRESS_F_pct": 50.0, "STATUS_BRK": 1, "STATUS_EBS": 2}, "6400000021"),
        ("PCAN_GPS_Acceleration", {"Acceleration_Z": 3.91 * 256}, "0000000000010000"),
    ],
)
def test_frames_computed_by_hand(name: str, values: dict[str, float], hex_data: str) -> None:
    codec = CODECS["2021"]
    data = codec.encode(name, values).data
    assert bytes(data).hex() == hex_data


def test_2026_flags_decode_unsigned_and_as_init_exists() -> None:
    c26 = CODECS["2026"]
    s = c26.decode(0x520, bytes.fromhex("0106000000000000"))
    assert s["HANDSHAKE"] == 1 and s["AS_SWITCH_STATUS"] == 1  # the 2026 DBC marks them signed
    assert s["AS_STATE"] == 0  # AS_INIT
    assert c26.decode_checked(_frame(0x520, "0106000000000000")) is not None
    assert CODECS["2021"].decode_checked(_frame(0x520, "0106000000000000")) is None  # AS_STATE 0
    s = c26.decode(0x520, bytes.fromhex("0000000000000000"))
    assert {"OP_STATE", "TS_STATE", "EBS_STATE"} <= set(s)
    assert c26.message("AI2VCU_Steer").signals[0].maximum == 30
    assert CODECS["2021"].message("AI2VCU_Steer").signals[0].maximum == 21


def test_bad_frames_are_counted_never_raised() -> None:
    codec = Codec()
    bad = [
        _frame(0x520, "010612"),  # wrong DLC
        _frame(0x7FF, "00"),  # unknown id
        _frame(0x520, "0106120000000000", extended=True),  # extended id
        _frame(0x513, "fa00"),  # steer 25.0 deg: beyond 21 (2021), within 30 (2026)
        _frame(0x525, "ffff000000000000"),  # 65535 rpm: beyond 1250
        _frame(0x524, "ff00000000"),  # 127.5 %
        can.Message(arbitration_id=0x520, is_remote_frame=True, dlc=8, is_extended_id=False),
        can.Message(is_error_frame=True),
    ]
    for frame in bad:
        assert codec.decode_checked(frame) is None
    assert codec.stats.bad == len(bad)
    assert codec.stats.rejected == {"wrong_dlc": 1, "unknown_id": 2, "out_of_range": 3,
                                    "not_a_data_frame": 2}  # fmt: skip
    assert codec.stats.decoded == 0
    assert Codec("2026").decode_checked(_frame(0x513, "fa00")).signals["STEER_REQUEST"] == 25.0


def test_forbidden_ids() -> None:
    for frame_id in (0x000, 0x080, 0x084, 0x181, 0x184, 0x41F, 0x460, 0x4FE, 0x600, 0x624, 0x705):
        assert is_forbidden_tx(frame_id)
        with pytest.raises(ForbiddenIdError):
            check_tx(_frame(frame_id, "00"))
    for name in AI2VCU_NAMES:
        assert not is_forbidden_tx(CODECS["2021"].message(name).frame_id)
    assert not is_forbidden_tx(0x085) and not is_forbidden_tx(0x706)


def test_warning_memory_stays_bounded_under_a_flood_of_distinct_ids(caplog) -> None:
    # the review: 1 M distinct extended identifiers grew the per-identifier memory by 124 MB
    codec = Codec()
    with caplog.at_level(logging.WARNING, logger="fsai.can.codec"):
        for i in range(100_000):
            frame = can.Message(arbitration_id=0x100000 + i, data=b"\x00", is_extended_id=True)
            assert codec.decode_checked(frame) is None
    assert len(codec._warned) == codec.warn_limit == 64
    assert codec.stats.rejected == {"unknown_id": 100_000}
    assert len(caplog.records) == codec.warn_limit + 1  # one each, then "counted only"
    assert "counted only" in caplog.records[-1].getMessage()
    assert len(Codec(warn_limit=0)._warned) == 0


def test_fit_clamps_to_the_dbc_and_puts_values_on_the_grid() -> None:
    c21, c26 = CODECS["2021"], CODECS["2026"]
    steer = ("AI2VCU_Steer", "STEER_REQUEST")

    def fit(codec, name_signal, value, toward_zero=False):
        name, signal = name_signal
        return codec.fit(name, {signal: value}, (signal,) if toward_zero else ())[signal]

    assert fit(c21, steer, 28.0) == 21.0 and fit(c26, steer, 28.0) == 28.0
    assert fit(c21, steer, -1e300) == -21.0 and fit(c26, steer, 45.0) == 30.0
    assert fit(c21, steer, 20.96) == pytest.approx(21.0)
    assert fit(c21, steer, 20.96, toward_zero=True) == pytest.approx(20.9)
    assert fit(c21, steer, -20.96, toward_zero=True) == pytest.approx(-20.9)
    for bad in (math.nan, math.inf, -math.inf, 10**400):
        assert fit(c21, steer, bad) == 0.0
    brake = ("AI2VCU_Brake", "HYD_PRESS_F_REQ_pct")
    assert fit(c21, brake, 0.3) == 0.5 and fit(c21, brake, 250.0) == 100.0
    assert fit(c21, brake, -5.0) == 0.0
    assert fit(c21, ("AI2VCU_Status", "LAP_COUNTER"), 10**30) == 15
    assert signal_range(c21.signal(*steer)) == (-21.0, 21.0)
    # the DBC's range within what the bits hold: ANGLE_MAX's 16 bits of 0.1 deg
    assert signal_range(c21.signal("VCU2AI_Steer", "ANGLE_MAX")) == (0.0, 6553.5)


_ANY = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**400), 10**400),
    st.sampled_from([0.0, -0.0, 1e-300, 0.05, 0.25, 21.05, 6553.55]),
)


@pytest.mark.parametrize("variant", ["2021", "2026"])
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_fit_makes_any_value_encodable(variant: str, data: st.DataObject) -> None:
    codec = CODECS[variant]
    name = data.draw(st.sampled_from(codec.names))
    signals = codec.message(name).signals
    values = {s.name: data.draw(_ANY, label=s.name) for s in signals}
    toward = data.draw(st.sets(st.sampled_from([s.name for s in signals])))
    fitted = codec.fit(name, values, toward)
    decoded = codec.decode_checked(codec.encode(name, fitted))  # strict: raises when out of range
    assert decoded is not None
    for s in signals:
        lo, hi = signal_range(s)
        v = fitted[s.name]
        assert math.isfinite(v) and lo <= v <= hi
        tolerance = 1e-6 * max(1.0, abs(v)) if s.is_float else s.scale / 2
        assert decoded.signals[s.name] == pytest.approx(v, abs=tolerance)
        asked = values[s.name]
        if s.name in toward and lo <= 0.0 <= hi and isinstance(asked, float) and abs(asked) < 1e300:
            assert abs(v) <= abs(asked) + 1e-9
