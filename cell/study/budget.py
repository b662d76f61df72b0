"""A work budget: before planning or simulating, estimate the work a scenario asks for and refuse it, with
one line naming the estimate and the key that drives it, when it exceeds the budget.

The estimates are cheap upper-bound style figures from the mandrel's layup area A, the course width w, the
point spacing s and the plies: path points ~ 2 A / (w s) per ply, quality samples ~ A / (w / 20)^2 (a mesh:
the count its triangle subdivision makes, `MeshMandrel.layup_sample_count`), the
gap/overlap neighbour pairs ~ 15 w / s per point (points within 2.2 w of each other), simulated steps from
the path length over the layup speed plus a transit per course. The budget's defaults are in
`scenarios/README.md` (``[budget]``); a scenario raises any of them with that table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cell.errors import ConfigError
from cell.layup.paths import Layup
from cell.mandrels import Bowl, Mandrel, MeshMandrel, YShape

#: Memory of an interpreter with cell, MuJoCo (and its GL libraries) and trimesh imported [MB].
BASE_MB = 230.0
#: Bytes per neighbour pair of the gap/overlap search (indices, distances, offsets; measured on the bowl).
PAIR_BYTES = 250.0
#: Bytes per quality surface sample (point, normal, area, patch, counts, and the coverage search's nearest
#: points and offsets per sample: about 170 measured on the mesh scenario's 933k samples).
SAMPLE_BYTES = 180.0
#: A mesh mandrel's proximity structures: a fixed part [MB] and bytes per face.
MESH_MB, FACE_BYTES = 200.0, 2000.0
#: Bytes logged per control step by the runner (targets, joints, qpos, poses, checks).
LOG_ROW_BYTES = 1200.0
#: Simulated time of the moves between two courses (lift-off, transit, approach) [s]; generous.
TRANSIT_S = 4.0


@dataclass(frozen=True)
class Budget:
    """What one scenario may ask for (scenario ``[budget]`` keys in brackets).

    Attributes:
        max_points: Path points (``max_points``).
        max_courses: Courses of all plies (``max_courses``).
        max_mesh_faces: Triangles of a mesh mandrel (``max_mesh_faces``).
        max_quality_work: Quality samples times courses, the coverage search's work, about 2 us each on a
            laptop core: the default is about a minute (``max_quality_work``).
        max_steps: Simulated physics steps (``max_steps``).
        max_memory_mb: Estimated peak memory [MB] (``max_memory_mb``).
    """

    max_points: int = 1_000_000
    max_courses: int = 5_000
    max_mesh_faces: int = 500_000
    max_quality_work: int = 30_000_000
    max_steps: int = 20_000_000
    max_memory_mb: int = 8_000


@dataclass(frozen=True)
class Estimate:
    """The estimated work of a scenario.

    Attributes:
        area: Layup surface area [m^2].
        plies: Plies (Y-shape: layers of all cycles).
        courses: Courses of all plies.
        points: Path points.
        samples: Quality surface samples.
        faces: Mesh triangles (0 for analytic mandrels).
        steps: Simulated physics steps.
        sim_time: Simulated time [s].
        memory_mb: Peak memory [MB].
    """

    area: float
    plies: int
    courses: int
    points: int
    samples: int
    faces: int
    steps: int
    sim_time: float
    memory_mb: float


def layup_area(mandrel: Mandrel) -> float:
    """Area of a mandrel's layup surface [m^2]: the layup triangles of a mesh, else the layup patches
    integrated on a 33 x 33 midpoint grid of their parameter domains."""
    if isinstance(mandrel, MeshMandrel):
        return float(mandrel.trimesh.area_faces[mandrel.layup_faces].sum())
    n = 33
    total = 0.0
    for k in mandrel.layup_patches:
        pa = mandrel.patches[k]
        (u0, u1), (v0, v1) = pa.domain
        du, dv = (u1 - u0) / n, (v1 - v0) / n
        uu, vv = np.meshgrid(u0 + (np.arange(n) + 0.5) * du, v0 + (np.arange(n) + 0.5) * dv, indexing="ij")
        uu, vv = uu.ravel(), vv.ravel()
        keep = pa.in_domain(uu, vv)
        total += float(np.sum(pa.area_element(uu[keep], vv[keep])) * du * dv)
    return total


def estimate(
    mandrel: Mandrel,
    layup: Layup,
    *,
    speed: float = 0.05,
    timestep: float = 1e-3,
    control_dt: float = 5e-3,
    settle: float = 0.2,
    sample_spacing: float | None = None,
) -> Estimate:
    """Estimate the work of planning, checking and simulating a layup (all SI: m, m/s, s).

    ``sample_spacing`` [m] is the quality metrics' sample distance (default a twentieth of the course width,
    as `cell.layup.paths.quality`)."""
    area = layup_area(mandrel)
    w, s = layup.course_width, layup.point_spacing
    plies = 3 * layup.cycles if isinstance(mandrel, YShape) else len(layup.plies)
    length = 2.0 * area / w * plies  # factor 2: hoops and meridians crowd where the dome narrows
    points = int(math.ceil(length / s))
    courses = plies * max(1, int(math.ceil(math.sqrt(area) / w)) * 2)
    if isinstance(mandrel, Bowl) and layup.pattern == "geodesic":
        # Converging courses: the dome's, at least one tow wide, 2 pi R / tow width rounded up by at most
        # 1/8 (`cell.layup.paths.course_count`); the flange's, 2^L <= 2 R_o / R times 2 pi R / w + 1.
        r, r_o = mandrel.radius, mandrel.outer_radius
        per_ply = 9 / 8 * 2 * math.pi * r / layup.tow_width + 2 + 2 * r_o / r * (2 * math.pi * r / w + 1)
        courses = max(courses, plies * int(math.ceil(per_ply)))
    if isinstance(mandrel, MeshMandrel):  # the subdivision's own count: slivers get many more
        samples = max(mandrel.layup_sample_count(sample_spacing or w / 20), 1)
    else:
        samples = int(math.ceil(area / (sample_spacing or w / 20) ** 2))
    faces = len(mandrel.trimesh.faces) if isinstance(mandrel, MeshMandrel) else 0
    sim_time = length / speed + TRANSIT_S * courses + settle
    steps = int(math.ceil(sim_time / timestep))
    pairs = points * 15.2 * w / s
    memory = BASE_MB + 1e-6 * (
        PAIR_BYTES * pairs + SAMPLE_BYTES * samples + FACE_BYTES * faces + LOG_ROW_BYTES * sim_time / control_dt
    )
    if faces:
        memory += MESH_MB
    return Estimate(area, plies, courses, points, samples, faces, steps, sim_time, memory)


def check(
    est: Estimate, budget: Budget, file: str | None, simulate: bool = True, sample_key: str | None = None
) -> None:
    """Refuse work above the budget: one ConfigError naming the estimate and the key that drives it.

    Args:
        est: The estimate (`estimate`).
        budget: The limits.
        file: Scenario file for the message.
        simulate: Also check the simulated steps (False for `cell plan`).
        sample_key: The option that set the quality sample spacing, if not the default (w / 20).
    """

    def over(what: str, value: float, limit: float, key: str, drive: str) -> None:
        if value > limit:
            raise ConfigError(
                file,
                key,
                f"{what} of about {value:.3g}",
                f"at most budget.{_BUDGET_KEY[what]} = {limit:.3g} (driven by {drive}; "
                "raise it in the scenario's [budget] table if you mean it)",
            )

    over("mesh faces", est.faces, budget.max_mesh_faces, "mandrel.path", "the mesh file's triangle count")
    over("path points", est.points, budget.max_points, "layup.point_spacing_mm", "layup.point_spacing_mm")
    over("courses", est.courses, budget.max_courses, "layup.tow_width_mm", "layup.tows x tow_width_mm and plies")
    over(
        "quality samples x courses",
        est.samples * est.courses,
        budget.max_quality_work,
        sample_key or "layup.tow_width_mm",
        sample_key or "the course width (samples every width / 20)",
    )
    over("peak memory [MB]", est.memory_mb, budget.max_memory_mb, "layup.point_spacing_mm", "points and samples")
    if simulate:
        over("simulated steps", est.steps, budget.max_steps, "motion.speed_mm_s", "path length / speed_mm_s")


_BUDGET_KEY = {
    "mesh faces": "max_mesh_faces",
    "path points": "max_points",
    "courses": "max_courses",
    "quality samples x courses": "max_quality_work",
    "peak memory [MB]": "max_memory_mb",
    "simulated steps": "max_steps",
}
