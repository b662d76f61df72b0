"""`checks.site_standoff`: where the roller's contact site stands when its rigid segment rests on the part,
and the centre's contact and tracking errors measured from there.

The mandrel is a stand-in, a cylinder z = ±y² / (2 R) about x (to second order), so that the geometry of
the check is tested alone."""

from __future__ import annotations

import numpy as np
import pytest

from cell.mandrels.base import SurfaceQuery
from cell.sim import checks, roller

#: A tool pressing straight down at the origin: x_tool along the course (+x), y_tool the roller axis (-y).
DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
RADIUS = 0.29


class Trough:
    """z = sign * y² / (2 R): curved up across the roller (a valley, concave) for sign +1, down for -1."""

    layup_patches = (0,)

    def __init__(self, sign: float) -> None:
        self.sign = sign

    def query(self, points, signed=True, patches=None) -> SurfaceQuery:
        x, y, z = points.T
        n = np.column_stack([np.zeros(len(points)), -self.sign * y / RADIUS, np.ones(len(points))])
        norm = np.linalg.norm(n, axis=1)
        height = z - self.sign * y**2 / (2 * RADIUS)
        return SurfaceQuery(points, n / norm[:, None], height / norm, np.zeros(len(points), int))


def _pose() -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = DOWN
    return pose[None]


@pytest.mark.parametrize("segments", [4, 3])
def test_the_site_stands_off_by_the_parts_rise_across_its_segment(segments) -> None:
    seg = roller.segmented_roller(0.0254, segments, 0.015, 50.0)
    half = 0.5 * (seg.width / segments - roller.SEGMENT_GAP)
    # Even count: the site is the middle segment's inner end, which rests on the valley at its outer end.
    reach = seg.centres()[segments // 2] + half
    lift = checks.site_standoff(Trough(1.0), _pose(), seg)[0]
    assert lift == pytest.approx(reach**2 / (2 * RADIUS), rel=1e-3)  # 0.067 mm at 4 x 6.35 mm
    # On a ridge the segment rests on its inner end (or its middle): the site touches.
    assert checks.site_standoff(Trough(-1.0), _pose(), seg)[0] == pytest.approx(0.0, abs=1e-12)


def test_the_centres_errors_are_measured_from_the_resting_segment() -> None:
    seg = roller.segmented_roller(0.0254, 4, 0.015, 50.0)
    lift = checks.site_standoff(Trough(1.0), _pose(), seg)[0]
    tool = _pose()
    tool[0, 2, 3] = lift  # the site where the resting segment holds it
    geo = checks.geometric(Trough(1.0), tool, _pose(), seg)
    assert geo.contact_error_mm[0] == pytest.approx(0.0, abs=1e-9)
    assert geo.tracking_error_mm[0] == pytest.approx(0.0, abs=1e-9)
    # Without the segments the same pose reads the standoff as an error in both.
    plain = checks.geometric(Trough(1.0), tool, _pose())
    assert plain.contact_error_mm[0] == pytest.approx(1e3 * lift, rel=1e-9)
    assert plain.tracking_error_mm[0] == pytest.approx(1e3 * lift, rel=1e-9)
    # A real error stays one: 0.05 mm sideways.
    tool[0, 1, 3] = 5e-5
    assert checks.geometric(Trough(1.0), tool, _pose(), seg).tracking_error_mm[0] == pytest.approx(0.05, rel=1e-6)
