"""The stack in one object: sensor readings in, a vehicle command out, once per control cycle.

Per cycle (100 Hz): the EKF takes the cycle's IMU samples, GNSS fixes and wheel speeds
(odom -> base_link); each LiDAR scan is detected and tracked into cones in odom; after each scan
the planner builds a local centre path from the tracked cones around the car and the speed
profile along it; the mission decides its phase, speed cap and stop; pure pursuit steers along
the path (in base_link) and the speed controller turns the target speed into torque or brake.

With a camera (``Pipeline(camera=...)``), each stereo pair goes through the camera stage
(detector, stereo depth, per-cone depth) and the LiDAR-camera fusion, which gives the tracked
LiDAR cones the camera's colours (kept per track id); the planner then sees blue and yellow
cones instead of LiDAR-only unknown ones.

Each scan's cones also feed the cone SLAM (fsai.slam), which maps the cones and keeps
``map -> odom``. In a mission of several laps (trackdrive), once lap 1 is done and the map has
closed its loop, the car drives the mapped track's minimum-curvature raceline
(fsai.planning.raceline) at a faster speed profile instead of the local centre path.

A watchdog stops the car when it cannot go on: a sensor stale for longer than its limit, no path
for longer than ``no_path_s``, the estimator not starting or giving non-finite values. It brakes
to rest and keeps the reason in :attr:`Pipeline.fault`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from fsai.control import PurePursuit, SpeedController, load_control_settings, path_to_base_link
from fsai.estimation import StateEstimator, load_ekf_settings
from fsai.frames import planar_to_child, planar_to_parent, planar_transform
from fsai.fusion import SOURCE_CAMERA, SOURCE_POINTS, ConeFusion
from fsai.mission import Mission, MissionDecision, MissionInput, Phase
from fsai.msgs import (
    ConeArray,
    GnssFix,
    ImuSample,
    PointCloud,
    Pose2D,
    TrackedConeArray,
    WheelSpeeds,
)
from fsai.perception.camera import CameraConeStage, CameraFrame
from fsai.perception.lidar import SIZE_LARGE, ConeTracker, LidarConeDetector
from fsai.perception.stereo import CameraModel
from fsai.planning import CentrePath, PathConfig, SpeedProfileConfig, TrackLimitConfig, plan_path
from fsai.planning.hairpin import HairpinConfig, HairpinPlanner
from fsai.planning.min_curvature import min_curvature_path
from fsai.planning.path import centre_path_of, one_loop, path_ahead
from fsai.planning.raceline import RacelineConfig, join_line, lap_raceline
from fsai.planning.speed_profile import speed_profile, track_lat_acc
from fsai.sim.vehicle import VehicleCommand
from fsai.slam import ConeSlam

UNKNOWN_CLASS, BIG_ORANGE_CLASS, BLUE, YELLOW = 4, 3, 2, 1


class Readings(Protocol):
    """What the sensors delivered in one cycle (the simulator's SensorReadings has these; its
    `stereo` list of captures, each with `.images`, is read where present)."""

    lidar: list[tuple[PointCloud, np.ndarray]]
    imu: list[ImuSample]
    gnss: list[GnssFix]
    wheels: list[WheelSpeeds]


@dataclass
class PipelineConfig:
    """The stack's own numbers (times in s, distances in m, speeds in m/s)."""

    cone_radius_m: float = 30.0  # tracked cones within this distance feed the planner
    stale_s: dict[str, float] = field(
        default_factory=lambda: {"imu": 0.5, "lidar": 0.5, "wheels": 0.5, "gnss": 1.0}
    )
    no_path_s: float = 0.5  # driving without a path for longer stops the car
    # A new local path under half as long as what is left of the last one (itself at least
    # path_hold_min_m), ending more than path_hold_off_m from it, is a flicker of the search: a
    # stretch of the track folded alongside with one boundary's cones not yet seen. The last
    # path is kept for up to path_hold_s (less than no_path_s). Measured: at the end of the
    # eufs_b_shape autocross, three scans planned a 5 m stub out between two big orange cones
    # and the car clipped one.
    path_hold_s: float = 0.35
    path_hold_min_m: float = 8.0
    path_hold_off_m: float = 1.0
    estimator_start_s: float = 2.0  # the EKF must have started by then
    stop_decel_mps2: float = 3.0  # the controlled stop's deceleration
    stop_margin_m: float = 1.0  # aim to be at rest this much before the stop point
    hold_brake_pct: float = 30.0  # at rest
    abort_brake_pct: float = 60.0  # a fault: brake to rest
    ebs_brake_pct: float = 100.0
    path_ahead_m: float = 30.0  # of the path, the part handed to pure pursuit
    path_end_speed_mps: float = 5.0  # at the end of the seen path (3.0 before: eufs_hairpin 5.9)
    # A mission of several laps keeps 3 m/s there and the profile's own lateral limit (not
    # track_limits): with them, in lap 1 or in all, fssim_thin's trackdrive hit a cone in lap 2.
    laps_end_speed_mps: float = 3.0
    speed_preview_s: float = 0.2  # the target speed is the profile's this far ahead
    stuck_s: float = 5.0  # wanting to move but at rest this long: the car is stuck
    # The planner gets the cones up to this far behind the car: it triangulates only those
    # within PathConfig.triangulate_behind_m (a path never turns back through the cones already
    # passed: where a track folds back on itself, those bound another stretch); the others
    # extend the boundaries backwards for its check that a path does not cross one.
    cone_behind_m: float = 6.0
    # Side memory: a cone the planned path passes near the car, on the same side scan after
    # scan, is handed to the planner as a left (blue) or right (yellow) boundary cone; a
    # candidate that crosses to another stretch of the track must then pass a remembered
    # boundary on the wrong side (the colour penalty). Votes: +1 left, -1 right per scan.
    side_range_m: float = 8.0  # cones within this distance of the car are voted on
    side_along_m: float = 8.0  # ... and beside the first this many metres of the path
    side_lateral_m: tuple[float, float] = (0.7, 3.5)  # ... at this lateral distance from it
    side_votes_to_label: int = 3
    side_votes_max: int = 8
    # With a camera: the stereo matcher's depth in the per-cone depth (False: ground position
    # and box size only, half the stage's time); camera-only cones handed to the planner too.
    camera_stereo: bool = True
    camera_only_cones: bool = False
    # The fusion's colour hints (the detector's boxes at 0.05-0.25) in the loop. Off: with them
    # fssim_thin's trackdrive hit its right hairpin's exit cone (lap 1 passed it at 3 cm, the
    # hairpin arc planned on the extra colours), though the fusion's colours are better with
    # them (python -m fsai.bench fusion: 0.985 against 0.949 within 15 m).
    colour_hints: bool = False
    camera_stale_s: float = 0.5  # no stereo pair for longer than this is a fault
    # Pure pursuit's lookahead in curves: short enough that cutting the corner of a bend of
    # curvature k moves the car at most this far inside (L^2 k / 2).
    corner_cut_m: float = 0.35
    # Where the centre path bends much tighter than the car can steer (1 / 4.0 m kinematic, at
    # 21 deg), drive its minimum-curvature line within the track seen instead, this far from
    # each boundary (half the car's 1.4 m width and a margin); with the camera only. None:
    # never. Measured: from 0.3 (1 / 3.3 m) the re-optimised local line also moves in milder
    # S-bends and the car clipped a cone on eufs_b_shape; at 0.45 it acts only in hairpins.
    min_curvature_above_1pm: float | None = 0.45
    min_curvature_margin_m: float = 1.1
    # Where the path (after that) still bends tighter than the car can steer: one arc the car
    # can drive, started where it ends on the exit line (fsai.planning.hairpin); with the
    # camera only, like the line above. None: never. Measured on fssim_thin's hairpin, where
    # the minimum-curvature line still bent at 1 / 2.5 m and the car ran wide onto a cone.
    hairpin: HairpinConfig | None = field(default_factory=HairpinConfig)
    # After lap 1 of a multi-lap mission: the mapped track's raceline and its speed profile
    # (the tyres peak at 1.4 g, 13.7 m/s^2: 9.5 keeps 30 % in reserve; measured on
    # eufs_small_track, 7 gave laps 2-10 1.19 times lap 1's speed, 9.5 1.33, both clean)
    raceline: bool = True
    raceline_skip_start_m: float = 10.0  # lap 1's line is recorded from this far off the grid
    raceline_config: RacelineConfig = field(default_factory=RacelineConfig)
    # The car joins the raceline along this far (fsai.planning.raceline.join_line) from
    # where it is when lap 1 ends, and where it comes back to it from a tight bend.
    raceline_join_m: float = 15.0
    # Where the raceline bends much tighter than the car can steer (1 / 4.0 m), the local
    # planner drives the bend as in lap 1 (its hairpin arc, its speeds), from this far before
    # the first such sample to this far after the last. Measured: fssim_thin's raceline
    # peaks at 1 / 2.4 m in its hairpin (the 1.5 m margin leaves no room to open it) and the
    # car ran wide onto the exit cone every lap; eufs_hairpin's peaks of 1 / 3.9 m the car
    # drove clean (0.26 m from the nearest cone), cutting them with its lookahead.
    raceline_tight_above_1pm: float = 0.3
    raceline_tight_before_m: float = 12.0
    raceline_tight_after_m: float = 4.0
    raceline_profile: SpeedProfileConfig = field(
        default_factory=lambda: SpeedProfileConfig(max_lat_acc_mps2=9.5, max_speed_mps=17.0)
    )
    path: PathConfig = field(default_factory=lambda: PathConfig(colour_weight=6.0))
    profile: SpeedProfileConfig = field(
        default_factory=lambda: SpeedProfileConfig(max_lat_acc_mps2=5.0, max_speed_mps=10.0)
    )
    # A single lap's local lateral limit, from the track it sees: the profile's, up to 9 m/s^2
    # where the path's narrowest width is 4 m or more, not in S-bends (planning.speed_profile).
    # Measured (autocross): 6.5 m/s^2 on every path hit cones on fssim_thin (paths 3.0 m wide),
    # 9 hit 4 in eufs_b_shape's S-bend; 5 everywhere left eufs_hairpin at 5.2 m/s, peanut 5.7.
    track_limits: TrackLimitConfig = field(default_factory=TrackLimitConfig)


