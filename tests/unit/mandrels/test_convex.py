"""Mesh mandrels collide as their convex decomposition (cell.mandrels.convex): a concavity is free space,
the material is not, and the on-disk cache returns the same pieces and never trusts a damaged entry."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import igl
import mujoco
import numpy as np
import pytest
import trimesh
from scipy.optimize import minimize
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from cell.mandrels import MeshMandrel, convex
from cell.mandrels.family import Panel

PANEL = Path(__file__).parents[3] / "scenarios" / "meshes" / "curved_panel.stl"
#: A quick CoACD (few search iterations) and no refinement: these tests are about what the pieces are,
#: not how good.
QUICK = convex.Settings(
    threshold=0.05, mcts_iterations=10, mcts_nodes=5, mcts_max_depth=2, resolution=500, tolerance=1.0
)
#: How far CoACD moves the surface by rounding its pieces' vertices [m] (it cuts in normalised
#: coordinates; a couple of microns measured on the family panels).
ROUND = 1e-5
#: Probe sphere radius [m].
PROBE = 0.001


class _CoarsePanel(Panel):
    """A family panel meshed at 12.7 mm (9 x 9 top vertices): CoACD on it takes about a second."""

    def resolution(self) -> float:
        return 0.0127


#: A saddle with a deep concavity across x: its top rises 12.9 mm from the centre to the x edges.
SADDLE = _CoarsePanel("saddle", 0.1)


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("convex")


@pytest.fixture(scope="module")
def saddle(cache, tmp_path_factory) -> MeshMandrel:
    path = tmp_path_factory.mktemp("saddle") / "saddle.stl"
    SADDLE.mesh().export(path)
    mandrel = MeshMandrel(str(path), units="m", mount="file", collision=QUICK)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(convex.CACHE_ENV, str(cache))
        assert len(mandrel.convex_pieces) > 1
    return mandrel


def _top(x: float, y: float) -> float:
    """Height of the saddle's true top [m] at a grid vertex (the mesh is exact there)."""
    gx, gy = SADDLE.top_grid(81)
    h = SADDLE.height(gx, gy)
    return float(SADDLE.height(np.array([x]), np.array([y]))[0] - h.min() + SADDLE.edge)


