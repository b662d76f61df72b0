"""The neutral program: what every post-processor writes and every parser reads back (docs/program-format.md).

`from_results` turns a `cell run` results folder into an `Exported` program: the run's decomposed, timed
joint targets (one row per control period, as the runner streams them), the head's per-tow feed states
that the run logged, and its events. `to_program` turns an `Exported` program back into the runner's
`Program`, with the tool-in-mandrel targets from the program's own joints (forward kinematics), never from
re-planning.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from importlib import metadata
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from cell.errors import ConfigError
from cell.layup.paths import ToolPath
from cell.planning.decompose import Settings
from cell.planning.program import JOINTS, Program, planned_rel
from cell.sim.workcell import Workcell, compile_cell
from cell.study import pipeline, scenario
from cell.study.scenario import Scenario

#: Axis groups, their joints (columns of `Exported.q`) and their controllers.
GROUPS: dict[str, slice] = {"arm": slice(0, 6), "platform": slice(6, 12), "stage": slice(12, 13)}

#: Written resolutions: joint positions [deg], joint speeds [deg/s], lengths [mm], times [s].
ANGLE_DECIMALS = 4  # 0.0001 deg
SPEED_DECIMALS = 3  # 0.001 deg/s
LENGTH_DECIMALS = 3  # 0.001 mm
TIME_DECIMALS = 6  # 1 µs

#: Event kinds, in the order they happen in a course.
EVENT_KINDS = ("approach", "course_start", "add", "cut", "course_end", "lift_off")

#: Files of a results folder the export needs.
RESULT_FILES = ("scenario.toml", "path.npz", "log.npz", "summary.json")

FORMAT = "cell-program"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class Event:
    """One program event.

    Attributes:
        kind: One of `EVENT_KINDS`.
        row: Program row at which it happens (its time is row x period).
        course: Course id.
        tow: Tow index for "add" and "cut", -1 otherwise.
        arc: Arc length along the course [m] (0 for approach and course start).
    """

    kind: str
    row: int
    course: int
    tow: int = -1
    arc: float = 0.0


@dataclass(frozen=True)
class Source:
    """Where each row of one axis group was read from, for error messages: file name and line, (K,) each."""

    file: tuple[str, ...]
    line: np.ndarray


@dataclass(frozen=True)
class Exported:
    """A program as the export writes it and the parsers read it back.

    Attributes:
        period: Controller period [s]; row k is commanded at t = k period.
        q: Joint targets (K, 13) [rad] in `JOINTS` order (arm J1..J6, cranks 1..6, stage).
        qd: Joint speed targets (K, 13) [rad/s].
        course: (K,) course id on layup rows, -1 elsewhere.
        tow_io: (K, T) bool, the head's feed output of each tow at each row.
        events: Every event, in row order.
        sources: Per axis group, where its rows were read (empty for a program not read from files).
    """

    period: float
    q: np.ndarray
    qd: np.ndarray
    course: np.ndarray
    tow_io: np.ndarray
    events: tuple[Event, ...]
    sources: dict[str, Source] = field(default_factory=dict)

    @property
    def rows(self) -> int:
        return len(self.q)

    @property
    def layup(self) -> np.ndarray:
        """(K,) bool: the roller is laying."""
        return self.course >= 0

    @property
    def tows(self) -> int:
        return int(self.tow_io.shape[1])

    @property
    def t(self) -> np.ndarray:
        """(K,) row times [s]."""
        return np.arange(self.rows) * self.period

    def rounded(self) -> Exported:
        """The same program at the written resolutions (what a parser reads back)."""
        a = np.deg2rad(np.round(np.rad2deg(self.q), ANGLE_DECIMALS))
        v = np.deg2rad(np.round(np.rad2deg(self.qd), SPEED_DECIMALS))
        events = tuple(
            Event(e.kind, e.row, e.course, e.tow, 1e-3 * round(1e3 * e.arc, LENGTH_DECIMALS)) for e in self.events
        )
        return Exported(self.period, a, v, self.course, self.tow_io, events, self.sources)


@dataclass(frozen=True)
class Context:
    """What the export reads besides the program, written beside it for the replay.

    Attributes:
        folder: The results folder.
        scenario: The run's scenario (its copy in the results folder).
        path: The laid tool path.
        cell: The compiled cell the program was planned for.
        planned_cycle_time: The planner's cycle time [s].
        summary: The run's `summary.json`.
        log: The run's logged tool-in-mandrel pose: t (N,) [s], pos (N, 3) [m], quat (N, 4) scalar first.
    """

    folder: Path
    scenario: Scenario
    path: ToolPath
    cell: Workcell
    planned_cycle_time: float
    summary: dict
    log: dict[str, np.ndarray]


def version() -> str:
    """The installed software's version."""
    try:
        return metadata.version("afp-cell")
    except metadata.PackageNotFoundError:
        return "unknown"


