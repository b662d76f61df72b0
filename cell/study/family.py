"""The test family run as scenarios (issue 14, items 3 and 4): each panel of `cell.mandrels.family` laid
with `scenarios/mesh.toml`'s settings and the default strategy ("auto"), and the table row it gives.

The one setting that follows the panel is the number of 6.35 mm tows: the widest course whose rigid
roller stands off the panel's tightest curvature by at most half the roller compliance
(w^2 / (8 R) <= c / 2, i.e. w <= 2 sqrt(R c)), at least one tow. As on `scenarios/plane.toml`, the part
is the panel trimmed by `TRIM` all round (the ply boundary): the courses run on over the trim allowance,
so that a course meeting the edge obliquely still carries its outer tows to the part's edge, and every
tow is cut there (0 % coverage rule: no gap inside the part; pieces under 10 mm are not laid).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cell import resources
from cell.mandrels.family import FAMILY, Panel
from cell.mandrels.mesh import MeshMandrel
from cell.study import pipeline, scenario

#: Tow width [mm] and roller compliance [mm] of the family's scenarios (`scenarios/mesh.toml`'s).
TOW_WIDTH_MM = 6.35
ROLLER_COMPLIANCE_MM = 1.0
#: Trim allowance all round the part [mm]: two tows.
TRIM_MM = 12.7


def tows_for(panel: Panel) -> int:
    """Tows per course: the widest course whose roller gap on the tightest radius is <= half the compliance."""
    width = 2 * np.sqrt(1e3 * panel.radius * ROLLER_COMPLIANCE_MM)
    return int(np.clip(np.floor(width / TOW_WIDTH_MM), 1, 8))


def scenario_toml(panel: Panel, mesh: str) -> str:
    """The scenario of one panel: ``mesh`` is its STL file (mm) relative to the scenario's folder."""
    hx, hy = 500 * panel.span - TRIM_MM, 500 * panel.length - TRIM_MM
    boundary = f"[[{-hx:g}, {-hy:g}], [{hx:g}, {-hy:g}], [{hx:g}, {hy:g}], [{-hx:g}, {hy:g}]]"
    concave = ", concave" if panel.concave else ""
    return f"""# The test family (cell/mandrels/family.py): {panel.name}, smallest radius {1e3 * panel.radius:g} mm.
# scenarios/mesh.toml's settings; {tows_for(panel)} tows: the widest course whose rigid roller stands at
# most half the 1 mm compliance off the tightest curvature (cell/study/family.py). Strategy: "auto". The
# part is the panel trimmed by {TRIM_MM:g} mm all round; the tows are cut at its edge.
name = "{panel.name}"
description = "test family: {panel.kind} panel, smallest radius {1e3 * panel.radius:g} mm{concave}"

[mandrel]
kind = "mesh"
path = "{mesh}"
units = "mm"

[layup]
tow_width_mm = {TOW_WIDTH_MM}
tows = {tows_for(panel)}
plies_deg = [0, 90]
pattern = "parallel"
point_spacing_mm = 5
min_steering_radius_mm = 1350
roller_compliance_mm = {ROLLER_COMPLIANCE_MM}
boundary_mm = {boundary}
coverage_rule_pct = 0
min_cut_length_mm = 10

[layout]
arm_base_mm = [100, 300, 100]

[motion]
speed_mm_s = 100

[decomposition]
mode = "optimized"

[budget]
max_quality_work = 100_000_000  # narrow courses on the tightest panels: more quality samples per course
"""


def write(panel: Panel, folder: Path) -> Path:
    """Write ``{name}.stl`` (mm) and ``{name}.toml`` into ``folder``; return the scenario file."""
    folder.mkdir(parents=True, exist_ok=True)
    mesh = panel.mesh()
    mesh.apply_scale(1e3)
    mesh.export(folder / f"{panel.name}.stl")
    path = folder / f"{panel.name}.toml"
    path.write_text(scenario_toml(panel, f"{panel.name}.stl"))
    return path


