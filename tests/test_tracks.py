"""Track files: the built-in tracks, the CSV round trip, every malformed-file error and the start
pose of a file without one."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from fsai.track.generators import acceleration_track, random_track, skidpad_track
from fsai.track.layout import Track, timing_lines
from fsai.track.track_io import (
    TRACKS_DIR,
    TrackFormatError,
    TrackIoConfig,
    builtin_tracks,
    load_track,
    parse_track,
    save_track,
)


def _index_counts() -> dict[str, int]:
    text = (TRACKS_DIR / "INDEX.md").read_text()
    return {m[0]: int(m[1]) for m in re.findall(r"^\| (\w+)\.csv \| [^|]+ \| (\d+) \|", text, re.M)}


def test_sixteen_builtin_tracks_with_their_licence() -> None:
    assert len(builtin_tracks()) == 16
    assert "fssim_fsg" in builtin_tracks()
    assert "MIT License" in (TRACKS_DIR / "LICENSE-MIT.txt").read_text()


@pytest.mark.parametrize("name", builtin_tracks())
def test_builtin_track_loads_with_the_index_numbers(name: str) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        track = load_track(name)
    dropped = [w for w in caught if "dropped" in str(w.message)]
    assert len(track.cones) + len(dropped) == _index_counts()[name]  # duplicates said, not kept
    assert track.name == name
    expected = (
        "acceleration"
        if "acceleration" in name
        else "skidpad"
        if "skidpad" in name
        else "trackdrive"
    )
    assert track.event == expected
    xy = track.xy()
    assert np.isfinite(xy).all()
    assert 20.0 < np.ptp(xy, axis=0).max() < 250.0  # metres, not millimetres or degrees
    assert len(track.xy("big_orange")) >= 4
    # The car is staged behind the first timing line, close to it.
    s, lat = timing_lines(track)[0].to_line_frame(np.array([track.car_start.x, track.car_start.y]))
    assert -20.0 < s < 0.0 and abs(lat) < 1.0


def test_fssim_start_moved_from_front_wing_to_base_link() -> None:
    track = load_track("fssim_fsg")
    assert track.car_start.x == pytest.approx(-TrackIoConfig().front_wing_to_base_link_m)
    by_path = load_track(TRACKS_DIR / "fssim_fsg.csv")  # a path is taken as written
    assert by_path.car_start.x == 0.0
    eufs = load_track("eufs_skidpad")
    assert (eufs.car_start.x, eufs.car_start.y) == (0.0, -14.4)
    assert eufs.car_start.yaw == pytest.approx(math.pi / 2, abs=1e-6)


def test_unknown_name_lists_the_builtin_tracks() -> None:
    with pytest.raises(FileNotFoundError, match=r"no track 'nowhere'.*fssim_fsg"):
        load_track("nowhere")


@pytest.mark.parametrize("name", ["eufs_rand", "fssim_skidpad"])
def test_round_trip_is_exact(name: str, tmp_path: Path) -> None:
    track = load_track(name)
    back = load_track(save_track(track, tmp_path / f"{name}.csv"))
    assert back.cones == track.cones
    assert back.car_start == track.car_start
    assert back.name == name and back.event == track.event


def test_optional_columns() -> None:
    track = parse_track("tag,x,y\ncar_start,0,0,0\nblue,1,2\nyellow,1.5,-2\n", "t")
    assert [(c.x, c.y, c.colour) for c in track.cones] == [
        (1.0, 2.0, "blue"),
        (1.5, -2.0, "yellow"),
    ]
    assert (track.car_start.x, track.car_start.y, track.car_start.yaw) == (0.0, 0.0, 0.0)


def _without_car_start(track: Track, path: Path) -> Path:
    text = save_track(track, path).read_text()
    path.write_text("".join(line for line in text.splitlines(True) if "car_start" not in line))
    return path


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("tag,x,y\nblue,1,2\nyellow,1.5,-2\n", "no start line of big orange cones"),
        ("tag,x,y\nblue,1,2\nblue,1,6\nbig_orange,0,2\nbig_orange,0,-2\n", "no start line"),
        ("tag,x,y\nyellow,1,-2\nbig_orange,0,2\nbig_orange,0,-2\n", "no start line"),
    ],
)
def test_no_car_start_and_no_start_line_is_an_error_naming_the_file(
    text: str, problem: str, tmp_path: Path
) -> None:
    # before: the car silently started at (0, 0, 0), wherever the cones were
    path = tmp_path / "nostart.csv"
    path.write_text(text)
    with pytest.raises(TrackFormatError) as err:
        load_track(path)
    assert err.value.line is None
    assert str(err.value).startswith(f"{path}: no car_start row, and ")
    assert problem in str(err.value) and "car_start,X,Y,YAW" in str(err.value)


def test_a_skidpad_without_car_start_is_an_error(tmp_path: Path) -> None:
    path = _without_car_start(skidpad_track(0), tmp_path / "skidpad_0.csv")
    with pytest.raises(TrackFormatError, match=r"skidpad_0\.csv: no car_start row, and a skidpad"):
        load_track(path)


@pytest.mark.parametrize(
    "track",
    [acceleration_track(1), random_track(0), random_track(3)],
    ids=lambda t: t.name,
)
def test_no_car_start_stages_the_car_behind_the_start_line_as_the_generators_do(
    track: Track, tmp_path: Path
) -> None:
    back = load_track(_without_car_start(track, tmp_path / f"{track.name}.csv"))
    assert back.cones == track.cones
    s, g = back.car_start, track.car_start
    assert math.hypot(s.x - g.x, s.y - g.y) < 0.05
    assert abs(s.yaw - g.yaw) < 0.02


@pytest.mark.parametrize("name", [n for n in builtin_tracks() if "skidpad" not in n])
def test_builtin_tracks_without_car_start_start_behind_their_first_line(
    name: str, tmp_path: Path
) -> None:
    track = load_track(name)
    back = load_track(_without_car_start(track, tmp_path / f"{name}.csv"), event=track.event)
    line = timing_lines(back)[0]
    s, lat = line.to_line_frame(np.array([back.car_start.x, back.car_start.y]))
    config = TrackIoConfig()
    behind = config.start_behind_line_m
    if track.event == "acceleration":
        behind = config.acceleration_start_behind_line_m
    assert s == pytest.approx(-behind) and lat == pytest.approx(0.0, abs=1e-9)
    assert abs(math.remainder(back.car_start.yaw - track.car_start.yaw, math.tau)) < 0.35
    # the same first line as seen from the file's own start
    assert np.allclose(line.centre, timing_lines(track)[0].centre)


HEAD = "tag,x,y,direction,x_variance,y_variance,xy_covariance\n"


@pytest.mark.parametrize(
    ("text", "line", "problem"),
    [
        ("", 1, "empty file"),
        ("x,y\nblue,1,2\n", 1, "expected the header"),
        (HEAD + "blue,1,2\nblue,abc,2\n", 3, "x is not a number: 'abc'"),
        (HEAD + "blue,1\n", 2, "missing column"),
        (HEAD + "blue,1,2\npurple,1,2\n", 3, "unknown tag 'purple'"),
        (HEAD + "blue,nan,2\n", 2, "x is not finite: 'nan'"),
        (HEAD + "yellow,1,inf\n", 2, "y is not finite: 'inf'"),
        (HEAD + "car_start,0,0,0\ncar_start,1,0,0\nblue,1,2\n", 3, "duplicate car_start"),
        (HEAD + "car_start,0,0\nblue,1,2\n", 2, "car_start needs x, y and yaw"),
        (HEAD + "car_start,0,0,0\n", 2, "no cones"),
        (HEAD + "car_start,0,0,0\nblue," + "1" * 140_000 + ",2\n", 3, "a field longer than"),
        (HEAD + "car_start,0,0,0\nblue,1,2\n\x00\x00\x01\n", 4, "not a text file"),
        (HEAD + "car_start,0,0,0\rblue,1,2\rpurple,1,2\r", 4, "unknown tag 'purple'"),
    ],
)
def test_format_errors_name_file_line_and_problem(
    text: str, line: int, problem: str, tmp_path: Path
) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text, newline="")
    with pytest.raises(TrackFormatError) as err:
        load_track(path)
    assert err.value.line == line
    assert problem in err.value.problem
    assert str(err.value).startswith(f"{path}:{line}: ")
    assert isinstance(err.value, ValueError)
    with pytest.raises(TrackFormatError) as err:  # the text alike, as parse_track takes it
        parse_track(text, "bad", source="bad.csv")
    assert str(err.value).startswith(f"bad.csv:{line}: ") and problem in err.value.problem


@pytest.mark.parametrize(
    "data",
    [
        bytes(range(256)) * 4,
        b"tag,x,y\ncar_start,0,0,0\nblue,1,2\nyellow,\xff\xfe,2\n",
        "tag,x,y\ncar_start,0,0,0\nblue,1,2\n".encode("utf-16"),
    ],
    ids=["bytes", "latin-1 byte", "utf-16"],
)
def test_a_binary_file_is_not_a_text_file(data: bytes, tmp_path: Path) -> None:
    path = tmp_path / "binary.csv"
    path.write_bytes(data)
    with pytest.raises(TrackFormatError, match="not a text file") as err:
        load_track(path)
    assert str(err.value).startswith(f"{path}:")  # before: a UnicodeDecodeError, no file named


@pytest.mark.parametrize(
    "data",
    [
        "\ufefftag,x,y\ncar_start,0,0,0\nblue,1,2\nyellow,1,-2\n".encode(),  # Excel's UTF-8
        b"tag,x,y\rcar_start,0,0,0\rblue,1,2\ryellow,1,-2\r",  # old Mac line ends
        b"tag,x,y\r\ncar_start,0,0,0\r\nblue,1,2\r\nyellow,1,-2\r\n",
        b"tag,x,y\ncar_start,0,0,0\rblue,1,2\r\nyellow,1,-2",  # mixed, no end at the end
    ],
    ids=["bom", "bare cr", "crlf", "mixed"],
)
def test_a_bom_and_any_line_ends_are_read(data: bytes, tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    path.write_bytes(data)
    for track in (load_track(path), parse_track(data.decode("utf-8"), "t")):
        assert [(c.x, c.y, c.colour) for c in track.cones] == [
            (1.0, 2.0, "blue"),
            (1.0, -2.0, "yellow"),
        ]


@pytest.mark.parametrize("name", ["", "  "])
def test_an_empty_name_is_an_error_not_the_default_track(name: str) -> None:
    with pytest.raises(ValueError, match=r"no track given .*fssim_fsg.* or a CSV file's path"):
        load_track(name)


def test_an_overlapping_cone_is_dropped_with_a_warning() -> None:
    # closer than 0.2 m (less than a cone's base) to an earlier cone of any colour: dropped
    text = "tag,x,y\nblue,1.0,2.0\nyellow,1.0,2.0\nblue,1.0,2.15\nblue,1.0,2.3\nblue,5.0,2.0\n"
    text += "car_start,0,0,0\n"
    with pytest.warns(UserWarning) as caught:
        track = parse_track(text, "dup", source="dup.csv")
    messages = [str(w.message) for w in caught]
    assert any(re.search(r"dup\.csv:3: a yellow cone .* overlaps the blue cone of line 2", m)
               for m in messages)  # fmt: skip
    assert any(re.search(r"dup\.csv:4: a blue cone .* overlaps the blue cone of line 2", m)
               for m in messages)  # fmt: skip
    assert [(c.x, c.y, c.colour) for c in track.cones] == [
        (1.0, 2.0, "blue"),
        (1.0, 2.3, "blue"),
        (5.0, 2.0, "blue"),
    ]
