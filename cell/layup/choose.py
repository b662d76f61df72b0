"""``strategy = "auto"``: plan with every course strategy that applies and keep the best (issue 14, item 4).

The score of a candidate is lexicographic, best first:

1. **validity**: the planning-level process checks of `cell run` on its planned tows (`Limits`): coverage
   inside the ply boundary, widest gap and overlap, no laid tow past the steering limit or the roller's
   compliance, no laid piece shorter than the minimum cut length, something laid. The machine checks
   (reach, roller normal error, collisions) need the decomposition and a simulation of every candidate,
   which is too costly: they judge the chosen program only;
2. **coverage** (to 0.1 %);
3. **gap and overlap area** together (to 1 mm^2);
4. **cycle time**, by its proxy the travel: the courses' length plus `TRANSIT` per course (lift-off,
   transit and approach), at one speed (to 1 mm).

A tie keeps the earlier strategy of `cell.layup.strategies.STRATEGIES` (``plane_cut`` first). Which
strategies apply: on a mesh mandrel all of them; on the plate (a plane: every strategy gives the plane
cut's straight courses, which are exact) and on the bowl and the Y (their patterns are whole-part
programs, and the bowl-radius search plans them many times) ``plane_cut`` alone. An explicit strategy is
planned as asked, on any mandrel. The chosen program's ``notes["strategy"]`` holds every candidate's
score, so `quality.json` and `summary.json` report them.

What the candidates share: the layup surface's triangulation (`strategies.layup_surface`, cached by
mandrel), its AABB tree (`strategies._index`), the geodesic tracer and the vector heat solver (cached by
triangulation), and the mandrel's own tree and smooth normals; each program's tow lines are walked once
for the planner's steering check and the quality (`towlines.path_lines`). The signed heat solver is not
shared: ``parallel`` builds it per ply on the triangulation cut along that ply's reference course. No
candidate is pruned: validity, the first term of the key, needs a candidate's planned tows and their
quality, and nothing cheaper bounds it, so every applicable strategy is planned and measured.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from cell.layup import tows
from cell.layup.paths import Layup, ToolPath
from cell.layup.quality import TowQuality, process_checks, tow_quality
from cell.layup.strategies import STRATEGIES
from cell.mandrels import Mandrel, MeshMandrel

#: Travel allowed per course for lift-off, transit and approach in the cycle-time proxy [m].
TRANSIT = 0.1


@dataclass(frozen=True)
class Limits:
    """The process limits validity is judged by (`cell.study.scenario.Tolerances`; None: not judged).

    Attributes:
        min_coverage: Smallest coverage of every ply inside its boundary (0..1).
        max_gap: Widest gap between laid tows [m].
        max_overlap: Widest overlap of laid tows [m].
    """

    min_coverage: float | None = None
    max_gap: float | None = None
    max_overlap: float | None = None


@dataclass(frozen=True)
class Score:
    """How one strategy's program scores.

    Attributes:
        strategy: The strategy.
        failed: The process checks it fails (empty: valid).
        coverage: Smallest ply coverage inside the boundary (0..1).
        gap_overlap_area: Gap plus overlap area [m^2].
        travel: Course length plus `TRANSIT` per course [m] (the cycle-time proxy).
        courses: Courses laid.
    """

    strategy: str
    failed: tuple[str, ...]
    coverage: float
    gap_overlap_area: float
    travel: float
    courses: int

    @property
    def valid(self) -> bool:
        return not self.failed

    def key(self) -> tuple[bool, float, float, float]:
        """The sort key: smaller is better (validity, coverage, gap and overlap area, travel)."""
        return (
            not self.valid,
            -round(1000 * self.coverage),
            round(1e6 * self.gap_overlap_area),
            round(1e3 * self.travel),
        )

    def as_dict(self) -> dict:
        """JSON-ready, in percent, mm^2 and mm."""
        return {
            "strategy": self.strategy,
            "valid": self.valid,
            "failed_checks": list(self.failed),
            "coverage_pct": 100 * self.coverage,
            "gap_overlap_area_mm2": 1e6 * self.gap_overlap_area,
            "travel_mm": 1e3 * self.travel,
            "courses": self.courses,
        }


def applicable(mandrel: Mandrel, layup: Layup) -> tuple[str, ...]:
    """The strategies planned for a layup: the one asked for, or under "auto" those that apply."""
    if layup.strategy != "auto":
        return (layup.strategy,)
    return STRATEGIES if isinstance(mandrel, MeshMandrel) else ("plane_cut",)


def score(strategy: str, path: ToolPath, tq: TowQuality, limits: Limits) -> Score:
    """The score of a planned program with its tow quality."""
    checks = {
        "laid": bool(len(path.points)),
        **{
            r.name: r.ok
            for r in process_checks(tq, path.rules or (), limits.min_coverage, limits.max_gap, limits.max_overlap)
        },
    }
    length = float(sum(path.arc_length[sel[-1]] for sel in path.courses()))
    return Score(
        strategy=strategy,
        failed=tuple(k for k, ok in checks.items() if not ok),
        coverage=float(tq.coverage),
        gap_overlap_area=float(tq.gap_area + tq.overlap_area),
        travel=length + TRANSIT * path.n_courses,
        courses=path.n_courses,
    )


def plan_tows(mandrel: Mandrel, layup: Layup, limits: Limits | None = None) -> tuple[ToolPath, tows.TowReport]:
    """`cell.layup.tows.plan_tows` with the strategy chosen: each applicable one planned and scored.

    With one candidate the program is that strategy's, unscored and unchanged. With several, the best
    by `Score.key` is kept and its ``notes["strategy"]`` records the request, the choice, the score's
    definition and every candidate's score.
    """
    candidates = applicable(mandrel, layup)
    if len(candidates) == 1:
        return tows.plan_tows(mandrel, replace(layup, strategy=candidates[0]))
    limits = limits or Limits()
    results = []
    for s in candidates:
        path, report = tows.plan_tows(mandrel, replace(layup, strategy=s))
        if len(path.points) == 0:  # every tow dropped: nothing laid, nothing to measure
            results.append((Score(s, ("laid",), 0.0, 0.0, 0.0, 0), path, report))
            continue
        tq = tow_quality(mandrel, path, report, roller_compliance=layup.roller_compliance)
        results.append((score(s, path, tq, limits), path, report))
    # `min` keeps the first of equal keys: the candidates are in `STRATEGIES` order.
    chosen, path, report = min(results, key=lambda r: r[0].key())
    notes = {
        **path.notes,
        "strategy": {
            "requested": layup.strategy,
            "chosen": chosen.strategy,
            "score": "validity (planning-level process checks), then coverage, then gap + overlap area, "
            f"then travel (course length + {1e3 * TRANSIT:g} mm per course, the cycle-time proxy)",
            "candidates": [r[0].as_dict() for r in results],
        },
    }
    return replace(path, notes=notes), report


def plan(mandrel: Mandrel, layup: Layup, limits: Limits | None = None) -> ToolPath:
    """The program of `plan_tows` without its report."""
    return plan_tows(mandrel, layup, limits)[0]


__all__ = ["TRANSIT", "Limits", "Score", "applicable", "plan", "plan_tows", "score"]
