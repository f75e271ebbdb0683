"""Generated tracks: the rules hold over seeds, one seed gives one track, the official geometry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fsai.track.generators import (
    SkidpadConfig,
    acceleration_track,
    random_track,
    skidpad_track,
    validate_track,
)
from fsai.track.layout import Track, TrackCone, boundaries, timing_lines
from fsai.track.track_io import load_track, save_track

SEEDS = range(6)


def _start_xy(track: Track) -> np.ndarray:
    return np.array([track.car_start.x, track.car_start.y])


@pytest.mark.parametrize("seed", SEEDS)
def test_random_track_obeys_the_rules(seed: int) -> None:
    track = random_track(seed)
    assert validate_track(track) == []
    left, right = boundaries(track)
    lap = 0.5 * sum(np.linalg.norm(np.roll(p, -1, 0) - p, axis=1).sum() for p in (left, right))
    assert 200.0 <= lap <= 500.0
    assert len(track.xy("big_orange")) == 4
    assert len(left) + len(right) == len(track.cones)  # every cone on a boundary
    s, lat = timing_lines(track)[0].to_line_frame(_start_xy(track))
    assert s == pytest.approx(-5.0, abs=0.3) and abs(lat) < 0.3


def test_random_track_lap_range_is_honoured() -> None:
    track = random_track(3, length_range=(200.0, 260.0))
    left, right = boundaries(track)
    lap = 0.5 * sum(np.linalg.norm(np.roll(p, -1, 0) - p, axis=1).sum() for p in (left, right))
    assert 200.0 <= lap <= 260.0


def test_one_seed_one_track() -> None:
    assert random_track(4).cones == random_track(4).cones
    assert random_track(4).cones != random_track(5).cones
    assert skidpad_track(1).cones == skidpad_track(1).cones
    assert acceleration_track(2).cones == acceleration_track(2).cones
    assert acceleration_track(2).cones != acceleration_track(3).cones


def test_validate_track_finds_a_gap_and_a_narrow_track() -> None:
    track = random_track(0)
    blue = [i for i, c in enumerate(track.cones) if c.colour == "blue"]
    gappy = Track(
        "gappy", [c for i, c in enumerate(track.cones) if i not in blue[5:8]], track.car_start
    )
    assert any("left cone spacing" in p for p in validate_track(gappy))
    centre = track.xy().mean(axis=0)
    shrunk = [
        TrackCone(*(centre + 0.5 * (np.array([c.x, c.y]) - centre)), c.colour) for c in track.cones
    ]
    problems = validate_track(Track("small", shrunk, track.car_start))
    assert any(p.startswith("width") for p in problems)
    assert any(p.startswith("lap") for p in problems)


def test_acceleration_is_75_m_with_a_braking_zone(tmp_path: Path) -> None:
    track = acceleration_track(7)
    start, finish = timing_lines(track)
    assert np.linalg.norm(finish.centre - start.centre) == pytest.approx(75.0, abs=0.1)
    assert validate_track(track) == []
    width = 2.0 * start.half_length_m
    assert 3.0 - 0.1 <= width <= 3.8 + 0.1
    orange = track.xy("orange")
    assert orange[:, 0].max() == pytest.approx(175.0, abs=0.1)  # 100 m exit lane
    # Front of the car (base_link + 2.1725 m) 0.30 m behind the start line.
    assert track.car_start.x + 2.1725 == pytest.approx(-0.3)
    back = load_track(save_track(track, tmp_path / f"{track.name}.csv"))
    assert back.cones == track.cones and back.car_start == track.car_start
    assert back.event == "acceleration"


def test_skidpad_official_geometry() -> None:
    cfg = SkidpadConfig(cone_jitter_m=0.0)
    track = skidpad_track(0, cfg)
    assert track.event == "skidpad"
    xy = np.vstack([track.xy("blue"), track.xy("yellow")])
    for cy in (-9.125, 9.125):
        r = np.hypot(xy[:, 0], xy[:, 1] - cy)[xy[:, 1] * cy > 0]  # this side
        assert np.sum(np.abs(r - 7.625) < 1e-9) == 16  # inner circle, 15.25 m diameter
        assert np.sum(np.abs(r - 10.625) < 1e-9) == 13  # outer circle, 21.25 m diameter
    assert len(track.xy("big_orange")) == 4
    (line,) = timing_lines(track)
    assert np.allclose(line.centre, [0.0, 0.0]) and np.allclose(line.normal, [1.0, 0.0])
    assert line.to_line_frame(_start_xy(track))[0] == pytest.approx(-15.0)
    # Inner cones 2.99 m apart (16 on a 7.625 m circle), none on the crossing lane.
    inner = xy[np.abs(np.hypot(xy[:, 0], xy[:, 1] + 9.125) - 7.625) < 1e-9]
    assert np.sort(np.linalg.norm(inner - inner[0], axis=1))[1] == pytest.approx(2.975, abs=0.01)
    assert not np.any((np.abs(xy[:, 0]) < 3.0) & (np.abs(xy[:, 1]) < 1.4))


def test_random_track_round_trip(tmp_path: Path) -> None:
    track = random_track(2)
    back = load_track(save_track(track, tmp_path / "random_2.csv"))
    assert back.cones == track.cones and back.car_start == track.car_start
    assert validate_track(back) == []


@pytest.mark.parametrize(
    ("cones", "problem"),
    [
        ([TrackCone(4.0 * i, 2.0, "blue") for i in range(30)], "no right boundary: no yellow"),
        ([TrackCone(4.0 * i, -2.0, "yellow") for i in range(30)], "no left boundary: no blue"),
        ([TrackCone(5.0, 5.0, "blue")] * 4 + [TrackCone(5.0, 5.0, "big_orange")] * 4, "no right"),
        (
            [TrackCone(5.0, 5.0, c) for c in ("blue", "yellow", "big_orange", "big_orange")],
            "too few boundary cones: 1 left, 1 right",
        ),
        ([], "no left boundary"),
    ],
    ids=["blue only", "yellow only", "one spot, one side", "one spot", "no cones"],
)
@pytest.mark.filterwarnings("error::RuntimeWarning")  # before: NaN timing lines, "mean of empty"
def test_validate_track_lists_a_missing_side_as_a_problem(cones, problem: str) -> None:
    # before: an IndexError from boundaries()
    for event in ("trackdrive", "autocross"):
        assert any(problem in p for p in validate_track(Track("bad", cones, event=event)))
    problems = validate_track(Track("bad", cones, event="acceleration"))
    assert problems == ["acceleration: no start and finish lines of big orange cones"]
