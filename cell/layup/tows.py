"""Tows: each course as ``tows`` tows of ``tow_width``, each with its own centreline and laid intervals.

`plan` is the full planner: the courses of `cell.layup.paths.plan`, then for every tow of every course
the intervals along the arc length where it is laid (issue 13, items 1 and 2):

- a tow's centreline is offset along the surface from the course centreline (`centrelines`);
- where the ply boundary (or the edge of the layup surface) crosses a tow, the tow is cut where the
  fraction of its width inside reaches the ply's coverage rule (0 % cuts where the tow has left the
  boundary completely, 100 % where it starts to leave it, 50 % on its centreline), the cut square to the
  tow, refined to the exact arc length by root finding;
- a gap along a tow shorter than ``min_gap_length`` is bridged; a piece shorter than ``min_cut_length``
  is not laid (both recorded in `TowReport`);
- the course is trimmed to its first add and last cut, plus the roller's overtravel; a point is inserted
  at every add and cut, so `ToolPath.tow_on` (the state of each tow on each segment) holds every cut
  exactly where it is.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import shapely
from scipy.spatial import cKDTree

from cell.layup import conformity, paths
from cell.layup.paths import ToolPath
from cell.layup.plies import PlyRules
from cell.layup.towlines import (
    PathLines,
    active_mask,
    centrelines,
    lateral_lines,
    offset_lines,
    offsets,
    path_lines,
)
from cell.mandrels import Mandrel, Plate

#: Where the coverage rule is 0 % or 100 %, a tow is laid where the fraction of its width inside the
#: boundary exceeds this, or falls short of 1 by no more than this (round-off of an exact 0 or 1).
_EPS = 1e-12


@dataclass(frozen=True)
class TowEvent:
    """An add or a cut of one tow.

    Attributes:
        course: Course id (in the planned `ToolPath`).
        tow: Tow index across the course, 0 at the course's -e3 side.
        arc: Arc length from the course start [m].
        kind: "add" or "cut".
    """

    course: int
    tow: int
    arc: float
    kind: str


@dataclass(frozen=True)
class TowPiece:
    """A stretch of one tow: a piece not laid (shorter than the minimum cut length) or a gap bridged.

    Attributes:
        course: Course id in the planned `ToolPath` (-1: the course was dropped, nothing of it is laid).
        tow: Tow index.
        start: Arc length of its start along the course before trimming [m].
        end: Arc length of its end [m].
        ply: Ply id.
    """

    course: int
    tow: int
    start: float
    end: float
    ply: int


@dataclass(frozen=True)
class TowReport:
    """What the tow planner decided.

    Attributes:
        events: Every add and cut, in laying order.
        short_pieces: Pieces not laid because they are shorter than the ply's ``min_cut_length``.
        bridged_gaps: Gaps laid over because they are shorter than the ply's ``min_gap_length``.
        dropped_courses: Courses of the course planner with no tow laid (outside the ply boundary).
        decisions: What the planner changed to keep within the process limits: tows dropped for steering
            or roller conformity, per course (course ids of the course planner).
    """

    events: tuple[TowEvent, ...]
    short_pieces: tuple[TowPiece, ...]
    bridged_gaps: tuple[TowPiece, ...]
    dropped_courses: int
    decisions: tuple[dict, ...] = ()

    def counts(self, tows: int) -> dict:
        """Adds and cuts per tow index, and the totals."""
        adds = np.zeros(tows, int)
        cuts = np.zeros(tows, int)
        for e in self.events:
            (adds if e.kind == "add" else cuts)[e.tow] += 1
        return {
            "adds": int(adds.sum()),
            "cuts": int(cuts.sum()),
            "adds_per_tow": adds.tolist(),
            "cuts_per_tow": cuts.tolist(),
        }

    def as_dict(self, tows: int) -> dict:
        """JSON-ready (mm)."""

        def piece(p: TowPiece) -> dict:
            return {"ply": p.ply, "course": p.course, "tow": p.tow, "start_mm": 1e3 * p.start, "end_mm": 1e3 * p.end}

        return {
            **self.counts(tows),
            "min_cut_length_events": [piece(p) for p in self.short_pieces],
            "min_gap_length_events": [piece(p) for p in self.bridged_gaps],
            "dropped_courses": self.dropped_courses,
            "decisions": list(self.decisions),
        }


def _fraction(
    xy: np.ndarray,
    u: np.ndarray,
    reach: np.ndarray,
    lo: int | np.ndarray,
    width: float,
    polygon: shapely.Polygon | None,
) -> np.ndarray:
    """Fraction (N,) of a tow's width inside the boundary and on the surface.

    Args:
        xy: The lateral points projected along the chuck axis (N, L, 2) [m].
        u: Their offsets (L,) [m].
        reach: The surface's reach (N, 2) [m] along -e3 and +e3.
        lo: The tow spans the lateral points lo, lo + 1, lo + 2 (its edges and its centre); an int, or
            one per row (N,).
        width: Tow width [m].
        polygon: The ply boundary, or None (the whole surface).
    """
    rows = np.arange(len(xy))
    lo = np.broadcast_to(np.asarray(lo), rows.shape)
    # The tow's two halves (lateral points lo to lo + 1 and lo + 1 to lo + 2) side by side: (2, N).
    j = np.stack([lo, lo + 1])
    ua, ub = u[j], u[j + 1]
    a = np.clip(-reach[:, 0], ua, ub)
    b = np.clip(reach[:, 1], ua, ub)
    span = np.maximum(b - a, 0.0)
    if polygon is None:
        return (span[0] + span[1]) / width
    ta, tb = (a - ua) / (ub - ua), (b - ua) / (ub - ua)
    x0, x1 = xy[rows, j], xy[rows, j + 1]
    pa = x0 + ta[..., None] * (x1 - x0)
    pb = x0 + tb[..., None] * (x1 - x0)
    seg = np.linalg.norm(pb - pa, axis=-1)
    inside = np.zeros(j.shape)
    long = seg > 1e-12
    if long.any():
        lines = shapely.linestrings(np.stack([pa[long], pb[long]], axis=1))
        inside[long] = shapely.length(shapely.intersection(lines, polygon)) / seg[long]
    mid = 0.5 * (pa[~long] + pb[~long])
    inside[~long] = shapely.contains_xy(polygon, mid[:, 0], mid[:, 1]) if len(mid) else 0.0
    part = span * inside
    total = part[0] + part[1]
    return total / width


def _boundary(mandrel: Mandrel, rule: PlyRules) -> shapely.Polygon | None:
    """The ply boundary less its holes in the mandrel's x-y; on a plate, clipped to the plate's outline (its
    edge)."""
    polygon = rule.polygon()
    if isinstance(mandrel, Plate):
        a, b = mandrel.length / 2, mandrel.width / 2
        outline = shapely.box(-a, -b, a, b)
        polygon = outline if polygon is None else shapely.intersection(polygon, outline)
    return polygon


def _refine(
    xy: np.ndarray,
    u: np.ndarray,
    reach: np.ndarray,
    arc: np.ndarray,
    frac: np.ndarray,
    state: np.ndarray,
    ok: np.ndarray,
    theta: float,
    width: float,
    polygon: shapely.Polygon | None,
    same: np.ndarray | None = None,
) -> dict[tuple[int, int], float]:
    """Arc length [m] of every change of tow state between two course points, by (point i, tow k).

    A change at a process limit (``ok``) is put at the last point within it; a change of the boundary
    fraction is found by bisection, all at once, on the course interpolated linearly between the two
    points (exact on a plate), to below 1e-13 m. ``same`` (N - 1,) marks the consecutive points on one
    course (None: all are), so several courses are refined in one batch.
    """
    change = state[1:] != state[:-1]
    i, k = np.nonzero(change if same is None else change & same[:, None])
    out: dict[tuple[int, int], float] = {}
    limit = ok[i, k] != ok[i + 1, k]
    for a, b in zip(i[limit], k[limit], strict=True):
        out[(int(a), int(b))] = float(arc[a] if ok[a, b] else arc[a + 1])
    i, k = i[~limit], k[~limit]
    if len(i) == 0:
        return out
    # Beyond the farthest offset the reach is unknown: capped there, it is linear across a straight edge
    # between two points that both see it.
    cap = np.minimum(reach, np.abs(u).max() + width)

    def f(t: np.ndarray, rows: np.ndarray) -> np.ndarray:
        ii = np.tile(i[rows], len(t) // len(rows))
        kk = np.tile(k[rows], len(t) // len(rows))
        xy_t = xy[ii] + t[:, None, None] * (xy[ii + 1] - xy[ii])
        r_t = cap[ii] + t[:, None] * (cap[ii + 1] - cap[ii])
        return _fraction(xy_t, u, r_t, 2 * kk, width, polygon) - theta

    # False position and bisection together: the fraction is piecewise linear along a straight tow, so
    # false position lands on the crossing once the bracket holds one linear piece; bisection bounds the
    # rest (2^-48 of a point spacing).
    lo, hi = np.zeros(len(i)), np.ones(len(i))
    g_lo, g_hi = frac[i, k] - theta, frac[i + 1, k] - theta
    t_out = np.full(len(i), np.nan)
    todo = np.arange(len(i))
    for _ in range(48):
        if len(todo) == 0:
            break
        a, b, ga, gb = lo[todo], hi[todo], g_lo[todo], g_hi[todo]
        fp = np.clip(a + ga * (b - a) / np.where(ga != gb, ga - gb, 1.0), a, b)
        mid = 0.5 * (a + b)
        g = f(np.r_[fp, mid], todo)
        g_fp, g_mid = g[: len(todo)], g[len(todo) :]
        done = np.abs(g_fp) <= 1e-14
        t_out[todo[done]] = fp[done]
        for t, gt in ((fp, g_fp), (mid, g_mid)):
            left = (gt >= 0) == (ga >= 0)
            a, ga = np.where(left, np.maximum(a, t), a), np.where(left & (t > a), gt, ga)
            b, gb = np.where(~left, np.minimum(b, t), b), np.where(~left & (t < b), gt, gb)
        lo[todo], hi[todo], g_lo[todo], g_hi[todo] = a, b, ga, gb
        done |= (b - a) * (arc[i[todo] + 1] - arc[i[todo]]) < 1e-13  # bracketed to 0.1 pm
        todo = todo[~done]
    t_out = np.where(np.isnan(t_out), 0.5 * (lo + hi), t_out)
    s = arc[i] + t_out * (arc[i + 1] - arc[i])
    for a, b, v in zip(i, k, s, strict=True):
        out[(int(a), int(b))] = float(v)
    return out


def _threshold(rule: float) -> float:
    return min(max(rule, _EPS), 1.0 - _EPS)


def _intervals(state: np.ndarray, arc: np.ndarray, refine: Callable[[int], float]) -> list[list[float]]:
    """On-intervals [start, end] [m] along a course from a state at each point, transitions refined."""
    out: list[list[float]] = []
    start = 0.0 if state[0] else None
    for i in np.flatnonzero(state[1:] != state[:-1]):
        s = refine(int(i))
        if state[i + 1]:
            start = s
        else:
            assert start is not None  # the states alternate: an off follows an on
            out.append([start, s])
            start = None
    if start is not None:
        out.append([start, float(arc[-1])])
    return out


def convergence_cuts(mandrel: Mandrel, path: ToolPath, laid: np.ndarray) -> dict[int, np.ndarray]:
    """Where each tow of a converging course is cut (the geodesic dome's petals), by course id.

    The converging courses are listed in ``path.notes["convergence"]`` as [course, rank, left, right]
    (`cell.layup.paths._geodesic_dome`). A tow of such a course is cut where the fraction of its width
    that its two neighbours (courses of higher rank, as laid: their own cuts first, from the highest
    rank down) leave free falls below the ply's coverage rule, the same rule as at a ply boundary: 0 %
    cuts where the neighbours cover it whole (no gap), 100 % where they start to overlap it (no overlap),
    50 % where they cover half its width. The free fraction is measured on the surface: the tow's width is
    sampled along the surface across it, each sample's distance from a neighbour's course plane (the plane
    of its nearest point's e1 and e2, exact for a great circle) compared with that of the neighbour's
    outermost laid tow edges, linearly between samples. The cut is found by bisection on the course to
    below 1e-12 m.

    Args:
        mandrel: The mandrel.
        path: The course-level program.
        laid: (M, T) the tows that may be laid at each point (fed, within the process limits).

    Returns:
        Course id -> (T,) arc length of each tow's cut [m] (inf: not cut, 0: not laid at all).
    """
    info = sorted(path.notes.get("convergence", []), key=lambda row: -row[1])
    if not info:
        return {}
    w, tows = path.tow_width, path.tows
    sels = {int(path.course[sel[0]]): sel for sel in path.courses()}
    rules = path.rules or (PlyRules(),) * len(path.ply_angles)
    cut: dict[int, np.ndarray] = {}

    bands: dict[int, tuple[np.ndarray, ...]] = {}

    def band(cid: int) -> tuple[np.ndarray, ...]:
        if cid not in bands:  # asked for only once its own cuts are known (higher ranks come first)
            bands[cid] = _band(cid)
        return bands[cid]

    def _band(cid: int) -> tuple[np.ndarray, ...]:
        """A neighbour's laid band: its points, e1, e3, half segment lengths and the plane distances of
        its outermost laid tow edges (NaN where nothing is laid)."""
        sel = sels[cid]
        rule = rules[min(int(path.ply[sel[0]]), len(rules) - 1)]
        o = offsets(tows, w, rule.active_tows)
        edges = np.r_[o - 0.5 * w, o + 0.5 * w]
        lines, _ = lateral_lines(mandrel, path.points[sel], path.frames[sel], edges, step=0.5 * w)
        d = np.einsum("nlj,nj->nl", lines - path.points[sel][:, None], path.e3[sel])
        on = laid[sel] & (path.arc_length[sel][:, None] < cut.get(cid, np.full(tows, np.inf))[None])
        lo = np.where(on, d[:, :tows], np.inf).min(axis=1)
        hi = np.where(on, d[:, tows:], -np.inf).max(axis=1)
        seg = np.linalg.norm(np.diff(path.points[sel], axis=0), axis=1)
        half = 0.5 * np.maximum(np.r_[seg, 0.0], np.r_[0.0, seg]) + 1e-9
        any_on = on.any(axis=1)
        return (
            path.points[sel],
            path.e1[sel],
            path.e3[sel],
            half,
            np.where(any_on, lo, np.nan),
            np.where(any_on, hi, np.nan),
        )

    # Courses of one rank depend only on courses of higher ranks: each rank is cut in one batch.
    ranks = sorted({int(row[1]) for row in info}, reverse=True)
    for rank in ranks:
        group = [row for row in info if int(row[1]) == rank]
        _cut_rank(mandrel, path, group, sels, rules, laid, band, cut)
    return cut


@dataclass(frozen=True, eq=False)
class _Converging:
    """One converging course of `_cut_rank`: its id, points, coverage threshold, the tows that may be
    laid, their lateral sample offsets [m] and its neighbours' bands (KD tree of points, `band` tuple)."""

    cid: int
    sel: np.ndarray
    theta: float
    k: np.ndarray
    u: np.ndarray
    nbs: list


def _cut_rank(
    mandrel: Mandrel,
    path: ToolPath,
    group: list,
    sels: dict[int, np.ndarray],
    rules: tuple[PlyRules, ...],
    laid: np.ndarray,
    band: Callable[[int], tuple[np.ndarray, ...]],
    cut: dict[int, np.ndarray],
) -> None:
    """`convergence_cuts` for the courses of one rank, all at once (fills ``cut``)."""
    w, tows = path.tow_width, path.tows
    per = 8  # samples across a tow
    frac_u = w * (np.arange(per + 1) / per - 0.5)
    courses: list[_Converging] = []
    for cid, _, left, right in group:
        sel = sels[int(cid)]
        rule = rules[min(int(path.ply[sel[0]]), len(rules) - 1)]
        o = offsets(tows, w, rule.active_tows)
        k = np.flatnonzero(laid[sel].any(axis=0))  # only tows that are laid somewhere need a cut
        nbs = [band(int(j)) for j in {int(left), int(right)} if int(j) in sels and int(j) != int(cid)]
        courses.append(
            _Converging(
                int(cid),
                sel,
                _threshold(rule.coverage_rule),
                k,
                (o[k][:, None] + frac_u[None]).ravel(),
                [(cKDTree(nb[0]), nb) for nb in nbs],
            )
        )

    def free(c: _Converging, x: np.ndarray) -> np.ndarray:
        """Free fraction (N, K) of the course's tows from their lateral samples x (N, K, per + 1, 3)."""
        covered = []
        for tree, (p, e1, e3, half, lo, hi) in c.nbs:
            j = np.asarray(tree.query(x.reshape(-1, 3), k=1)[1]).reshape(x.shape[:-1])
            r = x - p[j]
            d = np.einsum("...j,...j->...", r, e3[j])
            ok = (np.abs(np.einsum("...j,...j->...", r, e1[j])) <= half[j]) & np.isfinite(lo[j])
            lo_j, hi_j = np.where(ok, lo[j], np.inf), np.where(ok, hi[j], -np.inf)
            # Between two samples d is linear: the part of the step inside [lo, hi] (mean of the ends).
            d0, d1 = d[..., :-1], d[..., 1:]
            a, b = 0.5 * (lo_j[..., :-1] + lo_j[..., 1:]), 0.5 * (hi_j[..., :-1] + hi_j[..., 1:])
            both = ok[..., :-1] & ok[..., 1:]
            slope = np.where(np.abs(d1 - d0) > 1e-300, d1 - d0, 1e-300)
            ta, tb = (a - d0) / slope, (b - d0) / slope
            t0 = np.clip(np.minimum(ta, tb), 0.0, 1.0)
            t1 = np.clip(np.maximum(ta, tb), 0.0, 1.0)
            keep = both & (t1 > t0)
            covered.append((np.where(keep, t0, 0.0), np.where(keep, t1, 0.0)))
        if not covered:
            return np.ones(x.shape[:2])
        length = sum(t1 - t0 for t0, t1 in covered)
        if len(covered) == 2:  # the two neighbours' parts of one step may overlap each other
            (a0, a1), (b0, b1) = covered
            length = length - np.maximum(0.0, np.minimum(a1, b1) - np.maximum(a0, b0))
        return 1.0 - np.asarray(length).sum(axis=-1) / per

    def evaluate(s: list[np.ndarray]) -> list[np.ndarray]:
        """Free fractions (len(s_c), K_c) of every course's tows at its arc lengths s_c, in one walk."""
        pts, frs, us = [], [], []
        for c, sc in zip(courses, s, strict=True):
            at = _at(mandrel, path, c.sel, sc)
            pts.append(at["points"])
            frs.append(at["frames"])
            us.append(c.u)
        width = max((len(u) for u in us), default=0)
        if width == 0:
            return [np.ones((len(sc), 0)) for sc in s]
        # One lateral walk for all: courses with fewer tows repeat their last offset (ignored below).
        u_all = np.concatenate([np.pad(u, (0, width - len(u)), mode="edge") if len(u) else np.zeros(width) for u in us])
        rows = np.concatenate([np.full(len(p), i) for i, p in enumerate(pts)])
        start = np.repeat(np.concatenate(pts), width, axis=0)
        frames = np.repeat(np.concatenate(frs), width, axis=0)
        offs = u_all.reshape(len(us), width)[rows].ravel()
        x = _walk_each(mandrel, start, frames, offs, 0.5 * w).reshape(len(rows), width, 3)
        out, at0 = [], 0
        for c, p in zip(courses, pts, strict=True):
            n, m = len(p), len(c.u)
            xc = x[at0 : at0 + n, :m].reshape(n, len(c.k), per + 1, 3)
            out.append(free(c, xc) if m else np.ones((n, 0)))
            at0 += n
        return out

    f_all = evaluate([path.arc_length[c.sel] for c in courses])
    brackets = []
    for c, f in zip(courses, f_all, strict=True):
        arc = path.arc_length[c.sel]
        bad = f < c.theta
        first = np.where(bad.any(axis=0), bad.argmax(axis=0), -1)
        s_cut = np.full(tows, np.inf)
        s_cut[c.k[first == 0]] = 0.0
        j = np.flatnonzero(first > 0)
        cut[c.cid] = s_cut
        brackets.append((j, arc[first[j] - 1], arc[first[j]]))
    for _ in range(32):  # 2^-32 of a point spacing: below 1e-12 m at 5 mm
        mids = [0.5 * (lo + hi) for _, lo, hi in brackets]
        # Each tow's own bracket, evaluated for all the course's tows: the diagonal is the tow's.
        f_mid = evaluate(mids)
        new = []
        for c, (j, lo, hi), mid, f in zip(courses, brackets, mids, f_mid, strict=True):
            inside = f[np.arange(len(j)), j] >= c.theta if len(j) else np.zeros(0, bool)
            new.append((j, np.where(inside, mid, lo), np.where(inside, hi, mid)))
        brackets = new
    for c, (j, lo, hi) in zip(courses, brackets, strict=True):
        cut[c.cid][c.k[j]] = 0.5 * (lo + hi)


def _walk_each(mandrel: Mandrel, start: np.ndarray, frames: np.ndarray, u: np.ndarray, step: float) -> np.ndarray:
    """Points (N, 3) [m] offset by u (N,) [m] along the surface from start (N, 3) along e3 of frames (N, 3, 3)."""
    if isinstance(mandrel, Plate):
        return start + u[:, None] * frames[:, :, 2]
    direction = np.where(u >= 0, 1.0, -1.0)[:, None] * frames[:, :, 2]
    return paths.walk(mandrel, start, direction, np.abs(u), tuple(mandrel.layup_patches), step=step).end


def _states(
    mandrel: Mandrel, path: ToolPath, lines: PathLines, feasible: np.ndarray, rules: tuple[PlyRules, ...]
) -> tuple[np.ndarray, dict[tuple[int, int], float]]:
    """Every tow's state (M, T) at every point (inside the boundary by the coverage rule, within the process
    limits ``feasible`` and fed) and the arc length [m] of each change of state along a course, by (point,
    tow) (`_refine`). The plies that share their rules (the same `PlyRules`) at a time: each point's figures
    are its own, so one batch gives the same numbers as one per course, in far fewer calls.
    """
    w, tows = path.tow_width, path.tows
    states = np.zeros((len(path.points), tows), bool)
    cuts: dict[tuple[int, int], float] = {}
    groups: dict[int, tuple[PlyRules, list[int]]] = {}
    for ply in np.unique(path.ply):
        rule = rules[min(int(ply), len(rules) - 1)]
        groups.setdefault(id(rule), (rule, []))[1].append(int(ply))
    for rule, plies in groups.values():
        idx = np.flatnonzero(np.isin(path.ply, plies))
        ply_lines = lines.rows(idx)
        u, xy, reach = ply_lines.u, ply_lines.end[:, :, :2], ply_lines.reach()
        polygon = _boundary(mandrel, rule)
        theta = _threshold(rule.coverage_rule)
        ok = feasible[idx]
        # All tows in one call: row n * T + k is tow k at point n.
        lo = np.tile(2 * np.arange(tows), len(idx))
        frac = _fraction(np.repeat(xy, tows, axis=0), u, np.repeat(reach, tows, axis=0), lo, w, polygon)
        frac = frac.reshape(len(idx), tows)
        state = (frac >= theta) & ok & active_mask(tows, rule.active_tows)[None]
        same = (np.diff(idx) == 1) & (path.course[idx][1:] == path.course[idx][:-1])  # as `ToolPath.courses`
        found = _refine(xy, u, reach, path.arc_length[idx], frac, state, ok, theta, w, polygon, same)
        states[idx] = state
        cuts.update({(int(idx[i]), k): v for (i, k), v in found.items()})
    return states, cuts


def plan(mandrel: Mandrel, layup: paths.Layup) -> ToolPath:
    """The layup program with every tow's laid intervals (`plan_tows` without its report)."""
    return plan_tows(mandrel, layup)[0]


def plan_tows(mandrel: Mandrel, layup: paths.Layup) -> tuple[ToolPath, TowReport]:
    """Plan the courses (`cell.layup.paths.plan`), then each tow's adds and cuts under the ply rules.

    Returns:
        The program, with points at every add and cut and ``tow_on`` set, and what was decided.
    """
    compliance = layup.roller_compliance if layup.drop_tows else None
    return layout(mandrel, paths.plan(mandrel, layup), roller_compliance=compliance, steer=layup.drop_tows)


def layout(
    mandrel: Mandrel, path: ToolPath, roller_compliance: float | None = None, steer: bool = False
) -> tuple[ToolPath, TowReport]:
    """Tow adds and cuts of a course-level program under its plies' rules (`ToolPath.rules`).

    A course whose roller would hang past the edge of the layup surface (the mould's edge) while it
    lays, beside tows that lay nothing there, is first moved across itself by those whole tows towards
    the tows it lays, and every course laid out again (`_onto_the_surface`): its laid tows lie where they
    did, the roller rides on the surface (an overhanging segment dips past the edge and pushes the roller
    sideways off it), and the tows it now holds over its neighbour are not laid.

    Args:
        mandrel: The mandrel.
        path: The course-level program (`cell.layup.paths.plan`).
        roller_compliance: Drop a tow where the roller stands off it by more than this [m]; None: never.
        steer: Drop a tow where its inner edge steers tighter than ``path.min_steering_radius``, judged at
            the course's points and then on the program's own (`conformity.laid_edge_radii`, the quality's
            count): the points inserted at adds and cuts shorten the edge's stencil next to them, so a
            laid point can steer tighter there than at the course's sampling. Such a point's course points
            are dropped too and the tows laid out again, until the program has none.
    """
    program, report, pieces = _layout(mandrel, path, roller_compliance, steer, None)
    moved = _onto_the_surface(mandrel, path, pieces)
    if moved is None:
        return program, report
    path, keep, decisions = moved
    program, report, _ = _layout(mandrel, path, roller_compliance, steer, keep)
    report = replace(report, decisions=tuple(decisions) + report.decisions)
    return replace(program, notes=report.as_dict(path.tows)), report


def _layout(
    mandrel: Mandrel, path: ToolPath, roller_compliance: float | None, steer: bool, keep: np.ndarray | None
) -> tuple[ToolPath, TowReport, list[dict]]:
    """`layout` of the courses as they are; ``keep`` (M, T): the tows that may be laid at all (None: every one)."""
    steering_ok = np.ones((len(path.points), path.tows), bool)
    roller_ok = np.ones((len(path.points), path.tows), bool)
    # Every tow's edges and centre at every point, once: the boundary, steering and roller use them all.
    lines = path_lines(mandrel, path)
    if steer and len(path.points):
        steering_ok = conformity.edge_radii(mandrel, path, lines) >= path.min_steering_radius
    if roller_compliance is not None and len(path.points):
        roller_ok = conformity.tow_roller_gaps(mandrel, path, lines) <= roller_compliance
    while True:
        program, report, pieces = _laid_out(mandrel, path, lines, steering_ok, roller_ok, keep)
        if not steer:
            return program, report, pieces
        worse = _over_steered(mandrel, path, program, pieces) & steering_ok
        if not worse.any():  # each pass drops at least one more point: this ends
            return program, report, pieces
        steering_ok = steering_ok & ~worse


def _onto_the_surface(
    mandrel: Mandrel, path: ToolPath, pieces: list[dict]
) -> tuple[ToolPath, np.ndarray, list[dict]] | None:
    """The courses moved so that their rollers stay on the layup surface, as `layout` says; None: none moves.

    A laid course (``pieces``, `_laid_out`'s) whose roller edge on one side leaves the surface somewhere
    along its laid stretch (the surface ends before the offset of half the course width, `PathLines.stop`),
    and whose tows on that side lay nothing, is moved by as many tow widths as lay nothing there towards the
    other side, its points offset across the course along the surface and its frames taken there (both
    edges off the surface: by half the difference, so the laid tows sit in the middle). Tow j of the moved
    course lies where tow j + k lay (k tows moved along e3); a tow with no such tow (k of them, on the side
    it moved towards: over its neighbour, which lays there) is not laid. Only the arm's courses (`Motion.ARM`:
    parallel courses, whose neighbours lie beside them) of plies that feed every tow move (a narrower feed
    already centres the tows it lays; a circle or spiral the stage turns is placed by its latitude).

    Returns:
        The moved program, (M, T) the tows that may be laid, and the planner's decision for each move.
    """
    tows, w = path.tows, path.tow_width
    if tows < 2 or not pieces:
        return None
    lines = path_lines(mandrel, path)
    rules = path.rules or (PlyRules(),) * len(path.ply_angles)
    points, frames, arc = path.points.copy(), path.frames.copy(), path.arc_length.copy()
    keep = np.ones((len(points), tows), bool)
    decisions = []
    patches = tuple(mandrel.layup_patches)
    for piece in pieces:
        sel, ply = piece["sel"], piece["ply"]
        if not active_mask(tows, rules[min(ply, len(rules) - 1)].active_tows).all():
            continue
        if np.any(path.motion[sel] != paths.Motion.ARM):  # a circle the stage turns keeps its place
            continue
        laid = np.flatnonzero([bool(iv) for iv in piece["intervals"]])
        if not len(laid):
            continue
        s = path.arc_length[sel]
        stretch = sel[(s >= piece["lo"] - 1e-12) & (s <= piece["hi"] + 1e-12)]
        off = np.isfinite(lines.stop[stretch][:, [0, 2 * tows]]).any(axis=0)  # the -e3 and +e3 roller edges
        free_lo, free_hi = int(laid[0]), int(tows - 1 - laid[-1])
        if off[0] and off[1]:
            k = (free_lo - free_hi) // 2
        elif off[0]:
            k = free_lo
        elif off[1]:
            k = -free_hi
        else:
            continue
        if k == 0:
            continue
        moved = offset_lines(mandrel, points[sel], frames[sel], np.array([k * w]), step=0.5 * w).end[:, 0]
        normals = mandrel.query(moved, signed=False, patches=patches).normal
        points[sel] = moved
        frames[sel] = paths.course_frames(moved, normals, frames[sel][:, :, 0])
        arc[sel] = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(moved, axis=0), axis=1))]
        j = np.arange(tows)
        keep[sel] = ((j + k >= 0) & (j + k < tows))[None]
        decisions.append(
            {
                "course": int(path.course[sel[0]]),
                "ply": ply,
                "decision": "course moved across itself by whole tows to keep the roller on the layup surface; "
                "the tows it holds over its neighbour are not laid",
                "shift_mm": 1e3 * k * w,
                "tows": np.flatnonzero(~keep[sel[0]]).tolist(),
            }
        )
    if not decisions:
        return None
    return replace(path, points=points, frames=frames, arc_length=arc), keep, decisions


