"""Course strategies: how the courses of one ply run over any surface (issue 14, item 2).

A strategy turns a ply (its angle, the course width, a stagger) into course centrelines on the layup
surface. `STRATEGIES` is the registry; ``plane_cut`` is the paper's surface-plane cut and its offsets,
planned by `cell.layup.paths` itself (it is also every pattern of the bowl and the Y). The others work on
a triangulation of the layup surface (`Surface`: the mesh mandrel's own layup triangles, or an analytic
mandrel's `Mandrel.mesh` restricted to its layup patches), with potpourri3d's geodesic machinery:

- ``geodesic``: courses traced as geodesics (zero in-plane curvature) from seeds one course width apart
  along a start curve across the ply direction, each started square to that curve
  (`potpourri3d.GeodesicTracer`);
- ``parallel``: courses as level sets, one course width apart, of the signed geodesic distance from a
  reference course (the surface cut by the plane through the ply direction and +z), computed with the
  signed heat method (`potpourri3d.MeshSignedHeatSolver`): equal spacing, so no gap and no overlap
  between neighbours, at the cost of in-plane curvature where the surface is doubly curved;
- ``fixed_angle``: the ply's 0 deg direction (the mandrel's +x at the surface's centre) transported over
  the surface by the vector heat method (`potpourri3d.MeshVectorHeatSolver`), and courses as streamlines
  of that field turned by the ply angle, seeded one course width apart along a start curve across them.

The polylines returned lie on the triangulation; `cell.layup.paths` resamples them and projects every
point onto the mandrel with its own closest-point query, so that on an analytic mandrel the courses lie
on the exact surface. The tow planner (`cell.layup.tows`) takes the courses as it takes the plane cut's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import igl
import numpy as np
import potpourri3d as pp3d
import trimesh
from scipy.sparse import coo_matrix, diags

from cell.mandrels import Mandrel, MeshMandrel
from cell.mandrels.meshing import chain_edges, chain_segments
from cell.mandrels.meshquery import MeshIndex

#: The course strategies, in the order `strategy = "auto"` prefers them on a tie (docs: scenarios/README.md).
STRATEGIES = ("plane_cut", "geodesic", "parallel", "fixed_angle")
#: The geodesic machinery's triangulation: edges at most this long [m] ...
RESOLUTION = 1.5e-3
#: ... unless that gives more triangles than this (then the edges grow with the surface's size).
MAX_FACES = 200_000
#: A mesh mandrel whose layup facets are finer than this (median edge [m]) has the ``parallel`` strategy's
#: distance solved on its triangulation decimated to about `RESOLUTION` edges (`HeatMesh`): on a
#: 160,000-face part the heat solves at 0.5 mm were most of "auto"'s planning.
FINE_EDGE = RESOLUTION / 2


@dataclass(frozen=True, eq=False)
class Surface:
    """The layup surface as a triangulation for the geodesic machinery.

    Attributes:
        vertices: (V, 3) [m], on the mandrel's surface (mandrel frame).
        faces: (F, 3) vertex indices, wound so that the normals point out of the material.
        normals: Outward unit normals (V, 3) of the mandrel at the vertices.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    #: Solve the distance on a decimated copy (`HeatMesh`): the layup facets are finer than `FINE_EDGE`.
    coarsen: bool = False

    @property
    def mesh(self) -> trimesh.Trimesh:
        """The triangulation as a trimesh (for closest points and plane cuts)."""
        return _trimesh(self)

    @property
    def diagonal(self) -> float:
        """Length of the bounding box's diagonal [m]: longer than any course."""
        return float(np.linalg.norm(np.ptp(self.vertices, axis=0)))

    @property
    def centre(self) -> int:
        """The vertex nearest the area-weighted centroid."""
        m = self.mesh
        c = (m.triangles_center * m.area_faces[:, None]).sum(axis=0) / m.area.sum()
        return int(np.argmin(np.linalg.norm(self.vertices - c, axis=1)))


@lru_cache(maxsize=16)
def _trimesh(surface: Surface) -> trimesh.Trimesh:
    return trimesh.Trimesh(surface.vertices, surface.faces, process=False)


@lru_cache(maxsize=16)
def _index(surface: Surface) -> MeshIndex:
    """The triangulation's AABB tree (exact closest points), built once per surface: every strategy and
    ply on it share it (trimesh's closest point, 50x slower, was most of "auto"'s planning time)."""
    return MeshIndex(surface.mesh, crease_angle=0.0)


