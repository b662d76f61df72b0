"""Fibre paths: the layup program every later check runs on (SPEC section 5, paper section 5).

The planner follows the paper: an initial course from a surface-plane intersection (Eqs. 26-27), then
courses offset along the surface by the course width, each offset point found on the surface cut by the
plane normal to the course tangent; offset courses that stop short are extended to the boundary and
points off the mould are dropped. The frame along a course is the paper's Eq. 28. Quality metrics are
those commercial AFP programming systems report: coverage, gaps and overlaps, steering curvature,
fibre-angle deviation, point spacing and cut/restart counts.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from enum import IntEnum
from pathlib import Path
from typing import Any, cast

import contourpy
import numpy as np
import trimesh
from scipy.spatial import cKDTree

from cell.config import within
from cell.errors import ConfigError, ShapeError
from cell.layup import strategies
from cell.layup.plies import PlyRules, rules_from_table
from cell.mandrels import Bowl, Mandrel, MeshMandrel, Plate, YShape
from cell.mandrels.meshing import chain_segments
from cell.mandrels.patches import Patch
from cell.math import se3
from cell.robots.afp_head import ROLLER_RADIUS  # the Y "top" courses keep the head's roller clear of the creases


class Motion(IntEnum):
    """How the motion of a course decomposes between the arm and the rotary stage (paper section 4).

    ARM: the stage holds ``stage_angle`` (constant over the course) and the arm moves along it.
    STAGE: the arm holds still in the world while the stage turns; the point moves in the mandrel frame.
    BOTH: the stage turns and the arm moves (a spiral, or a transition between branches).
    """

    ARM = 0
    STAGE = 1
    BOTH = 2


#: Patterns the planner knows, and the mandrel kinds each applies to (the first listed is the default).
PATTERNS: dict[str, tuple[str, ...]] = {
    "plane": ("parallel",),
    "bowl": ("meridian", "hoop", "helical", "geodesic"),
    "y_shape": ("wrap", "top"),
    "mesh": ("parallel",),
}


# ---------------------------------------------------------------------------------------------------------
# The program
# ---------------------------------------------------------------------------------------------------------
#: The per-point arrays of a `ToolPath`, (M, ...) each, besides its per-tow states ``tow_on`` (M, T).
POINT_FIELDS = ("points", "frames", "arc_length", "course", "ply", "stage_angle", "motion", "nominal")


@dataclass(frozen=True, eq=False)
class ToolPath:
    """A layup program: M points in the mandrel frame, grouped into courses and plies.

    Attributes:
        points: Course points (M, 3) [m], mandrel frame.
        frames: Paper Eq. 28 frames (M, 3, 3); columns are e1 (course tangent = tool x), e2 (outward
            surface normal; the tool z is -e2) and e3 = e2 x e1 (the offset direction). Note that this
            order makes (e1, e2, e3) left-handed (det = -1); the right-handed tool frame is
            [e1, -e3, -e2] = (x, y, z)_tool (`tool_rotations`), whose y is the roller axis.
        arc_length: Arc length from the start of each course (M,) [m].
        course: Course id (M,), 0, 1, ... in laying order; a course is one uninterrupted tow segment.
        ply: Ply id (M,); ``ply_angles[ply]`` is its nominal angle.
        stage_angle: Rotary stage angle (M,) [rad] at which the point is laid. The runner places point p
            and its frame F at ``T_top * Rz(stage_angle) * (p, F)`` (the stage turns the mandrel frame about
            its z; T_top is the stage's zero pose). The planner chooses it so that the arm works at one
            place:
            - ARM courses (plate, mesh and bowl-flange parallel courses): constant, turning the course
              direction to the stage's +x, so a ply at angle a has stage_angle = -a;
            - STAGE courses (bowl circles: a full stage turn at a meridian point): the point stays at the
              stage's azimuth 0 (+x), so as it goes round the circle at azimuth phi = 0 -> 2 pi (e1 along
              +phi, e3 toward the pole), stage_angle = -phi runs 0 -> -2 pi;
            - BOTH (bowl spirals): stage_angle = -phi as for STAGE while the point also moves along the
              meridian; Y-shape: on branch k (azimuth a_k) stage_angle = -a_k - 2 pi * cycle (ARM), so the
              branch being wrapped ("wrap") or laid along its top ("top") always points along +x, and over
              the node it runs on by -120 deg (BOTH) while the point stays near azimuth 0.
            It is continuous (unwrapped) along a course and, for the Y wrap, across courses; the Y top's
            stage angle changes between the courses of one tow only by the turn over the roller's lift.
        motion: `Motion` (M,) of each point's segment: ARM, STAGE or BOTH.
        nominal: Nominal fibre direction (M, 3) at each point, a unit tangent from the ply definition
            (NaN on transitions that have none); the fibre-angle deviation is measured against it.
        tows: Tows per course.
        tow_width: Width of one tow [m].
        ply_angles: Nominal angle of each ply [rad] (about the mandrel z from +x for parallel courses;
            pi/2 for hoop-like courses, measured from the meridian or branch axis; 0 for the Y top,
            along the branch axes).
        pattern: The pattern that made the program.
        min_steering_radius: Smallest allowed in-plane (geodesic) steering radius [m].
        tow_on: (M, tows) bool: tow k is laid on the segment from point i to point i + 1 (`cell.layup.tows`;
            the last point of a course repeats its segment's state). Default: every tow everywhere.
        rules: `PlyRules` of each ply (default: the defaults, whole surface).
        notes: What the tow planner decided (`cell.layup.tows.TowReport.as_dict`), saved with the program.
    """

    points: np.ndarray
    frames: np.ndarray
    arc_length: np.ndarray
    course: np.ndarray
    ply: np.ndarray
    stage_angle: np.ndarray
    motion: np.ndarray
    nominal: np.ndarray
    tows: int
    tow_width: float
    ply_angles: tuple[float, ...]
    pattern: str
    min_steering_radius: float
    tow_on: np.ndarray | None = None
    rules: tuple[PlyRules, ...] = ()
    notes: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        m = len(self.points)
        on = np.ones((m, int(self.tows)), bool) if self.tow_on is None else np.asarray(self.tow_on, bool)
        object.__setattr__(self, "tow_on", on)
        if np.shape(on) != (m, int(self.tows)):
            raise ShapeError("tow_on", np.shape(on), str((m, int(self.tows))))
        expected = {
            "points": (m, 3),
            "frames": (m, 3, 3),
            "arc_length": (m,),
            "course": (m,),
            "ply": (m,),
            "stage_angle": (m,),
            "motion": (m,),
            "nominal": (m, 3),
        }
        for name, shape in expected.items():
            if np.shape(getattr(self, name)) != shape:
                raise ShapeError(name, np.shape(getattr(self, name)), str(shape))

    @property
    def course_width(self) -> float:
        """tows x tow_width [m]."""
        return self.tows * self.tow_width

    @property
    def e1(self) -> np.ndarray:
        return self.frames[:, :, 0]

    @property
    def e2(self) -> np.ndarray:
        return self.frames[:, :, 1]

    @property
    def e3(self) -> np.ndarray:
        return self.frames[:, :, 2]

    @property
    def n_courses(self) -> int:
        return int(self.course.max()) + 1 if len(self.course) else 0

    def courses(self) -> Iterator[np.ndarray]:
        """Index arrays of the courses, in laying order."""
        if len(self.course) == 0:
            return
        bounds = np.flatnonzero(np.diff(self.course)) + 1
        yield from np.split(np.arange(len(self.course)), bounds)

    def tool_rotations(self) -> np.ndarray:
        """Right-handed tool orientations (M, 3, 3) in the mandrel frame: columns x = e1, y = -e3, z = -e2."""
        return np.stack([self.e1, -self.e3, -self.e2], axis=2)

    def digest(self) -> str:
        """SHA-256 of every array (float64 / int64, little-endian) and field: stable across runs and files."""
        h = hashlib.sha256()
        for name in ("points", "frames", "arc_length", "stage_angle", "nominal"):
            h.update(np.ascontiguousarray(getattr(self, name), dtype="<f8").tobytes())
        for name in ("course", "ply", "motion", "tow_on"):
            h.update(np.ascontiguousarray(getattr(self, name), dtype="<i8").tobytes())
        h.update(json.dumps(self._meta(), sort_keys=True).encode())
        return h.hexdigest()

    def _meta(self) -> dict:
        return {
            "tows": int(self.tows),
            "tow_width": float(self.tow_width),
            "ply_angles": [float(a) for a in self.ply_angles],
            "pattern": self.pattern,
            "min_steering_radius": float(self.min_steering_radius),
            "rules": [r.as_dict() for r in self.rules],
            "notes": self.notes,
        }

    # -- files ---------------------------------------------------------------------------------------------
    _COLUMNS = (
        "course",
        "ply",
        "motion",
        "x_m",
        "y_m",
        "z_m",
        "e1_x",
        "e1_y",
        "e1_z",
        "e2_x",
        "e2_y",
        "e2_z",
        "e3_x",
        "e3_y",
        "e3_z",
        "arc_length_m",
        "stage_angle_rad",
        "nominal_x",
        "nominal_y",
        "nominal_z",
    )

    def save(self, path: str | Path) -> Path:
        """Write the program to ``.csv`` (one row per point, metadata in a JSON comment line) or ``.npz``."""
        path = Path(path)
        assert self.tow_on is not None  # `__post_init__` sets it
        if path.suffix == ".npz":
            np.savez(
                path,
                points=self.points,
                frames=self.frames,
                arc_length=self.arc_length,
                course=self.course,
                ply=self.ply,
                stage_angle=self.stage_angle,
                motion=self.motion,
                nominal=self.nominal,
                tow_on=self.tow_on,
                meta=json.dumps(self._meta()),
            )
        elif path.suffix == ".csv":
            table = np.column_stack(
                [
                    self.course,
                    self.ply,
                    self.motion,
                    self.points,
                    self.frames.transpose(0, 2, 1).reshape(-1, 9),
                    self.arc_length,
                    self.stage_angle,
                    self.nominal,
                    self.tow_on,
                ]
            )
            columns = (*self._COLUMNS, *(f"tow{k}_on" for k in range(self.tows)))
            header = "cell ToolPath " + json.dumps(self._meta()) + "\n" + ",".join(columns)
            fmt = ["%d"] * 3 + ["%.17g"] * (len(self._COLUMNS) - 3) + ["%d"] * self.tows
            np.savetxt(path, table, delimiter=",", header=header, fmt=fmt)
        else:
            raise ConfigError(str(path), "suffix", path.suffix, '".csv" or ".npz"')
        return path

    @classmethod
    def load(cls, path: str | Path) -> ToolPath:
        """Read a program written by `save`."""
        path = Path(path)
        if path.suffix == ".npz":
            with np.load(path) as z:
                meta = json.loads(str(z["meta"]))
                arrays = {k: z[k] for k in POINT_FIELDS}
                if "tow_on" in z:
                    arrays["tow_on"] = z["tow_on"]
        elif path.suffix == ".csv":
            with open(path) as f:
                first = f.readline()
            meta = json.loads(first.removeprefix("# cell ToolPath "))
            t = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
            arrays = {
                "course": t[:, 0].astype(np.int64),
                "ply": t[:, 1].astype(np.int64),
                "motion": t[:, 2].astype(np.int64),
                "points": t[:, 3:6],
                "frames": t[:, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1),
                "arc_length": t[:, 15],
                "stage_angle": t[:, 16],
                "nominal": t[:, 17:20],
            }
            if t.shape[1] > 20:
                arrays["tow_on"] = t[:, 20:] > 0.5
        else:
            raise ConfigError(str(path), "suffix", path.suffix, '".csv" or ".npz"')
        arrays = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
        return cls(
            **arrays,
            tows=int(meta["tows"]),
            tow_width=float(meta["tow_width"]),
            ply_angles=tuple(meta["ply_angles"]),
            pattern=meta["pattern"],
            min_steering_radius=float(meta["min_steering_radius"]),
            rules=tuple(PlyRules.from_dict(r) for r in meta.get("rules", [])),
            notes=meta.get("notes", {}),
        )


# ---------------------------------------------------------------------------------------------------------
# The planning input
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Layup:
    """What to lay: the planner's input.

    Attributes:
        tow_width: Width of one tow [m] (3.175, 6.35 or 12.7 mm are common).
        tows: Tows per course; the course width is tows x tow_width.
        plies: Nominal ply angles [rad], one ply each. For parallel courses (plate, mesh, bowl flange in
            "meridian") the angle of the course direction about the mandrel z from +x; the stage turns
            the mandrel by -angle. Circles and spirals are laid the same whatever the angle; the Y
            patterns ignore ``plies`` (their layers are A->B, B->C, C->A per cycle).
        pattern: "parallel" (plate, mesh), "meridian" | "hoop" | "helical" | "geodesic" (bowl), "wrap" | "top"
            (Y-shape), or "auto" for the mandrel's first pattern in `PATTERNS`.
        point_spacing: Largest distance between neighbouring points along a course [m].
        min_steering_radius: Smallest allowed geodesic steering radius [m] (~1350 mm for 1/4 in tows).
        start: "edge" puts the first parallel course half a course width inside the surface's extreme
            in the offset direction and offsets one way (a surface narrower than a course gets one course
            through its middle); "centre" starts through the centroid and offsets both ways.
        cycles: Y-shape cycles (A->B, B->C, C->A each), "wrap" and "top".
        step: Marching step of the along-surface offsets [m] (default: a quarter of the course width).
        max_tilt: Largest angle between the surface normal and the mandrel's +z at a course point [rad]
            (Y "top": points past it are dropped, so the head presses from above).
        rules: `PlyRules` of each ply (boundary, cut rules, stagger); default: the defaults for every ply.
        roller_compliance: The largest gap between the rigid roller line and the surface that the roller
            closes [m] (1 mm: a silicone roller, an assumption; see `scenarios/README.md`).
        drop_tows: The tow planner drops a tow where its inner edge steers tighter than
            ``min_steering_radius`` or the roller stands off it by more than ``roller_compliance``; False
            lays it anyway (the violation then shows in the verdict).
        work_azimuth: Stage azimuth at which the "geodesic" pattern's courses are laid [rad] (0: the
            stage's +x): the stage turns course i at mandrel azimuth phi_i there (stage angle
            work_azimuth - phi_i), so it chooses where the arm works on the dome.
        corner_clearance: Bowl: every ply leaves out the ring about the flange-dome corner that the
            compaction roller cannot reach (`corner_band`): a square inside corner takes a radius filler or
            a hand-laid patch, not AFP courses. False lays into the corner as the paper's program does (the
            roller's cylinder against the mandrel is not checked).
        rim_trim: Bowl: the outer strip of the flange, this wide [m], is trim allowance, left out of every
            ply (the tows run on to the rim and are trimmed off with it after cure); 0: none.
        strategy: How the courses run (`cell.layup.strategies.STRATEGIES`): "plane_cut" (the paper's
            plane cut and offsets, and the bowl and Y patterns), "geodesic", "parallel", "fixed_angle"
            (courses over the layup surface facing within ``max_tilt`` of +z, on any mandrel; the program's
            ``pattern`` is then the strategy's name), or "auto": `plan` alone lays "plane_cut", and
            `cell.layup.choose.plan_tows` plans every strategy that applies and keeps the best.
    """

    tow_width: float = 6.35e-3
    tows: int = 8
    plies: tuple[float, ...] = (0.0,)
    pattern: str = "auto"
    point_spacing: float = 5e-3
    min_steering_radius: float = 1.35
    start: str = "edge"
    cycles: int = 1
    step: float | None = None
    max_tilt: float = float(np.radians(60.0))
    rules: tuple[PlyRules, ...] = ()
    roller_compliance: float = 1e-3
    drop_tows: bool = True
    work_azimuth: float = 0.0
    strategy: str = "auto"
    corner_clearance: bool = False
    rim_trim: float = 0.0

    def __post_init__(self) -> None:
        if not self.rules:
            object.__setattr__(self, "rules", (PlyRules(),) * max(1, len(self.plies)))
        if len(self.rules) != len(self.plies):
            raise ConfigError(None, "rules", len(self.rules), f"one PlyRules per ply ({len(self.plies)})")
        for r in self.rules:
            if r.active_tows is not None and r.active_tows > self.tows:
                raise ConfigError(None, "active_tows", r.active_tows, f"at most tows = {self.tows}")
        for name in ("tow_width", "point_spacing", "min_steering_radius", "roller_compliance"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(None, name, v, "a finite value > 0")
        if not (np.isfinite(self.rim_trim) and self.rim_trim >= 0):
            raise ConfigError(None, "rim_trim", self.rim_trim, "a finite width >= 0")
        if int(self.tows) != self.tows or self.tows < 1:
            raise ConfigError(None, "tows", self.tows, "an integer >= 1")
        if int(self.cycles) != self.cycles or self.cycles < 1:
            raise ConfigError(None, "cycles", self.cycles, "an integer >= 1")
        if not self.plies or not all(np.isfinite(a) for a in self.plies):
            raise ConfigError(None, "plies", self.plies, "a non-empty tuple of finite angles [rad]")
        allowed = {"auto", *(p for ps in PATTERNS.values() for p in ps)}
        if self.pattern not in allowed:
            raise ConfigError(None, "pattern", self.pattern, f"one of {sorted(allowed)}")
        if self.strategy not in ("auto", *strategies.STRATEGIES):
            raise ConfigError(None, "strategy", self.strategy, f"one of {['auto', *strategies.STRATEGIES]}")
        if self.start not in ("edge", "centre"):
            raise ConfigError(None, "start", self.start, '"edge" or "centre"')
        if self.step is not None and not (np.isfinite(self.step) and self.step > 0):
            raise ConfigError(None, "step", self.step, "a finite value > 0 or None")
        if not (np.isfinite(self.max_tilt) and 0 < self.max_tilt <= np.pi):
            raise ConfigError(None, "max_tilt", self.max_tilt, "an angle in (0, pi] [rad]")

    @property
    def course_width(self) -> float:
        return self.tows * self.tow_width


#: ``[layup]`` keys: table key -> (Layup field, scale to SI, kind).
LAYUP_KEYS: dict[str, tuple[str, float, str]] = {
    "tow_width_mm": ("tow_width", 1e-3, "number"),
    "tows": ("tows", 1, "integer"),
    "plies_deg": ("plies", float(np.pi / 180), "array of numbers"),
    "pattern": ("pattern", 1, "string"),
    "point_spacing_mm": ("point_spacing", 1e-3, "number"),
    "min_steering_radius_mm": ("min_steering_radius", 1e-3, "number"),
    "start": ("start", 1, "string"),
    "cycles": ("cycles", 1, "integer"),
    "step_mm": ("step", 1e-3, "number"),
    "max_tilt_deg": ("max_tilt", float(np.pi / 180), "number"),
    "roller_compliance_mm": ("roller_compliance", 1e-3, "number"),
    "drop_tows": ("drop_tows", 1, "boolean"),
    "work_azimuth_deg": ("work_azimuth", float(np.pi / 180), "number"),
    "strategy": ("strategy", 1, "string"),
    "corner_clearance": ("corner_clearance", 1, "boolean"),
    "rim_trim_mm": ("rim_trim", 1e-3, "number"),
}


#: ``[layup]`` bounds in the key's unit (mm, deg or a count), with the reason; see scenarios/README.md.
LAYUP_BOUNDS: dict[str, tuple[float, float, str]] = {
    "tow_width_mm": (1.0, 50.0, "real heads lay 1/8 in (3.175 mm) tows up to 2 in (50.8 mm) tape"),
    "tows": (1, 32, "a head feeds at most 32 tows"),
    "plies_deg": (-360.0, 360.0, "an angle of at most one turn"),
    "point_spacing_mm": (0.5, 100.0, "a head places tow to about 0.5 mm, finer points add nothing"),
    "min_steering_radius_mm": (10.0, 100_000.0, "from a sharp 10 mm turn to a straight course"),
    "cycles": (1, 20, "a wrap of up to 20 cycles"),
    "step_mm": (0.5, 100.0, "the offset march needs no finer step than the head's accuracy"),
    "max_tilt_deg": (1.0, 180.0, "an angle from the +z axis"),
    "roller_compliance_mm": (0.01, 20.0, "a roller closes at least a hundredth and at most 20 mm of gap"),
    "work_azimuth_deg": (-360.0, 360.0, "an angle of at most one turn"),
    "rim_trim_mm": (0.0, 100.0, "a trim allowance narrower than the widest flange leaves"),
}
#: Most plies one scenario lays.
MAX_PLIES = 100
#: Longest compaction roller, so widest course [mm].
MAX_COURSE_WIDTH_MM = 150.0


def layup_from_table(table: dict, file: str) -> Layup:
    """Build a `Layup` from a ``[layup]`` TOML table (mm and degrees; see `LAYUP_KEYS`, `LAYUP_BOUNDS`).

    Every value is checked against its bounds before anything is allocated.

    Raises:
        ConfigError: Unknown key, wrong type or out-of-range value (names the file, key, value, allowed).
    """
    if not isinstance(table, dict):
        raise ConfigError(file, "layup", table, "a table")
    table, angles, rules = rules_from_table(table, file)
    kwargs: dict[str, Any] = {}  # checked against LAYUP_KEYS' kinds above, then by Layup itself
    if angles is not None:
        kwargs["plies"] = angles
    for key, value in table.items():
        if key not in LAYUP_KEYS:
            raise ConfigError(file, f"layup.{key}", value, f"one of {sorted(LAYUP_KEYS)}")
        name, scale, kind = LAYUP_KEYS[key]
        ok = {
            "number": isinstance(value, int | float) and not isinstance(value, bool),
            "integer": isinstance(value, int) and not isinstance(value, bool),
            "string": isinstance(value, str),
            "boolean": isinstance(value, bool),
            "array of numbers": isinstance(value, list)
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value),
        }[kind]
        if key in LAYUP_BOUNDS:
            lo, hi, why = LAYUP_BOUNDS[key]
            allowed = f"{'an' if kind == 'integer' else 'a'} {kind} in [{lo:g}, {hi:g}] ({why})"
            if kind == "array of numbers":
                allowed = f"1 to {MAX_PLIES} numbers in [{lo:g}, {hi:g}] ({why})"
            if not ok:
                raise ConfigError(file, f"layup.{key}", value, allowed)
            items = value if isinstance(value, list) else [value]
            if kind == "array of numbers" and not 1 <= len(items) <= MAX_PLIES:
                raise ConfigError(file, f"layup.{key}", value, allowed)
            if not all(within(v, lo, hi) for v in items):
                raise ConfigError(file, f"layup.{key}", value, allowed)
        elif not ok:
            raise ConfigError(file, f"layup.{key}", value, f"a {kind}")
        if kind == "number":
            kwargs[name] = float(value) * scale
        elif kind == "array of numbers":
            kwargs[name] = tuple(float(v) * scale for v in value)
        else:
            kwargs[name] = value
    width = table.get("tows", 8) * table.get("tow_width_mm", 6.35)
    if width > MAX_COURSE_WIDTH_MM:
        raise ConfigError(
            file,
            "layup.tows",
            table.get("tows", 8),
            f"tows x tow_width_mm <= {MAX_COURSE_WIDTH_MM:g} mm (the longest compaction roller); it is {width:g} mm",
        )
    if rules is not None:
        kwargs["rules"] = rules if angles is not None else rules[:1] * len(kwargs.get("plies", (0.0,)))
    try:
        return Layup(**kwargs)
    except ConfigError as exc:
        key = next((k for k, (n, _, _) in LAYUP_KEYS.items() if n == exc.key), exc.key)
        raise ConfigError(file, f"layup.{key}", table.get(key), exc.allowed + " (after conversion to SI)") from exc


# ---------------------------------------------------------------------------------------------------------
# Surface-plane intersection (paper Eqs. 26-27)
# ---------------------------------------------------------------------------------------------------------
def cutting_plane(major_axis: np.ndarray, projection: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, float]:
    """The reference plane a x + b y + c z + d = 0 of paper Eq. 26.

    Args:
        major_axis: M (3,), the course direction.
        projection: P (3,), the major axis's projection direction (e.g. the surface normal).
        point: X (3,) [m], a point the plane passes through.

    Returns:
        ([a, b, c] = M x P normalised, d = -X . [a, b, c]).
    """
    abc = np.cross(major_axis, projection)
    abc = abc / np.linalg.norm(abc)
    return abc, float(-np.asarray(point) @ abc)


def surface_plane_intersection(patch: Patch, abc: np.ndarray, d: float, grid: int = 129) -> list[np.ndarray]:
    """Solve paper Eq. 27, f(u, v) = a x(u,v) + b y(u,v) + c z(u,v) + d = 0, on a parametric patch.

    The zero set is traced on a (grid x grid) parameter lattice and each point refined by Newton steps
    along grad f, so the result lies on the plane to ~1e-15 m.

    Returns:
        Polylines (K, 3) [m], chained across the patch's periodic seam.
    """
    (u0, u1), (v0, v1) = patch.domain
    u, v = np.linspace(u0, u1, grid), np.linspace(v0, v1, grid)
    uu, vv = np.meshgrid(u, v, indexing="xy")

    def f(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return patch.point(a, b) @ abc + d

    gen = contourpy.contour_generator(x=u, y=v, z=f(uu, vv), line_type=contourpy.LineType.Separate)
    pieces = []
    # contourpy types `lines` as the union over every line type; LineType.Separate gives a list of (n, 2).
    for line in cast(list[np.ndarray], gen.lines(0.0)):
        a, b = line[:, 0].copy(), line[:, 1].copy()
        for _ in range(4):
            e = 1e-7 * max(u1 - u0, v1 - v0)
            fa = (f(a + e, b) - f(a - e, b)) / (2 * e)
            fb = (f(a, b + e) - f(a, b - e)) / (2 * e)
            g2 = np.maximum(fa**2 + fb**2, 1e-300)
            r = f(a, b)
            a, b = np.clip(a - r * fa / g2, u0, u1), np.clip(b - r * fb / g2, v0, v1)
        p = patch.point(a, b)
        keep = np.r_[True, np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-12]
        if keep.sum() >= 2:
            pieces.append(p[keep])
    segments = [np.stack([p[:-1], p[1:]], axis=1) for p in pieces]
    return chain_segments(np.concatenate(segments), tol=1e-9) if segments else []


def _layup_faces_of(mandrel: MeshMandrel, patches: tuple[int, ...]) -> np.ndarray:
    """The layup triangles among ``patches`` (a mesh's patches are its triangles), without a set operation
    on 10^5 indices when they are the layup patches (`MeshMandrel.faces_of`)."""
    faces = mandrel.faces_of(patches)
    assert faces is not None
    return faces if faces is mandrel.layup_faces else np.intersect1d(faces, mandrel.layup_faces)


def plane_cut(mandrel: Mandrel, abc: np.ndarray, d: float, patches: tuple[int, ...]) -> list[np.ndarray]:
    """Cut the given patches of a mandrel with a plane: parametric patches by Eq. 27, meshes by trimesh."""
    if isinstance(mandrel, MeshMandrel):
        faces = _layup_faces_of(mandrel, patches)
        seg = trimesh.intersections.mesh_plane(mandrel.trimesh, abc, -d * abc, local_faces=faces)
        return chain_segments(seg, tol=1e-9) if len(seg) else []
    segs = []
    for k in patches:
        for line in surface_plane_intersection(mandrel.patches[k], abc, d):
            segs.append(np.stack([line[:-1], line[1:]], axis=1))
    return chain_segments(np.concatenate(segs), tol=1e-9) if segs else []


# ---------------------------------------------------------------------------------------------------------
# Marching on the surface
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Walk:
    """Result of `walk`: where each march ended.

    Attributes:
        end: End points (N, 3) [m].
        travelled: Distance along the surface (N,) [m].
        complete: True (N,) where the full length was walked before the boundary.
    """

    end: np.ndarray
    travelled: np.ndarray
    complete: np.ndarray


def _allowed_mask(mandrel: Mandrel, patches: tuple[int, ...]) -> np.ndarray:
    n = len(mandrel.trimesh.faces) if isinstance(mandrel, MeshMandrel) else len(mandrel.patches)
    mask = np.zeros(n, bool)
    mask[mandrel.faces_of(patches) if isinstance(mandrel, MeshMandrel) else list(patches)] = True
    return mask


def _valid_target(
    mandrel: Mandrel, target: np.ndarray, allowed: np.ndarray, patches: tuple[int, ...]
) -> tuple[np.ndarray, ...]:
    """Project targets onto the allowed patches; valid where the projection is along the normal, i.e. not
    clamped at the boundary of the allowed region (a concave crease into another patch is no stop)."""
    q = mandrel.query(target, signed=False, patches=patches)
    r = target - q.point
    rn = np.einsum("ij,ij->i", r, q.normal)
    tangential = np.linalg.norm(r - rn[:, None] * q.normal, axis=1)
    ok = allowed[q.patch] & (tangential <= 1e-12 + 0.5 * np.abs(rn))
    return ok, q.point, q.normal


def walk(
    mandrel: Mandrel,
    start: np.ndarray,
    direction: np.ndarray,
    length: float | np.ndarray,
    patches: tuple[int, ...],
    *,
    step: float,
) -> Walk:
    """March along the surface from ``start`` in ``direction`` within the plane they span with the normal.

    The plane through each start point containing ``direction`` and the surface normal is kept fixed, so
    the march follows a surface-plane intersection curve (the paper's offset curve when ``direction`` is
    e3: the plane is normal to the course tangent). It stops at ``length`` or at the boundary of the
    allowed patches, located by bisection to ~1e-9 of a step.

    Args:
        mandrel: The surface.
        start: Points on the surface (N, 3) [m].
        direction: Initial directions (N, 3), tangent to the surface.
        length: Distance to walk [m], scalar or (N,).
        patches: Patch (or, for a mesh, triangle) indices that may be walked on.
        step: Largest step [m].
    """
    allowed = _allowed_mask(mandrel, patches)
    q = np.array(start, float)
    n0 = mandrel.query(q, signed=False, patches=patches).normal
    plane_n = np.cross(n0, direction)
    plane_n /= np.maximum(np.linalg.norm(plane_n, axis=1, keepdims=True), 1e-300)
    t = np.cross(plane_n, n0)
    t *= np.sign(np.einsum("ij,ij->i", t, direction))[:, None]
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)
    total = np.broadcast_to(np.asarray(length, float), (len(q),)).copy()
    travelled = np.zeros(len(q))
    normal = n0.copy()

    def arc(a: np.ndarray, b: np.ndarray, na: np.ndarray, nb: np.ndarray) -> np.ndarray:
        # A chord lengthened to the arc of a circle turning the normal by the same angle.
        half = 0.5 * np.arccos(np.clip(np.einsum("ij,ij->i", na, nb), -1, 1))
        stretch = np.where(half > 1e-12, half / np.maximum(np.sin(half), 1e-300), 1.0)
        return np.linalg.norm(b - a, axis=1) * stretch

    active = total > 0
    complete = ~active
    for _ in range(100_000):
        if not active.any():
            break
        i = np.flatnonzero(active)
        h = np.minimum(step, total[i] - travelled[i])
        target = q[i] + h[:, None] * t[i]
        ok, cp, nn = _valid_target(mandrel, target, allowed, patches)
        for _ in range(2):  # back onto the cutting plane, then onto the surface again
            cp = cp - np.einsum("ij,ij->i", cp - q[i], plane_n[i])[:, None] * plane_n[i]
            qq = mandrel.query(cp, signed=False, patches=patches)
            cp, nn = qq.point, qq.normal
        # A step that gets nowhere (projected back at a concave corner) ends the walk too.
        ok &= np.linalg.norm(cp - q[i], axis=1) >= 0.5 * h
        good, bad = i[ok], i[~ok]
        travelled[good] += arc(q[good], cp[ok], normal[good], nn[ok])
        q[good], normal[good] = cp[ok], nn[ok]
        t_new = np.cross(plane_n[good], nn[ok])
        t_new *= np.sign(np.einsum("ij,ij->i", t_new, t[good]))[:, None]
        t[good] = t_new / np.maximum(np.linalg.norm(t_new, axis=1, keepdims=True), 1e-300)
        if len(bad):
            lo, hi = np.zeros(len(bad)), np.ones(len(bad))
            hb = h[~ok]
            for _ in range(26):  # to 2^-26 of a step (< 1 nm)
                mid = 0.5 * (lo + hi)
                okm, cpm, _ = _valid_target(mandrel, q[bad] + (mid * hb)[:, None] * t[bad], allowed, patches)
                okm &= np.linalg.norm(cpm - q[bad], axis=1) >= 0.5 * mid * hb
                lo, hi = np.where(okm, mid, lo), np.where(okm, hi, mid)
            _, cpb, nb = _valid_target(mandrel, q[bad] + (lo * hb)[:, None] * t[bad], allowed, patches)
            travelled[bad] += arc(q[bad], cpb, normal[bad], nb)
            q[bad] = cpb
            active[bad] = False
        done = good[travelled[good] >= total[good] - 1e-12]
        active[done] = False
        complete[done] = True
    return Walk(end=q, travelled=travelled, complete=complete)


# ---------------------------------------------------------------------------------------------------------
# Courses
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Course:
    points: np.ndarray
    frames: np.ndarray
    stage_angle: np.ndarray
    motion: int | np.ndarray
    nominal: np.ndarray
    #: A course that converges on its neighbours (`_geodesic_dome`): (rank, left, right), the neighbours as
    #: offsets from this course in laying order.
    converge: tuple[int, int, int] | None = None


def _resample(
    poly: np.ndarray, spacing: float, mandrel: Mandrel | None, patches: tuple[int, ...] | None = None
) -> np.ndarray:
    """Resample a polyline at equal arc length no longer than ``spacing``; project onto the surface."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    if s[-1] <= 0:
        return poly[:1]
    n = max(1, int(np.ceil(s[-1] / spacing - 1e-9)))
    si = np.linspace(0.0, s[-1], n + 1)
    out = np.column_stack([np.interp(si, s, poly[:, k]) for k in range(3)])
    if mandrel is not None and len(out) > 2:
        out[1:-1] = mandrel.query(out[1:-1], signed=False, patches=patches).point
    return out


def course_frames(points: np.ndarray, normals: np.ndarray, tangents: np.ndarray | None = None) -> np.ndarray:
    """Paper Eq. 28 frames (K, 3, 3) from points, normals and (optionally) tangents."""
    if tangents is None:
        tangents = np.gradient(points, axis=0) if len(points) > 1 else np.array([[1.0, 0.0, 0.0]])
    e2 = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    e1 = tangents - np.einsum("ij,ij->i", tangents, e2)[:, None] * e2
    e1 /= np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
    e3 = np.cross(e2, e1)
    return np.stack([e1, e2, e3], axis=2)


def _project_tangent(v: np.ndarray, normals: np.ndarray) -> np.ndarray:
    t = v - np.einsum("ij,ij->i", v, normals)[:, None] * normals
    return t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)


def _make_course(
    mandrel: Mandrel, pts: np.ndarray, direction: np.ndarray, stage: float, patches: tuple[int, ...]
) -> _Course:
    n = mandrel.query(pts, signed=False, patches=patches).normal
    fr = course_frames(pts, n)
    nominal = _project_tangent(np.broadcast_to(direction, pts.shape), n)
    return _Course(pts, fr, np.full(len(pts), stage), Motion.ARM, nominal)


def _parallel(
    mandrel: Mandrel, layup: Layup, angle: float, patches: tuple[int, ...], shift: float = 0.0
) -> list[_Course]:
    """Parallel courses at ``angle`` about z: initial plane cut, then offsets along the surface; ``shift``
    [m] moves the first course along its offset direction (the ply's course stagger)."""
    w, spacing = layup.course_width, layup.point_spacing
    step = layup.step or w / 4
    d = np.array([np.cos(angle), np.sin(angle), 0.0])
    z = np.array([0.0, 0.0, 1.0])
    e3 = np.cross(z, d)  # the offset direction of a course along d on a surface facing +z
    if isinstance(mandrel, MeshMandrel):
        faces = _layup_faces_of(mandrel, patches)
        verts = mandrel.trimesh.vertices[np.unique(mandrel.trimesh.faces[faces])]
        centroid = mandrel.trimesh.triangles_center[faces].mean(axis=0)
    else:
        verts = np.concatenate(
            [
                mandrel.patches[k]
                .point(
                    *np.meshgrid(
                        np.linspace(*mandrel.patches[k].domain[0], 65), np.linspace(*mandrel.patches[k].domain[1], 65)
                    )
                )
                .reshape(-1, 3)
                for k in patches
            ]
        )
        centroid = verts.mean(axis=0)
    diag = float(np.linalg.norm(verts.max(axis=0) - verts.min(axis=0)))
    if layup.start == "edge" and np.ptp(verts @ e3) > w:
        x0 = centroid + ((verts @ e3).min() + w / 2 - centroid @ e3) * e3
        sides: tuple[float, ...] = (1.0,)
    elif layup.start == "edge":  # narrower than one course: a single course through the middle
        x0 = centroid + (0.5 * ((verts @ e3).min() + (verts @ e3).max()) - centroid @ e3) * e3
        sides = (1.0,)
    else:
        x0 = centroid
        sides = (-1.0, 1.0)
    x0 = x0 + shift * e3
    abc, dd = cutting_plane(d, z, x0)  # paper Eq. 26 with M = d, P = the platform normal

    def cut(level: float) -> list[np.ndarray]:
        pieces = _orient_all(plane_cut(mandrel, abc, dd - level * w * float(abc @ e3), patches), d)
        return [_resample(c, spacing, mandrel, patches) for c in pieces if len(c) > 1]

    lo, hi = float((verts @ e3).min()), float((verts @ e3).max())
    first = cut(0.0)
    levels: dict[float, list[np.ndarray]] = {0.0: first}
    for side in sides:
        current, k = first, 0
        while k < 10_000:
            k += 1
            # Every point of every course of this level walks one course width along its e3 (one batch).
            runs, tangents = [], []
            if current:
                frames = [course_frames(c, mandrel.query(c, signed=False, patches=patches).normal) for c in current]
                fr = np.concatenate(frames)
                off = walk(mandrel, np.concatenate(current), side * fr[:, :, 2], w, patches, step=step)
                cuts = np.cumsum([len(c) for c in current])[:-1]
                for end, done, e1 in zip(
                    np.split(off.end, cuts), np.split(off.complete, cuts), np.split(fr[:, :, 0], cuts), strict=True
                ):
                    runs += _split_runs(end, done)
                    tangents += _split_runs(e1, done)
            runs = _extend(mandrel, runs, tangents, patches, step=step, diag=diag)
            current = [_resample(c, spacing, mandrel, patches) for c in _merge_runs(runs, d, spacing)]
            current = [c for c in current if len(c) >= 2]
            # Parts of the surface the offsets cannot reach (an island beyond a dropped region) are seeded
            # from the plane cut at this level's flat offset, where no offset course runs within w / 2.
            plane = x0 @ e3 + side * k * w
            if lo - w / 2 < plane < hi + w / 2:
                current += _uncovered_pieces(cut(side * k), current, 0.5 * w)
            elif not current:
                break
            if current:
                levels[side * k] = current
    courses = []
    for key in sorted(levels):
        for c in sorted(levels[key], key=lambda c: float(c[0] @ d)):
            courses.append(_make_course(mandrel, c, d, -angle, patches))
    return courses


def _uncovered_pieces(pieces: list[np.ndarray], courses: list[np.ndarray], radius: float) -> list[np.ndarray]:
    """Runs of the pieces' points farther than ``radius`` from every course point."""
    if not courses:
        return [p for p in pieces if len(p) >= 2]
    tree = cKDTree(np.concatenate(courses))
    out = []
    for p in pieces:
        far = np.asarray(tree.query(p, k=1)[0]) > radius
        out += [r for r in _split_runs(p, far) if len(r) >= 2]
    return out


def _orient_all(polys: list[np.ndarray], d: np.ndarray) -> list[np.ndarray]:
    return [p if (p[-1] - p[0]) @ d >= 0 else p[::-1] for p in polys]


def _split_runs(points: np.ndarray, keep: np.ndarray) -> list[np.ndarray]:
    """Contiguous runs of kept points."""
    idx = np.flatnonzero(keep)
    if len(idx) == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1) + 1
    return [points[r] for r in np.split(idx, breaks)]


