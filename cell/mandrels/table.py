"""The ``[mandrel]`` table of a scenario file: millimetres and degrees in, an SI mandrel out."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cell.config import within
from cell.errors import ConfigError, ModelError
from cell.mandrels.analytic import Bowl, Plate, YShape
from cell.mandrels.base import Mandrel
from cell.mandrels.mesh import MESH_UNITS, MeshMandrel

#: Per kind: table key -> (dataclass field, scale to SI). Lengths are in mm, angles in degrees.
KEYS: dict[str, dict[str, tuple[str, float]]] = {
    "plane": {"length_mm": ("length", 1e-3), "width_mm": ("width", 1e-3), "thickness_mm": ("thickness", 1e-3)},
    "bowl": {
        "radius_mm": ("radius", 1e-3),
        "flange_width_mm": ("flange_width", 1e-3),
        "thickness_mm": ("thickness", 1e-3),
    },
    "y_shape": {
        "branch_radius_mm": ("branch_radius", 1e-3),
        "branch_length_mm": ("branch_length", 1e-3),
        "node_radius_mm": ("node_radius", 1e-3),
        "post_radius_mm": ("post_radius", 1e-3),
        "height_mm": ("height", 1e-3),
    },
    "mesh": {
        "layup_max_tilt_deg": ("layup_max_tilt", float(np.pi / 180)),
        "crease_angle_deg": ("crease_angle", float(np.pi / 180)),
    },
}
_CLASSES = {"plane": Plate, "bowl": Bowl, "y_shape": YShape}

#: Largest mandrel the cell holds [mm]: the arm base stands 350 mm from the platform axis and the
#: VP6242 reaches 432 mm, so nothing wider than 800 mm across or taller than 500 mm above the chuck
#: can be laid (and the stage carries a tool of that size at most).
MAX_SPAN_MM = 800.0
MAX_HEIGHT_MM = 500.0
#: Smallest feature a compaction roller (about 10 mm in radius) can follow [mm].
MIN_FEATURE_MM = 10.0

#: Per kind: table key -> (lowest, highest) value in the key's unit (mm or deg). See scenarios/README.md.
BOUNDS: dict[str, dict[str, tuple[float, float]]] = {
    "plane": {
        "length_mm": (MIN_FEATURE_MM, MAX_SPAN_MM),
        "width_mm": (MIN_FEATURE_MM, MAX_SPAN_MM),
        "thickness_mm": (1.0, 200.0),
    },
    "bowl": {
        "radius_mm": (MIN_FEATURE_MM, MAX_SPAN_MM / 2),
        "flange_width_mm": (1.0, MAX_SPAN_MM / 2),
        "thickness_mm": (1.0, 200.0),
    },
    "y_shape": {
        "branch_radius_mm": (5.0, 100.0),
        "branch_length_mm": (MIN_FEATURE_MM, MAX_SPAN_MM / 2),
        "node_radius_mm": (5.0, 150.0),
        "post_radius_mm": (2.0, 100.0),
        "height_mm": (MIN_FEATURE_MM, MAX_HEIGHT_MM),
    },
    # Below 1 deg hardly a face of a curved mesh is flat enough to count as layup surface.
    "mesh": {"layup_max_tilt_deg": (1.0, 180.0), "crease_angle_deg": (0.0, 180.0)},
}


def mandrel_from_table(table: dict, file: str, base_dir: str | Path) -> Mandrel:
    """Build a mandrel from a ``[mandrel]`` TOML table.

    Keys: ``kind`` = "plane" | "bowl" | "y_shape" | "mesh", then the kind's dimensions in mm (see `KEYS`;
    every one optional, defaulting to the dataclass's value). A mesh takes ``path`` (relative to
    ``base_dir``, the scenario file's folder), ``units`` = "mm" | "m" (default "mm"), ``mount`` =
    "base" | "file", ``layup_max_tilt_deg`` and ``crease_angle_deg``.

    Raises:
        ConfigError: Unknown key, wrong type or out-of-range value (names the file, key, value, allowed).
    """
    if not isinstance(table, dict):
        raise ConfigError(file, "mandrel", table, "a table")
    kind = table.get("kind")
    if kind not in (*_CLASSES, "mesh"):
        raise ConfigError(file, "mandrel.kind", kind, '"plane", "bowl", "y_shape" or "mesh"')
    allowed = dict(KEYS[kind])
    extra = {"path", "units", "mount"} if kind == "mesh" else set()
    for key, value in table.items():
        if key != "kind" and key not in allowed and key not in extra:
            raise ConfigError(
                file, f"mandrel.{key}", value, f"one of {sorted(['kind', *allowed, *extra])} for kind {kind!r}"
            )
    kwargs: dict[str, object] = {}
    for key, (field, scale) in allowed.items():
        if key in table:
            value = table[key]
            lo, hi = BOUNDS[kind][key]
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(file, f"mandrel.{key}", value, f"a number in [{lo:g}, {hi:g}]")
            if not within(value, lo, hi):
                raise ConfigError(file, f"mandrel.{key}", value, f"a number in [{lo:g}, {hi:g}] ({_WHY[key]})")
            kwargs[field] = float(value) * scale
    if kind == "bowl":
        outer = float(table.get("radius_mm", 50.0)) + float(table.get("flange_width_mm", 40.0))
        if outer > MAX_SPAN_MM / 2:
            raise ConfigError(
                file,
                "mandrel.flange_width_mm",
                table.get("flange_width_mm", 40.0),
                f"radius_mm + flange_width_mm <= {MAX_SPAN_MM / 2:g} (the cell holds {MAX_SPAN_MM:g} mm across)",
            )
    if kind == "mesh":
        for key in ("path", "units", "mount"):
            if key in table and not isinstance(table[key], str):
                raise ConfigError(file, f"mandrel.{key}", table[key], "a string")
        if "path" not in table:
            raise ConfigError(file, "mandrel.path", None, "the mesh file (STL, OBJ or PLY), relative to the scenario")
        units = table.get("units", "mm")
        if units not in MESH_UNITS:
            raise ConfigError(file, "mandrel.units", units, '"mm" or "m"')
        kwargs.update(path=str(Path(base_dir) / table["path"]), units=units, mount=table.get("mount", "base"))
    cls = _CLASSES.get(kind, MeshMandrel)
    try:
        return cls(**kwargs)
    except ModelError as exc:  # a mesh file that is missing, too large or not a mesh
        raise ConfigError(file, "mandrel.path", table.get("path"), f"a readable triangle mesh: {exc}") from None
    except ConfigError as exc:
        # The dataclass speaks SI field names; report the table's key and value.
        key = next((k for k, (f, _) in allowed.items() if f == exc.key), exc.key)
        scale = allowed.get(key, (None, 1.0))[1]
        value = exc.value / scale if isinstance(exc.value, float) else exc.value
        allowed_txt = _to_table_units(exc.allowed) if key in allowed else exc.allowed
        raise ConfigError(file, f"mandrel.{key}", value, allowed_txt) from exc


def _to_table_units(allowed: str) -> str:
    return f"{allowed} (the check runs in SI units, after the conversion from mm or deg)"


_SPAN = f"the cell holds a mandrel of at most {MAX_SPAN_MM:g} mm across and {MAX_HEIGHT_MM:g} mm tall"
_WHY = {
    "length_mm": _SPAN,
    "width_mm": _SPAN,
    "radius_mm": f"{_SPAN}; a roller cannot follow a dome under {MIN_FEATURE_MM:g} mm",
    "flange_width_mm": _SPAN,
    "thickness_mm": "a tool plate of 1 to 200 mm",
    "branch_radius_mm": _SPAN,
    "branch_length_mm": _SPAN,
    "node_radius_mm": _SPAN,
    "post_radius_mm": _SPAN,
    "height_mm": _SPAN,
    "layup_max_tilt_deg": "under 1 deg hardly any face is flat enough to lay",
    "crease_angle_deg": "a dihedral angle: 0 keeps the facet normals, 180 smooths across every edge",
}
