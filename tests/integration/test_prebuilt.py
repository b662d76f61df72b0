"""The convex decompositions shipped with cell (`cell/_data/convex`): one valid entry for every bundled mesh
and every test-family panel, read as a run reads it, so a fresh install decomposes none of them."""

from __future__ import annotations

from pathlib import Path

import igl
import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from cell import resources
from cell.mandrels import convex
from cell.study import family
from tests.unit.mandrels.test_convex import climb_misses


@pytest.mark.slow
def test_every_bundled_mesh_has_a_valid_prebuilt_entry(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(convex.CACHE_ENV, str(tmp_path / "empty-cache"))  # the user's cache is empty
    meshes = family.bundled_meshes(tmp_path)
    assert {"mesh", "family_saddle_r400", "twist_r400"} <= {name for name, _ in meshes}
    for name, mandrel in meshes:
        key = convex.cache_key(mandrel.trimesh, mandrel.collision)
        entry = convex.read_entry(resources.convex_path() / f"{key}.npz", key)
        assert entry is not None, f"{name}: no pre-built decomposition (python scripts/prebuild_convex.py)"
        pieces = convex.decompose(mandrel.trimesh, mandrel.collision)
        assert pieces.from_cache and len(pieces) == len(entry[0]), name
        for got, shipped in zip(pieces.vertices, entry[0], strict=True):
            np.testing.assert_array_equal(got, shipped)
    assert not list((tmp_path / "empty-cache").glob("**/*.npz"))  # nothing decomposed, nothing written


#: Pieces whose cut faces still meet the layup surface, per mesh (measured on the shipped entries, FORMAT 7):
#: `_overlap` keeps a piece's cut where each of its growths stood above the tolerance, and there the cut
#: meets the top. Before the cut faces were classified per plane and by angle, every mesh had such walls
#: on most of its pieces (twist_r400: 127 of 160); a ratchet: a change may lower these, never raise them.
EXPOSED = {
    "family_twist_r400": 3,
    "twist_r400": 3,
    "wave_r400": 2,
    "wave_r200_concave": 6,
    "twist_r250_concave": 5,
    "cap_r150_concave": 15,
}


@pytest.mark.slow
def test_no_cut_face_of_a_shipped_piece_meets_the_layup_surface(tmp_path: Path) -> None:
    # A piece's face standing across the part (its normal over 45 deg from the part's) is a cut. Each must be
    # grown into its neighbour and buried there (`convex._overlap`): none of its corners may lie on the layup
    # surface, where a roller segment's end would ride against it (away from the part's rim, where the
    # top meets its sides). `EXPOSED` names the pieces where that is not done yet.
    for name, mandrel in family.bundled_meshes(tmp_path):
        pieces = convex.decompose(mandrel.trimesh, mandrel.collision)
        if len(pieces) < 2:
            continue
        mesh = mandrel.trimesh
        v, f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
        layup = np.asarray(mandrel.layup_faces)
        sides = f[np.setdiff1d(np.arange(len(f)), layup)]
        exposed = []
        for i, piece in enumerate(pieces.vertices):
            hull = ConvexHull(piece)
            corners = hull.points[hull.simplices].reshape(-1, 3)
            normal = np.repeat(hull.equations[:, :3], 3, axis=0)
            depth, face, _ = igl.signed_distance(corners, v, f)[:3]
            across = np.einsum("ij,ij->i", normal, mesh.face_normals[face]) < np.cos(np.radians(45.0))
            on_top = across & (depth > -0.5 * mandrel.collision.bury) & np.isin(face, layup)
            if on_top.any():
                off_rim = igl.point_mesh_squared_distance(corners[on_top], v, sides)[0] > 1e-3**2
                if off_rim.any():
                    exposed.append((i, np.round(1e3 * corners[on_top][off_rim][0], 2).tolist()))
        assert len(exposed) <= EXPOSED.get(name, 0), (
            f"{name}: cut faces meet the layup surface (piece, corner [mm]): {exposed[:5]}"
        )


#: How far short MuJoCo's climb may still stop on a mesh's pruned pieces [m] (measured, a ratchet: it may only
#: go down). One of `saddle_r200_concave`'s 18 large pieces (383 vertices on average) stops 0.028 mm short
#: in some directions: pruning at 1 µm leaves it a nearly flat pair of faces (the panel is laid valid).
CLIMB_MISS = {"saddle_r200_concave": 3e-5}


@pytest.mark.slow
def test_mujocos_support_search_finds_the_extreme_point_of_every_shipped_piece(tmp_path: Path) -> None:
    # Where a piece's hull keeps vertices nanometres off its neighbours' planes, MuJoCo's climb stopped
    # up to 60 mm short of the extreme point, and a roller segment read 116 µm from a piece 95 µm away
    # (the 200 mm concave cone); `convex._pruned` leaves no vertex that flat. A convex mesh, its own hull,
    # is not pruned: its hull is checked the same.
    rng = np.random.default_rng(0)
    for name, mandrel in family.bundled_meshes(tmp_path):
        pieces = convex.decompose(mandrel.trimesh, mandrel.collision)
        spec = mujoco.MjSpec()
        for i, (v, f) in enumerate(zip(pieces.vertices, pieces.faces, strict=True)):
            spec.add_mesh(
                name=f"piece{i}",
                uservert=v.ravel().tolist(),
                userface=f.ravel().tolist(),
                inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX,
            )
            spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"piece{i}")
        model = spec.compile()
        misses = [climb_misses(model, i, rng) for i in range(model.nmesh)]
        worst = int(np.argmax(misses))
        allowed = CLIMB_MISS.get(name, 1e-7)
        assert misses[worst] < allowed, (
            f"{name}: piece {worst}: MuJoCo's climb stops {1e3 * misses[worst]:.4f} mm short"
        )