@dataclass
class CycleInfo:
    """What the stack did in the last cycle, for the log and the report."""

    stamp: float = 0.0
    pose: Pose2D | None = None
    cones: ConeArray | None = None  # the last scan's detections (base_link)
    tracks: TrackedConeArray | None = None  # the confirmed tracked cones (odom)
    path_odom: np.ndarray | None = None
    target_speed_mps: float = 0.0
    speed_mps: float = 0.0
    steering_rad: float = 0.0
    decision: MissionDecision | None = None
    new_scan: bool = False
    cloud: PointCloud | None = None
    camera: CameraFrame | None = None  # the last camera frame of the cycle
    fused: np.ndarray | None = None  # its fused cones (FUSED_DTYPE, base_link)


class Pipeline:
    """The whole stack, stepped once per control cycle.

    Parameters
    ----------
    mission
        The mission's state machine.
    start_yaw_rad
        The car's heading on the grid in odom (ENU): the EKF starts with it.
    datum
        The GNSS datum (lat, lon deg, alt m) odom is anchored at; None: the first fix.
    config
        The stack's own numbers.
    camera
        The left camera of a stereo pair: with it, the camera stage and the fusion run on each
        pair (the readings' `stereo`); None: LiDAR only.
    """

    def __init__(
        self,
        mission: Mission,
        start_yaw_rad: float = 0.0,
        datum: tuple[float, float, float] | None = None,
        config: PipelineConfig | None = None,
        camera: CameraModel | None = None,
    ) -> None:
        self.mission = mission
        self.config = config or PipelineConfig()
        settings = load_ekf_settings()
        settings.ekf.initial.yaw_deg = math.degrees(start_yaw_rad)
        if datum is not None:
            nav = settings.navsat
            nav.datum_from_first_fix = False
            nav.datum_latitude_deg, nav.datum_longitude_deg, nav.datum_altitude_m = datum
        self.estimator = StateEstimator(settings)
        self.detector = LidarConeDetector()
        self.tracker = ConeTracker(self.detector.settings)
        control = load_control_settings()
        self.pure_pursuit = PurePursuit(control)
        self.speed_controller = SpeedController(control)
        self.fault: str | None = None
        self.info = CycleInfo()
        self._stale_s = dict(self.config.stale_s)
        self.camera_stage: CameraConeStage | None = None
        self.fusion: ConeFusion | None = None
        if camera is not None:
            self.fusion = ConeFusion(camera)
            hints = self.fusion.config.colour.hint_min_confidence
            self.camera_stage = CameraConeStage(
                camera,
                use_stereo=self.config.camera_stereo,
                hint_threshold=hints if self.config.colour_hints else None,
            )
            self._stale_s["camera"] = self.config.camera_stale_s
        self._last = {name: 0.0 for name in self._stale_s}
        self._t = 0.0
        self._dt = 0.01
        self._path: CentrePath | None = None
        self._speeds: np.ndarray | None = None
        self._path_t = -1.0
        self._ref_key: tuple | None = None
        self._ref: tuple[CentrePath, np.ndarray] | None = None  # a mission's path, its speeds
        self._pose: Pose2D | None = None
        self._tracks: TrackedConeArray | None = None
        self._still_since: float | None = None
        self._sides: dict[int, int] = {}  # track id -> side votes (+ left, - right)
        self._colours: dict[int, int] = {}  # track id -> the fusion's colour (not unknown)
        self._camera_only = np.zeros((0, 3))  # odom x, y, class of the last camera-only cones
        self._band = np.zeros((0, 3))  # the last scan's cone-height band (odom x, y, z)
        self.slam = ConeSlam()
        self._lap1_map: list[np.ndarray] = []  # the car's poses in map during lap 1
        self._lap1_from: np.ndarray | None = None  # the first DRIVE pose (odom x, y)
        self._raceline: tuple[CentrePath, np.ndarray] | None = None  # map frame, speeds
        self._raceline_tried = False
        self._join: tuple[CentrePath, float] | None = None  # the joined raceline, where it starts
        self._joined = False  # the join is behind the car
        self._tight: np.ndarray | None = None  # per raceline sample: a bend the car can't steer
        self._local_here = False  # on the raceline, in such a bend: the local planner drives
        self._hairpin = HairpinPlanner(self.config.hairpin) if self.config.hairpin else None

    # --- the cycle -------------------------------------------------------------------------

    def step(self, readings: Readings, now_s: float) -> VehicleCommand:
        """One control cycle at time `now_s`; the command to send."""
        self._dt = min(max(now_s - self._t, 1e-3), 0.1)
        self._t = now_s
        info = self.info = CycleInfo(stamp=now_s)
        self._estimate(readings)
        for cloud, _labels in readings.lidar:
            self._perceive(cloud)
        if self.camera_stage is not None:
            for capture in getattr(readings, "stereo", ()):
                self._see(capture.images)
        info.tracks = self._tracks
        pose = self._pose
        info.pose = pose
        speed = math.hypot(pose.vx, pose.vy) if pose is not None else 0.0
        info.speed_mps = speed
        self._watchdog(speed)
        if self.fault is not None:
            self.mission.abort()
        ready = pose is not None and self._path is not None and self.fault is None
        x, y, yaw = (pose.x, pose.y, pose.yaw) if pose is not None else (0.0, 0.0, 0.0)
        decision = self.mission.update(
            MissionInput(now_s, x, y, yaw, speed, ready, self._big_cones())
        )
        info.decision = decision
        return self._act(decision, speed)

    def _estimate(self, readings: Readings) -> None:
        for sample in readings.imu:
            self._last["imu"] = sample.stamp
            pose = self.estimator.add_imu(sample)
            if pose is not None:
                self._pose = pose
        for fix in readings.gnss:
            self._last["gnss"] = fix.stamp
            self.estimator.add_gnss(fix)
        for wheels in readings.wheels:
            self._last["wheels"] = wheels.stamp
            self.estimator.add_wheels(wheels)

    def _perceive(self, cloud: PointCloud) -> None:
        self._last["lidar"] = cloud.stamp
        cones = self.detector.detect(cloud)
        self.info.cones, self.info.cloud, self.info.new_scan = cones, cloud, True
        if self._pose is None:
            return
        p = self._pose
        if self.fusion is not None:  # the band is the fusion's only
            self._band = planar_to_parent(self.detector.candidate_points()[:, :3], p.x, p.y, p.yaw)
        self._tracks = self.tracker.update(cones, planar_transform(p.x, p.y, p.yaw))
        self._map(cloud.stamp, cones, p)
        self._plan(self._tracks, p)

    def _map(self, stamp: float, cones: ConeArray, p: Pose2D) -> None:
        """The scan into the cone SLAM; lap 1's poses in map for the raceline."""
        c = cones.cones
        classes = np.where(c["size_class"] == SIZE_LARGE, BIG_ORANGE_CLASS, UNKNOWN_CLASS)
        try:
            self.slam.update(stamp, (p.x, p.y, p.yaw), cones.xy(), classes)
        except ValueError:
            return  # a bad pose or scan: SLAM skips it, the local planner goes on
        if self.config.raceline and self.mission.target_laps() > 1:
            if self.mission.laps_done() == 0 and self.mission.phase is Phase.DRIVE:
                here = np.array([p.x, p.y])
                if self._lap1_from is None:
                    self._lap1_from = here
                # not the launch from the grid: the loop then joins two lines at speed
                away = np.hypot(*(here - self._lap1_from)) >= self.config.raceline_skip_start_m
                if self._lap1_map or away:
                    self._lap1_map.append(self.slam.pose_in_map((p.x, p.y, p.yaw))[:2].copy())
            elif self.mission.laps_done() >= 1 and not self._raceline_tried:
                self._build_raceline()

    def _build_raceline(self) -> None:
        """Lap 1 is done: close the map's loop and fit the raceline (once)."""
        self._raceline_tried = True
        self.slam.close_loop()
        driven = one_loop(np.array(self._lap1_map).reshape(-1, 2))
        marks = self.slam.landmarks()
        cones = np.column_stack([marks["x"], marks["y"]]).astype(np.float64)
        line = lap_raceline(driven, cones, self.config.raceline_config)
        if line is None:
            return
        speeds = speed_profile(line, self.config.raceline_profile, v_start_mps=0.0,
                               v_end_mps=None)  # fmt: skip
        self._raceline = (line, speeds)
        self._tight = self._tight_stretches(line)

    def _tight_stretches(self, line: CentrePath) -> np.ndarray:
        """Per sample of the closed raceline: within a bend much tighter than the car can
        steer (raceline_tight_above_1pm), widened by raceline_tight_before_m and _after_m."""
        out = np.zeros(len(line.s), dtype=bool)
        cfg = self.config
        total = line.length_m
        for i in np.flatnonzero(np.abs(line.curvature) > cfg.raceline_tight_above_1pm):
            ahead = (line.s - line.s[i]) % total  # how far each sample is past sample i
            out |= (ahead <= cfg.raceline_tight_after_m) | (
                ahead >= total - cfg.raceline_tight_before_m
            )
        return out

    def _drives_locally(self) -> bool:
        """Whether the local planner's path is the one driven (not the raceline)."""
        return not self._on_raceline() or self._local_here

    def _see(self, images: Any) -> None:
        """One stereo pair: the camera's cones, fused with the tracked LiDAR cones."""
        assert self.camera_stage is not None and self.fusion is not None
        self._last["camera"] = images.stamp
        if self._pose is None:
            return
        p = self._pose
        odom_T_base = planar_transform(p.x, p.y, p.yaw)
        frame = self.camera_stage.process(images, odom_T_base)
        self.info.camera = frame
        if self._tracks is None:
            return
        tracks = self._tracks.tracks.copy()
        odom_xy = np.column_stack([tracks["x_odom"], tracks["y_odom"]])
        tracks["x"], tracks["y"] = planar_to_child(odom_xy, p.x, p.y, p.yaw).T  # base_link now
        band = planar_to_child(self._band, p.x, p.y, p.yaw)
        fused = self.fusion.fuse(tracks, frame.cones, frame.image, hints=frame.hints, points=band)
        self.info.fused = fused
        for tid, cls in zip(fused["track_id"].tolist(), fused["class_id"].tolist(), strict=True):
            if tid >= 0 and cls != UNKNOWN_CLASS:
                self._colours[tid] = cls
        only = fused[np.isin(fused["source"], (SOURCE_CAMERA, SOURCE_POINTS))]  # no LiDAR cone
        xy = planar_to_parent(np.column_stack([only["x"], only["y"]]), p.x, p.y, p.yaw)
        self._camera_only = np.column_stack([xy, only["class_id"]]).astype(np.float64)

    def _plan(self, tracks: TrackedConeArray, p: Pose2D) -> None:
        """The local centre path from the tracked cones around the car, and its speeds."""
        cfg = self.config
        t = tracks.tracks
        xy = np.column_stack([t["x_odom"], t["y_odom"]]).astype(np.float64)
        c, s = math.cos(p.yaw), math.sin(p.yaw)
        ahead = (xy[:, 0] - p.x) * c + (xy[:, 1] - p.y) * s
        dist = np.hypot(xy[:, 0] - p.x, xy[:, 1] - p.y)
        near = (dist <= cfg.cone_radius_m) & (ahead >= -cfg.cone_behind_m)
        # LiDAR cones carry no colour: big ones are big orange, the rest unknown, unless the
        # side memory knows which boundary they are.
        classes = np.where(t["size_class"] == SIZE_LARGE, BIG_ORANGE_CLASS, UNKNOWN_CLASS)
        ids = t["id"].astype(np.int64)
        votes = np.array([self._sides.get(int(i), 0) for i in ids], dtype=np.int64)
        classes = np.where(votes >= cfg.side_votes_to_label, BLUE, classes)
        classes = np.where(votes <= -cfg.side_votes_to_label, YELLOW, classes)
        if self._colours and self.mission.plans_by_colour:  # the fusion's, where it gave one
            seen = np.array([self._colours.get(int(i), -1) for i in ids], dtype=np.int64)
            classes = np.where(seen >= 0, seen, classes)
        plan_xy, plan_classes = xy[near], classes[near]
        if cfg.camera_only_cones and len(self._camera_only):
            plan_xy = np.vstack([plan_xy, self._camera_only[:, :2]])
            extra = self._camera_only[:, 2].astype(np.int64)
            plan_classes = np.concatenate([plan_classes, extra])
        path = plan_path(plan_xy, plan_classes, (p.x, p.y, p.yaw), cfg.path)
        if path is None or len(path.xy) < 2:
            return
        self._vote_sides(path, xy, ids, dist)
        # only with the camera's colours: without them the widths seen at a fold may belong to
        # the neighbouring stretch (LiDAR only, fssim_fsg went off course with it)
        with_camera = self.camera_stage is not None
        bend = cfg.min_curvature_above_1pm if with_camera else None
        centre = path
        if bend is not None and np.abs(path.curvature).max(initial=0.0) > bend:
            path = min_curvature_path(path, cfg.min_curvature_margin_m, cfg.path.ds_m)
        hairpin = self._hairpin if with_camera and self._drives_locally() else None
        if hairpin is not None and np.abs(path.curvature).max() > hairpin.config.max_curvature_1pm:
            arc = hairpin.plan(centre, (p.x, p.y, p.yaw), plan_xy)
            path = arc if arc is not None else path
        if self._keeps_last_path(path, p):
            return
        speed = math.hypot(p.vx, p.vy)
        self._path, self._path_t = path, self._t
        lat, end = None, cfg.laps_end_speed_mps
        if self.mission.target_laps() == 1:
            lat = track_lat_acc(path, cfg.profile.max_lat_acc_mps2, cfg.track_limits)
            end = cfg.path_end_speed_mps
        self._speeds = speed_profile(path, cfg.profile, speed, end, lat_acc_mps2=lat)

    def _on_raceline(self) -> bool:
        return (
            self._ref is not None and self._ref_key is not None and self._ref_key[0] == "raceline"
        )

    def _raceline_index(self, mx: float, my: float) -> int:
        """The raceline's sample nearest the map point (mx, my)."""
        assert self._raceline is not None
        xy = self._raceline[0].xy
        return int(np.argmin(np.hypot(xy[:, 0] - mx, xy[:, 1] - my)))

    def _update_local_here(self, j: int) -> None:
        """In or out of a tight stretch of the raceline (the car at its sample ``j``): coming
        out, the car joins the raceline again from where it is; going in, the hairpin planner
        starts afresh."""
        if self._tight is None:
            return
        here = bool(self._tight[j])
        if here and not self._local_here and self._hairpin is not None:
            self._hairpin.reset()
        if self._local_here and not here:
            self._join, self._joined = None, False
        self._local_here = here

    def _raceline_in_map(self, car_xy: tuple[float, float], j: int) -> CentrePath:
        """The raceline to drive (map frame): eased on from where the car was when lap 1
        ended (or a tight stretch did), until the car has passed the join. The car is at
        ``car_xy`` in map, nearest the raceline's sample ``j``."""
        assert self._raceline is not None
        line = self._raceline[0]
        if self._joined:
            return line
        if self._join is None:
            self._join = join_line(line, car_xy, self.config.raceline_join_m)
            if self._hairpin is not None:
                self._hairpin.reset()  # lap 1's arc, if one is kept, is not on the raceline
        joined, s0 = self._join
        past = (float(line.s[j]) - s0) % line.length_m
        if self.config.raceline_join_m <= past < 0.5 * line.length_m:
            self._joined, self._join = True, None
            return line
        return joined

    def _keeps_last_path(self, path: CentrePath, p: Pose2D) -> bool:
        """Whether to keep the last path instead of `path` (see PipelineConfig.path_hold_s)."""
        cfg, last = self.config, self._path
        if last is None or last.closed or self._t - self._path_t > cfg.path_hold_s:
            return False
        j = int(np.argmin(np.hypot(last.xy[:, 0] - p.x, last.xy[:, 1] - p.y)))
        left = float(last.s[-1] - last.s[j])
        if left < cfg.path_hold_min_m or path.length_m >= 0.5 * left:
            return False
        end = path.xy[-1]
        off = float(np.min(np.hypot(last.xy[j:, 0] - end[0], last.xy[j:, 1] - end[1])))
        return off > cfg.path_hold_off_m

    def _vote_sides(
        self, path: CentrePath, xy: np.ndarray, ids: np.ndarray, dist: np.ndarray
    ) -> None:
        """One vote per cone near the car beside the start of the path: left or right."""
        cfg = self.config
        first = path.s <= cfg.side_along_m
        if first.sum() < 2:
            return
        pxy, heading = path.xy[first], path.heading[first]
        sel = np.flatnonzero(dist <= cfg.side_range_m)
        if len(sel) == 0:
            return
        d = xy[sel, None, :] - pxy[None, :, :]
        nearest = np.argmin(np.hypot(d[..., 0], d[..., 1]), axis=1)
        off = d[np.arange(len(sel)), nearest]
        h = heading[nearest]
        along = np.cos(h) * off[:, 0] + np.sin(h) * off[:, 1]
        lateral = -np.sin(h) * off[:, 0] + np.cos(h) * off[:, 1]
        lo, hi = cfg.side_lateral_m
        inner = (nearest > 0) & (nearest < len(pxy) - 1)  # abreast the path, not off its ends
        ok = inner & (np.abs(along) < 1.0) & (np.abs(lateral) >= lo) & (np.abs(lateral) <= hi)
        cap = cfg.side_votes_max
        for i, lat in zip(ids[sel[ok]].tolist(), lateral[ok].tolist(), strict=True):
            v = self._sides.get(i, 0) + (1 if lat > 0 else -1)
            self._sides[i] = max(-cap, min(cap, v))

    def _lookahead_speed(self, path_xy: np.ndarray, speed: float) -> float:
        """The speed to give pure pursuit: its own lookahead for `speed`, shortened in bends."""
        pp = self.pure_pursuit.config
        ld = min(max(pp.k_ld_s * speed + pp.l_fc_m, pp.lookahead_min_m), pp.lookahead_max_m)
        if len(path_xy) < 3 or pp.k_ld_s <= 0.0:
            return speed
        # The sharpest bend within the lookahead: its curvature from three points 1 m apart.
        steps = np.hypot(*np.diff(path_xy, axis=0).T)
        s = np.concatenate([[0.0], np.cumsum(steps)])
        within = path_xy[s <= ld + 1.0]
        if len(within) < 3:
            return speed
        head = np.unwrap(np.arctan2(*np.diff(within, axis=0).T[::-1]))
        seg = np.maximum(steps[: len(head)], 1e-3)
        kappa = float(np.max(np.abs(np.diff(head)) / seg[1:])) if len(head) > 1 else 0.0
        if kappa <= 1e-6:
            return speed
        ld_corner = math.sqrt(2.0 * self.config.corner_cut_m / kappa)
        if ld_corner >= ld:
            return speed
        return max((ld_corner - pp.l_fc_m) / pp.k_ld_s, 0.0)

    def _big_cones(self) -> np.ndarray:
        if self._tracks is None:
            return np.zeros((0, 2))
        t = self._tracks.tracks[self._tracks.tracks["size_class"] == SIZE_LARGE]
        return np.column_stack([t["x_odom"], t["y_odom"]]).astype(np.float64)

    def _watchdog(self, speed: float) -> None:
        if self.fault is not None:
            return
        cfg = self.config
        for name, limit in self._stale_s.items():
            if self._t - self._last[name] > limit:
                self.fault = f"{name} stale: nothing for {self._t - self._last[name]:.2f} s"
                return
        if self._pose is None:
            if self._t > cfg.estimator_start_s:
                self.fault = "the state estimator has not started (no good GNSS fix)"
            return
        p = self._pose
        if not all(math.isfinite(v) for v in (p.x, p.y, p.yaw, p.vx, p.vy)):
            self.fault = "the state estimator gave non-finite values"
            return
        phase = self.mission.phase
        if phase in (Phase.DRIVE, Phase.STOP) and self._t - self._path_t > cfg.no_path_s:
            self.fault = f"no path for {self._t - max(self._path_t, 0.0):.2f} s"
            return
        wants = phase is Phase.DRIVE and self.info.target_speed_mps > 1.0
        if wants and speed < 0.3:
            self._still_since = self._t if self._still_since is None else self._still_since
            if self._t - self._still_since > cfg.stuck_s:
                self.fault = f"the car is stuck: at rest for {cfg.stuck_s:g} s while driving"
        else:
            self._still_since = None

    # --- acting ----------------------------------------------------------------------------

    def _act(self, d: MissionDecision, speed: float) -> VehicleCommand:
        cfg, info = self.config, self.info
        if d.emergency_brake:
            return VehicleCommand(0.0, math.degrees(self.info.steering_rad), cfg.ebs_brake_pct)
        if d.phase is Phase.ABORTED:
            steer = self._steer(speed) if speed > 0.5 else 0.0
            return VehicleCommand(0.0, math.degrees(steer), cfg.abort_brake_pct)
        if d.steering_rad is not None:
            target = d.drive_speed_mps or 0.0
            info.target_speed_mps = target
            u = self.speed_controller.compute(target, 0.0, speed, self._dt)
            info.steering_rad = d.steering_rad
            self.pure_pursuit.reset(d.steering_rad)
            return VehicleCommand(u.axle_torque_nm, math.degrees(d.steering_rad), u.brake_pct)
        self._use_reference(d)
        if (
            self._active()[0] is None
            or self._pose is None
            or d.phase
            in (
                Phase.WAIT,
                Phase.FINISHED,
            )
        ):
            self.speed_controller.reset()
            return VehicleCommand(0.0, 0.0, cfg.hold_brake_pct)
        target, accel = self._target_speed(d, speed)
        info.target_speed_mps = target
        steer = self._steer(speed)
        u = self.speed_controller.compute(target, accel, speed, self._dt)
        return VehicleCommand(u.axle_torque_nm, math.degrees(steer), u.brake_pct)

    def _use_reference(self, d: MissionDecision) -> None:
        """A mission's reference path (skidpad) replaces the planner's while it is given; after
        lap 1 of a multi-lap mission the raceline does (moved from map into odom)."""
        if d.path_odom is None and self._raceline is not None:
            # moved again only when the correction changed (at most once a scan)
            line = self._raceline[0]
            if self._pose is not None:
                p = self._pose
                mx, my = (float(v) for v in self.slam.pose_in_map((p.x, p.y, p.yaw))[:2])
                j = self._raceline_index(mx, my)
                self._update_local_here(j)
                line = self._raceline_in_map((mx, my), j)
            joining = self._join[1] if self._join is not None else None
            key = ("raceline", joining, *np.asarray(self.slam.map_T_odom, dtype=float).tolist())
            if key != self._ref_key or self._ref is None:
                self._ref_key = key
                speeds = self._raceline[1]
                odom_T_map = np.linalg.inv(self.slam.map_T_odom_matrix())
                xy = line.xy @ odom_T_map[:2, :2].T + odom_T_map[:2, 3]
                heading = line.heading + math.atan2(odom_T_map[1, 0], odom_T_map[0, 0])
                self._ref = (CentrePath(xy, line.s, heading, line.curvature, line.width_left,
                                        line.width_right, True), speeds)  # fmt: skip
            if not self._local_here:  # there the local path's age counts (watchdog, hold)
                self._path_t = self._t
            return
        if d.path_odom is None:
            self._ref = None
            return
        key = (len(d.path_odom), float(d.path_odom[0, 0]), float(d.path_odom[0, 1]), d.path_closed)
        if key != self._ref_key or self._ref is None:
            self._ref_key = key
            path = centre_path_of(np.asarray(d.path_odom, dtype=np.float64), d.path_closed)
            speeds = speed_profile(path, self.config.profile, v_start_mps=0.0, v_end_mps=None)
            self._ref = (path, speeds)
        self._path_t = self._t

    def _active(self) -> tuple[CentrePath | None, np.ndarray | None]:
        """The path to follow and its speeds: the mission's path or the raceline (but the
        planner's in the raceline's tight bends), else the planner's."""
        if self._ref is not None and not (self._local_here and self._on_raceline()):
            return self._ref
        return self._path, self._speeds

    def _steer(self, speed: float) -> float:
        """Pure pursuit along the part of the path ahead of the car."""
        p, path = self._pose, self._active()[0]
        if p is None or path is None:
            return 0.0
        idx = path_ahead(path.xy, path.closed, p.x, p.y, self.config.path_ahead_m)
        local = path.xy[idx]
        self.info.path_odom = local
        lookahead_speed = self._lookahead_speed(local, speed)
        cmd = self.pure_pursuit.compute(path_to_base_link(local, p), lookahead_speed, self._dt)
        self.info.steering_rad = cmd.steering_rad
        return cmd.steering_rad

    def _target_speed(self, d: MissionDecision, speed: float) -> tuple[float, float]:
        """The profile's speed a little ahead of the car (and its acceleration), capped by the
        mission and by the controlled stop."""
        p, (path, v) = self._pose, self._active()
        assert p is not None and path is not None and v is not None
        idx = path_ahead(path.xy, path.closed, p.x, p.y, self.config.path_ahead_m)
        ds = float(np.median(np.diff(path.s))) if len(path.s) > 1 else 0.5
        k = min(round(speed * self.config.speed_preview_s / max(ds, 1e-3)), len(idx) - 2)
        j, j1 = idx[max(k, 0)], idx[max(k, 0) + 1]
        target = float(v[j])
        accel = (float(v[j1]) ** 2 - target**2) / (2.0 * max(ds, 1e-3))
        if target > d.max_speed_mps:
            target, accel = d.max_speed_mps, 0.0
        if d.stop_in_m is not None:
            room = max(d.stop_in_m - self.config.stop_margin_m, 0.0)
            v_stop = math.sqrt(2.0 * self.config.stop_decel_mps2 * room)
            if v_stop < target:
                target, accel = v_stop, -self.config.stop_decel_mps2 if room > 0 else 0.0
        return max(target, 0.0), accel
