"""Bad input across the tools: a clear error naming what is wrong, never a traceback.

Track geometry (a side with no cones, cones on one spot), the CAN monitor's arguments and the
detector bench's model file. Each case here crashed before (IndexError, ValueError from
time.sleep, onnxruntime's own exception).
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
import pytest

from fsai.benchmarks import detector as detector_bench
from fsai.can import monitor
from fsai.sim.referee import Referee
from fsai.track.layout import (
    Pose,
    Track,
    TrackCone,
    TrackGeometryError,
    boundaries,
    centreline,
    timing_lines,
)

BLUE_ONLY = [TrackCone(4.0 * i, 2.0, "blue") for i in range(20)]
ONE_SPOT = [TrackCone(5.0, 5.0, c) for c in ("blue", "blue", "big_orange", "big_orange")]


@pytest.mark.parametrize(
    ("cones", "side", "colour"),
    [
        (BLUE_ONLY, "right", "yellow"),
        ([TrackCone(4.0 * i, -2.0, "yellow") for i in range(20)], "left", "blue"),
        (ONE_SPOT, "right", "yellow"),
        ([], "left", "blue"),
    ],
    ids=["blue only", "yellow only", "one spot", "no cones"],
)
def test_a_track_without_a_side_is_a_geometry_error(cones, side: str, colour: str) -> None:
    track = Track("lopsided", cones, Pose(0.0, 0.0, 0.0))
    with pytest.raises(TrackGeometryError) as err:
        boundaries(track)
    message = str(err.value)
    assert message.startswith(f"track 'lopsided': no {side} boundary: no {colour} cone")
    assert isinstance(err.value, ValueError) and err.value.problem in message
    assert centreline(track).shape == (0, 2)  # as documented: empty when a side has no cone


def test_the_referee_of_a_one_sided_track_says_why() -> None:
    with pytest.raises(TrackGeometryError, match="no right boundary: no yellow cone"):
        Referee(Track("blue", BLUE_ONLY + ONE_SPOT[2:]), "trackdrive")


@pytest.mark.parametrize(
    "big",
    [[(5.0, 5.0)] * 4, [(5.0, 5.0)], [(5.0, 2.0), (5.0, -2.0), (90.0, 2.0)]],
    ids=["on one spot", "a lone cone", "a lone cone far ahead"],
)
def test_big_orange_cones_that_make_no_line_give_no_nan_line(big) -> None:
    cones = [TrackCone(x, y, "big_orange") for x, y in big] + BLUE_ONLY
    track = Track("t", cones, Pose(0.0, 0.0, 0.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # before: "Mean of empty slice", a NaN line
        lines = timing_lines(track)
    assert lines  # before: none for a lone cone, and the referee's lines[0] an IndexError
    for line in lines:
        assert np.isfinite(line.left).all() and np.isfinite(line.right).all()
        assert np.isfinite(line.normal).all()


@pytest.mark.parametrize("value", ["-1", "0", "nan", "inf", "-inf", "1e12"])
def test_the_can_monitor_refuses_a_bad_refresh(value: str, capsys) -> None:
    # before: ValueError from time.sleep (negative), OverflowError (huge), NaN a hang
    with pytest.raises(SystemExit) as err:
        monitor.main(["virtual", f"--refresh-s={value}", "--once"])
    assert err.value.code == 2
    message = capsys.readouterr().err
    assert "error: --refresh-s: expected seconds in (0, 3600]" in message


def test_the_can_monitor_runs_with_a_good_refresh(capsys) -> None:
    assert monitor.main(["virtual", "--refresh-s", "0.01", "--once"]) == 0
    assert "0 decoded, 0 bad" in capsys.readouterr().out


def _bench_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    detector_bench.add_arguments(parser)
    return parser.parse_args(argv)


@pytest.mark.parametrize(
    "data", [b"not a model", b"", bytes(range(256)) * 64], ids=["text", "empty", "bytes"]
)
def test_the_detector_bench_says_a_model_is_corrupt_and_exits_2(
    data: bytes, tmp_path: Path, capsys
) -> None:
    model = tmp_path / "corrupt.onnx"
    model.write_bytes(data)
    args = _bench_args(["--model", str(model), "--data", str(tmp_path), "--plots", str(tmp_path)])
    with pytest.raises(SystemExit) as err:
        detector_bench.run_from_args(args)
    assert err.value.code == 2
    message = capsys.readouterr().err
    assert f"error: not an ONNX model: {model} (ONNX Runtime cannot load it:" in message
    assert "Traceback" not in message


def test_the_detector_bench_says_a_model_is_missing_and_exits_2(tmp_path: Path, capsys) -> None:
    args = _bench_args(["--model", str(tmp_path / "none.onnx"), "--data", str(tmp_path)])
    with pytest.raises(SystemExit) as err:
        detector_bench.run_from_args(args)
    assert err.value.code == 2
    assert f"no detector model at {tmp_path / 'none.onnx'}" in capsys.readouterr().err


def test_the_bench_command_says_a_model_is_corrupt_and_exits_2(tmp_path: Path, capsys) -> None:
    """Through `python -m fsai.bench`: its --config (the stack's) and the stage's options agree."""
    from fsai.bench import main

    model = tmp_path / "corrupt.onnx"
    model.write_bytes(b"not a model")
    argv = ["detector", "--model", str(model), "--data", str(tmp_path), "--plots", str(tmp_path)]
    with pytest.raises(SystemExit) as err:
        main(argv)
    assert err.value.code == 2
    assert f"error: not an ONNX model: {model}" in capsys.readouterr().err


def test_gui_without_a_display_is_refused_before_the_run(tmp_path: Path, monkeypatch, capsys):
    from fsai.run import main

    monkeypatch.delenv("DISPLAY", raising=False)
    argv = ["--gui", "--mission", "autocross", "--out", str(tmp_path / "run"), "--no-progress"]
    assert main(argv) == 2
    assert "--gui needs a display, and DISPLAY is not set" in capsys.readouterr().err


def test_the_summary_of_a_run_that_produced_nothing_reads_n_a() -> None:
    from fsai.run import summary

    report = {"mission": "autocross", "track": "far", "finished": False,
              "end_reason": "time limit", "laps": [], "laps_target": 1, "total_time_s": 0.0,
              "penalties_s": 0.0, "cones_hit": 0, "off_course": 0, "mean_speed_mps": 0.0,
              "max_speed_mps": 0.0, "max_lat_acc_mps2": 0.0, "map_cones": 0,
              "loc_rmse_m": None, "map_rmse_m": None, "sim_time_s": 1.0, "wall_time_s": 0.0,
              "rtf": None}  # fmt: skip
    text = summary(report)
    assert "localisation RMSE n/a m" in text and "(RTF n/a)" in text and "laps 0/1: none s" in text


@pytest.mark.parametrize("where", ["lat", "lon", "letter"])
def test_a_pcan_gps_fix_off_the_globe_is_dropped_and_counted(where: str) -> None:
    from fsai.can import AiSide
    from fsai.can.pcan_gps import gnss_frames
    from fsai.msgs import GnssFix

    ai = AiSide()
    fix = GnssFix(0.0, "gnss_link", 48.0, 11.0, 500.0, True, 0.02, course_rad=0.0, speed_mps=1.0)
    frames = gnss_frames(ai.codec, fix, 12)
    # each field within its DBC range, the place not on earth (90 deg 30 min north)
    name, change = {
        "lat": ("PCAN_GPS_Latitude", {"GPS_Latitude_Degree": 90, "GPS_Latitude_Minutes": 30}),
        "lon": ("PCAN_GPS_Longitude", {"GPS_Longitude_Degree": 180, "GPS_Longitude_Minutes": 30}),
        "letter": ("PCAN_GPS_Latitude", {"GPS_IndicatorNS": ord("X")}),
    }[where]
    for k, frame in enumerate(frames):
        decoded = ai.codec.decode_checked(frame)
        if decoded is not None and decoded.name == name:
            frames[k] = ai.codec.encode(name, dict(decoded.signals, **change))
    ai.step(1.0, frames)
    assert ai.take_measurements().gnss == [] and ai._gps.rejected == 1
