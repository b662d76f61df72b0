"""Per-tow quality: steering at the inner tow edge, the roller gap on a sphere, gaps between neighbours only."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cell.layup import tows
from cell.layup.paths import Layup, ToolPath
from cell.layup.plies import PlyRules
from cell.layup.quality import edge_radii, roller_gaps, sheet, tow_quality
from cell.mandrels import Bowl, Plate
from cell.resources import scenarios_path
from cell.study import scenario

TOW, T = 6.35e-3, 8
W = T * TOW


def _circle(r: float, plate: Plate, limit: float) -> ToolPath:
    """A circle course of radius r on the plate's top, e3 (= e2 x e1) towards the centre."""
    phi = np.linspace(0, 2 * np.pi, 721)
    pts = np.column_stack([r * np.cos(phi), r * np.sin(phi), np.full_like(phi, plate.thickness)])
    e1 = np.column_stack([-np.sin(phi), np.cos(phi), 0 * phi])
    e2 = np.broadcast_to([0.0, 0.0, 1.0], e1.shape)
    z = np.zeros(len(phi), np.int64)
    frames = np.stack([e1, e2, np.cross(e2, e1)], axis=2)
    return ToolPath(pts, frames, r * phi, z, z, -phi, z, e1, T, TOW, (0.0,), "hoop", limit)


def test_circle_course_steering_is_judged_at_the_inner_tow_edge() -> None:
    plate, r = Plate(length=0.4, width=0.4, thickness=0.01), 0.1
    radius = edge_radii(plate, _circle(r, plate, 1.35))
    # Tow T-1 is the inner one: its centreline runs at r - (W - w) / 2 and its inner edge at r - W / 2,
    # which is the radius the limit applies to; the outer tow's inner edge is at r + W / 2 - w.
    np.testing.assert_allclose(radius[:, -1], r - W / 2, rtol=1e-4)
    np.testing.assert_allclose(radius[:, 0], r + W / 2 - TOW, rtol=1e-4)
    np.testing.assert_allclose(
        np.linalg.norm(tows.centrelines(plate, _circle(r, plate, 1.35))[:, -1, :2], axis=1),
        r - (W - TOW) / 2,
        atol=1e-12,
    )
    # Below the limit it is flagged at every laid point of every tow; above it, nowhere.
    tight = tow_quality(plate, _circle(r, plate, r - W / 2 + 1e-3), spacing=TOW)
    assert tight.steering_violations == 721 and tight.steering_at.tow == T - 1
    np.testing.assert_allclose(tight.min_steering_radius, r - W / 2, rtol=1e-4)
    loose = tow_quality(plate, _circle(r, plate, r - W / 2 - 1e-3), spacing=TOW)
    assert loose.steering_violations == 0


def test_roller_edge_gap_on_a_sphere_is_the_analytic_one() -> None:
    bowl = Bowl(radius=0.05, flange_width=0.04, thickness=0.01)
    path = tows.plan(bowl, Layup(tow_width=TOW, tows=T, pattern="hoop"))
    dome = np.flatnonzero(np.abs(np.linalg.norm(path.points - [0, 0, bowl.thickness], axis=1) - bowl.radius) < 1e-9)
    dome = dome[path.points[dome, 2] > bowl.thickness + W]  # the roller line clear of the flange
    gaps = roller_gaps(bowl, path)[dome]
    v = (np.arange(2 * T + 1) - T) * TOW / 2
    # The roller line is tangent at the contact point: at offset v it stands sqrt(R^2 + v^2) - R off.
    np.testing.assert_allclose(gaps, np.sqrt(bowl.radius**2 + v**2) - bowl.radius + 0 * gaps, atol=1e-9)
    np.testing.assert_allclose(gaps[:, 0], np.hypot(0.05, W / 2) - 0.05, atol=1e-9)  # 6.08 mm at 50.8 mm


