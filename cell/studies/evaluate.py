"""One evaluation of a study: a scenario text and its parameters in, a JSON-ready result row out.

This is what a Ray task runs. It carries text only (never a MuJoCo model): each worker compiles its own
cell with the very functions `cell run` (`cell.study.pipeline`) and `cell bowl-radius`
(`cell.study.bowl_radius`) call, so a study's numbers are those of the same run made directly. It never
raises: a bad parameter value, a physics fault or a bug is a row with status ``failed`` and its reason.
"""

from __future__ import annotations

import enum
import hashlib
import json
import tempfile
import time
import traceback
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import mujoco

from cell.errors import CellError, ConfigError
from cell.planning.decompose import Mode
from cell.study import bowl_radius, pipeline, scenario


class Experiment(enum.Enum):
    """What one evaluation runs."""

    RUN = "run"  # `cell run`: plan, simulate and check the scenario
    BOWL_RADIUS = "bowl-radius"  # `cell bowl-radius`: R_max per mode for the scenario's layout


#: The figures an evaluation of each experiment yields, by name: what objectives and constraints may use.
METRICS: dict[Experiment, tuple[str, ...]] = {
    Experiment.RUN: (
        "valid",
        "mechanical_valid",
        "reachable",
        "cycle_time_s",
        "coverage_pct",
        "least_margin",
        "max_normal_error_deg",
        "max_tracking_error_mm",
    ),
    Experiment.BOWL_RADIUS: (*(f"r_max_{m.value}_mm" for m in Mode), "r_max_min_mm"),
}


def software_version() -> str:
    """The versions a result depends on: this package's and MuJoCo's."""
    try:
        own = metadata.version("afp-cell")
    except metadata.PackageNotFoundError:
        own = "unknown"
    return f"afp-cell {own}; mujoco {mujoco.__version__}"


@dataclass(frozen=True)
class Task:
    """What a worker needs for one evaluation: text and numbers only.

    Attributes:
        experiment: `Experiment` value.
        text: The scenario text, parameters applied.
        params: The parameters, by scenario key, in the key's unit.
        modes: Modes of the bowl-radius experiment.
        resolution_mm: Resolution of the bowl-radius search [mm].
        confirm: The bowl-radius search confirms its answers with simulated runs.
    """

    experiment: str
    text: str
    params: dict[str, Any]
    modes: tuple[str, ...] = ()
    resolution_mm: float = 1.0
    confirm: bool = True
    version: str = field(default_factory=software_version)

    @property
    def digest(self) -> str:
        """SHA-256 of everything the result depends on: the scenario text, parameters, options, version."""
        blob = json.dumps(asdict(self), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()


def load_scenario(text: str, folder: str | Path | None = None) -> scenario.Scenario:
    """Parse a scenario text as `scenario.load` parses a file (the file lives only while it is read).

    Args:
        text: The scenario TOML.
        folder: Where the file is written (a relative mesh path resolves there); a temporary folder if None.

    Raises:
        ConfigError: As `scenario.load`.
    """
    with tempfile.TemporaryDirectory(prefix="cell-study-", dir=folder) as tmp:
        path = Path(tmp) / "scenario.toml"
        path.write_text(text, encoding="utf-8")
        return scenario.load(path)


def run_metrics(summary: dict[str, Any], limits: dict[str, float]) -> dict[str, Any]:
    """The study figures of a `cell run` summary (`summary.json`), given each roller error's tolerance
    (`limits`, by summary key, in its unit).

    ``least_margin`` is the smallest of 1 − error / limit over the roller's normal, tracking and contact
    errors: 0.3 means every error is at most 70 % of its tolerance, a negative value that one fails.
    """
    margins = []
    for key in ("max_normal_error_deg", "max_tracking_error_mm", "max_contact_error_mm"):
        if summary.get(key) is not None:
            margins.append(1.0 - summary[key] / limits[key])
    return {
        "valid": summary["valid"],
        "mechanical_valid": summary["mechanical_valid"],
        "reachable": summary["reachable"],
        "cycle_time_s": summary["cycle_time_s"],
        "coverage_pct": summary["tow_quality"].get("coverage_pct"),
        "least_margin": min(margins) if margins else None,
        "max_normal_error_deg": summary.get("max_normal_error_deg"),
        "max_tracking_error_mm": summary.get("max_tracking_error_mm"),
    }


def _run(task: Task) -> tuple[dict[str, Any], dict[str, Any]]:
    sc = load_scenario(task.text)
    summary = pipeline.execute(sc).summary.as_dict()
    tol = sc.tolerances
    limits = {
        "max_normal_error_deg": tol.normal_error_deg,
        "max_tracking_error_mm": 1e3 * tol.tracking_error,
        "max_contact_error_mm": 1e3 * tol.contact_error,
    }
    return run_metrics(summary, limits), summary


def _bowl_radius(task: Task) -> tuple[dict[str, Any], dict[str, Any]]:
    sc = load_scenario(task.text)
    modes = [Mode(m) for m in task.modes]
    report = bowl_radius.bowl_radius(sc, modes, resolution=task.resolution_mm * 1e-3, confirm=task.confirm)
    result = report.as_dict()
    metrics: dict[str, Any] = {f"r_max_{m.value}_mm": result.get(f"{m.value}_mm") for m in Mode}
    metrics["r_max_min_mm"] = min(result[f"{m.value}_mm"] for m in modes)
    return metrics, result


def evaluate(task: Task) -> dict[str, Any]:
    """Run one evaluation; never raises.

    Returns:
        The row: hash, params, status (``ok`` or ``failed``), reason, metrics (by name; None when failed),
        result (`summary.json` of the run, or `cell bowl-radius --json`'s object), wall_s, text.
    """
    t0 = time.perf_counter()
    metrics: dict[str, Any] = {}
    result: dict[str, Any] = {}
    status, reason = "ok", ""
    try:
        metrics, result = (_bowl_radius if task.experiment == Experiment.BOWL_RADIUS.value else _run)(task)
    except ConfigError as exc:  # without the file: it names the evaluation's temporary copy
        status, reason = "failed", f"ConfigError: {ConfigError(None, exc.key, exc.value, exc.allowed)}"
    except CellError as exc:
        status, reason = "failed", f"{type(exc).__name__}: {' '.join(str(exc).split())}"
    except Exception as exc:  # a bug must not stop the study: its row says what and where
        where = traceback.extract_tb(exc.__traceback__)[-1]
        status = "failed"
        reason = f"internal error {type(exc).__name__}: {exc} ({Path(where.filename).name}:{where.lineno})"
    return {
        "hash": task.digest,
        "params": task.params,
        "status": status,
        "reason": reason,
        "metrics": metrics,
        "result": result,
        "wall_s": time.perf_counter() - t0,
        "text": task.text,
        "version": task.version,
    }
