"""Fuzzing, bounded in time: the parsers and decoders that take outside input answer anything
with their own clear error (or a count), never another exception, never a hang.

(The CAN codec and the AI side under random traffic: test_can_codec.py, test_can_safety.py; the
NMEA driver under random bytes in random chunks: test_drivers_nmea.py.)"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fsai.config import ConfigError
from fsai.config.stack import build_stack_config, load_config
from fsai.drivers.camera_stream import unpack_header
from fsai.drivers.helios import HeliosDriver
from fsai.sim.wire_lidar import HeliosEncoder
from fsai.track.layout import TrackGeometryError
from fsai.track.track_io import TrackFormatError, parse_track
from test_drivers_helios import synthetic_scan

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

_TRACK_LINE = st.one_of(
    st.just("tag,x,y"),
    st.just("car_start,0,0,0"),
    st.builds(
        "{},{},{}".format,
        st.sampled_from(["blue", "yellow", "orange", "big_orange", "car_start", "purple", ""]),
        st.one_of(st.floats(allow_nan=True), st.text(max_size=5)),
        st.one_of(st.floats(allow_nan=True), st.text(max_size=5)),
    ),
    st.text(max_size=40),
)


@FUZZ
@given(st.lists(_TRACK_LINE, max_size=30), st.sampled_from(["\n", "\r\n", "\r"]))
def test_a_track_file_is_a_track_or_a_format_error(lines: list[str], end: str) -> None:
    text = end.join(lines)
    try:
        track = parse_track(text, "fuzz", source="fuzz.csv")
    except (TrackFormatError, TrackGeometryError) as e:
        assert "fuzz" in str(e)
        return
    xy = track.xy()
    assert np.isfinite(xy).all()
    assert all(math.isfinite(v) for v in (track.car_start.x, track.car_start.y))


@FUZZ
@given(data=st.binary(max_size=400))
def test_a_track_file_of_any_bytes_is_a_track_or_a_format_error(data: bytes, tmp_path_factory):
    from fsai.track.track_io import load_track

    path = tmp_path_factory.mktemp("fuzz") / "bytes.csv"
    path.write_bytes(data)
    try:
        load_track(path)
    except (TrackFormatError, TrackGeometryError) as e:
        assert str(path) in str(e) or "bytes" in str(e)


_YAML_VALUE = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                        st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
                        st.lists(st.floats(allow_nan=False), max_size=4))  # fmt: skip
_KEYS = st.sampled_from([
    "lidar.crop.max_range_m", "lidar.cluster.tolerance_m", "ekf.ekf.initial.yaw_deg",
    "planning.local.max_range_m", "control.settings.lookahead_min_m", "watchdog.imu_stale_s",
    "can.ai.vcu_timeout_s", "slam.mapping.confirm_observations", "camera.colour_hints",
    "fusion.colour.hint_min_confidence", "nosuch.key", "lidar.nosuch", "frames.body.wheelbase_m",
])  # fmt: skip


@FUZZ
@given(st.lists(st.tuples(_KEYS, _YAML_VALUE), max_size=4))
def test_any_settings_are_a_configuration_or_a_config_error(pairs) -> None:
    overrides = [f"{key}={value!r}" if isinstance(value, str) else f"{key}={value}"
                 for key, value in pairs]  # fmt: skip
    try:
        build_stack_config(load_config((), overrides))
    except ConfigError as e:
        assert str(e)


@FUZZ
@given(text=st.text(max_size=300))
def test_any_configuration_file_is_a_configuration_or_a_config_error(text: str, tmp_path_factory):
    path: Path = tmp_path_factory.mktemp("cfg") / "c.yaml"
    path.write_text(text)
    try:
        build_stack_config(load_config([path]))
    except ConfigError as e:
        assert str(e)


_PACKETS = [p.payload for p in HeliosEncoder().encode(synthetic_scan())]


@FUZZ
@given(st.lists(st.one_of(
    st.binary(max_size=1300),
    st.builds(lambda i, at, b: _PACKETS[i][:at] + bytes([b]) + _PACKETS[i][at + 1 :],
              st.integers(0, len(_PACKETS) - 1), st.integers(0, 1247), st.integers(0, 255)),
    st.builds(lambda i, n: _PACKETS[i][:n], st.integers(0, len(_PACKETS) - 1),
              st.integers(0, 1247)),
), max_size=40), st.floats(0.0, 1e9))  # fmt: skip
def test_the_helios_driver_takes_any_datagrams(datagrams: list[bytes], stamp: float) -> None:
    driver = HeliosDriver()
    clouds = []
    for k, datagram in enumerate(datagrams + _PACKETS[:5]):
        clouds += driver.feed(datagram, stamp + 1e-3 * k)
    clouds += driver.flush()
    for cloud in clouds:
        finite = np.isfinite(cloud.points[:, 0])
        assert np.isfinite(cloud.points[finite]).all() and math.isfinite(cloud.stamp)
        assert (cloud.points[finite, 3] >= 0.0).all() and (cloud.points[finite, 3] <= 1.0).all()
    assert driver.stats["datagrams"] == len(datagrams) + 5


@FUZZ
@given(st.binary(max_size=64))
def test_a_camera_stream_header_of_any_bytes_is_a_header_or_none(data: bytes) -> None:
    out = unpack_header(data)
    assert out is None or (math.isfinite(out[0]) and all(n > 0 for n in out[1]))
