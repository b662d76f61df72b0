"""`cell workspace limits|plot`: the platform's Table 2, its workspace, singularity map and the collaborative
workspace of the cell, in mm and degrees."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from cell.cli import machine
from cell.cli.progress import step_bar
from cell.errors import ConfigError
from cell.figures import figure, save_png
from cell.math import se3
from cell.output import atomic_dir
from cell.robots import rss6
from cell.sim.workcell import Layout
from cell.study import workspace as ws

#: Planes of the cross-section figure, each through home.
SECTION_PLANES = ("xy", "xz", "yz")
#: Plane of the singularity map.
MAP_PLANE = "xz"
#: Crossing-test lines in the singularity map: home to this many boundary samples.
CROSSING_LINES = 72
#: Samples of the Monte-Carlo volume check.
MONTE_CARLO_SAMPLES = 1_000_000

_MM = 1e3
_MM3_PER_M3 = 1e9


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("workspace", help="platform workspace, Table 2 limits, singularities, collaborative workspace")
    cmds = p.add_subparsers(dest="workspace_command", required=True, metavar="ACTION")

    lim = cmds.add_parser("limits", help="Table 2: rotation [deg] and translation [mm] limits from home")
    _criteria_options(lim)
    lim.add_argument("--json", action="store_true", help="print one JSON object")
    lim.set_defaults(func=_limits)

    plot = cmds.add_parser("plot", help="write the workspace figures and workspace.json to a folder")
    plot.add_argument("--out", type=Path, required=True, help="results folder (replaced when complete)")
    _criteria_options(plot)
    plot.add_argument(
        "--tilt-deg",
        type=float,
        default=4.0,
        help="half-width of the orientation box of the maximum workspace (default 4: the paper's compensation tilt)",
    )
    plot.add_argument("--spacing-mm", type=float, default=1.0, help="grid spacing of the volume count")
    plot.add_argument("--subdivisions", type=int, default=5, help="icosphere subdivisions of the mesh (3..6)")
    plot.add_argument("--json", action="store_true", help="print workspace.json")
    plot.set_defaults(func=_plot)


def _criteria_options(p: argparse.ArgumentParser) -> None:
    machine.add_option(p)
    default = ws.Criteria()
    p.add_argument(
        "--min-b",
        type=float,
        default=default.min_b,
        help=f"smallest normalised |B_ii| accepted (default {default.min_b:g})",
    )
    p.add_argument(
        "--min-inv-cond-a",
        type=float,
        default=default.min_inv_cond_a,
        help=f"smallest 1/cond(A) accepted (default {default.min_inv_cond_a:g})",
    )


def _criteria(args: argparse.Namespace) -> ws.Criteria:
    for key, value in (("--min-b", args.min_b), ("--min-inv-cond-a", args.min_inv_cond_a)):
        if not (np.isfinite(value) and 0.0 <= value < 1.0):
            raise ConfigError(None, key, value, "a number in [0, 1)")
    return ws.Criteria(min_b=float(args.min_b), min_inv_cond_a=float(args.min_inv_cond_a))


# --------------------------------------------------------------------------------------------------------
# limits
# --------------------------------------------------------------------------------------------------------


def limits_table(limits: ws.Limits) -> str:
    """Table 2 as text: one row per axis, rotation in degrees and translation in millimetres."""
    c = limits.criteria
    lines = [
        f"Table 2: limits from home (IK valid, |B_ii| >= {c.min_b:g}, 1/cond(A) >= {c.min_inv_cond_a:g})",
        f"{'axis':<5}{'rot min':>9}{'rot max':>9}  {'stops (min / max)':<27}"
        f"{'tr min':>9}{'tr max':>9}  stops (min / max)",
        f"{'':<5}{'[deg]':>9}{'[deg]':>9}  {'':<27}{'[mm]':>9}{'[mm]':>9}",
    ]

    def stop(kind: str, k: int, j: int) -> str:
        code = getattr(limits, f"{kind}_stop")[k, j]
        leg = getattr(limits, f"{kind}_leg")[k, j]
        name = ws.Constraint(int(code)).name.lower()
        return f"{name} leg {leg}" if leg else name

    for k, axis in enumerate("xyz"):
        r, t = np.rad2deg(limits.rotation[k]), limits.translation[k] * _MM
        rot_stop = f"{stop('rotation', k, 0)} / {stop('rotation', k, 1)}"
        tr_stop = f"{stop('translation', k, 0)} / {stop('translation', k, 1)}"
        lines.append(f"{axis:<5}{r[0]:9.2f}{r[1]:9.2f}  {rot_stop:<27}{t[0]:9.2f}{t[1]:9.2f}  {tr_stop}")
    return "\n".join(lines)


def _limits(args: argparse.Namespace) -> int:
    criteria = _criteria(args)
    geometry, _ = machine.machine(args)
    limits = ws.limits(criteria, geometry)
    if args.json:
        print(json.dumps(limits.as_dict(), indent=2))
    else:
        print(limits_table(limits))
    return 0


# --------------------------------------------------------------------------------------------------------
# plot
# --------------------------------------------------------------------------------------------------------


def _volume_dict(vol: ws.Volume) -> dict:
    grid = vol.grid
    return {
        "orientations": vol.orientations,
        "mesh_volume_mm3": vol.mesh_volume * _MM3_PER_M3,
        "grid_volume_mm3": None if grid is None else grid.volume * _MM3_PER_M3,
        "grid_spacing_mm": None if grid is None else grid.spacing * _MM,
        "grid_touches_box": None if grid is None else grid.touches_box,
        "reentrant_rays": None if vol.surface is None else vol.surface.reentrant_rays,
        "mesh_vertices": None if vol.surface is None else len(vol.surface.mesh.vertices),
    }


#: Steps of `compute`, in order, as its `progress` callback names them.
COMPUTE_STEPS = (
    "Table 2 limits",
    "home volume",
    "coarse surface",
    "Monte-Carlo volume",
    "orientation-box volume",
    "box-corner volume",
    "axis-sweep volume",
    "sections",
    "singularity map",
    "crossing lines",
    "collaborative section",
)


def compute(
    criteria: ws.Criteria,
    *,
    tilt: float,
    spacing: float,
    subdivisions: int,
    progress: Callable[[str], None] | None = None,
    geometry: rss6.Geometry = rss6.REFERENCE,
    layout: Layout | None = None,
) -> dict:
    """Everything `cell workspace plot` draws and writes: results objects and the JSON summary.

    Args:
        criteria: Singularity margins of Table 2.
        tilt: Half-width of the orientation box of the maximum workspace [rad].
        spacing: Grid spacing of the volume counts [m].
        subdivisions: Icosphere subdivisions of the mesh.
        progress: Called with the name of each of `COMPUTE_STEPS` as it starts.
        geometry: The platform (default: the reference one).
        layout: Where the robots stand, for the collaborative section (None: the default layout).
    """
    step = progress or (lambda name: None)
    g = geometry
    step(COMPUTE_STEPS[0])
    limits = ws.limits(criteria, g)
    step(COMPUTE_STEPS[1])
    home = ws.volume(None, g, subdivisions=subdivisions, spacing=spacing)
    step(COMPUTE_STEPS[2])
    coarse = ws.surface(None, g, subdivisions=subdivisions - 1)
    step(COMPUTE_STEPS[3])
    # A platform that stands at home (scenario.home_fault) has a workspace; Geometry sets its home height.
    assert home.surface is not None and coarse is not None and g.home_height is not None
    lower, upper = ws.bounding_box(home.surface, 2 * spacing)
    mc, mc_err = ws.monte_carlo_volume(None, lower, upper, MONTE_CARLO_SAMPLES, g, seed=0)
    step(COMPUTE_STEPS[4])
    box_rpy = ws.euler_box(np.full(3, -tilt), np.full(3, tilt), 3)
    box = ws.volume(ws.rotations_rpy(box_rpy), g, subdivisions=subdivisions - 1, spacing=spacing)
    step(COMPUTE_STEPS[5])
    corners = ws.maximum_workspace(
        np.full(3, -tilt), np.full(3, tilt), g, n=2, subdivisions=subdivisions - 1, spacing=spacing
    )
    step(COMPUTE_STEPS[6])
    sweep_rpy = ws.axis_sweeps(limits.rotation, 3)
    sweeps = ws.volume(ws.rotations_rpy(sweep_rpy), g, subdivisions=subdivisions - 1, spacing=spacing)
    step(COMPUTE_STEPS[7])
    sections = {name: ws.section(None, name, g) for name in SECTION_PLANES}
    box_sections = {name: ws.section(ws.rotations_rpy(box_rpy), name, g) for name in SECTION_PLANES}
    step(COMPUTE_STEPS[8])
    smap = ws.singularity_map(MAP_PLANE, None, g, half_width=0.075, spacing=1e-3)
    step(COMPUTE_STEPS[9])
    line_section = ws.section(None, MAP_PLANE, g, rays=CROSSING_LINES)
    crossings = ws.crossing_lines(g.home, ws.boundary_poses(line_section), g)
    step(COMPUTE_STEPS[10])
    collab = ws.collaborative_section(layout, g)

    kinds = [c.kind.name for c in crossings]
    v = smap.valid
    # The mesh inscribes the boundary, so its error falls ~4x per subdivision: Richardson's estimate.
    extrapolated = home.mesh_volume + (home.mesh_volume - coarse.volume) / 3.0
    summary = {
        "platform_mm": {f"{name}_mm": getattr(g, name) * _MM for name in ("b", "d", "a", "c", "r", "L")},
        "home_height_mm": g.home_height * _MM,
        "limits": limits.as_dict(),
        "volume": {
            **_volume_dict(home),
            f"mesh_volume_subdivisions_{subdivisions - 1}_mm3": coarse.volume * _MM3_PER_M3,
            "mesh_volume_extrapolated_mm3": extrapolated * _MM3_PER_M3,
            "monte_carlo_volume_mm3": mc * _MM3_PER_M3,
            "monte_carlo_stderr_mm3": mc_err * _MM3_PER_M3,
            "monte_carlo_samples": MONTE_CARLO_SAMPLES,
        },
        "maximum_workspace": {
            "euler_box": {"half_width_deg": float(np.rad2deg(tilt)), "samples": len(box_rpy), **_volume_dict(box)},
            "euler_box_corners": {"half_width_deg": float(np.rad2deg(tilt)), "samples": 8, **_volume_dict(corners)},
            "table2_axis_sweeps": {"samples": len(sweep_rpy), **_volume_dict(sweeps)},
        },
        "sections_area_mm2": {name: s.area * _MM**2 for name, s in sections.items()},
        "maximum_workspace_sections_area_mm2": {name: s.area * _MM**2 for name, s in box_sections.items()},
        "singularity_map": {
            "plane": MAP_PLANE,
            "spacing_mm": float((smap.s[1] - smap.s[0]) * _MM),
            "points_inside": int(v.sum()),
            "det_a_range": [float(np.nanmin(smap.det_a)), float(np.nanmax(smap.det_a))],
            "det_b_range": [float(np.nanmin(smap.det_b)), float(np.nanmax(smap.det_b))],
            "min_inv_cond_a": float(np.nanmin(smap.inv_cond_a)),
            "kinds": {rss6.SingularityKind(k).name: int((smap.kind[v] == k).sum()) for k in np.unique(smap.kind[v])},
            "cauchy_index_values": sorted({int(d) for d in smap.delta[v]}),
            "crossing_lines": {k: kinds.count(k) for k in sorted(set(kinds))},
            "crossing_min_abs_det_a": float(min(c.min_abs_det for c in crossings)),
        },
        "collaborative": {
            "plane_origin_mm": (collab.origin * _MM).tolist(),
            "plane_u": collab.u.tolist(),
            "plane_v": collab.v.tolist(),
            "platform_section_area_mm2": collab.platform_area * _MM**2,
            "overlap_area_mm2": collab.overlap_area * _MM**2,
            "overlap_fraction": collab.overlap_area / collab.platform_area,
        },
    }
    return {
        "summary": summary,
        "limits": limits,
        "home": home,
        "box": box,
        "sweeps": sweeps,
        "sections": sections,
        "box_sections": box_sections,
        "map": smap,
        "line_section": line_section,
        "crossings": crossings,
        "collab": collab,
        "box_rpy": box_rpy,
        "geometry": g,
    }


_REASON_COLOURS = ("#d9f0d3", "#bdbdbd", "#fdae61", "#c2a5cf")  # inside, out of reach, crank limit, cone


def _reason_grid(
    plane: str, half: float, spacing: float, g: rss6.Geometry
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, t, code) over a plane through home: 0 inside, else the worst leg's `IKReason` by priority."""
    u, v = ws.plane_axes(plane)
    s = np.arange(-half, half + spacing / 2, spacing)
    S, Tt = np.meshgrid(s, s)
    pts = np.asarray(g.home[:3, 3]) + S[..., None] * u + Tt[..., None] * v
    reason = rss6.ik(se3.from_rotation_translation(np.eye(3), pts.reshape(-1, 3)), g).reason
    # Reach over crank limit over cone, as `cell.robots.rss6.ik` ranks them.
    rank = np.array([0, 3, 2, 1])[reason].max(axis=1)
    code = np.array([0, 3, 2, 1])[rank]
    return s, s, code.reshape(S.shape)