def _over_steered(mandrel: Mandrel, path: ToolPath, program: ToolPath, pieces: list[dict]) -> np.ndarray:
    """(M, T) the course points of ``path`` at (or, for an inserted point, either side of) each laid point of
    ``program`` whose tow steers past the limit (`conformity.laid_edge_radii`)."""
    out = np.zeros((len(path.points), path.tows), bool)
    if not len(program.points):
        return out
    bad = conformity.laid_edge_radii(mandrel, program, path_lines(mandrel, program)) < program.min_steering_radius
    for p, k in np.argwhere(bad):
        piece = pieces[int(program.course[p])]
        sel = piece["sel"]
        j = int(np.argmin(np.linalg.norm(path.points[sel] - program.points[p], axis=1)))
        if np.linalg.norm(path.points[sel[j]] - program.points[p]) > 1e-12:  # inserted: the segment it is on
            s = piece["lo"] + program.arc_length[p]
            j = int(np.clip(np.searchsorted(path.arc_length[sel], s), 1, len(sel) - 1))
            out[sel[j - 1], k] = True
        out[sel[j], k] = True
    return out


def _laid_out(
    mandrel: Mandrel,
    path: ToolPath,
    lines: PathLines,
    steering_ok: np.ndarray,
    roller_ok: np.ndarray,
    keep: np.ndarray | None = None,
) -> tuple[ToolPath, TowReport, list[dict]]:
    """`layout` with the process limits' verdicts at every course point (M, T) and the tows that may be laid
    at all (``keep``, None: every one): the program, its report and its pieces (the courses laid,
    `_assemble`'s input)."""
    tows = path.tows
    decisions: list[dict] = []
    feasible = steering_ok & roller_ok if keep is None else steering_ok & roller_ok & keep
    rules = path.rules or (PlyRules(),) * len(path.ply_angles)
    converge = convergence_cuts(mandrel, path, feasible & _fed_everywhere(path, rules))
    ok = feasible
    if converge:  # a converging course's tows are not laid past their convergence cuts
        ok = feasible.copy()
        for sel in path.courses():
            s_conv = converge.get(int(path.course[sel[0]]))
            if s_conv is not None:
                ok[sel] &= path.arc_length[sel][:, None] < s_conv[None]
    states, cuts = _states(mandrel, path, lines, ok, rules)
    events: list[TowEvent] = []
    short: list[TowPiece] = []
    bridged: list[TowPiece] = []
    pieces: list[dict] = []
    dropped = 0
    for sel in path.courses():
        ply = int(path.ply[sel[0]])
        rule = rules[min(ply, len(rules) - 1)]
        arc = path.arc_length[sel]
        fed = active_mask(tows, rule.active_tows)
        for reason, mask in (("steering", steering_ok[sel]), ("roller conformity", roller_ok[sel])):
            lost = fed & ~mask.all(axis=0)
            if lost.any():
                decisions.append(
                    {
                        "course": int(path.course[sel[0]]),
                        "ply": ply,
                        "decision": f"tows dropped where they exceed the {reason} limit",
                        "tows": np.flatnonzero(lost).tolist(),
                        "points": int((~mask[:, lost]).sum()),
                    }
                )
        state = states[sel]
        s_conv = converge.get(int(path.course[sel[0]]))
        if s_conv is not None:
            _convergence_events(cuts, sel, arc, s_conv, decisions, int(path.course[sel[0]]), ply)
        per_tow: list[list[tuple[float, float]]] = []
        for k in range(tows):
            if not fed[k]:
                per_tow.append([])
                continue

            def cut_at(i: int, k: int = k) -> float:
                return cuts[(int(sel[i]), k)]

            iv = _intervals(state[:, k], arc, cut_at)
            # Gaps shorter than the minimum gap length are laid over; then pieces shorter than the
            # minimum cut length are not laid.
            merged: list[list[float]] = []
            for a, b in iv:
                if merged and a - merged[-1][1] < rule.min_gap_length:
                    bridged.append(TowPiece(int(path.course[sel[0]]), k, merged[-1][1], a, ply))
                    merged[-1][1] = b
                else:
                    merged.append([a, b])
            kept: list[tuple[float, float]] = []
            for a, b in merged:
                if b - a < rule.min_cut_length:
                    short.append(TowPiece(int(path.course[sel[0]]), k, a, b, ply))
                else:
                    kept.append((a, b))
            per_tow.append(kept)
        laid = [iv for tow in per_tow for iv in tow]
        if not laid:
            dropped += 1
            continue
        lo = max(0.0, min(a for a, _ in laid) - rule.overtravel)
        hi = min(float(arc[-1]), max(b for _, b in laid) + rule.overtravel)
        pieces.append({"sel": sel, "ply": ply, "intervals": per_tow, "lo": lo, "hi": hi})
    program = _assemble(mandrel, path, pieces, events)  # fills in the events
    report = TowReport(tuple(events), tuple(short), tuple(bridged), dropped, tuple(decisions))
    return replace(program, notes=report.as_dict(tows)), report, pieces