@lru_cache(maxsize=8)
def layup_surface(mandrel: Mandrel, max_tilt: float, resolution: float = RESOLUTION) -> Surface:
    """The triangulated layup surface of a mandrel, its edges at most ``resolution`` [m] long.

    A mesh mandrel gives its layup triangles; an analytic one its `Mandrel.mesh` triangles that lie on a
    layup patch and face within ``max_tilt`` [rad] of +z (the head presses from above: the strategies lay
    ARM courses at a fixed stage angle). The triangles are split to ``resolution`` (more coarsely when
    that would exceed `MAX_FACES`); on an analytic mandrel the new vertices are projected onto its surface.
    """
    analytic = not isinstance(mandrel, MeshMandrel)
    if isinstance(mandrel, MeshMandrel):
        solid = mandrel.trimesh
        keep = mandrel.layup_faces
    else:
        solid = mandrel.mesh(resolution=resolution)
        q = mandrel.query(solid.triangles_center, signed=False)
        facing = np.einsum("ij,ij->i", solid.face_normals, q.normal) > 0.9
        up = solid.face_normals[:, 2] >= np.cos(max_tilt) - 1e-12
        keep = np.flatnonzero(np.isin(q.patch, mandrel.layup_patches) & facing & up)
    sub = trimesh.Trimesh(solid.vertices, solid.faces[keep], process=False)
    sub.remove_unreferenced_vertices()
    coarsen = not analytic and len(sub.faces) > 0 and float(np.median(sub.edges_unique_length)) < FINE_EDGE
    area = float(sub.area)
    edge = max(resolution, np.sqrt(4 * area / (np.sqrt(3) * MAX_FACES)) * 1.05)
    v, f = trimesh.remesh.subdivide_to_size(sub.vertices, sub.faces, max_edge=edge, max_iter=20)
    while len(f) > max(MAX_FACES, len(sub.faces)):
        # Slivers (the bundled curved panel's 0.6 x 100 mm arc facets) split into four along both sides at
        # each step, so the estimate above can leave several times `MAX_FACES` (700,000 faces there):
        # coarser, until within it (or unsplit: a finer mesh is taken as it is).
        edge *= 2.0
        v, f = trimesh.remesh.subdivide_to_size(sub.vertices, sub.faces, max_edge=edge, max_iter=20)
    mesh = trimesh.Trimesh(v, f, process=False)
    mesh.merge_vertices(digits_vertex=10)
    mesh.remove_unreferenced_vertices()
    verts = np.asarray(mesh.vertices, float)
    if analytic:
        q = mandrel.query(verts, signed=False, patches=mandrel.layup_patches)
        verts, normals = q.point, q.normal
    else:
        normals = np.asarray(mesh.vertex_normals, float)
    return Surface(np.ascontiguousarray(verts), np.ascontiguousarray(mesh.faces, dtype=np.int64), normals, coarsen)


@dataclass(frozen=True, eq=False)
class HeatMesh:
    """The triangulation a surface's geodesic distance is solved on, and the map of its vertex fields back.

    A surface with ``coarsen`` set is decimated to about `RESOLUTION` edges by libigl's edge collapse
    (`igl.decimate`); its boundary may then lie up to an edge inside the surface's. A field on it comes back
    to each surface vertex from the closest point on it: barycentric, plus the field's constant per-face
    gradient (`igl.grad`) times the offset, so a linear field on a flat part is exact even beyond the
    decimated boundary (tested). Without ``coarsen`` it is the surface itself.

    Attributes:
        surface: The triangulation solved on (a `Surface` itself, or its decimated copy).
        face: The solved triangulation's face closest to each surface vertex (V,) (None: the same mesh).
        bary: Barycentric coordinates (V, 3) of those closest points.
        offset: Each surface vertex minus its closest point (V, 3) [m].
    """

    surface: Surface
    face: np.ndarray | None = None
    bary: np.ndarray | None = None
    offset: np.ndarray | None = None

    def scalar(self, phi: np.ndarray) -> np.ndarray:
        """A vertex scalar field (V',) of the solved triangulation at the surface's vertices (V,)."""
        if self.face is None or self.bary is None or self.offset is None:
            return phi
        s = self.surface
        grad = (igl.grad(s.vertices, s.faces.astype(np.int32)) @ phi).reshape(3, -1).T
        tri = s.faces[self.face]
        return np.einsum("nk,nk->n", self.bary, phi[tri]) + np.einsum("nj,nj->n", grad[self.face], self.offset)


