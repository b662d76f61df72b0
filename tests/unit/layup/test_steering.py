"""One steering evaluation (issue 14): the tow planner's drops and the quality's count judge the same curvature.

The tow planner inserts a point at every add and cut, so its program is sampled differently from the
courses it planned on; `cell.layup.conformity.laid_edge_radii` is the one evaluation both use, and the
planner checks its own program with it. On analytic tows (circles on a plane, tows beside a great circle
on a sphere) the planner's figure, the program's and the analytic geodesic radius are the same.
"""

from __future__ import annotations

import numpy as np
import pytest

from cell.layup import conformity, tows
from cell.layup.paths import ToolPath
from cell.layup.plies import PlyRules
from cell.layup.quality import tow_quality
from cell.mandrels import Bowl, Plate

TOW, T = 6.35e-3, 4
W = T * TOW
#: Offsets of the tow edges from the course centre [m], edge 0 at -W / 2.
EDGES = (np.arange(T + 1) - T / 2) * TOW


def _rules(half: float) -> tuple[PlyRules, ...]:
    """A square part of half side ``half`` [m]: it cuts every tow of the courses below mid-course."""
    square = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    return (PlyRules(boundary=square, coverage_rule=0.5, min_cut_length=0.0, min_gap_length=0.0, overtravel=0.0),)


def _course(points: np.ndarray, e1: np.ndarray, e2: np.ndarray, limit: float, half: float) -> ToolPath:
    z = np.zeros(len(points), np.int64)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    frames = np.stack([e1, e2, np.cross(e2, e1)], axis=2)
    return ToolPath(points, frames, arc, z, z, 0 * arc, z, e1, T, TOW, (0.0,), "parallel", limit, rules=_rules(half))


def _agree(mandrel, course: ToolPath, analytic: np.ndarray) -> ToolPath:
    """Lay ``course`` out; check the planner's, the program's and the quality's radii against ``analytic``
    (T,) [m], the tows' inner-edge radii; return the program."""
    planned = conformity.edge_radii(mandrel, course)
    program, _ = tows.layout(mandrel, course, steer=True)
    laid = conformity.laid_edge_radii(mandrel, program)
    on = conformity.laid_points(program)
    inserted = ~np.isin(program.arc_length, course.arc_length)  # the adds and cuts (the course starts at 0)
    assert inserted.any() and on.any()  # the boundary cuts the tows: the program is sampled differently
    np.testing.assert_allclose(planned[1:-1], np.broadcast_to(analytic, planned[1:-1].shape), rtol=1e-3)
    k = np.nonzero(on)[1]
    np.testing.assert_allclose(laid[on], analytic[k], rtol=1e-3)
    q = tow_quality(mandrel, program, spacing=TOW)
    assert q.min_steering_radius == pytest.approx(float(laid.min()), rel=1e-12)
    assert q.steering_violations == int(np.sum(laid < course.min_steering_radius)) == 0
    return program


@pytest.mark.parametrize("n", [73, 361])  # the estimator is exact for circles whatever the spacing
def test_a_circle_on_a_plane_steers_alike_in_planner_and_quality(n: int) -> None:
    plate, r = Plate(length=0.4, width=0.4, thickness=0.01), 0.1
    phi = np.linspace(0, np.pi, n)
    pts = np.column_stack([r * np.cos(phi), r * np.sin(phi), np.full(n, plate.thickness)])
    e1 = np.column_stack([-np.sin(phi), np.cos(phi), 0 * phi])
    e2 = np.broadcast_to([0.0, 0.0, 1.0], e1.shape)
    # e3 = e2 x e1 points to the centre: tow k's inner edge is its +e3 one, at r - EDGES[k + 1].
    analytic = r - EDGES[1:]
    program = _agree(plate, _course(pts, e1, e2, 0.9 * analytic.min(), half=0.08), analytic)
    assert program.n_courses == 1


def test_tows_beside_a_great_circle_on_a_sphere_steer_at_the_analytic_radius() -> None:
    bowl = Bowl(radius=0.05, flange_width=0.04, thickness=0.01)
    big = bowl.radius
    theta = np.linspace(-1.2, 1.2, 241)  # a meridian over the dome (polar angle), clear of the flange
    centre = np.array([0.0, 0.0, bowl.thickness])
    n = np.column_stack([np.sin(theta), 0 * theta, np.cos(theta)])
    pts = centre + big * n
    e1 = np.column_stack([np.cos(theta), 0 * theta, -np.sin(theta)])
    # An edge at o along the surface from a great circle is a small circle of geodesic radius R / tan(o / R);
    # a tow's tighter edge is its farther one.
    far = np.maximum(np.abs(EDGES[:-1]), np.abs(EDGES[1:]))
    analytic = big / np.tan(far / big)
    _agree(bowl, _course(pts, e1, n, 0.9 * analytic.min(), half=0.03), analytic)