def _at(mandrel: Mandrel, path: ToolPath, sel: np.ndarray, s: np.ndarray) -> dict[str, np.ndarray]:
    """Course fields interpolated at arc lengths ``s`` (sorted), the points projected onto the surface."""
    arc = path.arc_length[sel]
    i = np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(arc) - 2)
    t = ((s - arc[i]) / np.maximum(arc[i + 1] - arc[i], 1e-300))[:, None]
    a, b = sel[i], sel[i + 1]
    p = path.points[a] + t * (path.points[b] - path.points[a])
    q = mandrel.query(p, signed=False, patches=tuple(mandrel.layup_patches))
    e1 = path.e1[a] + t * (path.e1[b] - path.e1[a])
    n = q.normal
    e1 = e1 - np.einsum("ij,ij->i", e1, n)[:, None] * n
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    nominal = path.nominal[a] + t * (path.nominal[b] - path.nominal[a])
    nominal /= np.maximum(np.linalg.norm(nominal, axis=1, keepdims=True), 1e-300)
    return {
        "points": q.point,
        "frames": np.stack([e1, n, np.cross(n, e1)], axis=2),
        "stage_angle": path.stage_angle[a] + t[:, 0] * (path.stage_angle[b] - path.stage_angle[a]),
        "nominal": nominal,
        "motion": path.motion[a],
    }


