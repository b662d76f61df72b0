"""Course strategies (cell/layup/strategies.py): facts each one must satisfy on surfaces whose answer is known."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import trimesh

from cell.errors import ConfigError
from cell.layup import choose, paths, strategies, tows
from cell.layup.choose import Score
from cell.layup.paths import Layup
from cell.layup.quality import tow_quality
from cell.mandrels import Bowl, MeshMandrel, Plate
from cell.mandrels.family import Panel
from cell.mandrels.meshing import height_field_solid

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


@pytest.fixture(scope="module")
def small_panel(tmp_path_factory):
    """A 20 mm saddle panel (R = 150 mm) as a mesh mandrel, written as an STL in mm."""
    mesh = Panel("saddle", 0.15, span=0.02, length=0.02, edge=0.01).mesh()
    mesh.apply_scale(1e3)
    path = tmp_path_factory.mktemp("panel") / "saddle.stl"
    mesh.export(path)
    return MeshMandrel(str(path))


def test_the_triangulation_index_finds_the_exact_closest_points(small_panel):
    s = _surface(small_panel)
    rng = np.random.default_rng(0)
    p = s.vertices[rng.integers(len(s.vertices), size=100)] + rng.normal(0.0, 1e-3, (100, 3))
    point, dist, face, bary = strategies._locate(s, p)  # noqa: SLF001
    # Brute force over every triangle (trimesh's own closest point misses by up to 32 um on these points).
    tri = s.mesh.triangles
    every = np.stack([trimesh.triangles.closest_point(tri, np.tile(q, (len(tri), 1))) for q in p])
    np.testing.assert_allclose(dist, np.linalg.norm(every - p[:, None], axis=2).min(axis=1), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(point - p, axis=1), dist, atol=1e-12)
    np.testing.assert_allclose(np.einsum("nk,nkc->nc", bary, s.vertices[s.faces[face]]), point, atol=1e-12)


def test_the_boundary_fill_is_the_mean_of_the_known_neighbours(small_panel):
    s = _surface(small_panel)
    field = np.random.default_rng(1).normal(size=(len(s.vertices), 3))
    # The reference: vertex by vertex, each pass from the neighbours known at its start.
    edges = s.mesh.edges_sorted
    known = np.ones(len(s.vertices), bool)
    known[np.unique(edges[trimesh.grouping.group_rows(edges, require_count=1)])] = False
    want = field.copy()
    for _ in range(4):
        fixed = []
        for i in np.flatnonzero(~known):
            nb = [j for j in s.mesh.vertex_neighbors[i] if known[j]]
            if nb:
                want[i] = want[nb].mean(axis=0)
                fixed.append(i)
        known[fixed] = True
    n = s.normals
    want = strategies._unit(want - np.einsum("ij,ij->i", want, n)[:, None] * n)  # noqa: SLF001
    np.testing.assert_allclose(strategies._boundary_from_interior(s, field), want, atol=1e-12)  # noqa: SLF001


def test_auto_chooses_as_each_strategy_planned_alone_from_scratch(small_panel):
    # "auto" shares the triangulation, its AABB tree and its solvers between the candidates; each
    # strategy planned alone, with every cache cleared first, scores the same and the choice is the same.
    layup = Layup(tow_width=3.175e-3, tows=2, plies=(0.0,), min_steering_radius=0.5, roller_compliance=1e-3)
    path, _ = choose.plan_tows(small_panel, layup)
    got = path.notes["strategy"]
    alone = []
    for s in choose.applicable(small_panel, layup):
        caches = (strategies.layup_surface, strategies.heat_mesh, strategies._index, strategies._tracer)  # noqa: SLF001
        for cached in (*caches, strategies._transported):  # noqa: SLF001
            cached.cache_clear()
        p, report = tows.plan_tows(small_panel, replace(layup, strategy=s))
        tq = tow_quality(small_panel, p, report, roller_compliance=layup.roller_compliance)
        alone.append(choose.score(s, p, tq, choose.Limits()))
    assert got["candidates"] == [a.as_dict() for a in alone]
    assert got["chosen"] == min(alone, key=Score.key).strategy


def test_the_triangulation_keeps_within_its_face_budget(tmp_path, monkeypatch):
    # A 40 x 30 mm top split to the estimated edge gives 2048 faces; with a budget of 1000 it is split
    # more coarsely, and a budget below the mesh's own faces leaves them as they are.
    box = trimesh.creation.box((40.0, 30.0, 10.0))
    box.export(tmp_path / "box.stl")
    mandrel = MeshMandrel(str(tmp_path / "box.stl"))
    for budget in (1000, 1):
        monkeypatch.setattr(strategies, "MAX_FACES", budget)
        strategies.layup_surface.cache_clear()
        s = strategies.layup_surface(mandrel, np.radians(60.0))
        assert len(s.faces) <= max(budget, len(mandrel.trimesh.faces[mandrel.layup_faces]))
        assert s.mesh.area == pytest.approx(1.2e-3, rel=1e-9)  # the top, whole
    strategies.layup_surface.cache_clear()


def _fine(tmp_path, height) -> MeshMandrel:
    """A 30 mm square panel whose top z = 10 mm + height(x, y) is meshed at 0.5 mm (a third of the
    strategies' resolution: its heat solves run decimated), written as an STL in mm."""
    x = y = np.linspace(-0.015, 0.015, 61)
    gx, gy = np.meshgrid(x, y, indexing="ij")
    mesh = height_field_solid(x, y, 0.01 + height(gx, gy), 0.0)
    mesh.apply_scale(1e3)
    mesh.export(tmp_path / "fine.stl")
    return MeshMandrel(str(tmp_path / "fine.stl"))


def test_a_linear_field_comes_back_from_the_decimated_copy_exactly(tmp_path):
    # A flat top: the copy's faces lie in its plane, so barycentric plus gradient times offset is exact for
    # a linear field, also at the surface's vertices beyond the copy's (eroded) boundary.
    s = _surface(_fine(tmp_path, lambda x, y: 0.0 * x))
    heat = strategies.heat_mesh(s)
    assert s.coarsen and len(heat.surface.faces) <= len(s.faces) / 4
    a, b = np.array([0.3, -1.1, 0.0]), 0.02
    np.testing.assert_allclose(heat.scalar(heat.surface.vertices @ a + b), s.vertices @ a + b, atol=1e-12)
    outside = np.linalg.norm(heat.offset, axis=1) > 1e-5
    assert outside.any()  # some surface vertices do lie beyond the copy's boundary


def test_a_fine_saddle_solved_decimated_agrees_with_its_fine_solve(tmp_path):
    # A saddle of principal radii 150 and -300 mm: the distance from the decimated copy against the same
    # solve on the 0.5 mm triangulation itself. The transported direction is always solved fine.
    panel = Panel("saddle", 0.15)
    s = _surface(_fine(tmp_path, panel.height))
    fine = replace(s, coarsen=False)
    assert s.coarsen and strategies.heat_mesh(fine).surface is fine
    for angle in (0.0, np.radians(35.0)):
        d = np.array([np.cos(angle), np.sin(angle), 0.0])
        err = np.abs(strategies.signed_distance(s, d) - strategies.signed_distance(fine, d))
        assert err.max() < 2e-5  # 0.02 mm, against course widths of 3 mm and more
    np.testing.assert_array_equal(strategies.transported_direction(s, 0.3), strategies.transported_direction(fine, 0.3))
