"""Convex pieces of a mesh mandrel for MuJoCo's collision, by CoACD, cached on disk by content hash.

MuJoCo collides a mesh geom as its convex hull, which fills a concave mould's concavities. A mesh mandrel
collides instead as the union of convex pieces that CoACD (Wei et al., SIGGRAPH 2022) cuts it into: each
piece is the hull of a part of the solid, so the union holds the solid and a point in a concavity (above
the surface, below the whole hull) is free space. CoACD stops at a concavity relative to the mesh's size;
`_refine` then cuts every piece that still stands more than `Settings.tolerance` above the mesh in two,
until none does (or `Settings.max_pieces`), so the collision surface is within the tolerance of the
mesh's vertices and face centroids.

The decomposition takes seconds to minutes, so its result is cached: one ``.npz`` per mesh under
`cache_dir()`, named by the SHA-256 of the mesh's vertices and faces (in the mandrel frame, metres), the
decomposition's parameters, CoACD's version and `FORMAT`. An entry is written whole to a temporary file
beside it and renamed into place, so a killed run leaves no partial entry; an entry that fails to load,
names another key or fails its checksum is decomposed again and rewritten, never trusted.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
import time
import zipfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import coacd
import igl
import numpy as np
import scipy.sparse
import trimesh
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from cell import resources
from cell.math import as_batch

#: Environment variable that overrides the cache folder.
CACHE_ENV = "CELL_CACHE_DIR"
#: Version of an entry's layout and of the refinement that made it; a change makes every old entry a miss.
FORMAT = 8


@dataclass(frozen=True)
class Settings:
    """CoACD's parameters (its names; `cache_key` includes them all).

    Attributes:
        threshold: Concavity threshold that ends the cutting, relative to the mesh's size (CoACD: 0.01 to
            1, default 0.05). At 0.02 the bundled family panels collide within a fraction of a millimetre of
            their true top (measured, models/mandrels/README.md).
        mcts_iterations: Monte Carlo tree search iterations per cut (CoACD's default 150).
        mcts_nodes: Children explored per search node (default 20).
        mcts_max_depth: Cuts looked ahead (default 3).
        resolution: Surface samples of the concavity measure (default 2000).
        seed: Random seed: the same pieces on every run.
        tolerance: After CoACD, a piece whose surface stands more than this above the mesh's own
            vertices and face centroids inside it is cut in two, again and again (`_refine`) [m]: half the
            0.1 mm contact-error tolerance of the scenarios (scenarios/README.md).
        max_pieces: The refinement stops at this many pieces.
        overlap: Each piece then grows this far across its cut faces into its neighbours (`_overlap`) [m]:
            a few times the contact's depth, well under a roller segment.
        bury: ...buried this far below the surface there [m]: more than a pressed segment's depth in the
            pieces (about 3 µm at 8 N) plus CoACD's rounding of the surface (up to 6 µm below it).
        flat: Last, a vertex of a piece's hull (or of a convex mesh's own) that stands less than this
            above the hull of its other vertices is dropped, again and again (`_pruned`) [m]: the hull
            shrinks by about this much, and no two of its faces are left nearly coplanar, which MuJoCo's
            collision needs.
    """

    threshold: float = 0.02
    mcts_iterations: int = 150
    mcts_nodes: int = 20
    mcts_max_depth: int = 3
    resolution: int = 2000
    seed: int = 0
    tolerance: float = 2.5e-5
    max_pieces: int = 1024
    overlap: float = 2e-3
    bury: float = 2e-5
    flat: float = 1e-6


#: The settings mesh mandrels collide with.
DEFAULT = Settings()


@dataclass(frozen=True, eq=False)
class ConvexPieces:
    """A solid as the union of convex pieces.

    Attributes:
        vertices: Per piece, its hull's vertices (V_i, 3) [m].
        faces: Per piece, its hull's triangles (F_i, 3), indices into that piece's vertices.
        key: The cache key (hex SHA-256) of the mesh and parameters they came from.
        from_cache: True when read from the cache, False when decomposed now.
        seconds: Wall time to get them (decomposition or cache read) [s].
    """

    vertices: tuple[np.ndarray, ...]
    faces: tuple[np.ndarray, ...]
    key: str
    from_cache: bool
    seconds: float

    def __len__(self) -> int:
        return len(self.vertices)

    def meshes(self) -> list[trimesh.Trimesh]:
        """The pieces as trimesh solids [m]."""
        return [trimesh.Trimesh(v, f, process=False) for v, f in zip(self.vertices, self.faces, strict=True)]


def cache_dir() -> Path:
    """The cache folder: ``$CELL_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/afp-cell`` (``~/.cache/afp-cell``),
    with the convex pieces in its ``convex/`` subfolder."""
    root = os.environ.get(CACHE_ENV)
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        root = str(Path(xdg) / "afp-cell")
    return Path(root) / "convex"


def _coacd_version() -> str:
    try:
        return metadata.version("coacd")
    except metadata.PackageNotFoundError:
        return "unknown"


def cache_key(mesh: trimesh.Trimesh, settings: Settings = DEFAULT) -> str:
    """SHA-256 (hex) of the mesh's vertices and faces and of everything else the pieces depend on."""
    h = hashlib.sha256()
    h.update(f"cell-convex/{FORMAT}/coacd-{_coacd_version()}/{settings!r}".encode())
    h.update(np.ascontiguousarray(mesh.vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype="<i8").tobytes())
    return h.hexdigest()


