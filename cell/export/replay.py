"""`cell replay EXPORT_DIR`: simulate an exported program on the cell and compare it with the original run.

The replay reads only the export: the program through its post's parser, the cell and the tolerances
from the scenario copy, the laid path from `path.csv`, the original run from `reference.csv` and
`original_summary.json`. It does not plan: the joint targets are the program's, the tool-in-mandrel
targets their forward kinematics. A row outside a joint's limits is refused with its file and line.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from cell.errors import ConfigError
from cell.export import posts
from cell.export.program import GROUPS, Event, Exported, to_program, tow_events
from cell.layup import tows
from cell.layup.paths import ToolPath
from cell.math import se3
from cell.planning.program import JOINTS
from cell.sim import checks
from cell.sim.workcell import Workcell, compile_cell
from cell.study import pipeline, scenario

#: The replay's goals against the original run (issue 16): tool path, and tow events in control periods.
GOAL_POSITION_MM = 0.05
GOAL_ANGLE_DEG = 0.05
GOAL_EVENT_ROWS = 1


@dataclass(frozen=True)
class Comparison:
    """The replay against the original run.

    Attributes:
        post: The post that wrote the export.
        rows: Logged rows compared.
        max_position_mm: Largest distance between the two tool-in-mandrel positions over every row [mm].
        max_angle_deg: Largest angle between the two tool-in-mandrel orientations [deg].
        max_position_layup_mm, max_angle_layup_deg: The same over the layup rows.
        tow_events: Tow adds and cuts of the program.
        max_event_rows: Largest shift of a tow event, in control periods: the program's output against
            where the replayed tool crossed the event on the path.
        unmatched_events: Tow events of the program without a counterpart in the replay, or vice versa.
        cycle_time_s: The replayed program's duration [s] (rows x period).
        original_cycle_time_s: The original run's planned cycle time [s].
        original_valid, valid: The two verdicts (`summary.json` "valid").
        same_checks: Every check has the same verdict in both.
    """

    post: str
    rows: int
    max_position_mm: float
    max_angle_deg: float
    max_position_layup_mm: float
    max_angle_layup_deg: float
    tow_events: int
    max_event_rows: int
    unmatched_events: int
    cycle_time_s: float
    original_cycle_time_s: float | None
    original_valid: bool
    valid: bool
    same_checks: bool

    @property
    def within_goal(self) -> bool:
        """Tool path within 0.05 mm and 0.05 deg, every tow event within one period, the same verdict."""
        return (
            self.max_position_mm <= GOAL_POSITION_MM
            and self.max_angle_deg <= GOAL_ANGLE_DEG
            and self.max_event_rows <= GOAL_EVENT_ROWS
            and self.unmatched_events == 0
            and self.valid == self.original_valid
            and self.same_checks
        )

    def as_dict(self) -> dict[str, object]:
        """The `replay.json` content."""
        out: dict[str, object] = dict(self.__dict__)
        out["goal"] = {
            "position_mm": GOAL_POSITION_MM,
            "angle_deg": GOAL_ANGLE_DEG,
            "event_periods": GOAL_EVENT_ROWS,
            "met": self.within_goal,
        }
        return out


@dataclass(frozen=True)
class Replayed:
    """A replay: the run it produced (`pipeline.Outcome`) and its comparison with the original."""

    outcome: pipeline.Outcome
    comparison: Comparison


def check_limits(exported: Exported, cell: Workcell) -> None:
    """Refuse a row outside a joint's range in the cell model, naming its file and line."""
    model = cell.model
    for group, sl in GROUPS.items():
        src = exported.sources.get(group)
        for c in range(sl.start, sl.stop):
            jid = model.actuator_trnid[cell.actuators[c], 0]
            if not model.jnt_limited[jid]:
                continue
            lo, hi = model.jnt_range[jid]
            bad = np.flatnonzero((exported.q[:, c] < lo - 1e-9) | (exported.q[:, c] > hi + 1e-9))
            if len(bad):
                k = int(bad[0])
                where = f"row {k}" if src is None else f"{src.file[k]} line {src.line[k]}"
                raise ConfigError(
                    where,
                    JOINTS[c],
                    f"{np.rad2deg(exported.q[k, c]):.4f} deg",
                    f"within the joint's limits [{np.rad2deg(lo):.4f}, {np.rad2deg(hi):.4f}] deg",
                )


