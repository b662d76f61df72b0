"""Small mesh-building steps the mandrels share: chaining edges into loops, stitching loops, orienting."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import trimesh


def chain_edges(edges: np.ndarray) -> list[np.ndarray]:
    """Chain undirected edges (E, 2) into vertex-index polylines; closed loops repeat their first index."""
    adj: dict[int, list[int]] = defaultdict(list)
    for a, b in np.asarray(edges, int):
        adj[a].append(b)
        adj[b].append(a)
    used: set[tuple[int, int]] = set()
    out: list[np.ndarray] = []
    # Open chains start at vertices of odd degree; what remains are closed loops.
    starts = [v for v, n in adj.items() if len(n) % 2 == 1] + list(adj)
    for s in starts:
        for nb in adj[s]:
            if (min(s, nb), max(s, nb)) in used:
                continue
            chain = [s]
            cur, nxt = s, nb
            while True:
                used.add((min(cur, nxt), max(cur, nxt)))
                chain.append(nxt)
                cur = nxt
                cand = [w for w in adj[cur] if (min(cur, w), max(cur, w)) not in used]
                if not cand:
                    break
                nxt = cand[0]
            out.append(np.asarray(chain))
    return out


def chain_segments(segments: np.ndarray, tol: float = 1e-9) -> list[np.ndarray]:
    """Chain line segments (S, 2, 3) [m] whose end points coincide (within ``tol``) into (K, 3) polylines."""
    seg = np.asarray(segments, float).reshape(-1, 3)
    if len(seg) == 0:
        return []
    key = np.round(seg / tol).astype(np.int64)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()
    verts = np.zeros((inv.max() + 1, 3))
    verts[inv] = seg
    edges = inv.reshape(-1, 2)
    edges = edges[edges[:, 0] != edges[:, 1]]
    return [verts[c] for c in chain_edges(edges)]


def strip_faces(row_a: np.ndarray, row_b: np.ndarray) -> np.ndarray:
    """Triangles joining two closed vertex rows of equal length, vertex i of one to vertex i of the other."""
    a, b = np.asarray(row_a), np.asarray(row_b)
    a1, b1 = np.roll(a, -1), np.roll(b, -1)
    return np.concatenate([np.stack([a, b, b1], 1), np.stack([a, b1, a1], 1)])


def orient_outward(vertices: np.ndarray, faces: np.ndarray, outward: np.ndarray) -> np.ndarray:
    """Flip faces (F, 3) whose winding normal disagrees with ``outward`` (F, 3) at their centroids."""
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", n, outward) < 0
    faces = faces.copy()
    faces[flip] = faces[flip][:, ::-1]
    return faces


def grid_faces(n_rows: int, n_cols: int, offset: int = 0, periodic: bool = True) -> np.ndarray:
    """Triangles of an (n_rows, n_cols) vertex grid stored row-major, periodic along the columns."""
    r, c = (
        a.ravel()
        for a in np.meshgrid(np.arange(n_rows - 1), np.arange(n_cols if periodic else n_cols - 1), indexing="ij")
    )
    c1 = (c + 1) % n_cols
    v00, v01 = r * n_cols + c, r * n_cols + c1
    v10, v11 = (r + 1) * n_cols + c, (r + 1) * n_cols + c1
    return offset + np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])


def fan_faces(ring: np.ndarray, centre: int) -> np.ndarray:
    """Triangles joining a closed ring of vertex indices to one ``centre`` vertex."""
    ring = np.asarray(ring)
    return np.stack([np.full(len(ring), centre), ring, np.roll(ring, -1)], 1)


def make_solid(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """A trimesh from raw arrays with duplicate vertices merged (no other processing)."""
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    mesh.merge_vertices(digits_vertex=12)
    mesh.remove_unreferenced_vertices()
    return mesh


def height_field_solid(x: np.ndarray, y: np.ndarray, top: np.ndarray, bottom: float) -> trimesh.Trimesh:
    """A closed solid between a height field and a flat bottom: a panel mould.

    Args:
        x: Grid abscissae (n,) [m], increasing.
        y: Grid ordinates (m,) [m], increasing.
        top: Heights of the top surface (n, m) [m] at (x[i], y[j]), above ``bottom`` everywhere.
        bottom: Height of the flat bottom face [m].

    Returns:
        The solid, its top and bottom two grids of 2 (n - 1)(m - 1) triangles joined by walls, wound
        outward (normals out of the material).
    """
    n, m = len(x), len(y)
    xx, yy = np.meshgrid(np.asarray(x, float), np.asarray(y, float), indexing="ij")
    flat = np.column_stack([xx.ravel(), yy.ravel(), np.full(n * m, float(bottom))])
    upper = flat.copy()
    upper[:, 2] = np.asarray(top, float).ravel()
    grid = grid_faces(n, m, periodic=False)  # normals along +z: (x, y) is right-handed
    ij = np.arange(n * m).reshape(n, m)
    loop = np.concatenate([ij[:-1, 0], ij[-1, :-1], ij[::-1, -1][:-1], ij[0, ::-1][:-1]])  # counter-clockwise
    faces = np.concatenate([grid, grid[:, ::-1] + n * m, strip_faces(loop, loop + n * m)])
    mesh = make_solid(np.concatenate([upper, flat]), faces)
    if mesh.volume < 0:
        mesh.invert()
    return mesh
