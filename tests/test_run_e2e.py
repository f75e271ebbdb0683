"""End to end: `python -m fsai.run` drives a short track with the whole stack in the loop."""

from __future__ import annotations

import json

import pytest

from fsai.run import RunOptions, main, run
from fsai.viz.mcap_log import TOPICS
from test_viz_mcap import read_log

REPORT_KEYS = {
    "mission", "track", "finished", "laps", "cones_hit", "off_course", "penalties_s",
    "total_time_s", "mean_speed_mps", "max_speed_mps", "max_lat_acc_mps2", "loc_rmse_m",
    "sim_time_s", "wall_time_s", "rtf",
}  # fmt: skip


@pytest.fixture(scope="module")
def autocross(tmp_path_factory):
    out = tmp_path_factory.mktemp("autocross")
    report = run(RunOptions(mission="autocross", track="eufs_small_track", out=out,
                            progress=False))  # fmt: skip
    return out, report


def test_autocross_finishes_clean(autocross):
    _, report = autocross
    assert report["finished"] is True, report["end_reason"]
    assert report["cones_hit"] == 0 and report["off_course"] == 0
    assert report["penalties_s"] == 0.0
    assert len(report["laps"]) == 1 and report["laps"][0]["lap"] == 1
    assert 10.0 < report["laps"][0]["time_s"] < 60.0
    assert report["stack_laps"] == 1
    assert report["mean_speed_mps"] >= 5.0
    assert report["loc_rmse_m"] < 0.2


def test_the_run_folder_holds_the_report_plots_and_log(autocross):
    out, report = autocross
    for name in ("report.json", "report.md", "trajectory.png", "speed.png", "run.mcap"):
        assert (out / name).stat().st_size > 0, name
    saved = json.loads((out / "report.json").read_text())
    assert set(saved) >= REPORT_KEYS
    assert saved["finished"] is True and saved["laps"] == report["laps"]
    assert "| cones hit | 0 |" in (out / "report.md").read_text()
    assert (out / "trajectory.png").read_bytes()[:4] == b"\x89PNG"


def test_the_log_has_every_channel_with_its_schema_and_rate(autocross):
    out, report = autocross
    got = read_log(out / "run.mcap")
    assert set(got) == set(TOPICS)
    for topic, entry in got.items():
        assert entry["schema"] == TOPICS[topic] and entry["encoding"] == "json"
    sim_t = report["sim_time_s"]
    counts = {topic: len(entry["messages"]) for topic, entry in got.items()}
    assert abs(counts["/tf"] - 20 * sim_t) <= 2
    assert abs(counts["/truth/pose"] - 20 * sim_t) <= 2
    assert abs(counts["/lidar/points"] - 2 * sim_t) <= 2
    assert abs(counts["/perception/cones"] - 10 * sim_t) <= 2
    assert abs(counts["/fusion/cones"] - 15 * sim_t) <= 0.1 * 15 * sim_t  # each stereo pair
    assert counts["/track/cones"] == 1
    assert counts["/ekf/pose"] > 0.9 * counts["/tf"]


def test_a_run_without_lidar_stops_says_why_and_still_reports(tmp_path):
    report = run(RunOptions(mission="autocross", track="eufs_small_track", out=tmp_path,
                            sensors=(), progress=False, max_time_s=5.0))  # fmt: skip
    assert report["finished"] is False
    assert "lidar stale" in report["end_reason"]
    saved = json.loads((tmp_path / "report.json").read_text())
    assert saved["finished"] is False and saved["laps"] == []
    assert (tmp_path / "run.mcap").stat().st_size > 0


def test_a_bad_track_is_a_clear_error(capsys):
    assert main(["--track", "no_such_track", "--no-progress"]) == 2
    assert "no track 'no_such_track'" in capsys.readouterr().err


def test_the_same_seed_gives_the_same_run(tmp_path):
    """Determinism: every decision depends on simulated time only, so two runs with the same
    seed give identical reports (wall-clock fields aside)."""
    reports = [
        run(
            RunOptions(
                mission="autocross",
                track="eufs_peanut",
                out=tmp_path / name,
                progress=False,
                max_time_s=12.0,
                sensors=("lidar",),
            )
        )
        for name in ("a", "b")
    ]
    wall = {"wall_time_s", "rtf", "out"}
    a, b = ({k: v for k, v in r.items() if k not in wall} for r in reports)
    assert a["sim_time_s"] > 10.0
    assert a == b
