"""The bowl's "geodesic" pattern: meridian dome courses (facts of the sphere, not outputs of the code)."""

from __future__ import annotations

import numpy as np
import pytest

from cell.layup import paths
from cell.mandrels import Bowl

BOWL = Bowl(radius=0.05, flange_width=0.04, thickness=0.01)


def _layup(**kw: object) -> paths.Layup:
    base: dict = {"tow_width": 3.175e-3, "tows": 3, "pattern": "geodesic", "drop_tows": True}
    return paths.Layup(**{**base, **kw})


@pytest.fixture(scope="module")
def program() -> paths.ToolPath:
    return paths.plan(BOWL, _layup())


def _dome_courses(path: paths.ToolPath) -> list[np.ndarray]:
    """The dome's courses (laid before the flange's radial ones, which lie in the flange's plane)."""
    return [s for s in path.courses() if path.points[s, 2].max() > BOWL.thickness + 1e-6]


def test_meridian_centrelines_are_great_circles_so_geodesics(program):
    r = BOWL.radius
    domes = _dome_courses(program)
    # One 1/8 in tow per course abut at the seam: at least 2 pi R / w of them, rounded up to m 2^k, m odd <= 15.
    assert len(domes) == paths.course_count(2 * np.pi * r / 3.175e-3) == 13 * 2**3
    for sel in domes:
        p = program.points[sel] - BOWL.centre
        assert np.allclose(np.linalg.norm(p, axis=1), r, atol=1e-12)
        # Every point lies in one plane through the sphere's centre: a great circle, geodesic curvature 0.
        normal = np.cross(p[0], p[len(p) // 2])
        normal /= np.linalg.norm(normal)
        assert np.abs(p @ normal).max() < 1e-12
        # The planner's own estimate agrees: a chord-based turning angle of exact points is round-off only.
        # 1e-6 1/m (a radius of 1000 km) is the threshold `quality` treats as straight; the round-off of
        # 1e-16 m positions over 5 mm spacing is ~1e-10 1/m.
        kappa = paths._geodesic_curvature(program.points[sel], program.e1[sel], program.e3[sel])  # noqa: SLF001
        assert np.abs(kappa).max() < 1e-6


def test_courses_run_from_the_seam_to_the_pole_indexed_by_one_pitch(program):
    domes = _dome_courses(program)
    n = len(domes)
    phi = np.array([np.arctan2(*(program.points[s[0], 1::-1] - BOWL.centre[1::-1])) for s in domes])
    pitch = np.diff(np.unwrap(phi))
    assert np.allclose(pitch, 2 * np.pi / n, atol=1e-12)
    # The stage turns the course to its +x: stage angle = -azimuth, constant along the course (ARM).
    for s, a in zip(domes, phi, strict=True):
        assert np.allclose(np.mod(program.stage_angle[s] + a + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-9)
        assert np.all(program.motion[s] == paths.Motion.ARM)
    top = program.points[domes[0][-1]] - BOWL.centre
    # Course 0 runs half its width on past the pole: its end covers the pole.
    assert np.arctan2(np.hypot(*top[:2]), top[2]) == pytest.approx(0.5 * 3.175e-3 / BOWL.radius, abs=1e-12)


def test_ranks_nest_each_course_between_two_of_higher_rank(program):
    rows = {row[0]: row for row in program.notes["convergence"]}
    for cid, rank, left, right in rows.values():
        for j in (left, right):
            assert j not in rows or rows[j][1] > rank  # course 0 (not listed) has the top rank


@pytest.mark.parametrize("radius_mm", [50.0, 100.0, 400.0])
def test_meridian_width_keeps_the_tows_within_steering_and_roller_limits(radius_mm):
    r = radius_mm * 1e-3
    for tows in (1, 3, 5, 7):
        lay = _layup(tows=tows)
        width = paths.meridian_width(r, lay)
        n = round(width / lay.tow_width)
        assert n % 2 == tows % 2 or n == 0  # the central tows
        if n:
            edge = 0.5 * width  # a tow edge at o from a great circle: a small circle of geodesic radius R / tan(o / R)
            assert r / np.tan(edge / r) >= lay.min_steering_radius
            assert np.hypot(r, edge) - r <= lay.roller_compliance
        if n < tows:  # the next pair of tows out would break a limit
            edge = 0.5 * width + lay.tow_width
            assert r / np.tan(edge / r) < lay.min_steering_radius or np.hypot(r, edge) - r > lay.roller_compliance
    assert paths.meridian_width(r, _layup(tows=8, drop_tows=False)) == pytest.approx(8 * 3.175e-3)
