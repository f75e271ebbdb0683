"""The ZED driver: the factory calibration file field by field, rectification (a no-op for an
ideal pair, row-aligning for a rotated right eye), splitting frames, a video file through
ZedCamera, and the side-by-side frames' local socket."""

from __future__ import annotations

import itertools
import math
import socket
import struct
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from fsai.drivers.camera_stream import HEADER, StreamReceiver, StreamSender, pack_header
from fsai.drivers.zed import (
    ZED_MODES,
    ZedCalibration,
    ZedCamera,
    ZedConfig,
    ZedDriver,
    load_calibration,
    rectifier,
)

# per mode: the left eye's fx, cx, cy and the right's cx, cy (a ZED2i's values, rounded)
EYES = {
    "2K": (1067.9, 1107.5, 629.7, 1115.2, 631.4),
    "FHD": (1067.9, 963.5, 548.7, 971.2, 550.4),
    "HD": (533.955, 640.24, 362.84, 644.1, 363.7),
    "VGA": (266.98, 335.12, 190.92, 337.05, 191.35),
}
STEREO = {"Baseline": 119.883, "TY": 0.0412, "TZ": -0.2265}
ROTATION = {
    "2K": (0.0013, 0.0052, -0.0009),
    "FHD": (0.0013, 0.0052, -0.0009),
    "HD": (0.0013, 0.0052, -0.0009),
    "VGA": (0.0014, 0.0051, -0.0008),
}  # RX, CV, RZ


def _write_conf(path: Path, eyes=EYES, stereo=STEREO, rotation=ROTATION, distortion=True) -> Path:
    """A SN<serial>.conf laid out as Stereolabs' files are."""
    k = (-0.0542749, 0.0268096, 0.000204483, -0.000310015, -0.0104089) if distortion else (0,) * 5
    text = []
    for mode, (fx, lcx, lcy, rcx, rcy) in eyes.items():
        for side, cx, cy in (("LEFT", lcx, lcy), ("RIGHT", rcx, rcy)):
            text.append(f"[{side}_CAM_{mode}]\nfx={fx}\nfy={fx + 0.1}\ncx={cx}\ncy={cy}\n"
                        f"k1={k[0]}\nk2={k[1]}\np1={k[2]}\np2={k[3]}\nk3={k[4]}\n")  # fmt: skip
    lines = [f"{key}={value}" for key, value in stereo.items()]
    for mode, (rx, cv, rz) in rotation.items():
        lines += [f"CV_{mode}={cv}", f"RX_{mode}={rx}", f"RZ_{mode}={rz}"]
    text.append("[STEREO]\n" + "\n".join(lines) + "\n")
    text.append("[MISC]\nSensor_ID=1\n")
    path.write_text("\n".join(text))
    return path


def test_the_factory_calibration_is_read_field_by_field(tmp_path):
    conf = _write_conf(tmp_path / "SN12345.conf")
    hd = ZedCalibration.from_conf(conf, "HD")
    assert (hd.width_px, hd.height_px) == (1280, 720)
    np.testing.assert_allclose(hd.K_left, [[533.955, 0, 640.24], [0, 534.055, 362.84], [0, 0, 1]])
    assert hd.K_right[0, 2] == 644.1 and hd.K_right[1, 2] == 363.7
    np.testing.assert_allclose(
        hd.dist_left, [-0.0542749, 0.0268096, 0.000204483, -0.000310015, -0.0104089]
    )  # k1 k2 p1 p2 k3: OpenCV's order
    np.testing.assert_allclose(hd.R, cv2.Rodrigues(np.array([0.0013, 0.0052, -0.0009]))[0])
    np.testing.assert_allclose(hd.T_m, [-0.119883, -0.0000412, 0.0002265])
    assert hd.baseline_m == pytest.approx(0.119883, abs=1e-6) and not hd.rectified
    vga = ZedCalibration.from_conf(conf, "VGA")
    assert (vga.width_px, vga.height_px) == (672, 376) and vga.K_left[0, 0] == 266.98
    np.testing.assert_allclose(vga.R, cv2.Rodrigues(np.array([0.0014, 0.0051, -0.0008]))[0])
    two_k = ZedCalibration.from_conf(conf, "2K")
    assert (two_k.width_px, two_k.height_px) == (2208, 1242)
    lower = tmp_path / "lower.conf"  # the ZED's ini reader ignores case; so does this one
    lower.write_text(conf.read_text().replace("[LEFT_CAM_HD]", "[left_cam_hd]").replace(
        "Baseline", "BaseLine"))  # fmt: skip
    assert ZedCalibration.from_conf(lower, "HD").K_left[0, 0] == 533.955


