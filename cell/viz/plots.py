"""Figures of a run (matplotlib, PNG): joint trajectories, roller errors, and the layup on the mandrel.

Each function takes the run's arrays and writes one PNG. They are the paper's simulation figures made from
the simulated mechanism: the joints are the ones MuJoCo reached, the errors are read from its sensors, and
the coverage map is of the tows the roller actually laid (`as_laid`), not of the plan. They draw on
`cell.figures.figure` (a `Figure` with its Agg canvas, never pyplot), so they need no display and touch
no global backend state.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.colors import ListedColormap, LogNorm
from scipy.spatial.transform import Rotation

from cell.figures import figure, save_png
from cell.layup import paths, towlines
from cell.layup.quality import Sheet
from cell.layup.quality import sheet as quality_sheet
from cell.mandrels import Mandrel, MeshMandrel

#: Figure files, in the order the report shows them.
FIGURES = ("arm_joints.png", "platform_joints.png", "errors.png", "layup.png")
#: Colours of the coverage map: gap, one course, two or more (overlap).
COVERAGE_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")
#: Colours of the per-ply defect maps: gap, one tow layer, overlap, material outside the boundary.
DEFECT_COLOURS = ("#d62728", "#e8f0e0", "#1f77b4", "#7f7f7f")
#: File name of ply k's defect map.
DEFECT_MAP = "defects_ply{}.png"


def _layup_spans(ax: Any, t: np.ndarray, layup: np.ndarray) -> None:
    """Shade the intervals in which the roller lays tow."""
    edges = np.flatnonzero(np.diff(np.r_[0, layup.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[a], t[b - 1], color="0.92", lw=0, zorder=0)


def arm_joints(log: Mapping[str, np.ndarray], path: Path) -> Path:
    """Arm joints J1..J6 against time: reached (solid) and commanded (dashed) [deg], and their difference.

    Args:
        log: `log.npz` fields t (K,), q_target, q_actual (K, 13) [rad], layup (K,).
        path: PNG to write.
    """
    t, qa, qt = log["t"], np.degrees(log["q_actual"][:, :6]), np.degrees(log["q_target"][:, :6])
    fig = figure(9, 6.5)
    ax, ax2 = fig.subplots(2, 1, sharex=True, height_ratios=(2.2, 1))
    for ax_ in (ax, ax2):
        _layup_spans(ax_, t, log["layup"])
    for j in range(6):
        (line,) = ax.plot(t, qa[:, j], lw=1.4, label=f"J{j + 1}")
        ax.plot(t, qt[:, j], lw=0.9, ls="--", color=line.get_color())
        ax2.plot(t, 1e3 * (qt[:, j] - qa[:, j]), lw=1.0, color=line.get_color())
    ax.set_ylabel("joint angle [deg]")
    ax.set_title("Arm joints: reached (solid), commanded (dashed); grey = laying tow")
    ax.legend(ncol=6, fontsize=8, loc="upper center")
    ax2.set_ylabel("commanded − reached [mdeg]")
    ax2.set_xlabel("time [s]")
    return save_png(fig, path)


def platform_joints(log: Mapping[str, np.ndarray], path: Path) -> Path:
    """Crank angles 1..6 and the stage angle against time [deg] (reached solid, commanded dashed)."""
    t, qa, qt = log["t"], np.degrees(log["q_actual"]), np.degrees(log["q_target"])
    fig = figure(9, 6.5)
    ax, ax2 = fig.subplots(2, 1, sharex=True)
    for ax_ in (ax, ax2):
        _layup_spans(ax_, t, log["layup"])
    for j in range(6, 12):
        (line,) = ax.plot(t, qa[:, j], lw=1.4, label=f"crank {j - 5}")
        ax.plot(t, qt[:, j], lw=0.9, ls="--", color=line.get_color())
    ax.set_ylabel("crank angle [deg]")
    ax.set_title("Platform cranks: reached (solid), commanded (dashed); grey = laying tow")
    ax.legend(ncol=3, fontsize=8, loc="best")
    ax2.plot(t, qa[:, 12], lw=1.4, color="k", label="reached")
    ax2.plot(t, qt[:, 12], lw=0.9, ls="--", color="tab:orange", label="commanded")
    ax2.set_ylabel("stage angle [deg]")
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=8)
    return save_png(fig, path)


def errors(log: Mapping[str, np.ndarray], path: Path, tolerances: dict[str, float] | None = None) -> Path:
    """Roller normal, tracking and contact errors against time, on the layup steps.

    Args:
        log: `log.npz` fields t, layup, normal_error_deg [deg], tracking_error_mm, contact_error_mm [mm].
        path: PNG to write.
        tolerances: Bounds to draw, by field name (same units); one off the plot's scale is noted instead.
    """
    t, lay = log["t"], log["layup"].astype(bool)
    rows = (
        ("normal_error_deg", "roller normal error [deg]"),
        ("tracking_error_mm", "tracking error [mm]"),
        ("contact_error_mm", "contact distance error [mm]"),
    )
    fig = figure(9, 7)
    axes = fig.subplots(len(rows), 1, sharex=True)
    for ax, (key, label) in zip(axes, rows, strict=True):
        y = np.where(lay, log[key], np.nan)
        _layup_spans(ax, t, lay)
        ax.plot(t, y, lw=1.0, color="tab:blue")
        finite = y[np.isfinite(y)]
        top = float(np.max(np.abs(finite))) if finite.size else 1.0
        lo = min(0.0, float(finite.min())) * 1.15 if finite.size else 0.0
        ax.set_ylim(lo, 1.15 * top if top > 0 else 1.0)
        tol = (tolerances or {}).get(key)
        if tol is not None:
            if tol <= 1.15 * top:
                ax.axhline(tol, color="tab:red", lw=1.0, ls="--", label=f"tolerance {tol:.3g}")
                ax.legend(fontsize=8, loc="upper right")
            else:
                ax.text(
                    0.99,
                    0.95,
                    f"tolerance {tol:.3g} (off scale)",
                    transform=ax.transAxes,
                    ha="right",
                    va="top",
                    fontsize=8,
                    color="tab:red",
                )
        ax.set_ylabel(label)
    axes[0].set_title("Roller errors while laying tow (from MuJoCo's sensors)")
    axes[-1].set_xlabel("time [s]")
    return save_png(fig, path)


def as_laid(log: Mapping[str, np.ndarray], planned: paths.ToolPath, every: float | None = None) -> paths.ToolPath:
    """The path the roller actually laid: the logged tool poses in the mandrel frame on the layup steps.

    Args:
        log: `log.npz` fields rel_pos (K, 3) [m], rel_quat (K, 4), layup, course.
        planned: The planned path (its tows, widths, plies and steering limit).
        every: Point spacing to thin the log to [m]; default the planned path's median spacing.

    Returns:
        A `ToolPath` whose frames are the simulated tool axes (e1 = x, e2 = -z, e3 = -y).
    """
    lay = np.flatnonzero(log["layup"].astype(bool) & (log["course"] >= 0))
    pos = log["rel_pos"][lay]
    rot = Rotation.from_quat(log["rel_quat"][lay], scalar_first=True).as_matrix()
    course = log["course"][lay].astype(np.int64)
    new = np.r_[True, course[1:] != course[:-1]]
    step = np.r_[0.0, np.linalg.norm(np.diff(pos, axis=0), axis=1)]
    step[new] = 0.0
    arc = np.cumsum(step)
    arc -= np.maximum.accumulate(np.where(new, arc, 0.0))
    if every is None:
        d = np.linalg.norm(np.diff(planned.points, axis=0), axis=1)
        every = float(np.median(d[d > 0])) if np.any(d > 0) else 5e-3
    # Keep a point each `every` of arc, and each course's first and last.
    bucket = np.floor(arc / every).astype(np.int64)
    last = np.r_[course[1:] != course[:-1], True]
    keep = np.flatnonzero(new | last | np.r_[True, (bucket[1:] != bucket[:-1])])
    ply_of = dict(zip(planned.course.tolist(), planned.ply.tolist(), strict=True))
    frames = np.stack([rot[:, :, 0], -rot[:, :, 2], -rot[:, :, 1]], axis=2)[keep]
    pts = pos[keep].copy()
    # A course that ends within one spacing of its start is a full turn, closed as the plan's are (the
    # quality's band test then has no ends to check on it).
    ck = course[keep]
    for c in np.unique(ck):
        sel = np.flatnonzero(ck == c)
        if len(sel) > 2 and np.linalg.norm(pts[sel[-1]] - pts[sel[0]]) < every:
            pts[sel[-1]] = pts[sel[0]]
    n = len(keep)
    return paths.ToolPath(
        points=pts,
        frames=frames,
        arc_length=arc[keep],
        course=course[keep],
        ply=np.array([ply_of.get(int(c), 0) for c in course[keep]], dtype=np.int64),
        stage_angle=log["q_actual"][lay][keep, 12] if "q_actual" in log else np.zeros(n),
        motion=np.zeros(n, np.int64),
        nominal=np.full((n, 3), np.nan),
        tows=planned.tows,
        tow_width=planned.tow_width,
        ply_angles=planned.ply_angles,
        pattern=planned.pattern,
        min_steering_radius=planned.min_steering_radius,
    )


def coverage(
    path: paths.ToolPath, mandrel: Mandrel, ply: int, spacing: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples of the surface a ply is laid on and how they are covered: 0 gap, 1 one course, 2 overlap.

    The ply's surface and the band test are those of `paths.quality` (a sample is covered by a course
    within half the course width across it, between its ends, on the same side).

    Returns:
        (sample points (S, 3) [m], their areas (S,) [m^2], class (S,) in 0, 1, 2).
    """
    w = path.course_width
    samples = mandrel.layup_samples(spacing or w / 20)
    idx = np.flatnonzero(path.ply == ply)
    if isinstance(mandrel, MeshMandrel):
        pick = np.ones(len(samples.point), bool)
    else:
        on = mandrel.query(path.points[idx], signed=False).patch
        pick = np.isin(samples.patch, [k for k in np.unique(on) if k in mandrel.layup_patches])
    sp, sn, sa = samples.point[pick], samples.normal[pick], samples.area[pick]
    # The band counts are the ones `paths.quality` sums into its coverage, gap and overlap areas.
    count, strict = paths._band_counts(path, idx, sp, sn, w)  # noqa: SLF001
    cls = np.where(count == 0, 0, np.where(strict >= 2, 2, 1))
    return sp, sa, cls


