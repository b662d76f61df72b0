"""`checks.across_width`: the roller's normal and contact errors under each laying segment, at its contacts.

The mandrel is a stand-in whose normal is a given function of the point, so that the geometry of the check is
tested alone."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cell.mandrels.base import SurfaceQuery
from cell.sim import checks

#: A tool pressing straight down: x_tool along the course (+x), y_tool the roller axis (-y), z_tool down.
DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
CENTRES = np.array([-0.015, -0.005, 0.005, 0.015])


class Twist:
    """z = x y / c: the outward normal (-y/c, -x/c, 1), normalized, and the height above it along the
    normal (to first order); the layup surface is all of it."""

    layup_patches = (0,)

    def __init__(self, c: float) -> None:
        self.c = c

    def query(self, points, signed=True, patches=None) -> SurfaceQuery:
        x, y, z = points.T
        n = np.column_stack([-y / self.c, -x / self.c, np.ones(len(points))])
        norm = np.linalg.norm(n, axis=1)
        return SurfaceQuery(points, n / norm[:, None], (z - x * y / self.c) / norm, np.zeros(len(points), int))


def _pose(rotation: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = rotation
    return pose[None]


def _check(mandrel, tool: np.ndarray, gaps: np.ndarray, laid: np.ndarray | None = None):
    """The check with the plan's pose DOWN at the origin, the simulated tool at ``tool``, and each segment's
    contact under its planned place, midway into the part by its penetration (an exact collision
    geometry)."""
    laid = np.ones((1, len(CENTRES)), bool) if laid is None else laid
    contact = (CENTRES[:, None] * DOWN[:, 1])[None].copy()
    contact[0, :, 2] = 0.5 * np.nan_to_num(gaps)
    return checks.across_width(mandrel, tool, _pose(DOWN), gaps[None], contact, laid)


def test_the_plan_executed_exactly_has_no_normal_error_even_where_the_part_turns_under_the_roller():
    # On a twist of c = 400 mm the part's lead under the outer segments is 2.1 deg: the plan's, not an error.
    twist = Twist(0.4)
    normal, contact = _check(twist, _pose(DOWN), np.array([-2e-6, -3e-6, -2e-6, -1e-6]))
    np.testing.assert_allclose(normal, 0.0, atol=1e-9)
    # The segments' surfaces lie their penetration inside the part: the contact distance [mm].
    np.testing.assert_allclose(contact, [[-0.002, -0.003, -0.002, -0.001]], rtol=1e-3)
    lead = np.degrees(np.arctan(0.015 / 0.4))
    assert lead > 2.0  # what a centre-line-only or absolute check would have flagged under the outer segment


@pytest.mark.parametrize("deg", [0.3, 2.0])
def test_a_tilted_tool_is_its_tilt_under_every_segment(deg):
    # On a flat part, a tool turned about any axis in the part's plane (a turn about the normal keeps it
    # normal) is that far off under every segment.
    tilt = Rotation.from_rotvec(np.radians(deg) * np.array([0.3, 0.8, 0.0]) / np.linalg.norm([0.3, 0.8]))
    normal, _ = _check(Twist(1e6), _pose(tilt.as_matrix() @ DOWN), np.full(4, -1e-6))
    np.testing.assert_allclose(normal, deg, atol=1e-9)


def test_a_tracking_error_reads_the_part_s_turn_between_the_touched_and_the_planned_point():
    # The tool 10 mm along the course from its plan on a 100 mm twist, level: under the outer segment the
    # part's normal at the touched point is turned from the one at the planned point by the twist.
    twist = Twist(0.1)
    tool = _pose(DOWN)
    tool[0, 0, 3] = 0.01
    contact = (CENTRES[:, None] * DOWN[:, 1])[None].copy()
    contact[0, :, 0] += 0.01
    normal, _ = checks.across_width(twist, tool, _pose(DOWN), np.full((1, 4), -1e-6), contact, np.ones((1, 4), bool))
    y = -CENTRES[3]
    a, b = np.array([-y / 0.1, -0.01 / 0.1, 1.0]), np.array([-y / 0.1, 0.0, 1.0])
    want = np.degrees(np.arccos(a @ b / np.linalg.norm(a) / np.linalg.norm(b)))
    assert normal[0, 3] == pytest.approx(want, rel=1e-9)
    assert normal[0, 3] != pytest.approx(normal[0, 2])  # it differs from segment to segment


def test_a_collision_geometry_above_the_part_reads_as_a_gap_over_the_true_surface():
    # A convex piece 0.17 mm above the true surface: the segment rests on it (2 um into it), and its
    # surface stands 0.168 mm above the part's.
    contact = (CENTRES[:, None] * DOWN[:, 1])[None].copy()
    contact[0, :, 2] = 0.17e-3 - 1e-6
    _, error = checks.across_width(
        Twist(1e6), _pose(DOWN), _pose(DOWN), np.full((1, 4), -2e-6), contact, np.ones((1, 4), bool)
    )
    np.testing.assert_allclose(error, 0.168, atol=1e-9)


def test_segments_that_lay_nothing_or_touch_nothing_are_not_judged():
    laid = np.array([[True, False, True, True]])
    normal, contact = _check(Twist(0.4), _pose(DOWN), np.array([-1e-6, -1e-6, np.nan, -1e-6]), laid)
    assert np.isfinite(contact[0, [0, 3]]).all() and np.isnan(contact[0, 1:3]).all()
    assert np.isnan(normal[0, 1:3]).all()