def _compiled(mandrel: MeshMandrel, point: np.ndarray) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = mujoco.MjSpec()
    mandrel.add_to(spec.worldbody.add_body(name="chuck"))
    probe = spec.worldbody.add_body(name="probe", pos=point)
    probe.add_freejoint()  # a moving body: MuJoCo skips contacts between two static bodies
    probe.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[PROBE, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _distance(model: mujoco.MjModel, data: mujoco.MjData, distmax: float = 0.05) -> float:
    """Smallest mj_geomDistance [m] between the probe and the mandrel's collision geoms."""
    probe = model.geom("probe").id
    pieces = [i for i in range(model.ngeom) if model.geom(i).name.endswith("_collision")]
    return min(mujoco.mj_geomDistance(model, data, probe, g, distmax, None) for g in pieces)


def test_a_point_in_the_saddles_concavity_is_free_and_one_in_the_material_collides(saddle) -> None:
    top = _top(0.0, 0.0)
    above = np.array([0.0, 0.0, top + 0.004])
    below = np.array([0.0, 0.0, top - 0.004])
    # The point above is in the concavity: outside the solid, inside its convex hull.
    assert saddle.clearance(above[None])[0] == pytest.approx(0.004, abs=1e-4)
    assert saddle.trimesh.convex_hull.contains(above[None])[0]
    model, data = _compiled(saddle, above)
    assert data.ncon == 0
    # The collision surface stands no higher above the centre than the decomposition's deviation there.
    dev = convex.deviation(saddle.convex_pieces, np.array([[0.0, 0.0, top]]), np.array([[0.0, 0.0, 1.0]]))[0]
    assert -ROUND <= dev < 0.003
    assert _distance(model, data) == pytest.approx(0.004 - PROBE - dev, abs=2e-4)
    model, data = _compiled(saddle, below)
    assert data.ncon > 0
    assert _distance(model, data) < 0


def test_the_pieces_contain_the_solid_and_lie_inside_its_hull(saddle) -> None:
    """Each piece is the hull of a part of the solid: on the true top the collision surface is never
    below it, and never above the whole hull."""
    samples = saddle.layup_samples(0.004)
    points, normals = samples.point, samples.normal
    pieces = saddle.convex_pieces
    hull = saddle.trimesh.convex_hull
    one = convex.ConvexPieces((np.asarray(hull.vertices),), (np.asarray(hull.faces),), "hull", False, 0.0)
    dev, dev_hull = convex.deviation(pieces, points, normals), convex.deviation(one, points, normals)
    assert dev.min() > -ROUND
    assert np.all(dev <= dev_hull + ROUND)
    assert dev.max() < 0.5 * dev_hull.max()  # the concavity the hull fills (12.9 mm deep) is mostly free


def test_a_cache_hit_gives_identical_geoms(saddle, cache, monkeypatch) -> None:
    monkeypatch.setenv(convex.CACHE_ENV, str(cache))
    again = MeshMandrel(saddle.path, units="m", mount="file", collision=QUICK)
    assert not saddle.convex_pieces.from_cache and again.convex_pieces.from_cache
    assert again.convex_pieces.key == saddle.convex_pieces.key
    point = np.array([0.0, 0.0, 0.1])
    (m1, _), (m2, _) = _compiled(saddle, point), _compiled(again, point)
    assert m1.ngeom == m2.ngeom and m1.nmesh == m2.nmesh
    np.testing.assert_array_equal(m1.mesh_vert, m2.mesh_vert)
    np.testing.assert_array_equal(m1.mesh_face, m2.mesh_face)
    np.testing.assert_array_equal(m1.geom_size, m2.geom_size)


@pytest.mark.parametrize("damage", ["garbage", "truncated", "tampered", "other_key"])
def test_a_corrupt_cache_entry_is_rebuilt_not_trusted(saddle, cache, tmp_path, monkeypatch, damage) -> None:
    good = saddle.convex_pieces
    root = tmp_path / "convex"
    root.mkdir()
    entry = root / f"{good.key}.npz"
    entry.write_bytes((cache / "convex" / entry.name).read_bytes())
    raw = entry.read_bytes()
    if damage == "garbage":
        entry.write_bytes(b"not an npz file")
    elif damage == "truncated":
        entry.write_bytes(raw[: len(raw) // 2])
    else:  # a well-formed file whose content disagrees with its checksum, or that names another key
        with np.load(entry) as data:
            arrays = {k: data[k] for k in data.files}
        if damage == "tampered":
            arrays["v0"] = arrays["v0"] + 0.01
        else:
            arrays["key"] = np.array("0" * 64)
        with entry.open("wb") as fh:
            np.savez(fh, **arrays)
    calls = []
    raw = convex._coacd(saddle.trimesh, QUICK)  # seeded: the pieces it gave before

    def coacd(mesh, settings):  # stands in for CoACD, counting the calls
        calls.append(settings)
        return raw

    monkeypatch.setattr(convex, "_coacd", coacd)
    rebuilt = convex.decompose(saddle.trimesh, QUICK, cache=root)
    assert not rebuilt.from_cache and calls == [QUICK]
    for a, b in zip(rebuilt.vertices, good.vertices, strict=True):
        np.testing.assert_array_equal(a, b)
    again = convex.decompose(saddle.trimesh, QUICK, cache=root)
    assert again.from_cache and len(calls) == 1  # rewritten whole
    assert not list(root.glob("*.partial"))


def test_a_convex_mesh_is_one_piece_its_own_hull(tmp_path) -> None:
    panel = MeshMandrel(str(PANEL))
    pieces = convex.decompose(panel.trimesh, cache=tmp_path)
    assert len(pieces) == 1
    top = panel.trimesh.triangles[panel.layup_faces]
    normals = np.repeat(panel.trimesh.face_normals[panel.layup_faces], 4, axis=0)
    dev = convex.deviation(
        pieces, np.concatenate([top, top.mean(axis=1, keepdims=True)], axis=1).reshape(-1, 3), normals
    )
    assert np.abs(dev).max() < 1e-9  # the collision surface is the true one


def test_an_unwritable_cache_still_gives_the_pieces(tmp_path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder should be")
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.01))
    pieces = convex.decompose(box, cache=blocker / "convex")
    assert len(pieces) == 1 and not pieces.from_cache


def test_the_cache_folder_is_user_overridable(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv(convex.CACHE_ENV, str(tmp_path / "mine"))
    assert convex.cache_dir() == tmp_path / "mine" / "convex"
    monkeypatch.delenv(convex.CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert convex.cache_dir() == tmp_path / "xdg" / "afp-cell" / "convex"


def test_the_key_follows_the_content_and_the_settings() -> None:
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.01))
    moved = box.copy()
    moved.apply_translation((1e-6, 0.0, 0.0))
    key = convex.cache_key(box)
    assert key == convex.cache_key(box.copy())
    assert key != convex.cache_key(moved)
    assert key != convex.cache_key(box, QUICK)


def test_refinement_cuts_the_pieces_until_they_stand_within_the_tolerance(saddle) -> None:
    """Each cut piece is the hull of the solid inside one half of its parent: the union still holds the
    solid, and on the mesh's own vertices and face centroids no piece stands above it by more than the
    tolerance (or the pieces have reached their limit)."""
    mesh = saddle.trimesh
    samples = np.concatenate([mesh.vertices, mesh.triangles_center])
    normals = np.concatenate([mesh.vertex_normals, mesh.face_normals])
    coarse = saddle.convex_pieces
    before = convex.deviation(coarse, samples, normals)
    tolerance = 0.5 * float(before.max())
    settings = convex.Settings(tolerance=tolerance, max_pieces=16)
    vertices, faces = convex._refine(mesh, coarse.vertices, settings)
    fine = convex.ConvexPieces(vertices, faces, "", False, 0.0)
    after = convex.deviation(fine, samples, normals)
    assert len(coarse) < len(fine) <= 16
    assert after.min() > -ROUND
    assert after.max() <= tolerance + 1e-12 or len(fine) == 16
    # Each piece is wound outward (MuJoCo and `deviation` read the faces): positive volume.
    assert all(m.volume > 0 for m in fine.meshes())


def _roof(high_x: float) -> convex.ConvexPieces:
    """One piece over the slab 0 <= x, y <= 20 mm, 0 <= z <= 10 mm whose top rises to 10.1 mm at x = high_x."""
    low_x = 0.02 - high_x
    v = np.array(
        [[x, y, 0.0] for x in (0.0, 0.02) for y in (0.0, 0.02)]
        + [[high_x, y, 0.0101] for y in (0.0, 0.02)]
        + [[low_x, y, 0.01] for y in (0.0, 0.02)]
    )
    hull = trimesh.Trimesh(v).convex_hull
    return convex.ConvexPieces((np.asarray(hull.vertices),), (np.asarray(hull.faces),), "roof", False, 0.0)


def test_the_deviation_is_the_height_above_the_surface_along_its_normal() -> None:
    # 20 µm from the side the roof rises over, the side is the nearest face (20 µm away), but the roof stands
    # 99.9 µm above: the roller, meeting it along the normal, rides that high.
    roof = _roof(0.0)
    point, up = np.array([[2e-5, 0.01, 0.01]]), np.array([[0.0, 0.0, 1.0]])
    assert convex.deviation(roof, point, up)[0] == pytest.approx(1e-4 * (1 - 2e-5 / 0.02), abs=1e-12)
    # A point above every piece reads how far down the union is.
    assert convex.deviation(roof, point + [0.0, 0.0, 3e-4], up)[0] == pytest.approx(-3e-4 + 1e-4 * 0.999, abs=1e-12)
    # Stacked pieces along the normal chain: a second roof on top of the first adds its height.
    top = _roof(0.0)
    lifted = convex.ConvexPieces(
        (roof.vertices[0], top.vertices[0] + [0.0, 0.0, 9.99e-3]), (roof.faces[0], top.faces[0]), "two", False, 0.0
    )
    assert convex.deviation(lifted, point, up)[0] == pytest.approx(9.99e-3 + 1e-4 * 0.999, abs=1e-12)


def test_the_refinement_measures_along_the_normal() -> None:
    planes = convex._planes(_roof(0.0).vertices[0])
    point, up = np.array([[2e-5, 0.01, 0.01]]), np.array([[0.0, 0.0, 1.0]])
    assert convex._standing(point, up, planes)[0] == pytest.approx(1e-4 * 0.999, abs=1e-12)
    assert convex._standing(point + [0.0, 0.0, 1e-3], up, planes)[0] == -np.inf  # outside the piece


def _ell(folder: Path, settings: convex.Settings) -> MeshMandrel:
    """A 10 mm thick L of two 40 x 20 mm arms: its top is flat, and CoACD cuts it at the inner corner with a
    face through the whole thickness, which meets the top."""
    xy = 1e-3 * np.array([(0, 0), (40, 0), (40, 20), (20, 20), (20, 40), (0, 40)])
    cap = np.array([(0, 1, 2), (0, 2, 3), (0, 3, 4), (0, 4, 5)])
    v = np.concatenate([np.c_[xy, np.full(6, z)] for z in (0.0, 0.01)])
    sides = [(i, (i + 1) % 6, 6 + (i + 1) % 6) for i in range(6)] + [(i, 6 + (i + 1) % 6, 6 + i) for i in range(6)]
    solid = trimesh.Trimesh(v, np.concatenate([cap[:, ::-1], cap + 6, sides]))
    assert solid.is_watertight and solid.volume > 0
    path = folder / "ell.stl"
    if not path.exists():
        solid.export(path)
    return MeshMandrel(str(path), units="m", mount="file", collision=settings)


def _cut_on_top(mandrel: MeshMandrel) -> tuple[np.ndarray, np.ndarray]:
    """The middle of a cut face's edge on the flat top, and the face's normal (out of its piece)."""
    v, f = np.asarray(mandrel.trimesh.vertices), np.asarray(mandrel.trimesh.faces, np.int64)
    top = v[:, 2].max()
    for piece in mandrel.convex_pieces.vertices:
        hull = trimesh.Trimesh(piece).convex_hull
        inside = igl.signed_distance(hull.triangles_center, v, f)[0] < -1e-6
        for face in np.flatnonzero(inside & (np.abs(hull.face_normals[:, 2]) < 0.5)):
            corners = hull.triangles[face]
            edge = corners[np.abs(corners[:, 2] - top) < 1e-6]
            if len(edge) >= 2:
                return np.r_[edge[:, :2].mean(axis=0), top], hull.face_normals[face]
    raise AssertionError("no cut reaches the top")


def _worst_contact_tilt(mandrel: MeshMandrel, at: np.ndarray, across: np.ndarray) -> float:
    """Largest angle [deg] of a contact normal from the top's, a roller segment (radius 15 mm, 6 mm wide)
    pressed 3 µm into the top with its axis across the cut and its end face from 10 µm short of the cut to
    10 µm past it."""
    spec = mujoco.MjSpec()
    mandrel.add_to(spec.worldbody.add_body(name="chuck"))
    body = spec.worldbody.add_body(name="probe")
    body.add_freejoint()
    tilt = np.cross([0.0, 0.0, 1.0], across)
    quat = np.r_[np.cos(np.pi / 4), np.sin(np.pi / 4) * tilt / np.linalg.norm(tilt)]  # cylinder axis -> across
    body.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.015, 0.003, 0], quat=quat)
    model = spec.compile()
    data = mujoco.MjData(model)
    probe = model.geom("probe").id
    worst = 0.0
    for s in np.linspace(-1e-5, 1e-5, 41):
        data.qpos[:3] = at + (s - 0.003) * across + [0.0, 0.0, 0.015 - 3e-6]
        data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
        mujoco.mj_forward(model, data)
        for c in data.contact[: data.ncon]:
            if probe in (c.geom1, c.geom2):
                worst = max(worst, float(np.degrees(np.arccos(min(1.0, abs(c.frame[2]))))))
    return worst


