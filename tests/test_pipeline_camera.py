"""The camera in the loop: the stack's fusion gives the tracked LiDAR cones the right colours
on a simulated drive, and a lost camera stops the car like any other sensor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fsai.mission import Phase, make_mission
from fsai.perception.stereo import CameraModel
from fsai.pipeline import Pipeline, PipelineConfig
from fsai.sim.simulator import SimConfig, Simulator
from fsai.sim.track_io import load_track
from fsai.sim.vehicle import VehicleCommand

CLASS_OF_COLOUR = {"orange": 0, "yellow": 1, "blue": 2, "big_orange": 3, "unknown": 4}


def _drive(sim: Simulator, pipeline: Pipeline, seconds: float, camera: bool = True) -> None:
    command = VehicleCommand(0.0, 0.0, 30.0)
    for _ in range(round(seconds / 0.01)):
        readings = sim.step(command, 0.01)
        if not camera:
            readings.stereo = []
        command = pipeline.step(readings, sim.time_s)


@pytest.fixture(scope="module")
def drive() -> tuple[Pipeline, object]:
    track = load_track("eufs_small_track")
    cfg = SimConfig(camera=True)
    with Simulator(cfg) as sim:
        sim.reset(track, seed=3)
        camera = CameraModel.from_stereo_camera(sim.camera)
        config = PipelineConfig(camera_stereo=False)  # ground and box depths: a faster test
        pipeline = Pipeline(make_mission("autocross"), track.car_start.yaw, cfg.datum, config,
                            camera=camera)  # fmt: skip
        _drive(sim, pipeline, 6.0)
    return pipeline, track


def test_fused_colours_are_the_true_colours(drive):
    pipeline, track = drive
    assert pipeline.fault is None and pipeline.mission.phase is Phase.DRIVE
    truth = np.array([(c.x, c.y) for c in track.cones])
    truth_class = np.array([CLASS_OF_COLOUR[c.colour] for c in track.cones])
    tracks = pipeline.info.tracks.tracks
    right = coloured = 0
    for t in tracks:
        cls = pipeline._colours.get(int(t["id"]))
        if cls is None:
            continue
        nearest = int(np.argmin(np.hypot(*(truth - (t["x_odom"], t["y_odom"])).T)))
        coloured += 1
        right += int(cls == truth_class[nearest])
    # the car has passed ~40 m of track: most tracked cones have a colour, nearly all right
    assert coloured >= 0.5 * len(tracks) and coloured >= 12
    assert right >= 0.95 * coloured
    fused = pipeline.info.fused
    assert fused is not None and len(fused) > 0
    assert math.isfinite(pipeline.fusion.depth_correction)


def test_the_scans_cone_height_band_reaches_the_fusion_in_odom(drive):
    pipeline, track = drive
    band = pipeline._band  # odom x, y, z of the last scan's returns 0.05-0.5 m up
    assert band.shape[1] == 3 and len(band) > 20
    truth = np.array([(c.x, c.y) for c in track.cones])
    nearest = np.min(np.hypot(*(band[:, None, :2] - truth[None]).transpose(2, 0, 1)), axis=1)
    assert np.median(nearest) < 0.25  # the returns are the cones' (the sim's odom is the world)
    assert "point_cones" in pipeline.fusion.stats


def test_a_lost_camera_stops_the_car_and_says_why():
    track = load_track("eufs_small_track")
    cfg = SimConfig(camera=True)
    with Simulator(cfg) as sim:
        sim.reset(track, seed=4)
        camera = CameraModel.from_stereo_camera(sim.camera)
        config = PipelineConfig(camera_stereo=False)
        pipeline = Pipeline(make_mission("autocross"), track.car_start.yaw, cfg.datum, config,
                            camera=camera)  # fmt: skip
        _drive(sim, pipeline, 1.0)
        assert pipeline.fault is None
        _drive(sim, pipeline, 0.7, camera=False)
        assert pipeline.fault is not None and pipeline.fault.startswith("camera stale")
        assert pipeline.mission.phase is Phase.ABORTED


def test_colour_hints_reach_the_camera_stage_only_when_asked():
    from fsai.sim.sensor_config import CameraConfig

    K = np.array([[224.0, 0.0, 320.0], [0.0, 224.0, 179.0], [0.0, 0.0, 1.0]])
    camera = CameraModel(K, 0.12, CameraConfig().optical_mount, 640, 360)
    datum = SimConfig().datum
    off = Pipeline(make_mission("autocross"), 0.0, datum, PipelineConfig(), camera=camera)
    assert off.camera_stage is not None and off.camera_stage.hint_threshold is None
    on = Pipeline(make_mission("autocross"), 0.0, datum, PipelineConfig(colour_hints=True),
                  camera=camera)  # fmt: skip
    assert on.camera_stage is not None
    assert on.camera_stage.hint_threshold == pytest.approx(0.05)
