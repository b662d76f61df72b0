"""The `pvt` post: position-velocity-time tables, the generic input of multi-axis motion controllers.

`platform.pvt` drives the six crank axes and the stage, `arm.pvt` the arm's six joints through its
controller's streamed mode; both carry a point per controller period. The head's per-tow feed outputs
(`OUT`) and the course blocks (`BLOCK`/`END`) are lines between the points; docs/program-format.md
describes the lines and what the controller is assumed to do with them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cell.errors import ConfigError
from cell.export import tables
from cell.export.program import (
    ANGLE_DECIMALS,
    GROUPS,
    LENGTH_DECIMALS,
    SPEED_DECIMALS,
    TIME_DECIMALS,
    Event,
    Exported,
    Source,
    course_of_events,
    io_of_events,
)
from cell.planning.program import JOINTS

#: The files of the post and the axis groups each drives.
FILES = {"arm.pvt": ("arm",), "platform.pvt": ("platform", "stage")}


def event_lines(e: Event, comment: str) -> tuple[list[str], list[str]]:
    """The lines an event puts before and after its row's point (`comment` starts a comment)."""
    arc = tables.fmt(np.array([1e3 * e.arc]), LENGTH_DECIMALS)[0]
    if e.kind == "add":
        return [f"OUT {e.tow} 1 {arc}"], []
    if e.kind == "cut":
        return [f"OUT {e.tow} 0 {arc}"], []
    if e.kind == "course_start":
        return [f"BLOCK {e.course}"], []
    if e.kind == "course_end":
        return [], [f"END {e.course} {arc}"]
    return [f"{comment} {e.kind} course {e.course}"], []


def lines_by_row(exported: Exported, comment: str, io: bool) -> tuple[dict[int, list[str]], dict[int, list[str]]]:
    """Event lines before and after each row (tow outputs only when `io`)."""
    before: dict[int, list[str]] = {}
    after: dict[int, list[str]] = {}
    for e in exported.events:
        if not io and e.kind in ("add", "cut"):
            continue
        pre, post = event_lines(e, comment)
        before.setdefault(e.row, []).extend(pre)
        after.setdefault(e.row, []).extend(post)
    return before, after


def write_file(path: Path, exported: Exported, groups: tuple[str, ...], io: bool) -> None:
    """One PVT file for the axis groups `groups`, with the tow outputs when `io`."""
    cols = np.concatenate([np.arange(13)[GROUPS[g]] for g in groups])
    axes = [JOINTS[c] for c in cols]
    pos = [tables.fmt(np.rad2deg(exported.q[:, c]), ANGLE_DECIMALS) for c in cols]
    vel = [tables.fmt(np.rad2deg(exported.qd[:, c]), SPEED_DECIMALS) for c in cols]
    t = tables.fmt(exported.t, TIME_DECIMALS)
    before, after = lines_by_row(exported, ";", io)
    out = [
        "; cell pvt post, format 1 (docs/program-format.md)",
        "; PVT t_s then position [deg] and velocity [deg/s] of each axis: one point per period",
        "; OUT tow 1|0 arc_mm: the head's feed output of a tow, from the next point on",
        "; BLOCK course / END course arc_mm: the roller lays on the points between them",
        f"AXES {' '.join(axes)}",
        f"PERIOD {exported.period:.6f}",
        f"TOWS {exported.tows}",
    ]
    for k in range(exported.rows):
        out.extend(before.get(k, ()))
        pv = " ".join(f"{p[k]} {v[k]}" for p, v in zip(pos, vel, strict=True))
        out.append(f"PVT {t[k]} {pv}")
        out.extend(after.get(k, ()))
    path.write_text("\n".join(out) + "\n")


def write(exported: Exported, out: Path) -> dict[str, object]:
    """`platform.pvt` (cranks, stage, tow outputs) and `arm.pvt` (the arm)."""
    write_file(out / "arm.pvt", exported, FILES["arm.pvt"], io=False)
    write_file(out / "platform.pvt", exported, FILES["platform.pvt"], io=True)
    return {"arm": "arm.pvt", "platform": "platform.pvt", "stage": "platform.pvt"}


class Parsed:
    """What a PVT file holds: axes, period, tows, points (K, 1 + 2 n) with their lines, and events."""

    def __init__(self) -> None:
        self.axes: list[str] = []
        self.period = float("nan")
        self.tows = 0
        self.points: list[list[float]] = []
        self.lines: list[int] = []
        self.events: list[Event] = []