def test_grown_pieces_show_the_roller_no_cut_face(tmp_path, monkeypatch) -> None:
    # Ungrown, a segment pressed into the flat top whose end face is past a cut by less than it is pressed in
    # reaches through the next piece's cut face and is pushed sideways (it rides on the cut as on a wall);
    # grown across their cuts and buried there, the pieces push only along the normal.
    monkeypatch.setenv(convex.CACHE_ENV, str(tmp_path))
    flat = _ell(tmp_path, replace(QUICK, overlap=0.0))
    assert len(flat.convex_pieces) > 1
    at, across = _cut_on_top(flat)
    assert _worst_contact_tilt(flat, at, across) > 45.0
    assert _worst_contact_tilt(_ell(tmp_path, QUICK), at, across) < 0.01


def _trough(slope: float) -> tuple[trimesh.Trimesh, tuple[np.ndarray, ...]]:
    """A 40 x 20 x 10 mm block whose top falls at ``slope`` to a valley along y at x = 0, meshed at 1 mm, and
    three convex pieces of it (the hulls of the solid in each): the block below a cut 1 mm under the valley,
    and the 1 mm slab above that cut either side of the valley."""
    w, half_y, depth, slab = 0.02, 0.01, 0.01, 0.001
    section = [(-w, -depth), (w, -depth), (w, w * slope), (0.0, 0.0), (-w, w * slope)]
    vertices = np.array([(x, y, z) for y in (-half_y, half_y) for x, z in section])
    fan = [(3, 4, 0), (3, 0, 1), (3, 1, 2)]  # the section from its valley corner, anticlockwise in x-z
    caps = fan + [(c + 5, b + 5, a + 5) for a, b, c in fan]
    sides = [t for i in range(5) for t in ((i, i + 5, (i + 1) % 5), ((i + 1) % 5, i + 5, (i + 1) % 5 + 5))]
    prism = trimesh.Trimesh(vertices, caps + sides)
    assert prism.is_volume and prism.volume > 0
    v, f = trimesh.remesh.subdivide_to_size(prism.vertices, prism.faces, 0.001)

    def extrude(points: list[tuple[float, float]]) -> np.ndarray:
        return np.array([(x, y, z) for x, z in points for y in (-half_y, half_y)])

    block = extrude([(-w, -depth), (w, -depth), (w, -slab), (-w, -slab)])
    left = extrude([(-w, -slab), (0.0, -slab), (0.0, 0.0), (-w, w * slope)])
    right = left * [-1.0, 1.0, 1.0]
    return trimesh.Trimesh(v, f), (block, left, right)


