"""Track files: read and write the CSV cone format, and find the built-in tracks.

The format (that of eufs_sim and of fssim's converted tracks)::

    tag,x,y,direction,x_variance,y_variance,xy_covariance
    car_start,X,Y,YAW,0,0,0      # once: start pose of base_link, yaw in radians
    blue,10.07,1.47,0,0.01,0.01,0.0

Only ``tag,x,y`` are required on a cone row; further columns are read past. The file is UTF-8
text (a byte order mark before the header is read past) with any line ends (LF, CR LF or a
bare CR). A bad file raises :class:`TrackFormatError` naming the file, the 1-based line
(where the problem has one) and the problem: a binary or non-UTF-8 file is "not a text file".

The start pose: a file without a ``car_start`` row gets one from its first timing line, placed
as the built-in tracks and the generators stage the car: base_link on the line's normal through
its centre, facing across it, :attr:`TrackIoConfig.start_behind_line_m` behind it (5 m, as
:func:`fsai.track.generators.random_track`; an acceleration track
:attr:`TrackIoConfig.acceleration_start_behind_line_m`, the front wing 0.3 m behind the line, as
:func:`fsai.track.generators.acceleration_track`). The timing line is a pair of big orange
groups, and the driving direction is the one with the blue cones on the left and the yellow on
the right (:func:`fsai.track.layout.start_behind_first_line`). Without such a line (no big
orange cones, or no blue and yellow ones to tell the direction), and for any skidpad (its two
loops put each colour on both sides of the crossing, and the sources colour them differently),
a missing ``car_start`` is a :class:`TrackFormatError`: the car would otherwise start at the
origin, away from the cones, and wait out the run.

The built-in tracks (``python/fsai/track/tracks/``, MIT licence in ``LICENSE-MIT.txt`` there) are
the fssim and eufs_sim layouts. fssim's start pose is the front wing's position; loading a
built-in ``fssim_*`` track moves it back to base_link (the rear-axle centre) by
:attr:`TrackIoConfig.front_wing_to_base_link_m`.
"""

from __future__ import annotations

import csv
import io
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

from fsai.cones import COLOUR_WORDS
from fsai.track.layout import EVENTS, Pose, Track, TrackCone, start_behind_first_line

# A cone whose centre is this close to an earlier one's (of any colour) overlaps it: less than a
# small cone's 228 mm base apart, two real cones cannot stand there, and in the simulator the two
# bodies would burst apart and count as hit. The later one is dropped with a warning.
DUPLICATE_CONE_M = 0.2

TRACKS_DIR = Path(__file__).with_name("tracks")
HEADER = ("tag", "x", "y", "direction", "x_variance", "y_variance", "xy_covariance")
# What save_track writes into the columns the data model does not keep (as the source files do).
_CONE_TAIL = "0,0.01,0.01,0.0"


class TrackFormatError(ValueError):
    """A track file that cannot be read: the message names the file, the line (None where the
    problem is with the whole file) and the problem."""

    def __init__(self, source: str, line: int | None, problem: str) -> None:
        super().__init__(f"{source}: {problem}" if line is None else f"{source}:{line}: {problem}")
        self.source = source
        self.line = line
        self.problem = problem


@dataclass(frozen=True)
class TrackIoConfig:
    """Settings of track loading."""

    # ADS-DV: wheelbase 1.530 m, length 2.815 m; the overhangs taken as equal, (2.815-1.530)/2,
    # so rear axle to front wing = 1.530 + 0.6425 m.
    front_wing_to_base_link_m: float = 2.1725
    # A file without car_start: base_link this far behind the first timing line (m), as the
    # generators stage it (random_track's staging_m; acceleration_track's 0.3 m of the front
    # wing behind the line plus front_wing_to_base_link_m).
    start_behind_line_m: float = 5.0
    acceleration_start_behind_line_m: float = 2.4725


def event_for_name(name: str) -> str:
    """The event a track file is laid out for, from its name (trackdrive unless it says)."""
    lowered = name.lower()
    for event in ("acceleration", "skidpad", "autocross"):
        if event in lowered:
            return event
    return "trackdrive"


