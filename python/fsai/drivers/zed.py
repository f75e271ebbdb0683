"""The ZED2 / ZED2i stereo camera as a UVC device: side-by-side frames into rectified pairs.

The ZED streams one image per frame, the left eye's beside the right's (left | right), in the
modes of ``ZED_MODES`` (per eye: 2K 2208 x 1242 at 15 fps; FHD 1920 x 1080 at 15, 30; HD
1280 x 720 at 15, 30, 60; VGA 672 x 376 at 15, 30, 60, 100; the frame is twice as wide), as
Stereolabs' zed-open-capture (MIT) lists them. OpenCV's V4L2 backend converts its YUYV to BGR.

:class:`ZedDriver` decodes: ``feed(frame (H, 2W, 3) BGR uint8, stamp) -> StereoImages`` (split,
BGR to RGB, rectify; a frame of another shape is counted and skipped). :class:`ZedCamera` is the
thread around it: OpenCV's VideoCapture for ``v4l2:/dev/video0``, ``gst:<pipeline>`` or
``file:<video>``, or :class:`~fsai.drivers.camera_stream.StreamReceiver` for ``stream:<socket>``
(the wire-mode simulator).

The factory calibration is the camera's ``SN<serial>.conf`` (the ZED SDK keeps it in
/usr/local/zed/settings/), an ini file: per mode ``[LEFT_CAM_2K]``, ``[LEFT_CAM_FHD]``,
``[LEFT_CAM_HD]``, ``[LEFT_CAM_VGA]`` and the same ``RIGHT_CAM_`` sections with fx fy cx cy (px)
and the distortion k1 k2 p1 p2 k3 (OpenCV's plumb-bob order k1 k2 p1 p2 k3); ``[STEREO]`` with
Baseline (mm), TY and TZ (mm; per mode as TY_HD in some files) and per mode the rotation vector
of the right eye against the left, RX_<mode>, CV_<mode> (about y), RZ_<mode> (rad), read as
zed-open-capture's examples read it (examples/include/calibration.hpp): R = Rodrigues(RX, CV,
RZ), then OpenCV's stereoRectify (CALIB_ZERO_DISPARITY) and initUndistortRectifyMap. Sections
and keys are matched without regard to case, as its ini reader does. OpenCV's convention is
X_right = R X_left + T, with T = -(Baseline, TY, TZ) for a right eye on the left eye's +x
(zed-open-capture passes +(Baseline, TY, TZ): the same rectifying rotations, only the sign of
the right projection's baseline term differs).
"""

from __future__ import annotations

import configparser
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from fsai.config.checks import positive, within
from fsai.drivers.camera_stream import StreamReceiver
from fsai.msgs import CameraModel, StereoImages
from fsai.zed_modes import ZED_MODES

log = logging.getLogger(__name__)


SOURCE_KINDS = ("v4l2", "gst", "file", "stream")


def parse_camera_source(source: str) -> tuple[str, str]:
    """("v4l2", "/dev/video0") from "v4l2:/dev/video0"; ValueError when not one of the forms."""
    kind, sep, target = source.partition(":")
    if not sep or kind not in SOURCE_KINDS or not target:
        raise ValueError(f"source: expected v4l2:/dev/videoN, gst:<pipeline>, file:<video> or "
                         f"stream:<socket>, got {source!r}")  # fmt: skip
    return kind, target