@pytest.mark.parametrize("slope", [0.0, 0.02])
def test_a_growth_that_would_bridge_a_valley_is_cut_back(slope) -> None:
    # The block under a slab thinner than the 2 mm growth grows up round it to the top: on a valley its hull
    # would bridge it (by 0.4 mm at slope 0.02). That growth is halved until the piece stands within the
    # tolerance again; the slab's pieces, whose own tops bound their growth, grow the whole 2 mm.
    mesh, pieces = _trough(slope)
    settings = replace(QUICK, tolerance=2.5e-5)
    grown = convex.ConvexPieces(*convex._overlap(mesh, pieces, settings), "", False, 0.0)
    x, y = np.meshgrid(np.linspace(-0.019, 0.019, 39), np.linspace(-0.009, 0.009, 7))
    top = np.c_[x.ravel(), y.ravel(), slope * np.abs(x.ravel())]
    normal = np.c_[-slope * np.sign(top[:, 0]), np.zeros(len(top)), np.ones(len(top))]
    assert convex.deviation(grown, top, normal).max() <= settings.tolerance
    assert grown.vertices[0][:, 2].max() > -0.0005  # the block did grow up across its cut at -1 mm
    assert grown.vertices[1][:, 0].max() == pytest.approx(settings.overlap, rel=1e-6)  # the slab, all 2 mm
    if slope > 0:
        planes, cut = convex._cut_faces(mesh, pieces[0])
        whole = convex._grown(mesh, pieces[0], planes, cut, settings.overlap, settings.bury)
        bridged = convex.ConvexPieces(*convex._hulls([whole, *pieces[1:]]), "", False, 0.0)
        assert convex.deviation(bridged, top, normal).max() > 10 * settings.tolerance