#: The per-point fields of a `ToolPath` that `_assemble` rebuilds.
_FIELDS = ("points", "frames", "stage_angle", "nominal", "motion", "arc_length", "course", "ply")


def _fed_everywhere(path: ToolPath, rules: tuple[PlyRules, ...]) -> np.ndarray:
    """(M, T) the tows each point's ply feeds."""
    out = np.zeros((len(path.points), path.tows), bool)
    for ply in np.unique(path.ply):
        out[path.ply == ply] = active_mask(path.tows, rules[min(int(ply), len(rules) - 1)].active_tows)
    return out


def _convergence_events(
    cuts: dict[tuple[int, int], float],
    sel: np.ndarray,
    arc: np.ndarray,
    s_cut: np.ndarray,
    decisions: list[dict],
    course: int,
    ply: int,
) -> None:
    """Put each convergence cut of the course ``sel`` (program point indices) at its exact arc length
    (``cuts`` is keyed by program point and tow, `_states`) and record it as a planner decision."""
    cut_tows = []
    for k in np.flatnonzero(np.isfinite(s_cut)):
        i = int(np.searchsorted(arc, s_cut[k], side="left")) - 1  # the segment the cut lies on
        if 0 <= i < len(arc) - 1 and (int(sel[i]), int(k)) in cuts:
            cuts[(int(sel[i]), int(k))] = float(s_cut[k])
        cut_tows.append(int(k))
    if cut_tows:
        decisions.append(
            {
                "course": course,
                "ply": ply,
                "decision": "tows cut where the neighbouring courses converge (coverage rule)",
                "tows": cut_tows,
                "arc_mm": [1e3 * float(s_cut[k]) for k in cut_tows],
            }
        )


