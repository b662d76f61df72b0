"""Ply rules: where a ply's tows are laid and how they are cut (issue 13, item 2).

A ply has an angle (in `Layup.plies`) and the rules here: a boundary polygon with its holes (a polar
opening among them), the coverage rule that
decides where a tow crossing the boundary is cut, the shortest tow piece and gap the head can make, the
course stagger from ply to ply, the roller's overtravel past a cut and the number of active tows. The
``[layup]`` table gives the defaults of every ply; ``[[layup.ply]]`` tables, one per ply, override them
(`rules_from_table`). Every key is documented in `scenarios/README.md`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from cell.errors import ConfigError


@dataclass(frozen=True, eq=False)
class PlyRules:
    """How one ply is laid and cut.

    Attributes:
        boundary: Ply boundary polygon (P, 2) [m] in the mandrel frame's x-y, projected along the chuck
            axis (the mandrel z) onto the surface; None for the whole layup surface.
        coverage_rule: 0..1: a tow is cut where the boundary crosses that fraction of its width (0 leaves
            no gap inside the boundary, 1 puts no material outside it, 0.5 cuts on the tow's centre).
        min_cut_length: A tow piece shorter than this is not laid [m].
        min_gap_length: A gap along a tow shorter than this is bridged with material [m].
        stagger: Course offset from this ply to the next, as a fraction of the course width (0..1).
        overtravel: The roller runs on past a course's last cut before lifting off [m].
        active_tows: Tows fed per course (None: all of `Layup.tows`).
        holes: Polygons (P_i, 2) [m] in the mandrel frame's x-y cut out of the ply (projected like the
            boundary): the ply is laid around them.
        polar_opening: Radius [m] of a circular hole about the chuck axis (the mandrel z), 0 for none: the
            polar opening of a dome, whose cap is laid separately (by hand), not by this ply.
        region: The part of the mandrel the ply's courses cover: "all", or on a bowl "flange" or "dome"
            (each region of a bowl is then a ply of its own, with its own rules).
        work_azimuth: Stage azimuth [rad] at which this ply's "geodesic" courses are laid (None: the
            layup's ``work_azimuth``): a bowl's dome and flange plies may each be laid where the arm works
            best on them.
        bands: Rings about the chuck axis cut out of the ply, (inner, outer) radii [m] in the mandrel's x-y
            (the planner's corner clearance on a bowl: `cell.layup.paths.corner_band`).
    """

    boundary: np.ndarray | None = None
    coverage_rule: float = 0.5
    min_cut_length: float = 0.02
    min_gap_length: float = 0.005
    stagger: float = 0.0
    overtravel: float = 0.005
    active_tows: int | None = None
    holes: tuple[np.ndarray, ...] = ()
    polar_opening: float = 0.0
    bands: tuple[tuple[float, float], ...] = ()
    region: str = "all"
    work_azimuth: float | None = None

    def __post_init__(self) -> None:
        if self.work_azimuth is not None and not np.isfinite(self.work_azimuth):
            raise ConfigError(None, "work_azimuth", self.work_azimuth, "a finite angle [rad]")
        if self.region not in REGIONS:
            raise ConfigError(None, "region", self.region, f"one of {list(REGIONS)}")
        for band in self.bands:
            if len(band) != 2 or not (np.all(np.isfinite(band)) and 0 <= band[0] < band[1]):
                raise ConfigError(None, "bands", band, "(inner, outer) radii with 0 <= inner < outer")
        object.__setattr__(self, "bands", tuple((float(a), float(b)) for a, b in self.bands))
        holes = []
        for h in self.holes:
            b = np.asarray(h, float)
            if b.ndim != 2 or b.shape[1] != 2 or len(b) < 3 or not np.all(np.isfinite(b)) or _signed_area(b) == 0:
                raise ConfigError(None, "holes", h, "polygons of at least 3 finite [x, y] vertices with an area")
            holes.append(b)
        object.__setattr__(self, "holes", tuple(holes))
        if not (np.isfinite(self.polar_opening) and self.polar_opening >= 0):
            raise ConfigError(None, "polar_opening", self.polar_opening, "a finite radius >= 0")
        if self.boundary is not None:
            b = np.asarray(self.boundary, float)
            if b.ndim != 2 or b.shape[1] != 2 or len(b) < 3 or not np.all(np.isfinite(b)):
                raise ConfigError(None, "boundary", self.boundary, "at least 3 finite [x, y] vertices")
            if abs(_signed_area(b)) <= 0:
                raise ConfigError(None, "boundary", self.boundary, "a polygon with a non-zero area")
            object.__setattr__(self, "boundary", b)
        checks = {
            "coverage_rule": (0.0, 1.0),
            "min_cut_length": (0.0, np.inf),
            "min_gap_length": (0.0, np.inf),
            "stagger": (0.0, 1.0),
            "overtravel": (0.0, np.inf),
        }
        for name, (lo, hi) in checks.items():
            v = getattr(self, name)
            if not (np.isfinite(v) and lo <= v <= hi):
                raise ConfigError(None, name, v, f"a finite value in [{lo}, {hi}]")
        if self.active_tows is not None and (int(self.active_tows) != self.active_tows or self.active_tows < 1):
            raise ConfigError(None, "active_tows", self.active_tows, "an integer >= 1")

    def as_dict(self) -> dict:
        """JSON-ready rules in the scenario's units (mm, percent)."""
        return {
            "boundary_mm": None if self.boundary is None else (1e3 * self.boundary).tolist(),
            "coverage_rule_pct": 100 * self.coverage_rule,
            "min_cut_length_mm": 1e3 * self.min_cut_length,
            "min_gap_length_mm": 1e3 * self.min_gap_length,
            "stagger_pct": 100 * self.stagger,
            "overtravel_mm": 1e3 * self.overtravel,
            "active_tows": self.active_tows,
            "boundary_holes_mm": [(1e3 * h).tolist() for h in self.holes],
            "polar_opening_radius_mm": 1e3 * self.polar_opening,
            "bands_mm": [[1e3 * a, 1e3 * b] for a, b in self.bands],
            "region": self.region,
            "work_azimuth_deg": None if self.work_azimuth is None else float(np.degrees(self.work_azimuth)),
        }

    def polygon(self) -> shapely.Polygon | None:
        """The ply's region in the mandrel's x-y: the boundary less its holes and polar opening (None: the
        whole layup surface, no hole). Without a boundary the outer ring is a square 20 m across (the
        whole cell)."""
        cut = self.cutouts()
        if self.boundary is None and cut is None:
            return None
        outer = shapely.box(-10.0, -10.0, 10.0, 10.0) if self.boundary is None else shapely.Polygon(self.boundary)
        return outer if cut is None else shapely.difference(outer, cut)

    def cutouts(self) -> shapely.Geometry | None:
        """The holes and the polar opening as one shape in the mandrel's x-y (None: none)."""
        shapes = [shapely.Polygon(h) for h in self.holes]
        if self.polar_opening > 0:
            shapes.append(opening(self.polar_opening))
        shapes += [shapely.difference(opening(b), opening(a)) if a > 0 else opening(b) for a, b in self.bands]
        return shapely.union_all(shapes) if shapes else None

    def rings(self) -> shapely.Geometry | None:
        """The edges of the ply's region in the mandrel's x-y: its boundary's and its holes' rings (None:
        no boundary and no hole)."""
        if self.boundary is None:  # the holes' rings only: the 20 m square of `polygon` is no edge of the ply
            cut = self.cutouts()
            return None if cut is None else shapely.boundary(cut)
        return shapely.boundary(self.polygon())

    def inside(self, xy: np.ndarray) -> np.ndarray:
        """(N,) the points xy (N, 2) [m] lie in the ply's region (all of them without boundary and holes)."""
        poly = self.polygon()
        if poly is None:
            return np.ones(len(xy), bool)
        return shapely.contains_xy(poly, xy[:, 0], xy[:, 1])

    @classmethod
    def from_dict(cls, d: dict) -> PlyRules:
        """The inverse of `as_dict`."""
        b = d.get("boundary_mm")
        return cls(
            boundary=None if b is None else 1e-3 * np.asarray(b, float),
            coverage_rule=d["coverage_rule_pct"] / 100,
            min_cut_length=1e-3 * d["min_cut_length_mm"],
            min_gap_length=1e-3 * d["min_gap_length_mm"],
            stagger=d["stagger_pct"] / 100,
            overtravel=1e-3 * d["overtravel_mm"],
            active_tows=d["active_tows"],
            holes=tuple(1e-3 * np.asarray(h, float) for h in d.get("boundary_holes_mm", [])),
            polar_opening=1e-3 * d.get("polar_opening_radius_mm", 0.0),
            bands=tuple((1e-3 * a, 1e-3 * b) for a, b in d.get("bands_mm", [])),
            region=d.get("region", "all"),
            work_azimuth=None if d.get("work_azimuth_deg") is None else float(np.radians(d["work_azimuth_deg"])),
        )


#: Keys of ``[[layup.ply]]`` only: the ply angle and the ply's own work azimuth (``[layup]
#: work_azimuth_deg`` is the layup's).
PLY_ONLY = ("angle_deg", "work_azimuth_deg")

#: The values of ``region``: the whole program, or one of a bowl's two surfaces.
REGIONS = ("all", "flange", "dome")


#: Vertices of the polygon that stands for the circle of a polar opening (inscribed: its radius errs by
#: r (1 - cos(pi / N)), 5e-6 of r).
OPENING_VERTICES = 1024


def opening(radius: float) -> shapely.Polygon:
    """The polar opening of ``radius`` [m] about the chuck axis as a polygon in the mandrel's x-y."""
    t = np.linspace(0.0, 2 * np.pi, OPENING_VERTICES, endpoint=False)
    return shapely.Polygon(np.column_stack([radius * np.cos(t), radius * np.sin(t)]))


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


#: Ply keys, in ``[layup]`` (defaults for every ply) and in ``[[layup.ply]]``: key -> (field, scale to SI).
RULE_KEYS: dict[str, tuple[str, float]] = {
    "boundary_mm": ("boundary", 1e-3),
    "coverage_rule_pct": ("coverage_rule", 1e-2),
    "min_cut_length_mm": ("min_cut_length", 1e-3),
    "min_gap_length_mm": ("min_gap_length", 1e-3),
    "stagger_pct": ("stagger", 1e-2),
    "overtravel_mm": ("overtravel", 1e-3),
    "active_tows": ("active_tows", 1),
    "boundary_holes_mm": ("holes", 1e-3),
    "polar_opening_radius_mm": ("polar_opening", 1e-3),
    "region": ("region", 1),
}


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _rules(table: dict, base: dict, file: str, where: str) -> dict:
    """The `PlyRules` keyword arguments of ``base`` updated with the rule keys of ``table``."""
    out = dict(base)
    for key, value in table.items():
        name, scale = RULE_KEYS[key]
        if key == "boundary_mm":
            ok = (
                isinstance(value, list)
                and len(value) >= 3
                and all(isinstance(p, list) and len(p) == 2 and all(_is_number(c) for c in p) for p in value)
            )
            if not ok:
                raise ConfigError(file, f"{where}.{key}", value, "a list of at least 3 [x, y] points [mm]")
            out[name] = scale * np.asarray(value, float)
        elif key == "boundary_holes_mm":
            ok = isinstance(value, list) and all(
                isinstance(h, list)
                and len(h) >= 3
                and all(isinstance(p, list) and len(p) == 2 and all(_is_number(c) for c in p) for p in h)
                for h in value
            )
            if not ok:
                raise ConfigError(
                    file, f"{where}.{key}", value, "a list of polygons, each of at least 3 [x, y] points [mm]"
                )
            out[name] = tuple(scale * np.asarray(h, float) for h in value)
        elif key == "region":
            if value not in REGIONS:
                raise ConfigError(file, f"{where}.{key}", value, f"one of {list(REGIONS)}")
            out[name] = value
        elif key == "active_tows":
            if not isinstance(value, int) or isinstance(value, bool):
                raise ConfigError(file, f"{where}.{key}", value, "an integer >= 1")
            out[name] = value
        else:
            if not _is_number(value):
                raise ConfigError(file, f"{where}.{key}", value, "a number")
            out[name] = scale * float(value)
    try:
        PlyRules(**out)
    except ConfigError as exc:
        key = next(k for k, (n, _) in RULE_KEYS.items() if n == exc.key)
        raise ConfigError(file, f"{where}.{key}", table.get(key, base.get(exc.key)), exc.allowed) from exc
    return out


def rules_from_table(table: dict, file: str) -> tuple[dict, tuple[float, ...] | None, tuple[PlyRules, ...] | None]:
    """Split the ply rules off a ``[layup]`` table.

    Args:
        table: The ``[layup]`` table (mm, degrees, percent).
        file: The scenario file, for messages.

    Returns:
        The table without the rule keys and ``ply``; the ply angles [rad] from ``[[layup.ply]]`` (None
        without it); the rules of each ply (None when neither the table nor any ply sets a rule: the
        `Layup` then gives every ply the defaults).

    Raises:
        ConfigError: A bad rule value, a ``[[layup.ply]]`` without ``angle_deg``, an unknown key in it, or
            both ``plies_deg`` and ``[[layup.ply]]``.
    """
    rest = {k: v for k, v in table.items() if k not in RULE_KEYS and k != "ply"}
    base = _rules({k: v for k, v in table.items() if k in RULE_KEYS}, {}, file, "layup")
    if "ply" not in table:
        if not base:
            return rest, None, None
        n = len(table.get("plies_deg", [0.0])) if isinstance(table.get("plies_deg"), list) else 1
        return rest, None, (PlyRules(**base),) * max(1, n)
    plies = table["ply"]
    if not isinstance(plies, list) or not plies or not all(isinstance(p, dict) for p in plies):
        raise ConfigError(file, "layup.ply", plies, "one or more [[layup.ply]] tables")
    if "plies_deg" in table:
        raise ConfigError(file, "layup.plies_deg", table["plies_deg"], "absent when [[layup.ply]] tables are given")
    angles, rules = [], []
    for i, p in enumerate(plies):
        where = f"layup.ply[{i}]"
        for key in p:
            if key not in PLY_ONLY and key not in RULE_KEYS:
                raise ConfigError(file, f"{where}.{key}", p[key], f"one of {sorted([*PLY_ONLY, *RULE_KEYS])}")
        if not _is_number(p.get("angle_deg")):
            raise ConfigError(file, f"{where}.angle_deg", p.get("angle_deg"), "a number [deg]")
        azimuth = p.get("work_azimuth_deg")
        if azimuth is not None and not (_is_number(azimuth) and -360 <= azimuth <= 360):
            raise ConfigError(file, f"{where}.work_azimuth_deg", azimuth, "a number in [-360, 360] [deg]")
        angles.append(float(np.radians(p["angle_deg"])))
        kwargs = _rules({k: v for k, v in p.items() if k not in PLY_ONLY}, base, file, where)
        if azimuth is not None:
            kwargs["work_azimuth"] = float(np.radians(azimuth))
        rules.append(PlyRules(**kwargs))
    return rest, tuple(angles), tuple(rules)


__all__ = ["RULE_KEYS", "PlyRules", "rules_from_table"]