#: Piece 5 of the 200 mm concave cone's decomposition before `_pruned` (FORMAT 7), in the mandrel body's
#: frame, that body's pose, and a roller segment (cylinder) resting beside it, as in a run.
CONE_PIECE = Path(__file__).parent / "data" / "cone_r200_concave_piece5.npz"


def _cylinder_to_piece(vertices: np.ndarray, case, seg_pos: np.ndarray, seg_quat: np.ndarray) -> tuple[float, float]:
    """MuJoCo's distance from the cylinder to the piece's hull, and the true one [m], from the hull's
    vertices searched whole (not MuJoCo's graph)."""
    hull = ConvexHull(vertices)
    spec = mujoco.MjSpec()
    spec.option.ccd_tolerance, spec.option.ccd_iterations = 1e-9, 1000  # as the cell's (models/cell.xml)
    spec.add_mesh(
        name="piece",
        uservert=vertices.ravel().tolist(),
        userface=convex._faces(hull).ravel().tolist(),
        inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX,
    )
    body = spec.worldbody.add_body(pos=case["body_pos"], quat=case["body_quat"])
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="piece")
    radius, half = float(case["radius"]), float(case["half_length"])
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[radius, half, 0], pos=seg_pos, quat=seg_quat)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    found = mujoco.mj_geomDistance(model, data, 1, 0, 1e-3, None)
    # By duality, the distance between two separate convex solids is the widest gap between them along
    # any direction u: min over the hull's vertices of u·y less the cylinder's support c·u + r|u⊥| + h|u·a|.
    world = Rotation.from_quat(case["body_quat"], scalar_first=True).apply(vertices) + case["body_pos"]
    axis = Rotation.from_quat(seg_quat, scalar_first=True).apply([0.0, 0.0, 1.0])
    start = world.mean(axis=0) - seg_pos
    start /= np.linalg.norm(start)
    e1 = np.cross(start, axis)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(start, e1)

    def gap(v: np.ndarray) -> float:
        u = start + v[0] * e1 + v[1] * e2
        u /= np.linalg.norm(u)
        along = u @ axis
        reach = seg_pos @ u + radius * np.sqrt(max(0.0, 1.0 - along**2)) + half * abs(along)
        return float(np.min(world @ u) - reach)

    best = minimize(
        lambda v: -1e3 * gap(v),
        np.zeros(2),
        method="Nelder-Mead",
        options={"xatol": 1e-13, "fatol": 1e-13, "maxiter": 5000},
    )
    return found, gap(best.x)


