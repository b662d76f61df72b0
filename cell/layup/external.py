"""External tool paths: a CSV of course points planned elsewhere, read into a `ToolPath` the cell then
decomposes, times, simulates and checks exactly as its own (`[path] file` in a scenario).

Columns (a header line, then one point per line, mandrel frame, millimetres; `scenarios/README.md`):

- required: ``course`` (an integer id; a course's points are consecutive lines, courses are laid in the
  order they first appear), ``x_mm``, ``y_mm``, ``z_mm`` (the roller's contact point on the surface),
  ``nx``, ``ny``, ``nz`` (the outward surface normal; normalised when read);
- optional: ``fibre_x``, ``fibre_y``, ``fibre_z`` (the fibre direction, the tool's x; projected onto the
  tangent plane and normalised; default: the course's tangent by central differences),
  ``nominal_x``, ``nominal_y``, ``nominal_z`` (the design direction the fibre angle deviation is measured
  against; default: the fibre direction), ``speed_mm_s`` (the layup speed limit at the point, in
  [1, 1000]; it may vary per point: a segment is laid at most at the lower of its ends' speeds; default:
  the scenario's `[motion] speed_mm_s`), ``ply`` (ply id, default 0), ``stage_deg`` (the stage angle at
  which the point is laid; default: per course, the angle that turns the course's chord to the stage's
  +x, as the planner does for parallel courses), ``tow0_on`` ... (0 or 1, one column per tow of
  `[layup] tows`: the tow is laid on the segment from this point to the next; default: every tow on).

A bad file is a `ConfigError` (one line, exit 2): a missing column, a field that is not a finite number, a
normal or fibre direction that cannot be normalised, a point off the surface by more than the tolerance
(naming the worst line and its distance), a course split over non-consecutive lines or with one point,
a speed outside [1, 1000] mm/s.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cell.errors import ConfigError
from cell.layup.paths import Layup, Motion, ToolPath
from cell.mandrels import Mandrel

REQUIRED = ("course", "x_mm", "y_mm", "z_mm", "nx", "ny", "nz")
OPTIONAL = (
    "fibre_x",
    "fibre_y",
    "fibre_z",
    "nominal_x",
    "nominal_y",
    "nominal_z",
    "speed_mm_s",
    "ply",
    "stage_deg",
)
#: Vectors within this of unit length are taken as written (a path `cell plan` wrote reads back exactly).
_UNIT = 1e-12
#: Largest file read [bytes] (as a mesh file).
MAX_BYTES = 64 * 1024 * 1024


@dataclass(frozen=True)
class External:
    """An external path.

    Attributes:
        path: The tool path, ready for `cell.study.pipeline`.
        speed: The layup speed limit at each point, (M,) [m/s], or None when the file gives none.
    """

    path: ToolPath
    speed: np.ndarray | None


def _unit(v: np.ndarray, what: str, file: str, lines: np.ndarray) -> np.ndarray:
    """Rows of `v` normalised (rows already unit within 1e-12 kept as written)."""
    norm = np.linalg.norm(v, axis=1)
    bad = np.flatnonzero(norm < 1e-9)
    if len(bad):
        k = int(bad[0])
        raise ConfigError(file, f"line {lines[k]} {what}", f"length {norm[k]:.3g}", f"a non-zero {what} vector")
    keep = np.abs(norm - 1.0) <= _UNIT
    return np.where(keep[:, None], v, v / norm[:, None])


def read(file: str | Path, mandrel: Mandrel, layup: Layup, tolerance: float) -> External:
    """Read an external path.

    Args:
        file: The CSV file.
        mandrel: The scenario's mandrel (the points must lie on its surface).
        layup: The scenario's layup (tows, tow width, plies, rules, steering limit).
        tolerance: Largest distance of a point from the surface [m].

    Raises:
        ConfigError: A bad file (see the module docstring).
    """
    file = Path(file)
    f = str(file)
    try:
        if file.stat().st_size > MAX_BYTES:
            raise ConfigError(f, "size", f"{file.stat().st_size} bytes", f"at most {MAX_BYTES} bytes")
        with file.open(newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header = [h.strip() for h in next(reader, [])]
            body = [(i, row) for i, row in enumerate(reader, start=2) if any(c.strip() for c in row)]
    except OSError as exc:
        raise ConfigError(f, "path.file", str(file), f"a readable CSV file ({exc.strerror})") from None
    tow_cols = tuple(f"tow{k}_on" for k in range(layup.tows))
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise ConfigError(f, "columns", ",".join(missing) + " missing", "the columns " + ",".join(REQUIRED))
    known = set(REQUIRED) | set(OPTIONAL) | set(tow_cols)
    unknown = [c for c in header if c not in known]
    if unknown:
        raise ConfigError(f, "column", unknown[0], "one of " + ", ".join((*REQUIRED, *OPTIONAL, "tow0_on ...")))
    if not body:
        raise ConfigError(f, "rows", 0, "at least two points of one course")
    lines = np.array([i for i, _ in body])
    table = np.empty((len(body), len(header)))
    for r, (i, row) in enumerate(body):
        if len(row) != len(header):
            raise ConfigError(f, f"line {i}", ",".join(row), f"{len(header)} fields ({','.join(header)})")
        for c, text in enumerate(row):
            try:
                table[r, c] = float(text)
            except ValueError:
                table[r, c] = np.nan
            if not np.isfinite(table[r, c]):
                raise ConfigError(f, f"line {i} {header[c]}", text.strip(), "a finite number")
    col = {name: table[:, header.index(name)] for name in header}

    def vec(prefix: str, names: tuple[str, str, str]) -> np.ndarray | None:
        given = [n in col for n in names]
        if any(given) and not all(given):
            raise ConfigError(f, "columns", prefix, "all three of " + ",".join(names) + " or none")
        return np.column_stack([col[n] for n in names]) if all(given) else None

    course_raw = col["course"]
    if np.any(course_raw != np.round(course_raw)) or np.any(course_raw < 0):
        k = int(np.flatnonzero((course_raw != np.round(course_raw)) | (course_raw < 0))[0])
        raise ConfigError(f, f"line {lines[k]} course", float(course_raw[k]), "a non-negative integer course id")
    starts = np.flatnonzero(np.r_[True, course_raw[1:] != course_raw[:-1]])
    ids = course_raw[starts]
    if len(set(ids.tolist())) != len(ids):
        k = int(starts[np.flatnonzero([c in ids[:j] for j, c in enumerate(ids)])[0]])
        raise ConfigError(f, f"line {lines[k]} course", int(course_raw[k]), "a course's points on consecutive lines")
    sizes = np.diff(np.r_[starts, len(course_raw)])
    if np.any(sizes < 2):
        k = int(starts[np.flatnonzero(sizes < 2)[0]])
        raise ConfigError(f, f"line {lines[k]} course", int(course_raw[k]), "a course of at least two points")
    course = np.repeat(np.arange(len(starts)), sizes)

    points = 1e-3 * np.column_stack([col["x_mm"], col["y_mm"], col["z_mm"]])
    normals = _unit(np.column_stack([col["nx"], col["ny"], col["nz"]]), "normal", f, lines)
    q = mandrel.query(points)
    dist = np.abs(q.distance)
    worst = int(np.argmax(dist))
    if dist[worst] > tolerance:
        raise ConfigError(
            f,
            f"line {lines[worst]} x_mm,y_mm,z_mm",
            f"{1e3 * dist[worst]:.4g} mm off the surface (the worst point)",
            f"points within path.surface_tolerance_mm = {1e3 * tolerance:g} mm of the mandrel's surface",
        )
    fibre = vec("fibre", ("fibre_x", "fibre_y", "fibre_z"))
    if fibre is None:
        fibre = np.vstack([np.gradient(points[s : s + n], axis=0) for s, n in zip(starts, sizes, strict=True)])
    along = np.einsum("ij,ij->i", fibre, normals)
    fibre = np.where((np.abs(along) > _UNIT)[:, None], fibre - along[:, None] * normals, fibre)
    e1 = _unit(fibre, "fibre", f, lines)
    frames = np.stack([e1, normals, np.cross(normals, e1)], axis=2)
    nominal = vec("nominal", ("nominal_x", "nominal_y", "nominal_z"))
    nominal = e1.copy() if nominal is None else _unit(nominal, "nominal", f, lines)

    arc = np.concatenate(
        [
            np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points[s : s + n], axis=0), axis=1))]
            for s, n in zip(starts, sizes, strict=True)
        ]
    )
    if "stage_deg" in col:
        stage = np.deg2rad(col["stage_deg"])
    else:
        chord = [points[s + n - 1] - points[s] for s, n in zip(starts, sizes, strict=True)]
        stage = np.repeat([-np.arctan2(c[1], c[0]) for c in chord], sizes)
    motion = np.empty(len(points), np.int64)
    for s, n in zip(starts, sizes, strict=True):
        still = np.all(stage[s : s + n] == stage[s])
        motion[s : s + n] = Motion.ARM if still else Motion.BOTH
    ply = col["ply"] if "ply" in col else np.zeros(len(points))
    bad_ply = (ply != np.round(ply)) | (ply < 0) | (ply >= len(layup.plies))
    if np.any(bad_ply):
        k = int(np.flatnonzero(bad_ply)[0])
        raise ConfigError(
            f, f"line {lines[k]} ply", float(ply[k]), f"a ply id in [0, {len(layup.plies) - 1}] ([layup] plies)"
        )
    ply = ply.astype(np.int64)
    given = [c in col for c in tow_cols]
    if any(given) and not all(given):
        raise ConfigError(
            f, "columns", "tow states", f"all of tow0_on ... tow{layup.tows - 1}_on ([layup] tows) or none"
        )
    tow_on = None
    if all(given):
        states = np.column_stack([col[c] for c in tow_cols])
        if np.any((states != 0) & (states != 1)):
            k = int(np.flatnonzero(np.any((states != 0) & (states != 1), axis=1))[0])
            raise ConfigError(f, f"line {lines[k]} tow states", states[k].tolist(), "0 or 1")
        tow_on = states > 0.5
    speed = None
    if "speed_mm_s" in col:
        v = col["speed_mm_s"]
        bad_speed = (v < 1.0) | (v > 1000.0)
        if np.any(bad_speed):
            k = int(np.flatnonzero(bad_speed)[0])
            raise ConfigError(f, f"line {lines[k]} speed_mm_s", float(v[k]), "a speed in [1, 1000] mm/s")
        speed = 1e-3 * v
    path = ToolPath(
        points=points,
        frames=frames,
        arc_length=arc,
        course=course,
        ply=ply,
        stage_angle=stage,
        motion=motion,
        nominal=nominal,
        tows=layup.tows,
        tow_width=layup.tow_width,
        ply_angles=tuple(layup.plies),
        pattern="external",
        min_steering_radius=layup.min_steering_radius,
        tow_on=tow_on,
        rules=layup.rules if len(layup.rules) in (0, len(layup.plies)) else (layup.rules[0],) * len(layup.plies),
    )
    return External(path, speed)