def plot_sections(path: Path, result: dict) -> None:
    fig = figure(13.0, 4.6)
    names = {"xy": ("x", "y"), "xz": ("x", "z"), "yz": ("y", "z")}
    tilt = result["summary"]["maximum_workspace"]["euler_box"]["half_width_deg"]
    for i, plane in enumerate(SECTION_PLANES):
        ax = fig.add_subplot(1, 3, i + 1)
        s, t, code = _reason_grid(plane, 0.1, 1e-3, result["geometry"])
        ax.pcolormesh(
            s * _MM,
            t * _MM,
            code,
            cmap=ListedColormap(_REASON_COLOURS),
            vmin=-0.5,
            vmax=3.5,
            shading="nearest",
            rasterized=True,
        )
        for sec, style, label in (
            (result["sections"][plane], "k-", "boundary (rays), level"),
            (result["box_sections"][plane], "b--", f"maximum, ±{tilt:g}° box"),
        ):
            uv = np.vstack((sec.uv, sec.uv[:1])) * _MM
            ax.plot(uv[:, 0], uv[:, 1], style, lw=1.3, label=label)
        ax.plot(0, 0, "k+", ms=10)
        ax.set_aspect("equal")
        a, b = names[plane]
        ax.set_xlabel(f"{a} from home [mm]")
        ax.set_ylabel(f"{b} from home [mm]")
        area = result["sections"][plane].area * _MM**2 / 100.0
        ax.set_title(f"{plane} section through home: {area:.1f} cm²", fontsize=9)
        ax.grid(True, lw=0.3)
        if i == 0:
            handles, _ = ax.get_legend_handles_labels()
            handles += [
                Patch(color=c, label=n)
                for c, n in zip(
                    _REASON_COLOURS, ("inside", "out of reach", "crank limit", "ball-joint cone"), strict=True
                )
            ]
            ax.legend(handles=handles, fontsize=7, loc="lower left")
    vol = result["summary"]["volume"]
    fig.suptitle(
        f"6-RSS constant-orientation workspace (φ = θ = ψ = 0): {vol['grid_volume_mm3'] / 1e3:.1f} cm³", fontsize=10
    )
    save_png(fig, path)