def _extend(
    mandrel: Mandrel,
    runs: list[np.ndarray],
    tangents: list[np.ndarray],
    patches: tuple[int, ...],
    *,
    step: float,
    diag: float,
) -> list[np.ndarray]:
    """Extrapolate courses that stop short to the boundary, along their end tangents (paper section 5)."""
    if not runs:
        return []
    ends = np.concatenate([[r[0], r[-1]] for r in runs])
    directions = np.concatenate([[-t[0], t[-1]] for t in tangents])
    n = mandrel.query(ends, signed=False, patches=patches).normal
    out = walk(mandrel, ends, _project_tangent(directions, n), diag, patches, step=step)
    extended = []
    for k, r in enumerate(runs):
        head = out.end[2 * k][None] if out.travelled[2 * k] > 1e-9 else np.zeros((0, 3))
        tail = out.end[2 * k + 1][None] if out.travelled[2 * k + 1] > 1e-9 else np.zeros((0, 3))
        extended.append(np.concatenate([head, r, tail]))
    return extended


def _merge_runs(runs: list[np.ndarray], d: np.ndarray, spacing: float) -> list[np.ndarray]:
    """Merge runs of one offset level whose extents along ``d`` overlap (they were extended into each
    other); each merged course keeps the points of its widest run."""
    runs = sorted(_orient_all(runs, d), key=lambda r: float(r[0] @ d))
    merged: list[np.ndarray] = []
    for r in runs:
        if merged and r[0] @ d <= merged[-1][-1] @ d + 0.5 * spacing:
            prev = merged[-1]
            if r[-1] @ d > prev[-1] @ d:
                tail = r[r @ d > prev[-1] @ d + 1e-9]
                merged[-1] = np.concatenate([prev, tail])
        else:
            merged.append(r)
    return merged