def test_calibration_errors_name_the_file_and_the_key(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"SN999\.conf"):
        ZedCalibration.from_conf(tmp_path / "SN999.conf", "HD")
    no_vga = _write_conf(tmp_path / "a.conf", eyes={"HD": EYES["HD"]}, rotation={"HD": (0, 0, 0)})
    with pytest.raises(ValueError, match=r"a.conf: no section \[LEFT_CAM_VGA\]"):
        ZedCalibration.from_conf(no_vga, "VGA")
    no_base = _write_conf(tmp_path / "b.conf", stereo={"TY": 0.0})
    with pytest.raises(ValueError, match=r"b.conf: \[STEREO\] has no key Baseline"):
        ZedCalibration.from_conf(no_base, "HD")
    comma = tmp_path / "c.conf"
    comma.write_text(_write_conf(tmp_path / "c0.conf").read_text().replace("k1=-0.0", "k1=-0,0"))
    with pytest.raises(ValueError, match=r"c.conf: \[LEFT_CAM_2K\] k1 = '-0,0"):
        ZedCalibration.from_conf(comma, "2K")
    with pytest.raises(ValueError, match="mode"):
        ZedCalibration.from_conf(no_vga, "4K")


def _texture(h: int, w: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, (h // 4 + 1, w // 4 + 1, 3), dtype=np.uint8)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def test_an_ideal_calibration_leaves_the_pair_as_it_is():
    h, w = 48, 64
    left, right = _texture(h, w, 1), _texture(h, w, 2)
    ideal = ZedCalibration.ideal(w, h, 50.0, 0.12)
    driver = ZedDriver(ZedConfig(), ideal, np.eye(4))
    images = driver.feed(np.hstack([left, right]), 3.5)
    np.testing.assert_array_equal(images.left, left[:, :, ::-1])  # BGR in, RGB out
    np.testing.assert_array_equal(images.right, right[:, :, ::-1])
    model = driver.camera_model
    assert model.baseline_m == 0.12 and model.K[0, 2] == (w - 1) / 2 and model.width_px == w
    # the same eyes through stereoRectify: the maps are the identity within a pixel
    K = ideal.K_left
    same = ZedCalibration(w, h, K, np.zeros(5), K, np.zeros(5), np.eye(3), np.array([-0.12, 0, 0]))
    rect = rectifier(same, np.eye(4))
    yy, xx = np.mgrid[0:h, 0:w]
    for maps in (rect.maps_left, rect.maps_right):
        xy = cv2.convertMaps(*maps, cv2.CV_32FC1)
        assert np.abs(xy[0] - xx).max() < 1.0 and np.abs(xy[1] - yy).max() < 1.0
    assert rect.camera_model.baseline_m == pytest.approx(0.12)


def _blobs(K: np.ndarray, R: np.ndarray, t: np.ndarray, points: np.ndarray, size) -> np.ndarray:
    """A BGR image of Gaussian blobs where a pinhole camera (X_cam = R X + t) sees `points`."""
    w, h = size
    image = np.zeros((h, w), np.float32)
    cam = points @ R.T + t
    uv = cam[:, :2] / cam[:, 2:] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    yy, xx = np.mgrid[0:h, 0:w]
    for u, v in uv:
        image += np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * 1.5**2))
    return cv2.cvtColor(np.clip(image * 255, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)


def _centroid(image: np.ndarray, u: float, v: float, r: int = 6) -> tuple[float, float]:
    u0, v0 = round(u), round(v)
    win = image[v0 - r : v0 + r + 1, u0 - r : u0 + r + 1, 0].astype(float)
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    return u0 + (win * xx).sum() / win.sum(), v0 + (win * yy).sum() / win.sum()


def test_a_rotated_right_camera_is_rectified(tmp_path):
    eyes = {"VGA": (350.0, 333.0, 190.0, 340.0, 187.0)}  # principal points apart
    conf = _write_conf(tmp_path / "SN7.conf", eyes=eyes, distortion=False,
                       stereo={"Baseline": 120.0, "TY": 0.5, "TZ": -0.3},
                       rotation={"VGA": (0.004, 0.01, -0.003)})  # fmt: skip
    cal = ZedCalibration.from_conf(conf, "VGA")
    u, v = np.meshgrid([120.0, 260.0, 400.0, 540.0], [90.0, 190.0, 290.0])  # blobs well apart
    pixels = np.column_stack([u.ravel(), v.ravel(), np.ones(u.size)])
    depths = np.linspace(4.0, 12.0, u.size)
    points = (np.linalg.inv(cal.K_left) @ pixels.T).T * depths[:, None]
    size = (cal.width_px, cal.height_px)
    raw_left = _blobs(cal.K_left, np.eye(3), np.zeros(3), points, size)
    raw_right = _blobs(cal.K_right, cal.R, cal.T_m, points, size)
    driver = ZedDriver(ZedConfig(mode="VGA", fps=15), cal, np.eye(4))
    images = driver.feed(np.hstack([raw_left, raw_right]), 0.0)
    model = driver.camera_model
    rect = model.base_T_optical[:3, :3].T @ points.T  # the rectified left camera's frame
    f, cx, cy = model.K[0, 0], model.K[0, 2], model.K[1, 2]
    for x, y, z in rect.T:
        u, v = f * x / z + cx, f * y / z + cy
        ul, vl = _centroid(images.left, u, v)
        ur, vr = _centroid(images.right, u - f * model.baseline_m / z, v)
        assert (ul, vl) == pytest.approx((u, v), abs=0.2)  # where the model says it is
        assert vr == pytest.approx(vl, abs=0.2)  # the same row in both halves
        assert ul - ur == pytest.approx(f * model.baseline_m / z, abs=0.2)  # disparity f b / Z
    assert model.baseline_m == pytest.approx(math.sqrt(0.12**2 + 0.0005**2 + 0.0003**2))
    assert model.K[0, 0] == model.K[1, 1]


def test_the_driver_splits_frames_and_counts_wrong_ones():
    h, w = 10, 16
    frame = np.zeros((h, 2 * w, 3), np.uint8)
    frame[:, :w] = (255, 0, 0)  # BGR blue on the left
    frame[:, w:] = (0, 0, 255)  # red on the right
    driver = ZedDriver(ZedConfig(), ZedCalibration.ideal(w, h, 20.0, 0.1), np.eye(4))
    images = driver.feed(frame, 12.25)
    assert images.stamp == 12.25 and images.frame_id == "camera_left"
    assert images.left.shape == images.right.shape == (h, w, 3)
    assert tuple(images.left[0, 0]) == (0, 0, 255) and tuple(images.right[0, 0]) == (255, 0, 0)
    for bad in (np.zeros((h, 2 * w + 2, 3), np.uint8), np.zeros((h, 2 * w), np.uint8),
                frame.astype(np.float32), None):  # fmt: skip
        assert driver.feed(bad, 1.0) is None
    assert driver.stats == {"frames": 1, "bad_frame": 4}


def test_zed_config_ranges_and_sources():
    for bad in ({"mode": "4K"}, {"mode": "2K", "fps": 30}, {"source": "usb:0"},
                {"source": "v4l2:"}, {"frame_id": ""}, {"ideal_hfov_deg": 180.0}):  # fmt: skip
        with pytest.raises(ValueError, match=next(iter(bad))):
            ZedConfig(**bad)
    assert ZED_MODES["VGA"].fps == (15, 30, 60, 100) and ZED_MODES["2K"].width_px == 2208
    model = rectifier(load_calibration(ZedConfig()), np.eye(4)).camera_model
    assert (model.width_px, model.height_px) == (640, 360)  # the simulator's camera by default
    assert model.K[0, 0] == pytest.approx(320.0 / math.tan(math.radians(55.0)))
    missing = ZedConfig(source="v4l2:/dev/video-fsai-none", mode="VGA", fps=15,
                        ideal_width_px=672, ideal_height_px=376, ideal_cx_px=336.0)  # fmt: skip
    with pytest.raises(FileNotFoundError, match="/dev/video-fsai-none"):
        ZedCamera(missing, np.eye(4)).start()
    with pytest.raises(ValueError, match="mode HD gives 1280 x 720"):
        ZedCamera(ZedConfig(source="v4l2:/dev/video0"), np.eye(4))  # a 640 x 360 ideal


def _config(source: str, w: int, h: int) -> ZedConfig:
    return ZedConfig(source=source, ideal_width_px=w, ideal_height_px=h, ideal_cx_px=w / 2,
                     ideal_cy_px=h / 2)  # fmt: skip


def test_a_video_file_is_read_through_zed_camera(tmp_path):
    h, w, n = 48, 64, 6
    path = str(tmp_path / "zed.avi")
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 15, (2 * w, h))
    assert writer.isOpened()
    for i in range(n):
        frame = np.full((h, 2 * w, 3), 30 * i + 20, np.uint8)
        frame[:, w:] = 250 - 30 * i
        writer.write(frame)
    writer.release()
    got = []
    camera = ZedCamera(_config(f"file:{path}", w, h), np.eye(4), got.append)
    with camera:
        assert camera.finished.wait(3.0)
    assert len(got) == n and camera.stats["dropped"] == 0 and camera.stats["bad_frame"] == 0
    left = [float(g.left.mean()) for g in got]
    right = [float(g.right.mean()) for g in got]
    assert left == pytest.approx([30 * i + 20 for i in range(n)], abs=3)  # MJPG is lossy
    assert right == pytest.approx([250 - 30 * i for i in range(n)], abs=3)
    assert all(a.stamp <= b.stamp for a, b in itertools.pairwise(got))
    assert abs(got[-1].stamp - time.time()) < 5.0  # stamped on the wall clock at the grab


