"""The headline experiment (docs/spec.md §7): the largest bowl radius whose whole layup program the cell can execute.

A bowl of radius R is reachable in a mode when its program (the bowl scenario's flange and dome courses at
its course width) passes, at every waypoint and on every move between courses, the same checks `cell run`
applies before it simulates: an IK solution inside the joint limits on one branch per course, the
platform inside its workspace and away from its singularities, and no collision but roller on mandrel
(here checked by placing the cell at the program's states). The search walks R up in coarse steps, then
bisects to the resolution; the CI tests then confirm each R_max with a full simulated `cell run`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cell.errors import ConfigError
from cell.figures import figure, save_png
from cell.mandrels import Bowl
from cell.planning.decompose import Mode
from cell.sim import checks
from cell.sim.workcell import Layout, arm_facing_platform
from cell.study import pipeline, scenario

#: The paper's figures (docs/spec.md §7).
PAPER_STILL_MM = 62.0
PAPER_COMPENSATED_MM = 75.0


@dataclass(frozen=True)
class Verdict:
    """Whether one radius is reachable in one mode, and why not."""

    radius: float
    reachable: bool
    reason: str


@dataclass(frozen=True)
class ProcessResult:
    """R_max under the full process rules for one mode: the machine's static checks and every process check.

    Attributes:
        pattern: The course pattern the process rules lead to (the process scenario's).
        radius: Largest radius tried that passes [m]; 0 when none does.
        reason: Why the radius above it (or, with none passing, the largest tried) fails.
        verdicts: Every radius tried, largest first.
    """

    pattern: str
    radius: float
    reason: str
    verdicts: tuple[Verdict, ...]


@dataclass(frozen=True)
class ModeResult:
    """The search's answer for one mode.

    Attributes:
        mode: The platform mode.
        radius: Largest reachable radius [m] (0 when even the smallest fails), the paper's definition.
        next_reason: Why radius + resolution fails.
        verdicts: Every radius tried.
        process: R_max under the process rules (None: not searched).
    """

    mode: Mode
    radius: float
    next_reason: str
    verdicts: tuple[Verdict, ...]
    process: ProcessResult | None = None


def _bowl(sc: scenario.Scenario) -> Bowl:
    """The scenario's mandrel, which must be a bowl."""
    if not isinstance(sc.mandrel, Bowl):
        raise ConfigError(str(sc.file), "mandrel.kind", type(sc.mandrel).__name__, '"bowl"')
    return sc.mandrel


def with_radius(
    sc: scenario.Scenario, radius: float, mode: Mode | None = None, layout: Layout | None = None
) -> scenario.Scenario:
    """The scenario with a bowl of `radius` [m] (same flange width and thickness), and optionally another
    mode or layout.

    A ply's polar opening scales with the radius: the cap it leaves to a hand-laid patch keeps its polar
    angle (the same part, scaled). Everything else of the layup is kept; the corner clearance follows the
    new radius by itself (`cell.layup.paths.corner_band`)."""
    m = _bowl(sc)
    bowl = Bowl(radius=radius, flange_width=m.flange_width, thickness=m.thickness)
    decomposition = sc.decomposition if mode is None else dataclasses.replace(sc.decomposition, mode=mode)
    scale = radius / m.radius
    rules = tuple(dataclasses.replace(r, polar_opening=r.polar_opening * scale) for r in sc.layup.rules)
    layup = sc.layup if all(r.polar_opening == 0 for r in rules) else dataclasses.replace(sc.layup, rules=rules)
    return dataclasses.replace(
        sc,
        mandrel=bowl,
        layup=layup,
        decomposition=decomposition,
        layout=layout or sc.layout,
        name=f"{sc.name}_R{radius * 1e3:g}mm",
    )


def feasible(sc: scenario.Scenario, collision_stride: int = 4) -> Verdict:
    """Plan and check one scenario without simulating it (the same planning as `cell run`)."""
    return _check(sc, pipeline.plan(sc), collision_stride)


def _check(sc: scenario.Scenario, planned: pipeline.Planned, collision_stride: int = 4) -> Verdict:
    """`feasible` on an existing `pipeline.plan(sc)` result."""
    _, program, cell = planned
    radius = float(_bowl(sc).radius)
    if not program.valid:
        return Verdict(radius, False, str(program.failures[0]))
    hits = checks.static_collisions(cell, program.q, program.top, every=collision_stride)
    if hits:
        i, a, b, _ = hits[0]
        return Verdict(radius, False, f"collision {a} / {b} at t = {program.t[i]:.2f} s")
    return Verdict(radius, True, "")


def process_feasible(sc: scenario.Scenario, collision_stride: int = 4) -> Verdict:
    """`feasible` and every process check of `cell run` (coverage, gaps, overlaps, steering, roller
    conformity, cut lengths) on the same tow-level program, without simulating it."""
    radius = float(_bowl(sc).radius)
    try:
        planned = pipeline.plan(sc)
    except ConfigError as exc:  # every tow dropped: nothing to lay
        return Verdict(radius, False, f"no tow laid ({exc.value})")
    machine = _check(sc, planned, collision_stride)
    path = planned[0]
    _, failed = pipeline.process_checks(sc, path, pipeline.tow_quality_of(sc, path))
    reasons = [] if machine.reachable else [machine.reason]
    reasons += [f"{f['check']} {_fmt(f['value'])} ({f['limit']})" for f in failed]
    return Verdict(radius, not reasons, "; ".join(reasons))


def _fmt(v: object) -> str:
    """A failed figure to enough digits to differ from its limit (a lap of 1.10034 mm over 1.1 mm)."""
    return "-" if not isinstance(v, int | float) else f"{v:.6g}"


def _bisect(
    lo_n: int, hi_n: int, bad: Verdict, test: Callable[[float], Verdict], resolution: float
) -> tuple[int, Verdict]:
    """Bisect between a passing radius ``lo_n`` and a failing one ``hi_n`` (in steps of ``resolution`` [m],
    ``bad`` its verdict) to adjacent steps: the last passing step and the verdict of the first failing one."""
    while hi_n - lo_n > 1:
        mid = (lo_n + hi_n) // 2
        v = test(mid * resolution)
        if v.reachable:
            lo_n = mid
        else:
            hi_n, bad = mid, v
    return lo_n, bad


def process_search(
    sc: scenario.Scenario,
    mode: Mode,
    start: float,
    *,
    step: float = 0.01,
    tries: int = 3,
    resolution: float = 1e-3,
    layout: Layout | None = None,
) -> ProcessResult:
    """R_max under the process rules: from ``start`` [m] (the mode's R_max by the paper's definition: a
    bowl the machine cannot reach fails these rules too) down by ``step`` at most ``tries`` times, then, once
    one passes, bisected up to ``resolution`` towards the one above it. Each try plans the tow-level
    program and judges it in full (`process_feasible`), which costs a tow plan per radius."""
    verdicts: list[Verdict] = []

    def test(r: float) -> Verdict:
        v = process_feasible(with_radius(sc, round(r / resolution) * resolution, mode, layout))
        verdicts.append(v)
        return v

    above: Verdict | None = None
    for k in range(tries):
        r = start - k * step
        if r < 0.03 - 1e-12:
            break
        v = test(r)
        if v.reachable:
            lo_n = round(r / resolution)
            if above is not None:
                lo_n, above = _bisect(lo_n, round((r + step) / resolution), above, test, resolution)
            reason = "" if above is None else above.reason
            return ProcessResult(sc.layup.pattern, lo_n * resolution, reason, tuple(verdicts))
        above = v
    first = verdicts[0].reason if verdicts else "no radius tried"
    return ProcessResult(sc.layup.pattern, 0.0, first, tuple(verdicts))


def search(
    sc: scenario.Scenario,
    mode: Mode,
    *,
    lo: float = 0.03,
    hi: float = 0.2,
    coarse: float = 0.01,
    resolution: float = 1e-3,
    layout: Layout | None = None,
) -> ModeResult:
    """Largest reachable radius in [lo, hi] at `resolution` [m], assuming reach is lost once as R grows."""
    verdicts: list[Verdict] = []

    def test(r: float) -> Verdict:
        v = feasible(with_radius(sc, round(r / resolution) * resolution, mode, layout))
        verdicts.append(v)
        return v

    first = test(lo)
    if not first.reachable:
        return ModeResult(mode, 0.0, first.reason, tuple(verdicts))
    good, bad = lo, None
    r = lo
    while r + coarse <= hi + 1e-12:
        r += coarse
        v = test(r)
        if not v.reachable:
            bad = v
            break
        good = r
    if bad is None:
        return ModeResult(mode, good, f"search range ends at {hi * 1e3:g} mm", tuple(verdicts))
    lo_n, hi_n = round(good / resolution), round(bad.radius / resolution)
    while True:
        lo_n, bad = _bisect(lo_n, hi_n, bad, test, resolution)
        # Reach is not strictly monotone (the optimizer is a local search; collisions come and go), so
        # R_max + 2 steps must fail too; if it does not, the search goes on above it.
        if lo_n + 2 > round(hi / resolution):
            break
        beyond = test((lo_n + 2) * resolution)
        if not beyond.reachable:
            break
        lo_n, hi_n = lo_n + 2, lo_n + 2
        while hi_n * resolution <= hi + 1e-12:
            hi_n += round(coarse / resolution)
            v = test(hi_n * resolution)
            if not v.reachable:
                bad = v
                break
            lo_n = hi_n
        else:
            return ModeResult(mode, lo_n * resolution, f"search range ends at {hi * 1e3:g} mm", tuple(verdicts))
    return ModeResult(mode, lo_n * resolution, bad.reason, tuple(verdicts))


@dataclass(frozen=True)
class Report:
    """The three-mode result, in mm, as `cell bowl-radius --json` prints it."""

    results: tuple[ModeResult, ...]
    resolution: float
    wall_time: float
    layout: Layout

    def as_dict(self) -> dict:
        by = {r.mode: r for r in self.results}
        out: dict = {}
        for mode in Mode:
            if mode in by:
                out[f"{mode.value}_mm"] = round(by[mode].radius * 1e3, 6)
                out[f"{mode.value}_next_fails"] = by[mode].next_reason
                process = by[mode].process
                if process is not None:
                    # The second answer: every process check too, with the pattern those rules lead to.
                    out[f"{mode.value}_process_mm"] = round(process.radius * 1e3, 6) if process.radius > 0 else None
                    out[f"{mode.value}_process_pattern"] = process.pattern
                    out[f"{mode.value}_process_fails"] = process.reason
                    out[f"{mode.value}_process_tried_mm"] = [round(v.radius * 1e3, 6) for v in process.verdicts]
        out["resolution_mm"] = self.resolution * 1e3
        still = by.get(Mode.STILL)
        for mode, key in ((Mode.PAPER, "paper_ratio"), (Mode.OPTIMIZED, "optimized_ratio")):
            if mode in by and still is not None and still.radius > 0:
                out[key] = by[mode].radius / still.radius
        out["paper_reference"] = {
            "still_mm": PAPER_STILL_MM,
            "paper_mm": PAPER_COMPENSATED_MM,
            "paper_ratio": PAPER_COMPENSATED_MM / PAPER_STILL_MM,
        }
        out["arm_base_mm"] = (self.layout.world_T_arm[:3, 3] * 1e3).round(3).tolist()
        out["wall_time_s"] = self.wall_time
        return out


def simulate(sc: scenario.Scenario) -> Verdict:
    """The full rule: plan, check, then simulate and check the roller errors (what `cell run` does)."""
    planned = pipeline.plan(sc)
    v = _check(sc, planned)
    if not v.reachable:
        return v
    s = pipeline.execute(sc, planned=planned).summary
    if s.mechanical_valid:  # the paper's definition: reach, normality, tracking, collisions
        return v
    process = ("coverage", "max_gap", "max_overlap", "steering", "roller_conformity", "min_cut_length")
    failed = [k for k, ok in s.checks.items() if not ok and k not in process] or ["program"]
    return Verdict(v.radius, False, "simulated run fails: " + ", ".join(failed))


def _confirm(
    sc: scenario.Scenario,
    result: ModeResult,
    resolution: float,
    layout: Layout | None,
    tries: int = 5,
    coarse: float = 0.01,
    lo: float = 0.03,
) -> ModeResult:
    """Step R_max down until a full simulated run of it is valid (the static search cannot see the
    roller's tracking and normal errors, nor a transit that presses the roller into a large part).

    First `tries` radii one `resolution` step apart; if none is valid, `coarse` steps down to a valid
    one (or below ``lo``: 0), then a bisection between it and the smallest failed radius above it. The
    reason is the failure of the smallest radius tried above the answer.
    """
    reason = result.next_reason

    def run(r: float) -> Verdict:
        return simulate(with_radius(sc, r, result.mode, layout))

    r = result.radius
    bad: Verdict | None = None
    for _ in range(tries):
        if r <= 0:
            break
        v = run(r)
        if v.reachable:
            return dataclasses.replace(result, radius=r, next_reason=reason)
        reason, bad, bad_r = v.reason, v, r
        r = round(r / resolution - 1) * resolution
    if bad is None:
        return dataclasses.replace(result, radius=0.0, next_reason=reason)
    # None of the first tries is valid: coarse steps down to a valid run, then bisect up to the failure.
    r = round((bad_r - coarse) / resolution) * resolution
    while r >= lo - 1e-12:
        v = run(r)
        if v.reachable:
            break
        bad, bad_r = v, r
        r = round((r - coarse) / resolution) * resolution
    else:
        return dataclasses.replace(result, radius=0.0, next_reason=bad.reason)
    lo_n, bad = _bisect(round(r / resolution), round(bad_r / resolution), bad, run, resolution)
    return dataclasses.replace(result, radius=lo_n * resolution, next_reason=bad.reason)


def bowl_radius(
    sc: scenario.Scenario,
    modes: Sequence[Mode] = tuple(Mode),
    resolution: float = 1e-3,
    layout: Layout | None = None,
    progress: Callable[[str], None] | None = None,
    confirm: bool = True,
    process: scenario.Scenario | None = None,
    process_tries: int = 3,
) -> Report:
    """The largest reachable bowl radius in each mode.

    With `confirm`, each mode's answer is then simulated in full and stepped down until the run is valid.
    With a `process` scenario (its layup: the pattern the process rules lead to), each mode also gets R_max
    under the full process rules (`process_search`, from that mode's answer down, `process_tries` radii).
    Each mode's search starts from the previous mode's answer when that radius is reachable in it too (a
    moving platform can always hold still, so it loses nothing): it saves the coarse steps below it.
    """
    t0 = time.perf_counter()
    results: list[ModeResult] = []
    for mode in modes:
        if progress:
            progress(mode.value)
        lo = max([0.03, *(r.radius for r in results)])
        result = search(sc, mode, lo=lo, resolution=resolution, layout=layout)
        if result.radius == 0.0 and lo > 0.03:
            result = search(sc, mode, resolution=resolution, layout=layout)
        if confirm:
            result = _confirm(sc, result, resolution, layout)
        if process is not None and result.radius > 0:
            if progress:
                progress(f"{mode.value}, process rules")
            found = process_search(
                process, mode, result.radius, tries=process_tries, resolution=resolution, layout=layout
            )
            result = dataclasses.replace(result, process=found)
        results.append(result)
    return Report(tuple(results), resolution, time.perf_counter() - t0, layout or sc.layout)


def one_mode(
    sc: scenario.Scenario,
    mode: Mode,
    resolution: float = 1e-3,
    layout: Layout | None = None,
    confirm: bool = True,
) -> ModeResult:
    """One mode of `bowl_radius` on its own, searched from the bottom of the range: the unit of work
    `cell bowl-radius --workers N` runs as a task (`cell.studies.driver.bowl_radius_on`)."""
    result = search(sc, mode, resolution=resolution, layout=layout)
    return _confirm(sc, result, resolution, layout) if confirm else result


def layout_at_distance(sc: scenario.Scenario, distance: float) -> Layout:
    """The scenario's layout with the arm base moved along its horizontal line to the platform axis, so
    that it stands `distance` [m] from the axis (height and bearing kept), facing the platform."""
    base = sc.layout.world_T_arm[:3, 3]
    axis = sc.layout.world_T_platform[:2, 3]
    offset = base[:2] - axis
    new = np.r_[axis + offset / np.linalg.norm(offset) * distance, base[2]]
    return dataclasses.replace(sc.layout, world_T_arm=arm_facing_platform(new, axis))


def paper_layout(
    sc: scenario.Scenario,
    target: float = PAPER_STILL_MM * 1e-3,
    resolution: float = 1e-3,
    lo: float = 0.30,
    hi: float = 0.40,
    progress: Callable[[str], None] | None = None,
) -> tuple[float, Report]:
    """The arm–platform distance in [lo, hi] at which `still` reaches `target` [m], and the modes there.

    With this arm, the bowl's near side folds the elbow against its J3 limit when the arm stands close,
    and its top goes out of reach when it stands far: over [0.30, 0.40] m what `still` reaches grows with
    the distance. Bisects the distance to 1 mm (the direction read from the ends), then runs the three
    modes there. Returns (distance [m], report).
    """

    def still_at(d: float) -> float:
        if progress:
            progress(f"distance {d * 1e3:.0f} mm")
        return search(sc, Mode.STILL, resolution=resolution, layout=layout_at_distance(sc, d)).radius

    lo_r, hi_r = still_at(lo), still_at(hi)
    growing = hi_r >= lo_r
    for _ in range(12):
        if hi - lo < 1e-3:
            break
        mid = 0.5 * (lo + hi)
        r = still_at(mid)
        if (r >= target) == growing:
            hi, hi_r = mid, r
        else:
            lo, lo_r = mid, r
    distance = lo if abs(lo_r - target) <= abs(hi_r - target) else hi
    return distance, bowl_radius(sc, resolution=resolution, layout=layout_at_distance(sc, distance), progress=progress)


def plot(result: dict, path: str | Path) -> None:
    """Bar chart of R_max by mode, ours beside the paper's (PNG)."""
    modes = [m.value for m in Mode if f"{m.value}_mm" in result]
    ours = [result[f"{m}_mm"] for m in modes]
    ref = result["paper_reference"]
    theirs = [{"still": ref["still_mm"], "paper": ref["paper_mm"]}.get(m, np.nan) for m in modes]
    process = [result.get(f"{m}_process_mm") for m in modes]
    has_process = any(f"{m}_process_fails" in result for m in modes)
    x = np.arange(len(modes))
    fig = figure(6.0, 4.0, dpi=100)
    ax = fig.add_subplot()
    bw = 0.27 if has_process else 0.4
    offs = (-bw, 0.0, bw) if has_process else (-0.2, 0.2)
    ax.bar(x + offs[0], ours, bw, label="this cell, paper's rules (reach, normality, collisions)", color="#d9822b")
    for xi, v in zip(x, ours, strict=True):
        ax.text(xi + offs[0], v + 1, f"{v:.0f}", ha="center")
    if has_process:
        heights = [0.0 if v is None else v for v in process]
        ax.bar(x + offs[1], heights, bw, label="this cell, full process rules", color="#6a9f58")
        for xi, v in zip(x, process, strict=True):
            ax.text(xi + offs[1], (v or 0.0) + 1, "none" if v is None else f"{v:.0f}", ha="center")
    ax.bar(x + offs[-1], theirs, bw, label="paper (SimMechanics)", color="#5b7ea4")
    ax.set_xticks(x, modes)
    ax.set_ylabel("largest reachable bowl radius R [mm]")
    ax.set_title(f"Reachable bowl radius by platform mode (resolution {result['resolution_mm']:g} mm)")
    ax.legend(loc="upper left", fontsize=7)
    save_png(fig, path)