def _circle_course(patch: Patch, u: float, spacing: float, radius_of_circle: float) -> _Course:
    """A full stage turn at parameter u of a revolution patch (azimuth v from 0 to 2 pi)."""
    n = max(16, int(np.ceil(2 * np.pi * radius_of_circle / spacing)))
    phi = np.linspace(0.0, 2 * np.pi, n + 1)
    uu = np.full_like(phi, u)
    pts = patch.point(uu, phi)
    nrm = patch.normal(uu, phi)
    e_phi = np.column_stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)])
    fr = course_frames(pts, nrm, e_phi)
    return _Course(pts, fr, -phi, Motion.STAGE, fr[:, :, 0])


def _bowl(bowl: Bowl, layup: Layup, pattern: str) -> list[tuple[int, _Course]]:
    """Bowl: the flange courses, then the dome (paper cases one and two)."""
    w, spacing, r = layup.course_width, layup.point_spacing, bowl.radius
    dome, flange = bowl.surface("dome"), bowl.surface("flange")
    i_flange = bowl.patch_names.index("flange")
    out: list[tuple[int, _Course]] = []
    for ply, angle in enumerate(layup.plies):
        region = layup.rules[ply].region
        flange_ok, dome_ok = region in ("all", "flange"), region in ("all", "dome")
        if pattern == "geodesic":
            # The dome first: its last course ends high up near the pole, and the move from there to the
            # flange's rim stays clear of the mandrel (from the flange's inner end to the dome's foot, the
            # head's fork swept through the flange).
            rule = layup.rules[ply]
            azimuth = layup.work_azimuth if rule.work_azimuth is None else rule.work_azimuth
            ply_layup = replace(layup, plies=(angle,), rules=(rule,), work_azimuth=azimuth)
            if dome_ok:
                out += [(ply, c) for c in _geodesic_dome(bowl, ply_layup, angle)]
            if flange_ok:
                out += [(ply, c) for c in _radial_flange(bowl, ply_layup, angle)]
            continue
        if not flange_ok:
            pass
        elif pattern == "meridian":
            out += [(ply, c) for c in _parallel(bowl, layup, angle, (i_flange,))]
        elif pattern == "hoop":
            n = max(1, int(np.ceil(bowl.flange_width / w - 1e-9)))
            for k in range(n):
                rho = max(bowl.outer_radius - (k + 0.5) * w, min(r + 0.5 * w, bowl.outer_radius))
                out.append((ply, _circle_course(flange, rho, spacing, rho)))
        else:  # helical: one flange spiral, then one dome spiral
            out.append((ply, _spiral(flange, bowl.outer_radius - w / 2, r + w / 2, -w, spacing)))
        if not dome_ok:
            continue
        if pattern in ("meridian", "hoop"):
            # The meridian is the dome's cut by the plane through its axis (Eq. 26 with M = z, P = x); on
            # the sphere its arc length is R theta, so the meridian points are one course width apart.
            n = max(1, int(np.ceil((np.pi / 2) * r / w - 1e-9)))
            thetas = np.pi / 2 - (np.arange(n) + 0.5) * w / r
            thetas[-1] = max(thetas[-1], 0.5 * w / r)  # the last circle's band reaches the pole
            for theta in thetas:
                out.append((ply, _circle_course(dome, theta, spacing, r * np.sin(theta))))
        else:
            out.append((ply, _spiral(dome, np.pi / 2 - w / (2 * r), w / (2 * r), -w / r, spacing)))
    return out


