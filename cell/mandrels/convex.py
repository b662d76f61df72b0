"""Convex pieces of a mesh mandrel for MuJoCo's collision, by CoACD, cached on disk by content hash.

MuJoCo collides a mesh geom as its convex hull, which fills a concave mould's concavities. A mesh mandrel
collides instead as the union of convex pieces that CoACD (Wei et al., SIGGRAPH 2022) cuts it into: each
piece is the hull of a part of the solid, so the union follows the surface to within the decomposition's
concavity, and a point in a concavity (above the surface, below the whole hull) is free space.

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
import trimesh

from cell.math import as_batch

#: Environment variable that overrides the cache folder.
CACHE_ENV = "CELL_CACHE_DIR"
#: Layout version of a cache entry; a change makes every old entry a miss.
FORMAT = 1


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
    """

    threshold: float = 0.02
    mcts_iterations: int = 150
    mcts_nodes: int = 20
    mcts_max_depth: int = 3
    resolution: int = 2000
    seed: int = 0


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


def _read(path: Path, key: str) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]] | None:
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


def _coacd(mesh: trimesh.Trimesh, settings: Settings) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """CoACD on a manifold mesh (no remeshing preprocess: it would move the surface), each piece as its hull."""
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
    hulls = [trimesh.Trimesh(v, f).convex_hull for v, f in parts]
    return tuple(np.asarray(h.vertices, float) for h in hulls), tuple(np.asarray(h.faces, np.int64) for h in hulls)


def decompose(mesh: trimesh.Trimesh, settings: Settings = DEFAULT, cache: Path | None = None) -> ConvexPieces:
    """The convex pieces of a closed mesh [m], from the cache or decomposed now (and cached).

    Args:
        mesh: A watertight, consistently wound solid [m] (in the frame the pieces are wanted in).
        settings: CoACD's parameters.
        cache: The cache folder (default `cache_dir()`).

    Returns:
        The pieces, with their cache key and whether they came from the cache.
    """
    start = time.perf_counter()
    key = cache_key(mesh, settings)
    path = (cache or cache_dir()) / f"{key}.npz"
    hit = _read(path, key)
    if hit is not None:
        return ConvexPieces(hit[0], hit[1], key, True, time.perf_counter() - start)
    vertices: tuple[np.ndarray, ...]
    faces: tuple[np.ndarray, ...]
    if trimesh.convex.is_convex(mesh):  # its own hull: nothing to cut
        hull = mesh.convex_hull
        vertices, faces = (np.asarray(hull.vertices, float),), (np.asarray(hull.faces, np.int64),)
    else:
        vertices, faces = _coacd(mesh, settings)
    _write(path, key, vertices, faces)
    return ConvexPieces(vertices, faces, key, False, time.perf_counter() - start)


def deviation(pieces: ConvexPieces, points: np.ndarray) -> np.ndarray:
    """Signed distance (N,) [m] from points (N, 3) [m] to the surface of the pieces' union, positive inside.

    For points on the true surface this is how far the collision surface stands above it (positive) or
    below it (negative). Outside every piece it is exact (the nearest piece's distance); inside, it is the
    depth in the piece that holds the point deepest, a lower bound of the depth in the union.
    """
    p = as_batch(points, (3,), "points")
    inside = np.zeros(len(p), bool)
    depth = np.zeros(len(p))
    outside = np.full(len(p), np.inf)
    for mesh in pieces.meshes():
        vertices, faces = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
        d = np.sqrt(igl.point_mesh_squared_distance(p, vertices, faces)[0])
        normal = mesh.face_normals
        offset = np.einsum("ij,ij->i", normal, mesh.triangles[:, 0])
        within = np.concatenate(  # a convex solid: inside every face's plane (in blocks: (block, F) floats)
            [(p[i : i + _BLOCK] @ normal.T - offset).max(axis=1) < 0 for i in range(0, len(p), _BLOCK)]
        )
        depth = np.where(within, np.maximum(depth, d), depth)
        inside |= within
        outside = np.minimum(outside, d)
    return np.where(inside, depth, -outside)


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
    "deviation",
]
