"""Tow geometry: where each tow of a course lies, offset along the surface from the course centreline."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cell.layup import paths
from cell.layup.paths import ToolPath
from cell.layup.plies import PlyRules
from cell.mandrels import Mandrel, MeshMandrel, Plate


def offsets(tows: int, tow_width: float, active: int | None = None) -> np.ndarray:
    """Across-course offsets (T,) [m] of the tow centrelines along e3, the active tows centred on the course.

    Args:
        tows: Tows of the head (T).
        tow_width: [m].
        active: Tows fed (the central ones, from tow (T - active) // 2); None: all.
    """
    a = tows if active is None else int(active)
    k0 = (tows - a) // 2
    return (np.arange(tows) - k0 + 0.5 - 0.5 * a) * tow_width


def active_mask(tows: int, active: int | None) -> np.ndarray:
    """(T,) bool: the tows fed."""
    a = tows if active is None else int(active)
    k0 = (tows - a) // 2
    k = np.arange(tows)
    return (k >= k0) & (k < k0 + a)


def edges_and_centres(tows: int, tow_width: float, active: int | None = None) -> np.ndarray:
    """Across-course offsets (2T + 1,) [m] of every tow's edges and centre: tow k spans columns 2k (its
    -e3 edge), 2k + 1 (its centre) and 2k + 2 (its +e3 edge)."""
    o = offsets(tows, tow_width, active)
    return np.sort(np.r_[o - 0.5 * tow_width, o[-1] + 0.5 * tow_width, o])


@dataclass(frozen=True, eq=False)
class Lines:
    """Points offset along the surface from course points, across the course (`offset_lines`).

    Attributes:
        end: The offset points (N, L, 3) [m] (where the surface ends first: its edge).
        stop: (N, L) how far the surface reaches where it ends before the offset [m]; inf where the
            offset is reached.
        u: The signed offsets (L,) [m] along e3.
        normal: On a mesh, the surface normal (N, L, 3) at ``end`` (the offsets are tangent-plane points
            projected onto the surface, `_projected_lines`); None elsewhere.
    """

    end: np.ndarray
    stop: np.ndarray
    u: np.ndarray
    normal: np.ndarray | None = None

    def reach(self, columns: slice | np.ndarray = slice(None)) -> np.ndarray:
        """The surface's reach (N, 2) [m] along -e3 and +e3 seen by the offsets ``columns`` (inf: it reaches
        every one of them)."""
        u, stop = self.u[columns], self.stop[:, columns]
        reach = np.full((len(stop), 2), np.inf)
        for side, cols in ((0, u < 0), (1, u > 0)):
            reach[:, side] = stop[:, cols].min(axis=1, initial=np.inf)
        return reach


def offset_lines(mandrel: Mandrel, points: np.ndarray, frames: np.ndarray, u: np.ndarray, step: float) -> Lines:
    """Points offset along the surface from course points, across the course (along e3).

    Each point's offsets depend on that point alone, so the lines of a subset of the points are the same
    rows of the lines of all of them.

    Args:
        mandrel: The surface.
        points: Course points (N, 3) [m].
        frames: Their Eq. 28 frames (N, 3, 3).
        u: Signed offsets (L,) [m] along e3.
        step: Marching step [m].
    """
    n, m = len(points), len(u)
    if isinstance(mandrel, Plate):  # the top is a plane: the offsets are straight, the edge is the outline
        return Lines(points[:, None] + u[None, :, None] * frames[:, None, :, 2], np.full((n, m), np.inf), u)
    patches = tuple(mandrel.layup_patches)
    if isinstance(mandrel, MeshMandrel):
        return _projected_lines(mandrel, points, frames, u, patches)
    start = np.repeat(points, m, axis=0)
    sign = np.tile(np.where(u >= 0, 1.0, -1.0), n)
    direction = sign[:, None] * np.repeat(frames[:, :, 2], m, axis=0)
    length = np.tile(np.abs(u), n)
    out = paths.walk(mandrel, start, direction, length, patches, step=step)
    end = out.end.reshape(n, m, 3)
    travelled = out.travelled.reshape(n, m)
    short = ~out.complete.reshape(n, m)
    return Lines(end, np.where(short, travelled, np.inf), u)


def lateral_lines(
    mandrel: Mandrel, points: np.ndarray, frames: np.ndarray, u: np.ndarray, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """`offset_lines`'s offset points (N, L, 3) [m] and the surface's reach (N, 2) [m] along -e3 and +e3 (inf
    where it reaches every offset), as a pair.
    """
    lines = offset_lines(mandrel, points, frames, u, step)
    return lines.end, lines.reach()


def _projected_lines(
    mandrel: MeshMandrel, points: np.ndarray, frames: np.ndarray, u: np.ndarray, patches: tuple[int, ...]
) -> Lines:
    """`offset_lines` on a mesh: the tangent-plane offsets projected onto the surface, one query each.

    Marching a mesh costs a closest-point query per step; projecting the tangent-plane point instead
    shortens an offset u on a surface of curvature k by about u^3 k^2 / 3 (0.13 mm at 25 mm on a
    200 mm radius), which is below the mesh's own facet error there. A projection clamped at the layup
    surface's boundary (its residual not along the normal) is past the edge: the reach is the distance
    to the clamped point.
    """
    n, m = len(points), len(u)
    target = (points[:, None] + u[None, :, None] * frames[:, None, :, 2]).reshape(-1, 3)
    q = mandrel.query(target, signed=False, patches=patches)
    r = target - q.point
    rn = np.einsum("ij,ij->i", r, q.normal)
    off = (np.linalg.norm(r - rn[:, None] * q.normal, axis=1) > 1e-9 + 0.5 * np.abs(rn)).reshape(n, m)
    end = q.point.reshape(n, m, 3)
    dist = np.linalg.norm(end - points[:, None], axis=2)
    return Lines(end, np.where(off, dist, np.inf), u, q.normal.reshape(n, m, 3))


@dataclass(frozen=True, eq=False)
class PathLines:
    """Every tow's edges and centre at every program point, offset along the surface (`path_lines`).

    Attributes:
        end: (M, 2T + 1, 3) [m]: tow k's -e3 edge in column 2k, its centre in 2k + 1, its +e3 edge in
            2k + 2 (the offsets of its ply's active tows, `edges_and_centres`).
        stop: (M, 2T + 1) as `Lines.stop`.
        u: (M, 2T + 1) the offsets of each point's ply [m].
        normal: On a mesh, the surface normal (M, 2T + 1, 3) at ``end``; None elsewhere.
    """

    end: np.ndarray
    stop: np.ndarray
    u: np.ndarray
    normal: np.ndarray | None = None

    @property
    def centres(self) -> np.ndarray:
        """Every tow's centreline point (M, T, 3) [m]."""
        return self.end[:, 1::2]

    @property
    def edges(self) -> np.ndarray:
        """The tow edges (M, T + 1, 3) [m]: tow k between edges k and k + 1."""
        return self.end[:, 0::2]

    def rows(self, idx: np.ndarray, columns: slice = slice(None)) -> Lines:
        """The `Lines` of the program points ``idx`` (of one ply) at the offsets ``columns``."""
        normal = None if self.normal is None else self.normal[idx][:, columns]
        return Lines(self.end[idx][:, columns], self.stop[idx][:, columns], self.u[idx[0], columns], normal)


#: The last programs' tow lines (`path_lines`), by the identity of what they are computed from: the tow
#: planner checks its program's steering with them, then the quality measures the same program.
_LINES: dict[tuple, tuple[tuple, PathLines]] = {}
_KEPT = 2


def path_lines(mandrel: Mandrel, path: ToolPath) -> PathLines:
    """Every tow's edges and centre at every program point (`PathLines`), one `offset_lines` per ply.

    The same mandrel and program arrays again (a program rebuilt with new notes, say) give the same,
    read-only, `PathLines` without walking the lines again.
    """
    sources = (mandrel, path.points, path.frames, path.ply, path.rules)
    key = (*(id(x) for x in sources), path.tows, path.tow_width, path.ply_angles)
    hit = _LINES.get(key)
    if hit is not None and all(a is b for a, b in zip(hit[0], sources, strict=True)):
        return hit[1]
    out = _path_lines(mandrel, path)
    for a in (out.end, out.stop, out.u, out.normal):
        if a is not None:
            a.setflags(write=False)
    _LINES[key] = (sources, out)  # holding the sources keeps their ids from being reused
    while len(_LINES) > _KEPT:
        _LINES.pop(next(iter(_LINES)))
    return out


def _path_lines(mandrel: Mandrel, path: ToolPath) -> PathLines:
    rules = path.rules or (PlyRules(),) * max(1, len(path.ply_angles))
    m = 2 * path.tows + 1
    end, stop, u = (
        np.zeros((len(path.points), m, 3)),
        np.full((len(path.points), m), np.inf),
        np.zeros((len(path.points), m)),
    )
    normal = np.zeros((len(path.points), m, 3)) if isinstance(mandrel, MeshMandrel) else None
    for ply in np.unique(path.ply):
        idx = np.flatnonzero(path.ply == ply)
        rule = rules[min(int(ply), len(rules) - 1)]
        v = edges_and_centres(path.tows, path.tow_width, rule.active_tows)
        lines = offset_lines(mandrel, path.points[idx], path.frames[idx], v, step=0.5 * path.tow_width)
        end[idx], stop[idx], u[idx] = lines.end, lines.stop, v
        if normal is not None and lines.normal is not None:
            normal[idx] = lines.normal
    return PathLines(end, stop, u, normal)


def centrelines(mandrel: Mandrel, path: ToolPath) -> np.ndarray:
    """Every tow's centreline point at every program point, (M, T, 3) [m], offset along the surface."""
    out = np.zeros((len(path.points), path.tows, 3))
    rules = path.rules or (PlyRules(),) * max(1, len(path.ply_angles))
    for ply in np.unique(path.ply):
        idx = np.flatnonzero(path.ply == ply)
        o = offsets(path.tows, path.tow_width, rules[min(int(ply), len(rules) - 1)].active_tows)
        lines, _ = lateral_lines(mandrel, path.points[idx], path.frames[idx], o, step=0.5 * path.tow_width)
        out[idx] = lines
    return out


__all__ = [
    "Lines",
    "PathLines",
    "active_mask",
    "centrelines",
    "edges_and_centres",
    "lateral_lines",
    "offset_lines",
    "offsets",
    "path_lines",
]