def digest(text: str) -> str:
    """SHA-256 of a scenario's text, as hex."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def from_results(folder: Path) -> tuple[Exported, Context]:
    """The program of a `cell run` results folder.

    The joint targets are rebuilt from the run's laid path (`path.npz`) by the same decomposition and
    timing the run used, and checked against the targets it logged (`log.npz`), which do not hold the
    speeds.

    Raises:
        ConfigError: The folder lacks a file, or its log does not match its path (another version wrote it).
    """
    folder = Path(folder)
    for name in RESULT_FILES:
        if not (folder / name).is_file():
            raise ConfigError(str(folder), name, "missing", "a results folder written by `cell run` (with a log)")
    sc = scenario.load(folder / "scenario.toml")
    path = ToolPath.load(folder / "path.npz")
    cell = compile_cell(pipeline.cell_config(sc))
    # The run's program holds still at each course's ends while the force ramps (`cell.sim.compaction`).
    program, _ = pipeline.pressed_program(sc, path, cell.chain)
    with np.load(folder / "log.npz") as z:
        log = {k: z[k] for k in ("t", "q_target", "rel_pos", "rel_quat", "tow_on", "course", "layup")}
    k = len(program.q)
    if len(log["q_target"]) < k or not np.allclose(log["q_target"][:k], program.q, rtol=0.0, atol=1e-9):
        raise ConfigError(
            str(folder / "log.npz"),
            "q_target",
            "differs from the program rebuilt from path.npz",
            "a results folder written by this version of cell (run `cell run` again)",
        )
    course = np.where(program.layup, program.course, -1)
    tow_io = np.asarray(log["tow_on"][:k], bool) & (course >= 0)[:, None]
    period = float(program.t[1] - program.t[0]) if k > 1 else sc.program.control_dt
    events = program_events(program, course, tow_io, path, sc.program.retract)
    exported = Exported(period, program.q, program.qd, course, tow_io, events)
    summary = json.loads((folder / "summary.json").read_text())
    ctx = Context(folder, sc, path, cell, program.cycle_time, summary, log)
    return exported, ctx


def row_arcs(path: ToolPath, course: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Arc length along its course of each row's tool position, (K,) [m] (NaN off the courses).

    Each position is projected onto the nearest segment of its course's polyline (`cell.layup.tows.state_at`
    picks the tow state of the same segment).
    """
    out = np.full(len(course), np.nan)
    for sel in path.courses():
        rows = np.flatnonzero(course == int(path.course[sel[0]]))
        if len(rows) == 0:
            continue
        p, s = path.points[sel], path.arc_length[sel]
        if len(p) == 1:
            out[rows] = s[0]
            continue
        a, d = p[:-1], p[1:] - p[:-1]
        t = np.clip(np.einsum("kij,ij->ki", position[rows, None] - a[None], d) / np.einsum("ij,ij->i", d, d), 0, 1)
        dist = np.linalg.norm(position[rows, None] - (a[None] + t[..., None] * d[None]), axis=2)
        j = np.argmin(dist, axis=1)
        out[rows] = s[j] + t[np.arange(len(rows)), j] * (s[j + 1] - s[j])
    return out