def test_bowl_gaps_are_only_between_neighbours() -> None:
    # The bundled bowl used to report a 22.4 mm gap with no gap area: the neighbour search paired the flange
    # hoop with the dome top. A gap of width g holds a disk of diameter g, so pi g^2 / 4 <= its area.
    sc = scenario.load(scenarios_path() / "bowl_paper.toml")
    layup = replace(sc.layup, tows=8, tow_width=TOW, pattern="hoop", drop_tows=False)  # the layup of issue 13
    path, report = tows.plan_tows(sc.mandrel, layup)
    spacing = TOW / 2
    q = tow_quality(sc.mandrel, path, report, spacing=spacing)
    assert q.max_gap < 22.4e-3 / 2
    assert np.pi * (q.max_gap - 2 * spacing) ** 2 / 4 <= q.gap_area
    # Adjacent dome circles one course width apart along the meridian leave no gap between them: every
    # gap sample lies at the flange's outer rim (its tows cut at the 50 % rule) or at the pole.
    sh = sheet(sc.mandrel, path, tows.centrelines(sc.mandrel, path), spacing)
    gap = sh.inside & (sh.layers == 0)
    rho = np.linalg.norm(sh.samples[gap, :2], axis=1)
    at_rim = rho > sc.mandrel.outer_radius - TOW / 2 - spacing
    near_pole = sh.samples[gap, 2] > sc.mandrel.thickness + sc.mandrel.radius * np.cos(W / sc.mandrel.radius)
    assert np.all(at_rim | near_pole)


def test_planner_drops_the_tows_past_the_limits_and_says_so() -> None:
    # Hoops on a R = 50 mm dome: the roller stands 6.1 mm off at the course edges and the inner tow edges
    # steer at a few centimetres. Laid anyway, both show; dropped, no laid tow is past either limit.
    bowl = Bowl(radius=0.05, flange_width=0.04, thickness=0.01)
    layup = Layup(tow_width=TOW, tows=T, pattern="hoop", min_steering_radius=0.2, roller_compliance=1e-3)
    laid = tow_quality(bowl, tows.plan(bowl, replace(layup, drop_tows=False)), spacing=TOW)
    assert laid.steering_violations > 0 and laid.roller_violations > 0
    assert laid.max_roller_gap > 6e-3
    path, report = tows.plan_tows(bowl, layup)
    q = tow_quality(bowl, path, report, roller_compliance=1e-3, spacing=TOW)
    assert q.steering_violations == 0 and q.roller_violations == 0
    assert q.max_roller_gap <= 1e-3 and q.min_steering_radius >= 0.2
    reasons = {d["decision"] for d in report.decisions}
    assert any("steering" in r for r in reasons) and any("roller" in r for r in reasons)
    assert q.coverage < laid.coverage  # the price: the dropped tows leave gaps, which the verdict sees


def test_the_summary_hands_the_defect_maps_the_sheet_they_would_measure(tmp_path: Path) -> None:
    # `cell run` draws the defect maps from the sheet its tow quality measured (`TowQuality.sheet`), not
    # from a second measurement on the saved path: the two are the same numbers.
    plate = Plate(length=0.1, width=0.1, thickness=0.01)
    rule = PlyRules(boundary=np.array([[-0.03, -0.03], [0.03, -0.03], [0.0, 0.03]]), coverage_rule=0.0)
    path = tows.plan(plate, Layup(tow_width=TOW, tows=4, plies=(np.pi / 4,), rules=(rule,)))
    q = tow_quality(plate, path)
    saved = ToolPath.load(path.save(tmp_path / "path.npz"))
    again = sheet(plate, saved, tows.centrelines(plate, saved))
    assert q.sheet is not None
    for name in ("samples", "ply", "area", "inside", "layers", "strict", "spacing"):
        np.testing.assert_array_equal(getattr(q.sheet, name), getattr(again, name))
    # The sheet is what the coverage is measured on.
    inside = q.sheet.inside & (q.sheet.ply == 0)
    covered = q.sheet.area[inside & (q.sheet.layers > 0)].sum() / q.sheet.area[inside].sum()
    assert covered == pytest.approx(q.plies[0].coverage, rel=1e-12)