def test_mujoco_finds_the_true_distance_to_a_pruned_piece() -> None:
    # MuJoCo climbs each mesh's hull graph (built by qhull in double precision) over its single-precision
    # vertices for the support point of its convex collision. On this piece, whose cut face leaves vertices
    # nanometres off their neighbours' planes, the climb stopped short and put a roller segment resting 95 µm
    # from it 116 µm away, past its detection gap: it fell into the part. Pruned, every distance is true.
    case = np.load(CONE_PIECE)
    original = np.asarray(case["vertices"], float)
    pruned = convex._pruned(original, convex.DEFAULT.flat)
    assert 4 <= len(pruned) < len(original)
    rng = np.random.default_rng(0)
    axis = Rotation.from_quat(case["seg_quat"], scalar_first=True).apply([0.0, 0.0, 1.0])
    for trial in range(12):
        # The resting pose and poses about it: along the axis, off the part, turned about the axis.
        pos = case["seg_pos"] + (0.0 if trial == 0 else 1) * (rng.uniform(-1e-3, 1e-3) * axis + rng.normal(0, 2e-5, 3))
        turn = Rotation.from_rotvec(axis * (0.0 if trial == 0 else rng.uniform(-0.01, 0.01)))
        quat = (turn * Rotation.from_quat(case["seg_quat"], scalar_first=True)).as_quat(scalar_first=True)
        found, true = _cylinder_to_piece(pruned, case, pos, quat)
        assert found == pytest.approx(true, abs=5e-7), trial  # 0.1 µm: MuJoCo's single-precision vertices
        # Pruning moved the piece's surface by about `flat`, no more.
        _, before = _cylinder_to_piece(original, case, pos, quat)
        assert 0.0 <= true - before < 2 * convex.DEFAULT.flat