def tow_events(course: np.ndarray, tow_io: np.ndarray, arcs: np.ndarray) -> list[Event]:
    """Add and cut events of per-row tow states: an add at the first row a tow is fed, a cut at the first
    row it is not (the course's end cuts every tow still fed)."""
    on = np.vstack([np.zeros((1, tow_io.shape[1]), bool), tow_io, np.zeros((1, tow_io.shape[1]), bool)])
    change = np.diff(on.astype(np.int8), axis=0)
    out = []
    for row, tow in zip(*np.nonzero(change), strict=True):
        kind = "add" if change[row, tow] > 0 else "cut"
        at = row if kind == "add" else row - 1  # a cut is logged on the last fed row's course
        out.append(Event(kind, int(row), int(course[at]), int(tow), float(arcs[at])))
    return out


def path_tow_arcs(path: ToolPath) -> dict[tuple[int, int, str], list[float]]:
    """The arc lengths of every add and cut in a tool path, by (course, tow, kind), in order along the
    course: an add where a tow's segment state turns on, a cut where it turns off or the course ends."""
    out: dict[tuple[int, int, str], list[float]] = {}
    assert path.tow_on is not None  # `ToolPath.__post_init__` sets it
    for sel in path.courses():
        cid, arc = int(path.course[sel[0]]), path.arc_length[sel]
        on = path.tow_on[sel[:-1]] if len(sel) > 1 else path.tow_on[sel]
        padded = np.vstack([np.zeros((1, path.tows), bool), on, np.zeros((1, path.tows), bool)]).astype(np.int8)
        for i, tow in zip(*np.nonzero(np.diff(padded, axis=0)), strict=True):
            kind = "add" if padded[i + 1, tow] else "cut"
            out.setdefault((cid, int(tow), kind), []).append(float(arc[min(i, len(arc) - 1)]))
    return out


def program_events(
    program: Program, course: np.ndarray, tow_io: np.ndarray, path: ToolPath, retract: float
) -> tuple[Event, ...]:
    """Every event of a program: per course its approach, start, tow adds and cuts, end and lift-off.

    The approach starts at the last row before the course whose tool is still the retract distance off the
    course's first point; the lift-off ends at the first row after it that is the retract distance off
    its last point (both within 1 µm).
    """
    pos = program.rel[:, :3, 3]
    exact = path_tow_arcs(path)
    seen: dict[tuple[int, int, str], int] = {}
    events = []
    for e in tow_events(course, tow_io, row_arcs(path, course, pos)):
        # The row's arc is where the tool is at the period the output switches; the path holds the exact
        # place of the add or cut (the planner inserts a point there), which the event carries.
        key = (e.course, e.tow, e.kind)
        i = seen[key] = seen.get(key, -1) + 1
        arcs = exact.get(key, [])
        events.append(replace(e, arc=arcs[i]) if i < len(arcs) else e)
    starts = np.flatnonzero((course >= 0) & (np.r_[-1, course[:-1]] != course))
    ends = np.flatnonzero((course >= 0) & (np.r_[course[1:], -1] != course))
    for a, b in zip(starts, ends, strict=True):
        cid = int(course[a])
        arc_end = float(row_arcs(path, course[b : b + 1], pos[b : b + 1])[0])
        before = np.flatnonzero(np.linalg.norm(pos[:a] - pos[a], axis=1) >= retract - 1e-6)
        after = np.flatnonzero(np.linalg.norm(pos[b + 1 :] - pos[b], axis=1) >= retract - 1e-6)
        events.append(Event("approach", int(before[-1]) if len(before) else 0, cid))
        events.append(Event("course_start", int(a), cid))
        events.append(Event("course_end", int(b), cid, arc=arc_end))
        events.append(Event("lift_off", int(b + 1 + after[0]) if len(after) else int(b), cid, arc=arc_end))
    order = {k: i for i, k in enumerate(EVENT_KINDS)}
    return tuple(sorted(events, key=lambda e: (e.row, order[e.kind], e.tow)))


