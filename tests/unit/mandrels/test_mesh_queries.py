"""Mesh queries through libigl's AABB tree: exact closest points, signs and ray casts."""

from __future__ import annotations

import numpy as np
import trimesh
from trimesh.triangles import closest_point as triangle_closest_point

from cell.bench.mesh import fine_panel
from cell.mandrels import MeshMandrel
from cell.resources import scenarios_path

PANEL = scenarios_path() / "meshes" / "curved_panel.stl"


def _near(mesh: trimesh.Trimesh, n: int, seed: int) -> np.ndarray:
    """Points within 10 mm of the mesh's surface, seeded."""
    rng = np.random.default_rng(seed)
    p, face = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(p) + mesh.face_normals[face] * rng.uniform(-0.01, 0.01, (n, 1))


def test_closest_points_are_exact_against_brute_force() -> None:
    m = MeshMandrel(str(PANEL))
    p = _near(m.trimesh, 300, seed=0)
    q = m.query(p, signed=False)
    tri = m.trimesh.triangles
    for k in range(len(p)):
        d = np.linalg.norm(triangle_closest_point(tri, np.repeat(p[k : k + 1], len(tri), 0)) - p[k], axis=1)
        assert abs(q.distance[k] - d.min()) < 1e-12
    np.testing.assert_allclose(np.linalg.norm(q.point - p, axis=1), q.distance, atol=1e-12)


def test_closest_points_agree_with_trimesh_where_it_is_exact() -> None:
    """trimesh's closest point is approximate: it is never nearer, and where it is as near, the same point."""
    m = MeshMandrel(str(PANEL))
    p = _near(m.trimesh, 3000, seed=1)
    q = m.query(p, signed=False)
    cp, dist, _ = trimesh.proximity.closest_point(m.trimesh, p)
    assert np.all(q.distance <= dist + 1e-12)
    same = np.abs(dist - q.distance) < 1e-12
    assert same.mean() > 0.5
    np.testing.assert_allclose(q.point[same], cp[same], atol=1e-9)


def test_the_sign_is_ray_containment_and_restricted_queries_keep_the_whole_solids_sign() -> None:
    m = MeshMandrel(str(PANEL))
    rng = np.random.default_rng(2)
    lo, hi = m.trimesh.bounds
    p = rng.uniform(lo - 0.01, hi + 0.01, (4000, 3))
    q = m.query(p)
    clear = np.abs(q.distance) > 1e-6
    np.testing.assert_array_equal((q.distance < 0)[clear], m.trimesh.contains(p[clear]))
    np.testing.assert_array_equal(m.contains(p)[clear], m.trimesh.contains(p[clear]))
    top = m.query(p, patches=m.layup_patches)
    np.testing.assert_array_equal(np.sign(top.distance)[clear], np.sign(q.distance)[clear])
    assert np.isin(top.patch, m.layup_faces).all()
    assert np.all(np.abs(top.distance) >= np.abs(q.distance) - 1e-15)


def test_rays_hit_the_panel_where_its_surface_is() -> None:
    m = MeshMandrel(str(PANEL))
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.045, 0.045, (500, 2))
    origin = np.column_stack([xy, np.full(500, 0.2)])
    hits = m.ray_cast(origin, np.tile([0.0, 0.0, -2.0], (500, 1)))
    assert hits.hit.all()
    # The top is a 200 mm arc whose edges are 20 mm above the base: z = 20 + sqrt(R^2 - x^2) - sqrt(R^2 - 50.8^2) mm,
    # up to the chord sagitta of its 160 facets (and the STL's single-precision vertices, 1e-8 m).
    r, half = 0.2, 0.0508
    z = 0.02 + np.sqrt(r**2 - xy[:, 0] ** 2) - np.sqrt(r**2 - half**2)
    chord = 2 * half / 160 * r / np.sqrt(r**2 - half**2)  # the steepest facet's
    sagitta = chord**2 / (8 * r)
    assert np.all((hits.point[:, 2] <= z + 1e-8) & (hits.point[:, 2] >= z - sagitta - 1e-8))
    np.testing.assert_allclose(hits.t, 0.2 - hits.point[:, 2], atol=1e-12)
    np.testing.assert_allclose(m.query(hits.point, signed=False).distance, 0.0, atol=1e-12)
    miss = m.ray_cast(origin, np.tile([0.0, 0.0, 1.0], (500, 1)))
    assert not miss.hit.any() and np.all(miss.face == -1) and np.isinf(miss.t).all()


