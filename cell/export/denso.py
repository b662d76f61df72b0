"""The `denso` post: a PacScript program for the VP6242's RC8-class controller, and `platform.pvt` for the
platform's cranks and the stage (the `pvt` post's table, without the head's outputs).

`arm.pcs` moves the arm by joint (PTP) moves: `Move P, @P J(j1, ..., j6)`, one per controller period, pass
through (@P) so the arm does not stop between them; transits and courses alike, since a course is a
synchronised motion of the arm, the platform and the stage whose joint path only the period table holds.
The course blocks and the tows' feed are I/O lines between the moves: `Set IO[IO_LAYUP]` before a course's
first move and `Reset IO[IO_LAYUP]` after its last, `Set IO[IO_TOW + k]` / `Reset IO[IO_TOW + k]` where
tow k is added and cut. docs/program-format.md lists the controller features this assumes.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from cell.errors import ConfigError
from cell.export import pvt, tables
from cell.export.program import (
    ANGLE_DECIMALS,
    GROUPS,
    LENGTH_DECIMALS,
    Event,
    Exported,
    Source,
    course_of_events,
    io_of_events,
)
from cell.planning.program import JOINTS

IO_LAYUP = 23  # the head's "roller down, laying" output (an assumed wiring: docs/program-format.md)
IO_TOW = 24  # tow k's feed output is IO[IO_TOW + k]

_MOVE = re.compile(r"^Move P, @P J\(([^)]*)\)$")
_SET = re.compile(r"^(Set|Reset) IO\[IO_(TOW \+ (\d+)|LAYUP)\]$")
_COMMENT = re.compile(r"^'\s*(approach|lift_off) course (-?\d+)$")
_NUMBER = re.compile(r"^'\s*(PERIOD|TOWS) (\S+)$")


def _event_line(e: Event) -> tuple[list[str], list[str]]:
    arc = tables.fmt(np.array([1e3 * e.arc]), LENGTH_DECIMALS)[0]
    if e.kind == "add":
        return [f"\tSet IO[IO_TOW + {e.tow}]\t' add tow {e.tow} at {arc} mm"], []
    if e.kind == "cut":
        return [f"\tReset IO[IO_TOW + {e.tow}]\t' cut tow {e.tow} at {arc} mm"], []
    if e.kind == "course_start":
        return [f"\tSet IO[IO_LAYUP]\t' course {e.course}"], []
    if e.kind == "course_end":
        return [], [f"\tReset IO[IO_LAYUP]\t' end of course {e.course} at {arc} mm"]
    return [f"\t' {e.kind} course {e.course}"], []


def write(exported: Exported, out: Path) -> dict[str, object]:
    """`arm.pcs` and `platform.pvt`."""
    before: dict[int, list[str]] = {}
    after: dict[int, list[str]] = {}
    for e in exported.events:
        pre, post = _event_line(e)
        before.setdefault(e.row, []).extend(pre)
        after.setdefault(e.row, []).extend(post)
    joints = [tables.fmt(np.rad2deg(exported.q[:, c]), ANGLE_DECIMALS) for c in range(6)]
    lines = [
        '\'!TITLE "cell layup program"',
        "' cell denso post, format 1 (docs/program-format.md): Denso RC8-class controller, VP6242",
        "' One pass-through PTP joint move per controller period; platform and stage: platform.pvt, same rows.",
        f"' PERIOD {exported.period:.6f}",
        f"' TOWS {exported.tows}",
        f"#Define IO_LAYUP {IO_LAYUP}",
        f"#Define IO_TOW {IO_TOW}",
        "Sub Main",
        "\tTakeArm Keep = 0",
        "\tMotor On",
    ]
    for k in range(exported.rows):
        lines.extend(before.get(k, ()))
        lines.append(f"\tMove P, @P J({', '.join(j[k] for j in joints)})")
        lines.extend(after.get(k, ()))
    lines += ["\tGiveArm", "End Sub"]
    (out / "arm.pcs").write_text("\n".join(lines) + "\n")
    pvt.write_file(out / "platform.pvt", exported, pvt.FILES["platform.pvt"], io=False)
    return {"arm": "arm.pcs", "platform": "platform.pvt", "stage": "platform.pvt"}


def read_pcs(path: Path) -> tuple[np.ndarray, np.ndarray, list[Event], float, int]:
    """Parse `arm.pcs`: joint rows (K, 6) [deg], their lines (K,), events, period [s] and tow count."""
    name = path.name
    rows: list[list[float]] = []
    where: list[int] = []
    events: list[Event] = []
    period, tows = float("nan"), -1
    course: int | None = None
    last = -1  # the course a tow output belongs to: the last one begun (a course's end may cut after it)
    for i, raw in enumerate(path.read_text().splitlines(), start=1):
        text = raw.strip()
        stmt, _, note = ("", "", text[1:]) if text.startswith("'") else text.partition("'")
        stmt = stmt.strip()
        k = len(rows)
        if m := _NUMBER.match("'" + note) if not stmt else None:
            value = tables.number(m[2], name, i, m[1])
            period, tows = (value, tows) if m[1] == "PERIOD" else (period, int(value))
        elif m := _COMMENT.match("'" + note) if not stmt else None:
            events.append(Event(m[1], k, int(m[2])))
        elif not stmt or stmt.startswith("#Define") or stmt in _FRAME:
            continue
        elif m := _MOVE.match(stmt):
            fields = m[1].split(",")
            if len(fields) != 6:
                raise ConfigError(name, f"line {i}", stmt, "Move P, @P J(j1, j2, j3, j4, j5, j6) in degrees")
            rows.append([tables.number(f, name, i, f"J{c + 1}") for c, f in enumerate(fields)])
            where.append(i)
        elif m := _SET.match(stmt):
            on = m[1] == "Set"
            arc = _arc(note, name, i)
            if m[3] is None:  # IO_LAYUP: a course starts or ends
                if on:
                    course = last = _course(note, name, i)
                    events.append(Event("course_start", k, course))
                elif course is not None:
                    events.append(Event("course_end", k - 1, course, arc=arc))
                    course = None
            else:
                tow = int(m[3])
                if not 0 <= tow < tows:
                    raise ConfigError(name, f"line {i} IO_TOW + {tow}", tow, f"a tow in [0, {tows - 1}] (TOWS {tows})")
                events.append(Event("add" if on else "cut", k, last, tow, arc))
        else:
            raise ConfigError(
                name, f"line {i}", stmt, "Move P, @P J(...), Set/Reset IO[IO_LAYUP | IO_TOW + k], or a comment"
            )
    if not np.isfinite(period) or period <= 0 or tows < 0:
        raise ConfigError(name, "PERIOD/TOWS", "missing", "the header comments ' PERIOD s and ' TOWS n")
    return np.array(rows, float).reshape(-1, 6), np.array(where, int), events, period, tows


_FRAME = ("Sub Main", "End Sub", "TakeArm Keep = 0", "Motor On", "GiveArm")


def _arc(note: str, name: str, line: int) -> float:
    m = re.search(r"at (\S+) mm", note)
    return 1e-3 * tables.number(m[1], name, line, "arc_mm") if m else 0.0


def _course(note: str, name: str, line: int) -> int:
    m = re.search(r"course (\d+)", note)
    if not m:
        raise ConfigError(name, f"line {line}", note, "a course comment: Set IO[IO_LAYUP]\t' course N")
    return int(m[1])


def read(folder: Path, header: dict) -> Exported:
    """The program of a `denso` export: the arm from `arm.pcs`, platform and stage from `platform.pvt`.

    The PacScript holds no speeds: the arm's speed targets are the central differences of its moves (zero
    at the ends), as a controller that streams the moves would feed them forward.
    """
    arm, lines, events, period, tows = read_pcs(folder / "arm.pcs")
    plat = pvt.read_file(folder / "platform.pvt")
    want = list(pvt.FILES["platform.pvt"])
    axes = [a for g in want for a in _axes(g)]
    if plat.axes != axes:
        raise ConfigError("platform.pvt", "AXES", " ".join(plat.axes), " ".join(axes))
    pts = np.array(plat.points, float).reshape(-1, 1 + 2 * len(axes))
    if len(pts) != len(arm) or plat.period != period:
        raise ConfigError("platform.pvt", "PVT points", len(pts), f"{len(arm)} points at PERIOD {period:g}, as arm.pcs")
    plines = np.array(plat.lines, int)
    tables.check_times(pts[:, 0], plines, period, "platform.pvt")
    q = np.hstack([np.deg2rad(arm), np.deg2rad(pts[:, 1::2])])
    qd = np.zeros_like(q)
    qd[:, 6:] = np.deg2rad(pts[:, 2::2])
    if len(arm) > 2:
        qd[1:-1, :6] = (q[2:, :6] - q[:-2, :6]) / (2.0 * period)
    rows = len(q)
    sources = {
        "arm": Source(("arm.pcs",) * rows, lines),
        "platform": Source(("platform.pvt",) * rows, plines),
        "stage": Source(("platform.pvt",) * rows, plines),
    }
    evs = tuple(events)
    return Exported(period, q, qd, course_of_events(evs, rows), io_of_events(evs, rows, tows), evs, sources)


def _axes(group: str) -> list[str]:
    return list(JOINTS[GROUPS[group]])