def _assemble(mandrel: Mandrel, path: ToolPath, pieces: list[dict], events: list[TowEvent]) -> ToolPath:
    """The trimmed courses with a point at every add and cut, renumbered, and their tow states."""
    fields: dict[str, list[np.ndarray]] = {k: [] for k in _FIELDS}
    tow_on = []
    for cid, piece in enumerate(pieces):
        sel, lo, hi = piece["sel"], piece["lo"], piece["hi"]
        arc = path.arc_length[sel]
        ends = [v for tow in piece["intervals"] for iv in tow for v in iv]
        keep = arc[(arc > lo + 1e-9) & (arc < hi - 1e-9)]
        s = np.unique(np.r_[lo, hi, keep, np.clip(ends, lo, hi)])
        s = s[np.r_[True, np.diff(s) > 1e-9]]
        new = _at(mandrel, path, sel, s)
        # Points already on the course keep their exact values.
        exact = np.isin(s, arc)
        if exact.any():
            j = sel[np.searchsorted(arc, s[exact])]
            for k in ("points", "frames", "stage_angle", "nominal", "motion"):
                new[k][exact] = getattr(path, k)[j]
        m = len(s)
        mid = np.r_[0.5 * (s[1:] + s[:-1]), s[-1] - 1e-12] if m > 1 else s
        on = np.zeros((m, path.tows), bool)
        for t, tow in enumerate(piece["intervals"]):
            for a, b in tow:
                on[:, t] |= (mid > a) & (mid < b)
                events.append(TowEvent(cid, t, a - lo, "add"))
                events.append(TowEvent(cid, t, b - lo, "cut"))
        for k in ("points", "frames", "stage_angle", "nominal", "motion"):
            fields[k].append(new[k])
        fields["arc_length"].append(np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(new["points"], axis=0), axis=1))])
        fields["course"].append(np.full(m, cid, np.int64))
        fields["ply"].append(np.full(m, piece["ply"], np.int64))
        tow_on.append(on)
    events.sort(key=lambda e: (e.course, e.arc, e.tow))
    if not pieces:
        return _with_fields(path, {k: getattr(path, k)[:0] for k in fields}, np.zeros((0, path.tows), bool))
    return _with_fields(path, {k: np.concatenate(v) for k, v in fields.items()}, np.concatenate(tow_on))