def test_restricted_queries_use_their_faces_only_and_keep_a_bounded_cache() -> None:
    m = MeshMandrel(str(PANEL))
    p = _near(m.trimesh, 200, seed=4)
    rng = np.random.default_rng(5)
    for _ in range(40):
        faces = rng.choice(len(m.trimesh.faces), 50, replace=False)
        q = m.query(p, signed=False, patches=[int(f) for f in faces])
        assert np.isin(q.patch, faces).all()
        tri = m.trimesh.triangles[faces]
        k = 7
        d = np.linalg.norm(triangle_closest_point(tri, np.repeat(p[k : k + 1], len(tri), 0)) - p[k], axis=1)
        assert abs(q.distance[k] - d.min()) < 1e-12
    assert len(m.index._trees) <= 17 and len(m.index._keys) <= 17


def test_a_large_batch_in_morton_order_gives_each_point_its_own_answer() -> None:
    m = MeshMandrel(str(PANEL))
    p = _near(m.trimesh, 6000, seed=6)
    whole = m.index.closest(p)  # sorted along a Z curve inside
    parts = [m.index.closest(p[k : k + 1000]) for k in range(0, 6000, 1000)]  # small batches: as given
    np.testing.assert_array_equal(whole.point, np.concatenate([c.point for c in parts]))
    np.testing.assert_array_equal(whole.face, np.concatenate([c.face for c in parts]))


def test_the_benchs_fine_panel_is_the_bundled_panels_shape() -> None:
    fine = fine_panel(faces=4000)  # the bench uses 160,000
    assert fine.is_watertight and fine.is_winding_consistent and fine.volume > 0
    assert abs(len(fine.faces) - 4000) < 0.05 * 4000
    bundled = MeshMandrel(str(PANEL)).trimesh
    np.testing.assert_allclose(fine.bounds[0] * 1e-3, bundled.bounds[0], atol=1e-8)
    np.testing.assert_allclose(fine.bounds[1, :2] * 1e-3, bundled.bounds[1, :2], atol=1e-8)
    # Its vertices lie on the bundled panel's surface, up to that panel's 160-facet chord sagitta.
    d = MeshMandrel(str(PANEL)).query(fine.vertices * 1e-3, signed=False).distance
    assert d.max() < 3e-7


def test_a_zero_area_face_among_good_ones_changes_no_answer(tmp_path) -> None:
    """A box whose top has a collinear sliver (closing a split edge): same queries as the plain box."""
    box = trimesh.creation.box(extents=(0.1, 0.08, 0.02))
    box.apply_translation((0, 0, 0.01))
    v, f = np.asarray(box.vertices), np.asarray(box.faces)
    top = int(np.flatnonzero(box.face_normals[:, 2] > 0.5)[0])
    a, b, c = f[top]
    v = np.concatenate([v, [(v[b] + v[c]) / 2]])
    mid = len(v) - 1
    f = np.concatenate([np.delete(f, top, axis=0), [[a, b, mid], [a, mid, c], [b, c, mid]]])
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()] + [f"f {i + 1} {j + 1} {k + 1}" for i, j, k in f]
    (tmp_path / "sliver.obj").write_text("\n".join(lines) + "\n")
    sliver = MeshMandrel(str(tmp_path / "sliver.obj"), units="m", mount="file")
    assert (sliver.trimesh.area_faces == 0).sum() == 1 and sliver.trimesh.is_watertight
    box.export(tmp_path / "box.ply")
    plain = MeshMandrel(str(tmp_path / "box.ply"), units="m", mount="file")
    p = np.random.default_rng(7).uniform((-0.06, -0.05, -0.01), (0.06, 0.05, 0.03), (2000, 3))
    qs, qp = sliver.query(p), plain.query(p)
    np.testing.assert_allclose(qs.distance, qp.distance, atol=1e-9)
    # Where the closest point is on one face (not a tie on a box edge), the same normal.
    inner = plain.index.closest(p).bary.min(axis=1) > 1e-6
    np.testing.assert_allclose(qs.normal[inner], qp.normal[inner], atol=1e-9)
    np.testing.assert_array_equal(sliver.contains(p), plain.contains(p))