def corner_band(bowl: Bowl, overtravel: float, roller_radius: float = ROLLER_RADIUS) -> tuple[float, float]:
    """The ring about the chuck axis [m] (inner, outer radius in the mandrel's x-y) around the bowl's
    flange-dome corner where the compaction roller cannot lay: ``Layup.corner_clearance``.

    The flange meets the dome square. A roller of radius r on the flange at a distance rho from the axis
    clears the sphere of radius R while its axis stays R + r from the sphere's centre: rho >= sqrt((R + r)^2
    - r^2). On the dome at polar angle theta it clears the flange plane while its axis stays r above it:
    cos(theta) >= r / (R + r). The roller also runs ``overtravel`` past each cut (and before each add),
    along the flange's radius and the dome's meridian, so the ply's edges sit that much further out: at
    sqrt((R + r)^2 - r^2) + overtravel on the flange and at R sin(theta_max - overtravel / R) on the dome.

    Returns:
        (inner, outer) radii [m]: the ring left out of every ply.
    """
    r, rho = bowl.radius, roller_radius
    outer = float(np.sqrt((r + rho) ** 2 - rho**2) + overtravel)
    theta = float(np.arccos(rho / (r + rho))) - overtravel / r
    inner = float(r * np.sin(max(theta, 0.0)))
    return inner, min(outer, bowl.outer_radius)


def meridian_width(radius: float, layup: Layup) -> float:
    """Width [m] of the central tows a meridian (a great circle) of a sphere of ``radius`` lays.

    Tow edges run parallel to the course: an edge at geodesic offset o from a great circle is a small
    circle of geodesic radius R / tan(o / R), and the rigid roller line seated at the course centre stands
    sqrt(R^2 + o^2) - R off the sphere at o. With ``layup.drop_tows`` the tow planner drops the tows whose
    outer edge exceeds either limit (``min_steering_radius``, ``roller_compliance``), so the laid width is
    that of the central fed tows within both; without it every fed tow is laid.

    Returns:
        The laid width [m]; 0 when not even the central tow passes.
    """
    active = layup.rules[0].active_tows if layup.rules and layup.rules[0].active_tows is not None else layup.tows
    # The fed tows, centred on the course: the outer edge of tow j of a is at |j + 1/2 - a/2| w + w/2.
    edge = (np.abs(np.arange(active) + 0.5 - 0.5 * active) + 0.5) * layup.tow_width
    fed = np.ones(active, bool)
    if layup.drop_tows:
        steer = radius / np.tan(np.minimum(edge / radius, np.pi / 2 - 1e-12)) >= layup.min_steering_radius * (1 - 1e-12)
        roller = np.sqrt(radius**2 + edge**2) - radius <= layup.roller_compliance * (1 + 1e-12)
        fed &= steer & roller
    return float(fed.sum() * layup.tow_width)


