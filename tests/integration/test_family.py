"""The test family (issue 14, item 3): every panel laid with strategy "auto" and run as `cell run` runs it.

A panel must come out valid (coverage >= 99 % inside the ply boundary, no steering or roller conformity
violation left after the tow drops, the simulated roller normal error < 0.5 deg), unless physics says the
machine may not lay it: parallel courses steer with a geodesic curvature of about |K| d at a distance d
from their reference course (K the Gaussian curvature), so where |K| times half the panel's width exceeds
1 / min_steering_radius neither they nor (by the same Jacobi field) geodesics spaced one course width
apart stay within the limits. Such a panel may fail, and then only for a process reason it names. Any
panel may be out of the machine's reach; then the run names each unreachable place's reason.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from cell.cli import main
from cell.mandrels.family import FAMILY, Panel
from cell.resources import scenarios_path
from cell.study import family

pytestmark = pytest.mark.slow

#: The process checks, each a reason the machine can give for not laying a panel.
PROCESS = {"coverage", "max_gap", "max_overlap", "steering", "roller_conformity", "min_cut_length"}
STEERING_LIMIT = 1.35  # [m], the family scenarios' min_steering_radius_mm


def hard(panel: Panel) -> bool:
    """Physics says the panel may be out of the process's reach (see the module docstring)."""
    k1, k2 = panel.curvatures(*panel.top_grid())
    return float(np.max(np.abs(k1 * k2))) * panel.span / 2 > 1 / STEERING_LIMIT


#: The machine checks the pressing roller adds (issue 15): every panel must pass them all. (On
#: cone_r200_concave a segment used to lose the part for a control step where courses run along the cuts
#: between convex pieces, and strike 0.1 mm into them: MuJoCo's support search stopped short on pieces
#: with nearly coplanar faces, which `convex._pruned` now leaves none of.)
ROLLER = {"tracking_error", "contact_error", "compaction_force", "segment_contact", "segment_force_ratio"}


@pytest.mark.parametrize("panel", FAMILY, ids=lambda p: p.name)
def test_the_panel_is_laid_or_the_machine_says_why(panel, tmp_path):
    row = family.run(panel, tmp_path / panel.name)
    assert not set(row.failed) & ROLLER, row
    # The tow drops leave no steering or roller conformity violation, whatever the panel.
    assert row.steering_violations == 0, row
    assert "roller_conformity" not in row.failed, row
    # The choice is the best candidate by its documented score.
    if row.candidates:
        ok = [c for c in row.candidates if c["valid"]]
        assert (row.strategy in {c["strategy"] for c in ok}) == bool(ok), row
    if row.valid:
        assert row.coverage_pct >= 99.0 and row.max_normal_error_deg is not None
        assert row.max_normal_error_deg < 0.5
        return
    # Out of the machine's reach: it says where and why.
    if "reach" in row.failed:
        assert row.unreachable and all(row.unreachable), row
    process = set(row.failed) - {"reach"}
    if process:
        assert hard(panel), f"{panel.name} is within the process's reach but fails {sorted(process)}"
        assert process <= PROCESS, row


def test_the_40_mm_cap_is_beyond_the_process_and_says_so(tmp_path):
    # |K| times half its width is far past 1 / 1350 mm (`hard`): geodesics one course apart converge into
    # laps and gaps, and the tows that would steer past the limit are dropped (none is left past it, on the
    # program's own points), so the part is not covered; the run names those process reasons.
    panel = next(p for p in FAMILY if p.name == "cap_r40")
    assert hard(panel)
    row = family.run(panel, tmp_path / panel.name, simulate=False)
    assert not row.valid and row.steering_violations == 0
    assert {"coverage", "max_gap"} <= set(row.failed) and "steering" not in row.failed, row


def test_the_hard_panels_are_the_tight_ones():
    # The physics criterion itself: the 40 mm cap is out of reach, the 400 mm saddle and twist are not.
    names = {p.name for p in FAMILY if hard(p)}
    assert "cap_r40" in names and "saddle_r400" not in names and "twist_r400" not in names


def test_cell_plan_reports_every_candidate_and_keeps_the_best(tmp_path, capsys):
    out = tmp_path / "plan"
    assert main(["plan", str(scenarios_path() / "family_twist_r400.toml"), "--out", str(out), "--json"]) == 0
    report = json.loads((out / "quality.json").read_text())
    choice = report["strategy"]
    assert choice["requested"] == "auto" and report["pattern"] in (choice["chosen"], "parallel")
    cands = choice["candidates"]
    assert [c["strategy"] for c in cands] == ["plane_cut", "geodesic", "parallel", "fixed_angle"]

    def key(c: dict) -> tuple:  # the documented score, from the reported figures
        return (not c["valid"], -round(10 * c["coverage_pct"]), round(c["gap_overlap_area_mm2"]), round(c["travel_mm"]))

    assert choice["chosen"] == min(cands, key=key)["strategy"]
    assert all(c["valid"] == (not c["failed_checks"]) for c in cands)
