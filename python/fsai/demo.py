"""`python -m fsai.demo`: LiDAR cone detection and tracking on synthetic scans, printed.

Until the main job (`python -m fsai.run`) exists, this is what `make demo` runs: one cluttered
16-beam scan through the C++ detector, each cone found set against the truth, then a short drive
along the track with the multi-frame tracker.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from fsai.msgs import PointCloud
from fsai.perception.evaluation import evaluate_detections, match_cones
from fsai.perception.lidar import ConeTracker, LidarConeDetector, load_lidar_settings
from fsai.sim import synthetic_lidar as sim
from fsai.sim import synthetic_scenes as scenes

SIZE_NAMES = {0: "small", 1: "large", 2: "?"}


def _yaw_pose(x: float, y: float, yaw: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    pose[:2, 3] = x, y
    return pose


def single_scan(seed: int) -> None:
    settings = load_lidar_settings()
    mount = settings.base_T_lidar
    rng = np.random.default_rng(seed)
    scene = scenes.curved_track_scene(rng, slope=(0.01, 0.005), distractors=True, clutter=True)
    scan = sim.render_scan(scene, mount, sim.LidarModel(), rng, keep_no_return=True)
    detector = LidarConeDetector(settings)
    cones = detector.detect(PointCloud(0.0, "lidar_link", scan.points))
    stats = detector.stats
    others = len(scene.cylinders) + len(scene.boxes)
    print(f"scan: {len(scan.points)} rays, {stats['kept_points']} points kept, "
          f"{len(scene.cones)} cones and {others} other objects in the scene")  # fmt: skip
    det_i, truth_i = match_cones(cones.xy(), scan.cone_truth[:, :2], 0.5)
    truth_of = dict(zip(det_i.tolist(), truth_i.tolist(), strict=True))
    print(f"\n{'x m':>7} {'y m':>7} {'range':>6} {'pts':>4} {'size':>5} {'conf':>5}  truth")
    for j in np.argsort(cones.cones["range"]):
        c = cones.cones[j]
        t = truth_of.get(int(j))
        if t is None:
            truth = "false positive"
        else:
            error_cm = 100 * np.hypot(*(scan.cone_truth[t, :2] - (c["x"], c["y"])))
            truth = f"{scene.cones[t].colour:<10} error {error_cm:.1f} cm"
        size = SIZE_NAMES[int(c["size_class"])]
        print(f"{c['x']:7.2f} {c['y']:7.2f} {c['range']:6.1f} {c['num_points']:4d} "
              f"{size:>5} {c['confidence']:5.2f}  {truth}")  # fmt: skip
    truth_range = np.hypot(*(scan.cone_truth[:, :2] - mount[:2, 3]).T)
    m = evaluate_detections(cones.xy(), scan.cone_truth[:, :2], truth_range,
                            detected_range_m=cones.cones["range"].astype(float))  # fmt: skip
    recall = ", ".join(f"{k.replace('_', '-')} m {v:.2f}" for k, v in m.recall.items())
    print(f"\nrecall by range: {recall}")
    print(f"precision {m.precision:.3f}, median position error {m.median_error_m * 100:.1f} cm")
    a, b, c = stats["ground_plane"]
    print(f"ground plane z = {a:+.3f} {b:+.4f} x {c:+.4f} y (true slopes +0.0100, +0.0050)")
    print(f"stages: crop {stats['crop_ms']:.2f} ms, ground {stats['ground_ms']:.2f} ms, "
          f"cluster {stats['cluster_ms']:.2f} ms, validate {stats['validate_ms']:.2f} ms, "
          f"total {stats['total_ms']:.2f} ms")  # fmt: skip


def short_drive(seed: int, scans: int = 30, speed_mps: float = 10.0) -> None:
    """Drives along the track's centreline at 10 Hz: the tracker confirms and smooths cones."""
    settings = load_lidar_settings()
    mount = settings.base_T_lidar
    scene = scenes.curved_track_scene(np.random.default_rng(seed), length_m=120.0)
    scene.ego_box = None  # the scene is the odom frame here; the car moves through it
    centre = scene.centreline_xy
    step = np.hypot(*np.diff(centre, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(step)])
    s0 = float(s[np.argmin(np.hypot(*centre.T))])  # the car starts at the origin
    detector, tracker = LidarConeDetector(settings), ConeTracker(settings)
    rng = np.random.default_rng(seed + 1)
    print(f"\ndrive: {scans} scans at {speed_mps:.0f} m/s along the track")
    for k in range(scans):
        sk = s0 + k * speed_mps * 0.1
        x, y = np.interp(sk, s, centre[:, 0]), np.interp(sk, s, centre[:, 1])
        dx, dy = np.interp(sk + 0.5, s, centre[:, 0]) - x, np.interp(sk + 0.5, s, centre[:, 1]) - y
        pose = _yaw_pose(x, y, np.arctan2(dy, dx))
        scan = sim.render_scan(scene, pose @ mount, sim.LidarModel(), rng)
        cones = detector.detect(PointCloud(0.1 * k, "lidar_link", scan.points))
        tracks = tracker.update(cones, pose)
        if k % 10 == 9 or k == scans - 1:
            _print_tracks(0.1 * k, len(cones), tracks.tracks, scan.cone_truth[:, :2])


def _print_tracks(t: float, n_cones: int, tracks: np.ndarray, truth_xy: np.ndarray) -> None:
    xy = np.column_stack([tracks["x_odom"], tracks["y_odom"]])
    di, ti = match_cones(xy, truth_xy, 0.3)
    errors = np.hypot(*(xy[di] - truth_xy[ti]).T)
    median_cm = 100 * np.median(errors) if len(errors) else float("nan")
    print(f"  t = {t:4.1f} s: {n_cones:3d} cones in the scan, {len(tracks):3d} confirmed tracks "
          f"({len(di)} on true cones), median smoothed error {median_cm:.1f} cm")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fsai.demo", description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    single_scan(args.seed)
    short_drive(args.seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