@lru_cache(maxsize=8)
def heat_mesh(surface: Surface) -> HeatMesh:
    """The triangulation of a surface's distance solve (`HeatMesh`)."""
    if not surface.coarsen:
        return HeatMesh(surface)
    area = float(surface.mesh.area)
    target = max(64, int(np.ceil(area / (np.sqrt(3) / 4 * RESOLUTION**2))))
    if target >= len(surface.faces) // 2:
        return HeatMesh(surface)
    v, f, _, _ = igl.decimate(np.asfortranarray(surface.vertices), np.asfortranarray(surface.faces, np.int32), target)
    mesh = trimesh.Trimesh(np.asarray(v, float), np.asarray(f, np.int64), process=False)
    mesh.remove_unreferenced_vertices()
    verts = np.ascontiguousarray(mesh.vertices, float)
    coarse = Surface(verts, np.ascontiguousarray(mesh.faces, np.int64), np.asarray(mesh.vertex_normals, float))
    c = _index(coarse).closest(surface.vertices)
    return HeatMesh(coarse, np.asarray(c.face), np.asarray(c.bary), surface.vertices - c.point)


@dataclass(frozen=True, eq=False)
class Courses:
    """What a strategy returns for one ply.

    Attributes:
        lines: Course centrelines, each (K, 3) [m] on the triangulation, in laying order, running along
            the ply direction.
        nominal: The nominal fibre direction (K, 3) along each line (unit tangents).
    """

    lines: tuple[np.ndarray, ...]
    nominal: tuple[np.ndarray, ...]


def courses(
    strategy: str, surface: Surface, angle: float, width: float, shift: float = 0.0, start: str = "edge"
) -> Courses:
    """The course centrelines of one ply by a triangulation-based strategy.

    Args:
        strategy: "geodesic", "parallel" or "fixed_angle" ("plane_cut" is `cell.layup.paths`' own).
        surface: The triangulated layup surface (`layup_surface`).
        angle: Ply angle [rad] about the mandrel z from +x.
        width: Course width [m]: the spacing of the courses.
        shift: Offset of every course across the ply [m] (the ply's course stagger).
        start: "edge" (the first course half a width inside the surface's extreme across the ply) or
            "centre" (a course through the surface's centre).
    """
    d = np.array([np.cos(angle), np.sin(angle), 0.0])
    if strategy == "parallel":
        lines = _parallel(surface, d, width, shift, start)
        return Courses(lines, tuple(_tangent(surface, c, d) for c in lines))
    if strategy == "geodesic":
        lines = _geodesic(surface, d, width, shift, start)
        return Courses(lines, tuple(_tangent(surface, c, d) for c in lines))
    if strategy == "fixed_angle":
        field = transported_direction(surface, angle)
        lines = _streamlines(surface, field, width, shift, start)
        return Courses(lines, tuple(_interpolate(surface, field, c) for c in lines))
    raise ValueError(f"no triangulation strategy {strategy!r}; expected one of {STRATEGIES[1:]}")


# ---------------------------------------------------------------------------------------------------------
# Helpers on the triangulation
# ---------------------------------------------------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def _tangent(surface: Surface, line: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``d`` projected onto the tangent planes along a line (the nominal of a plane-cut-like ply)."""
    n = surface.mesh.face_normals[_index(surface).closest(line).face]
    return _unit(d - np.einsum("ij,j->i", n, d)[:, None] * n)


