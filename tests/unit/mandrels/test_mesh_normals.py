"""Smooth mesh normals: analytic surfaces meshed at ~2 mm give their analytic normals; creases stay sharp."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from cell.errors import ConfigError
from cell.mandrels import MeshMandrel, Plate, mandrel_from_table
from cell.mandrels.meshing import fan_faces, grid_faces, height_field_solid, make_solid
from cell.sim import checks

H = 0.002  # facet size of the test meshes [m]: an ordinary export resolution
TOL_DEG = 0.05  # the bound on the normal error


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b)))


def _mandrel(mesh: trimesh.Trimesh, tmp_path, name: str, **kwargs) -> MeshMandrel:
    path = tmp_path / f"{name}.ply"
    mesh.export(path)
    return MeshMandrel(str(path), units="m", mount="file", **kwargs)


def test_a_sphere_mesh_gives_the_radial_normal(tmp_path) -> None:
    radius, centre = 0.05, np.array([0.0, 0.0, 0.1])
    ico = trimesh.creation.icosphere(subdivisions=5, radius=radius)  # edges 1.6 to 2 mm
    assert H * 0.7 < ico.edges_unique_length.mean() < H * 1.1
    ico.apply_translation(centre)
    m = _mandrel(ico, tmp_path, "sphere")
    rng = np.random.default_rng(0)
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    q = m.query(centre + radius * d)
    assert _angle_deg(q.normal, d).max() < TOL_DEG
    # Facet normals miss by up to half a facet's angle, about 1 deg: the smoothing is what passes.
    assert _angle_deg(ico.face_normals[q.patch], d).max() > 10 * TOL_DEG


def _cylinder(radius: float, length: float) -> trimesh.Trimesh:
    """A closed cylinder about z, base at z = 0, its vertices on the surface, facets about H."""
    sections = int(np.ceil(2 * np.pi * radius / H))
    rows = int(np.ceil(length / H)) + 1
    phi = 2 * np.pi * np.arange(sections) / sections
    z = np.linspace(0.0, length, rows)
    ring = np.column_stack([radius * np.cos(phi), radius * np.sin(phi)])
    side = np.concatenate([np.column_stack([ring, np.full(sections, zz)]) for zz in z])
    v = np.concatenate([side, [[0.0, 0.0, 0.0], [0.0, 0.0, length]]])
    bottom, top = len(side), len(side) + 1
    f = np.concatenate(
        [
            grid_faces(rows, sections)[:, ::-1],  # outward: rows go up, columns counter-clockwise
            fan_faces(np.arange(sections)[::-1], bottom),
            fan_faces(np.arange(sections) + (rows - 1) * sections, top),
        ]
    )
    mesh = make_solid(v, f)
    assert mesh.is_watertight and mesh.volume > 0
    return mesh


def test_a_cylinder_mesh_gives_the_radial_normal_and_keeps_its_rims_sharp(tmp_path) -> None:
    radius, length = 0.04, 0.1
    m = _mandrel(_cylinder(radius, length), tmp_path, "cylinder")
    rng = np.random.default_rng(1)
    phi = rng.uniform(0, 2 * np.pi, 4000)
    z = rng.uniform(0.0, length, 4000)
    radial = np.column_stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)])
    q = m.query(np.column_stack([radius * radial[:, :2], z]))
    # Up to the rims: the 90 deg edge to each cap is a crease, so the side's normals stay radial there.
    assert _angle_deg(q.normal, radial).max() < TOL_DEG
    cap = m.query(np.column_stack([0.98 * radius * radial[:, :2], np.full(4000, length)]))
    assert _angle_deg(cap.normal, np.tile([0.0, 0.0, 1.0], (4000, 1))).max() < 1e-9


def test_a_saddle_mesh_gives_the_analytic_normal(tmp_path) -> None:
    c, half = 0.1, 0.05  # z = x y / c: principal radii of 100 mm at the centre
    x = np.linspace(-half, half, int(round(2 * half / H)) + 1)
    y = x.copy()
    mesh = height_field_solid(x, y, 0.06 + np.outer(x, y) / c, 0.0)
    m = _mandrel(mesh, tmp_path, "saddle")
    rng = np.random.default_rng(2)
    u, v = rng.uniform(-half, half, (2, 4000))
    exact = np.column_stack([-v / c, -u / c, np.ones_like(u)])
    exact /= np.linalg.norm(exact, axis=1, keepdims=True)
    q = m.query(np.column_stack([u, v, 0.06 + u * v / c]))
    assert _angle_deg(q.normal, exact).max() < TOL_DEG


def test_a_cube_keeps_its_face_normals_at_its_edges_and_corners(tmp_path) -> None:
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    box.apply_translation((0, 0, 0.025))
    sharp = _mandrel(box, tmp_path, "cube")
    smooth = _mandrel(box, tmp_path, "cube_smooth", crease_angle=np.pi)
    rng = np.random.default_rng(3)
    # Points on the top face within 0.01 mm of its edges and corners.
    t = rng.uniform(-0.025, 0.025, 400)
    edge = np.column_stack([t, np.full(400, 0.025 - 1e-5), np.full(400, 0.05)])
    corner = np.array([[0.025 - 1e-5, 0.025 - 1e-5, 0.05], [-0.025 + 1e-5, 0.025 - 2e-6, 0.05]])
    for p in (edge, corner):
        np.testing.assert_allclose(sharp.query(p).normal, np.tile([0.0, 0.0, 1.0], (len(p), 1)), atol=1e-12)
        # Without the crease the edge's normal is averaged with the side's (about 45 deg there).
        assert _angle_deg(smooth.query(p).normal, np.tile([0.0, 0.0, 1.0], (len(p), 1))).min() > 30


def test_crease_angle_zero_gives_the_facet_normals_and_samples_share_the_query_normal(tmp_path) -> None:
    ico = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    ico.apply_translation((0, 0, 0.05))
    facet = _mandrel(ico, tmp_path, "facet", crease_angle=0.0)
    rng = np.random.default_rng(4)
    p = rng.uniform(-0.06, 0.06, (500, 3)) + (0, 0, 0.05)
    q = facet.query(p)
    np.testing.assert_allclose(q.normal, facet.trimesh.face_normals[q.patch], atol=1e-12)
    smooth = _mandrel(ico, tmp_path, "smooth")
    s = smooth.layup_samples(0.004)
    np.testing.assert_allclose(np.linalg.norm(s.normal, axis=1), 1.0, atol=1e-12)
    at_samples = smooth.query(s.point, signed=False, patches=smooth.layup_patches)
    np.testing.assert_allclose(at_samples.normal, s.normal, atol=1e-9)


@pytest.mark.parametrize("deg", [-1.0, 181.0])
def test_a_crease_angle_out_of_range_is_refused(tmp_path, deg) -> None:
    trimesh.creation.box(extents=(50, 50, 20)).export(tmp_path / "b.stl")
    with pytest.raises(ConfigError, match="crease_angle_deg"):
        mandrel_from_table({"kind": "mesh", "path": "b.stl", "crease_angle_deg": deg}, "s.toml", tmp_path)


def test_the_reports_name_the_normal_in_use(tmp_path) -> None:
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.02))
    assert "smooth" in _mandrel(box, tmp_path, "box").normal_model
    assert "30 deg" in _mandrel(box, tmp_path, "box").normal_model
    assert "facet" in _mandrel(box, tmp_path, "box0", crease_angle=0.0).normal_model
    assert "analytic" in Plate(0.1, 0.1, 0.01).normal_model


def test_the_roller_normal_check_sees_the_smooth_normal(tmp_path) -> None:
    """`cell.sim.checks.geometric` on a sphere mesh: a roller along the analytic normal is within 0.05 deg."""
    radius, centre = 0.05, np.array([0.0, 0.0, 0.05])
    ico = trimesh.creation.icosphere(subdivisions=5, radius=radius)
    ico.apply_translation(centre)
    m = _mandrel(ico, tmp_path, "sphere")
    rng = np.random.default_rng(5)
    d = rng.normal(size=(500, 3))
    d[:, 2] = np.abs(d[:, 2]) + 0.5  # the upper half: the layup surface under 80 deg of tilt
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    # Tool frames: z into the surface (along -n), x any tangent, at the analytic surface point.
    x = np.cross(d, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    pose = np.tile(np.eye(4), (500, 1, 1))
    pose[:, :3, 0], pose[:, :3, 1], pose[:, :3, 2] = x, np.cross(-d, x), -d
    pose[:, :3, 3] = centre + radius * d
    geo = checks.geometric(m, pose, pose)
    assert geo.normal_error_deg.max() < TOL_DEG
    facet = checks.geometric(_mandrel(ico, tmp_path, "facet", crease_angle=0.0), pose, pose)
    assert facet.normal_error_deg.max() > 10 * TOL_DEG


def test_a_height_field_solid_is_closed_outward_and_has_the_analytic_volume() -> None:
    x, y = np.linspace(-0.05, 0.05, 21), np.linspace(-0.03, 0.03, 13)
    slope = height_field_solid(x, y, 0.02 + 0.1 * x[:, None] + 0 * y[None, :], 0.0)
    assert slope.is_watertight and slope.is_winding_consistent
    assert slope.volume == pytest.approx(0.1 * 0.06 * 0.02, rel=1e-12)  # the plane's mean height is 20 mm
    top = slope.face_normals[:, 2] > 0.5
    np.testing.assert_allclose(slope.face_normals[top], np.tile([-0.1, 0, 1] / np.sqrt(1.01), (top.sum(), 1)))
