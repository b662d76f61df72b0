"""Ply holes, the polar opening, a bowl's corner clearance, ply regions and the geodesic course count."""

from __future__ import annotations

import numpy as np
import pytest

from cell.errors import ConfigError
from cell.layup import paths, tows
from cell.layup.paths import Layup, layup_from_table
from cell.layup.plies import OPENING_VERTICES, PlyRules
from cell.layup.quality import process_checks, tow_quality
from cell.mandrels import Bowl, Plate
from cell.robots.afp_head import ROLLER_RADIUS

TOW = 6.35e-3
T = 8
#: 32 tows across: the 0 deg courses' tow j has its centre at y = (j + 1/2 - 16) TOW.
PLATE = Plate(length=0.2, width=32 * TOW, thickness=0.01)
A = 4 * TOW  # the hole's half height: tows 12 to 19 run through it whole, 11 and 20 pass beside it
B = 0.03  # its half length along x [m]
HOLE = np.array([[-B, -A], [B, -A], [B, A], [-B, A]])


def test_tows_through_a_square_hole_are_cut_at_its_edges() -> None:
    rules = PlyRules(holes=(HOLE,), min_cut_length=0.0, min_gap_length=0.0, overtravel=0.0)
    path, report = tows.plan_tows(PLATE, Layup(tow_width=TOW, tows=T, plies=(0.0,), rules=(rules,)))
    o = tows.offsets(T, TOW)
    inner: dict[int, list[tuple[str, float]]] = {}
    for e in report.events:
        sel = np.flatnonzero(path.course == e.course)
        i = sel[np.flatnonzero(np.abs(path.arc_length[sel] - e.arc) < 1e-12)[0]]
        c = path.points[i] + o[e.tow] * path.e3[i]
        if abs(c[0]) < 0.09:  # not at the plate's ends
            inner.setdefault(round(c[1] / TOW - 0.5 + 16), []).append((e.kind, float(c[0])))
    assert sorted(inner) == list(range(12, 20))  # exactly the tows that run through the hole
    for events in inner.values():
        kinds = dict(events)
        np.testing.assert_allclose(kinds["cut"], -B, atol=1e-9)  # square cuts on the hole's edges
        np.testing.assert_allclose(kinds["add"], B, atol=1e-9)


def test_a_polar_opening_and_a_band_take_their_analytic_areas() -> None:
    square = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
    rho, (a, b) = 0.02, (0.05, 0.07)
    rules = PlyRules(boundary=square, polar_opening=rho, bands=((a, b),))
    poly = rules.polygon()
    assert poly is not None
    # The circles are inscribed polygons of OPENING_VERTICES: their area is pi r^2 sin(2 pi / N) / (2 pi / N).
    k = np.sin(2 * np.pi / OPENING_VERTICES) / (2 * np.pi / OPENING_VERTICES)
    expected = 0.04 - k * np.pi * (rho**2 + b**2 - a**2)
    assert poly.area == pytest.approx(expected, rel=1e-12)
    xy = np.array([[0.0, 0.0], [0.03, 0.0], [0.0, 0.06], [0.08, 0.0]])
    np.testing.assert_array_equal(rules.inside(xy), [False, True, False, True])
    # Without a boundary: the whole surface less the opening.
    assert not PlyRules(polar_opening=rho).inside(np.zeros((1, 2)))[0]
    assert PlyRules().polygon() is None and PlyRules().rings() is None


def test_the_corner_band_keeps_the_roller_clear_of_flange_and_dome() -> None:
    bowl, ot = Bowl(radius=0.05, flange_width=0.04), 0.005
    inner, outer = paths.corner_band(bowl, ot)
    r, big = ROLLER_RADIUS, bowl.radius
    # On the flange, at the ply's edge less the overtravel, the roller touches the sphere: its axis, r above
    # the flange, stands R + r from the sphere's centre (the flange's plane holds that centre).
    assert np.hypot(outer - ot, r) == pytest.approx(big + r, rel=1e-12)
    # On the dome, the overtravel (along the meridian) before the ply's edge, the roller touches the flange:
    # its axis, R + r out along the normal, stands r above the flange's plane.
    theta = np.arcsin(inner / big) + ot / big
    assert (big + r) * np.cos(theta) == pytest.approx(r, rel=1e-12)
    assert big * np.sin(theta) < big < outer < bowl.outer_radius


def test_corner_clearance_and_rim_trim_are_bands_of_every_ply() -> None:
    bowl = Bowl(radius=0.05, flange_width=0.04)
    layup = Layup(tow_width=3.175e-3, tows=1, pattern="geodesic", corner_clearance=True, rim_trim=0.002)
    rules = paths.plan(bowl, layup).rules
    assert rules[0].bands == (paths.corner_band(bowl, rules[0].overtravel), (0.088, 0.18))


