"""Mandrels: exact surface queries against trimesh, parametric forms, meshes, files and MuJoCo geometry."""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest
import trimesh

from cell.errors import CellError, ConfigError, ModelError, ShapeError
from cell.mandrels import Bowl, MeshMandrel, Plate, YShape, mandrel_from_table

ANALYTIC = [Plate(), Bowl(), YShape()]
RES = 0.0015  # mesh resolution for the comparisons [m]


def _tolerance(m, res: float = RES) -> float:
    """Largest distance between the analytic surface and its mesh: the chord sagitta h^2 / (8 r)."""
    r = {Plate: np.inf, Bowl: m.radius if isinstance(m, Bowl) else 0, YShape: getattr(m, "branch_radius", 0)}
    return 1e-6 + 4 * res**2 / (8 * r[type(m)])


@functools.cache
def _mesh(m, res: float = RES) -> trimesh.Trimesh:
    """The mandrel's mesh, built once per mandrel and resolution (the Y's takes a second)."""
    return m.mesh(res)


def _random_points(m, n: int, seed: int) -> np.ndarray:
    """Points within 8 mm of the surface (where queries matter), plus a tenth anywhere around it."""
    mesh = _mesh(m)
    rng = np.random.default_rng(seed)
    p, face = trimesh.sample.sample_surface(mesh, n - n // 10, seed=seed)
    p = p + mesh.face_normals[face] * rng.uniform(-0.008, 0.008, (len(p), 1))
    lo, hi = mesh.bounds
    return np.concatenate([p, rng.uniform(lo - 0.01, hi + 0.01, (n // 10, 3))])


@pytest.mark.parametrize("mandrel", ANALYTIC, ids=lambda m: type(m).__name__)
def test_closest_point_matches_trimesh_proximity(mandrel) -> None:
    mesh = _mesh(mandrel)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_volume
    p = _random_points(mandrel, 600, seed=1)
    q = mandrel.query(p)
    _, d_mesh, _ = trimesh.proximity.closest_point(mesh, p)
    tol = _tolerance(mandrel)
    np.testing.assert_allclose(np.abs(q.distance), d_mesh, atol=tol)
    # Inside/outside agree wherever the point is clearly off the surface. Ray tests are slow on the fine
    # mesh (45 ms a point on the Y's 65 000 faces): they use a mesh 4x coarser, and the points clear of it.
    coarse = 4 * RES
    assert _mesh(mandrel, coarse).is_watertight
    clear = np.flatnonzero(np.abs(q.distance) > 3 * _tolerance(mandrel, coarse))[:150]
    assert len(clear) >= 100
    np.testing.assert_array_equal(q.distance[clear] < 0, _mesh(mandrel, coarse).contains(p[clear]))
    # The returned point is at the returned distance, and lies on the surface.
    np.testing.assert_allclose(np.linalg.norm(p - q.point, axis=1), np.abs(q.distance), atol=1e-12)
    np.testing.assert_allclose(mandrel.query(q.point).distance, 0.0, atol=1e-12)


@pytest.mark.parametrize("mandrel", ANALYTIC, ids=lambda m: type(m).__name__)
def test_normals_are_unit_and_outward(mandrel) -> None:
    s = mandrel.layup_samples(0.004)
    q = mandrel.query(s.point)
    np.testing.assert_allclose(np.linalg.norm(q.normal, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(q.normal, s.normal, atol=1e-9)
    # Away from edges and creases, stepping along +n leaves the material and along -n enters it.
    h = 2e-4
    interior = mandrel.query(s.point + 3 * h * s.normal).distance > 2.9 * h
    assert interior.mean() > 0.9
    p, n = s.point[interior], s.normal[interior]
    np.testing.assert_allclose(mandrel.query(p + h * n).distance, h, atol=1e-12)
    assert np.all(mandrel.query(p - h * n).distance < 0)


def test_normals_point_away_from_material_for_outside_points() -> None:
    for m in ANALYTIC:
        p = _random_points(m, 800, seed=2)
        q = m.query(p)
        out = q.distance > 1e-6
        # For an outside point the closest point's normal has the point on its outer side.
        assert np.all(np.einsum("ij,ij->i", p[out] - q.point[out], q.normal[out]) > -1e-12)


PARAMETRIC = [
    (Plate(), "top"),
    (Bowl(), "dome"),
    (Bowl(), "flange"),
    (YShape(), "branch_A"),
    (YShape(), "branch_B"),
    (YShape(), "branch_C"),
]


@pytest.mark.parametrize(("mandrel", "name"), PARAMETRIC, ids=lambda x: getattr(x, "__name__", str(x)))
def test_parametric_points_lie_on_the_surface_with_the_query_normal(mandrel, name) -> None:
    patch = mandrel.surface(name)
    (u0, u1), (v0, v1) = patch.domain
    rng = np.random.default_rng(3)
    u, v = rng.uniform(u0, u1, 400), rng.uniform(v0, v1, 400)
    p = patch.point(u, v)
    q = mandrel.query(p)
    np.testing.assert_allclose(q.distance, 0.0, atol=1e-12)
    np.testing.assert_allclose(q.normal, patch.normal(u, v), atol=1e-12)
    assert np.all(np.array(mandrel.patch_names)[q.patch] == name)
    uu, vv = patch.uv(p)
    np.testing.assert_allclose(patch.point(uu, vv), p, atol=1e-12)
    # The normal is the normalised cross product of the parametric tangents, up to orientation.
    e = 1e-6
    du = (patch.point(u + e, v) - patch.point(u - e, v)) / (2 * e)
    dv = (patch.point(u, v + e) - patch.point(u, v - e)) / (2 * e)
    n = np.cross(du, dv)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", n, patch.normal(u, v))), 1.0, atol=1e-6)


def test_bowl_patches_name_the_faces() -> None:
    bowl = Bowl(radius=0.05, flange_width=0.04, thickness=0.01)
    p = np.array([[0.0, 0.0, 0.08], [0.07, 0.0, 0.02], [0.1, 0.0, 0.005], [0.02, 0.01, -0.01]])
    names = np.array(bowl.patch_names)[bowl.query(p).patch]
    assert names.tolist() == ["dome", "flange", "rim", "underside"]
    assert bowl.layup_patches == (0, 1)


def test_volumes_and_layup_areas_match_the_analytic_shapes() -> None:
    plate, bowl = Plate(0.2, 0.15, 0.01), Bowl(0.05, 0.04, 0.01)
    assert plate.mesh().volume == pytest.approx(0.2 * 0.15 * 0.01, rel=1e-12)
    ro = bowl.outer_radius
    assert bowl.mesh(RES).volume == pytest.approx(np.pi * ro**2 * 0.01 + 2 / 3 * np.pi * 0.05**3, rel=2e-3)
    assert plate.layup_samples(0.003).area.sum() == pytest.approx(0.2 * 0.15, rel=1e-12)
    bowl_area = np.pi * (ro**2 - 0.05**2) + 2 * np.pi * 0.05**2
    assert bowl.layup_samples(0.002).area.sum() == pytest.approx(bowl_area, rel=1e-3)


@pytest.mark.parametrize("mandrel", ANALYTIC, ids=lambda m: type(m).__name__)
def test_boundaries_are_closed_curves_on_the_surface(mandrel) -> None:
    curves = mandrel.boundaries()
    assert curves
    for c in curves:
        assert c.ndim == 2 and c.shape[1] == 3 and len(c) > 4
        np.testing.assert_allclose(c[0], c[-1], atol=1e-12)
        np.testing.assert_allclose(mandrel.query(c).distance, 0.0, atol=1e-12)


def test_y_shape_curves_are_the_branch_ends() -> None:
    y = YShape()
    ends = y.boundaries()[:3]
    for c, k in zip(ends, "ABC", strict=True):
        s = (c - y.node) @ y.axis(k)
        np.testing.assert_allclose(s, y.branch_length, atol=1e-12)


def test_mesh_plate_gives_the_same_queries_as_the_analytic_plate(tmp_path) -> None:
    plate = Plate(0.2, 0.15, 0.012)
    path = tmp_path / "plate.stl"
    plate.mesh().apply_scale(1000.0).export(path)  # written in mm
    mesh = MeshMandrel(str(path), units="mm")
    p = _random_points(plate, 1000, seed=4)
    qa, qm = plate.query(p), mesh.query(p)
    np.testing.assert_allclose(qm.distance, qa.distance, atol=1e-7)
    # Closest points agree except on the medial axis, where either is right: both are on the surface.
    np.testing.assert_allclose(plate.query(qm.point).distance, 0.0, atol=1e-7)
    assert np.mean(np.all(np.abs(qm.point - qa.point) < 1e-7, axis=1)) > 0.99
    top = plate.surface("top")
    rng = np.random.default_rng(5)
    u, v = rng.uniform(-0.099, 0.099, 300), rng.uniform(-0.074, 0.074, 300)
    above = top.point(u, v) + rng.uniform(-0.004, 0.02, (300, 1)) * top.normal(u, v)
    qa, qm = plate.query(above), mesh.query(above)
    np.testing.assert_allclose(qm.normal, qa.normal, atol=1e-7)
    np.testing.assert_allclose(qm.point, qa.point, atol=1e-7)
    assert np.all(mesh.on_layup(top.point(u, v)))
    assert mesh.layup_samples(0.004).area.sum() == pytest.approx(0.2 * 0.15, rel=1e-6)
    for spacing in (0.004, 0.0013):  # the work budget counts the samples without making them
        assert mesh.layup_sample_count(spacing) == len(mesh.layup_samples(spacing).point)
    assert len(mesh.boundaries()) == 1
    np.testing.assert_allclose(mesh.clearance(p), plate.clearance(p), atol=1e-7)


def test_missing_or_corrupt_mesh_file_is_a_model_error(tmp_path) -> None:
    missing = tmp_path / "nope.stl"
    with pytest.raises(ModelError, match="nope.stl.*STL, OBJ or PLY") as info:
        MeshMandrel(str(missing))
    assert isinstance(info.value, CellError)
    corrupt = tmp_path / "corrupt.stl"
    corrupt.write_bytes(b"solid x\nfacet normal 0 0 1\n outer loop\n vertex 0 0\nendsolid\n")
    with pytest.raises(ModelError, match="corrupt.stl.*STL, OBJ or PLY"):
        MeshMandrel(str(corrupt))
    wrong = tmp_path / "part.step"
    wrong.write_text("ISO-10303-21;")
    with pytest.raises(ModelError, match=r"part.step.*'\.step'.*STL, OBJ or PLY"):
        MeshMandrel(str(wrong))


def test_bad_points_shape_is_a_shape_error() -> None:
    with pytest.raises(ShapeError, match=r"\(N, 3\)"):
        Plate().query(np.zeros((4, 2)))


def _compile_with(mandrel, pos, quat, prefix):
    spec = mujoco.MjSpec()
    chuck = spec.worldbody.add_body(name="chuck", pos=pos, quat=quat)
    mandrel.add_to(chuck, prefix)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


@pytest.mark.parametrize("mandrel", ANALYTIC, ids=lambda m: type(m).__name__)
def test_mujoco_geometry_compiles_and_the_site_is_at_the_frame(mandrel) -> None:
    pos, quat = np.array([0.1, -0.2, 0.3]), np.array([np.cos(0.3), 0.0, 0.0, np.sin(0.3)])
    model, data = _compile_with(mandrel, pos, quat, "m/")
    assert all(w.number == 0 for w in data.warning)
    np.testing.assert_allclose(data.site("m/mandrel").xpos, pos, atol=1e-12)
    np.testing.assert_allclose(data.site("m/mandrel").xmat, data.body("chuck").xmat, atol=1e-12)
    groups = {
        model.geom(i).name: (model.geom_group[i], model.geom_contype[i], model.geom_conaffinity[i])
        for i in range(model.ngeom)
    }
    vis = [g for n, g in groups.items() if n.endswith("_visual")]
    col = [g for n, g in groups.items() if n.endswith("_collision")]
    assert vis and len(vis) == len(col)
    assert all(g == (2, 0, 0) for g in vis) and all(g[0] == 3 and g[1] == 1 for g in col)
    assert model.site("m/mandrel").group == 4
    assert model.body("m/mandrel").mass[0] == pytest.approx(mandrel.mesh(0.004).volume * 2700.0, rel=1e-9)
    # With no prefix the site is called plain "mandrel".
    _, data = _compile_with(mandrel, pos, quat, "")
    np.testing.assert_allclose(data.site("mandrel").xpos, pos, atol=1e-12)


def _probe_contacts(mandrel, point, radius=0.002) -> int:
    spec = mujoco.MjSpec()
    mandrel.add_to(spec.worldbody.add_body(name="chuck"))
    probe = spec.worldbody.add_body(name="probe", pos=point)
    probe.add_freejoint()  # a moving body: MuJoCo skips contacts between two static bodies
    probe.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return int(data.ncon)


def test_y_crotch_is_free_space_for_queries_and_mujoco_but_not_for_a_hull(tmp_path) -> None:
    y = ANALYTIC[2]
    bisector = np.array([np.cos(np.pi / 3), np.sin(np.pi / 3), 0.0])  # between branches A and B
    crotch = y.node + 1.5 * y.node_radius * bisector
    assert y.clearance(crotch[None])[0] > 0.005
    mesh = _mesh(y)
    assert not mesh.contains(crotch[None])[0]
    assert mesh.convex_hull.contains(crotch[None])[0]
    assert _probe_contacts(y, crotch) == 0  # built from convex primitives: the crotch is empty
    path = tmp_path / "y.stl"
    mesh.export(path)
    ym = MeshMandrel(str(path), units="m", mount="file")
    assert ym.clearance(crotch[None])[0] == pytest.approx(y.clearance(crotch[None])[0], abs=_tolerance(y))
    # A mesh mandrel collides as its convex decomposition, not its hull: tests/unit/mandrels/test_convex.py.


def test_mandrel_from_table_converts_mm_and_rejects_bad_keys(tmp_path) -> None:
    bowl = mandrel_from_table({"kind": "bowl", "radius_mm": 62}, "s.toml", tmp_path)
    assert isinstance(bowl, Bowl) and bowl.radius == pytest.approx(0.062)
    plate = mandrel_from_table({"kind": "plane", "length_mm": 300, "width_mm": 100.5}, "s.toml", tmp_path)
    assert (plate.length, plate.width) == pytest.approx((0.3, 0.1005))
    with pytest.raises(ConfigError, match=r"s.toml: mandrel.radius = 50"):
        mandrel_from_table({"kind": "bowl", "radius": 50}, "s.toml", tmp_path)
    with pytest.raises(ConfigError, match=r"mandrel.kind = 'cone'"):
        mandrel_from_table({"kind": "cone"}, "s.toml", tmp_path)
    with pytest.raises(ConfigError, match=r"mandrel.radius_mm = '50'.*a number"):
        mandrel_from_table({"kind": "bowl", "radius_mm": "50"}, "s.toml", tmp_path)
    with pytest.raises(ConfigError, match=r"mandrel.radius_mm = -5 is not allowed"):
        mandrel_from_table({"kind": "bowl", "radius_mm": -5}, "s.toml", tmp_path)
    with pytest.raises(ConfigError, match=r"mandrel.node_radius_mm"):
        mandrel_from_table({"kind": "y_shape", "node_radius_mm": 20}, "s.toml", tmp_path)
    with pytest.raises(ConfigError, match=r"mandrel.units = 'inch'"):
        mandrel_from_table({"kind": "mesh", "path": "a.stl", "units": "inch"}, "s.toml", tmp_path)
    Plate(0.1, 0.1, 0.01).mesh().apply_scale(1000).export(tmp_path / "p.stl")
    m = mandrel_from_table({"kind": "mesh", "path": "p.stl"}, "s.toml", tmp_path)
    assert isinstance(m, MeshMandrel) and m.trimesh.extents == pytest.approx((0.1, 0.1, 0.01))


def test_flat_mesh_is_a_model_error_for_mujoco_but_still_queries(tmp_path) -> None:
    box = trimesh.creation.box(extents=(100, 80, 5))
    sheet = box.submesh([np.flatnonzero(box.face_normals[:, 2] > 0.9)], append=True)
    sheet.export(tmp_path / "sheet.stl")
    m = MeshMandrel(str(tmp_path / "sheet.stl"))
    assert m.query(np.array([[0.0, 0.0, 0.01]])).distance[0] == pytest.approx(0.01)
    spec = mujoco.MjSpec()
    with pytest.raises(ModelError, match="sheet.stl is flat"):
        m.add_to(spec.worldbody.add_body(name="chuck"))
