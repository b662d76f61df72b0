"""Course strategies (cell/layup/strategies.py): facts each one must satisfy on surfaces whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from cell.errors import ConfigError
from cell.layup import choose, paths, strategies, tows
from cell.layup.choose import Score
from cell.layup.quality import tow_quality
from cell.mandrels import Bowl, Plate

PLATE = Plate(length=0.04, width=0.03, thickness=0.01)
W = 2 * 6.35e-3


def _surface(mandrel, max_tilt=np.radians(60.0)):
    return strategies.layup_surface(mandrel, max_tilt)


def test_the_plate_triangulation_is_its_top_face():
    s = _surface(PLATE)
    assert np.allclose(s.vertices[:, 2], PLATE.thickness, atol=1e-12)
    assert np.allclose(s.normals, [0, 0, 1])
    assert np.ptp(s.vertices[:, 0]) == pytest.approx(PLATE.length) and np.ptp(s.vertices[:, 1]) == pytest.approx(
        PLATE.width
    )
    edges = np.linalg.norm(s.vertices[s.faces] - np.roll(s.vertices[s.faces], 1, axis=1), axis=2)
    assert edges.max() <= strategies.RESOLUTION + 1e-12


def test_signed_distance_on_a_plane_is_the_flat_offset():
    # The signed heat method is exact on a plane: distance from the reference course y = centre along +x.
    s = _surface(PLATE)
    phi = strategies.signed_distance(s, np.array([1.0, 0.0, 0.0]))
    y0 = s.vertices[s.centre, 1]
    assert np.abs(phi - (s.vertices[:, 1] - y0)).max() < 1e-9


@pytest.mark.parametrize("strategy", ["parallel", "geodesic", "fixed_angle"])
@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 90.0])
def test_on_a_plane_every_strategy_lays_straight_courses_one_width_apart(strategy, angle_deg):
    a = np.radians(angle_deg)
    d = np.array([np.cos(a), np.sin(a), 0.0])
    e3 = np.array([-np.sin(a), np.cos(a), 0.0])
    got = strategies.courses(strategy, _surface(PLATE), a, W)
    assert got.lines
    offsets = []
    for line, nominal in zip(got.lines, got.nominal, strict=True):
        across = line @ e3
        assert np.ptp(across) < 1e-4  # straight, along d (to 0.1 mm at the boundary: its bisection)
        assert (line[-1] - line[0]) @ d > 0  # oriented along the ply
        assert np.abs(nominal @ d - 1).max() < 1e-3  # to 2.6 deg at the boundary (fixed_angle)
        offsets.append(across.mean())
    gaps = np.diff(np.unique(np.round(offsets, 9)))
    # One course width apart; the last may stand closer, on the far edge, to cover the rest.
    assert np.allclose(gaps[:-1], W, atol=1e-6) and 0 < gaps[-1] <= W + 1e-6


def test_the_transported_direction_on_a_plane_is_constant():
    s = _surface(PLATE)
    field = strategies.transported_direction(s, np.radians(30.0))
    err = np.degrees(np.arccos(np.clip(field @ [np.cos(np.radians(30.0)), np.sin(np.radians(30.0)), 0.0], -1, 1)))
    inner = (np.abs(s.vertices[:, 0]) < PLATE.length / 2 - 2e-3) & (np.abs(s.vertices[:, 1]) < PLATE.width / 2 - 2e-3)
    assert err[inner].max() < 1e-3
    # On the boundary the field is its neighbours' mean (geodesic-central rescales angles there): a few deg.
    assert err.max() < 3.0


def test_the_tow_planner_takes_every_strategy_alike():
    # On a plane every strategy's courses cover the plate, and the tow planner lays all of it.
    for s in strategies.STRATEGIES:
        path, report = tows.plan_tows(PLATE, paths.Layup(tows=2, plies=(0.0,), strategy=s))
        assert path.tow_on is not None and path.tow_on.shape == (len(path.points), 2)
        if s != "plane_cut":  # the plane cut from the edge leaves the far edge's remainder bare
            assert tow_quality(PLATE, path, report).coverage > 0.999, s


def test_an_unknown_strategy_is_refused_with_its_key():
    with pytest.raises(ConfigError) as e:
        paths.layup_from_table({"strategy": "spiral"}, "s.toml")
    assert e.value.key == "layup.strategy" and "geodesic" in str(e.value)


def test_auto_plans_only_the_plane_cut_where_the_others_cannot_differ():
    layup = paths.Layup()
    assert choose.applicable(PLATE, layup) == ("plane_cut",)
    assert choose.applicable(Bowl(), layup) == ("plane_cut",)
    assert choose.applicable(PLATE, paths.Layup(strategy="geodesic")) == ("geodesic",)


def test_the_score_is_validity_then_coverage_then_gaps_then_travel():
    base = {"strategy": "x", "failed": (), "coverage": 0.995, "gap_overlap_area": 1e-5, "travel": 1.0, "courses": 3}
    good = Score(**base)
    assert good.key() < Score(**{**base, "failed": ("steering",), "coverage": 1.0}).key()
    assert good.key() < Score(**{**base, "coverage": 0.99}).key()
    assert good.key() < Score(**{**base, "gap_overlap_area": 2e-5}).key()
    assert good.key() < Score(**{**base, "travel": 1.1}).key()
    assert good.key() == Score(**{**base, "coverage": 0.99504}).key()  # to 0.1 %: a tie keeps the earlier
