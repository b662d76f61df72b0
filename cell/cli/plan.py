"""`cell plan SCENARIO --out DIR`: plan the fibre paths of a scenario and report their quality."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cell.config import within
from cell.errors import ConfigError
from cell.layup.paths import Quality, ToolPath, quality
from cell.layup.quality import TowQuality
from cell.mandrels import Mandrel
from cell.output import atomic_dir, check_out
from cell.resources import find_scenario
from cell.study import budget, pipeline, scenario

#: Files `cell plan` writes into its output folder.
OUTPUTS = ("path.csv", "path.npz", "quality.json")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan the fibre paths of a scenario; write them and their quality")
    p.add_argument(
        "scenario", help="scenario TOML file with [mandrel] and [layup] tables, or the name of a bundled one"
    )
    p.add_argument("--out", type=Path, required=True, help="output folder (replaced atomically)")
    p.add_argument(
        "--sample-spacing-mm",
        type=float,
        default=None,
        help="surface sample spacing for the quality metrics (default: course width / 20)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)


def load_plan_inputs(path: str | Path, sample_spacing: float | None = None) -> scenario.Scenario:
    """Read a scenario file whole (`cell.study.scenario.load`, not for simulation).

    Every table is validated, as for `cell run`: a typo anywhere is an error, not silently ignored. The
    planning work (with the quality's `sample_spacing` [m], if given) is checked against the budget.

    Raises:
        ConfigError: Missing or unreadable file, bad TOML, a bad key or value in any table, or work over
            the scenario's budget.
    """
    sc = scenario.load(path, simulate=False)
    if sample_spacing is not None:
        est = budget.estimate(sc.mandrel, sc.layup, sample_spacing=sample_spacing)
        budget.check(est, sc.budget, str(path), simulate=False, sample_key="--sample-spacing-mm")
    return sc


def write_outputs(out: Path, program: ToolPath, report: dict, inputs: tuple[Path, ...] = ()) -> None:
    """Write the program and its report into ``out`` atomically (`cell.output.atomic_dir`)."""
    with atomic_dir(out, inputs=inputs, command="cell plan") as tmp:
        program.save(tmp / "path.csv")
        program.save(tmp / "path.npz")
        (tmp / "quality.json").write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")


def report_of(scenario: Path, mandrel: Mandrel, program: ToolPath, q: Quality, tq: TowQuality) -> dict:
    """The ``quality.json`` content: the course-level quality and the per-tow quality of `cell run`'s
    ``summary.json`` (``tow_quality``, from `cell.study.pipeline.tow_quality_of`)."""
    return {
        "scenario": str(scenario),
        "mandrel": mandrel.kind,
        "mandrel_repr": repr(mandrel),
        "surface_normal": mandrel.normal_model,
        "pattern": program.pattern,
        **({"strategy": program.notes["strategy"]} if "strategy" in program.notes else {}),
        "course_width_mm": program.course_width * 1e3,
        "tows": program.tows,
        "digest": program.digest(),
        "quality": q.as_dict(),
        "tow_quality": tq.as_dict(),
    }


def _run(args: argparse.Namespace) -> int:
    path = find_scenario(args.scenario)
    spacing = None if args.sample_spacing_mm is None else args.sample_spacing_mm * 1e-3
    if spacing is not None and not within(args.sample_spacing_mm, 0.1, 100.0):
        raise ConfigError(None, "--sample-spacing-mm", args.sample_spacing_mm, "a number in [0.1, 100]")
    sc = load_plan_inputs(path, spacing)
    mandrel = sc.mandrel
    inputs = (path, *mandrel.source_files(), *([sc.path_file] if sc.path_file else []))
    check_out(args.out, inputs)  # before planning
    # The same tow planning, refusal (every tow dropped: exit 2) and tow quality as `cell run`.
    program = pipeline.plan_path(sc)
    q = quality(program, mandrel, sample_spacing=spacing)
    report = report_of(path, mandrel, program, q, pipeline.tow_quality_of(sc, program))
    write_outputs(args.out, program, report, inputs)
    if args.json:
        print(json.dumps({**report, "out": str(args.out)}, allow_nan=False))
        return 0
    d = q.as_dict()
    t = report["tow_quality"]
    print(
        f"tows: coverage {t['coverage_pct']:.2f} %, widest gap {_fmt(t['max_gap_mm'], '.2f', '-')} mm, widest "
        f"overlap {_fmt(t['max_overlap_mm'], '.2f', '-')} mm, {t['adds']} adds, {t['cuts']} cuts (quality.json)"
    )
    print(
        f"{mandrel.kind} / {program.pattern}: {q.courses} courses, {q.points} points, "
        f"course width {program.course_width * 1e3:.2f} mm -> {args.out}"
    )
    # The per-ply table and the steering are the per-tow figures the verdict judges (`summary.json`'s
    # tow_quality): each ply inside its boundary, every laid tow's edges; the course count per ply and the
    # point spacing are the program's.
    courses = {p["ply"]: p["courses"] for p in d["plies"]}
    heads = ("ply", "courses", "cover %", "gap mm2", "ovl mm2", "gap mm", "ovl mm")
    print(" ".join(f"{h:>{n}s}" for h, n in zip(heads, (4, 7, 8, 9, 9, 7, 7), strict=True)))
    for p in t["plies"]:
        print(
            f"{p['ply']:4d} {courses.get(p['ply'], 0):7d} {p['coverage_pct']:8.2f} {p['gap_area_mm2']:9.1f} "
            f"{p['overlap_area_mm2']:9.1f} {_fmt(p['max_gap_mm'], '7.2f', '-')} "
            f"{_fmt(p['max_overlap_mm'], '7.2f', '-')}"
        )
    spacing = (
        "none (no points)"
        if d["min_spacing_mm"] is None
        else f"{d['min_spacing_mm']:.2f}-{_fmt(d['max_spacing_mm'], '.2f')} mm"
    )
    print(
        f"steering: min tow-edge radius {_fmt(t['min_steering_radius_mm'], '.1f')} mm "
        f"(limit {_fmt(t['steering_limit_mm'], '.0f')} mm, "
        f"{t['steering_violations']} points over); fibre angle deviation max "
        f"{t['max_angle_deviation_deg']:.2f} deg; spacing "
        f"{spacing}; "
        f"cuts {t['cuts']}"
    )
    return 0


def _fmt(v: float | None, spec: str, none: str = "inf") -> str:
    """A figure of `Quality.as_dict` in the format `spec`; its None (not finite: no points, straight) as `none`."""
    return format(none, f">{spec.split('.', maxsplit=1)[0]}") if v is None else format(v, spec)