def _checksum(vertices: tuple[np.ndarray, ...], faces: tuple[np.ndarray, ...]) -> str:
    h = hashlib.sha256()
    for v, f in zip(vertices, faces, strict=True):
        h.update(np.ascontiguousarray(v, dtype="<f8").tobytes())
        h.update(np.ascontiguousarray(f, dtype="<i8").tobytes())
    return h.hexdigest()


def read_entry(path: Path, key: str) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]] | None:
    """The pieces of a cache entry, or None when it is missing, unreadable, another key's or corrupt."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["key"]) != key:
                return None
            n = int(data["count"])
            vertices = tuple(np.asarray(data[f"v{i}"], float) for i in range(n))
            faces = tuple(np.asarray(data[f"f{i}"], np.int64) for i in range(n))
            checksum = str(data["checksum"])
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None
    if n == 0 or checksum != _checksum(vertices, faces):
        return None
    return vertices, faces


def _write(path: Path, key: str, vertices: tuple[np.ndarray, ...], faces: tuple[np.ndarray, ...]) -> None:
    """Write a cache entry atomically (a temporary file beside it, then a rename); a folder that cannot
    be written leaves the cache empty, not the run failed."""
    arrays: dict[str, Any] = {f"v{i}": v for i, v in enumerate(vertices)}
    arrays.update({f"f{i}": f for i, f in enumerate(faces)})
    arrays.update(key=np.array(key), count=np.array(len(vertices)), checksum=np.array(_checksum(vertices, faces)))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    except OSError:
        return
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide a shared cache from other users
        os.replace(tmp, path)
    except OSError:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def _coacd(mesh: trimesh.Trimesh, settings: Settings) -> tuple[np.ndarray, ...]:
    """CoACD on a manifold mesh (no remeshing preprocess: it would move the surface): each piece's hull
    vertices [m]."""
    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)),
        threshold=settings.threshold,
        preprocess_mode="off",
        resolution=settings.resolution,
        mcts_nodes=settings.mcts_nodes,
        mcts_iterations=settings.mcts_iterations,
        mcts_max_depth=settings.mcts_max_depth,
        seed=settings.seed,
    )
    return tuple(np.asarray(trimesh.Trimesh(v, f).convex_hull.vertices, float) for v, f in parts)


#: Points within this of a plane are on it [m].
_EPS = 1e-9


def _planes(points: np.ndarray) -> np.ndarray:
    """The outward face planes (K, 4) of the hull of ``points``: n . x + b <= 0 inside."""
    return np.unique(np.round(ConvexHull(points).equations, 12), axis=0)


def _inside(points: np.ndarray, planes: np.ndarray, eps: float = _EPS) -> np.ndarray:
    return np.all(points @ planes[:, :3].T + planes[:, 3] <= eps, axis=1)


def _clip(mesh: trimesh.Trimesh, planes: np.ndarray, corners: np.ndarray, n_own: int) -> np.ndarray:
    """The vertices of the solid's part inside the convex region ``planes`` (K, 4) with vertices
    ``corners`` (the first ``n_own`` of them the parent piece's own): the mesh's vertices in it, the
    mesh's edges' crossings of the region's faces, the region's edges' crossings of the mesh's
    triangles, and the region's corners inside the solid. Only mesh elements in the region's box count."""
    v = np.asarray(mesh.vertices)
    lo, hi = corners.min(axis=0) - 1e-6, corners.max(axis=0) + 1e-6
    box = np.all((v >= lo) & (v <= hi), axis=1)
    e = v[mesh.edges_unique]
    e = e[np.all((e.max(axis=1) >= lo) & (e.min(axis=1) <= hi), axis=1)]
    d0 = e[:, 0] @ planes[:, :3].T + planes[:, 3]
    d1 = e[:, 1] @ planes[:, :3].T + planes[:, 3]
    i, k = np.nonzero(d0 * d1 < 0)
    t = d0[i, k] / (d0[i, k] - d1[i, k])
    cross = e[i, 0] + t[:, None] * (e[i, 1] - e[i, 0])
    tri = mesh.triangles
    tri = tri[np.all((tri.max(axis=1) >= lo) & (tri.min(axis=1) <= hi), axis=1)]
    simplices = ConvexHull(corners).simplices
    seg = np.unique(
        np.sort(np.concatenate([simplices[:, [0, 1]], simplices[:, [1, 2]], simplices[:, [2, 0]]]), axis=1), axis=0
    )
    hits = _segment_hits(corners[seg[:, 0]], corners[seg[:, 1]], tri)
    # The parent piece's own vertices are points of the solid; a new corner on the cut counts when it is
    # inside or on the surface (winding number 1/2 there; a hair outside only grows the piece).
    own = np.zeros(len(corners), bool)
    own[:n_own] = True
    inner = corners[own | (igl.winding_number(v, np.asarray(mesh.faces, np.int64), corners) > 0.49)]
    return np.concatenate([v[box][_inside(v[box], planes)], cross[_inside(cross, planes, 1e-7)], hits, inner])


def _segment_hits(a: np.ndarray, b: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Where segments a-b (S, 3) cross triangles (T, 3, 3): Moller-Trumbore on every pair, (H, 3) [m]."""
    if len(a) == 0 or len(tri) == 0:
        return np.zeros((0, 3))
    d = (b - a)[:, None]  # (S, 1, 3)
    e1, e2 = (tri[:, 1] - tri[:, 0])[None], (tri[:, 2] - tri[:, 0])[None]  # (1, T, 3)
    p = np.cross(d, e2)
    det = np.einsum("stj,stj->st", np.broadcast_to(e1, p.shape), p)
    ok = np.abs(det) > 1e-18
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = a[:, None] - tri[None, :, 0]
    u = np.einsum("stj,stj->st", s, p) * inv
    q = np.cross(s, np.broadcast_to(e1, s.shape))
    w = np.einsum("stj,stj->st", np.broadcast_to(d, q.shape), q) * inv
    t = np.einsum("stj,stj->st", np.broadcast_to(e2, q.shape), q) * inv
    hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t >= 0) & (t <= 1)
    si, _ = np.nonzero(hit)
    return a[si] + t[hit][:, None] * (b - a)[si]


