"""A mandrel from any triangle mesh file (STL, OBJ or PLY), loaded with trimesh."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import ClassVar, NoReturn

import mujoco
import numpy as np
import trimesh
from trimesh import Trimesh  # inside MeshMandrel, the name `trimesh` is its cached mesh

from cell.errors import ConfigError, ModelError, plain, show
from cell.mandrels.base import (
    LayupSamples,
    Mandrel,
    SurfaceQuery,
    add_collision_geom,
    add_mesh_asset,
    add_visual_geom,
)
from cell.mandrels.convex import DEFAULT, ConvexPieces, Settings, decompose
from cell.mandrels.meshing import chain_edges
from cell.mandrels.meshquery import MeshIndex, RayHits
from cell.mandrels.patches import Patch
from cell.math import as_batch

#: File types a mesh mandrel may be loaded from.
MESH_SUFFIXES = (".stl", ".obj", ".ply")
#: Unit names and their scale to metres.
MESH_UNITS = {"mm": 1e-3, "m": 1.0}
#: Largest mesh file read [bytes]: a binary STL of about a million triangles.
MAX_MESH_BYTES = 64 << 20
#: What the cell holds [m]: at most 800 mm across (400 mm from the chuck axis) and 500 mm tall; the arm
#: base stands 350 mm from the platform axis and the VP6242 reaches 432 mm.
CELL_SPAN = 0.8
CELL_HEIGHT = 0.5
#: Smallest mandrel a compaction roller can lay on: its largest extent [m].
MIN_SIZE = 0.01
#: Triangles with less area than this are degenerate [m^2] (a 0.01 mm square).
MIN_FACE_AREA = 1e-10
#: Default crease angle [rad]: an edge whose faces meet at more than this is sharp, and normals are not
#: averaged across it. 30 deg is the usual smoothing default of CAD and modelling tools (Blender's auto
#: smooth, most STL viewers); a smooth surface exported at an ordinary resolution bends far less per edge
#: (2 mm facets on a 40 mm radius: 2.9 deg), while a mould's edges and chamfers are 45 to 90 deg.
CREASE_ANGLE = float(np.radians(30.0))


@dataclass(frozen=True, eq=False)
class MeshMandrel(Mandrel):
    """A mandrel whose solid is a triangle mesh file.

    Frame: with ``mount = "base"`` (default) the mesh is translated so that the centre of its bounding
    box's bottom face is the origin (the mounting point); with ``mount = "file"`` the file's coordinates are
    the mandrel frame. z is the chuck axis in both cases. The layup surface is the set of triangles whose
    outward normal is within ``layup_max_tilt`` [rad] of +z.

    Queries use libigl's AABB tree, built once per mandrel (`cell.mandrels.meshquery`): exact closest
    points, the sign of the distance from the angle-weighted pseudonormal at the closest point, and ray
    casts. ``SurfaceQuery.patch`` is the triangle index, and ``layup_patches`` lists the layup triangles.
    The normal is smooth: vertex normals interpolated barycentrically at the closest point, with the
    corners on either side of an edge sharper than ``crease_angle`` [rad] kept apart (0: facet normals).
    trimesh loads and checks the file. ``collision`` is the convex decomposition's settings.

    MuJoCo collides a mesh geom as its convex hull, which would fill a concave mesh's concavities, so the
    mesh is only drawn, and it collides as its convex decomposition (`convex_pieces`: CoACD, cached on
    disk by the mesh's content hash, `cell.mandrels.convex`), within `convex.Settings.tolerance` of the
    true surface. `clearance` stays exact for the mesh itself.
    """

    path: str
    units: str = "mm"
    mount: str = "base"
    layup_max_tilt: float = float(np.radians(80.0))
    crease_angle: float = CREASE_ANGLE
    collision: Settings = DEFAULT
    kind: ClassVar[str] = "mesh"

    def source_files(self) -> tuple[Path, ...]:
        """The mesh file."""
        return (Path(self.path),)

    def __post_init__(self) -> None:
        if self.units not in MESH_UNITS:
            raise ConfigError(None, "units", self.units, f"one of {sorted(MESH_UNITS)}")
        if self.mount not in ("base", "file"):
            raise ConfigError(None, "mount", self.mount, "'base' or 'file'")
        if not 0 < self.layup_max_tilt <= np.pi:
            raise ConfigError(None, "layup_max_tilt", self.layup_max_tilt, "an angle in (0, pi] [rad]")
        if not 0 <= self.crease_angle <= np.pi:
            raise ConfigError(None, "crease_angle", self.crease_angle, "an angle in [0, pi] [rad]")
        _ = self.trimesh  # load now so that a bad file fails at construction
        self._validate()

    def _validate(self) -> None:
        """Refuse a mesh the cell cannot lay: wrong size (units), out of reach, degenerate, non-manifold,
        inside out, or without layup faces. Each is a ConfigError that says which."""
        mesh = self.trimesh
        size = float(mesh.extents.max())
        scale = MESH_UNITS[self.units]
        other = next(u for u in MESH_UNITS if u != self.units)
        as_other = size / scale * MESH_UNITS[other]
        fits = f"a mandrel of {1e3 * MIN_SIZE:g} to {1e3 * CELL_SPAN:g} mm"
        if not MIN_SIZE <= size <= CELL_SPAN:
            hint = (
                f'; read as units = "{other}" it would be {1e3 * as_other:.6g} mm: check units'
                if MIN_SIZE <= as_other <= CELL_SPAN
                else ""
            )
            raise ConfigError(
                None,
                "path",
                self.path,
                f'{fits} (read as units = "{self.units}" it is {1e3 * size:.6g} mm across{hint})',
            )
        lo, hi = mesh.bounds
        reach = float(np.hypot(mesh.vertices[:, 0], mesh.vertices[:, 1]).max())
        if reach > CELL_SPAN / 2 or lo[2] < -MIN_SIZE or hi[2] > CELL_HEIGHT:
            raise ConfigError(
                None,
                "path",
                self.path,
                f"a mesh within {500 * CELL_SPAN:g} mm of the chuck axis and 0 to {1e3 * CELL_HEIGHT:g} mm above "
                f"the chuck (it reaches {1e3 * reach:.6g} mm out, z {1e3 * lo[2]:.6g} to {1e3 * hi[2]:.6g} mm; "
                'mount = "base" centres it)',
            )
        good = mesh.area_faces > MIN_FACE_AREA
        if not good.any():
            raise ConfigError(None, "path", self.path, f"a mesh with faces of non-zero area (all {len(good)} are zero)")
        edges_per = np.bincount(mesh.edges_unique_inverse, minlength=len(mesh.edges_unique))
        if (edges_per > 2).any():
            raise ConfigError(
                None,
                "path",
                self.path,
                f"a manifold mesh (it is non-manifold: {int((edges_per > 2).sum())} edges have more than two faces)",
            )
        if not mesh.is_winding_consistent:
            raise ConfigError(None, "path", self.path, "a mesh with consistently wound faces (its winding is mixed)")
        if mesh.is_watertight and _volume(mesh) < 0:
            raise ConfigError(
                None, "path", self.path, "outward-facing triangles (the mesh is inside out: its volume is negative)"
            )
        if len(self.layup_faces) == 0:
            raise ConfigError(
                None,
                "layup_max_tilt",
                self.layup_max_tilt,
                "an angle that leaves some layup faces (no face is tilted less than it from +z)",
            )

    @cached_property
    def trimesh(self) -> Trimesh:
        """The solid in the mandrel frame [m]."""
        mesh = load_mesh(self.path, MESH_UNITS[self.units])
        if self.mount == "base":
            lo, hi = mesh.bounds
            mesh.apply_translation(-np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]))
        return mesh

    def _patches(self) -> tuple[Patch, ...]:
        return ()

    @property
    def patch_names(self) -> tuple[str, ...]:
        return ("surface",)

    @cached_property
    def layup_faces(self) -> np.ndarray:
        """Indices of the layup triangles."""
        return np.flatnonzero(self.trimesh.face_normals[:, 2] >= np.cos(self.layup_max_tilt) - 1e-12)

    @cached_property
    def layup_patches(self) -> tuple[int, ...]:
        return tuple(self.layup_faces.tolist())

    def surface(self, name: str) -> NoReturn:
        raise ModelError(f"a mesh mandrel ({self.path}) has no parametric form; use query() instead")

    @cached_property
    def index(self) -> MeshIndex:
        """The AABB tree and normals of the mesh, built once (`cell.mandrels.meshquery.MeshIndex`)."""
        return MeshIndex(self.trimesh, self.crease_angle)

    @property
    def normal_model(self) -> str:
        """Which normal the planning and the roller normal check use, in words (for reports)."""
        if self.crease_angle == 0:
            return "mesh facet normals (crease angle 0 deg)"
        return (
            "smooth: vertex normals interpolated at the closest point, "
            f"not averaged across edges sharper than {np.degrees(self.crease_angle):.4g} deg"
        )

    def faces_of(self, patches: tuple[int, ...] | np.ndarray | None) -> np.ndarray | None:
        """The triangle indices of ``patches`` (None: None, every triangle); the mandrel's own `layup_faces`
        array when they are its `layup_patches` (no conversion of 10^5 indices, and the AABB tree over
        them is found without hashing them)."""
        if patches is None:
            return None
        if patches is self.layup_patches:
            return self.layup_faces
        return np.asarray(patches, np.int64).ravel()

    def contains(self, points: np.ndarray) -> np.ndarray:
        p = as_batch(points, (3,), "points")
        c = self.index.closest(p)
        return ~self.index.outside(p, c) & (c.distance > 1e-12)

    def query(self, points: np.ndarray, signed: bool = True, patches: tuple[int, ...] | None = None) -> SurfaceQuery:
        """As `Mandrel.query`; ``patches`` are triangle indices to restrict the closest point to.

        The normal is the smooth one (`crease_angle`); the sign refers to the whole solid.
        """
        p = as_batch(points, (3,), "points")
        c = self.index.closest(p, self.faces_of(patches))
        dist = c.distance
        if signed:
            whole = c if patches is None else self.index.closest(p)
            inside = ~self.index.outside(p, whole) & (whole.distance > 1e-12)
            dist = np.where(inside, -dist, dist)
        return SurfaceQuery(point=c.point, normal=self.index.smooth_normal(c.face, c.bary), distance=dist, patch=c.face)

    def ray_cast(self, origins: np.ndarray, directions: np.ndarray) -> RayHits:
        """First hits on the mesh of rays (N, 3) from ``origins`` [m] along ``directions`` (any length)."""
        return self.index.ray_cast(as_batch(origins, (3,), "origins"), as_batch(directions, (3,), "directions"))

    def on_layup(self, points: np.ndarray, tol: float = 1e-7) -> np.ndarray:
        q = self.query(points, signed=False)
        mask = np.zeros(len(self.trimesh.faces), bool)
        mask[self.layup_faces] = True
        return (q.distance <= tol) & mask[q.patch]

    def boundaries(self, resolution: float = 0.002) -> list[np.ndarray]:
        """The boundary loops of the layup triangles (edges used by exactly one of them), at the mesh's own
        resolution (read-only arrays, found once per mandrel: the tow quality asks for them per ply)."""
        return list(self._layup_boundaries)

    @cached_property
    def _layup_boundaries(self) -> tuple[np.ndarray, ...]:
        faces = self.trimesh.faces[self.layup_faces]
        edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
        once = trimesh.grouping.group_rows(edges, require_count=1)
        loops = tuple(self.trimesh.vertices[c] for c in chain_edges(edges[once]))
        for loop in loops:
            loop.setflags(write=False)
        return loops

    def mesh(self, resolution: float = 0.002) -> Trimesh:
        """A copy of the loaded mesh (its own resolution)."""
        return self.trimesh.copy()

    def _sample_levels(self, spacing: float) -> np.ndarray:
        """Per layup triangle, the subdivision k of `layup_samples` (k^2 samples): its longest edge / spacing."""
        tri = self.trimesh.triangles[self.layup_faces]
        longest = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
        return np.maximum(1, np.ceil(longest / spacing)).astype(int)

    def layup_sample_count(self, spacing: float) -> int:
        """How many samples `layup_samples(spacing)` makes, without making them. Long thin triangles get
        far more than area / spacing^2 (k follows the longest edge)."""
        return int(np.sum(self._sample_levels(spacing) ** 2))

    def layup_samples(self, spacing: float) -> LayupSamples:
        """Samples at the centroids of a barycentric subdivision of each layup triangle."""
        mesh = self.trimesh
        tri = mesh.triangles[self.layup_faces]
        level = self._sample_levels(spacing)
        pts, area, patch, weights = [], [], [], []
        for k in np.unique(level):
            sel = np.flatnonzero(level == k)
            bary = _sub_centroids(int(k))
            t = tri[sel]
            pts.append(np.einsum("bj,fjc->fbc", bary, t).reshape(-1, 3))
            area.append(np.repeat(mesh.area_faces[self.layup_faces[sel]] / len(bary), len(bary)))
            patch.append(np.repeat(self.layup_faces[sel], len(bary)))
            weights.append(np.tile(bary, (len(sel), 1)))
        patch_a = np.concatenate(patch)
        normal = self.index.smooth_normal(patch_a, np.concatenate(weights))
        return LayupSamples(np.concatenate(pts), normal, np.concatenate(area), patch_a)

    @cached_property
    def convex_pieces(self) -> ConvexPieces:
        """The solid as convex pieces for MuJoCo's collision (`cell.mandrels.convex`, cached on disk)."""
        return decompose(self.trimesh, self.collision)

    def _mj_pieces(self, child: mujoco.MjSpec, body: mujoco.MjsBody) -> None:
        """The mesh as one visual geom, and its convex pieces as the collision geoms ``piece{i}_collision``."""
        try:
            flat = self.trimesh.convex_hull.volume <= 1e-12
        except Exception:  # qhull refuses coplanar points
            flat = True
        if flat:
            raise ModelError(
                f"mesh file {self.path} is flat (no volume): MuJoCo cannot collide it as a "
                "mesh; expected a closed mould with a thickness"
            )
        add_mesh_asset(child, "mandrel_mesh", self.trimesh)
        add_visual_geom(body, "mesh", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="mandrel_mesh")
        for i, piece in enumerate(self.convex_pieces.meshes()):
            add_mesh_asset(child, f"mandrel_piece{i}", piece)
            add_collision_geom(body, f"piece{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"mandrel_piece{i}")

    def _inertia_resolution(self) -> float:
        return 0.0


def _volume(mesh: Trimesh) -> float:
    """Signed volume [m^3] of a closed mesh (negative when it is inside out), without the inertia."""
    props = trimesh.triangles.mass_properties(mesh.triangles, crosses=mesh.triangles_cross, skip_inertia=True)
    return float(props.volume)


def _sub_centroids(k: int) -> np.ndarray:
    """Barycentric coordinates (k^2, 3) of the centroids of a triangle split into k^2 equal triangles."""
    out = []
    for i in range(k):
        for j in range(k - i):
            out.append(((i + 1 / 3) / k, (j + 1 / 3) / k))
            if i + j < k - 1:
                out.append(((i + 2 / 3) / k, (j + 2 / 3) / k))
    uv = np.asarray(out)
    return np.column_stack([1 - uv.sum(1), uv[:, 0], uv[:, 1]])


def load_mesh(path: str | Path, scale: float = 1.0, max_bytes: int = MAX_MESH_BYTES) -> trimesh.Trimesh:
    """Load a triangle mesh file and scale it to metres.

    Raises:
        ModelError: The file is missing, not STL/OBJ/PLY, over `max_bytes`, unreadable or has no triangles.
    """
    p = Path(path)
    name = plain(p)
    allowed = "an existing STL, OBJ or PLY triangle mesh file"
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise ModelError(f"mesh file {name}: suffix {show(p.suffix)} is not allowed; expected {allowed}")
    try:
        if not p.is_file():
            raise ModelError(f"mesh file {name} does not exist; expected {allowed}")
        size = p.stat().st_size
    except OSError as exc:
        raise ModelError(f"mesh file {name} cannot be read ({exc.strerror}); expected {allowed}") from None
    if size > max_bytes:
        raise ModelError(f"mesh file {name} has {size} bytes; expected a mesh file of at most {max_bytes} bytes")
    try:
        # Unprocessed first: trimesh's processing silently drops the faces of NaN or infinite vertices.
        loaded = trimesh.load(p, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for corrupt files
        # An unparsable ASCII file sends trimesh after optional text-encoding modules: that is a bad file.
        why = "not a valid mesh file" if isinstance(exc, ImportError) else show(str(exc)).strip("'\"")
        raise ModelError(f"mesh file {name} cannot be read ({why}); expected {allowed}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ModelError(f"mesh file {name} has no triangles; expected {allowed}")
    finite = np.isfinite(np.asarray(loaded.vertices, float)).all(axis=1)
    if not finite.all():
        raise ModelError(
            f"mesh file {name} has {int((~finite).sum())} of {len(finite)} vertices that are NaN or infinite; "
            "expected finite vertex coordinates"
        )
    mesh = loaded
    mesh.process()
    mesh.apply_scale(scale)
    return mesh