def plot_singularity_map(path: Path, result: dict) -> None:
    smap: ws.SingularityMap = result["map"]
    sec: ws.Section = result["line_section"]
    crossings = result["crossings"]
    fig = figure(13.0, 4.6)
    extent_s, extent_t = smap.s * _MM, smap.t * _MM
    colours = {
        rss6.CrossingKind.SAME_REGION: "w",
        rss6.CrossingKind.NONDEGENERATE: "r",
        rss6.CrossingKind.DEGENERATE: "m",
        rss6.CrossingKind.UNDETERMINED: "orange",
        rss6.CrossingKind.LEAVES_WORKSPACE: "c",
    }
    crit = result["limits"].criteria
    info = result["summary"]["singularity_map"]
    lines = ", ".join(f"{n} {k.lower()}" for k, n in info["crossing_lines"].items())
    kinds = ", ".join(f"{k.lower()} {n}" for k, n in info["kinds"].items())
    panels = (
        (smap.det_a, f"det Â; Cauchy-index lines from home: {lines}", "viridis"),
        (smap.det_b, f"det B̂ (dashed: min |B̂ii| = {crit.min_b:g})", "magma"),
        (smap.inv_cond_a, f"1 / cond(Â); kinds inside: {kinds}", "cividis"),
    )
    for i, (values, title, cmap) in enumerate(panels):
        ax = fig.add_subplot(1, 3, i + 1)
        mesh = ax.pcolormesh(extent_s, extent_t, values, cmap=cmap, shading="nearest", rasterized=True)
        fig.colorbar(mesh, ax=ax, shrink=0.8)
        ax.contour(extent_s, extent_t, smap.valid.astype(float), levels=[0.5], colors="k", linewidths=0.8)
        if i == 0:
            for end, c in zip(sec.uv, crossings, strict=True):
                ax.plot([0, 0.999 * end[0] * _MM], [0, 0.999 * end[1] * _MM], color=colours[c.kind], lw=0.4, alpha=0.7)
        if i == 1:
            ax.contour(
                extent_s,
                extent_t,
                np.nan_to_num(smap.min_b, nan=-1.0),
                levels=[crit.min_b],
                colors="w",
                linewidths=0.8,
                linestyles="--",
            )
        ax.set_aspect("equal")
        ax.set_xlabel("x from home [mm]")
        ax.set_ylabel("z from home [mm]")
        ax.set_title(title, fontsize=8)
    fig.suptitle("Singularity map of the level workspace, x–z plane through home", fontsize=10)
    save_png(fig, path)