#: Largest odd factor of the geodesic dome's course count (`course_count`).
MAX_ODD_FACTOR = 15


def course_count(least: float) -> int:
    """The number of geodesic dome courses: the smallest m 2^k >= ``least`` with m odd and at most
    `MAX_ODD_FACTOR` (at most 1/8 more than ``least``).

    Course i of rank v (`_rank`) is cut between its nearest courses of higher rank, 2^v courses away on
    either side, when n is a multiple of 2^(v + 1). Past the largest such power, the last of the m courses of
    the highest ranks has its neighbours at different distances (with n = 99, course 98 lies 2 courses from
    course 96 and 1 from course 0) and laps the nearer one by most of its width before it is cut. With m
    at most 15 those courses stand 2 pi R sin(theta) / m apart at polar angle theta: 7.6 mm only within
    9 deg of the pole of a 50 mm dome, inside any polar opening.
    """
    n = max(1, int(np.ceil(least - 1e-9)))
    while n // (n & -n) > MAX_ODD_FACTOR:  # n // (n & -n): the odd part of n
        n += 1
    return n


def _rank(i: int, n: int) -> int:
    """Convergence rank of course i of n around a dome: its 2-adic valuation (course 0: the highest)."""
    if i == 0:
        return CONVERGE_TOP
    return (i & -i).bit_length() - 1


#: Rank of the one dome course that is never cut (it runs over the pole).
CONVERGE_TOP = 1_000_000


def _geodesic_dome(bowl: Bowl, layup: Layup, angle: float) -> list[_Course]:
    """The dome as meridian courses from the flange seam to the pole, petal-like (pattern "geodesic").

    A meridian is a great circle, a geodesic: its centreline does not steer. The stage indexes the mandrel
    by one course pitch between courses (each course laid at the stage's +x, Motion.ARM), the pitch the
    laid width of a meridian (`meridian_width`), so n = ceil(2 pi R / width) courses abut at the seam;
    each is laid at the stage azimuth ``layup.work_azimuth``.
    Towards the pole neighbouring courses converge, their spacing R sin(theta) 2 pi / n at polar angle
    theta: course i of rank v (the 2-adic valuation of i) is cut, by the tow planner
    (`cell.layup.tows.convergence_cuts`), where it would overlap its two nearest courses of higher rank by
    more than the ply's coverage rule; course 0 never is, and runs half its width on past the pole so that
    its end covers the pole.
    """
    r, spacing = bowl.radius, layup.point_spacing
    width = meridian_width(r, layup)
    if width <= 0:
        return []
    n = course_count(2 * np.pi * r / width)
    ranks = [_rank(i, n) for i in range(n)]
    centre = bowl.centre
    # The seam is a concave corner (the flange meets the dome square): at the seam a tow's edges, offset
    # along the surface, are nearer the flange than the sphere. The courses start where the sphere is the
    # nearer by a factor of two, (W/2)^2 / R up the dome (0.05 mm for one 1/8 in tow at R = 50 mm).
    start = np.pi / 2 - max(1e-5, (0.5 * width) ** 2 / r) / r
    out = []
    for i in range(n):
        phi = angle + 2 * np.pi * i / n
        end = -0.5 * width / r if i == 0 else 0.0
        m = max(2, int(np.ceil((start - end) * r / spacing - 1e-9)))
        theta = np.linspace(start, end, m + 1)
        nrm = np.column_stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
        pts = centre + r * nrm
        tangent = np.column_stack([-np.cos(theta) * np.cos(phi), -np.cos(theta) * np.sin(phi), np.sin(theta)])
        fr = course_frames(pts, nrm, tangent)
        # The nearest courses of higher rank on either side (course 0 closes the circle).
        left = next((j for j in range(i - 1, -1, -1) if ranks[j] > ranks[i]), 0)
        right = next((j for j in range(i + 1, n) if ranks[j] > ranks[i]), n)
        converge = None if i == 0 else (ranks[i], left - i, (right % n) - i)
        out.append(_Course(pts, fr, np.full(m + 1, layup.work_azimuth - phi), Motion.ARM, fr[:, :, 0], converge))
    return out


def _radial_flange(bowl: Bowl, layup: Layup, angle: float) -> list[_Course]:
    """The flange as radial courses from the rim to the seam, the dome's meridians continued (pattern
    "geodesic").

    A radius of the flat flange is a geodesic, laid at the stage's +x (Motion.ARM) like the dome's
    meridians; n = ceil(2 pi R / W) of them abut at the seam. Outwards they diverge, R_o / R times as far apart at the
    rim as at the seam, so 2^L - 1 more lie between each two of them (2^L >= R_o / R), from the rim
    inwards: the tow planner cuts each where its neighbours of higher rank converge on it, as on the dome
    (`cell.layup.tows.convergence_cuts`). Each course is one course width wide (every fed tow: a flat
    radius does not steer, nor does the roller stand off it).
    """
    w, spacing = layup.course_width, layup.point_spacing
    n = max(1, int(np.ceil(2 * np.pi * bowl.radius / w - 1e-9)))  # abutting at the seam
    levels = max(0, int(np.ceil(np.log2(bowl.outer_radius / bowl.radius) - 1e-9)))
    m = n * 2**levels
    top = bowl.thickness
    k_pts = max(2, int(np.ceil(bowl.flange_width / spacing - 1e-9)))
    # They end 0.01 mm short of the seam: on the seam the surface's normal is the dome's, square to the
    # flange (beside it the flange's plane is the nearer surface, unlike beside the dome's courses).
    rho = np.linspace(bowl.outer_radius, bowl.radius + 1e-5, k_pts + 1)
    out = []
    for k in range(m):
        phi = angle + 2 * np.pi * k / m
        c, si = np.cos(phi), np.sin(phi)
        pts = np.column_stack([rho * c, rho * si, np.full_like(rho, top)])
        nrm = np.tile([0.0, 0.0, 1.0], (len(rho), 1))
        fr = course_frames(pts, nrm, np.tile([-c, -si, 0.0], (len(rho), 1)))
        v = (k & -k).bit_length() - 1 if k else levels
        converge = None
        if v < levels:  # a course between two of higher rank, 2^v positions away on either side
            converge = (v, -(2**v), (k + 2**v) % m - k)
        out.append(_Course(pts, fr, np.full(len(rho), layup.work_azimuth - phi), Motion.ARM, fr[:, :, 0], converge))
    return out


def _spiral(patch: Patch, u_start: float, u_end: float, du_per_turn: float, spacing: float) -> _Course:
    """A spiral on a revolution patch with a closing hoop at each end (Motion.BOTH).

    One full turn at ``u_start``, then u moves by ``du_per_turn`` per stage turn to ``u_end``, then one full
    turn there: without the hoops the spiral would leave half a course width bare at each end.
    """
    turns = max(0.0, (u_end - u_start) / du_per_turn)
    total = 2 * np.pi * (turns + 2)
    ends = patch.point(np.array([u_start, u_end]), np.zeros(2))
    radius = float(np.max(np.linalg.norm(ends[:, :2], axis=1)))
    n = max(64, int(np.ceil(total * radius / spacing * 4)))
    phi = np.linspace(0.0, total, n + 1)

    def u_of(phi: np.ndarray) -> np.ndarray:
        return u_start + du_per_turn * np.clip(phi / (2 * np.pi) - 1, 0, turns)

    pts = patch.point(u_of(phi), phi)
    # Resample to equal arc length: the spiral's radius changes as it goes.
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    m = max(32, int(np.ceil(s[-1] / spacing)))
    phi = np.interp(np.linspace(0, s[-1], m + 1), s, phi)
    u = u_of(phi)
    pts, nrm = patch.point(u, phi), patch.normal(u, phi)
    fr = course_frames(pts, nrm, np.gradient(pts, axis=0))
    hoop = _project_tangent(np.column_stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)]), nrm)
    return _Course(pts, fr, -phi, Motion.BOTH, hoop)


def _y_wrap(y: YShape, layup: Layup) -> list[tuple[int, _Course]]:
    """Y-shape: wrap A->B, B->C, C->A without cutting (paper case three).

    On each branch the tow winds from the free end to the node (or back) as hoops around the branch with
    a helix between them whose turns are one course width apart along e3; it crosses the node over the
    top from one branch's crease to the next. The wrap of one pair ends at the free end of the second
    branch, where the next pair's wrap starts with a hoop of its own: the whole cycle is one continuous tow.
    """
    w, spacing, r = layup.course_width, layup.point_spacing, y.branch_radius
    circ = 2 * np.pi * r
    if w >= circ:
        raise ConfigError(None, "layup.course_width", w, f"< the branch circumference {circ} m")
    pitch = w * circ / np.sqrt(circ**2 - w**2)  # turns one course width apart perpendicular to the fibre
    s_in, s_out = y.s0 + w / 2, y.branch_length - w / 2
    turns = max(0.0, (s_out - s_in) / pitch)
    psi_a = np.mod(-2 * np.pi * turns, 2 * np.pi)  # start phase so the inward helix ends at the top
    names = list("ABC")
    per_turn = max(16, int(np.ceil(circ / spacing)))

    def branch(k: str, s: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, ...]:
        pa = y.surface(f"branch_{k}")
        pts, nrm = pa.point(s, psi), pa.normal(s, psi)
        hoop = np.cross(y.axis(k), nrm)  # d/dpsi direction: psi increases toward the next branch
        return pts, nrm, hoop

    def sweep(psi0: float, psi1: float, s0: float, s1: float) -> tuple[np.ndarray, np.ndarray]:
        n = max(2, int(np.ceil(abs(psi1 - psi0) / (2 * np.pi) * per_turn)) + 1)
        psi = np.linspace(psi0, psi1, n)
        return np.linspace(s0, s1, n), psi

    out: list[tuple[int, _Course]] = []
    for cycle in range(layup.cycles):
        for i in range(3):
            src, dst = names[i], names[(i + 1) % 3]
            stage_src = -2 * np.pi * (3 * cycle + i) / 3  # turns the branch being wrapped to the stage's +x
            stage_dst = stage_src - 2 * np.pi / 3
            pieces: list[tuple[np.ndarray, ...]] = []

            def on(k: str, stage: float, s: np.ndarray, psi: np.ndarray) -> None:
                pts, nrm, hoop = branch(k, s, psi)
                pieces.append((pts, nrm, hoop, np.full(len(pts), stage), np.full(len(pts), Motion.ARM)))

            # Each wrap is one layer over its two branches, so each starts with its own hoop at the free end
            # (right after the previous wrap's closing hoop on the same branch: the tow runs on).
            on(src, stage_src, *sweep(psi_a, psi_a + 2 * np.pi, s_out, s_out))
            on(src, stage_src, *sweep(psi_a, psi_a + 2 * np.pi * turns, s_out, s_in))  # helix toward the node
            on(src, stage_src, *sweep(0.0, 2 * np.pi, s_in, s_in))  # hoop at the node, ending at the top
            bp, bn, bs = _bridge(y, src, dst, s_in, spacing=spacing, stage0=stage_src)
            pieces.append((bp, bn, np.full((len(bp), 3), np.nan), bs, np.full(len(bp), Motion.BOTH)))
            on(dst, stage_dst, *sweep(0.0, 2 * np.pi, s_in, s_in))  # hoop at the node on the next branch
            on(dst, stage_dst, *sweep(0.0, 2 * np.pi * turns, s_in, s_out))  # helix to its free end
            end_psi = 2 * np.pi * turns
            # The end hoop runs on until the phase where the next wrap's inward helix starts.
            delta = np.mod(psi_a - end_psi, 2 * np.pi)
            on(dst, stage_dst, *sweep(end_psi, end_psi + 2 * np.pi + delta, s_out, s_out))
            keep = [
                np.r_[j == 0 or np.linalg.norm(pc[0][0] - pieces[j - 1][0][-1]) > 1e-12, np.ones(len(pc[0]) - 1, bool)]
                for j, pc in enumerate(pieces)
            ]
            pts, nrm, nom, stage, motion = (
                np.concatenate([pc[k][m] for pc, m in zip(pieces, keep, strict=True)]) for k in range(5)
            )
            fr = course_frames(pts, nrm)
            out.append((3 * cycle + i, _Course(pts, fr, stage, motion, nom)))
    return out


