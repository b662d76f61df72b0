"""Mesh mandrel speed (issue 14, item 5): closest points per second and `cell plan` on a 160,000-face panel.

The fine panel is the bundled curved panel's shape (`scenarios/meshes/make_curved_panel.py`: a 101.6 mm
square block whose top is a 200 mm radius arc, 20 mm thick at the edges) meshed as two height-field grids
with walls, about 0.5 mm facets, written into a temporary folder as a binary STL.

Rows: `mesh_closest_points_per_s` (200,000 points within 2 mm of the surface, one thread),
`mesh_closest_points_vs_trimesh` (its ratio to trimesh's closest point on the same points) and
`plan_mesh_160k_s` (`cell plan`'s work in process with the default strategy "auto": load and check the mesh,
plan every strategy's tows and keep the best, the quality; not the interpreter's start and imports; its
extras give ``plane_cut`` alone). Each row also gives its CPU time: on a shared machine the wall time of
single-threaded work can be several times its CPU time.

`mandrel_decompose_s`: the convex decomposition MuJoCo collides a mesh mandrel with
(`cell.mandrels.convex`), cold (an empty cache each run), on the bundled concave family panel
`scenarios/meshes/saddle_r400.stl`, with its piece count, the largest deviation of the collision surface
from the true top over the layup faces, the cache-hit time, and the bundled (convex) curved panel's time.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import statistics
import tempfile
import time
import tomllib
from collections.abc import Callable
from functools import partial
from pathlib import Path
from types import ModuleType

import numpy as np
import trimesh

from cell.bench.core import Row, median_time
from cell.layup.paths import quality
from cell.mandrels import MeshMandrel, convex
from cell.mandrels.meshing import height_field_solid
from cell.resources import scenarios_path
from cell.study import pipeline, scenario

#: Face count of the fine panel (the issue's 160,000-face panel).
FACES = 160_000
#: Goals (issue 14): closest points per second on one thread, and seconds for `cell plan`.
GOAL_CLOSEST_PER_S = 500_000.0
GOAL_PLAN_S = 2.0
#: The issue's "50x today": the same points through trimesh.proximity.closest_point.
GOAL_SPEEDUP = 50.0
#: Query points of the closest-point row, and of its trimesh baseline (trimesh answers far fewer a second).
QUERIES = 200_000
BASELINE_QUERIES = 2_000
#: Query points lie within this of the surface [m]: the planner's queries are on or near it.
QUERY_OFFSET = 0.002


def _generator() -> ModuleType:
    """The bundled panel's generator script, loaded from the scenarios folder (its dimensions in mm)."""
    path = scenarios_path() / "meshes" / "make_curved_panel.py"
    spec = importlib.util.spec_from_file_location("make_curved_panel", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def fine_panel(faces: int = FACES) -> trimesh.Trimesh:
    """The curved panel [mm] meshed with about ``faces`` triangles, near-square facets on top and bottom."""
    g = _generator()
    # Two grids of 2 (n - 1)^2 triangles and walls of 8 (n - 1): 4 m^2 + 8 m faces for m = n - 1.
    n = max(3, int(round(np.sqrt(4.0 + faces) / 2.0)))
    x = np.linspace(-g.SPAN / 2, g.SPAN / 2, n)
    y = np.linspace(-g.LENGTH / 2, g.LENGTH / 2, n)
    arc = g.EDGE + np.sqrt(g.RADIUS**2 - x**2) - np.sqrt(g.RADIUS**2 - (g.SPAN / 2) ** 2)
    return height_field_solid(x, y, np.repeat(arc[:, None], n, axis=1), 0.0)


def _timed(fn: Callable[[], object], repeats: int) -> tuple[float, float, list[float]]:
    """Median wall and CPU time [s] of ``fn()`` (`median_time`), and the wall samples.

    The CPU time tells a loaded machine from a slow query: on a shared machine the wall time can be
    several times the CPU time of the same single-threaded work.
    """
    cpu: list[float] = []

    def run() -> None:
        c0 = time.process_time()
        fn()
        cpu.append(time.process_time() - c0)

    wall, samples = median_time(run, repeats)
    return wall, statistics.median(cpu[1:]), samples


def _closest_rows(mandrel: MeshMandrel, repeats: int) -> list[Row]:
    mesh = mandrel.trimesh
    rng = np.random.default_rng(0)
    on, face = trimesh.sample.sample_surface(mesh, QUERIES, seed=1)
    on = np.asarray(on)
    p = on + mesh.face_normals[face] * rng.uniform(-QUERY_OFFSET, QUERY_OFFSET, (QUERIES, 1))
    index = mandrel.index
    index.closest(p[:10])  # the tree is built once per mandrel, not per query batch
    # igl's AABB query runs on the calling thread (one thread): its CPU time is its wall time, unloaded.
    wall, cpu, samples = _timed(partial(index.closest, p), repeats)
    wall_on, cpu_on, _ = _timed(partial(index.closest, on), repeats)
    t0 = time.perf_counter()
    trimesh.proximity.closest_point(mesh, p[:BASELINE_QUERIES])
    slow = time.perf_counter() - t0
    rate, baseline = QUERIES / wall, BASELINE_QUERIES / slow
    speedup = Row(
        "mesh_closest_points_vs_trimesh",
        rate / baseline,
        "x",
        goal=GOAL_SPEEDUP,
        extra={"trimesh_points_per_s": baseline, "trimesh_queries": BASELINE_QUERIES},
    )
    return [
        Row(
            "mesh_closest_points_per_s",
            rate,
            "points/s",
            goal=GOAL_CLOSEST_PER_S,
            extra={
                "faces": len(mesh.faces),
                "queries": QUERIES,
                "query_offset_mm": 1e3 * QUERY_OFFSET,
                "points_per_cpu_s": QUERIES / cpu,
                "on_surface_points_per_s": QUERIES / wall_on,
                "on_surface_points_per_cpu_s": QUERIES / cpu_on,
                "trimesh_points_per_s": baseline,
                "ratio_to_trimesh": rate / baseline,
                "samples_s": samples,
            },
        ),
        speedup,
    ]


def _plan_row(stl: Path, folder: Path, repeats: int) -> Row:
    """`cell plan`'s work on `scenarios/mesh.toml` with the fine panel, with its default strategy ("auto":
    every strategy planned and scored, `cell.layup.choose`): load, tow-level plan, course and tow quality.
    The extras give the same with ``strategy = "plane_cut"`` alone."""
    text = (scenarios_path() / "mesh.toml").read_text()
    table = tomllib.loads(text)
    old = table["mandrel"]["path"]
    toml = folder / "mesh_160k.toml"
    toml.write_text(text.replace(f'"{old}"', f'"{stl.as_posix()}"'))
    chosen: list[str] = []

    def plan(strategy: str | None = None) -> None:
        sc = scenario.load(toml, simulate=False)
        if strategy is not None:
            sc = dataclasses.replace(sc, layup=dataclasses.replace(sc.layup, strategy=strategy))
        program = pipeline.plan_path(sc)
        quality(program, sc.mandrel)
        pipeline.tow_quality_of(sc, program)
        chosen.append(str(program.notes.get("strategy", {}).get("chosen", strategy)))

    wall, cpu, samples = _timed(plan, repeats)
    one, one_cpu, one_samples = _timed(partial(plan, "plane_cut"), repeats)
    return Row(
        "plan_mesh_160k_s",
        wall,
        "s",
        goal=GOAL_PLAN_S,
        higher_is_better=False,
        extra={
            "strategy": "auto",
            "chosen": chosen[0],
            "cpu_s": cpu,
            "samples_s": samples,
            "plane_cut_s": one,
            "plane_cut_cpu_s": one_cpu,
            "plane_cut_samples_s": one_samples,
        },
    )


#: The bundled mesh the decomposition row cuts: the concave family panel (the curved panel is convex).
DECOMPOSE_MESH = "saddle_r400.stl"


def _decompose_row(repeats: int) -> Row:
    """`mandrel_decompose_s`: median wall time of cold decompositions of `DECOMPOSE_MESH` (no warm-up
    run: each takes seconds, and nothing in it warms up)."""
    mandrel = MeshMandrel(str(scenarios_path() / "meshes" / DECOMPOSE_MESH))
    samples, cpu = [], []
    with tempfile.TemporaryDirectory(prefix="cell-bench-convex-") as tmp:
        for i in range(max(1, repeats)):
            c0, t0 = time.process_time(), time.perf_counter()
            pieces = convex.decompose(mandrel.trimesh, cache=Path(tmp) / str(i), prebuilt=False)
            samples.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        hit = convex.decompose(mandrel.trimesh, cache=Path(tmp) / "0")
        mesh, faces = mandrel.trimesh, mandrel.layup_faces
        top = mesh.triangles[faces]
        normals = np.concatenate([mesh.vertex_normals[mesh.faces[faces]].reshape(-1, 3), mesh.face_normals[faces]])
        deviation = convex.deviation(pieces, np.concatenate([top.reshape(-1, 3), top.mean(axis=1)]), normals)
        panel = MeshMandrel(str(scenarios_path() / "meshes" / "curved_panel.stl"))
        t0 = time.perf_counter()
        convex.decompose(panel.trimesh, cache=Path(tmp) / "panel", prebuilt=False)
        panel_s = time.perf_counter() - t0
    return Row(
        "mandrel_decompose_s",
        statistics.median(samples),
        "s",
        higher_is_better=False,
        extra={
            "mesh": DECOMPOSE_MESH,
            "faces": len(mandrel.trimesh.faces),
            "pieces": len(pieces),
            "max_above_mm": 1e3 * float(deviation.max()),
            "max_below_mm": -1e3 * float(deviation.min()),
            "cache_hit_s": hit.seconds,
            "curved_panel_s": panel_s,
            "cpu_s": statistics.median(cpu),
            "samples_s": samples,
        },
    )


def rows(repeats: int) -> list[Row]:
    """`mesh_closest_points_per_s` (goal 500,000/s, one thread), its ratio to trimesh on the same points
    (`mesh_closest_points_vs_trimesh`, goal 50x), `plan_mesh_160k_s` (goal 2 s) and `mandrel_decompose_s`."""
    with tempfile.TemporaryDirectory(prefix="cell-bench-mesh-") as tmp:
        stl = Path(tmp) / "curved_panel_160k.stl"
        fine_panel().export(stl)
        mandrel = MeshMandrel(str(stl))
        return [*_closest_rows(mandrel, repeats), _plan_row(stl, Path(tmp), repeats), _decompose_row(repeats)]
