"""`checks.across_width`: the roller's normal and contact errors under each laying segment, at its contacts.

The mandrel is a stand-in whose normal at every point is given, so that the geometry of the check is tested
alone."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cell.mandrels.base import SurfaceQuery
from cell.sim import checks

#: A tool pressing straight down: x_tool along the course (+x), y_tool the roller axis (-y), z_tool down.
DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


class Given:
    """A mandrel whose outward normal at the i-th contact point (x = i) is ``normals[i]``."""

    layup_patches = (0,)

    def __init__(self, normals: np.ndarray) -> None:
        self.normals = normals

    def query(self, points, signed=True, patches=None) -> SurfaceQuery:
        i = np.round(points[:, 0]).astype(int)
        return SurfaceQuery(points, self.normals[i], np.zeros(len(i)), np.zeros(len(i), int))


def _check(normals: np.ndarray, gaps: np.ndarray, laid: np.ndarray | None = None):
    n = len(gaps)
    laid = np.ones((1, n), bool) if laid is None else laid
    tool = np.eye(4)
    tool[:3, :3] = DOWN
    points = np.zeros((1, n, 3))
    points[0, :, 0] = np.arange(n)
    return checks.across_width(Given(normals), tool[None], gaps[None], points, laid)  # type: ignore[arg-type]


def test_a_flat_part_under_every_segment_has_no_normal_error_and_reads_the_penetration():
    normal, contact = _check(np.tile([0.0, 0.0, 1.0], (4, 1)), np.array([-2e-6, -3e-6, -2e-6, -1e-6]))
    np.testing.assert_allclose(normal, 0.0, atol=1e-12)
    np.testing.assert_allclose(contact, [[-0.002, -0.003, -0.002, -0.001]])


@pytest.mark.parametrize("deg", [0.3, 2.0, 20.0])
def test_the_tilt_about_the_roller_axis_is_the_normal_error_and_the_tilt_across_it_is_not(deg):
    # The part's normal turned about the roller axis (lead/lag: the head's orientation must correct it),
    # and about the course (across the width: the segments take it up by deflecting).
    up = np.array([0.0, 0.0, 1.0])
    lead = Rotation.from_rotvec(np.radians(deg) * DOWN[:, 1]).apply(up)
    across = Rotation.from_rotvec(np.radians(deg) * DOWN[:, 0]).apply(up)
    both = Rotation.from_rotvec(np.radians(deg) * DOWN[:, 0]).apply(lead)
    normal, _ = _check(np.stack([lead, across, both]), np.full(3, -1e-6))
    assert normal[0, 0] == pytest.approx(deg, abs=1e-9)
    assert normal[0, 1] == pytest.approx(0.0, abs=1e-9)
    # Turned across as well: the angle of the normal's projection on the plane normal to the roller axis,
    # tan = lead / down = sin d / cos^2 d.
    d = np.radians(deg)
    want = np.degrees(np.arctan2(np.sin(d), np.cos(d) ** 2))
    assert normal[0, 2] == pytest.approx(want, abs=1e-9)


def test_a_segment_end_against_a_wall_is_the_whole_angle():
    # A contact normal along the roller axis (the segment's end on a wall) is 90 deg off z_tool, not 0.
    normal, _ = _check(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), np.array([-1e-6, -1e-6]))
    assert normal[0, 0] == pytest.approx(90.0) and normal[0, 1] == pytest.approx(0.0, abs=1e-9)


def test_segments_that_lay_nothing_or_touch_nothing_are_not_judged():
    laid = np.array([[True, False, True]])
    normal, contact = _check(np.tile([0.0, 0.0, 1.0], (3, 1)), np.array([-1e-6, -1e-6, np.nan]), laid)
    assert np.isfinite(contact[0, 0]) and np.isnan(contact[0, 1:]).all() and np.isnan(normal[0, 1:]).all()
