"""`cell run`: scenario -> mandrel -> path -> decomposition -> program -> simulation -> checks -> results.

The answer comes from the simulated mechanism: the roller's normal, contact and tracking errors are read
from MuJoCo's sensors, not from the plan.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from cell.errors import ConfigError
from cell.layup import choose, leads, paths, tows
from cell.layup.quality import TowQuality, tow_quality
from cell.layup.quality import process_checks as quality_checks
from cell.math import se3
from cell.planning.decompose import Chain, Course, Mode, WaypointFailure, tool_in_mandrel
from cell.planning.program import JOINTS, Program, build
from cell.sim import checks, clearance, compaction, roller, runner
from cell.sim.workcell import CellConfig, Workcell, compile_cell
from cell.study.scenario import Scenario, Tolerances


@dataclass(frozen=True)
class Collision:
    """A geom pair that touched during a run.

    Attributes:
        geom1, geom2: Geom names.
        first_time_s: When they first touched [s].
        min_distance_mm: Deepest contact distance, negative in penetration [mm].
    """

    geom1: str
    geom2: str
    first_time_s: float
    min_distance_mm: float

    def as_dict(self) -> dict[str, str | float]:
        """The `summary.json` record."""
        return {
            "geom1": self.geom1,
            "geom2": self.geom2,
            "first_time_s": self.first_time_s,
            "min_distance_mm": self.min_distance_mm,
        }


@dataclass(frozen=True)
class Simulated:
    """The figures of a simulated run, read from the mechanism (sensors, contacts, the closed chains).

    Attributes:
        max_normal_error_deg: Largest roller normal error while laying [deg], at the roller's centre and
            under every segment that lays a tow (against the normal the plan puts there,
            `cell.sim.checks.across_width`); None when nothing was laid.
        max_axis_error_deg: Largest roller axis error while laying [deg]; None likewise.
        max_contact_error_mm: Largest |contact error| while laying [mm], at the centre and under every
            laying segment; None likewise.
        max_tracking_error_mm: Largest tracking error while laying [mm]; None likewise.
        max_chain_residual_mm: Largest closed-chain residual of the platform [mm].
        sim_time_s: Simulated time [s].
        sim_wall_time_s: Wall time of the simulation loop [s].
        realtime_factor: sim_time_s / sim_wall_time_s; None when the loop took no measurable time.
        checks: Each check's verdict by name (normal_error, tracking_error, contact_error, collisions,
            chain_residual, warnings).
    """

    max_normal_error_deg: float | None
    max_axis_error_deg: float | None
    max_contact_error_mm: float | None
    max_tracking_error_mm: float | None
    max_chain_residual_mm: float
    sim_time_s: float
    sim_wall_time_s: float
    realtime_factor: float | None
    checks: dict[str, bool]


@dataclass(frozen=True)
class Summary:
    """The verdict of a run, as `summary.json` holds it (`as_dict`).

    Attributes:
        scenario: Scenario name.
        file: Scenario file.
        mode: Decomposition mode.
        waypoints: Waypoints of the program.
        courses: Courses of the program.
        reachable: The program is executable (no failure, every segment timed).
        unreachable: The places that cannot be executed.
        cycle_time_s: Program duration [s]; None when it is not executable.
        collisions: Geom pairs that touched (empty when nothing was simulated).
        warnings: Non-zero MuJoCo warning counters by name (empty when nothing was simulated).
        wall_time_s: Wall time of planning and simulation [s].
        checks: Every check's verdict by name: the machine's (when simulated) and the process's.
        failed_checks: Each failed process check with its value, limit and worst place.
        mechanical_valid: Reachable, simulated and every machine check passed (the paper's definition).
        valid: `mechanical_valid` and every process check passed: what an AFP engineer signs.
        quality: The path's course-level AFP quality measures.
        tow_quality: The per-tow quality the process checks judge.
        simulated: The simulated figures; None when the program was not executable.
        surface_normal: Which surface normal the planning and the roller normal check use
            (`Mandrel.normal_model`).
        strategy: Under ``strategy = "auto"`` with several candidates, the choice and every candidate's
            score (`cell.layup.choose`); empty otherwise.
        compaction: The roller's force and segment figures while laying; None when not simulated.
        force_capacity: The arm's force capacity at the roller, checked before simulating; None without
            force control.
        near_misses: Arm-side / platform-side geom pairs closer than `tolerances.min_clearance_mm` without
            touching (`min_distance_mm` is their closest approach).
    """

    scenario: str
    file: str
    mode: str
    waypoints: int
    courses: int
    reachable: bool
    unreachable: tuple[WaypointFailure, ...]
    cycle_time_s: float | None
    collisions: tuple[Collision, ...]
    warnings: dict[str, int]
    wall_time_s: float
    checks: dict[str, bool]
    failed_checks: tuple[dict[str, object], ...]
    mechanical_valid: bool
    valid: bool
    quality: paths.Quality
    tow_quality: TowQuality
    simulated: Simulated | None
    surface_normal: str = ""
    strategy: dict = field(default_factory=dict)
    compaction: Compaction | None = None
    force_capacity: ForceCapacity | None = None
    near_misses: tuple[Collision, ...] = ()

    def as_dict(self) -> dict[str, object]:
        """The `summary.json` content (simulated figures only for a simulated run), JSON-ready."""
        out: dict[str, object] = {
            "scenario": self.scenario,
            "file": self.file,
            "mode": self.mode,
            "waypoints": self.waypoints,
            "courses": self.courses,
            "reachable": self.reachable,
            "unreachable": [f.as_dict() for f in self.unreachable],
            "cycle_time_s": self.cycle_time_s,
        }
        collisions = [c.as_dict() for c in self.collisions]
        sim = self.simulated
        if sim is None:
            out.update(
                {
                    "collisions": collisions,
                    "warnings": self.warnings,
                    "wall_time_s": self.wall_time_s,
                }
            )
        else:
            out.update(
                {
                    "max_normal_error_deg": sim.max_normal_error_deg,
                    "max_axis_error_deg": sim.max_axis_error_deg,
                    "max_contact_error_mm": sim.max_contact_error_mm,
                    "max_tracking_error_mm": sim.max_tracking_error_mm,
                    "collisions": collisions,
                    "max_chain_residual_mm": sim.max_chain_residual_mm,
                    "warnings": self.warnings,
                    "sim_time_s": sim.sim_time_s,
                    "wall_time_s": self.wall_time_s,
                    "sim_wall_time_s": sim.sim_wall_time_s,
                    "realtime_factor": sim.realtime_factor,
                    "near_misses": [c.as_dict() for c in self.near_misses],
                    "min_clearance_mm": min((c.min_distance_mm for c in self.near_misses), default=None),
                }
            )
        if self.compaction is not None:
            out["compaction"] = self.compaction.as_dict()
        if self.force_capacity is not None:
            out["force_capacity"] = self.force_capacity.as_dict()
        if self.strategy:
            out["strategy"] = self.strategy
        out.update(
            {
                "checks": self.checks,
                "failed_checks": list(self.failed_checks),
                "mechanical_valid": self.mechanical_valid,
                "valid": self.valid,
                "quality": self.quality.as_dict(),
                "tow_quality": self.tow_quality.as_dict(),
                "surface_normal": self.surface_normal,
            }
        )
        return out


#: What `plan` returns: the tool path, the timed program and the compiled cell it was planned for.
Planned = tuple[paths.ToolPath, Program, Workcell]


@dataclass(frozen=True)
class Outcome:
    """Everything a run produced.

    Attributes:
        scenario: The parsed scenario.
        path: The planned tool path.
        program: The decomposed, timed program as simulated: with the still holds at each course's ends in
            which the force ramps (`compaction.with_presses`) when it is executable.
        log: The simulation log (None when the program is not executable and nothing was simulated).
        geometric: Roller checks on every logged step.
        summary: The verdict (`summary.json` is its `as_dict`).
        planned: The program as planned, before those holds: what `execute(planned=...)` takes to run it
            again (`cell.study.robust`); None for a program read back from an export.
    """

    scenario: Scenario
    path: paths.ToolPath
    program: Program
    log: runner.RunLog | None
    geometric: checks.GeometricChecks | None
    summary: Summary
    planned: Program | None = None


def courses_of(path: paths.ToolPath) -> list[Course]:
    """Split a `ToolPath` into its courses, in layup order."""
    if len(path.points) == 0:
        return []  # nothing laid (every course dropped): no course, not one empty course
    rel = tool_in_mandrel(path.points, path.frames)
    out = []
    ids = path.course
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    ends = np.r_[starts[1:], len(ids)]
    for a, b in zip(starts, ends, strict=True):
        arc = path.arc_length[a:b] - path.arc_length[a]
        out.append(Course(rel=rel[a:b], stage=path.stage_angle[a:b], arc=arc, course_id=int(ids[a])))
    return out


def cell_config(scenario: Scenario) -> CellConfig:
    """The model configuration a scenario asks for."""
    return CellConfig(
        layout=scenario.layout,
        mandrel=scenario.mandrel,
        course_width=scenario.layup.course_width,
        roller_segments=scenario.layup.tows,
        compaction_force=scenario.process.force,
        lock_platform=scenario.decomposition.mode is Mode.STILL,
        timestep=scenario.timestep,
        geometry=scenario.decomposition.geometry,
    )


def plan(scenario: Scenario, cell: Workcell | None = None) -> Planned:
    """Path, decomposition and timing of a scenario (no simulation)."""
    cell = cell or compile_cell(cell_config(scenario))
    path = plan_path(scenario)
    program = program_of(scenario, path, cell.chain)
    return path, program, cell


def program_of(scenario: Scenario, path: paths.ToolPath, chain: Chain) -> Program:
    """The timed program of a scenario's path (its own or its external one, which may give the layup
    speed per point: `[path] file`'s `speed_mm_s`)."""
    speed = scenario.external_speed if scenario.external is not None else None
    return build(courses_of(path), chain, scenario.decomposition, scenario.program, speed)


def pressed_program(scenario: Scenario, path: paths.ToolPath, chain: Chain) -> tuple[Program, np.ndarray]:
    """The program `cell run` simulates for a path, from its results (`cell export`, `cell replay`):
    `program_of` with the still holds at each course's ends in which the force ramps
    (`compaction.with_presses`), and its press levels."""
    return compaction.with_presses(program_of(scenario, path, chain), scenario.process.ramp)


def plan_path(scenario: Scenario) -> paths.ToolPath:
    """The tow-level program of a scenario (`cell run` and `cell plan`).

    An external path (`[path] file`) replaces the planner; everything after it is the same.

    Raises:
        ConfigError: The tow planner dropped every tow (exit 2: a refusal of the scenario).
    """
    if scenario.external is not None:
        path = scenario.external
    else:
        tol = scenario.tolerances
        limits = choose.Limits(tol.min_coverage, tol.max_gap, tol.max_overlap)
        path = choose.plan(scenario.mandrel, scenario.layup, limits)  # the strategy: `layup.strategy`, or "auto"
        # The roller lands just before a course's first add and lifts just after its last cut.
        path = leads.trim(path)
    if len(path.points) == 0:
        # The tow planner dropped every tow of every course (steering or roller conformity): there is no
        # program to run. A refusal of the scenario (exit 2), not an internal error.
        raise ConfigError(
            str(scenario.file),
            "layup",
            f"{path.notes.get('dropped_courses', 0)} courses, every tow dropped",
            "a layup that lays at least one tow (a larger mandrel radius, a smaller min_steering_radius_mm, "
            "or drop_tows = false to lay and report the violations)",
        )
    return path


def tow_quality_of(scenario: Scenario, path: paths.ToolPath) -> TowQuality:
    """The per-tow quality the process checks judge (`summary.json` and `cell plan`'s `quality.json`)."""
    return tow_quality(scenario.mandrel, path, roller_compliance=scenario.layup.roller_compliance)


def execute(
    scenario: Scenario,
    progress: Callable[[float], None] | None = None,
    planned: Planned | None = None,
    plant: mujoco.MjModel | None = None,
) -> Outcome:
    """Plan (unless `planned`, the result of `plan(scenario)`, is given) and, when the program is
    executable, simulate a scenario; on `plant` instead of the planned cell's model when given (the
    controller still knows only the planned cell: `cell.study.robust`)."""
    wall0 = time.perf_counter()
    path, program, cell = planned if planned is not None else plan(scenario)
    as_planned = program
    log = geo = None
    near: list[tuple[str, str, float, float]] = []
    # --- compaction: force ramps at each course's ends, and the arm's force capacity before simulating ---
    force = scenario.process
    press = None
    cap = None
    if program.valid:
        program, press = compaction.with_presses(program, force.ramp)
        # Over every pose: the arm holds itself in the air and pushes the set force while pressing.
        cap = force_capacity(cell, program.q[:, :6], force.force * (press > 0.0))
    if program.valid and press is not None and (cap is None or cap.ok):
        log = simulate(scenario, cell, path, program, press, progress, plant)
        log = replace(log, tow_on=tows.state_at(path, np.where(log.layup, log.course, -1), log.target_rel[:, :3, 3]))
        tool_rel = se3.from_pos_quat(log.rel_pos, log.rel_quat)
        segments = None if cell.roller is None else cell.roller.roller
        geo = checks.geometric(scenario.mandrel, tool_rel, log.target_rel, segments)
        if log.segment_laid is not None and log.segment_gap is not None and log.segment_contact is not None:
            # ... and under every segment that lays a tow, at its own contact (in the mandrel frame)
            world_T_mandrel = se3.from_pos_quat(log.mandrel_pos, log.mandrel_quat)
            contact = np.einsum(
                "kji,knj->kni", world_T_mandrel[:, :3, :3], log.segment_contact - log.mandrel_pos[:, None, :]
            )
            normal, width = checks.across_width(
                scenario.mandrel,
                tool_rel,
                log.target_rel,
                log.segment_gap,
                contact,
                log.segment_laid & log.layup[:, None],
            )
            geo = replace(geo, segment_normal_error_deg=normal, segment_contact_error_mm=width)
        simulated = cell.model if plant is None else plant
        near = clearance.near_misses(
            simulated,
            log.qpos,
            log.t,
            scenario.tolerances.min_clearance,
            roller.compaction_pairs(simulated),
            substeps=max(1, log.steps // max(1, len(log.t) - 1)),  # at every physics step
        )
    summary = summarize(scenario, path, program, log, geo, time.perf_counter() - wall0, near, cap)
    return Outcome(scenario, path, program, log, geo, summary, as_planned)


def simulate(
    scenario: Scenario,
    cell: Workcell,
    path: paths.ToolPath,
    program: Program,
    press: np.ndarray,
    progress: Callable[[float], None] | None = None,
    plant: mujoco.MjModel | None = None,
) -> runner.RunLog:
    """Simulate a pressed program (`compaction.with_presses`) with the scenario's compaction force, on `plant`
    when given (a perturbed cell the controller does not know: `runner.run`).

    The force law counts the segments whose tows the plan lays (`ToolPath.tow_on`): in the holds at a
    course's ends, the tows' state at its first or last point.
    """
    force = scenario.process
    expected = None
    if force.force > 0.0 and cell.roller is not None:
        course = np.where(press > 0.0, program.course, -1)
        tow_on = tows.state_at(path, course, program.rel[:, :3, 3])
        laid = compaction.segment_laid(tow_on, cell.roller.roller) & (course >= 0)[:, None]
        expected = compaction.expected_contact(scenario.mandrel, program.rel, cell.roller.roller, force.force, laid)
    return runner.run(
        cell, program, scenario.simulation, progress, plant=plant, force=force, press=press, expected=expected
    )


@dataclass(frozen=True)
class ForceCapacity:
    """The arm's compaction force capacity over the program's poses (J^T F <= tau_max).

    Attributes:
        set_force_n: The set compaction force [N].
        min_capacity_n: The largest force the arm can push at the roller in the pose with the least spare
            force [N] (negative: the arm cannot hold itself there); None without poses.
        margin_n: The least spare force over the poses, capacity − asked force [N].
        limiting_joint: The joint that limits it (`JOINTS` name); None without pressing poses.
        ok: The margin is positive.
        reason: Why the run was refused, "" when ok.
    """

    set_force_n: float
    min_capacity_n: float | None
    margin_n: float
    limiting_joint: str | None
    ok: bool
    reason: str = ""

    def as_dict(self) -> dict[str, object]:
        """The `summary.json` record."""
        out: dict[str, object] = {
            "set_force_n": self.set_force_n,
            "min_capacity_n": self.min_capacity_n,
            "margin_n": self.margin_n if np.isfinite(self.margin_n) else None,
            "limiting_joint": self.limiting_joint,
            "ok": self.ok,
        }
        if self.reason:
            out["reason"] = self.reason
        return out


def force_capacity(cell: Workcell, q_arm: np.ndarray, force: float | np.ndarray) -> ForceCapacity:
    """The arm's compaction force capacity over poses (M, 6) [rad], asked `force` [N] (scalar or (M,))."""
    model = cell.model
    jid = model.actuator_trnid[cell.actuators[:6], 0]
    tau = np.where(model.jnt_actfrclimited[jid], model.jnt_actfrcrange[jid, 1], np.inf)
    load = compaction.arm_load(cell, q_arm)
    cap = compaction.capacity(load, tau, force)
    set_force = float(np.max(force, initial=0.0))
    if not len(cap.force_max):
        return ForceCapacity(set_force, None, float("inf"), None, True)
    joint = JOINTS[int(cap.joint[cap.worst])]
    least = float(cap.force_max[cap.worst])
    ok = bool(cap.margin > 0.0)
    reason = ""
    if not ok and least < 0.0:
        g = float(load.gravity[cap.worst, int(cap.joint[cap.worst])])
        reason = (
            f"the arm cannot hold itself at {joint}: its gravity torque {abs(g):.4g} N m exceeds its force range "
            f"{tau[int(cap.joint[cap.worst])]:.4g} N m (pressing pose {cap.worst}); not simulated"
        )
    elif not ok:
        reason = (
            f"{set_force:.4g} N is beyond the arm's capacity at {joint}: {least:.4g} N "
            f"(margin {cap.margin:.4g} N); not simulated"
        )
    return ForceCapacity(set_force, least, cap.margin, joint, ok, reason)


@dataclass(frozen=True)
class Compaction:
    """The roller's compaction while laying (steps with the head feeding a tow), from the segments' sensors.

    Attributes:
        set_force_n: The set compaction force [N] (on the whole roller; asked of the laid tows' segments
            in proportion to their number).
        min_force_n, max_force_n: Range of the sensed force on the laid tows' segments [N].
        worst_force_error_pct: Largest |sensed − asked| over asked [%].
        band_pct: The band allowed (`tolerances.compaction_force_pct`) [%].
        min_segment_force_n: Smallest force of a laid tow's segment [N].
        min_segment_force_ratio: Smallest min/max force over the laid tows' segments.
        segments: Segments of the roller.
        segments_never_laid: Segments whose tow is never laid in the run.
        diagnosis: Where the force left its band first, "" when it did not.
    """

    set_force_n: float
    min_force_n: float | None
    max_force_n: float | None
    worst_force_error_pct: float | None
    band_pct: float
    min_segment_force_n: float | None
    min_segment_force_ratio: float | None
    segments: int
    segments_never_laid: int
    diagnosis: str = ""

    def as_dict(self) -> dict[str, object]:
        """The `summary.json` record."""
        out: dict[str, object] = dict(self.__dict__)
        if not self.diagnosis:
            del out["diagnosis"]
        return out


def compaction_checks(log: runner.RunLog, tol: Tolerances, force: float) -> tuple[Compaction, dict[str, bool]]:
    """The compaction figures and checks of a run: `compaction_force` (the sensed force on the laid tows'
    segments within the band of the asked force), `segment_contact` (every laid tow's segment touching)
    and `segment_force_ratio` (min/max over them at or above `tolerances.segment_force_ratio`).

    Steps count where the head feeds at least one tow (`RunLog.tow_on`); a segment whose tow is cut lays
    nothing and is not judged. With no force control (force 0) only the contact is judged.
    """
    n = log.segment_force.shape[1] if log.segment_force is not None else 0
    seg_all = log.segment_force if log.segment_force is not None else np.zeros((len(log.t), 0))
    if log.segment_laid is not None:
        laid_all = log.segment_laid
    elif log.tow_on is not None and n:
        laid_all = np.asarray(log.tow_on, bool)[:, ::-1] if log.tow_on.shape[1] == n else np.ones_like(seg_all, bool)
    else:
        laid_all = np.ones_like(seg_all, bool)
    feeding = log.layup & laid_all.any(axis=1) if n else np.zeros(len(log.t), bool)
    if log.tow_on is not None:
        feeding &= np.asarray(log.tow_on, bool).any(axis=1)
    seg, laid = seg_all[feeding], laid_all[feeding]
    total = np.where(laid, seg, 0.0).sum(axis=1)
    asked = log.force_set[feeding] if log.force_set is not None else np.zeros(len(total))
    seg_min = np.where(laid, seg, np.inf).min(axis=1) if n else np.zeros(0)
    seg_max = np.where(laid, seg, 0.0).max(axis=1) if n else np.zeros(0)
    ratio = np.where(np.isfinite(seg_min), seg_min, 0.0) / np.maximum(seg_max, 1e-9)
    band = 1e-2 * tol.compaction_force_pct * asked
    out_of_band = np.abs(total - asked) > band
    err = 100.0 * np.abs(total - asked) / np.maximum(asked, 1e-9)
    diagnosis = ""
    if force > 0.0 and out_of_band.any():
        i = int(np.flatnonzero(out_of_band)[0])
        diagnosis = (
            f"compaction force {total[i]:.3g} N at t = {float(log.t[feeding][i]):.3f} s is outside "
            f"{asked[i]:.3g} N ± {tol.compaction_force_pct:.3g} %"
            + (": the roller lost contact" if total[i] <= 0.0 else "")
        )
    figures = Compaction(
        set_force_n=force,
        min_force_n=_min(total),
        max_force_n=_max(total),
        worst_force_error_pct=_max(err) if force > 0.0 else None,
        band_pct=tol.compaction_force_pct,
        min_segment_force_n=_min(np.where(np.isfinite(seg_min), seg_min, 0.0)),
        min_segment_force_ratio=_min(ratio),
        segments=n,
        segments_never_laid=int((~laid_all[log.layup].any(axis=0)).sum()) if n else 0,
        diagnosis=diagnosis,
    )
    ok = {"segment_contact": bool(total.size) and bool(np.all(np.where(laid, seg, 1.0) > 0.0))}
    if force > 0.0:
        ok["compaction_force"] = bool(total.size) and not bool(out_of_band.any())
        ok["segment_force_ratio"] = bool(ratio.size) and bool(ratio.min() >= tol.segment_force_ratio)
    return figures, ok


def _max(x: np.ndarray) -> float | None:
    return float(np.max(x)) if x.size else None


def _min(x: np.ndarray) -> float | None:
    return float(np.min(x)) if x.size else None


def _worst(centre: np.ndarray, segments: np.ndarray | None) -> float | None:
    """The larger of a check's worst value at the roller's centre and under its laying segments (NaN
    where a segment lays nothing); None when there is neither."""
    known = [_max(centre)]
    if segments is not None:
        known.append(_max(segments[np.isfinite(segments)]))
    values = [v for v in known if v is not None]
    return max(values) if values else None


def summarize(
    scenario: Scenario,
    path: paths.ToolPath,
    program: Program,
    log: runner.RunLog | None,
    geo: checks.GeometricChecks | None,
    wall: float,
    near: list[tuple[str, str, float, float]] | None = None,
    capacity: ForceCapacity | None = None,
) -> Summary:
    """The verdict of a run; `reachable`, `mechanical_valid` and `valid` are the verdicts.

    Args:
        near: The run's near misses (`cell.sim.clearance.near_misses`).
        capacity: The arm's force capacity, checked before simulating (`force_capacity`).
    """
    tol = scenario.tolerances
    sim = None
    collisions: tuple[Collision, ...] = ()
    near_misses: tuple[Collision, ...] = ()
    compact: Compaction | None = None
    warnings: dict[str, int] = {}
    if log is not None and geo is not None:
        lay = log.layup
        collisions = tuple(Collision(a, b, t, 1e3 * d) for a, b, t, d in log.collisions)
        warnings = log.warnings
        seg_n, seg_c = geo.segment_normal_error_deg, geo.segment_contact_error_mm
        normal = _worst(geo.normal_error_deg[lay], None if seg_n is None else seg_n[lay])
        tracking = _max(geo.tracking_error_mm[lay])
        contact = _worst(np.abs(geo.contact_error_mm[lay]), None if seg_c is None else np.abs(seg_c[lay]))
        residual = 1e3 * float(log.chain_residual.max())
        checks_ok = {
            "normal_error": normal is not None and normal < tol.normal_error_deg,
            "tracking_error": tracking is not None and tracking < 1e3 * tol.tracking_error,
            "contact_error": contact is not None and contact < 1e3 * tol.contact_error,
            "collisions": not log.collisions,
            "chain_residual": residual < 1e3 * tol.chain_residual,
            "warnings": not log.warnings,
        }
        # --- near-miss clearance (cell.sim.clearance) and compaction (cell.sim.compaction) ---
        near_misses = tuple(Collision(a, b, t, 1e3 * d) for a, b, t, d in (near or []))
        checks_ok["clearance"] = not near_misses
        if log.segment_force is not None:
            compact, compact_ok = compaction_checks(log, tol, scenario.process.force)
            checks_ok.update(compact_ok)
        sim = Simulated(
            max_normal_error_deg=normal,
            max_axis_error_deg=_max(geo.axis_error_deg[lay]),
            max_contact_error_mm=contact,
            max_tracking_error_mm=tracking,
            max_chain_residual_mm=residual,
            sim_time_s=log.sim_time,
            sim_wall_time_s=log.wall_time,
            realtime_factor=log.sim_time / log.wall_time if log.wall_time > 0 else None,
            checks=checks_ok,
        )
    else:
        checks_ok = {}
        if capacity is not None and not capacity.ok:
            checks_ok["force_capacity"] = False
    tq = tow_quality_of(scenario, path)
    process, failed = process_checks(scenario, path, tq)
    # The paper's verdict (reach, roller normality and tracking, collisions, the machine's health) and the
    # full one, which adds the process: what an AFP engineer signs.
    mechanical = bool(program.valid and sim is not None and all(checks_ok.values()))
    return Summary(
        scenario=scenario.name,
        file=str(scenario.file),
        mode=scenario.decomposition.mode.value,
        waypoints=program.waypoints,
        courses=len(program.motions),
        reachable=program.valid,
        unreachable=program.failures,
        cycle_time_s=program.cycle_time if program.valid else None,
        collisions=collisions,
        warnings=warnings,
        wall_time_s=wall,
        checks={**checks_ok, **process},
        failed_checks=tuple(failed),
        mechanical_valid=mechanical,
        valid=mechanical and all(process.values()),
        quality=paths.quality(path, scenario.mandrel),
        tow_quality=tq,
        simulated=sim,
        surface_normal=scenario.mandrel.normal_model,
        strategy=path.notes.get("strategy", {}),
        compaction=compact,
        force_capacity=capacity,
        near_misses=near_misses,
    )


def process_checks(
    scenario: Scenario, path: paths.ToolPath, tq: TowQuality
) -> tuple[dict[str, bool], list[dict[str, object]]]:
    """The process checks of a layup (issue 13, item 6) and, for each that fails, its worst place.

    coverage >= ``min_coverage_pct``, widest gap <= ``max_gap_mm``, widest overlap <= ``max_overlap_mm``
    (all `[tolerances]`), no laid tow past the steering limit (``min_steering_radius_mm``) or the roller's
    compliance (``roller_compliance_mm``), no laid tow piece shorter than ``min_cut_length_mm``; a layup
    with no tow laid fails coverage.

    Returns:
        The check results by name, and one dict per failed check: check, value, limit, at (course, tow,
        arc length in mm; None where the figure has no single place).
    """
    tol = scenario.tolerances
    rows = quality_checks(tq, path.rules or scenario.layup.rules, tol.min_coverage, tol.max_gap, tol.max_overlap)
    checks = {r.name: bool(r.ok) for r in rows}
    failed: list[dict[str, object]] = [
        {
            "check": r.name,
            "value": r.value if np.isfinite(r.value) else None,
            "limit": f"{r.op} {r.limit:.4g} {r.unit}",
            "at": None if r.at is None else r.at.as_dict(),
        }
        for r in rows
        if not r.ok
    ]
    return checks, failed


def failures_line(summary: dict) -> str:
    """One line naming each failed check, its value, its limit and its worst place (course, tow, arc)."""
    parts = []
    for name, ok in summary.get("checks", {}).items():
        if ok:
            continue
        f = next((x for x in summary.get("failed_checks", []) if x["check"] == name), None)
        if f is None:
            parts.append(name)
            continue
        value = "-" if f["value"] is None else f"{f['value']:.4g}"
        at = f["at"]
        where = "" if at is None else f" at course {at['course']} tow {at['tow']} s = {at['arc_mm']:.1f} mm"
        parts.append(f"{name} {value} (limit {f['limit']}){where}")
    return "failed: " + "; ".join(parts) if parts else "every check passed"


def write(outcome: Outcome, folder: Path) -> None:
    """Write `log.npz`, `summary.json`, the path and the scenario copy into `folder` (already created)."""
    log, geo = outcome.log, outcome.geometric
    if log is not None and geo is not None:
        np.savez_compressed(
            folder / "log.npz",
            t=log.t,
            q_target=log.q_target,
            q_actual=log.q_actual,
            qpos=log.qpos,
            joints=np.array(JOINTS),
            tool_pos=log.tool_pos,
            tool_quat=log.tool_quat,
            mandrel_pos=log.mandrel_pos,
            mandrel_quat=log.mandrel_quat,
            rel_pos=log.rel_pos,
            rel_quat=log.rel_quat,
            target_rel=log.target_rel,
            layup=log.layup,
            course=log.course,
            tow_on=log.tow_on if log.tow_on is not None else np.ones((len(log.t), outcome.path.tows), bool),
            chain_residual=log.chain_residual,
            normal_error_deg=geo.normal_error_deg,
            axis_error_deg=geo.axis_error_deg,
            contact_error_mm=geo.contact_error_mm,
            tracking_error_mm=geo.tracking_error_mm,
            **_compaction_arrays(log),
            **_width_arrays(geo),
        )
    outcome.path.save(folder / "path.npz")
    outcome.path.save(folder / "path.csv")
    (folder / "summary.json").write_text(json.dumps(outcome.summary.as_dict(), indent=2, allow_nan=False) + "\n")
    (folder / "scenario.toml").write_text(outcome.scenario.text)
    _copy_mesh(outcome.scenario, folder)


def _compaction_arrays(log: runner.RunLog) -> dict[str, Any]:
    """The roller's per-step arrays for `log.npz`: segment forces [N], the force asked of the laid tows'
    segments [N], press level, the arm's press offsets [rad], and which segments press a laid tow."""
    out = {
        "segment_force_n": log.segment_force,
        "force_set_n": log.force_set,
        "press": log.press,
        "q_press": log.q_press,
        "segment_laid": log.segment_laid,
    }
    return {k: v for k, v in out.items() if v is not None}


def _width_arrays(geo: checks.GeometricChecks) -> dict[str, Any]:
    """The roller checks under each segment for `log.npz` (`cell.sim.checks.across_width`), NaN where a
    segment lays no tow."""
    out = {
        "segment_normal_error_deg": geo.segment_normal_error_deg,
        "segment_contact_error_mm": geo.segment_contact_error_mm,
    }
    return {k: v for k, v in out.items() if v is not None}


def _copy_mesh(sc: Scenario, folder: Path) -> None:
    """A mesh mandrel's file and an external path's file go next to the scenario copy at their relative
    paths, so the results folder is self-contained (`cell render DIR` rebuilds the model from it)."""
    for source in (getattr(sc.mandrel, "path", None), sc.path_file):
        if source is not None:
            _copy_beside(sc, Path(source), folder)


def _copy_beside(sc: Scenario, source: Path, folder: Path) -> None:
    try:
        rel = source.resolve().relative_to(sc.file.parent.resolve())
    except ValueError:
        return  # a mesh outside the scenario's folder: the copy would not resolve it the same way
    target = folder / rel
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, target)


def _force_line(summary: Summary) -> str:
    """The compaction figures on one line: sensed range, set force, the arm's margin."""
    c, cap = summary.compaction, summary.force_capacity
    parts = []
    if c is not None and c.min_force_n is not None and c.max_force_n is not None:
        parts.append(f"{c.min_force_n:.4g}…{c.max_force_n:.4g} N while laying (set {c.set_force_n:.4g} N)")
        if c.min_segment_force_ratio is not None:
            parts.append(f"segment ratio ≥ {c.min_segment_force_ratio:.2f}")
    if cap is not None and cap.min_capacity_n is not None:
        parts.append(f"arm capacity {cap.min_capacity_n:.4g} N at {cap.limiting_joint}")
    return ", ".join(parts) or "-"


def table(summary: Summary) -> str:
    """A short human-readable table of a summary."""

    def fmt(v: object, unit: str = "") -> str:
        return "-" if v is None else (f"{v:.4g} {unit}".strip() if isinstance(v, float) else f"{v} {unit}".strip())

    sim = summary.simulated
    rows = [
        ("scenario", summary.scenario),
        ("mode", summary.mode),
        ("waypoints", summary.waypoints),
        ("reachable", summary.reachable),
        ("unreachable waypoints", len(summary.unreachable)),
        ("max normal error", fmt(None if sim is None else sim.max_normal_error_deg, "deg")),
        ("max tracking error", fmt(None if sim is None else sim.max_tracking_error_mm, "mm")),
        ("max contact error", fmt(None if sim is None else sim.max_contact_error_mm, "mm")),
        ("max chain residual", fmt(None if sim is None else sim.max_chain_residual_mm, "mm")),
        ("collisions", len(summary.collisions)),
        ("cycle time", fmt(summary.cycle_time_s, "s")),
        ("realtime factor", fmt(None if sim is None else sim.realtime_factor, "x")),
        ("coverage (tows)", fmt(100 * summary.tow_quality.coverage, "%")),
        ("compaction force", _force_line(summary)),
        ("near misses", len(summary.near_misses)),
        ("machine checks pass", summary.mechanical_valid),
        ("valid layup", summary.valid),
        ("checks", failures_line(summary.as_dict())),
    ]
    if summary.unreachable:
        rows.append(("first failure", str(summary.unreachable[0])))
    if summary.force_capacity is not None and not summary.force_capacity.ok:
        rows.append(("refused", summary.force_capacity.reason))
    if summary.compaction is not None and summary.compaction.diagnosis:
        rows.append(("force diagnosis", summary.compaction.diagnosis))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)