def _interval(points: np.ndarray, normals: np.ndarray, planes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the lines p + t n (points, unit normals (N, 3)) run inside the convex region ``planes`` (K, 4):
    t from (N,) to (N,) [m] (from > to: they miss it)."""
    a = normals @ planes[:, :3].T  # (N, K): the line's rate across each plane
    c = points @ planes[:, :3].T + planes[:, 3]  # its value at t = 0 (<= 0 inside)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -c / a
    t_from = np.where(a < -1e-12, t, -np.inf).max(axis=1)
    t_to = np.where(a > 1e-12, t, np.inf).min(axis=1)
    parallel_out = ((np.abs(a) <= 1e-12) & (c > _EPS)).any(axis=1)
    return np.where(parallel_out, np.inf, t_from), np.where(parallel_out, -np.inf, t_to)


def _standing(samples: np.ndarray, normals: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """How far the convex region's surface stands above each sample inside it along the sample's outward
    normal (S,) [m] (-inf for a sample outside it), in blocks of `_BLOCK` samples.

    The roller meets the collision surface along the part's normal: this is the height it rides above
    the true surface there. (The depth in the region, the distance to its nearest face, is near a cut the
    distance to the cut's face, not to the top: it read a piece standing 0.17 mm over the 400 mm twist as
    within 0.05 mm.)"""
    out = []
    for i in range(0, len(samples), _BLOCK):
        p, n = samples[i : i + _BLOCK], normals[i : i + _BLOCK]
        t_from, t_to = _interval(p, n, planes)
        inside = (t_from <= _EPS) & (t_to >= -_EPS)
        out.append(np.where(inside, np.maximum(t_to, 0.0), -np.inf))
    return np.concatenate(out) if out else np.zeros(0)


def _refine(
    mesh: trimesh.Trimesh, pieces: tuple[np.ndarray, ...], settings: Settings
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """Cut every piece whose surface stands more than ``settings.tolerance`` above the mesh in two.

    How far a piece stands above the mesh is measured at the mesh's vertices and face centroids inside
    it, and at the mesh's points under its hull's faces (`_with_under`), along their outward normals
    (`_standing`). A piece P is the hull of a part of the solid, so the
    solid's part inside P has P as its hull, and a plane through the sample P stands highest above splits
    it into the hulls of the solid inside either half (`_clip`): their union still holds the solid, and
    each lies inside P. Of the three principal axes of P's vertices, the cut's normal is the one that
    leaves the lower highest standing.

    Returns:
        Per piece, its hull's vertices and triangles.
    """
    samples, normals = _samples(mesh)
    done: list[np.ndarray] = []
    todo = list(pieces)
    while todo:
        piece = todo.pop(0)
        planes = _planes(piece)
        # Only the samples in the piece's box can be inside it, or inside its halves.
        box = _in_box(samples, piece, 0.0)
        local, local_n = _with_under(mesh, piece, samples[box], normals[box])
        depth = _standing(local, local_n, planes)
        if len(local) == 0 or depth.max() <= settings.tolerance or len(done) + len(todo) + 2 > settings.max_pieces:
            done.append(piece)
            continue
        origin = local[np.argmax(depth)]
        centred = piece - piece.mean(axis=0)
        best: tuple[float, list[np.ndarray]] | None = None
        for axis in np.linalg.svd(centred, full_matrices=False)[2]:
            halves = []
            for sign in (1.0, -1.0):
                cut = np.r_[sign * axis, -sign * axis @ origin]
                region = np.vstack([planes, cut])
                corners, n_own = _corners(piece, cut)
                part = _clip(mesh, region, corners, n_own)
                if len(part) >= 4 and np.linalg.matrix_rank(part - part.mean(axis=0), tol=1e-7) == 3:
                    halves.append(part)
            if len(halves) < 2:
                continue
            worst = max(float(_standing(*_with_under(mesh, h, local, local_n), _planes(h)).max()) for h in halves)
            if best is None or worst < best[0]:
                best = (worst, halves)
        if best is None:
            done.append(piece)
            continue
        todo.extend(best[1])
    return _hulls(done)


def _samples(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Where a piece's standing above the mesh is measured (`_refine`, `_overlap`): the mesh's vertices and
    face centroids, (S, 3) [m], with their outward normals (S, 3)."""
    return (
        np.concatenate([mesh.vertices, mesh.triangles_center]),
        np.concatenate([mesh.vertex_normals, mesh.face_normals]),
    )


def _in_box(points: np.ndarray, piece: np.ndarray, pad: float) -> np.ndarray:
    """(N,) bool: the points in the piece's bounding box grown by ``pad`` (and 1 µm) [m]."""
    lo, hi = piece.min(axis=0) - pad - 1e-6, piece.max(axis=0) + pad + 1e-6
    return np.all((points >= lo) & (points <= hi), axis=1)


def _with_under(
    mesh: trimesh.Trimesh, piece: np.ndarray, samples: np.ndarray, normals: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The samples and normals, and the mesh's points under the piece: the closest point of the mesh to each
    of its hull's triangle centroids, with that face's normal. A thin piece may hold no vertex or centroid
    of the mesh and still bridge high over it (a 0.6 mm slab of a wave panel stood 0.15 mm above it)."""
    hull = ConvexHull(piece)
    centroids = hull.points[hull.simplices].mean(axis=1)
    _, face, point = igl.point_mesh_squared_distance(centroids, np.asarray(mesh.vertices), np.asarray(mesh.faces))
    return np.concatenate([samples, point]), np.concatenate([normals, mesh.face_normals[face]])


def _hulls(pieces: list[np.ndarray]) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """Per piece (its points), its hull's vertices and outward triangles."""
    hulls = [ConvexHull(p) for p in pieces]
    return tuple(h.points[h.vertices] for h in hulls), tuple(_faces(h) for h in hulls)


def _overlap(
    mesh: trimesh.Trimesh, vertices: tuple[np.ndarray, ...], settings: Settings
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """Each piece grown across its cut faces into its neighbours, `settings.overlap` deep and buried
    `settings.bury` below the surface there, so that no cut face meets the surface.

    Two pieces that meet at a cut share its face, and its edge on the surface: a roller segment pressed
    into one of them (microns: the contact is soft) reaches through the other's cut face there, and MuJoCo
    gives that contact the smallest way out, sideways through the cut. The segment's end then rides on the
    cut as on a wall, and its rim knocks on every cut it rolls over: the compound collider's internal
    edges (the CoACD issue "internal overlap"). Grown, a piece's cut face lies inside its neighbour, with its
    edge below the neighbour's surface by more than a pressed segment's depth, so the segment meets only
    the pieces' tops.

    A piece's cut faces are its hull's planes that lie inside the solid or stand across its surface
    (`_cut_faces`). The growth is the solid's part within the growth's depth beyond them (`_grown`). Where
    the neighbour across a cut is thinner than the depth, the growth reaches round it to the surface
    beyond, and the grown hull can bridge over the part (0.36 mm above a concave twist, under a 2.4 mm
    thin neighbour): so the grown piece's standing above the mesh is measured as `_refine` measures it,
    and a growth standing higher than the tolerance (or than the piece itself, where the refinement
    stopped at `max_pieces`) is halved, at most `_GROWTH_HALVINGS` times, before the piece is kept ungrown.
    The grown piece stays inside the solid's hull and holds the piece, so the union still holds the solid.
    """
    if settings.overlap <= 0 or len(vertices) < 2:
        return _hulls([_pruned(p, settings.flat) for p in vertices])
    samples, normals = _samples(mesh)
    out = []
    for piece in vertices:
        planes, cut = _cut_faces(mesh, piece)
        if not cut.any():
            out.append(piece)
            continue
        box = _in_box(samples, piece, settings.overlap)
        local, local_n = samples[box], normals[box]
        limit = max(
            settings.tolerance, float(_standing(*_with_under(mesh, piece, local, local_n), _planes(piece)).max())
        )
        kept = piece
        for halving in range(_GROWTH_HALVINGS + 1):
            grown = _grown(mesh, piece, planes, cut, settings.overlap / 2**halving, settings.bury)
            if float(_standing(*_with_under(mesh, grown, local, local_n), _planes(grown)).max()) <= limit:
                kept = grown
                break
        out.append(kept)
    return _hulls([_pruned(p, settings.flat) for p in out])


def _pruned(points: np.ndarray, flat: float) -> np.ndarray:
    """The vertices of the points' hull less every vertex that stands less than ``flat`` above the hull of
    the others [m], dropped lowest first until none does, so no two faces of the hull are nearly coplanar.

    A cut through a curved part leaves its hull with vertices nanometres off the planes of their
    neighbours, and so does a flat face of a part stored in single precision. MuJoCo builds each mesh's
    hull graph with qhull from the vertices in double precision and climbs it over the vertices in single
    precision to find the support point of the convex collision (`mjc_hillclimbSupport`); on such a hull
    the climb stops at a vertex that is no extreme point in a direction square to a nearly flat edge, and
    its distance is wrong: on the 200 mm concave cone a roller segment 95 µm from a piece was found 116 µm
    away, past its detection gap, and the segment fell into the part. Where no vertex stands lower than
    ``flat`` over the others' hull, every climb ends at the extreme point (tested on the shipped entries).

    A vertex's height over the others' hull depends only on its neighbours on the hull (removed, it leaves
    a hole that the hull of the rest closes over them), so each round drops, lowest first, low vertices
    no two of which are within two edges of each other (each drop is then exact, as if alone), and
    measures again only the vertices near a drop."""
    p = np.asarray(points, float)
    height = np.zeros(len(p))
    stale = np.ones(len(p), dtype=bool)
    while len(p) > 4:
        hull = ConvexHull(p)
        if len(hull.vertices) < len(p):  # points inside or on the others' hull (within qhull's rounding)
            p, height, stale = (
                p[np.sort(hull.vertices)],
                np.zeros(len(hull.vertices)),
                np.ones(len(hull.vertices), bool),
            )
            continue
        ring = _rings(hull.simplices, len(p))
        for i in np.flatnonzero(stale):
            height[i] = _height(p, int(i), ring[i])
        blocked = np.zeros(len(p), dtype=bool)
        drop: list[int] = []
        for i in np.argsort(height, kind="stable"):
            if height[i] >= flat or len(p) - len(drop) <= 4:
                break
            if not blocked[i]:
                drop.append(int(i))
                blocked[ring[i]] = True
        if not drop:
            break
        keep = np.ones(len(p), dtype=bool)
        keep[drop] = False
        p, height, stale = p[keep], height[keep], blocked[keep]
    return p


def _rings(simplices: np.ndarray, n: int) -> list[np.ndarray]:
    """Per vertex of a hull (its ``simplices`` over ``n`` vertices), itself and the vertices within two
    edges of it, sorted."""
    edges = np.unique(np.sort(simplices[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    both = np.vstack([edges, edges[:, ::-1]])
    adjacency = scipy.sparse.csr_matrix((np.ones(len(both)), (both[:, 0], both[:, 1])), shape=(n, n))
    near = (adjacency + adjacency @ adjacency + scipy.sparse.identity(n)).tocsr()
    return [near.indices[near.indptr[i] : near.indptr[i + 1]] for i in range(n)]


def _height(points: np.ndarray, i: int, ring: np.ndarray | None = None) -> float:
    """How far point ``i`` stands above the hull of the other points [m] (negative inside it): above the
    hull of its ``ring`` (`_rings`; without it, all the others), which closes over its neighbours."""
    others = np.delete(points, i, axis=0) if ring is None else points[ring[ring != i]]
    try:
        planes = ConvexHull(others).equations
    except QhullError:  # the ring is flat: measure over all the others
        if ring is None:
            raise
        return _height(points, i)
    return float(np.max(planes[:, :3] @ points[i] + planes[:, 3]))


def _cut_faces(mesh: trimesh.Trimesh, piece: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The piece's hull's face planes (K, 4) and which are cut faces (K,) bool: a plane any of whose
    triangles has its centroid inside the solid (deeper than `_EPS`), or stands across the surface there
    (its normal more than `_WALL_DEG` from the mesh's at the closest point: a wall, not the top).

    Per plane, not per triangle, and by the angle as well as the depth: where a cut face's edge on the
    surface curves, qhull splits the face into triangles some of which span only points of that edge, and
    their centroids lie on the surface; and a cut face that is not quite flat is split into planes a few
    hundredths of a degree apart, one of them such a triangle. Left in place, its plane held the whole cut
    face where it was (a piece of the 200 mm concave cone kept a 20 mm high wall at its cut, and a roller
    segment's end rode against it, 0.14 mm off its path, for a whole course)."""
    hull = ConvexHull(piece)
    planes, index = np.unique(np.round(hull.equations, 12), axis=0, return_inverse=True)
    centroids = hull.points[hull.simplices].mean(axis=1)
    v, f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    depth, face = igl.signed_distance(centroids, v, f)[:2]
    across = np.einsum("ij,ij->i", hull.equations[:, :3], mesh.face_normals[face]) < np.cos(np.radians(_WALL_DEG))
    flagged = (depth < -_EPS) | across
    return planes, np.bincount(index.ravel(), weights=flagged, minlength=len(planes)) > 0


#: A hull face whose normal is this far from the part's is a wall across the surface [deg]. A piece's top
#: facets follow the part within a degree or two (`_refine`); its cut faces stand near square to it.
_WALL_DEG = 45.0


#: How often `_overlap` halves a growth that stands too high before it keeps the piece ungrown.
_GROWTH_HALVINGS = 3


def _grown(
    mesh: trimesh.Trimesh, piece: np.ndarray, planes: np.ndarray, cut: np.ndarray, depth: float, bury: float
) -> np.ndarray:
    """The piece's points and the solid's part within ``depth`` beyond its cut faces (``cut``, a mask of
    its hull's face ``planes``) as far as its other faces allow (`_clip`), each of those moved ``bury``
    into the solid along the normal of the nearest face of the mesh [m]."""
    grown_planes = planes.copy()
    grown_planes[cut, 3] -= depth
    corners = HalfspaceIntersection(grown_planes, piece.mean(axis=0)).intersections
    part = _clip(mesh, grown_planes, corners, 0)
    beyond = part[~_inside(part, planes, 1e-7)]
    if len(beyond):
        _, face, _ = igl.point_mesh_squared_distance(beyond, np.asarray(mesh.vertices), np.asarray(mesh.faces))
        beyond = beyond - bury * mesh.face_normals[face]
    return np.concatenate([piece, beyond])


def _corners(piece: np.ndarray, cut: np.ndarray) -> tuple[np.ndarray, int]:
    """The vertices of the piece's hull cut by the plane ``cut`` (4,) on its inner side: the piece's own
    vertices there first, then the cut's crossings of its edges; and how many are its own."""
    hull = ConvexHull(piece)
    v = hull.points
    keep = v[hull.vertices][v[hull.vertices] @ cut[:3] + cut[3] <= 0]
    edges = np.unique(
        np.sort(
            np.concatenate([hull.simplices[:, [0, 1]], hull.simplices[:, [1, 2]], hull.simplices[:, [2, 0]]]), axis=1
        ),
        axis=0,
    )
    d = v @ cut[:3] + cut[3]
    a, b = edges[:, 0], edges[:, 1]
    crossing = d[a] * d[b] < 0
    t = d[a][crossing] / (d[a][crossing] - d[b][crossing])
    on = v[a][crossing] + t[:, None] * (v[b][crossing] - v[a][crossing])
    return np.concatenate([keep, on]), len(keep)


def _faces(hull: ConvexHull) -> np.ndarray:
    """The hull's triangles as indices into its own vertices, wound outward."""
    index = np.full(len(hull.points), -1)
    index[hull.vertices] = np.arange(len(hull.vertices))
    faces = index[hull.simplices]
    tri = hull.points[hull.simplices]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, hull.equations[:, :3]) < 0
    faces[flip] = faces[flip][:, ::-1]
    return faces.astype(np.int64)


def decompose(
    mesh: trimesh.Trimesh, settings: Settings = DEFAULT, cache: Path | None = None, *, prebuilt: bool = True
) -> ConvexPieces:
    """The convex pieces of a closed mesh [m], from the cache (the user's, then the pre-built entries shipped
    with cell) or decomposed now (and cached).

    Args:
        mesh: A watertight, consistently wound solid [m] (in the frame the pieces are wanted in).
        settings: CoACD's parameters.
        cache: The cache folder (default `cache_dir()`).
        prebuilt: Also look among the entries shipped with cell (off: a cold decomposition, `cell bench`).

    Returns:
        The pieces, with their cache key and whether they came from the cache.
    """
    start = time.perf_counter()
    key = cache_key(mesh, settings)
    path = (cache or cache_dir()) / f"{key}.npz"
    # The user's cache first, then the entries shipped with cell (`resources.convex_path`, same key and checks).
    hit = read_entry(path, key) or (read_entry(resources.convex_path() / f"{key}.npz", key) if prebuilt else None)
    if hit is not None:
        return ConvexPieces(hit[0], hit[1], key, True, time.perf_counter() - start)
    vertices: tuple[np.ndarray, ...]
    faces: tuple[np.ndarray, ...]
    if trimesh.convex.is_convex(mesh):  # its own hull: nothing to cut, only the flat vertices to drop
        vertices, faces = _hulls([_pruned(np.asarray(mesh.convex_hull.vertices, float), settings.flat)])
    else:
        vertices, faces = _overlap(mesh, _refine(mesh, _coacd(mesh, settings), settings)[0], settings)
    _write(path, key, vertices, faces)
    return ConvexPieces(vertices, faces, key, False, time.perf_counter() - start)


def deviation(pieces: ConvexPieces, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """How far the surface of the pieces' union stands above points of the true surface along their
    outward normals, (N,) [m] (negative: below them).

    A roller meets the collision surface along the part's normal, so this is the height it rides above
    the part (or sinks into it) there: along the line p + t n, the end of the union's stretch that holds
    p (the pieces' stretches chained where they meet), or, for a point outside every piece, minus the
    distance down to the union. Pieces farther than `_REACH` from a point are not looked at: a height
    past it reads as at least that, and a point with no piece within it reads -inf.
    """
    p = as_batch(points, (3,), "points")
    n = np.asarray(normals, float).reshape(p.shape)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    spans_from, spans_to = [], []
    for vertices in pieces.vertices:
        lo, hi = vertices.min(axis=0) - _REACH, vertices.max(axis=0) + _REACH
        near = np.flatnonzero(np.all((p >= lo) & (p <= hi), axis=1))
        t_from, t_to = np.full(len(p), np.inf), np.full(len(p), -np.inf)
        if len(near):
            planes = _planes(vertices)  # qhull's planes: a sliver triangle's own normal can be zero
            for k in range(0, len(near), _BLOCK):
                rows = near[k : k + _BLOCK]
                t_from[rows], t_to[rows] = _interval(p[rows], n[rows], planes)
        spans_from.append(t_from)
        spans_to.append(t_to)
    a, b = np.array(spans_from).T, np.array(spans_to).T  # (N, pieces)
    hit = a <= b
    top = np.where(hit & (a <= _EPS) & (b >= -_EPS), b, -np.inf).max(axis=1, initial=-np.inf)
    while True:  # chain the stretches that meet the one reached so far
        more = np.where(hit & (a <= top[:, None] + _EPS), b, -np.inf).max(axis=1, initial=-np.inf)
        grown = np.maximum(top, more)
        if np.array_equal(grown, top):
            break
        top = grown
    below = np.where(hit & (b < 0), b, -np.inf).max(axis=1, initial=-np.inf)
    return np.where(np.isfinite(top), np.maximum(top, 0.0), below)


#: How far from a point `deviation` looks for pieces [m].
_REACH = 0.02
#: Points per block in `deviation`.
_BLOCK = 4096


__all__ = [
    "CACHE_ENV",
    "DEFAULT",
    "FORMAT",
    "ConvexPieces",
    "Settings",
    "cache_dir",
    "cache_key",
    "decompose",
    "read_entry",
    "deviation",
]