def plot_collaborative(path: Path, result: dict) -> None:
    c: ws.CollaborativeSection = result["collab"]
    fig = figure(12.0, 5.4)
    for i in range(2):
        ax = fig.add_subplot(1, 2, i + 1)
        ax.contourf(c.arm_s * _MM, c.arm_t * _MM, c.arm.astype(float), levels=[0.5, 1.5], colors=["#9ecae1"])
        ax.contour(c.arm_s * _MM, c.arm_t * _MM, c.arm.astype(float), levels=[0.5], colors="#3182bd", linewidths=0.8)
        poly = np.vstack((c.platform_boundary, c.platform_boundary[:1])) * _MM
        ax.fill(poly[:, 0], poly[:, 1], color="#fdd0a2", alpha=0.8, label="platform workspace (level)")
        ax.plot(poly[:, 0], poly[:, 1], color="#e6550d", lw=1.0)
        if c.overlap.any():
            ax.contourf(c.s * _MM, c.t * _MM, c.overlap.astype(float), levels=[0.5, 1.5], colors=["#a63603"], alpha=0.6)
        ax.plot(*(c.arm_base * _MM), "bs", label="arm base")
        ax.plot(*(c.platform_base * _MM), "rs", label="platform base")
        ax.axhline(-c.origin[2] * _MM, color="k", lw=0.8)  # the floor, world z = 0
        ax.set_aspect("equal")
        ax.set_xlabel("horizontal, toward the arm [mm]")
        ax.set_ylabel("vertical, from the platform's home top frame [mm]")
        ax.grid(True, lw=0.3)
        if i == 0:
            ax.plot([], [], color="#9ecae1", lw=6, label="arm wrist-centre workspace")
            ax.plot([], [], color="#a63603", lw=6, label="both")
            ax.legend(fontsize=7, loc="lower left")
            ax.set_title("Collaborative workspace, vertical plane through both robots", fontsize=9)
        else:
            lo, hi = c.platform_boundary.min(axis=0) * _MM - 10, c.platform_boundary.max(axis=0) * _MM + 10
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
            ax.set_title(
                f"Platform section {c.platform_area * 1e4:.1f} cm², reachable by both {c.overlap_area * 1e4:.1f} cm²",
                fontsize=9,
            )
    save_png(fig, path)