def _equal_axes(ax: Any, pts: np.ndarray) -> None:
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ax.set_box_aspect(np.maximum(hi - lo, 1e-3 * np.max(hi - lo)))


def layup(log: Mapping[str, np.ndarray], planned: paths.ToolPath, mandrel: Mandrel, path: Path) -> Path:
    """The layup on the mandrel: per ply, the surface coloured by coverage of the laid courses (gap, one
    course, overlap), and the laid centre lines coloured by the roller's normal error [deg] (log scale).

    Args:
        log: `log.npz` fields (see `as_laid`) and normal_error_deg.
        planned: The planned path.
        mandrel: The mandrel (surface samples and queries).
        path: PNG to write.
    """
    laid = as_laid(log, planned)
    plies = [int(p) for p in np.unique(laid.ply)] or [0]
    n = len(plies) + 1
    fig = figure(5.2 * n, 5.2)
    cmap = ListedColormap(COVERAGE_COLOURS)
    for i, ply in enumerate(plies):
        ax = fig.add_subplot(1, n, i + 1, projection="3d")
        ax.computed_zorder = False  # the centre lines are drawn over the surface, not depth-sorted into it
        if len(laid.points):
            sp, sa, cls = coverage(laid, mandrel, ply)
            sc = ax.scatter(*(1e3 * sp).T, c=cls, cmap=cmap, vmin=-0.5, vmax=2.5, s=3, depthshade=False)
            for sel in laid.courses():
                if laid.ply[sel[0]] == ply:
                    ax.plot(*(1e3 * laid.points[sel]).T, color="k", lw=0.8)
            share = [100 * sa[cls == k].sum() / sa.sum() for k in range(3)]
            ax.set_title(
                f"ply {ply} as laid, share of its area:\ngap {share[0]:.1f} %, one course "
                f"{share[1]:.1f} %, overlap {share[2]:.1f} %",
                fontsize=9,
            )
            cb = fig.colorbar(sc, ax=ax, shrink=0.55, pad=0.12, ticks=[0, 1, 2])
            cb.ax.set_yticklabels(["gap", "1 course", "overlap"])
            _equal_axes(ax, 1e3 * sp)
        _axes_mm(ax)
    ax = fig.add_subplot(1, n, n, projection="3d")
    lay = np.flatnonzero(log["layup"].astype(bool))
    if len(lay):
        p = 1e3 * log["rel_pos"][lay]
        err = np.abs(log["normal_error_deg"][lay])
        # A log scale: the error's settling transients are orders of magnitude above its steady state.
        top = float(err.max()) if np.any(err > 0) else 1.0
        vmin = max(top * 1e-3, float(err[err > 0].min(initial=top)))
        norm = LogNorm(vmin=vmin, vmax=top)
        sc = ax.scatter(*p.T, c=np.maximum(err, vmin), cmap="viridis", norm=norm, s=2, depthshade=False)
        fig.colorbar(sc, ax=ax, shrink=0.55, pad=0.12, label="normal error [deg]")
        _equal_axes(ax, p)
    ax.set_title("laid centre lines (roller contact, mandrel frame)", fontsize=9)
    _axes_mm(ax)
    return save_png(fig, path)