def _bridge(
    y: YShape, src: str, dst: str, s_in: float, *, spacing: float, stage0: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Transition over the node from the top of one branch's node hoop to the next branch's.

    It is the horizontal circle of radius ``s_in`` about the stage axis through both tops, projected onto
    the layup surface: tangent to both hoops, and laid by turning the stage by 120 deg while the roller
    stays near one place.
    """
    a0 = float(np.arctan2(*y.axis(src)[1::-1]))
    a1 = a0 + 2 * np.pi / 3
    n = max(8, int(np.ceil(s_in * (a1 - a0) / spacing)))
    phi = np.linspace(a0, a1, n + 1)
    ring = y.node + np.column_stack([s_in * np.cos(phi), s_in * np.sin(phi), np.full_like(phi, y.branch_radius)])
    q = y.query(ring, signed=False)
    stage = stage0 - (phi - a0)
    return q.point, q.normal, stage


# ---------------------------------------------------------------------------------------------------------
# Y-shape "top": along the branch tops and over the node, pressed from above
# ---------------------------------------------------------------------------------------------------------


#: Largest turn of the tool's orientation in the world between neighbouring points of a Y "top" course over
#: the node [rad]; the decomposition takes a joint step over 15 deg for a branch flip.
_MAX_TURN = float(np.radians(2.5))


def _roller_fits(
    mandrel: Mandrel, points: np.ndarray, frames: np.ndarray, width: float, radius: float = ROLLER_RADIUS
) -> np.ndarray:
    """True (N,) where the roller touching the surface at a point stays out of the mandrel.

    The roller is a solid cylinder of ``radius`` and ``width`` [m] whose axis is along e3 and whose contact
    line runs through the point along e3 (its centre at point + radius e2). It is sampled on its axis and
    at the corners of the 36-gon circumscribing its rim in five planes across its width: that finds any cut
    by a flat face, and can miss one of up to (radius tan 5 deg)^2 / (2 R) by a convex face of radius R
    (0.03 mm for the 15 mm roller on the default Y's ball).
    """
    phi = np.linspace(0.0, 2 * np.pi, 36, endpoint=False)
    rim = radius / np.cos(np.pi / 36)
    u = np.linspace(-width / 2, width / 2, 5)
    ff, uu = (g.ravel() for g in np.meshgrid(phi, u, indexing="ij"))
    # (e1, e2, e3) components: the contact line is phi = 0 (exactly on the surface, not at the vertex radius).
    local = np.vstack(
        [
            np.column_stack(
                [np.where(ff == 0, 0.0, rim * np.sin(ff)), radius - np.where(ff == 0, radius, rim * np.cos(ff)), uu]
            ),
            np.column_stack([np.zeros_like(u), np.full_like(u, radius), u]),
        ]
    )
    world = points[:, None, :] + np.einsum("nij,sj->nsi", frames, local)
    return mandrel.clearance(world.reshape(-1, 3)).reshape(len(points), -1).min(axis=1) >= -1e-9


def _fitting_run(
    ok: Callable[[np.ndarray], np.ndarray], t0: float, t1: float, step: float, keep: float
) -> tuple[float, float] | None:
    """The interval of t in [t0, t1] around ``keep`` on which ``ok(t)`` holds (None if it fails there).

    ``ok`` is sampled every ``step`` (a failure shorter than that is not seen); the ends are then located
    by three rounds of 16-fold sectioning, to 16^-3 (2.4e-4) of a step.
    """
    t = np.linspace(t0, t1, max(2, int(np.ceil((t1 - t0) / step)) + 1))
    good = ok(t)
    i = int(np.argmin(np.abs(t - keep)))
    if not good[i]:
        return None
    bad = np.flatnonzero(~good)
    lo, hi = bad[bad < i].max(initial=-1) + 1, bad[bad > i].min(initial=len(t)) - 1

    def refine(inside: float, outside: float) -> float:
        for _ in range(3):
            probe = np.linspace(inside, outside, 17)
            fails = np.flatnonzero(~ok(probe[1:-1]))
            first = int(fails[0]) + 1 if len(fails) else 16
            inside, outside = probe[first - 1], probe[first]
        return float(inside)

    start = refine(t[lo], t[lo - 1]) if lo > 0 else float(t[lo])
    end = refine(t[hi], t[hi + 1]) if hi < len(t) - 1 else float(t[hi])
    return start, end


def _y_top(y: YShape, layup: Layup) -> list[tuple[int, _Course]]:
    """Y-shape: A->B, B->C, C->A along the tops of the branches and over the node (pattern "top").

    The tow of a pair runs along the top line of its first branch (psi = 0 on the branch cylinder, the
    normal +z) from the free end towards the node, over the node's upper surface on the great circle
    through the two branches' top crease points (a geodesic of the ball), and out along the top of the
    second branch to its free end. Neighbouring lanes are the paper's offsets by one course width along
    e3, exact here: psi -/+ k w / r on a cylinder (its cut normal to the course is a circle) and the small
    circle k w / node_radius from the great circle on the ball. Points where the normal leans more than
    ``layup.max_tilt`` from +z, or where the roller would cut into the mandrel, are dropped.

    The creases between the branches and the ball are concave edges where the surface normal jumps by
    arccos(r / node_radius) (44 deg for the default Y, at least 30 deg for any Y): no roller stays normal
    to the surface across one, and near one it cuts into the other face. The tow of each lane is laid
    as three courses, branch - node - branch, each ending where the roller (`ROLLER_RADIUS`) just clears
    the other face; the roller lifts over the crease and comes down on the other side without a cut.
    A lane that reaches neither branch is not laid (it would be a short tow of its own, cut at both
    ends), nor is a node lane more than half a course width beyond the pole: there the ball faces away
    from both branches of the pair. Lanes run in increasing k, from the inside of the turn (the crotch)
    to its outside, so that a pair's last lane ends on its second branch where the next pair's first
    lane starts when both reach the free end.

    Stage: the branch being laid points along the stage's +x (stage angle -azimuth, minus 2 pi per
    cycle, as for "wrap", Motion.ARM); over the node the stage turns on by -120 deg in proportion to the
    angle along the great circle between the two crease tops (Motion.BOTH), and the points are closer
    together there so that the tool's orientation in the world turns by at most `_MAX_TURN` between them.
    """
    w, spacing = layup.course_width, layup.point_spacing
    r, rn, length, n_ctr = y.branch_radius, y.node_radius, y.branch_length, y.node
    z = np.array([0.0, 0.0, 1.0])
    names = list("ABC")

    def admissible(pts: np.ndarray, fr: np.ndarray) -> np.ndarray:
        on = np.abs(y.query(pts).distance) < 1e-9  # not inside another branch (a hole of the ball)
        tilt_ok = fr[:, 2, 1] >= np.cos(layup.max_tilt) - 1e-12
        ok = on & tilt_ok
        if ok.any():
            ok[ok] = _roller_fits(y, pts[ok], fr[ok], w)
        return ok

    def branch_lane(k: str, psi: float, outward: bool) -> Callable[[np.ndarray], tuple[np.ndarray, ...]]:
        pa, a = y.surface(f"branch_{k}"), y.axis(k)

        def at(s: np.ndarray) -> tuple[np.ndarray, ...]:
            pts, nrm = pa.point(s, np.full_like(s, psi)), pa.normal(s, np.full_like(s, psi))
            return pts, course_frames(pts, nrm, np.broadcast_to(a if outward else -a, nrm.shape))

        return at

    def node_lane(
        src: str, dst: str, delta: float
    ) -> tuple[Callable[[np.ndarray], tuple[np.ndarray, ...]], float, float]:
        d_s = (y.s0 * y.axis(src) + r * z) / rn
        d_d = (y.s0 * y.axis(dst) + r * z) / rn
        u = d_d - (d_s @ d_d) * d_s
        u /= np.linalg.norm(u)
        g = np.cross(d_s, u)  # e3 of the great circle: the offset direction

        def at(theta: np.ndarray) -> tuple[np.ndarray, ...]:
            c = np.cos(theta)[:, None] * d_s + np.sin(theta)[:, None] * u
            dc = -np.sin(theta)[:, None] * d_s + np.cos(theta)[:, None] * u
            nrm = np.cos(delta) * c + np.sin(delta) * g
            pts = n_ctr + rn * nrm
            return pts, course_frames(pts, nrm, dc)

        big = float(np.arccos(np.clip(d_s @ d_d, -1, 1)))
        c_mid = np.cos(big / 2) * d_s + np.sin(big / 2) * u
        # How far the lane lies beyond the pole (+z), seen from the great circle's middle [rad].
        pole = float(np.arctan2(z @ g, z @ c_mid))
        past_pole = (delta - pole) * np.sign(pole)
        return at, big, past_pole

    def piece(at: Callable, run: tuple[float, float] | None, rate: float, reverse: bool) -> tuple | None:
        if run is None or rate * (run[1] - run[0]) < 1e-9:
            return None
        t = np.linspace(*run, max(1, int(np.ceil(rate * (run[1] - run[0]) / spacing - 1e-9))) + 1)
        t = t[::-1] if reverse else t
        pts, fr = at(t)
        return t, pts, fr

    def ok_of(at: Callable) -> Callable[[np.ndarray], np.ndarray]:
        return lambda t: admissible(*at(t))

    def branch_course(key: str, stage: float, psi: float, *, outward: bool) -> _Course | None:
        if abs(psi) > layup.max_tilt:  # the whole lane leans too far
            return None
        at = branch_lane(key, psi, outward)
        pc = piece(at, _fitting_run(ok_of(at), y.s0, length, spacing / 2, length), 1.0, reverse=not outward)
        if pc is None:
            return None
        nominal = np.tile(y.axis(key) * (1.0 if outward else -1.0), (len(pc[1]), 1))
        return _Course(pc[1], pc[2], np.full(len(pc[1]), stage), Motion.ARM, nominal)

    def node_course(src: str, dst: str, stage_src: float, turn: float, delta: float) -> _Course | None:
        if abs(delta) >= np.pi / 2:  # the offset circles shrink to a point 90 deg from the great circle
            return None
        at, big, past_pole = node_lane(src, dst, delta)
        if past_pole > w / (2 * rn):
            return None
        rate = rn * np.cos(delta)  # arc length per radian of the small circle
        run = _fitting_run(ok_of(at), -0.5 * big, 1.5 * big, spacing / (2 * rate), 0.5 * big)
        if run is None or rate * (run[1] - run[0]) < 1e-9:
            return None
        # Points no farther apart than the spacing nor than _MAX_TURN of the tool's orientation in the world
        # (the mandrel frame turned by the stage), which can turn fast here while the roller hardly moves.
        fine = np.linspace(*run, 257)
        _, fr = at(fine)

        # The stage turns with the angle along the great circle, holding still where a lane runs on past it.
        def stage(t: np.ndarray) -> np.ndarray:
            return stage_src + turn * np.clip(t / big, 0.0, 1.0)

        world = np.einsum("nij,njk->nik", se3.rz(stage(fine)), fr)
        rel = np.einsum("nji,njk->nik", world[:-1], world[1:])
        angle = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1))
        measure = np.r_[0.0, np.cumsum(rate * np.diff(fine) / spacing + angle / _MAX_TURN)]
        n = max(1, int(np.ceil(measure[-1] - 1e-9)))
        t = np.interp(np.linspace(0, measure[-1], n + 1), measure, fine)
        pts, fr = at(t)
        return _Course(pts, fr, stage(t), Motion.BOTH, np.full(pts.shape, np.nan))

    # Lanes beyond these lean more than 180 deg on a branch or 90 deg from the great circle on the ball.
    lanes = int(np.ceil(np.pi * max(r, rn / 2) / w))
    out: list[tuple[int, _Course]] = []
    for cycle in range(layup.cycles):
        for i in range(3):
            src, dst = names[i], names[(i + 1) % 3]
            stage_src = -2 * np.pi * (3 * cycle + i) / 3  # turns the branch being laid to the stage's +x
            stage_dst = stage_src - 2 * np.pi / 3
            for k in range(-lanes, lanes + 1):
                courses = [
                    branch_course(src, stage_src, -k * w / r, outward=False),
                    node_course(src, dst, stage_src, stage_dst - stage_src, k * w / rn),
                    branch_course(dst, stage_dst, k * w / r, outward=True),
                ]
                if courses[0] is not None or courses[2] is not None:
                    out += [(3 * cycle + i, c) for c in courses if c is not None]
    return out


# ---------------------------------------------------------------------------------------------------------
# plan
# ---------------------------------------------------------------------------------------------------------
def plan(mandrel: Mandrel, layup: Layup) -> ToolPath:
    """Plan the layup program for ``mandrel`` (paper section 5).

    Plate and mesh: parallel courses per ply, turned by the ply angle (a stage rotation for the runner).
    Bowl: per ply, the flange courses then the dome: "meridian" (the paper's: parallel flange courses,
    then dome circles at meridian points one course width apart, each a full stage turn), "hoop"
    (concentric flange circles, then the same dome circles), "helical" (a flange spiral, then a dome
    spiral) or "geodesic" (radial flange courses, then meridian courses from the seam to the pole, both
    cut by the tow planner where they converge: `_radial_flange`, `_geodesic_dome`;
    ``notes["convergence"]`` lists them).
    Y-shape: "wrap", A->B, B->C, C->A without cutting, ``layup.cycles`` times, wound round the
    branches; or "top", the same pairs along the tops of the branches and over the node, pressed from above
    (each tow laid in three courses, the roller lifting over the concave branch-node creases).
    ``layup.strategy`` "geodesic", "parallel" or "fixed_angle" replaces the pattern on any mandrel with
    that strategy's courses per ply (`cell.layup.strategies`); "auto" plans "plane_cut" here (the choice
    among strategies is `cell.layup.choose`'s).

    Raises:
        ConfigError: The pattern does not apply to this mandrel.
    """
    kind = mandrel.kind
    pattern = PATTERNS[kind][0] if layup.pattern == "auto" else layup.pattern
    if pattern not in PATTERNS[kind]:
        raise ConfigError(None, "layup.pattern", pattern, f"one of {list(PATTERNS[kind])} for a {kind} mandrel")
    plies: list[tuple[int, _Course]] = []
    ply_angles = tuple(float(a) for a in layup.plies)
    strategy = "plane_cut" if layup.strategy == "auto" else layup.strategy
    if strategy != "plane_cut":
        pattern = strategy
    if strategy != "plane_cut" or isinstance(mandrel, Plate | MeshMandrel):
        stagger = np.mod(np.r_[0.0, np.cumsum([r.stagger for r in layup.rules])], 1.0)
        for ply, angle in enumerate(layup.plies):
            # Fewer active tows make narrower courses, spaced by their own width.
            active = layup.rules[ply].active_tows
            ply_layup = layup if active is None else replace(layup, tows=active)
            # Within half a course either way: the first course's centre stays on the surface.
            shift = float(stagger[ply] - (stagger[ply] > 0.5)) * ply_layup.course_width
            if strategy == "plane_cut":
                plies += [(ply, c) for c in _parallel(mandrel, ply_layup, angle, mandrel.layup_patches, shift)]
            else:
                plies += [(ply, c) for c in _strategy_courses(mandrel, ply_layup, strategy, angle, shift)]
    elif isinstance(mandrel, Bowl):
        bands: list[Callable[[PlyRules], tuple[float, float]]] = []
        if layup.corner_clearance:
            bands.append(lambda r: corner_band(mandrel, r.overtravel))
        if layup.rim_trim > 0:  # out to twice the rim: the tows' ends past it are trimmed off too
            bands.append(lambda r: (max(0.0, mandrel.outer_radius - layup.rim_trim), 2 * mandrel.outer_radius))
        if bands:
            rules = tuple(replace(r, bands=(*r.bands, *(b(r) for b in bands))) for r in layup.rules)
            layup = replace(layup, rules=rules)
        plies = _bowl(mandrel, layup, pattern)
    elif isinstance(mandrel, YShape):
        if pattern == "top":
            plies = _y_top(mandrel, layup)
            ply_angles = (0.0,) * (3 * layup.cycles)  # along the branch axes
        else:
            plies = _y_wrap(mandrel, layup)
            ply_angles = (np.pi / 2,) * (3 * layup.cycles)
    return _assemble(plies, layup, ply_angles, pattern)


def _strategy_courses(mandrel: Mandrel, layup: Layup, strategy: str, angle: float, shift: float) -> list[_Course]:
    """The courses of one ply by a `cell.layup.strategies` strategy, resampled and projected onto the mandrel."""
    surface = strategies.layup_surface(mandrel, layup.max_tilt)
    got = strategies.courses(strategy, surface, angle, layup.course_width, shift, layup.start)
    patches = mandrel.layup_patches
    out = []
    for line, nominal in zip(got.lines, got.nominal, strict=True):
        pts = _resample(line, layup.point_spacing, mandrel, patches)
        if len(pts) < 2:
            continue
        pts[[0, -1]] = mandrel.query(pts[[0, -1]], signed=False, patches=patches).point
        n = mandrel.query(pts, signed=False, patches=patches).normal
        nom = _project_tangent(nominal[np.asarray(cKDTree(line).query(pts)[1])], n)
        out.append(_Course(pts, course_frames(pts, n), np.full(len(pts), -angle), Motion.ARM, nom))
    return out


def _assemble(plies: list[tuple[int, _Course]], layup: Layup, ply_angles: tuple[float, ...], pattern: str) -> ToolPath:
    pts, fr, arc, course, ply, stage, motion, nominal = [], [], [], [], [], [], [], []
    # Converging courses (the geodesic dome): [course, rank, left neighbour, right neighbour] (course ids).
    converge = [
        [cid, c.converge[0], cid + c.converge[1], cid + c.converge[2]]
        for cid, (_, c) in enumerate(plies)
        if c.converge is not None
    ]
    for cid, (p, c) in enumerate(plies):
        m = len(c.points)
        pts.append(c.points)
        fr.append(c.frames)
        arc.append(np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(c.points, axis=0), axis=1))])
        course.append(np.full(m, cid))
        ply.append(np.full(m, p))
        stage.append(np.asarray(c.stage_angle, float))
        motion.append(np.broadcast_to(np.asarray(c.motion, np.int64), (m,)))
        nominal.append(c.nominal)
    if not pts:
        empty = np.zeros((0, 3))
        return ToolPath(
            empty,
            np.zeros((0, 3, 3)),
            np.zeros(0),
            np.zeros(0, np.int64),
            np.zeros(0, np.int64),
            np.zeros(0),
            np.zeros(0, np.int64),
            empty,
            layup.tows,
            layup.tow_width,
            ply_angles,
            pattern,
            layup.min_steering_radius,
        )
    return ToolPath(
        points=np.concatenate(pts),
        frames=np.concatenate(fr),
        arc_length=np.concatenate(arc),
        course=np.concatenate(course).astype(np.int64),
        ply=np.concatenate(ply).astype(np.int64),
        stage_angle=np.concatenate(stage),
        motion=np.concatenate(motion).astype(np.int64),
        nominal=np.concatenate(nominal),
        tows=layup.tows,
        tow_width=layup.tow_width,
        ply_angles=ply_angles,
        pattern=pattern,
        min_steering_radius=layup.min_steering_radius,
        rules=layup.rules if len(layup.rules) == len(ply_angles) else (layup.rules[0],) * len(ply_angles),
        notes={"convergence": converge} if converge else {},
    )


# ---------------------------------------------------------------------------------------------------------
# Quality
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlyQuality:
    """Quality of one ply.

    Attributes:
        ply: Ply id.
        courses: Number of courses.
        area: Area of the surface the ply is meant to cover [m^2] (the patches its courses lie on).
        coverage: Covered fraction of ``area`` (0..1).
        gap_area: Area covered by no course [m^2].
        overlap_area: Area strictly inside two or more course bands [m^2].
        max_gap: Largest gap width across the courses (between neighbours or to the boundary) [m].
        max_overlap: Largest overlap width across the courses [m].
        patch_coverage: Covered fraction of each patch the ply lies on, by patch name (analytic mandrels).
    """

    ply: int
    courses: int
    area: float
    coverage: float
    gap_area: float
    overlap_area: float
    max_gap: float
    max_overlap: float
    patch_coverage: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Quality:
    """The AFP quality measures of a program (SPEC section 5).

    Attributes:
        plies: Per-ply coverage, gaps and overlaps.
        coverage: Smallest ply coverage (0..1).
        gap_area: Sum over plies [m^2].
        overlap_area: Sum over plies [m^2].
        max_gap: Largest over plies [m].
        max_overlap: Largest over plies [m].
        max_steering_curvature: Largest geodesic (in-plane) curvature of any course [1/m].
        min_steering_radius: Its inverse [m] (inf for straight courses).
        steering_limit: The program's minimum allowed steering radius [m].
        steering_violations: Points whose geodesic curvature exceeds 1 / steering_limit.
        max_angle_deviation: Largest angle between the fibre and its nominal direction [rad].
        mean_angle_deviation: Its mean over points with a nominal [rad].
        min_spacing: Smallest distance between neighbouring points of a course [m].
        max_spacing: Largest [m].
        cut_restarts: Places where one course ends and the next starts elsewhere (a cut and a restart).
        points: Number of points.
        courses: Number of courses.
    """

    plies: tuple[PlyQuality, ...]
    coverage: float
    gap_area: float
    overlap_area: float
    max_gap: float
    max_overlap: float
    max_steering_curvature: float
    min_steering_radius: float
    steering_limit: float
    steering_violations: int
    max_angle_deviation: float
    mean_angle_deviation: float
    min_spacing: float
    max_spacing: float
    cut_restarts: int
    points: int
    courses: int

    def as_dict(self) -> dict:
        """JSON-ready figures in the field's units: mm, mm^2, percent and degrees."""

        def mm(v: float) -> float | None:
            return None if not np.isfinite(v) else float(v) * 1e3

        return {
            "coverage_pct": 100 * self.coverage,
            "gap_area_mm2": self.gap_area * 1e6,
            "overlap_area_mm2": self.overlap_area * 1e6,
            "max_gap_mm": mm(self.max_gap),
            "max_overlap_mm": mm(self.max_overlap),
            "max_steering_curvature_1_per_m": float(self.max_steering_curvature),
            "min_steering_radius_mm": mm(self.min_steering_radius),
            "steering_limit_mm": mm(self.steering_limit),
            "steering_violations": self.steering_violations,
            "max_angle_deviation_deg": float(np.degrees(self.max_angle_deviation)),
            "mean_angle_deviation_deg": float(np.degrees(self.mean_angle_deviation)),
            "min_spacing_mm": mm(self.min_spacing),
            "max_spacing_mm": mm(self.max_spacing),
            "cut_restarts": self.cut_restarts,
            "points": self.points,
            "courses": self.courses,
            "plies": [
                {
                    "ply": q.ply,
                    "courses": q.courses,
                    "area_mm2": q.area * 1e6,
                    "coverage_pct": 100 * q.coverage,
                    "gap_area_mm2": q.gap_area * 1e6,
                    "overlap_area_mm2": q.overlap_area * 1e6,
                    "max_gap_mm": mm(q.max_gap),
                    "max_overlap_mm": mm(q.max_overlap),
                    "patch_coverage_pct": {k: 100 * v for k, v in q.patch_coverage.items()},
                }
                for q in self.plies
            ],
        }


def _across(d: np.ndarray, e1: np.ndarray, e2: np.ndarray, e3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Along-course and across-course (arc, signed along e3) offsets of vectors d from course points.

    The across offset is measured in the plane normal to the course (the paper's offset plane) as the arc
    of the circle through both points tangent to e3: exact on planes, spheres and cylinders.
    """
    along = np.einsum("ij,ij->i", d, e1)
    perp = d - along[:, None] * e1
    c = np.linalg.norm(perp, axis=1)
    sin_phi = np.clip(np.abs(np.einsum("ij,ij->i", perp, e2)) / np.maximum(c, 1e-300), 0, 1)
    phi = np.arcsin(sin_phi)
    arc = np.where(phi > 1e-8, c * phi / np.maximum(sin_phi, 1e-300), c)
    return along, np.sign(np.einsum("ij,ij->i", perp, e3)) * arc


def _band_counts(
    path: ToolPath, idx: np.ndarray, samples: np.ndarray, normals: np.ndarray, w: float
) -> tuple[np.ndarray, np.ndarray]:
    """For each sample, how many courses of the selection cover it (inclusive) and strictly."""
    count = np.zeros(len(samples), int)
    strict = np.zeros(len(samples), int)
    for ci in np.unique(path.course[idx]):
        sel = idx[path.course[idx] == ci]
        p = path.points[sel]
        tree = cKDTree(p)
        dist, j = map(np.asarray, tree.query(samples, k=min(2, len(p))))
        if dist.ndim == 1:
            dist, j = dist[:, None], j[:, None]
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        half = 0.5 * np.maximum(np.r_[seg, 0.0], np.r_[0.0, seg]) + 1e-9
        near = dist[:, 0] < w
        ii = np.flatnonzero(near)
        if len(ii) == 0:
            continue
        jj = j[ii, 0]
        g = sel[jj]
        along, across = _across(samples[ii] - p[jj], path.e1[g], path.e2[g], path.e3[g])
        same_side = np.einsum("ij,ij->i", normals[ii], path.e2[g]) > 0.5
        ok_along = np.abs(along) <= half[jj]
        if len(p) > 1 and np.allclose(p[0], p[-1], atol=1e-9):
            ok_along[:] = True  # a closed course (a full turn) has no ends
        cov = same_side & ok_along & (np.abs(across) <= w / 2 + 1e-9)
        stc = same_side & ok_along & (np.abs(across) < w / 2 - 1e-9)
        count[ii] += cov
        strict[ii] += stc
    return count, strict


def _neighbour_widths(
    mandrel: Mandrel, path: ToolPath, idx: np.ndarray, patches: tuple[int, ...], w: float
) -> tuple[float, float]:
    """Largest gap and overlap across the courses of one ply, measured along e3 from every point."""
    p = path.points[idx]
    e1, e2, e3 = path.e1[idx], path.e2[idx], path.e3[idx]
    course = path.course[idx]
    tree = cKDTree(p)
    pairs = tree.sparse_distance_matrix(tree, 2.2 * w, output_type="ndarray")
    i, j = pairs["i"], pairs["j"]
    # Where the neighbour course crosses the e3 line of point i: interpolate between j and its successor.
    nxt = j + 1
    valid = nxt < len(p)
    valid[valid] &= course[nxt[valid]] == course[j[valid]]
    i, j, nxt = i[valid], j[valid], nxt[valid]
    a0, s0 = _across(p[j] - p[i], e1[i], e2[i], e3[i])
    a1, s1 = _across(p[nxt] - p[i], e1[i], e2[i], e3[i])
    tol = 1e-12
    cross = (a0 <= tol) & (a1 >= -tol) | (a0 >= -tol) & (a1 <= tol)
    cross &= np.einsum("ij,ij->i", e2[i], e2[j]) > 0.5
    f = np.clip(np.where(np.abs(a1 - a0) > 1e-300, a0 / np.where(a0 == a1, 1, a0 - a1), 0.0), 0, 1)
    s = s0 + f * (s1 - s0)
    # A course crossing its own e3 line near the point is the course itself, not a neighbour.
    cross &= (course[i] != course[j]) | (np.abs(s) > 0.25 * w)
    i, s = i[cross], s[cross]
    plus = np.full(len(p), np.inf)
    minus = np.full(len(p), np.inf)
    pos = s > 1e-12
    np.minimum.at(plus, i[pos], s[pos])
    np.minimum.at(minus, i[~pos], -s[~pos])
    gaps = [0.0]
    overlaps = [0.0]
    has = np.isfinite(plus)
    gaps.append(float(np.max(plus[has] - w, initial=0.0)))
    overlaps.append(float(np.max(w - plus[has], initial=0.0)))
    # The outermost courses: the gap to the boundary of the face they lie on (the face whose normal is the
    # course's own e2, so that a flange course ending on the dome seam counts as on the flange).
    face = np.zeros(len(p), int)
    if not isinstance(mandrel, MeshMandrel):
        face = mandrel.query(p, signed=False).patch
        for k in reversed(patches):
            c, n = mandrel.patches[k].closest(p)
            on = (np.linalg.norm(c - p, axis=1) < 1e-7) & (np.einsum("ij,ij->i", n, e2) > 0.99)
            face[on] = k
    for side, dist in ((1.0, plus), (-1.0, minus)):
        for k in np.unique(face):
            lonely = np.flatnonzero(~np.isfinite(dist) & (face == k))
            if len(lonely) == 0:
                continue
            own = patches if isinstance(mandrel, MeshMandrel) else (int(k),)
            reach = walk(mandrel, p[lonely], side * e3[lonely], 3 * w, own, step=w / 4)
            gaps.append(float(np.max(reach.travelled - w / 2, initial=0.0)))
    return max(gaps), max(overlaps)


def _geodesic_curvature(p: np.ndarray, e1: np.ndarray, e3: np.ndarray) -> np.ndarray:
    """|In-plane (geodesic) curvature| (K-2,) [1/m] at the inner points of a course.

    The tangent's turning angle over two segments, divided by their arc length (each chord lengthened as
    an arc of that turning), projected on e3: exact for circles whatever the point spacing.
    """
    d_t = e1[2:] - e1[:-2]
    mag = np.linalg.norm(d_t, axis=1)
    alpha = 2 * np.arcsin(np.clip(mag / 2, 0, 1))
    chords = np.linalg.norm(np.diff(p, axis=0), axis=1)
    quarter = np.maximum(alpha / 4, 1e-12)
    arc = (chords[1:] + chords[:-1]) * quarter / np.sin(quarter)
    direction = d_t / np.maximum(mag, 1e-300)[:, None]
    return np.where(arc > 1e-12, alpha / np.maximum(arc, 1e-300), 0.0) * np.abs(
        np.einsum("ij,ij->i", direction, e3[1:-1])
    )


def quality(path: ToolPath, mandrel: Mandrel, sample_spacing: float | None = None) -> Quality:
    """Quality metrics of a program on its mandrel, computed by sampling the surface.

    Each ply is judged on the patches its courses lie on (a mesh: the whole layup surface). A sample is
    covered by a course when it is within half the course width of the course across it (measured in
    the offset plane), between the course's ends and on the same side of the mandrel. Gap and overlap
    widths are measured along e3 from every point to the neighbouring course (interpolated where it
    crosses) or, for the outermost courses, to the boundary of their face. The overlap area counts samples
    inside the bands of two different courses; a course that overlaps itself (a spiral's or a helix's
    neighbouring turns, a circle's band over the pole) shows in ``max_overlap`` only.

    Args:
        path: The program.
        mandrel: The mandrel it was planned on.
        sample_spacing: Sample distance [m]; default a twentieth of the course width.
    """
    w = path.course_width
    spacing = sample_spacing or w / 20
    samples = mandrel.layup_samples(spacing)
    on = mandrel.query(path.points, signed=False).patch if len(path.points) else np.zeros(0, int)
    plies = []
    for ply in np.unique(path.ply):
        idx = np.flatnonzero(path.ply == ply)
        if isinstance(mandrel, MeshMandrel):
            patches = mandrel.layup_patches
            pick = np.ones(len(samples.point), bool)
        else:
            patches = tuple(int(k) for k in np.unique(on[idx]) if k in mandrel.layup_patches)
            pick = np.isin(samples.patch, patches)
        sp, sn, sa = samples.point[pick], samples.normal[pick], samples.area[pick]
        count, strict = _band_counts(path, idx, sp, sn, w)
        area = float(sa.sum())
        max_gap, max_overlap = _neighbour_widths(mandrel, path, idx, patches, w)
        by_patch = {}
        if not isinstance(mandrel, MeshMandrel):
            sp_patch = samples.patch[pick]
            for k in patches:
                m = sp_patch == k
                by_patch[mandrel.patch_names[k]] = float(sa[m & (count >= 1)].sum() / sa[m].sum())
        plies.append(
            PlyQuality(
                ply=int(ply),
                courses=len(np.unique(path.course[idx])),
                area=area,
                coverage=float(sa[count >= 1].sum() / area) if area > 0 else 0.0,
                gap_area=float(sa[count == 0].sum()),
                overlap_area=float(sa[strict >= 2].sum()),
                max_gap=max_gap,
                max_overlap=max_overlap,
                patch_coverage=by_patch,
            )
        )
    kappa, spacing_all, cuts = [], [], 0
    prev_end = None
    for sel in path.courses():
        p = path.points[sel]
        if prev_end is not None and np.linalg.norm(p[0] - prev_end) > 1e-6:
            cuts += 1
        prev_end = p[-1]
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        spacing_all.append(seg[seg > 0])
        if len(p) >= 3:
            kappa.append(_geodesic_curvature(p, path.e1[sel], path.e3[sel]))
    kappa_all = np.concatenate(kappa) if kappa else np.zeros(0)
    kappa_all = np.where(kappa_all < 1e-6, 0.0, kappa_all)  # below 1/(1000 km): a straight course's round-off
    spacing_a = np.concatenate(spacing_all) if spacing_all else np.zeros(0)
    nom = path.nominal
    has_nom = np.all(np.isfinite(nom), axis=1)
    dev = np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", path.e1[has_nom], nom[has_nom])), 0, 1))
    kmax = float(kappa_all.max(initial=0.0))
    return Quality(
        plies=tuple(plies),
        coverage=min((q.coverage for q in plies), default=0.0),
        gap_area=sum(q.gap_area for q in plies),
        overlap_area=sum(q.overlap_area for q in plies),
        max_gap=max((q.max_gap for q in plies), default=0.0),
        max_overlap=max((q.max_overlap for q in plies), default=0.0),
        max_steering_curvature=kmax,
        min_steering_radius=1 / kmax if kmax > 0 else np.inf,
        steering_limit=path.min_steering_radius,
        steering_violations=int(np.sum(kappa_all > 1 / path.min_steering_radius)),
        max_angle_deviation=float(dev.max(initial=0.0)),
        mean_angle_deviation=float(dev.mean()) if len(dev) else 0.0,
        min_spacing=float(spacing_a.min(initial=np.inf)),
        max_spacing=float(spacing_a.max(initial=0.0)),
        cut_restarts=cuts,
        points=len(path.points),
        courses=path.n_courses,
    )


__all__ = [
    "LAYUP_KEYS",
    "POINT_FIELDS",
    "PATTERNS",
    "Layup",
    "Motion",
    "PlyQuality",
    "Quality",
    "ToolPath",
    "CONVERGE_TOP",
    "Walk",
    "course_frames",
    "cutting_plane",
    "layup_from_table",
    "meridian_width",
    "plan",
    "plane_cut",
    "quality",
    "surface_plane_intersection",
    "walk",
]