def test_pruning_drops_the_vertices_that_stand_flat_and_keeps_the_corners() -> None:
    cube = np.array([[x, y, z] for x in (0.0, 0.01) for y in (0.0, 0.01) for z in (0.0, 0.01)])
    # A vertex a nanometre above the top's middle, one 0.3 µm out of an edge's middle, one 5 µm above a face.
    flat = np.array([[0.005, 0.005, 0.01 + 1e-9], [0.005, -3e-7, 0.0], [0.005, 0.005, -5e-6]])
    pruned = convex._pruned(np.vstack([cube, flat]), 1e-6)
    kept = {tuple(np.round(p, 12)) for p in pruned}
    assert kept == {tuple(np.round(p, 12)) for p in np.vstack([cube, flat[2:]])}
    # What is left stands at least `flat` above the hull of the rest, vertex by vertex.
    assert min(convex._height(pruned, i) for i in range(len(pruned))) >= 1e-6


def test_pruning_a_curved_cut_moves_the_hull_by_about_flat() -> None:
    # A cut face across a curved part: an arc of points 0.1 mm apart on a 20 mm radius (each stands about
    # 0.25 µm over the chord of its neighbours), a nanometre-noisy row beside it, and a base.
    t = np.linspace(-0.2, 0.2, 81)
    arc = np.c_[0.02 * np.sin(t), np.zeros_like(t), 0.02 * np.cos(t) - 0.02]
    noisy = arc + [0.0, 0.005, 0.0] + np.random.default_rng(1).normal(0.0, 1e-9, arc.shape)
    base = np.array([[x, y, -0.01] for x in (-0.005, 0.005) for y in (0.0, 0.005)])
    points = np.vstack([arc, noisy, base])
    pruned = convex._pruned(points, 1e-6)
    assert len(pruned) < len(points) / 2
    assert min(convex._height(pruned, i) for i in range(len(pruned))) >= 1e-6
    # Every point dropped lies within a few `flat` of what is kept: the hull shrank by that, no more.
    planes = ConvexHull(pruned).equations
    assert np.max(points @ planes[:, :3].T + planes[:, 3]) < 3e-6


