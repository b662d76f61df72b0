"""The `json` post: the neutral format itself (docs/program-format.md).

`program.json` holds the frames, units, controllers and setpoints; beside it one PVT table per axis group
(`arm.csv`, `platform.csv`, `stage.csv`: time, positions, speeds at the controller's period) and
`events.csv` (approach, course start and end, tow adds and cuts, lift-off, with row, time and arc length).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cell.errors import ConfigError
from cell.export import tables
from cell.export.program import (
    ANGLE_DECIMALS,
    EVENT_KINDS,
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

#: Column names of each group's axes.
AXES = {"arm": [f"j{i}" for i in range(1, 7)], "platform": [f"crank{i}" for i in range(1, 7)], "stage": ["stage"]}
EVENT_COLUMNS = ["t_s", "row", "event", "course", "tow", "arc_mm"]


def columns(group: str) -> list[str]:
    """The header of a group's PVT table."""
    return ["t_s", *(f"{a}_deg" for a in AXES[group]), *(f"{a}_deg_s" for a in AXES[group])]


def write(exported: Exported, out: Path) -> dict[str, object]:
    """Write the PVT tables and `events.csv` into `out`; returns the files by role."""
    files: dict[str, object] = {}
    t = exported.t[:, None]
    for group, sl in GROUPS.items():
        n = sl.stop - sl.start
        data = np.hstack([t, np.rad2deg(exported.q[:, sl]), np.rad2deg(exported.qd[:, sl])])
        name = f"{group}.csv"
        tables.write_csv(
            out / name, columns(group), data, [TIME_DECIMALS] + [ANGLE_DECIMALS] * n + [SPEED_DECIMALS] * n
        )
        files[group] = name
    write_events(out / "events.csv", exported)
    files["events"] = "events.csv"
    return files


def write_events(path: Path, exported: Exported) -> None:
    """`events.csv`: one event a line, in row order."""
    lines = [",".join(EVENT_COLUMNS)]
    for e in exported.events:
        t = tables.fmt(np.array([e.row * exported.period]), TIME_DECIMALS)[0]
        arc = tables.fmt(np.array([1e3 * e.arc]), LENGTH_DECIMALS)[0]
        lines.append(f"{t},{e.row},{e.kind},{e.course},{e.tow},{arc}")
    path.write_text("\n".join(lines) + "\n")


def read_events(path: Path) -> tuple[Event, ...]:
    """The events of `events.csv`."""
    name = path.name
    lines = path.read_text().splitlines()
    if not lines or lines[0].strip().split(",") != EVENT_COLUMNS:
        raise ConfigError(name, "line 1 header", lines[0] if lines else "", ",".join(EVENT_COLUMNS))
    out = []
    for i, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        f = line.split(",")
        if len(f) != len(EVENT_COLUMNS) or f[2] not in EVENT_KINDS:
            raise ConfigError(
                name, f"line {i}", line, "t_s,row,event,course,tow,arc_mm with event one of " + ", ".join(EVENT_KINDS)
            )
        row, course, tow = (
            int(tables.number(v, name, i, c)) for v, c in ((f[1], "row"), (f[3], "course"), (f[4], "tow"))
        )
        out.append(Event(f[2], row, course, tow, 1e-3 * tables.number(f[5], name, i, "arc_mm")))
    return tuple(out)


def read(folder: Path, header: dict) -> Exported:
    """The program of a `json` export."""
    period = _period(header)
    q, qd, sources = [], [], {}
    rows = None
    for group in GROUPS:
        name = str(header["files"][group])
        data, lines = tables.read_csv(folder / name, columns(group))
        n = len(AXES[group])
        tables.check_times(data[:, 0], lines, period, name)
        if rows is not None and len(data) != rows:
            raise ConfigError(name, "rows", len(data), f"{rows} rows, as many as arm.csv (one per period)")
        rows = len(data)
        q.append(np.deg2rad(data[:, 1 : 1 + n]))
        qd.append(np.deg2rad(data[:, 1 + n :]))
        sources[group] = Source((name,) * len(data), lines)
    assert rows is not None
    events = read_events(folder / str(header["files"]["events"]))
    tows = int(header["tows"]["count"])
    return Exported(
        period,
        np.hstack(q),
        np.hstack(qd),
        course_of_events(events, rows),
        io_of_events(events, rows, tows),
        events,
        sources,
    )


def _period(header: dict) -> float:
    periods = {float(c["period_s"]) for c in header["controllers"].values()}
    if len(periods) != 1:
        raise ConfigError("program.json", "controllers.period_s", sorted(periods), "one period for every controller")
    return periods.pop()


__all__ = ["AXES", "columns", "read", "read_events", "write", "write_events"]