def _frames(n: int, h: int = 36, w: int = 64) -> list[np.ndarray]:
    rng = np.random.default_rng(5)
    return [rng.integers(0, 256, (h, 2 * w, 3), dtype=np.uint8) for _ in range(n)]


def _receive(receiver: StreamReceiver, n: int, out: list) -> threading.Thread:
    def run() -> None:
        for item in receiver.frames():
            out.append(item)
            if len(out) == n:
                receiver.close()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def _send_when_connected(sender: StreamSender, frame: np.ndarray, stamp: float) -> None:
    end = time.monotonic() + 2.0
    while not sender.send(frame, stamp) and time.monotonic() < end:
        time.sleep(0.01)


def test_camera_stream_passes_frames_and_stamps_exactly(tmp_path):
    frames = _frames(5)
    stamps = [1_700_000_000.123456789 + 0.0667 * i for i in range(5)]
    got: list = []
    with StreamSender(tmp_path / "cam.sock") as sender:
        receiver = StreamReceiver(tmp_path / "cam.sock", reconnect_s=0.01)
        thread = _receive(receiver, 5, got)
        _send_when_connected(sender, frames[0], stamps[0])
        for frame, stamp in zip(frames[1:], stamps[1:], strict=True):
            assert sender.send(frame, stamp)
        thread.join(2.0)
    assert [s for _, s in got] == stamps  # float64 on the wire: exact
    for (frame, _), sent in zip(got, frames, strict=True):
        np.testing.assert_array_equal(frame, sent)
    assert receiver.stats["frames"] == 5 and receiver.stats["bad_header"] == 0