def plot_surface(path: Path, result: dict) -> None:
    fig = figure(10.0, 5.0)
    home = np.asarray(result["geometry"].home[:3, 3])
    for i, (vol, title) in enumerate(
        ((result["home"], "level (φ = θ = ψ = 0)"), (result["box"], "maximum workspace over the orientation box"))
    ):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        if vol.surface is not None:
            mesh = vol.surface.mesh
            tris = (np.asarray(mesh.vertices) - home)[np.asarray(mesh.faces)] * _MM
            shade = 0.35 + 0.6 * np.abs(np.asarray(mesh.face_normals) @ np.array([0.3, -0.5, 0.8]))
            ax.add_collection3d(Poly3DCollection(tris, facecolors=np.outer(shade, [0.35, 0.6, 0.85]), edgecolor="none"))
        ax.set_xlim(-80, 80)
        ax.set_ylim(-80, 80)
        ax.set_zlim(-80, 80)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_zlabel("z from home [mm]")
        ax.set_title(f"{title}: {vol.mesh_volume * 1e6:.1f} cm³", fontsize=9)
    save_png(fig, path)


#: The files `cell workspace plot` writes.
FILES = ("sections.png", "singularity_map.png", "collaborative.png", "surface.png", "workspace.json")


def _plot(args: argparse.Namespace) -> int:
    criteria = _criteria(args)
    if not (np.isfinite(args.tilt_deg) and 0.0 <= args.tilt_deg <= 15.0):
        raise ConfigError(None, "--tilt-deg", args.tilt_deg, "an angle in [0, 15] deg")
    if not (np.isfinite(args.spacing_mm) and 0.5 <= args.spacing_mm <= 5.0):
        raise ConfigError(None, "--spacing-mm", args.spacing_mm, "a spacing in [0.5, 5] mm")
    if not 3 <= args.subdivisions <= 6:
        raise ConfigError(None, "--subdivisions", args.subdivisions, "an integer in [3, 6]")
    geometry, layout = machine.machine(args)
    with step_bar("workspace", total=len(COMPUTE_STEPS) + 1) as progress:
        result = compute(
            criteria,
            tilt=np.deg2rad(args.tilt_deg),
            spacing=args.spacing_mm * 1e-3,
            subdivisions=args.subdivisions,
            progress=progress,
            geometry=geometry,
            layout=layout,
        )
        progress("figures")
        with atomic_dir(args.out, command="cell workspace plot") as tmp:
            plot_sections(tmp / "sections.png", result)
            plot_singularity_map(tmp / "singularity_map.png", result)
            plot_collaborative(tmp / "collaborative.png", result)
            plot_surface(tmp / "surface.png", result)
            (tmp / "workspace.json").write_text(json.dumps(result["summary"], indent=2) + "\n")
    if args.json:
        print(json.dumps(result["summary"], indent=2))
    else:
        print(f"wrote {', '.join(FILES)} to {args.out}")
    return 0