def _number(text: str, what: str, source: str, line: int) -> float:
    try:
        value = float(text)
    except ValueError:
        raise TrackFormatError(source, line, f"{what} is not a number: {text!r}") from None
    if not math.isfinite(value):
        raise TrackFormatError(source, line, f"{what} is not finite: {text!r}")
    return value


def parse_track(
    text: str,
    name: str,
    source: str = "<string>",
    event: str | None = None,
    config: TrackIoConfig | None = None,
) -> Track:
    """Parse the CSV text of a track file.

    Parameters
    ----------
    text
        The file's contents.
    name
        The track's name.
    source
        What error messages call the file (its path).
    event
        The event; by default from the name (:func:`event_for_name`).
    config
        Where a start pose missing from the file is put (see the module's text).

    Raises
    ------
    TrackFormatError
        On an empty file, text that is not CSV (a NUL byte, a field over the CSV reader's limit),
        a missing header, a short row, a non-numeric or non-finite number, an unknown tag, a
        second ``car_start`` row, a file without cones, or a missing ``car_start`` where no
        start line stands in for it.
    """
    return _parse(text, name, source, event, config or TrackIoConfig())[0]


def _csv_rows(text: str, source: str) -> list[tuple[int, list[str]]]:
    """The CSV rows of ``text``, each with its first 1-based line; a TrackFormatError for text
    the CSV reader cannot take."""
    if text.startswith("\ufeff"):  # a byte order mark (Excel writes one)
        text = text[1:]
    nul = text.find("\x00")
    if nul >= 0:
        line = text.count("\n", 0, nul) + text.count("\r", 0, nul) - text.count("\r\n", 0, nul)
        raise TrackFormatError(source, line + 1, "not a text file: it holds NUL bytes")
    reader = csv.reader(io.StringIO(text, newline=None))  # \r\n and a bare \r end a line too
    rows: list[tuple[int, list[str]]] = []
    first = 1
    try:
        for row in reader:
            rows.append((first, row))
            first = reader.line_num + 1
    except csv.Error as e:
        limit = csv.field_size_limit()
        why = f"a field longer than {limit} characters" if "field limit" in str(e) else str(e)
        raise TrackFormatError(source, reader.line_num, f"not CSV text: {why}") from None
    return rows


def _parse(
    text: str, name: str, source: str, event: str | None, config: TrackIoConfig
) -> tuple[Track, bool]:
    """The track of a file's text, and whether its start pose came from a car_start row."""
    if event is not None and event not in EVENTS:
        raise ValueError(f"unknown event {event!r}; expected one of {', '.join(EVENTS)}")
    rows = _csv_rows(text, source)
    rows = [(n, [f.strip() for f in row]) for n, row in rows if any(f.strip() for f in row)]
    if not rows:
        raise TrackFormatError(source, 1, "empty file")
    first_line, header = rows[0]
    if [h.lower() for h in header[:3]] != ["tag", "x", "y"]:
        raise TrackFormatError(
            source, first_line, f"expected the header 'tag,x,y,...', got {','.join(header)!r}"
        )
    cones: list[TrackCone] = []
    cone_lines: list[int] = []
    start: Pose | None = None
    start_line = 0
    for line, row in rows[1:]:
        tag = row[0].lower()
        if tag == "car_start":
            if start is not None:
                raise TrackFormatError(
                    source, line, f"duplicate car_start (the first is on line {start_line})"
                )
            if len(row) < 4:
                raise TrackFormatError(
                    source, line, f"missing column: car_start needs x, y and yaw, got {row!r}"
                )
            x, y, yaw = (_number(row[k], HEADER[k], source, line) for k in (1, 2, 3))
            start, start_line = Pose(x, y, yaw), line
            continue
        if tag not in COLOUR_WORDS:
            raise TrackFormatError(
                source,
                line,
                f"unknown tag {row[0]!r} (expected car_start, {', '.join(COLOUR_WORDS)})",
            )
        if len(row) < 3:
            raise TrackFormatError(
                source, line, f"missing column: a cone needs tag,x,y, got {row!r}"
            )
        x, y = (_number(row[k], HEADER[k], source, line) for k in (1, 2))
        twin = next((k for k, c in enumerate(cones)
                     if math.hypot(c.x - x, c.y - y) < DUPLICATE_CONE_M), None)  # fmt: skip
        if twin is not None:
            # Two bodies in one place would burst apart in the simulator and count as hit.
            warnings.warn(
                f"{source}:{line}: a {tag} cone at ({x}, {y}) overlaps the "
                f"{cones[twin].colour} cone of line {cone_lines[twin]}: dropped",
                stacklevel=2,
            )
            continue
        cones.append(TrackCone(x, y, tag))
        cone_lines.append(line)
    if not cones:
        raise TrackFormatError(source, rows[-1][0], "no cones")
    track = Track(name, cones, event=event if event is not None else event_for_name(name))
    if start is not None:
        track.car_start = start
        return track, True
    track.car_start = _start_from_lines(track, source, config)
    return track, False