def read_file(path: Path) -> Parsed:
    """Parse a PVT file."""
    name = path.name
    p = Parsed()
    open_course: int | None = None
    last = -1  # the course a tow output belongs to: the last one begun (a course's end may cut after END)
    for i, raw in enumerate(path.read_text().splitlines(), start=1):
        line = raw.split(";", 1)[0].strip()
        if not line:
            if raw.strip().startswith("; approach") or raw.strip().startswith("; lift_off"):
                kind, _, course = raw.strip()[1:].split()
                p.events.append(Event(kind, len(p.points), int(course)))
            continue
        word, *rest = line.split()
        row = len(p.points)
        if word == "AXES":
            p.axes = rest
        elif word == "PERIOD" and len(rest) == 1:
            p.period = tables.number(rest[0], name, i, "PERIOD")
        elif word == "TOWS" and len(rest) == 1:
            p.tows = int(tables.number(rest[0], name, i, "TOWS"))
        elif word == "PVT" and p.axes and len(rest) == 1 + 2 * len(p.axes):
            p.points.append([tables.number(v, name, i, "PVT") for v in rest])
            p.lines.append(i)
        elif word == "OUT" and len(rest) in (2, 3) and rest[1] in ("0", "1"):
            arc = tables.number(rest[2], name, i, "OUT arc_mm") if len(rest) == 3 else 0.0
            tow = int(tables.number(rest[0], name, i, "OUT tow"))
            if not 0 <= tow < max(p.tows, 1):
                raise ConfigError(name, f"line {i} OUT tow", tow, f"a tow in [0, {p.tows - 1}] (TOWS {p.tows})")
            p.events.append(Event("add" if rest[1] == "1" else "cut", row, last, tow, 1e-3 * arc))
        elif word == "BLOCK" and len(rest) == 1:
            open_course = last = int(tables.number(rest[0], name, i, "BLOCK"))
            p.events.append(Event("course_start", row, open_course))
        elif word == "END" and len(rest) in (1, 2) and open_course is not None:
            arc = tables.number(rest[1], name, i, "END arc_mm") if len(rest) == 2 else 0.0
            p.events.append(Event("course_end", row - 1, open_course, arc=1e-3 * arc))
            open_course = None
        else:
            raise ConfigError(
                name, f"line {i}", raw.strip(), "AXES, PERIOD, TOWS, PVT t p v ... (after AXES), OUT, BLOCK or END"
            )
    if not p.axes or not np.isfinite(p.period) or p.period <= 0:
        raise ConfigError(name, "AXES/PERIOD", "missing", "an AXES line and a positive PERIOD before the points")
    return p


def read(folder: Path, header: dict) -> Exported:
    """The program of a `pvt` export: the points of both files, the events of `platform.pvt`."""
    q = qd = np.zeros((0, 13))
    events: tuple[Event, ...] = ()
    sources: dict[str, Source] = {}
    period = float("nan")
    for name, groups in FILES.items():
        p = read_file(folder / name)
        want = [JOINTS[c] for g in groups for c in np.arange(13)[GROUPS[g]]]
        if p.axes != want:
            raise ConfigError(name, "AXES", " ".join(p.axes), " ".join(want))
        pts = np.array(p.points, float).reshape(-1, 1 + 2 * len(want))
        if not len(q):
            q, qd, period = np.zeros((len(pts), 13)), np.zeros((len(pts), 13)), p.period
        if len(pts) != len(q) or p.period != period:
            raise ConfigError(name, "PVT points", len(pts), f"{len(q)} points at PERIOD {period:g}, as arm.pvt")
        lines = np.array(p.lines, int)
        tables.check_times(pts[:, 0], lines, period, name)
        cols = [JOINTS.index(a) for a in want]
        q[:, cols] = np.deg2rad(pts[:, 1::2])
        qd[:, cols] = np.deg2rad(pts[:, 2::2])
        for g in groups:
            sources[g] = Source((name,) * len(pts), lines)
        if name == "platform.pvt":
            events = tuple(p.events)
    rows, tows = len(q), int(header["tows"]["count"])
    return Exported(period, q, qd, course_of_events(events, rows), io_of_events(events, rows, tows), events, sources)