def _axes_mm(ax: Any) -> None:
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.view_init(elev=35, azim=-60)


def defect_maps(planned: paths.ToolPath, mandrel: Any, folder: Path, sheet: Sheet | None = None) -> list[Path]:
    """Per ply, the laid tows' defects on the surface projected along the chuck axis (the mandrel x-y):
    gaps red, overlaps (self-overlap included) blue, material outside the ply boundary grey, one layer pale;
    the ply boundary drawn in black. The maps are those `cell.layup.quality.tow_quality` measures.

    Args:
        planned: The program.
        mandrel: Its mandrel.
        folder: Where the PNGs go.
        sheet: The maps of ``planned`` if at hand (`TowQuality.sheet`); None computes them.

    Returns:
        The PNGs written, `DEFECT_MAP` per ply.
    """
    out: list[Path] = []
    if not len(planned.points):
        return out
    if sheet is None:
        sheet = quality_sheet(mandrel, planned, towlines.centrelines(mandrel, planned))
    cmap = ListedColormap(DEFECT_COLOURS)
    rules = planned.rules
    for ply in np.unique(sheet.ply):
        m = sheet.ply == ply
        inside, layers, strict = sheet.inside[m], sheet.layers[m], sheet.strict[m]
        cls = np.where(~inside, 3, np.where(layers == 0, 0, np.where(strict >= 2, 2, 1)))
        show = inside | (layers > 0)
        p = 1e3 * sheet.samples[m][show]
        order = np.argsort(p[:, 2])  # the upper surface drawn last, as seen along the chuck axis
        fig = figure(5.6, 5.0)
        ax = fig.add_subplot()
        sc = ax.scatter(p[order, 0], p[order, 1], c=cls[show][order], cmap=cmap, vmin=-0.5, vmax=3.5, s=4, lw=0)
        rule = rules[min(int(ply), len(rules) - 1)] if rules else None
        if rule is not None:
            outline = [] if rule.boundary is None else [rule.boundary]
            cut = rule.cutouts()
            if cut is not None:
                outline += [np.asarray(g.exterior.coords) for g in getattr(cut, "geoms", [cut])]
            for ring in outline:
                b = 1e3 * np.vstack([ring, ring[:1]])
                ax.plot(b[:, 0], b[:, 1], color="k", lw=1.0)
        area = sheet.area[m]
        share = [100 * area[inside & (cls == k)].sum() / max(area[inside].sum(), 1e-300) for k in (0, 2)]
        ax.set_title(
            f"ply {int(ply)}: gaps {share[0]:.2f} %, overlaps {share[1]:.2f} % of its area; "
            f"outside {1e6 * area[cls == 3].sum():.0f} mm²",
            fontsize=9,
        )
        cb = fig.colorbar(sc, ax=ax, ticks=[0, 1, 2, 3], shrink=0.8)
        cb.ax.set_yticklabels(["gap", "one layer", "overlap", "outside"])
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm] (mandrel frame, along the chuck axis)")
        ax.set_ylabel("y [mm]")
        out.append(save_png(fig, folder / DEFECT_MAP.format(int(ply))))
    return out


def write_all(
    folder: Path,
    log: Mapping[str, np.ndarray],
    planned: paths.ToolPath,
    mandrel: Mandrel,
    tolerances: dict[str, float] | None = None,
    sheet: Sheet | None = None,
) -> list[Path]:
    """Write every figure of `FIGURES` into `folder` (created if needed), and the defect maps (of ``sheet``
    if given, as `defect_maps`). Returns the files."""
    folder.mkdir(parents=True, exist_ok=True)
    a, b, c, d = (folder / f for f in FIGURES)
    figures = [arm_joints(log, a), platform_joints(log, b), errors(log, c, tolerances), layup(log, planned, mandrel, d)]
    return figures + defect_maps(planned, mandrel, folder, sheet)