def _locate(surface: Surface, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest points on the triangulation: (point (N, 3), distance (N,), face (N,), barycentric (N, 3))."""
    c = _index(surface).closest(points)
    return c.point, c.distance, c.face, c.bary


def _interpolate(surface: Surface, field: np.ndarray, points: np.ndarray) -> np.ndarray:
    """A vertex field (V, 3) interpolated at points on the triangulation, made a unit tangent there."""
    _, _, tri, bary = _locate(surface, points)
    v = np.einsum("nk,nkj->nj", bary, field[surface.faces[tri]])
    n = surface.mesh.face_normals[tri]
    return _unit(v - np.einsum("ij,ij->i", v, n)[:, None] * n)


def _cut(surface: Surface, normal: np.ndarray, origin: np.ndarray) -> list[np.ndarray]:
    """The triangulation cut by a plane: polylines (K, 3) [m], longest first."""
    seg = trimesh.intersections.mesh_plane(surface.mesh, normal, origin)
    lines = chain_segments(seg, tol=1e-9) if len(seg) else []
    return sorted(lines, key=lambda c: -float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum()))


def _arc(line: np.ndarray) -> np.ndarray:
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))]


def _seeds(line: np.ndarray, width: float, shift: float, start: str) -> np.ndarray:
    """Points one course width apart along a start curve (arc lengths from its first point)."""
    s = _arc(line)
    length = s[-1]
    n = max(1, int(np.ceil(length / width - 1e-9)))
    if start == "edge" and length > width:
        # The last on the far edge (just inside it: a tracer started on the boundary may not leave it).
        at = np.minimum(width / 2 + np.arange(n) * width + shift, length - 1e-3 * width)
    else:  # centred on the curve's middle
        at = length / 2 + (np.arange(n) - (n - 1) / 2) * width + shift
    at = at[(at >= 0) & (at <= length)]
    return np.column_stack([np.interp(at, s, line[:, k]) for k in range(3)])


def _start_curve(surface: Surface, across: np.ndarray) -> np.ndarray:
    """The start curve of seeded strategies: the cut through the centre by the plane normal to ``across``'s
    perpendicular, i.e. the curve running across the ply, ordered along ``across``."""
    c = surface.vertices[surface.centre]
    n = surface.normals[surface.centre]
    along = _unit(np.cross(across, n))
    line = _cut(surface, along, c)[0]
    return line if (line[-1] - line[0]) @ across >= 0 else line[::-1]


def _orient(line: np.ndarray, d: np.ndarray) -> np.ndarray:
    return line if (line[-1] - line[0]) @ d >= 0 else line[::-1]


# ---------------------------------------------------------------------------------------------------------
# parallel: level sets of the signed geodesic distance from a reference course
# ---------------------------------------------------------------------------------------------------------
def signed_distance(surface: Surface, d: np.ndarray) -> np.ndarray:
    """Signed geodesic distance (V,) [m] from the reference course along ``d`` through the centre.

    The reference is the triangulation's cut by the plane through the centre containing ``d`` and +z,
    inserted into the triangulation as a chain of edges; the distance is potpourri3d's signed heat
    method, positive on the side of z x d (the courses' offset direction e3). It is solved on `heat_mesh`
    (the surface, or its decimated copy when its facets are finer than `FINE_EDGE`).
    """
    c = surface.vertices[surface.centre]
    z = np.array([0.0, 0.0, 1.0])
    plane_n = _unit(np.cross(z, d))  # the offset direction of a course along d on a surface facing +z
    heat = heat_mesh(surface)  # the surface, or its decimated copy when its facets are fine
    mesh = heat.surface.mesh
    # Split the triangulation along the plane so that the reference course is made of its edges.
    halves = [trimesh.intersections.slice_mesh_plane(mesh, s * plane_n, c, cap=False) for s in (1.0, -1.0)]
    cut = trimesh.Trimesh(*_joined(halves), process=False)
    cut.merge_vertices(digits_vertex=10)
    cut.remove_unreferenced_vertices()
    v, f = np.asarray(cut.vertices, float), np.asarray(cut.faces, np.int64)
    on = np.abs((v - c) @ plane_n) < 1e-9
    e = cut.edges_unique
    e = e[on[e[:, 0]] & on[e[:, 1]]]
    chains = sorted(chain_edges(e), key=len, reverse=True)
    solver = pp3d.MeshSignedHeatSolver(v, f)
    curves: list[list[tuple[int, list[float]]]] = [[(int(i), []) for i in chain] for chain in chains]
    phi = np.asarray(solver.compute_distance(curves), float)
    # The sign convention follows the curves' orientation: make it positive along +plane_n.
    if np.sum(phi * ((v - c) @ plane_n)) < 0:
        phi = -phi
    # Back to the solved triangulation's own vertices (the cut only added vertices on the plane), then to
    # the surface's.
    _, idx = cut.kdtree.query(heat.surface.vertices)
    return heat.scalar(phi[idx])


def _joined(meshes: list[trimesh.Trimesh]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of meshes put together (shared vertices not yet merged)."""
    verts, faces, n = [], [], 0
    for m in meshes:
        verts.append(np.asarray(m.vertices, float))
        faces.append(np.asarray(m.faces, np.int64) + n)
        n += len(m.vertices)
    return np.concatenate(verts), np.concatenate(faces)


def level_lines(surface: Surface, phi: np.ndarray, level: float) -> list[np.ndarray]:
    """The level set phi = level of a vertex field (V,) on the triangulation: polylines (K, 3) [m]."""
    v, f = surface.vertices, surface.faces
    s = phi[f] - level
    s = np.where(s == 0.0, 1e-300, s)  # a vertex on the level counts as above it
    segs = []
    for a, b, c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        # The triangles where vertex a is alone on its side: the level crosses edges ab and ac.
        alone = (np.sign(s[:, a]) != np.sign(s[:, b])) & (np.sign(s[:, a]) != np.sign(s[:, c]))
        i = np.flatnonzero(alone)
        if not len(i):
            continue
        pa, pb, pc = v[f[i, a]], v[f[i, b]], v[f[i, c]]
        tb = (s[i, a] / (s[i, a] - s[i, b]))[:, None]
        tc = (s[i, a] / (s[i, a] - s[i, c]))[:, None]
        segs.append(np.stack([pa + tb * (pb - pa), pa + tc * (pc - pa)], axis=1))
    if not segs:
        return []
    return [line for line in chain_segments(np.concatenate(segs), tol=1e-10) if len(line) >= 2]


def _parallel(surface: Surface, d: np.ndarray, width: float, shift: float, start: str) -> tuple[np.ndarray, ...]:
    phi = signed_distance(surface, d)
    lo, hi = float(phi.min()), float(phi.max())
    if start == "centre":  # through the reference course, then every course width either way
        k = np.arange(np.ceil((lo - width / 2 - shift) / width), np.floor((hi + width / 2 - shift) / width) + 1)
        levels: np.ndarray = shift + width * k
    elif hi - lo > width:  # half a course width inside the extreme, then one way
        levels = lo + width / 2 + shift + width * np.arange(int(np.ceil((hi - lo) / width)) + 1)
    else:  # narrower than a course: one through the middle
        levels = np.array([0.5 * (lo + hi) + shift])
    levels = levels[(levels > lo - width / 2) & (levels < hi + width / 2)]
    out = []
    for level in levels:
        pieces = level_lines(surface, phi, float(np.clip(level, lo + 1e-9, hi - 1e-9)))
        pieces = [_orient(p, d) for p in pieces if _arc(p)[-1] > 1e-6]
        out += sorted(pieces, key=lambda p: float(p[0] @ d))
    return tuple(out)


# ---------------------------------------------------------------------------------------------------------
# geodesic: traced from seeds on a start curve
# ---------------------------------------------------------------------------------------------------------
def trace(surface: Surface, start: np.ndarray, direction: np.ndarray, length: float) -> np.ndarray:
    """A geodesic (K, 3) [m] on the triangulation from a point in a tangent direction, up to ``length``
    [m] or the boundary (`potpourri3d.GeodesicTracer`)."""
    _, _, tri, bary = _locate(surface, start[None])
    tracer = _tracer(surface)
    return np.asarray(tracer.trace_geodesic_from_face(int(tri[0]), bary[0], _unit(direction) * length), float)


@lru_cache(maxsize=8)
def _tracer(surface: Surface) -> pp3d.GeodesicTracer:
    return pp3d.GeodesicTracer(surface.vertices, surface.faces)


def _both_ways(seed: np.ndarray, run: Callable[[np.ndarray, float], np.ndarray]) -> np.ndarray:
    """A course through ``seed``: ``run(seed, -1)`` (backwards) and ``run(seed, +1)``, joined."""
    back, ahead = run(seed, -1.0), run(seed, 1.0)
    return np.concatenate([back[::-1], ahead[1:]])


def _geodesic(surface: Surface, d: np.ndarray, width: float, shift: float, start: str) -> tuple[np.ndarray, ...]:
    e3 = _unit(np.cross(np.array([0.0, 0.0, 1.0]), d))
    curve = _start_curve(surface, e3)
    seeds = _seeds(curve, width, shift, start)
    if not len(seeds):
        return ()
    _, _, tri, _ = _locate(surface, seeds)
    n = surface.mesh.face_normals[tri]
    # Square to the start curve: the tangent plane's direction normal to the curve's tangent.
    s = _arc(curve)
    tangent = np.gradient(curve, s, axis=0) if len(curve) > 2 else np.tile(curve[-1] - curve[0], (len(curve), 1))
    at = np.interp(_arc_of(curve, seeds), s, np.arange(len(curve)))
    ct = tangent[np.clip(np.round(at).astype(int), 0, len(curve) - 1)]
    t = _unit(np.cross(ct, n))
    t *= np.sign(np.einsum("ij,j->i", t, d))[:, None]
    length = surface.diagonal
    out = []
    for p, ti in zip(seeds, t, strict=True):

        def run(a: np.ndarray, sign: float, ti: np.ndarray = ti) -> np.ndarray:
            return trace(surface, a, sign * ti, length)

        line = _both_ways(p, run)
        if len(line) >= 2 and _arc(line)[-1] > 1e-6:
            out.append(_orient(line, d))
    return tuple(out)


def _arc_of(line: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Arc length along a polyline of its vertex nearest each point [m]."""
    s = _arc(line)
    j = np.argmin(np.linalg.norm(line[None] - points[:, None], axis=2), axis=1)
    return s[j]


# ---------------------------------------------------------------------------------------------------------
# fixed_angle: a transported reference direction, courses at the ply angle to it
# ---------------------------------------------------------------------------------------------------------
def transported_direction(surface: Surface, angle: float) -> np.ndarray:
    """The ply direction field (V, 3): +x at the centre vertex, transported over the surface by the
    vector heat method, turned by ``angle`` [rad] about the normal (unit tangents).

    Solved on the surface itself, never on `heat_mesh`'s decimated copy: on a 30 mm saddle (radii 150 and
    -300 mm) the copy's transport is within 0.28 deg of a 0.25 mm solve's (99th percentile), the 0.5 mm
    triangulation's within 0.05 deg; the distance comes back from the copy within microns. The transport
    is the same for every ply (`_transported`); only the turn is the ply's."""
    v0, n = _transported(surface)
    turned = np.cos(angle) * v0 + np.sin(angle) * np.cross(n, v0)
    # potpourri3d's normals follow the winding; they point out of the material as the faces do.
    return _unit(turned)


@lru_cache(maxsize=8)
def _transported(surface: Surface) -> tuple[np.ndarray, np.ndarray]:
    """+x at the centre vertex transported over the surface (V, 3), and the solver's normals (V, 3)."""
    solver = pp3d.MeshVectorHeatSolver(surface.vertices, surface.faces)
    b1, b2, n = (np.asarray(a, float) for a in solver.get_tangent_frames())
    c = surface.centre
    x = np.array([1.0, 0.0, 0.0])
    ref = np.array([x @ b1[c], x @ b2[c]])
    if np.linalg.norm(ref) < 1e-9:  # the centre's normal is along x: start from +y
        ref = np.array([b1[c, 1], b2[c, 1]])
    uv = np.asarray(solver.transport_tangent_vector(c, ref / np.linalg.norm(ref)), float)
    v0 = _unit(uv[:, :1] * b1 + uv[:, 1:] * b2)
    # geometry-central's tangent spaces rescale the angles around a boundary vertex (their sum is not
    # 2 pi there), so its 2-D vectors there are not in (b1, b2): take its interior neighbours' mean.
    return _boundary_from_interior(surface, v0), n


def _boundary_from_interior(surface: Surface, field: np.ndarray) -> np.ndarray:
    """A vertex field (V, 3) whose boundary vertices take the mean of their neighbours off the boundary
    (repeated outwards for corners with none), projected onto their tangent planes."""
    mesh = surface.mesh
    edges = mesh.edges_sorted
    once = trimesh.grouping.group_rows(edges, require_count=1)
    known = np.ones(len(surface.vertices), bool)
    known[np.unique(edges[once])] = False
    out = field.copy()
    # Each pass sets every unknown vertex with known neighbours to their mean (the neighbours known at the
    # pass's start), as one sparse product over the vertex adjacency.
    unique = mesh.edges_unique
    n_v = len(surface.vertices)
    adjacency = coo_matrix(
        (np.ones(2 * len(unique)), (np.r_[unique[:, 0], unique[:, 1]], np.r_[unique[:, 1], unique[:, 0]])),
        shape=(n_v, n_v),
    ).tocsr()
    for _ in range(4):
        todo = np.flatnonzero(~known)
        if not len(todo):
            break
        rows = adjacency[todo] @ diags(known.astype(float))
        count = np.asarray(rows.sum(axis=1)).ravel()
        fixed = count > 0
        out[todo[fixed]] = (rows[fixed] @ out) / count[fixed, None]
        known[todo[fixed]] = True
    n = surface.normals
    return _unit(out - np.einsum("ij,ij->i", out, n)[:, None] * n)


def _off_surface(surface: Surface, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on the triangulation and how far each target lies beside them in the tangent plane
    [m] (0 over the surface; the overshoot where a target has passed the boundary)."""
    q, _, tri, _ = _locate(surface, target)
    n = surface.mesh.face_normals[tri]
    r = target - q
    return q, np.linalg.norm(r - np.einsum("ij,ij->i", r, n)[:, None] * n, axis=1)


def streamlines(surface: Surface, field: np.ndarray, starts: np.ndarray, sign: float, step: float) -> list[np.ndarray]:
    """Streamlines (K, 3) [m] of a vertex field from points (S, 3): midpoint steps of ``step`` [m] along
    ``sign`` x the field, projected onto the triangulation, until each reaches the boundary (its last
    step bisected to the edge)."""
    p = np.array(starts, float)
    lines = [[x.copy()] for x in p]
    active = np.ones(len(p), bool)
    for _ in range(int(np.ceil(4 * surface.diagonal / step))):
        i = np.flatnonzero(active)
        if not len(i):
            break
        k1 = sign * _interpolate(surface, field, p[i])
        mid, _ = _off_surface(surface, p[i] + 0.5 * step * k1)
        k2 = sign * _interpolate(surface, field, mid)
        q, off = _off_surface(surface, p[i] + step * k2)
        inside = (off <= 0.02 * step) & (np.linalg.norm(q - p[i], axis=1) >= 0.25 * step)
        for j, x in zip(i[inside], q[inside], strict=True):
            lines[j].append(x)
        p[i[inside]] = q[inside]
        out = i[~inside]
        if len(out):
            lo, hi = np.zeros(len(out)), np.ones(len(out))
            k = k2[~inside]
            for _ in range(20):  # the boundary along the last step, to 1e-6 of a step
                t = 0.5 * (lo + hi)
                _, o = _off_surface(surface, p[out] + (t * step)[:, None] * k)
                lo, hi = np.where(o <= 1e-3 * step, t, lo), np.where(o <= 1e-3 * step, hi, t)
            end, _ = _off_surface(surface, p[out] + (lo * step)[:, None] * k)
            for j, x in zip(out, end, strict=True):
                if np.linalg.norm(x - p[j]) > 1e-9:
                    lines[j].append(x)
            active[out] = False
    return [np.asarray(x) for x in lines]


def _streamlines(surface: Surface, field: np.ndarray, width: float, shift: float, start: str) -> tuple[np.ndarray, ...]:
    c = surface.centre
    d = field[c]
    e3 = _unit(np.cross(surface.normals[c], d))
    seeds = _seeds(_start_curve(surface, e3), width, shift, start)
    if not len(seeds):
        return ()
    step = min(width / 4, 2.5e-3)
    back = streamlines(surface, field, seeds, -1.0, step)
    ahead = streamlines(surface, field, seeds, 1.0, step)
    out = []
    for b, a in zip(back, ahead, strict=True):
        line = np.concatenate([b[::-1], a[1:]])
        if len(line) >= 2 and _arc(line)[-1] > 1e-6:
            out.append(_orient(line, d))
    return tuple(out)


__all__ = [
    "FINE_EDGE",
    "MAX_FACES",
    "RESOLUTION",
    "STRATEGIES",
    "Courses",
    "HeatMesh",
    "Surface",
    "courses",
    "heat_mesh",
    "layup_surface",
    "level_lines",
    "signed_distance",
    "streamlines",
    "trace",
    "transported_direction",
]