def climb_misses(model: mujoco.MjModel, mesh: int, rng: np.random.Generator) -> float:
    """How far short of a mesh's extreme point MuJoCo's support search can stop [m], worst over random
    directions and directions square to its hull's edges (to 2048 of them; GJK asks along the faces of the
    Minkowski difference, which are square to an edge of either solid).

    MuJoCo climbs the mesh's hull graph (`mesh_graph`: per vertex its neighbours, by qhull) from vertex to
    higher neighbour (`mjc_hillclimbSupport`); it stops at a vertex none of whose neighbours is higher. On
    a true hull graph every such vertex is an extreme point."""
    graph = model.mesh_graph[model.mesh_graphadr[mesh] :]
    n = int(graph[0])
    edge_adr, global_id, edges = graph[2 : 2 + n], graph[2 + n : 2 + 2 * n], graph[2 + 2 * n :]
    adr = model.mesh_vertadr[mesh]
    points = model.mesh_vert[adr : adr + model.mesh_vertnum[mesh]][global_id].astype(float)
    stop = np.flatnonzero(edges[: n + 3 * int(graph[1])] < 0)  # each vertex's list ends with −1, in order
    neighbours = [edges[edge_adr[i] : stop[i]] for i in range(n)]
    start = np.r_[0, np.cumsum([len(x) for x in neighbours])[:-1]]
    flat = np.concatenate(neighbours)
    owner = np.repeat(np.arange(n), [len(x) for x in neighbours])
    ends = np.c_[owner, flat][owner < flat]
    ends = ends[rng.permutation(len(ends))[:2048]]  # a big smooth hull: a sample of its edges
    along = np.repeat(points[ends[:, 1]] - points[ends[:, 0]], 4, axis=0)
    directions = np.vstack([rng.normal(size=(1024, 3)), np.cross(along, rng.normal(size=along.shape))])
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    worst = 0.0
    for chunk in np.array_split(directions, max(1, len(directions) * len(flat) // 4_000_000)):
        height = chunk @ points.T
        higher = np.maximum.reduceat(height[:, flat], start, axis=1)  # each vertex's highest neighbour
        stuck = height >= higher
        worst = max(worst, float(np.where(stuck, height.max(axis=1, keepdims=True) - height, 0.0).max()))
    return worst


def test_a_flat_faced_part_in_single_precision_collides_as_its_corners(tmp_path) -> None:
    # A box with subdivided faces, turned and stored in single precision (as an STL is): its faces'
    # vertices stand nanometres off their planes and its hull keeps them; MuJoCo's climb over that hull
    # stops up to 0.3 m short of the extreme point. Decomposed (its own hull, pruned), it is its corners.
    size = np.array([0.3, 0.2, 0.02])
    turn = Rotation.from_rotvec([0.3, -0.5, 0.9])
    box = trimesh.creation.box(size)
    for _ in range(4):
        box = box.subdivide()
    mesh = trimesh.Trimesh(turn.apply(box.vertices).astype(np.float32).astype(float), box.faces)
    pieces = convex.decompose(mesh, cache=tmp_path)
    assert len(mesh.convex_hull.vertices) > 8 and len(pieces) == 1 and len(pieces.vertices[0]) == 8
    corners = turn.apply(trimesh.creation.box(size).vertices)
    assert np.abs(pieces.vertices[0][:, None] - corners[None]).max(axis=2).min(axis=1).max() < 1e-7
    # MuJoCo's climb over the unpruned hull stops 0.3 m short (MuJoCo 4.2); over the piece it never does.
    spec = mujoco.MjSpec()
    spec.add_mesh(
        name="piece",
        uservert=pieces.vertices[0].ravel().tolist(),
        userface=pieces.faces[0].ravel().tolist(),
        inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX,
    )
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="piece")
    assert climb_misses(spec.compile(), 0, np.random.default_rng(0)) < 1e-9