def test_regions_split_a_bowl_program_between_plies() -> None:
    bowl = Bowl(radius=0.05, flange_width=0.04)
    table = {
        "tow_width_mm": 3.175,
        "tows": 1,
        "pattern": "geodesic",
        "ply": [{"angle_deg": 0, "region": "dome"}, {"angle_deg": 0, "region": "flange"}],
    }
    path = paths.plan(bowl, layup_from_table(table, "s.toml"))
    on_flange = np.abs(path.points[:, 2] - bowl.thickness) < 1e-9
    assert path.ply[~on_flange].min() == 0 and path.ply[~on_flange].max() == 0  # the dome: ply 0 alone
    assert set(path.ply[on_flange]) == {1}  # the flange: ply 1 alone
    full = paths.plan(bowl, Layup(tow_width=3.175e-3, tows=1, pattern="geodesic"))
    assert full.n_courses == path.n_courses  # the same courses, split


@pytest.mark.parametrize("least", [1, 15, 16, 17, 33.5, 98.96, 129, 1000, 4097])
def test_the_geodesic_course_count_gives_every_course_equidistant_neighbours(least: float) -> None:
    n = paths.course_count(least)
    odd = n // (n & -n)
    assert least <= n <= max(least * 9 / 8, least + 1) and odd <= paths.MAX_ODD_FACTOR
    top = (n & -n).bit_length() - 1  # ranks below this have their neighbours 2^rank away on both sides
    ranks = [paths._rank(i, n) for i in range(n)]
    for i in range(1, n):
        if ranks[i] < top:
            left = next(j for j in range(i - 1, -1, -1) if ranks[j] > ranks[i])
            right = next((j for j in range(i + 1, n) if ranks[j] > ranks[i]), n)
            assert i - left == right - i == 2 ** ranks[i]


@pytest.mark.parametrize(
    ("key", "value"),
    [("polar_opening_radius_mm", -1), ("region", "lid"), ("boundary_holes_mm", [[0, 0], [1, 1]])],
)
def test_bad_opening_keys_are_named(key: str, value: object) -> None:
    with pytest.raises(ConfigError) as err:
        layup_from_table({key: value}, "s.toml")
    assert err.value.file == "s.toml" and key in str(err.value.key)


def test_rules_round_trip_through_their_dict() -> None:
    rules = PlyRules(holes=(HOLE,), polar_opening=0.02, bands=((0.05, 0.07),), region="dome")
    back = PlyRules.from_dict(rules.as_dict())
    np.testing.assert_array_equal(back.holes[0], HOLE)
    assert (back.polar_opening, back.bands, back.region) == (0.02, ((0.05, 0.07),), "dome")


def test_a_ply_whose_every_piece_is_too_short_is_judged_all_gap() -> None:
    square = np.array([[-0.005, -0.005], [0.005, -0.005], [0.005, 0.005], [-0.005, 0.005]])
    rules = (PlyRules(), PlyRules(boundary=square, min_cut_length=0.02))  # 10 mm pieces: none is laid
    path, report = tows.plan_tows(PLATE, Layup(tow_width=TOW, tows=T, plies=(0.0, 0.0), rules=rules))
    assert set(path.ply) == {0} and report.short_pieces
    tq = tow_quality(PLATE, path, report)
    (empty,) = [q for q in tq.plies if q.ply == 1]
    # The 10 mm square, as its samples (every quarter tow width, 1.6 mm) count it.
    assert empty.coverage == 0.0 and empty.area == pytest.approx(1e-4, rel=0.15)
    assert tq.coverage == 0.0
    (coverage,) = [c for c in process_checks(tq, path.rules, min_coverage=0.99) if c.name == "coverage"]
    assert not coverage.ok


def test_each_ply_is_laid_at_its_own_work_azimuth() -> None:
    bowl = Bowl(radius=0.05, flange_width=0.04)
    table = {
        "tow_width_mm": 3.175,
        "tows": 1,
        "pattern": "geodesic",
        "work_azimuth_deg": -80,
        "ply": [{"angle_deg": 0, "region": "dome"}, {"angle_deg": 0, "region": "flange", "work_azimuth_deg": 0}],
    }
    path = paths.plan(bowl, layup_from_table(table, "s.toml"))
    for ply, azimuth in ((0, -80.0), (1, 0.0)):
        starts = [s[0] for s in path.courses() if path.ply[s[0]] == ply]
        phi = np.arctan2(path.points[starts, 1], path.points[starts, 0])  # each course's own azimuth
        # The stage turns each course to the ply's work azimuth: stage angle + azimuth of the course.
        laid = np.angle(np.exp(1j * (path.stage_angle[starts] + phi)))
        np.testing.assert_allclose(laid, np.radians(azimuth), atol=1e-9)
