"""Fast exact queries on a triangle mesh: closest points, signs, ray casts and smooth normals.

The closest points and ray casts come from libigl's AABB tree (`igl.AABB`, built once per mesh), which is
exact in double precision. The sign of a distance is the angle-weighted pseudonormal test of Bærentzen
and Aanæs (2005), exact for a closed, consistently wound mesh: the outward side of the closest feature (face,
edge or vertex) at the closest point. The smooth normal interpolates per-corner normals (Max 1999 weights,
exact for vertices on a sphere) barycentrically at the closest point; corners on either side of an edge
sharper than the crease angle belong to different smoothing groups and are not averaged.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import igl
import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

#: A barycentric coordinate below this puts the closest point on the opposite edge (for the sign).
_ON_EDGE = 1e-9
#: Trees over face subsets kept per mesh (the layup surface's and a few per-course ones).
_KEPT = 16
#: Batches at least this large are queried in Morton (Z-curve) order of their points.
_SORT_FROM = 2048


def _morton_order(points: np.ndarray) -> np.ndarray:
    """The order (N,) of points (N, 3) along a Z-order curve over their bounding box (10 bits per axis)."""
    lo = points.min(axis=0)
    span = max(float(np.ptp(points, axis=0).max()), 1e-300)
    cell = np.clip((points - lo) * (1023.0 / span), 0, 1023).astype(np.uint64)
    key = np.zeros(len(points), np.uint64)
    for axis in range(3):
        x = cell[:, axis]
        # Spread the 10 bits of x to every third bit (the standard magic-number interleave).
        x = (x | (x << np.uint64(16))) & np.uint64(0x030000FF)
        x = (x | (x << np.uint64(8))) & np.uint64(0x0300F00F)
        x = (x | (x << np.uint64(4))) & np.uint64(0x030C30C3)
        x = (x | (x << np.uint64(2))) & np.uint64(0x09249249)
        key |= x << np.uint64(axis)
    return np.argsort(key, kind="stable")


@dataclass(frozen=True, eq=False)
class Closest:
    """Closest points on a mesh, batched over N query points.

    Attributes:
        point: Closest points (N, 3) [m].
        distance: Unsigned distances (N,) [m].
        face: Index (N,) of the face the closest point lies on (into the full mesh's faces).
        bary: Barycentric coordinates (N, 3) of the closest point in that face.
    """

    point: np.ndarray
    distance: np.ndarray
    face: np.ndarray
    bary: np.ndarray


@dataclass(frozen=True, eq=False)
class RayHits:
    """First hits of N rays on a mesh.

    Attributes:
        hit: True (N,) where the ray meets the mesh.
        point: Hit points (N, 3) [m]; NaN where there is no hit.
        t: Distance along the (unit) ray direction (N,) [m]; inf where there is no hit.
        face: Hit face index (N,); -1 where there is no hit.
    """

    hit: np.ndarray
    point: np.ndarray
    t: np.ndarray
    face: np.ndarray


class MeshIndex:
    """An AABB tree over some faces of a mesh, with the mesh's normals for signs and smooth normals.

    Args:
        mesh: The mesh [m], consistently wound with outward normals (its cached adjacency is reused).
        crease_angle: Dihedral angle [rad] above which an edge is sharp (not smoothed across).
    """

    def __init__(self, mesh: trimesh.Trimesh, crease_angle: float) -> None:
        self.mesh = mesh
        self.crease_angle = crease_angle
        self.vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        self.face_normals = _face_normals(self.vertices, self.faces)
        # A face of zero area adds no closest point its neighbours lack (and has no normal): not in a tree.
        self._usable = np.linalg.norm(self.face_normals, axis=1) > 0.5
        self._trees: dict[object, tuple[igl.AABB, np.ndarray, np.ndarray]] = {}
        self._keys: dict[int, tuple[np.ndarray, object]] = {}

    @cached_property
    def corner_normals(self) -> np.ndarray:
        """Smooth per-corner unit normals (F, 3, 3) (`corner_normals`)."""
        return corner_normals(self.mesh, self.crease_angle, self.face_normals)

    @cached_property
    def vertex_pseudonormals(self) -> np.ndarray:
        """Angle-weighted vertex normals (V, 3), for the sign at a vertex."""
        return igl.per_vertex_normals(
            self.vertices, self.faces, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE, self.face_normals
        )

    @cached_property
    def edge_pseudonormals(self) -> np.ndarray:
        """Per face edge (3 F, 3), the sum of the normals of the faces that share it, for the sign on an
        edge; edge 3 f + k runs from vertex k of face f to vertex k + 1 (trimesh's ``edges`` order)."""
        inverse = self.mesh.edges_unique_inverse
        return _sum_rows(inverse, np.repeat(self.face_normals, 3, axis=0), len(self.mesh.edges_unique))[inverse]

    def _tree(self, faces: np.ndarray | None) -> tuple[igl.AABB, np.ndarray, np.ndarray]:
        """The tree over ``faces`` (None: every usable face), built on first use and kept."""
        if faces is None:
            key: object = "all"
        elif id(faces) in self._keys and self._keys[id(faces)][0] is faces:
            key = self._keys[id(faces)][1]  # the same array again (the layup faces): no hashing
        else:
            key = (len(faces), hash(faces.tobytes()))
            self._keys[id(faces)] = (faces, key)  # holding the array keeps its id from being reused
            if len(self._keys) > _KEPT:
                self._keys.pop(next(iter(self._keys)))
        if key not in self._trees:
            if len(self._trees) > _KEPT:  # the oldest subset's tree goes (the whole mesh's stays)
                self._trees.pop(next(k for k in self._trees if k != "all"))
            sub = np.flatnonzero(self._usable) if faces is None else faces[self._usable[faces]]
            sub_faces = np.ascontiguousarray(self.faces[sub])
            tree = igl.AABB()
            tree.init(self.vertices, sub_faces)
            self._trees[key] = (tree, sub_faces, sub)
        return self._trees[key]

    def closest(self, points: np.ndarray, faces: np.ndarray | None = None) -> Closest:
        """Exact closest points on the mesh (or on ``faces`` only) to points (N, 3) [m]."""
        p = np.ascontiguousarray(points, dtype=np.float64)
        tree, sub_faces, sub = self._tree(faces)
        if len(p) == 0:
            return Closest(np.zeros((0, 3)), np.zeros(0), np.zeros(0, int), np.zeros((0, 3)))
        order = _morton_order(p) if len(p) >= _SORT_FROM else None
        if order is None:
            sq, local, cp = tree.squared_distance(self.vertices, sub_faces, p)
        else:  # nearby queries one after another: the tree's nodes stay in cache (3x faster, measured)
            sq_s, local_s, cp_s = tree.squared_distance(self.vertices, sub_faces, np.ascontiguousarray(p[order]))
            sq, local, cp = np.empty_like(sq_s), np.empty_like(local_s), np.empty_like(cp_s)
            sq[order], local[order], cp[order] = sq_s, local_s, cp_s
        face = sub[local]
        tri = self.vertices[self.faces[face]]
        bary = igl.barycentric_coordinates(cp, tri[:, 0].copy(), tri[:, 1].copy(), tri[:, 2].copy())
        bary = np.clip(bary, 0.0, 1.0)
        bary /= bary.sum(axis=1, keepdims=True)
        return Closest(point=cp, distance=np.sqrt(np.maximum(sq, 0.0)), face=face, bary=bary)

    def smooth_normal(self, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """Unit normals (N, 3) interpolated from the corner normals of ``face`` (N,) at ``bary`` (N, 3)."""
        n = np.einsum("nk,nkc->nc", bary, self.corner_normals[face])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return np.where(length > 1e-12, n / np.maximum(length, 1e-300), self.face_normals[face])

    def outside(self, points: np.ndarray, c: Closest) -> np.ndarray:
        """True (N,) where a point is on the outer side of the mesh at its closest point ``c``.

        The angle-weighted pseudonormal of the closest feature (face interior, edge or vertex), exact for a
        closed, consistently wound mesh; for an open mesh, the side its faces' normals point to.
        """
        zero = c.bary < _ON_EDGE
        count = zero.sum(axis=1)
        n = self.face_normals[c.face].copy()
        # On an edge: the coordinate of the opposite vertex is zero; edge k joins vertices k and k + 1.
        edge = count == 1
        if edge.any():
            opposite = np.argmax(zero[edge], axis=1)
            n[edge] = self.edge_pseudonormals[3 * c.face[edge] + (opposite + 1) % 3]
        vertex = count >= 2
        if vertex.any():
            corner = np.argmax(c.bary[vertex], axis=1)
            n[vertex] = self.vertex_pseudonormals[self.faces[c.face[vertex], corner]]
        return np.einsum("ij,ij->i", np.asarray(points) - c.point, n) >= 0

    def ray_cast(self, origins: np.ndarray, directions: np.ndarray) -> RayHits:
        """First hits of rays (N, 3) from ``origins`` along ``directions`` (any length) [m]."""
        o = np.ascontiguousarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        d = np.ascontiguousarray(d / np.linalg.norm(d, axis=1, keepdims=True))
        tree, sub_faces, sub = self._tree(None)
        if len(o) == 0:
            return RayHits(np.zeros(0, bool), np.zeros((0, 3)), np.zeros(0), np.zeros(0, int))
        local, t, _ = tree.intersect_ray_first(self.vertices, sub_faces, o, d)
        hit = (local >= 0) & np.isfinite(t)
        face = np.where(hit, sub[np.maximum(local, 0)], -1)
        # igl finds the face; the distance to its plane is recomputed in double precision (igl's t is
        # good to about 1e-8 m).
        n, v0 = self.face_normals[np.maximum(face, 0)], self.vertices[self.faces[np.maximum(face, 0), 0]]
        along = np.einsum("ij,ij->i", n, d)
        exact = np.einsum("ij,ij->i", n, v0 - o) / np.where(along != 0, along, 1.0)
        t = np.where(hit, np.where(along != 0, exact, t), np.inf)
        point = np.where(hit[:, None], o + np.where(hit, t, 0.0)[:, None] * d, np.nan)
        return RayHits(hit=hit, point=point, t=t, face=face)


def _sum_rows(index: np.ndarray, rows: np.ndarray, n: int) -> np.ndarray:
    """Sums (n, 3) of ``rows`` (M, 3) by ``index`` (M,): ``np.add.at``, as three faster bincounts."""
    return np.column_stack([np.bincount(index, weights=rows[:, k], minlength=n) for k in range(3)])


def _face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit face normals (F, 3) from the winding; zero for a face of zero area."""
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 0, n / np.where(length > 0, length, 1.0), 0.0)


def corner_normals(mesh: trimesh.Trimesh, crease_angle: float, face_normals: np.ndarray | None = None) -> np.ndarray:
    """Per-corner unit normals (F, 3, 3): corner k of face f is ``out[f, k]``.

    The corners around a vertex fall into smoothing groups: two faces that share an edge at a dihedral
    angle of at most ``crease_angle`` [rad] put their corners at both of its vertices in one group. A
    group's normal is the sum of its faces' normals weighted by Max's (1999) weights, the corner's edge
    vectors' cross product over their squared lengths, which is exact for vertices on a sphere and second
    order on any smooth surface. With ``crease_angle = 0`` every corner keeps its face's normal.

    A vertex on a crease (or a corner) has only part of its fan in each group, where those weights are
    one-sided, first order in the facet size: there the group's normal comes from a least-squares
    quadric through the vertex, fitted to the nearby vertices of the group's smooth region
    (`_fit_normals`).
    """
    v, f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    n_f = len(f)
    tri = v[f]
    e_next = tri[:, [1, 2, 0]] - tri  # corner k: towards vertex k + 1
    e_prev = tri[:, [2, 0, 1]] - tri  # corner k: towards vertex k - 1
    # A triangle's corners share one edge cross product, e_next x e_prev = (v1 - v0) x (v2 - v0).
    cross = np.cross(e_next[:, 0], e_prev[:, 0])[:, None, :]
    scale = np.einsum("fkc,fkc->fk", e_next, e_next) * np.einsum("fkc,fkc->fk", e_prev, e_prev)
    weighted = np.where(scale[..., None] > 0, cross / np.where(scale > 0, scale, 1.0)[..., None], 0.0)
    own = _face_normals(v, f) if face_normals is None else face_normals
    # Smoothing groups: connected components of corners joined across smooth edges.
    pairs = np.asarray(mesh.face_adjacency, np.int64).reshape(-1, 2)
    angles = np.asarray(mesh.face_adjacency_angles, float)
    shared = np.asarray(mesh.face_adjacency_edges, np.int64).reshape(-1, 2)
    smooth = angles <= crease_angle
    pairs, shared = pairs[smooth], shared[smooth]
    rows, cols = [], []
    for k in range(2):
        a = shared[:, k]
        ca = 3 * pairs[:, 0] + np.argmax(f[pairs[:, 0]] == a[:, None], axis=1)
        cb = 3 * pairs[:, 1] + np.argmax(f[pairs[:, 1]] == a[:, None], axis=1)
        rows.append(ca)
        cols.append(cb)
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(r)), (r, c)), shape=(3 * n_f, 3 * n_f))
    _, group = connected_components(graph, directed=False)
    n_g = group.max() + 1
    summed = _sum_rows(group, weighted.reshape(-1, 3), n_g)
    length = np.linalg.norm(summed, axis=1, keepdims=True)
    first = np.zeros(n_g, np.int64)
    first[group[::-1]] = np.arange(3 * n_f)[::-1]  # one corner of each group
    fallback = own[first // 3]
    normal = np.where(length > 0, summed / np.where(length > 0, length, 1.0), fallback)
    # The groups of split vertices (more than one group), refitted on their smooth region; not where a
    # group's faces are coplanar (a wall, a flat bottom): there the weighted normal is already exact.
    corner_vertex = f.ravel()
    vertex_of = corner_vertex[first]
    bend = np.zeros(n_g)
    np.maximum.at(bend, group, 1.0 - np.einsum("ic,ic->i", np.repeat(own, 3, axis=0), normal[group]))
    split = np.flatnonzero((np.bincount(vertex_of, minlength=len(v))[vertex_of] > 1) & (bend > 1e-12))
    if len(split):
        face_graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n_f, n_f))
        _, region = connected_components(face_graph, directed=False)
        reach = np.zeros(n_g)
        edge_len = np.maximum(np.linalg.norm(e_next, axis=2), np.linalg.norm(e_prev, axis=2)).ravel()
        np.maximum.at(reach, group, edge_len)
        normal[split] = _fit_normals(
            v,
            corner_vertex,
            region[np.arange(3 * n_f) // 3],
            vertex_of[split],
            region[first[split] // 3],
            normal[split],
            3.0 * reach[split],
        )
    return normal[group].reshape(n_f, 3, 3)


#: Neighbours a quadric fit looks at, and the fewest it needs (a quadric through the vertex has 5 terms).
_FIT_NEIGHBOURS = 24
_FIT_MIN = 6
#: A fitted normal is kept only within 30 deg of its group's weighted face normals (cosine).
_FIT_AGREE = float(np.cos(np.radians(30.0)))


def _fit_normals(
    v: np.ndarray,
    corner_vertex: np.ndarray,
    corner_region: np.ndarray,
    vertex: np.ndarray,
    region: np.ndarray,
    guess: np.ndarray,
    radius: np.ndarray,
) -> np.ndarray:
    """Normals (G, 3) at ``vertex`` (G,) from quadrics fitted to nearby vertices of their ``region`` (G,).

    A vertex of region k is any vertex of a face of k; the fit uses those within ``radius`` (G,) [m]
    among the nearest `_FIT_NEIGHBOURS`, in a frame about ``guess`` (G, 3): h = a s^2 + b s t + c t^2 +
    d s + e t, normal (-d, -e, 1). Too few points, or directions they do not span, keep the guess
    (a small ridge term), and so does a fit more than 30 deg off it.
    """
    n_regions = int(corner_region.max()) + 1
    k = min(_FIT_NEIGHBOURS, len(v))
    dist, idx = cKDTree(v).query(v[vertex], k=k)
    near = np.zeros(len(v), bool)
    near[idx] = True
    seen = near[corner_vertex]  # only the corners at candidate vertices say which regions they touch
    member = np.unique(corner_vertex[seen] * n_regions + corner_region[seen])
    ok = (dist <= radius[:, None]) & np.isin(idx * n_regions + region[:, None], member)
    e1 = np.cross(guess, np.where(np.abs(guess[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]))
    e1 /= np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)  # zero for a zero guess: kept
    e2 = np.cross(guess, e1)
    d = (v[idx] - v[vertex][:, None, :]) / radius[:, None, None]
    s, t, h = (np.einsum("gkc,gc->gk", d, e) for e in (e1, e2, guess))
    a = np.stack([s * s, s * t, t * t, s, t], axis=2) * ok[..., None]
    m = np.einsum("gki,gkj->gij", a, a) + 1e-9 * np.eye(5)
    coef = np.linalg.solve(m, np.einsum("gki,gk->gi", a, h * ok)[..., None])[..., 0]
    fitted = guess - coef[:, 3:4] * e1 - coef[:, 4:5] * e2
    fitted /= np.maximum(np.linalg.norm(fitted, axis=1, keepdims=True), 1e-300)
    # A fit far off its faces' own normal is a bad fit (a sliver fan, a fold): keep the guess there.
    trusted = (ok.sum(axis=1) >= _FIT_MIN) & (np.einsum("gc,gc->g", fitted, guess) > _FIT_AGREE)
    return np.where(trusted[:, None], fitted, guess)