def test_a_departed_client_is_no_error_for_the_sender(tmp_path):
    frame = _frames(1)[0]
    path = tmp_path / "cam.sock"
    with StreamSender(path) as sender:
        assert sender.send(frame, 1.0) is False  # nobody there yet
        first: list = []
        thread = _receive(StreamReceiver(path, reconnect_s=0.01), 1, first)
        _send_when_connected(sender, frame, 2.0)
        thread.join(2.0)
        for _ in range(50):  # the reader has gone: the sender notices, drops it, goes on
            if not sender.send(frame, 3.0):
                break
        second: list = []
        thread = _receive(StreamReceiver(path, reconnect_s=0.01), 1, second)
        _send_when_connected(sender, frame, 4.0)
        thread.join(2.0)
    assert [s for _, s in first] == [2.0] and [s for _, s in second] == [4.0]
    assert sender.stats["disconnects"] >= 1 and sender.stats["clients"] == 2


def test_bad_headers_are_counted_and_skipped(tmp_path):
    path = str(tmp_path / "raw.sock")
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(path)
    server.listen(1)
    frame = _frames(1, 4, 3)[0]
    good = pack_header(frame, 7.0) + frame.tobytes()
    wrong_version = bytearray(pack_header(frame, 8.0))
    struct.pack_into("<H", wrong_version, 4, 99)
    wrong_size = HEADER.pack(b"FSCS", 1, 0, 9.0, 4, 6, 3, 5)  # payload bytes do not match
    got: list = []
    receiver = StreamReceiver(path, reconnect_s=0.01)
    thread = _receive(receiver, 2, got)
    conn, _ = server.accept()
    conn.sendall(b"\x00garbage FS" + good + bytes(wrong_version) + b"xx" + wrong_size + good)
    thread.join(2.0)
    conn.close()
    server.close()
    assert [s for _, s in got] == [7.0, 7.0]
    np.testing.assert_array_equal(got[1][0], frame)
    assert receiver.stats["bad_header"] >= 3


def test_zed_camera_reads_the_simulator_s_stream(tmp_path):
    frames = _frames(3, 36, 64)
    got = []
    path = tmp_path / "fsai-camera.sock"
    with StreamSender(path) as sender:
        camera = ZedCamera(_config(f"stream:{path}", 64, 36), np.eye(4), got.append)
        with camera:
            _send_when_connected(sender, frames[0], 10.0)
            for i, frame in enumerate(frames[1:], 1):
                time.sleep(0.02)
                sender.send(frame, 10.0 + i)
            end = time.monotonic() + 2.0
            while len(got) < 3 and time.monotonic() < end:
                time.sleep(0.01)
    assert [g.stamp for g in got] == [10.0, 11.0, 12.0]  # the sender's stamps
    np.testing.assert_array_equal(got[2].left, frames[2][:, :64, ::-1])
    assert camera.stats["stream_frames"] == 3