def course_of_events(events: tuple[Event, ...], rows: int) -> np.ndarray:
    """(K,) course id per row from the course start and end events, -1 elsewhere."""
    course = np.full(rows, -1)
    starts = {e.course: e.row for e in events if e.kind == "course_start"}
    for e in events:
        if e.kind == "course_end" and e.course in starts:
            course[starts[e.course] : e.row + 1] = e.course
    return course


def io_of_events(events: tuple[Event, ...], rows: int, tows: int) -> np.ndarray:
    """(K, T) tow feed states from the add and cut events: fed from an add's row up to its cut's row."""
    io = np.zeros((rows, tows), bool)
    start: dict[int, int] = {}
    for e in events:
        if e.kind == "add":
            start[e.tow] = e.row
        elif e.kind == "cut" and e.tow in start:
            io[start.pop(e.tow) : e.row, e.tow] = True
    return io


def to_program(exported: Exported, cell: Workcell, settings: Settings) -> Program:
    """The runner's `Program` of an exported program: its joint targets, with the tool-in-mandrel targets
    and platform poses from forward kinematics of those joints (`cell.planning.program.planned_rel`)."""
    rel, top = planned_rel(exported.q, cell.chain, settings)
    return Program(
        t=exported.t,
        q=exported.q,
        qd=exported.qd,
        rel=rel,
        top=top,
        layup=exported.layup,
        course=exported.course,
        motions=(),
        failures=(),
        timing_ok=True,
    )


def header(exported: Exported, ctx: Context, post: str, files: dict[str, object]) -> dict[str, object]:
    """The `program.json` of an export: frames, units, controllers, setpoints, digest and the files."""

    def pose(a_T_b: np.ndarray) -> dict[str, list[float]]:
        quat = Rotation.from_matrix(a_T_b[:3, :3]).as_quat(scalar_first=True)
        return {"xyz_mm": [round(1e3 * v, 6) for v in a_T_b[:3, 3]], "quat_wxyz": [round(v, 12) for v in quat]}

    chain, sc = ctx.cell.chain, ctx.scenario
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "post": post,
        "software": {"name": "afp-cell", "version": version()},
        "scenario": {"name": sc.name, "file": "scenario.toml", "sha256": digest(sc.text)},
        "units": {"length": "mm", "angle": "deg", "time": "s", "speed": "deg/s"},
        "resolution": {
            "angle_deg": 10.0**-ANGLE_DECIMALS,
            "speed_deg_s": 10.0**-SPEED_DECIMALS,
            "length_mm": 10.0**-LENGTH_DECIMALS,
            "time_s": 10.0**-TIME_DECIMALS,
        },
        "frames": {
            "world": "the cell floor: z up, origin on the platform axis",
            "world_T_arm_base": pose(chain.world_T_arm),
            "world_T_platform_base": pose(chain.world_T_platform),
            "top_T_mandrel_at_stage_zero": pose(chain.top_T_stage @ chain.stage_T_mandrel),
            "flange_T_tool": pose(chain.flange_T_tool),
        },
        "controllers": {name: {"axes": list(JOINTS[sl]), "period_s": exported.period} for name, sl in GROUPS.items()},
        "rows": exported.rows,
        "duration_s": round((exported.rows - 1) * exported.period, TIME_DECIMALS),
        "planned_cycle_time_s": ctx.planned_cycle_time,
        "tows": {"count": exported.tows, "width_mm": 1e3 * ctx.path.tow_width},
        "setpoints": {
            "layup_speed_mm_s": 1e3 * sc.program.speed,
            "compaction_force_n": sc.process.force,
            "compaction_force_ramp_s": sc.process.ramp,
            "tow_tension_n": None,
            "note": "compaction force: the whole roller's set force while every tow is laid (each laid tow's "
            "segment carries force / tows; cell.sim.compaction); tow tension is not modelled",
        },
        "events": {k: sum(e.kind == k for e in exported.events) for k in EVENT_KINDS},
        "files": files,
    }
