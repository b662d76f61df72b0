"""Quality per tow, as an AFP process engineer reads it (issue 13, items 3 to 5).

Everything is measured on the laid tows, not on the course bands:

- **Coverage, gaps, overlaps.** The ply's surface (inside its boundary, or the patches its courses lie
  on) is sampled; a sample is covered by a laid tow segment when it lies within half a tow width across
  it, between its ends and on the same side of the mandrel. Layers are counted per tow piece, and a tow
  that comes back over the same place (a spiral's next turn) counts again, so self-overlap is in the
  overlap area (areas are the samples' areas: an unbiased estimate, resolved to the sample spacing).
- **Gap and overlap widths** are measured exactly, from the tow edges (`_edge_widths`): at every laid tow
  segment's start, middle and end, each edge's line across the fibre (in the segment's tangent plane) is followed
  outwards to the first other laid tow it meets (the gap, up to one tow width) and, where the edge lies
  inside another tow, back inwards to where it leaves it (the overlap, up to one tow width). Only gaps
  whose line stays inside the ply's surface count, so a gap is only ever between tows or courses that
  are neighbours, never across a laid region or past a boundary. Regions wider than that are read from
  the samples too: the diameter of the largest disk inside the uncovered (doubly covered) samples,
  bounded by the other samples and the ply's boundary and surface edge, less one sample spacing. A region
  one or two samples across reads one spacing whatever its width, so that reading counts only above 1.5
  spacings, where it is at least 1.83 spacings and the region at least two wide: 1.6 mm for 1/8 in tows
  at the default spacing, twice the default 0.76 mm tolerances, so no verdict there hinges on the grid.
  Not measured exactly: a gap between a tow and the ply's boundary or the surface's edge narrower than
  about three spacings (the grid's reading is dropped and no tow edge sees it).
- **Material outside the boundary**: covered samples outside the ply boundary, plus tow width that hangs
  past the edge of the layup surface.
- **Steering, per tow.** The geodesic curvature of both edges of every laid tow; the inner (tighter)
  edge governs, so a circle course of radius r has its inner tow's limit at r - W / 2.
- **Roller conformity.** The rigid roller line across the course (the course's e3, at the contact point)
  against the surface: the gap at each laid tow's edges and centre, after the roller settles on the
  surface (concave bridging counts the same way).
- **Fibre angle** against the ply's reference direction (`ToolPath.nominal`): for parallel courses the
  ply angle about the mandrel z, for hoops and circles the hoop direction (along the circle of latitude),
  for the Y patterns the branch direction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from scipy.spatial import cKDTree

from cell.layup import conformity, towlines, tows
from cell.layup.conformity import edge_radii, roller_gaps
from cell.layup.paths import ToolPath
from cell.layup.plies import PlyRules
from cell.mandrels import Mandrel, MeshMandrel, Plate
from cell.mandrels.base import LayupSamples


@dataclass(frozen=True)
class Where:
    """A place on the program: course, tow and arc length along the course [m] (tow -1: the course)."""

    course: int
    tow: int
    arc: float

    def as_dict(self) -> dict:
        return {"course": self.course, "tow": self.tow, "arc_mm": 1e3 * self.arc}


@dataclass(frozen=True)
class PlyTowQuality:
    """Quality of one ply's laid tows.

    Attributes:
        ply: Ply id.
        area: Area of the ply's surface [m^2] (inside its boundary).
        coverage: Covered fraction of ``area``.
        gap_area: Uncovered area inside the boundary [m^2].
        overlap_area: Area covered by two or more tow layers, self-overlap included [m^2].
        outside_area: Tow material outside the boundary or past the surface's edge [m^2].
        max_gap: Width of the widest gap [m]; ``gap_at`` where it is.
        max_overlap: Width of the widest overlap [m]; ``overlap_at`` where it is.
    """

    ply: int
    area: float
    coverage: float
    gap_area: float
    overlap_area: float
    outside_area: float
    max_gap: float
    max_overlap: float
    gap_at: Where | None = None
    overlap_at: Where | None = None


@dataclass(frozen=True)
class TowQuality:
    """The per-tow quality of a program.

    Attributes:
        plies: Per ply.
        coverage: Smallest ply coverage (0..1).
        gap_area, overlap_area, outside_area: Sums over plies [m^2].
        max_gap, max_overlap: Largest over plies [m], with where.
        adds, cuts: Tow adds and cuts (every laid tow piece has one of each).
        adds_per_tow, cuts_per_tow: By tow index across the course.
        min_cut_length_events: Tow pieces not laid because they are shorter than the minimum cut length.
        min_gap_length_events: Gaps laid over because they are shorter than the minimum gap length.
        min_steering_radius: Smallest geodesic radius of any laid tow's inner edge [m]; ``steering_at``.
        steering_limit: The limit [m].
        steering_violations: Laid tow points whose inner-edge radius is below the limit.
        max_roller_gap: Largest gap between the rigid roller line and the surface under a laid tow [m].
        roller_compliance: The largest gap the roller closes [m].
        roller_violations: Laid tow points whose roller gap exceeds it; ``roller_at`` the worst.
        max_angle_deviation: Largest angle between a laid tow and the ply's reference direction [rad].
        reference: What the reference direction is, for this pattern.
        decisions: What the tow planner changed to keep within the process limits.
        min_laid_length: The shortest laid tow piece [m] (inf: none laid).
        sheet: The surface maps the coverage, gap and overlap figures are measured on (`Sheet`), for the
            defect maps (not part of `as_dict`).
    """

    plies: tuple[PlyTowQuality, ...]
    coverage: float
    gap_area: float
    overlap_area: float
    outside_area: float
    max_gap: float
    max_overlap: float
    adds: int
    cuts: int
    adds_per_tow: tuple[int, ...]
    cuts_per_tow: tuple[int, ...]
    min_cut_length_events: tuple[dict, ...]
    min_gap_length_events: tuple[dict, ...]
    min_steering_radius: float
    steering_limit: float
    steering_violations: int
    max_roller_gap: float
    roller_compliance: float
    roller_violations: int
    max_angle_deviation: float
    reference: str
    gap_at: Where | None = None
    overlap_at: Where | None = None
    steering_at: Where | None = None
    roller_at: Where | None = None
    decisions: tuple[dict, ...] = field(default_factory=tuple)
    min_laid_length: float = np.inf
    sheet: Sheet | None = field(default=None, compare=False, repr=False)

    def as_dict(self) -> dict:
        """JSON-ready figures: mm, mm^2, percent, degrees."""
        return {
            **_area_figures(self),
            "adds": self.adds,
            "cuts": self.cuts,
            "adds_per_tow": list(self.adds_per_tow),
            "cuts_per_tow": list(self.cuts_per_tow),
            "min_cut_length_events": list(self.min_cut_length_events),
            "min_gap_length_events": list(self.min_gap_length_events),
            "min_steering_radius_mm": _mm(self.min_steering_radius),
            "min_steering_radius_at": _at(self.steering_at),
            "steering_limit_mm": _mm(self.steering_limit),
            "steering_violations": self.steering_violations,
            "max_roller_gap_mm": _mm(self.max_roller_gap),
            "max_roller_gap_at": _at(self.roller_at),
            "roller_compliance_mm": _mm(self.roller_compliance),
            "roller_violations": self.roller_violations,
            "max_angle_deviation_deg": float(np.degrees(self.max_angle_deviation)),
            "angle_reference": self.reference,
            "decisions": list(self.decisions),
            "min_laid_length_mm": _mm(self.min_laid_length),
            "plies": [{"ply": q.ply, "area_mm2": 1e6 * q.area, **_area_figures(q)} for q in self.plies],
        }


def _mm(v: float) -> float | None:
    return None if not np.isfinite(v) else 1e3 * float(v)


def _at(w: Where | None) -> dict | None:
    return None if w is None else w.as_dict()


def _area_figures(q: PlyTowQuality | TowQuality) -> dict:
    """The coverage, gap, overlap and outside figures a ply and the whole layup share, JSON-ready."""
    return {
        "coverage_pct": 100 * q.coverage,
        "gap_area_mm2": 1e6 * q.gap_area,
        "overlap_area_mm2": 1e6 * q.overlap_area,
        "outside_area_mm2": 1e6 * q.outside_area,
        "max_gap_mm": _mm(q.max_gap),
        "max_gap_at": _at(q.gap_at),
        "max_overlap_mm": _mm(q.max_overlap),
        "max_overlap_at": _at(q.overlap_at),
    }


#: The reference direction of the fibre angle, by pattern.
REFERENCE = {
    "parallel": "the ply angle about the mandrel z from +x, projected onto the surface",
    "meridian": "flange: the ply angle about the mandrel z; dome circles: the hoop (circle of latitude) direction",
    "hoop": "the hoop direction (along the circle of latitude); the ply angle does not apply",
    "helical": "the hoop direction (along the circle of latitude); the ply angle does not apply",
    "wrap": "the hoop direction round the branch",
    "top": "the branch axis",
}


@dataclass(frozen=True, eq=False)
class Sheet:
    """The laid tows of a program as surface maps, for the quality figures and the defect maps.

    Attributes:
        samples: Surface samples (N, 3) [m] of every ply's surface; ``ply`` (N,) which ply.
        area: Sample areas (N,) [m^2].
        inside: (N,) inside the ply boundary (the ply's surface).
        layers: (N,) tow layers covering the sample (inclusive of the tow edges).
        strict: (N,) layers strictly inside the tows (for overlaps: touching tows do not overlap).
        spacing: The sample spacing [m].
        segments: Per ply, the laid tow segments the layers were counted from (`_segments`), for the
            widths between tows (`_edge_widths`).
    """

    samples: np.ndarray
    ply: np.ndarray
    area: np.ndarray
    inside: np.ndarray
    layers: np.ndarray
    strict: np.ndarray
    spacing: float = 0.0
    segments: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)


def _segments(path: ToolPath, lines: np.ndarray, sel: np.ndarray) -> dict[str, np.ndarray]:
    """Laid tow segments of the program points ``sel``: start (S, 3), direction, normal, length, ids."""
    assert path.tow_on is not None  # `ToolPath.__post_init__` sets it
    starts: list[np.ndarray] = []
    ends: list[np.ndarray] = []
    ids: list[np.ndarray] = []
    for course in path.courses():
        c = np.intersect1d(course, sel)
        if len(c) < 2:
            continue
        on = path.tow_on[c[:-1]]
        i, t = np.nonzero(on)
        starts.append(lines[c[i], t])
        ends.append(lines[c[i + 1], t])
        ids.append(np.column_stack([c[i], t]))
    if not starts:
        z = np.zeros((0, 3))
        return {
            "a": z,
            "d": z,
            "n": z,
            "length": np.zeros(0),
            "point": np.zeros(0, int),
            "tow": np.zeros(0, int),
            "turn": np.zeros(0),
        }
    a, b, k = np.concatenate(starts), np.concatenate(ends), np.concatenate(ids)
    d = b - a
    length = np.linalg.norm(d, axis=1)
    d = d / np.maximum(length, 1e-300)[:, None]
    n = path.e2[k[:, 0]]
    n = n - np.einsum("ij,ij->i", n, d)[:, None] * d
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    # How far the course turns over the segment [rad]: a chain of straight segments along a curved tow
    # leaves wedges at its joints and slivers at its edges, which the covered test allows for.
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", path.e1[k[:, 0]], path.e1[k[:, 0] + 1]), -1.0, 1.0))
    return {"a": a, "d": d, "n": n, "length": length, "point": k[:, 0], "tow": k[:, 1], "turn": turn}


def _layers(
    seg: dict[str, np.ndarray], path: ToolPath, samples: np.ndarray, normals: np.ndarray, width: float
) -> tuple[np.ndarray, np.ndarray]:
    """Tow layers over each sample, inclusive and strict (a tow piece coming back counts again)."""
    n = len(samples)
    if len(seg["a"]) == 0 or n == 0:
        return np.zeros(n, int), np.zeros(n, int)
    mid = seg["a"] + 0.5 * seg["length"][:, None] * seg["d"]
    tree = cKDTree(mid)
    radius = float(np.hypot(0.5 * seg["length"].max(), 0.5 * width)) + 1e-9
    kmax = min(len(mid), 24)
    found = tree.query(samples, k=kmax, distance_upper_bound=radius)
    dist, j = np.asarray(found[0]), np.asarray(found[1])
    if dist.ndim == 1:
        dist, j = dist[:, None], j[:, None]
    ok = np.isfinite(dist)
    jj = np.where(ok, j, 0)
    # Only the pairs within reach (a few percent of them) are measured.
    rows, cols = np.nonzero(ok)
    jv = j[rows, cols]
    r = samples[rows] - seg["a"][jv]
    d, nn = seg["d"][jv], seg["n"][jv]
    along = np.einsum("ij,ij->i", r, d)
    across = np.abs(np.einsum("ij,ij->i", r, np.cross(nn, d)))
    off = np.abs(np.einsum("ij,ij->i", r, nn))
    facing = np.einsum("ij,ij->i", normals[rows], nn) > 0.5
    turn = np.minimum(seg["turn"][jv], 0.5)
    wedge = 0.5 * width * np.tan(turn) + 1e-12
    length = seg["length"][jv]
    base = facing & (along >= -wedge) & (along <= length + wedge) & (off < 0.25 * width)
    inc, stc = np.zeros(ok.shape, bool), np.zeros(ok.shape, bool)
    inc[rows, cols] = base & (across <= 0.5 * width + 1e-9 + 0.25 * length * turn)
    stc[rows, cols] = base & (across < 0.5 * width - 1e-9)
    # A layer is one pass of one tow: segments of one course and tow at arc lengths within two tow widths
    # of each other are the same pass.
    key = path.course[seg["point"][jj]] * (path.tows + 1) + seg["tow"][jj]
    arc = path.arc_length[seg["point"][jj]]

    def count(mask: np.ndarray) -> np.ndarray:
        big = np.where(mask, key * 1e4 + arc, np.inf)
        order = np.sort(big, axis=1)
        valid = np.isfinite(order)
        k_sorted = np.floor(np.where(valid, order, 0) / 1e4 + 1e-9)
        a_sorted = np.where(valid, order, 0) - k_sorted * 1e4
        new = np.ones_like(valid)
        new[:, 1:] = (k_sorted[:, 1:] != k_sorted[:, :-1]) | (np.abs(a_sorted[:, 1:] - a_sorted[:, :-1]) > 2 * width)
        return (new & valid).sum(axis=1)

    return count(inc), count(stc)


def _ply_surface(
    mandrel: Mandrel, path: ToolPath, idx: np.ndarray, samples: LayupSamples, rule: PlyRules
) -> np.ndarray:
    """(N,) the samples of the ply's surface: inside its boundary, or on its region's patch, or on the patches
    its courses use (all the layup patches when it has none: a ply whose every course was dropped is all
    gap), and outside its holes."""
    inside = rule.inside(samples.point[:, :2])
    if rule.boundary is not None or isinstance(mandrel, MeshMandrel):
        return inside
    if rule.region != "all" and rule.region in mandrel.patch_names:
        return inside & (samples.patch == mandrel.patch_names.index(rule.region))
    on = mandrel.query(path.points[idx], signed=False).patch if len(idx) else np.zeros(0, int)
    patches = [int(k) for k in np.unique(on) if k in mandrel.layup_patches] or list(mandrel.layup_patches)
    return inside & np.isin(samples.patch, patches)


def _widest(
    region: np.ndarray, other: np.ndarray, points: np.ndarray, edge: np.ndarray, spacing: float
) -> tuple[float, np.ndarray | None]:
    """Width of the widest region and its sample index: the diameter of the largest disk in it, bounded by
    the ``other`` samples and by ``edge`` (N,), each sample's distance to the ply boundary or surface edge,
    less one sample spacing (to the spacing's resolution); its sample point (3,) (None: no region)."""
    if not region.any():
        return 0.0, None
    d = cKDTree(points[other]).query(points[region], k=1)[0] if other.any() else np.full(int(region.sum()), np.inf)
    d = np.minimum(d, edge[region])
    i = int(np.argmax(d))
    # A sample stands for a cell one spacing wide: a region one sample across reads 0.
    return max(0.0, 2.0 * float(d[i]) - spacing), points[np.flatnonzero(region)[i]]


def _slab(p: np.ndarray, v: np.ndarray, lo: np.ndarray | float, hi: np.ndarray | float) -> tuple[np.ndarray, ...]:
    """The ray parameters (t_in, t_out) (K,) where p + t v lies within [lo, hi] (-inf/inf: always, or never)."""
    flat = np.abs(v) < 1e-12
    within = (p >= lo) & (p <= hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - p) / v, (hi - p) / v
    t_in = np.where(flat, np.where(within, -np.inf, np.inf), np.minimum(t1, t2))
    t_out = np.where(flat, np.where(within, np.inf, -np.inf), np.maximum(t1, t2))
    return t_in, t_out


#: Gap and overlap widths at or below this are none [m]: the edges' rounding, far below any tolerance.
WIDTH_RESOLUTION = 1e-9


def _edge_widths(
    seg: dict[str, np.ndarray], path: ToolPath, mandrel: Mandrel, rule: PlyRules, spacing: float
) -> tuple[float, np.ndarray | None, float, np.ndarray | None]:
    """The widest gap and overlap between one ply's laid tows, exactly from their edges [m], each with the
    surface point (3,) where it is (None: none).

    Each laid segment is a band one tow width across (as `_layers` covers). At its start, middle and end
    (the stations), each edge's line across the fibre is followed outwards to the first other band it
    enters (not the same pass of the same tow): that distance is the gap there, 0 where the neighbour
    touches or overlaps it.
    Where the edge lies strictly inside another band, the line back inwards to where it leaves that band
    is the overlap there (at most one tow width). A gap counts only if its line stays inside the ply's
    surface (its midpoint inside the boundary and at least half its length from the boundary and the
    surface's edge); gaps wider than one tow width are left to the sample grid.
    """
    m, w = len(seg["a"]), path.tow_width
    if m == 0:
        return 0.0, None, 0.0, None
    c = np.cross(seg["n"], seg["d"])
    mid = seg["a"] + 0.5 * seg["length"][:, None] * seg["d"]
    # Stations at each segment's start, middle and end, on both edges: 6 per segment.
    src = np.tile(np.arange(m), 6)
    along = np.repeat(np.tile([0.0, 0.5, 1.0], 2), m) * seg["length"][src]
    u = np.repeat([1.0, 1.0, 1.0, -1.0, -1.0, -1.0], m)[:, None] * c[src]  # outwards from each edge
    e = seg["a"][src] + along[:, None] * seg["d"][src] + 0.5 * w * u
    turn = np.minimum(seg["turn"], 0.5)
    wedge = 0.5 * w * np.tan(turn) + 1e-12
    radius = float(np.hypot(0.5 * seg["length"].max() + wedge.max(), 0.5 * w)) + w + 1e-9
    # Every band within reach (not the k nearest: a tow's own segments would crowd out its neighbours).
    near = cKDTree(mid).query_ball_point(e, radius, return_sorted=False)
    rows = np.repeat(np.arange(6 * m), [len(x) for x in near])
    jv = np.fromiter((k for x in near for k in x), np.int64, count=len(rows))
    iv = src[rows]
    key = path.course[seg["point"]] * (path.tows + 1) + seg["tow"]
    arc = path.arc_length[seg["point"]]
    same = (key[jv] == key[iv]) & (np.abs(arc[jv] - arc[iv]) <= 2 * w)
    r = e[rows] - seg["a"][jv]
    dj, cj, nj = seg["d"][jv], c[jv], seg["n"][jv]
    ok = ~same & (np.einsum("ij,ij->i", seg["n"][iv], nj) > 0.5) & (np.abs(np.einsum("ij,ij->i", r, nj)) < 0.25 * w)
    rows, jv, r, dj, cj = rows[ok], jv[ok], r[ok], dj[ok], cj[ok]
    alpha, beta = np.einsum("ij,ij->i", r, dj), np.einsum("ij,ij->i", r, cj)
    ua, ub = np.einsum("ij,ij->i", u[rows], dj), np.einsum("ij,ij->i", u[rows], cj)
    lo_a, hi_a = -wedge[jv], seg["length"][jv] + wedge[jv]
    a_in, a_out = _slab(alpha, ua, lo_a, hi_a)
    b_in, b_out = _slab(beta, ub, -0.5 * w, 0.5 * w)
    t_in, t_out = np.maximum(a_in, b_in), np.minimum(a_out, b_out)
    hit = (t_in <= t_out) & (t_out > 1e-12) & (t_in <= w)
    gap = np.full(6 * m, np.inf)
    np.minimum.at(gap, rows[hit], np.maximum(t_in[hit], 0.0))
    inside = (alpha > lo_a) & (alpha < hi_a) & (np.abs(beta) < 0.5 * w - 1e-9)
    back_a, back_b = _slab(alpha, -ua, lo_a, hi_a)[1], _slab(beta, -ub, -0.5 * w, 0.5 * w)[1]
    over = np.zeros(6 * m)
    np.maximum.at(over, rows[inside], np.minimum(np.minimum(back_a, back_b)[inside], w))
    seen = np.isfinite(gap)
    g_at = e[seen] + 0.5 * gap[seen, None] * u[seen]
    room = _edge_distance(mandrel, g_at, rule, spacing) if len(g_at) else np.zeros(0)
    fits = rule.inside(g_at[:, :2]) & (room >= 0.5 * gap[seen] - 1e-9) if len(g_at) else np.zeros(0, bool)
    g_all, g_pts = gap[seen][fits], g_at[fits]
    o_ok = (over > 0) & rule.inside(e[:, :2])
    # Widths within rounding of 0 (edges that meet, read 1e-17 m apart) are none: they have no place.
    o_ok &= over > WIDTH_RESOLUTION
    ig = int(np.argmax(g_all)) if len(g_all) and g_all.max() > WIDTH_RESOLUTION else -1
    io = int(np.argmax(np.where(o_ok, over, 0.0)))
    return (
        float(g_all[ig]) if ig >= 0 else 0.0,
        g_pts[ig] if ig >= 0 else None,
        float(over[io]) if o_ok[io] else 0.0,
        e[io] - 0.5 * over[io] * u[io] if o_ok[io] else None,
    )


def _edge_distance(mandrel: Mandrel, points: np.ndarray, rule: PlyRules, spacing: float) -> np.ndarray:
    """Distance (N,) [m] of surface samples to the edge of the ply's surface: its boundary polygon (in the
    mandrel's x-y, along the chuck axis) and the layup surface's boundary curves."""
    curves = mandrel.boundaries(resolution=0.5 * spacing)
    d = np.asarray(cKDTree(np.concatenate(curves)).query(points, k=1)[0]) if curves else np.full(len(points), np.inf)
    rings = rule.rings()
    if rings is not None:
        d = np.minimum(d, shapely.distance(rings, shapely.points(points[:, :2])))
    return d


def _where(path: ToolPath, lines: np.ndarray, point: np.ndarray) -> Where | None:
    """The program place (course, tow, arc) nearest a surface point (None: the program lays nothing)."""
    flat = lines.reshape(-1, 3)
    if len(flat) == 0:
        return None
    dist = np.linalg.norm(flat - point, axis=1)
    # Of places equally near (a gap's centre midway between two courses), the first in program order, to
    # well within the path's precision: a path read back from a file names the same place.
    i = int(np.flatnonzero(dist <= dist.min() + 1e-9)[0])
    p, k = divmod(i, path.tows)
    return Where(int(path.course[p]), int(k), float(path.arc_length[p]))


def _thin(samples: LayupSamples, spacing: float) -> LayupSamples:
    """One sample per cubic cell of ``spacing`` (its first), carrying the cell's area: a mesh's long thin
    triangles are subdivided to their longest edge, so they are sampled far more densely across."""
    cell = np.floor(samples.point / spacing).astype(np.int64)
    # One integer per cell, in the cells' lexicographic (x, y, z) order: np.unique on rows (axis=0) gives
    # the same cells, first samples and order, but sorts the rows as records, some 20x slower.
    cell -= cell.min(axis=0, initial=0)
    key = np.ravel_multi_index(cell.T, tuple(cell.max(axis=0, initial=0) + 1))
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    area = np.bincount(inverse.ravel(), weights=samples.area, minlength=len(first))
    return LayupSamples(samples.point[first], samples.normal[first], area, samples.patch[first])


def _plies(path: ToolPath) -> np.ndarray:
    """Every ply of the program, those with no course laid too (they are judged, as all gap)."""
    return np.union1d(np.unique(path.ply), np.arange(len(path.ply_angles)))


def sheet(mandrel: Mandrel, path: ToolPath, lines: np.ndarray, spacing: float | None = None) -> Sheet:
    """The surface maps of every ply (`Sheet`).

    Args:
        mandrel: The mandrel.
        path: The program with its tow states.
        lines: Tow centrelines (M, T, 3) [m] (`tows.centrelines`).
        spacing: Sample spacing [m]; default a quarter of the tow width.
    """
    w = path.tow_width
    spacing = spacing or w / 4
    samples = mandrel.layup_samples(spacing)
    if isinstance(mandrel, MeshMandrel):
        samples = _thin(samples, spacing)
    rules = path.rules or (PlyRules(),) * max(1, len(path.ply_angles))
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("samples", "ply", "area", "inside", "layers", "strict")}
    segments: dict[int, dict[str, np.ndarray]] = {}
    for ply in _plies(path):
        idx = np.flatnonzero(path.ply == ply)
        rule = rules[min(int(ply), len(rules) - 1)]
        inside = _ply_surface(mandrel, path, idx, samples, rule)
        seg = segments[int(ply)] = _segments(path, lines, idx)
        layers, strict = _layers(seg, path, samples.point, samples.normal, w)
        keep = inside | (layers > 0)
        out["samples"].append(samples.point[keep])
        out["ply"].append(np.full(int(keep.sum()), int(ply)))
        out["area"].append(samples.area[keep])
        out["inside"].append(inside[keep])
        out["layers"].append(layers[keep])
        out["strict"].append(strict[keep])
    if not out["samples"]:
        none = np.zeros(0, int)
        return Sheet(
            np.zeros((0, 3)), none, np.zeros(0, float), np.zeros(0, bool), none.copy(), none.copy(), spacing, segments
        )
    c = {k: np.concatenate(v) for k, v in out.items()}
    return Sheet(c["samples"], c["ply"], c["area"], c["inside"], c["layers"], c["strict"], spacing, segments)


def tow_quality(
    mandrel: Mandrel,
    path: ToolPath,
    report: tows.TowReport | None = None,
    roller_compliance: float = 1e-3,
    spacing: float | None = None,
) -> TowQuality:
    """The per-tow quality of a program (see the module docstring for what is measured and how).

    Args:
        mandrel: The mandrel.
        path: The program with its tow states (`cell.layup.tows.plan_tows`).
        report: The tow planner's report (adds, cuts, minimum-length events); None recounts the adds and
            cuts from ``path.tow_on`` and reports no minimum-length events.
        roller_compliance: The largest roller gap the roller closes [m].
        spacing: Surface sample spacing [m] (default a quarter of the tow width) of the coverage and the
            areas, and of the widths of regions wider than about two spacings; the widths between tows
            are exact whatever it is.
    """
    tow_lines = towlines.path_lines(mandrel, path)  # every tow's edges and centres, once
    lines = tow_lines.centres
    sh = sheet(mandrel, path, lines, spacing)
    rules = path.rules or (PlyRules(),) * max(1, len(path.ply_angles))
    plies = []
    for ply in _plies(path):
        m = sh.ply == ply
        pts, area = sh.samples[m], sh.area[m]
        inside, layers, strict = sh.inside[m], sh.layers[m], sh.strict[m]
        rule = rules[min(int(ply), len(rules) - 1)]
        gap = inside & (layers == 0)
        over = inside & (strict >= 2)
        edge = _edge_distance(mandrel, pts, rule, sh.spacing)
        g, g_at = _widest(gap, inside & (layers > 0), pts, edge, sh.spacing)
        o, o_at = _widest(over, inside & (strict < 2), pts, edge, sh.spacing)
        eg, eg_at, eo, eo_at = _edge_widths(sh.segments[int(ply)], path, mandrel, rule, sh.spacing)
        # The grid's reading counts only where it resolves the region: a region one or two samples across
        # (up to three spacings wide) reads one spacing, whatever its width; one that reads more (1.83
        # spacings at least) is two spacings wide at least.
        if g <= 1.5 * sh.spacing or eg > g:
            g, g_at = eg, eg_at
        if o <= 1.5 * sh.spacing or eo > o:
            o, o_at = eo, eo_at
        off_edge = _off_edge_area(mandrel, path, tow_lines, int(ply), rule)
        total = float(area[inside].sum())
        plies.append(
            PlyTowQuality(
                ply=int(ply),
                area=total,
                coverage=float(area[inside & (layers > 0)].sum() / total) if total > 0 else 0.0,
                gap_area=float(area[gap].sum()),
                overlap_area=float(area[over].sum()),
                outside_area=max(0.0, float(area[~inside & (layers > 0)].sum()) + off_edge),
                max_gap=g,
                max_overlap=o,
                gap_at=None if g_at is None else _where(path, lines, g_at),
                overlap_at=None if o_at is None else _where(path, lines, o_at),
            )
        )
    notes = path.notes if report is None else report.as_dict(path.tows)
    if report is None:
        report = _recount(path)
    counts = report.counts(path.tows)
    on = conformity.laid_points(path)
    r_laid = conformity.laid_edge_radii(mandrel, path, tow_lines)  # the tow planner's own check (one home)
    tow_gap = conformity.tow_roller_gaps(mandrel, path, tow_lines)  # (M, T): edges and centre
    g_laid = np.where(on, tow_gap, 0.0)
    has = np.all(np.isfinite(path.nominal), axis=1)
    dev = np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", path.e1[has], path.nominal[has])), 0, 1))
    dev = dev[on[has].any(axis=1)]

    def at(flat: int) -> Where:
        p, k = divmod(int(flat), path.tows)
        return Where(int(path.course[p]), int(k), float(path.arc_length[p]))

    worst_q = max(plies, key=lambda q: q.max_gap, default=None)
    worst_o = max(plies, key=lambda q: q.max_overlap, default=None)
    steering_at = at(int(np.argmin(r_laid))) if np.isfinite(r_laid).any() else None
    return TowQuality(
        plies=tuple(plies),
        coverage=min((q.coverage for q in plies), default=0.0),
        gap_area=sum(q.gap_area for q in plies),
        overlap_area=sum(q.overlap_area for q in plies),
        outside_area=sum(q.outside_area for q in plies),
        max_gap=max((q.max_gap for q in plies), default=0.0),
        max_overlap=max((q.max_overlap for q in plies), default=0.0),
        adds=counts["adds"],
        cuts=counts["cuts"],
        adds_per_tow=tuple(counts["adds_per_tow"]),
        cuts_per_tow=tuple(counts["cuts_per_tow"]),
        min_cut_length_events=tuple(notes.get("min_cut_length_events", ())),
        min_gap_length_events=tuple(notes.get("min_gap_length_events", ())),
        min_steering_radius=float(r_laid.min(initial=np.inf)),
        steering_limit=path.min_steering_radius,
        steering_violations=int(np.sum(r_laid < path.min_steering_radius)),
        max_roller_gap=float(g_laid.max(initial=0.0)),
        roller_compliance=roller_compliance,
        roller_violations=int(np.sum(g_laid > roller_compliance)),
        max_angle_deviation=float(dev.max(initial=0.0)),
        reference=REFERENCE.get(path.pattern, "the ply's nominal direction"),
        gap_at=None if worst_q is None else worst_q.gap_at,
        overlap_at=None if worst_o is None else worst_o.overlap_at,
        steering_at=steering_at,
        roller_at=at(int(np.argmax(g_laid))) if g_laid.max(initial=0.0) > 0 else None,
        decisions=tuple(notes.get("decisions", ())),
        min_laid_length=_shortest_piece(path),
        sheet=sh,
    )


def _off_edge_area(mandrel: Mandrel, path: ToolPath, lines: towlines.PathLines, ply: int, rule: PlyRules) -> float:
    """Tow area laid past the edge of the layup surface [m^2] (the tow width beyond the surface's reach,
    seen by the tow edges of ``lines``)."""
    assert path.tow_on is not None  # `ToolPath.__post_init__` sets it
    if isinstance(mandrel, Plate):
        outline = shapely.box(-mandrel.length / 2, -mandrel.width / 2, mandrel.length / 2, mandrel.width / 2)
        o = tows.offsets(path.tows, path.tow_width, rule.active_tows)
        starts, tow = [], []
        for sel in path.courses():
            if path.ply[sel[0]] != ply:
                continue
            k, i = np.nonzero(path.tow_on[sel[:-1]].T)  # tow by tow, each along the course
            starts.append(sel[i])
            tow.append(k)
        if not starts:
            return 0.0
        i, k = np.concatenate(starts), np.concatenate(tow)
        e3 = path.e3[i]
        h = 0.5 * path.tow_width * e3
        c0, c1 = path.points[i] + o[k, None] * e3, path.points[i + 1] + o[k, None] * e3
        rect = shapely.polygons(np.stack([(c0 - h)[:, :2], (c1 - h)[:, :2], (c1 + h)[:, :2], (c0 + h)[:, :2]], axis=1))
        past = shapely.area(rect) - shapely.area(shapely.intersection(rect, outline))
        return float(np.cumsum(past)[-1]) if len(past) else 0.0  # summed in order, as one by one
    w = path.tow_width
    idx = np.flatnonzero(path.ply == ply)
    if len(idx) == 0:
        return 0.0
    o = tows.offsets(path.tows, w, rule.active_tows)
    reach = lines.rows(idx, slice(0, None, 2)).reach()  # the edges' columns
    lo = np.clip(-reach[:, [0]], o - 0.5 * w, o + 0.5 * w)
    hi = np.clip(reach[:, [1]], o - 0.5 * w, o + 0.5 * w)
    hanging = w - np.maximum(hi - lo, 0.0)  # (n, T) tow width past the edge
    seg = np.r_[np.linalg.norm(np.diff(path.points[idx], axis=0), axis=1), 0.0]
    same = np.r_[path.course[idx][1:] == path.course[idx][:-1], False]
    return float(np.sum(hanging * path.tow_on[idx] * (seg * same)[:, None]))


def _shortest_piece(path: ToolPath) -> float:
    """The shortest laid tow piece of the program [m] (from ``tow_on``; inf when nothing is laid)."""
    assert path.tow_on is not None  # `ToolPath.__post_init__` sets it
    best = np.inf
    for sel in path.courses():
        if len(sel) < 2:
            continue
        seg = np.diff(path.arc_length[sel])
        on = path.tow_on[sel[:-1]]
        for k in range(path.tows):
            edges = np.diff(np.r_[0, on[:, k].astype(int), 0])
            starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
            c = np.r_[0.0, np.cumsum(seg)]
            if len(starts):
                best = min(best, float((c[ends] - c[starts]).min()))
    return best


def _recount(path: ToolPath) -> tows.TowReport:
    assert path.tow_on is not None  # `ToolPath.__post_init__` sets it
    events = []
    for sel in path.courses():
        on = np.vstack([path.tow_on[sel[:-1]], np.zeros((1, path.tows), bool)]) if len(sel) > 1 else path.tow_on[sel]
        before = np.vstack([np.zeros((1, path.tows), bool), on[:-1]])
        for i, k in zip(*np.nonzero(on & ~before), strict=True):
            events.append(tows.TowEvent(int(path.course[sel[0]]), int(k), float(path.arc_length[sel[i]]), "add"))
        for i, k in zip(*np.nonzero(~on & before), strict=True):
            events.append(tows.TowEvent(int(path.course[sel[0]]), int(k), float(path.arc_length[sel[i]]), "cut"))
    return tows.TowReport(tuple(events), (), (), 0)


@dataclass(frozen=True)
class ProcessCheck:
    """One process check of a layup: its figure against its limit, in the units it is reported in.

    Attributes:
        name: "coverage", "max_gap", "max_overlap", "steering", "roller_conformity" or "min_cut_length".
        value: The figure [% or mm] (inf or nan where it has none).
        op: ">=" or "<=": how the value must compare with the limit.
        limit: The limit [% or mm] (nan: not judged).
        unit: "%" or "mm".
        at: The worst place (None where the figure has no single place).
        ok: The check passes.
    """

    name: str
    value: float
    op: str
    limit: float
    unit: str
    at: Where | None
    ok: bool


def process_checks(
    tq: TowQuality,
    rules: tuple[PlyRules, ...],
    min_coverage: float | None = None,
    max_gap: float | None = None,
    max_overlap: float | None = None,
) -> tuple[ProcessCheck, ...]:
    """The process checks of a layup from its tow quality (issue 13, item 6): the one definition `cell run`'s
    verdict and the strategy choice (`cell.layup.choose`) share.

    coverage >= ``min_coverage`` (0..1), widest gap <= ``max_gap`` [m], widest overlap <= ``max_overlap`` [m]
    (None: not judged), no laid tow past the steering limit or the roller's compliance (both in ``tq``), no
    laid tow piece shorter than the plies' smallest ``min_cut_length``.
    """
    min_cut = min((r.min_cut_length for r in rules), default=0.0)
    worst_ply = min(tq.plies, key=lambda q: q.coverage, default=None)

    def bound(limit: float | None, scale: float) -> float:
        return float("nan") if limit is None else scale * limit

    return (
        ProcessCheck(
            "coverage",
            100 * tq.coverage,
            ">=",
            bound(min_coverage, 100),
            "%",
            None if worst_ply is None else worst_ply.gap_at,
            min_coverage is None or tq.coverage >= min_coverage,
        ),
        ProcessCheck(
            "max_gap",
            1e3 * tq.max_gap,
            "<=",
            bound(max_gap, 1e3),
            "mm",
            tq.gap_at,
            max_gap is None or tq.max_gap <= max_gap,
        ),
        ProcessCheck(
            "max_overlap",
            1e3 * tq.max_overlap,
            "<=",
            bound(max_overlap, 1e3),
            "mm",
            tq.overlap_at,
            max_overlap is None or tq.max_overlap <= max_overlap,
        ),
        ProcessCheck(
            "steering",
            1e3 * tq.min_steering_radius,
            ">=",
            1e3 * tq.steering_limit,
            "mm",
            tq.steering_at,
            tq.steering_violations == 0,
        ),
        ProcessCheck(
            "roller_conformity",
            1e3 * tq.max_roller_gap,
            "<=",
            1e3 * tq.roller_compliance,
            "mm",
            tq.roller_at,
            tq.roller_violations == 0,
        ),
        ProcessCheck(
            "min_cut_length",
            1e3 * tq.min_laid_length,
            ">=",
            1e3 * min_cut,
            "mm",
            None,
            tq.min_laid_length >= min_cut - 1e-9,
        ),
    )


__all__ = [
    "ProcessCheck",
    "process_checks",
    "REFERENCE",
    "PlyTowQuality",
    "Sheet",
    "TowQuality",
    "Where",
    "edge_radii",
    "roller_gaps",
    "sheet",
    "tow_quality",
]
