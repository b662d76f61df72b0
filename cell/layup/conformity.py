"""Process limits of a course's tows: steering at each tow's inner edge and the rigid roller's gap.

- **Steering.** The geodesic (in-plane) curvature of both edges of every tow; the inner (tighter) edge
  governs, so on a circle course of radius r the inner tow's limit applies at r - W / 2 (W = tows x
  tow width), not at its centreline r - (W - w) / 2.
- **Roller conformity.** The roller is a straight line across the course through the contact point (the
  course's e3), as wide as the head. Seated on the surface it stands off by d(v) - min(d, 0), where d(v)
  is the distance along the surface normal of its point at offset v: on a convex surface the centre
  touches and the edges stand off (on a sphere of radius R, sqrt(R^2 + v^2) - R), over a concave one the
  edges touch and the centre bridges. A tow is compacted where its edges' and centre's gaps are within
  the roller's compliance.
"""

from __future__ import annotations

import numpy as np

from cell.layup import paths
from cell.layup.paths import ToolPath
from cell.layup.plies import PlyRules
from cell.layup.towlines import PathLines, offset_lines, offsets
from cell.mandrels import Mandrel


def roller_gaps(mandrel: Mandrel, path: ToolPath, lines: PathLines | None = None) -> np.ndarray:
    """Gap between the seated roller line and the surface at each tow's edges and centre, (M, 2T + 1) [m].

    Column j is at offset (j - T) w / 2 along e3: tow k's edges are columns 2k and 2k + 2, its centre 2k + 1.

    Args:
        mandrel: The surface.
        path: The program.
        lines: The program's tow lines (`towlines.path_lines`), if at hand: on a mesh, where their
            offsets are the roller's, they are the roller line's points projected onto the surface
            already, and are not queried again.
    """
    w, t = path.tow_width, path.tows
    v = (np.arange(2 * t + 1) - t) * 0.5 * w
    p = path.points[:, None] + v[None, :, None] * path.e3[:, None]
    point, normal = np.zeros_like(p), np.zeros_like(p)
    ask = np.ones(p.shape[:2], bool)
    if lines is not None and lines.normal is not None:
        # The same offset (to the last bit) is the same tangent-plane point, projected the same way.
        have = lines.u == v[None]
        point[have], normal[have] = lines.end[have], lines.normal[have]
        ask = ~have
    if ask.any():
        q = mandrel.query(p[ask], signed=False, patches=tuple(mandrel.layup_patches))
        point[ask], normal[ask] = q.point, q.normal
    # Along the surface normal only: past the surface's edge there is no surface to stand off from.
    d = np.einsum("ij,ij->i", (p - point).reshape(-1, 3), normal.reshape(-1, 3)).reshape(len(p), len(v))
    return d - np.minimum(d.min(axis=1, keepdims=True), 0.0)


def tow_roller_gaps(mandrel: Mandrel, path: ToolPath, lines: PathLines | None = None) -> np.ndarray:
    """The largest roller gap over each tow's edges and centre, (M, T) [m] (``lines`` as `roller_gaps`)."""
    g = roller_gaps(mandrel, path, lines)
    return np.maximum(np.maximum(g[:, 0:-1:2], g[:, 2::2]), g[:, 1::2])


def edge_radii(mandrel: Mandrel, path: ToolPath, lines: PathLines | None = None) -> np.ndarray:
    """Geodesic steering radius of each tow's inner (tighter) edge at every point, (M, T) [m] (inf: straight).

    Args:
        mandrel: The surface.
        path: The program.
        lines: The program's tow lines (`towlines.path_lines`), if at hand (else the edges are walked).
    """
    out = np.full((len(path.points), path.tows), np.inf)
    rules = path.rules or (PlyRules(),) * max(1, len(path.ply_angles))
    patches = tuple(mandrel.layup_patches)
    w = path.tow_width
    for ply in np.unique(path.ply):
        idx = np.flatnonzero(path.ply == ply)
        if lines is None:
            o = offsets(path.tows, w, rules[min(int(ply), len(rules) - 1)].active_tows)
            u = np.r_[o - 0.5 * w, o[-1] + 0.5 * w]
            edge_lines = offset_lines(mandrel, path.points[idx], path.frames[idx], u, step=0.5 * w)
        else:
            edge_lines = lines.rows(idx, slice(0, None, 2))
        edges, u, reach = edge_lines.end, edge_lines.u, edge_lines.reach()
        # An edge past the surface's edge is clamped onto it: that polyline follows the boundary, it is no
        # tow edge to steer (the tow is cut there by its coverage rule, or hangs over the edge).
        clamped = (u[None] < -reach[:, [0]] + 1e-12) | (u[None] > reach[:, [1]] - 1e-12)
        normals = mandrel.query(edges.reshape(-1, 3), signed=False, patches=patches).normal.reshape(edges.shape)
        kappa = np.zeros(edges.shape[:2])
        course = path.course[idx]
        bounds = np.flatnonzero(np.diff(course)) + 1
        for c in np.split(np.arange(len(idx)), bounds):
            if len(c) < 3:
                continue
            for j in range(edges.shape[1]):
                # An offset curve along the surface runs parallel to the course: its tangent is the course's,
                # brought into the tangent plane where the edge lies.
                e, n = edges[c, j], normals[c, j]
                e1 = path.e1[idx[c]] - np.einsum("ij,ij->i", path.e1[idx[c]], n)[:, None] * n
                e1 /= np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
                k = paths._geodesic_curvature(e, e1, np.cross(n, e1))  # noqa: SLF001
                k = np.where(clamped[c[:-2], j] | clamped[c[1:-1], j] | clamped[c[2:], j], 0.0, k)
                kappa[c, j] = np.r_[k[0], k, k[-1]]
        kappa = np.where(kappa < 1e-6, 0.0, kappa)  # below 1/(1000 km): a straight edge's round-off
        k_tow = np.maximum(kappa[:, :-1], kappa[:, 1:])
        out[idx] = np.where(k_tow > 0, 1.0 / np.maximum(k_tow, 1e-300), np.inf)
    return out


def laid_points(path: ToolPath) -> np.ndarray:
    """(M, T): the tow is laid at the point (on the segment it starts or the one it ends)."""
    assert path.tow_on is not None  # `ToolPath.__post_init__` sets it
    on = path.tow_on.copy()
    prev = np.r_[False, path.course[1:] == path.course[:-1]]
    on[1:] |= path.tow_on[:-1] & prev[1:, None]
    return on


def laid_edge_radii(mandrel: Mandrel, path: ToolPath, lines: PathLines | None = None) -> np.ndarray:
    """`edge_radii` where the tow is laid (`laid_points`), inf elsewhere, (M, T) [m].

    The one steering evaluation of a program: the quality counts the laid points below
    ``path.min_steering_radius``, and the tow planner drops tows until there are none (`cell.layup.tows.layout`
    checks its program with this very call, on the program's own points).
    """
    return np.where(laid_points(path), edge_radii(mandrel, path, lines), np.inf)


__all__ = ["edge_radii", "laid_edge_radii", "laid_points", "roller_gaps", "tow_roller_gaps"]