def bundled_meshes(folder: Path) -> list[tuple[str, MeshMandrel]]:
    """(name, mandrel) of every bundled mesh scenario and every panel of the family (its scenario written into
    ``folder``), loaded as a run loads them: the meshes whose convex decompositions ship with cell
    (`cell.resources.convex_path`, `scripts/prebuild_convex.py`)."""
    out = []
    for name in resources.scenario_names():
        sc = scenario.load(resources.scenario(name), simulate=False)
        if isinstance(sc.mandrel, MeshMandrel):
            out.append((name, sc.mandrel))
    for panel in FAMILY:
        sc = scenario.load(write(panel, folder / panel.name), simulate=False)
        assert isinstance(sc.mandrel, MeshMandrel)  # a family scenario's mandrel is its mesh
        out.append((panel.name, sc.mandrel))
    return out


@dataclass(frozen=True)
class Row:
    """One panel's result (the README's family table).

    Attributes:
        panel: The panel's name.
        tows: Tows per course.
        strategy: The strategy "auto" chose.
        coverage_pct: Smallest ply coverage inside the boundary [%].
        min_steering_radius_mm: Tightest laid tow edge [mm] (None: straight).
        steering_violations: Laid tow points past the steering limit.
        max_normal_error_deg: Largest simulated roller normal error [deg] (None: not simulated).
        valid: `cell run`'s verdict.
        failed: The checks that fail (process and machine), and "reach" when the program is not executable.
        unreachable: Why not, one reason per unreachable place (`WaypointFailure.reason`).
        candidates: Every candidate's score (`cell.layup.choose.Score.as_dict`).
    """

    panel: str
    tows: int
    strategy: str
    coverage_pct: float
    min_steering_radius_mm: float | None
    steering_violations: int
    max_normal_error_deg: float | None
    valid: bool
    failed: tuple[str, ...]
    unreachable: tuple[str, ...]
    candidates: tuple[dict, ...]


def run(panel: Panel, folder: Path, simulate: bool = True) -> Row:
    """Write the panel's scenario into ``folder``, plan and simulate it (`pipeline.execute`), and report.

    With ``simulate=False`` the program is planned and timed but not simulated: ``valid`` is then the
    planning-level verdict (reachable and every process check passed) and no normal error is measured.
    """
    sc = scenario.load(write(panel, folder), simulate=simulate)
    planned = pipeline.plan(sc)
    if simulate:
        summary = pipeline.execute(sc, planned=planned).summary
    else:
        path, program, _ = planned
        summary = pipeline.summarize(sc, path, program, None, None, 0.0)
    failed = [k for k, ok in summary.checks.items() if not ok]
    if not summary.reachable:
        failed.append("reach")
    choice = summary.strategy
    return Row(
        panel=panel.name,
        tows=sc.layup.tows,
        strategy=str(choice.get("chosen", "plane_cut")),
        coverage_pct=100 * summary.tow_quality.coverage,
        min_steering_radius_mm=(
            None
            if not np.isfinite(summary.tow_quality.min_steering_radius)
            else 1e3 * summary.tow_quality.min_steering_radius
        ),
        steering_violations=summary.tow_quality.steering_violations,
        max_normal_error_deg=None if summary.simulated is None else summary.simulated.max_normal_error_deg,
        valid=summary.valid if simulate else summary.reachable and not summary.failed_checks,
        failed=tuple(failed),
        unreachable=tuple(sorted({f.reason for f in summary.unreachable})),
        candidates=tuple(choice.get("candidates", ())),
    )


def table(rows: list[Row]) -> str:
    """The README's family table (Markdown)."""
    lines = [
        "| panel | tows | strategy chosen | coverage [%] | tightest tow edge [mm] | steering violations "
        "| normal error [deg] | valid | what fails |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        steer = "straight" if r.min_steering_radius_mm is None else f"{r.min_steering_radius_mm:.0f}"
        normal = "–" if r.max_normal_error_deg is None else f"{r.max_normal_error_deg:.2f}"
        lines.append(
            f"| `{r.panel}` | {r.tows} | `{r.strategy}` | {r.coverage_pct:.2f} | {steer} | {r.steering_violations} "
            f"| {normal} | {'yes' if r.valid else 'no'} | {', '.join(r.failed) or '–'} |"
        )
    return "\n".join(lines)


__all__ = [
    "TRIM_MM",
    "FAMILY",
    "ROLLER_COMPLIANCE_MM",
    "TOW_WIDTH_MM",
    "Row",
    "run",
    "scenario_toml",
    "table",
    "tows_for",
    "write",
]