def _with_fields(path: ToolPath, f: dict[str, np.ndarray], tow_on: np.ndarray) -> ToolPath:
    """``path`` with the point fields `_FIELDS` and the tow states replaced."""
    return replace(
        path,
        points=f["points"],
        frames=f["frames"],
        stage_angle=f["stage_angle"],
        nominal=f["nominal"],
        motion=f["motion"],
        arc_length=f["arc_length"],
        course=f["course"],
        ply=f["ply"],
        tow_on=tow_on,
    )


def state_at(path: ToolPath, course: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Tow states (K, T) of logged rows: the state of the program segment nearest each row's position.

    Args:
        path: The program.
        course: Course id of each row (K,), -1 in transits (all off).
        position: Tool position of each row in the mandrel frame (K, 3) [m].
    """
    out = np.zeros((len(course), path.tows), bool)
    tow_on = path.tow_on
    assert tow_on is not None  # `ToolPath.__post_init__` sets it
    for sel in path.courses():
        cid = int(path.course[sel[0]])
        rows = np.flatnonzero(course == cid)
        if len(rows) == 0:
            continue
        p = path.points[sel]
        if len(p) == 1:
            out[rows] = tow_on[sel[0]]
            continue
        # The segment each row lies on: the nearest segment by distance to the point's projection.
        a, b = p[:-1], p[1:]
        d = b - a
        t = np.clip(np.einsum("kij,ij->ki", position[rows, None] - a[None], d) / np.einsum("ij,ij->i", d, d), 0, 1)
        dist = np.linalg.norm(position[rows, None] - (a[None] + t[..., None] * d[None]), axis=2)
        out[rows] = tow_on[sel[np.argmin(dist, axis=1)]]
    return out


__all__ = [
    "TowEvent",
    "TowPiece",
    "TowReport",
    "active_mask",
    "centrelines",
    "convergence_cuts",
    "lateral_lines",
    "layout",
    "offsets",
    "plan",
    "plan_tows",
    "state_at",
]