def replay(folder: Path, progress: Callable[[float], None] | None = None) -> Replayed:
    """Simulate an export and compare it with the run it was exported from.

    Raises:
        ConfigError: The export does not parse, or a move leaves a joint's limits.
        PhysicsError: The simulation faulted.
    """
    folder = Path(folder)
    wall0 = time.perf_counter()
    head, exported = posts.load(folder)
    sc = scenario.load(folder / "scenario.toml")
    cell = compile_cell(pipeline.cell_config(sc))
    check_limits(exported, cell)
    path = ToolPath.load(folder / "path.csv")
    if path.tows != exported.tows:
        raise ConfigError(str(folder / "path.csv"), "tows", path.tows, f"{exported.tows}, as the program's outputs")
    program = to_program(exported, cell, sc.decomposition)
    # The force law presses as in the run: the press levels follow the program's courses and the
    # scenario's force ramp (`program.json` setpoints).
    _, press = pipeline.pressed_program(sc, path, cell.chain)
    log = pipeline.simulate(sc, cell, path, program, press, progress)
    settle = len(log.t) - exported.rows
    log = replace(log, tow_on=np.vstack([exported.tow_io, np.zeros((settle, exported.tows), bool)]))
    segments = None if cell.roller is None else cell.roller.roller
    geo = checks.geometric(sc.mandrel, se3.from_pos_quat(log.rel_pos, log.rel_quat), log.target_rel, segments)
    summary = pipeline.summarize(sc, path, program, log, geo, time.perf_counter() - wall0)
    summary = replace(summary, waypoints=len(path.points), courses=path.n_courses)
    outcome = pipeline.Outcome(sc, path, program, log, geo, summary)
    original = json.loads((folder / "original_summary.json").read_text())
    return Replayed(outcome, compare(str(head["post"]), exported, outcome, posts.reference(folder), original))


def _events_key(events: list[Event]) -> dict[tuple[int, int, str], list[int]]:
    out: dict[tuple[int, int, str], list[int]] = {}
    for e in events:
        if e.kind in ("add", "cut"):
            out.setdefault((e.course, e.tow, e.kind), []).append(e.row)
    return out


def compare(
    post: str, exported: Exported, outcome: pipeline.Outcome, ref: dict[str, np.ndarray], original: dict
) -> Comparison:
    """The replay's run against the original's log and summary."""
    log, summary = outcome.log, outcome.summary
    assert log is not None
    n = min(len(ref["t"]), len(log.t))
    dpos = 1e3 * np.linalg.norm(log.rel_pos[:n] - ref["pos"][:n], axis=1)
    rot = Rotation.from_quat(log.rel_quat[:n], scalar_first=True)
    dang = np.rad2deg((rot.inv() * Rotation.from_quat(ref["quat"][:n], scalar_first=True)).magnitude())
    lay = log.layup[:n]
    # Where the replayed tool crossed each tow event on the path, against where the program switches it.
    course = np.where(log.layup, log.course, -1)
    measured = tows.state_at(outcome.path, course, log.rel_pos)
    arcs = np.zeros(len(course))
    ours = _events_key(tow_events(course, measured, arcs))
    theirs = _events_key([e for e in exported.events if e.kind in ("add", "cut")])
    shift, unmatched = 0, 0
    for key in ours.keys() | theirs.keys():
        a, b = ours.get(key, []), theirs.get(key, [])
        unmatched += abs(len(a) - len(b))
        for ra, rb in zip(a, b, strict=False):
            shift = max(shift, abs(ra - rb))
    checks_same = summary.checks == original.get("checks")
    return Comparison(
        post=post,
        rows=n,
        max_position_mm=float(dpos.max(initial=0.0)),
        max_angle_deg=float(dang.max(initial=0.0)),
        max_position_layup_mm=float(dpos[lay].max(initial=0.0)),
        max_angle_layup_deg=float(dang[lay].max(initial=0.0)),
        tow_events=sum(len(v) for v in theirs.values()),
        max_event_rows=int(shift),
        unmatched_events=int(unmatched),
        cycle_time_s=(exported.rows - 1) * exported.period,
        original_cycle_time_s=original.get("cycle_time_s"),
        original_valid=bool(original.get("valid")),
        valid=summary.valid,
        same_checks=checks_same,
    )


def write(replayed: Replayed, folder: Path) -> None:
    """The replay's results (as `cell run` writes them, `pipeline.write`) and `replay.json`."""
    pipeline.write(replayed.outcome, folder)
    (folder / "replay.json").write_text(json.dumps(replayed.comparison.as_dict(), indent=2, allow_nan=False) + "\n")


def table(replayed: Replayed) -> str:
    """The replay's verdict and its difference to the original, for the terminal."""
    c = replayed.comparison
    rows = [
        ("post", c.post),
        (
            "tool path vs original",
            f"{c.max_position_mm:.4f} mm, {c.max_angle_deg:.4f} deg (laying: "
            f"{c.max_position_layup_mm:.4f} mm, {c.max_angle_layup_deg:.4f} deg)",
        ),
        ("tow events", f"{c.tow_events}, largest shift {c.max_event_rows} periods, {c.unmatched_events} unmatched"),
        ("cycle time", f"{c.cycle_time_s:.3f} s (original planned {c.original_cycle_time_s or float('nan'):.3f} s)"),
        ("verdict", f"valid {c.valid} (original {c.original_valid}), same checks {c.same_checks}"),
        ("goal met", str(c.within_goal)),
    ]
    width = max(len(k) for k, _ in rows)
    return pipeline.table(replayed.outcome.summary) + "\n" + "\n".join(f"{k:<{width}}  {v}" for k, v in rows)