def _start_from_lines(track: Track, source: str, config: TrackIoConfig) -> Pose:
    """The start pose of a file without car_start (see the module's text)."""
    add = "add a row 'car_start,X,Y,YAW' (base_link's start, yaw in radians)"
    if track.event == "skidpad":
        problem = f"no car_start row, and a skidpad's start does not follow from its cones: {add}"
        raise TrackFormatError(source, None, problem)
    behind = (
        config.acceleration_start_behind_line_m
        if track.event == "acceleration"
        else config.start_behind_line_m
    )
    pose = start_behind_first_line(track, behind)
    if pose is None:
        problem = (
            "no car_start row, and no start line of big orange cones between blue and yellow "
            f"ones to stage the car behind: {add}"
        )
        raise TrackFormatError(source, None, problem)
    return pose


def builtin_tracks() -> list[str]:
    """Names of the built-in tracks (file stems), sorted."""
    return sorted(p.stem for p in TRACKS_DIR.glob("*.csv"))


def load_track(
    name_or_path: str | Path,
    event: str | None = None,
    config: TrackIoConfig | None = None,
) -> Track:
    """Load a built-in track by name (e.g. ``"fssim_fsg"``) or a track file by path.

    A built-in ``fssim_*`` track's start pose is moved from the front wing to base_link.

    Raises
    ------
    ValueError
        For an empty name.
    FileNotFoundError
        For a name that is neither a built-in track nor an existing file (the message lists the
        built-in names).
    TrackFormatError
        For a malformed file, or one that is not UTF-8 text.
    """
    config = config or TrackIoConfig()
    text_name = str(name_or_path)
    if not text_name.strip():
        raise ValueError(
            f"no track given (the name is {text_name!r}): expected a built-in track "
            f"({', '.join(builtin_tracks())}) or a CSV file's path"
        )
    builtin = TRACKS_DIR / f"{text_name}.csv"
    if text_name in builtin_tracks():
        path = builtin
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise FileNotFoundError(
                f"no track {text_name!r}: not a file, nor a built-in track "
                f"({', '.join(builtin_tracks())})"
            )
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        problem = f"not a text file: byte 0x{data[e.start]:02x} at offset {e.start} is not UTF-8"
        raise TrackFormatError(str(path), line, problem) from None
    track, start_given = _parse(text, path.stem, str(path), event, config)
    if start_given and path == builtin and path.stem.startswith("fssim_"):
        s = track.car_start
        back = config.front_wing_to_base_link_m
        track.car_start = Pose(s.x - back * math.cos(s.yaw), s.y - back * math.sin(s.yaw), s.yaw)
    return track


def format_track(track: Track) -> str:
    """The CSV text of a track (floats written exactly, by ``repr``)."""
    s = track.car_start
    lines = [",".join(HEADER), f"car_start,{s.x!r},{s.y!r},{s.yaw!r},0,0,0"]
    lines += [f"{c.colour},{float(c.x)!r},{float(c.y)!r},{_CONE_TAIL}" for c in track.cones]
    return "\n".join(lines) + "\n"


def save_track(track: Track, path: str | Path) -> Path:
    """Write a track to a CSV file that :func:`load_track` reads back unchanged."""
    path = Path(path)
    path.write_text(format_track(track), encoding="utf-8")
    return path