@dataclass(frozen=True)
class ZedConfig:
    """The ZED driver's settings."""

    source: str = "v4l2:/dev/video0"
    mode: str = "HD"  # ZED_MODES; what a v4l2 or gst source is asked for
    fps: int = 30
    calibration_file: str = ""  # SN<serial>.conf; "": the frames come rectified (ideal)
    frame_id: str = "camera_left"
    latency_s: float = 0.0  # taken off the grab's wall time (v4l2, gst, file sources)
    rectify_alpha: float = 0.0  # stereoRectify's: 0 only valid pixels, 1 every source pixel
    # the ideal calibration's (calibration_file ""): by default the simulator's camera, whose
    # renderer puts the optical axis on column W / 2 and row H / 2 - 1 (fsai.sim.camera_sensor)
    ideal_width_px: int = 640
    ideal_height_px: int = 360
    ideal_hfov_deg: float = 110.0
    ideal_baseline_m: float = 0.12
    ideal_cx_px: float = 320.0
    ideal_cy_px: float = 179.0

    def __post_init__(self) -> None:
        parse_camera_source(self.source)
        if self.mode not in ZED_MODES:
            raise ValueError(f"mode: must be one of {', '.join(ZED_MODES)}, got {self.mode!r}")
        if self.fps not in ZED_MODES[self.mode].fps:
            raise ValueError(f"fps: mode {self.mode} offers {ZED_MODES[self.mode].fps}, "
                             f"got {self.fps!r}")  # fmt: skip
        if not self.frame_id:
            raise ValueError(f"frame_id: must not be empty, got {self.frame_id!r}")
        positive(self, "ideal_width_px", "ideal_height_px", "ideal_baseline_m")
        within(self, "ideal_hfov_deg", 1.0, 179.0)
        within(self, "latency_s", 0.0, 1.0)
        within(self, "rectify_alpha", 0.0, 1.0)
        within(self, "ideal_cx_px", 0.0, self.ideal_width_px)
        within(self, "ideal_cy_px", 0.0, self.ideal_height_px)

    def ideal_focal_px(self) -> float:
        return (self.ideal_width_px / 2.0) / math.tan(math.radians(self.ideal_hfov_deg) / 2.0)


@dataclass(frozen=True)
class ZedCalibration:
    """Both eyes' intrinsics and distortion and the stereo extrinsics for one image size.

    OpenCV's conventions: K 3 x 3 (px), distortion (k1, k2, p1, p2, k3), X_right = R X_left + T
    (T in m). `rectified`: the images need no rectification (ideal).
    """

    width_px: int
    height_px: int
    K_left: np.ndarray
    dist_left: np.ndarray
    K_right: np.ndarray
    dist_right: np.ndarray
    R: np.ndarray
    T_m: np.ndarray
    rectified: bool = False
    source: str = ""

    @property
    def baseline_m(self) -> float:
        return float(np.linalg.norm(self.T_m))

    @classmethod
    def ideal(
        cls, width: int, height: int, focal_px: float, baseline_m: float,
        cx_px: float | None = None, cy_px: float | None = None,
    ) -> ZedCalibration:  # fmt: skip
        """Two identical pinhole eyes `baseline_m` apart, already rectified (the principal
        point at the image's centre, pixel centres on integers, unless given)."""
        cx = (width - 1) / 2.0 if cx_px is None else cx_px
        cy = (height - 1) / 2.0 if cy_px is None else cy_px
        K = np.array([[focal_px, 0.0, cx], [0.0, focal_px, cy], [0.0, 0.0, 1.0]])
        return cls(width, height, K, np.zeros(5), K.copy(), np.zeros(5), np.eye(3),
                   np.array([-baseline_m, 0.0, 0.0]), rectified=True, source="ideal")  # fmt: skip

    @classmethod
    def from_conf(cls, path: str | Path, mode: str,
                  image_size: tuple[int, int] | None = None) -> ZedCalibration:  # fmt: skip
        """The calibration of `mode` (2K, FHD, HD, VGA) from a ZED SN<serial>.conf; its image
        size is the mode's unless `image_size` (width, height) says otherwise. Errors name the
        file and the section or key."""
        path = Path(path)
        if mode not in ZED_MODES:
            raise ValueError(f"{path}: mode must be one of {', '.join(ZED_MODES)}, got {mode!r}")
        if not path.is_file():
            raise FileNotFoundError(f"ZED calibration file {path} not found (the ZED SDK keeps "
                                    "it as /usr/local/zed/settings/SN<serial>.conf)")  # fmt: skip
        ini = configparser.ConfigParser(interpolation=None, strict=False)
        try:
            ini.read_string(path.read_text(errors="replace"), str(path))
        except configparser.Error as err:
            raise ValueError(f"{path}: not a ZED calibration file ({err})") from err
        sections = {name.upper(): dict(ini[name]) for name in ini.sections()}

        def section(name: str) -> dict[str, str]:
            if name not in sections:
                raise ValueError(f"{path}: no section [{name}] (it has: "
                                 f"{', '.join(sorted(sections)) or 'none'})")  # fmt: skip
            return sections[name]

        def number(name: str, keys: tuple[str, ...], default: float | None = None) -> float:
            values = section(name)
            key = next((k for k in keys if k.lower() in values), None)
            if key is None:
                if default is not None:
                    return default
                raise ValueError(f"{path}: [{name}] has no key {keys[0]}")
            text = values[key.lower()].strip()
            try:
                return float(text)
            except ValueError:
                raise ValueError(f"{path}: [{name}] {key} = {text!r} is not a number") from None

        def eye(side: str) -> tuple[np.ndarray, np.ndarray]:
            name = f"{side}_CAM_{mode}"
            keys = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")
            fx, fy, cx, cy, k1, k2, p1, p2 = (number(name, (k,)) for k in keys)
            k3 = number(name, ("k3",), 0.0)  # older files may lack it
            return (np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]),
                    np.array([k1, k2, p1, p2, k3]))  # fmt: skip

        K_l, d_l = eye("LEFT")
        K_r, d_r = eye("RIGHT")
        baseline = number("STEREO", ("Baseline",))
        ty = number("STEREO", (f"TY_{mode}", "TY"), 0.0)
        tz = number("STEREO", (f"TZ_{mode}", "TZ"), 0.0)
        rvec = np.array([number("STEREO", (f"{axis}_{mode}",)) for axis in ("RX", "CV", "RZ")])
        R, _ = cv2.Rodrigues(rvec)
        mode_info = ZED_MODES[mode]
        width, height = image_size or (mode_info.width_px, mode_info.height_px)
        T = -np.array([baseline, ty, tz]) / 1000.0
        return cls(width, height, K_l, d_l, K_r, d_r, R, T, source=f"{path} [{mode}]")


@dataclass(frozen=True)
class Rectification:
    """The remap tables of both halves (None: the identity) and the rectified camera."""

    maps_left: tuple[np.ndarray, np.ndarray] | None
    maps_right: tuple[np.ndarray, np.ndarray] | None
    camera_model: CameraModel

    def apply(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.maps_left is None or self.maps_right is None:
            return left, right
        return (cv2.remap(left, *self.maps_left, cv2.INTER_LINEAR),
                cv2.remap(right, *self.maps_right, cv2.INTER_LINEAR))  # fmt: skip


def rectifier(calibration: ZedCalibration, base_T_optical: np.ndarray,
              alpha: float = 0.0) -> Rectification:  # fmt: skip
    """The maps for cv2.remap of each half and the rectified CameraModel.

    `base_T_optical` is the (physical) left camera's optical frame in base_link (frames.yaml's
    camera_left_optical); the rectified left camera is turned from it by stereoRectify's R1,
    and the CameraModel's mount is that rectified frame's.
    """
    c = calibration
    base_T_optical = np.asarray(base_T_optical, float)
    if base_T_optical.shape != (4, 4):
        raise ValueError(f"base_T_optical: expected a 4 x 4 transform, got {base_T_optical.shape}")
    size = (c.width_px, c.height_px)
    if c.rectified:
        model = CameraModel(c.K_left.copy(), c.baseline_m, base_T_optical, *size)
        return Rectification(None, None, model)
    R1, R2, P1, P2, *_ = cv2.stereoRectify(c.K_left, c.dist_left, c.K_right, c.dist_right, size,
                                           c.R, c.T_m.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY,
                                           alpha=alpha)  # fmt: skip
    maps = [cv2.initUndistortRectifyMap(K, d, Rk, Pk[:3, :3], size, cv2.CV_16SC2)
            for K, d, Rk, Pk in ((c.K_left, c.dist_left, R1, P1),
                                 (c.K_right, c.dist_right, R2, P2))]  # fmt: skip
    raw_T_rect = np.eye(4)
    raw_T_rect[:3, :3] = R1.T  # X_rect = R1 X_raw
    baseline = -P2[0, 3] / P2[0, 0]
    model = CameraModel(P1[:3, :3].copy(), float(baseline), base_T_optical @ raw_T_rect, *size)
    return Rectification(tuple(maps[0]), tuple(maps[1]), model)


def load_calibration(config: ZedConfig) -> ZedCalibration:
    """The configured calibration: the file's for the mode, else the ideal one."""
    if config.calibration_file:
        return ZedCalibration.from_conf(config.calibration_file, config.mode)
    return ZedCalibration.ideal(config.ideal_width_px, config.ideal_height_px,
                                config.ideal_focal_px(), config.ideal_baseline_m,
                                config.ideal_cx_px, config.ideal_cy_px)  # fmt: skip


class ZedDriver:
    """Side-by-side BGR frames into rectified RGB StereoImages."""

    def __init__(self, config: ZedConfig, calibration: ZedCalibration,
                 base_T_optical: np.ndarray) -> None:  # fmt: skip
        self.config, self.calibration = config, calibration
        self.rectification = rectifier(calibration, base_T_optical, config.rectify_alpha)
        self.camera_model = self.rectification.camera_model
        self.shape = (calibration.height_px, 2 * calibration.width_px, 3)
        self.stats = {"frames": 0, "bad_frame": 0}

    def feed(self, frame: np.ndarray, stamp: float) -> StereoImages | None:
        """The rectified pair of one (H, 2W, 3) BGR uint8 frame; None (counted) for another."""
        if not (isinstance(frame, np.ndarray) and frame.dtype == np.uint8
                and frame.shape == self.shape):  # fmt: skip
            self.stats["bad_frame"] += 1
            return None
        w = self.calibration.width_px
        left = cv2.cvtColor(frame[:, :w], cv2.COLOR_BGR2RGB)
        right = cv2.cvtColor(frame[:, w:], cv2.COLOR_BGR2RGB)
        left, right = self.rectification.apply(left, right)
        self.stats["frames"] += 1
        return StereoImages(stamp=stamp, frame_id=self.config.frame_id, left=left, right=right)


class ZedCamera:
    """The ZED on two threads: one captures (stamping each frame with the wall clock right after
    the grab, or the sender's stamp for a stream) into a one-frame slot, the other rectifies the
    latest frame and calls `callback` with its StereoImages. A frame not taken before the next
    one arrives is dropped (counted): the consumer always gets the newest. A video file is read
    frame by frame without drops, as fast as they are taken, and ends the threads at its end
    (`finished`)."""

    def __init__(self, config: ZedConfig, base_T_optical: np.ndarray,
                 callback: Callable[[StereoImages], None] | None = None,
                 calibration: ZedCalibration | None = None) -> None:  # fmt: skip
        self.config = config
        self.kind, self.target = parse_camera_source(config.source)
        self.calibration = calibration or load_calibration(config)
        mode = ZED_MODES[config.mode]
        size = (self.calibration.width_px, self.calibration.height_px)
        if self.kind in ("v4l2", "gst") and size != (mode.width_px, mode.height_px):
            raise ValueError(f"calibration: {self.calibration.source} is for {size[0]} x "
                             f"{size[1]}, mode {mode.name} gives {mode.width_px} x "
                             f"{mode.height_px} per eye")  # fmt: skip
        self.driver = ZedDriver(config, self.calibration, base_T_optical)
        self.camera_model = self.driver.camera_model
        self.callback = callback
        self.counters = {"captured": 0, "dropped": 0, "read_errors": 0, "callback_errors": 0}
        self.finished = threading.Event()  # set when processing has ended (or a file's end)
        self.latest: StereoImages | None = None
        self._capture: cv2.VideoCapture | None = None
        self._receiver: StreamReceiver | None = None
        self._slot: tuple[np.ndarray, float] | None = None
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._captured_all = threading.Event()
        self._threads: list[threading.Thread] = []

    @property
    def stats(self) -> dict[str, int]:
        """The driver's counts, the camera's and (stream_*) the stream receiver's."""
        extra = self._receiver.stats if self._receiver is not None else {}
        stream = {f"stream_{k}": v for k, v in extra.items()}
        return {**self.driver.stats, **self.counters, **stream}

    def start(self) -> ZedCamera:
        """Opens the source (OSError naming it when it cannot be) and starts the threads."""
        if self.kind == "stream":
            self._receiver = StreamReceiver(self.target)
            grab = self._stream_loop
        else:
            self._capture = self._open()
            grab = self._capture_loop
        self._threads = [threading.Thread(target=grab, name="fsai-zed-capture", daemon=True),
                         threading.Thread(target=self._process_loop, name="fsai-zed",
                                          daemon=True)]  # fmt: skip
        for thread in self._threads:
            thread.start()
        return self

    def stop(self) -> None:
        """Stops the threads and releases the device."""
        self._stop.set()
        if self._receiver is not None:
            self._receiver.close()
        with self._cond:
            self._cond.notify_all()
        for thread in self._threads:
            thread.join(timeout=5.0)
        if self._capture is not None:
            self._capture.release()

    def __enter__(self) -> ZedCamera:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()

    def _open(self) -> cv2.VideoCapture:
        mode, target = ZED_MODES[self.config.mode], self.target
        if self.kind in ("v4l2", "file") and not target.isdigit() and not Path(target).exists():
            what = "video device" if self.kind == "v4l2" else "video file"
            raise FileNotFoundError(f"ZED camera: no {what} {target}")
        if self.kind == "v4l2":
            cap = cv2.VideoCapture(int(target) if target.isdigit() else target, cv2.CAP_V4L2)
        elif self.kind == "gst":
            cap = cv2.VideoCapture(target, cv2.CAP_GSTREAMER)
        else:
            cap = cv2.VideoCapture(target)
        if not cap.isOpened():
            hint = {"v4l2": " (in use by another program? the user in the video group?)",
                    "gst": " (OpenCV built without GStreamer? opencv-python-headless is)",
                    "file": " (a format OpenCV cannot read?)"}[self.kind]  # fmt: skip
            raise OSError(f"ZED camera: {self.kind} source {target!r} cannot be opened{hint}")
        if self.kind == "v4l2":
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, 2 * mode.width_px)
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, mode.height_px)
            cap.set(cv2.CAP_PROP_FPS, self.config.fps)
            cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
            got = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
            if got != (2 * mode.width_px, mode.height_px):
                cap.release()
                raise OSError(f"ZED camera {target}: asked for {2 * mode.width_px} x "
                              f"{mode.height_px} (mode {mode.name}), got {got[0]} x {got[1]}: "
                              "not a ZED?")  # fmt: skip
        return cap

    def _capture_loop(self) -> None:
        cap, is_file = self._capture, self.kind == "file"
        assert cap is not None
        try:
            while not self._stop.is_set():
                ok = cap.grab()
                stamp = time.time() - self.config.latency_s
                if ok:
                    ok, frame = cap.retrieve()
                if ok:
                    self._offer(frame, stamp, wait=is_file)
                elif is_file:
                    break  # the end of the video
                else:
                    self.counters["read_errors"] += 1
                    self._stop.wait(0.05)
        finally:
            self._captured_all.set()
            with self._cond:
                self._cond.notify_all()

    def _stream_loop(self) -> None:
        assert self._receiver is not None
        try:
            for frame, stamp in self._receiver.frames():
                self._offer(frame, stamp, wait=False)
        finally:
            self._captured_all.set()
            with self._cond:
                self._cond.notify_all()

    def _offer(self, frame: np.ndarray, stamp: float, wait: bool) -> None:
        with self._cond:
            while wait and self._slot is not None and not self._stop.is_set():
                self._cond.wait(0.1)
            if self._slot is not None:
                self.counters["dropped"] += 1
            self._slot = (frame, stamp)
            self.counters["captured"] += 1
            self._cond.notify_all()

    def _process_loop(self) -> None:
        try:
            while True:
                with self._cond:
                    while self._slot is None and not self._stop.is_set():
                        if self._captured_all.is_set():
                            return
                        self._cond.wait(0.1)
                    if self._stop.is_set():
                        return
                    frame, stamp = self._slot
                    self._slot = None
                    self._cond.notify_all()
                images = self.driver.feed(frame, stamp)
                if images is None:
                    continue
                self.latest = images
                if self.callback is not None:
                    try:
                        self.callback(images)
                    except Exception:
                        self.counters["callback_errors"] += 1
                        log.exception("camera callback failed")
        finally:
            self.finished.set()
