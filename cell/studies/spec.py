"""Study files: TOML naming a base scenario (or the bowl-radius experiment), parameters, objective and search.

Every key is documented in `studies/README.md`. Parameter values are written into the scenario text in
the scenario key's own unit (``mandrel.radius_mm = 60`` is 60 mm): a study changes scenario files, not
their parsed SI values, so each evaluation is a scenario that `cell run` (or `cell bowl-radius`) runs as is.
An unknown key, a wrong type or a value out of range is a `ConfigError` naming the file, the key, the
value and what is allowed.
"""

from __future__ import annotations

import contextlib
import enum
import math
import re
import tomllib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from cell.config import Table, load_toml, within
from cell.errors import ConfigError
from cell.planning.decompose import Mode
from cell.resources import find_scenario
from cell.studies.evaluate import METRICS, Experiment, load_scenario
from cell.study.scenario import NAME_RE


class Search(enum.Enum):
    """How the points are chosen."""

    GRID = "grid"
    RANDOM = "random"
    TPE = "tpe"  # Optuna's tree-structured Parzen estimator


#: Largest number of evaluations a study may ask for (a grid's product, or `search.samples`).
MAX_EVALUATIONS = 100_000

#: A parameter key: dotted table names, each optionally indexed, e.g. ``layout.arm_base_mm[0]``.
_KEY_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\[\d+\])?(\.[A-Za-z_][A-Za-z0-9_]*(\[\d+\])?)*")


@dataclass(frozen=True)
class Parameter:
    """One scenario key a study varies.

    Attributes:
        key: The scenario key, e.g. ``mandrel.radius_mm`` or ``layout.arm_base_mm[0]``.
        values: The values a grid or a random search picks from (a list, or a range with its step);
            empty for bounds.
        bounds: (low, high) for a continuous parameter, in the key's unit; None for a list.
        integer: Bounds sample integers.
    """

    key: str
    values: tuple[Any, ...] = ()
    bounds: tuple[float, float] | None = None
    integer: bool = False

    @property
    def first(self) -> Any:
        """The value the study's first point uses (the list's first, the low bound)."""
        if self.bounds is not None:
            return int(self.bounds[0]) if self.integer else self.bounds[0]
        return self.values[0]


@dataclass(frozen=True)
class Constraint:
    """A metric's allowed interval; a boolean metric with neither bound must be true."""

    metric: str
    min: float | None = None
    max: float | None = None

    def holds(self, value: Any) -> bool:
        """Whether `value` (None when the evaluation failed) meets the constraint."""
        if value is None:
            return False
        if self.min is None and self.max is None:
            return bool(value)
        v = float(value)
        return (self.min is None or v >= self.min) and (self.max is None or v <= self.max)

    def violation(self, value: Any) -> float:
        """How far `value` is outside the constraint (0 inside; 1 for a failed or false value)."""
        if value is None or (self.min is None and self.max is None):
            return 0.0 if self.holds(value) else 1.0
        v = float(value)
        return max(
            0.0, (self.min - v) if self.min is not None else 0.0, (v - self.max) if self.max is not None else 0.0
        )


@dataclass(frozen=True)
class Study:
    """A parsed study file.

    Attributes:
        file: The study file.
        name: Study name.
        experiment: What an evaluation runs.
        scenario_file: The base scenario file.
        scenario_text: Its text (parameters are applied to it).
        modes: The bowl-radius experiment's modes.
        resolution_mm: The bowl-radius search's resolution [mm].
        confirm: The bowl-radius search confirms each answer with a simulated run.
        parameters: What varies.
        objective: The metric to optimise (it names the best point).
        maximize: Larger objective is better.
        constraints: What a feasible point must meet.
        search: How points are chosen.
        samples: Evaluations of a random or TPE search.
        batch: Points a TPE search proposes at once (its result does not depend on the workers).
        seed: Seed of the random and TPE searches.
    """

    file: Path
    name: str
    experiment: Experiment
    scenario_file: Path
    scenario_text: str
    modes: tuple[Mode, ...]
    resolution_mm: float
    confirm: bool
    parameters: tuple[Parameter, ...]
    objective: str
    maximize: bool
    constraints: tuple[Constraint, ...]
    search: Search
    samples: int
    batch: int
    seed: int


def studies_path() -> Path:
    """The folder of the bundled studies (the checkout's `studies/`, carried by the wheel as package data)."""
    return Path(str(resources.files("cell") / "_data" / "studies"))


def find_study(name_or_path: str | Path) -> Path:
    """The study file a command line names: an existing path wins, otherwise a bundled name (``smoke``).

    Raises:
        ConfigError: Neither a file nor a bundled study.
    """
    path = Path(name_or_path)
    with contextlib.suppress(OSError):
        if path.is_file():
            return path
    bundled = studies_path() / f"{str(name_or_path).removesuffix('.toml')}.toml"
    if bundled.is_file():
        return bundled
    names = ", ".join(sorted(p.stem for p in studies_path().glob("*.toml")))
    raise ConfigError(None, "study", str(name_or_path), f"an existing study file or a bundled name: {names}")


def _scenario_file(value: str, study_file: Path) -> Path:
    """A base scenario: a path relative to the study file, a path, or a bundled name."""
    beside = study_file.parent / value
    return beside if beside.is_file() else find_scenario(value)


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and within(v, -1e12, 1e12)


def _parameter(t: Table, where: str) -> Parameter:
    f = t.file
    key = t.string("key")
    if not _KEY_RE.fullmatch(key):
        raise ConfigError(
            f, f"{where}.key", key, 'a scenario key such as "mandrel.radius_mm" or "layout.arm_base_mm[0]"'
        )
    kinds = [k for k in ("values", "range", "bounds") if t.has(k)]
    if len(kinds) != 1:
        raise ConfigError(f, where, kinds, 'exactly one of "values" (a list), "range" (with "step") or "bounds"')
    kind = kinds[0]
    raw = t.data[kind]
    if kind == "values":
        if not isinstance(raw, list) or not raw or len(raw) > MAX_EVALUATIONS:
            raise ConfigError(f, f"{where}.values", raw, f"a list of 1 to {MAX_EVALUATIONS} scenario values")
        t.done()
        return Parameter(key, values=tuple(raw))
    if not isinstance(raw, list) or len(raw) != 2 or not all(_number(v) for v in raw) or raw[0] > raw[1]:
        raise ConfigError(f, f"{where}.{kind}", raw, "[low, high], two finite numbers with low <= high")
    lo, hi = raw
    integer = all(isinstance(v, int) for v in raw)
    if kind == "bounds":
        t.done()
        return Parameter(key, bounds=(lo, hi), integer=integer)
    step: Any = t.data.get("step")
    t.has("step")
    if step is None or not _number(step) or step <= 0:
        raise ConfigError(f, f"{where}.step", step, "a number > 0 (a range needs its step)")
    count = math.floor((hi - lo) / step + 1e-9) + 1
    if count > MAX_EVALUATIONS:
        raise ConfigError(f, f"{where}.step", step, f"a step giving at most {MAX_EVALUATIONS} values")
    t.done()
    if integer and isinstance(step, int):
        return Parameter(key, values=tuple(lo + i * step for i in range(count)))
    # Rounded to 12 digits, so that 0.1 steps read 0.3, not 0.30000000000000004, in the scenario text.
    return Parameter(key, values=tuple(round(lo + i * step, 12) for i in range(count)))


def load(path: str | Path) -> Study:
    """Parse and validate a study file, and check that its first point is a valid scenario.

    Raises:
        ConfigError: A bad key or value, naming the file, the key, the value and what is allowed.
    """
    path = Path(path)
    f = str(path)
    top = Table(load_toml(path), f, "")
    name = top.string("name", path.stem)
    if not NAME_RE.fullmatch(name) or ".." in name:
        raise ConfigError(f, "name", name, "a plain name: letters, digits, '.', '_' or '-', at most 64")
    top.string("description", "-")

    t = top.sub("base")
    experiment = Experiment(t.choice("experiment", [e.value for e in Experiment], "run"))
    scenario_file = _scenario_file(
        t.string("scenario", "bowl_paper" if experiment is Experiment.BOWL_RADIUS else None), path
    )
    mode_names = t.data.get("modes", [m.value for m in Mode])
    t.has("modes")
    if (
        not isinstance(mode_names, list)
        or not mode_names
        or any(m not in [x.value for x in Mode] for m in mode_names)
        or len(set(mode_names)) != len(mode_names)
    ):
        raise ConfigError(f, "base.modes", mode_names, "a list of distinct modes: still, paper, optimized")
    resolution_mm = round(t.number("resolution_mm", 1.0, lo=0.1, hi=10.0) * 1e3, 12)  # kept in mm, as the CLI's
    confirm = t.boolean("confirm", True)
    t.done()
    for extra in ("modes", "resolution_mm", "confirm"):
        if experiment is Experiment.RUN and extra in t.data:
            raise ConfigError(f, f"base.{extra}", t.data[extra], 'a key only of experiment = "bowl-radius"')

    raw_params = top.data.get("parameter", [])
    top.has("parameter")
    if not isinstance(raw_params, list) or not raw_params or len(raw_params) > 32:
        raise ConfigError(f, "parameter", raw_params, "1 to 32 [[parameter]] tables")
    parameters = tuple(_parameter(Table(p, f, f"parameter[{i}]"), f"parameter[{i}]") for i, p in enumerate(raw_params))
    keys = [p.key for p in parameters]
    if len(set(keys)) != len(keys):
        raise ConfigError(f, "parameter.key", keys, "each scenario key once")

    metrics = METRICS[experiment]
    t = top.sub("objective")
    default_metric = "r_max_min_mm" if experiment is Experiment.BOWL_RADIUS else "cycle_time_s"
    objective = t.choice("metric", metrics, default_metric)
    maximize = t.choice("goal", ("min", "max"), "max" if experiment is Experiment.BOWL_RADIUS else "min") == "max"
    t.done()

    raw_cons = top.data.get("constraint", [])
    top.has("constraint")
    if not isinstance(raw_cons, list):
        raise ConfigError(f, "constraint", raw_cons, "[[constraint]] tables")
    constraints = []
    for i, c in enumerate(raw_cons):
        ct = Table(c, f, f"constraint[{i}]")
        metric = ct.choice("metric", metrics)
        lo = ct.number("min", lo=-1e12, hi=1e12) if ct.has("min") else None
        hi = ct.number("max", lo=-1e12, hi=1e12) if ct.has("max") else None
        ct.done()
        constraints.append(Constraint(metric, lo, hi))

    t = top.sub("search")
    search = Search(t.choice("kind", [s.value for s in Search], "grid"))
    samples = t.number("samples", 16, lo=1, hi=MAX_EVALUATIONS, integer=True)
    batch = t.number("batch", 4, lo=1, hi=256, integer=True)
    seed = t.number("seed", 0, lo=0, hi=2**32 - 1, integer=True)
    t.done()
    top.done()
    if search is Search.GRID:
        for i, p in enumerate(parameters):
            if p.bounds is not None:
                raise ConfigError(
                    f,
                    f"parameter[{i}].bounds",
                    list(p.bounds),
                    'a list or a range for a grid search (bounds need kind = "random" or "tpe")',
                )
        size = math.prod(len(p.values) for p in parameters)
        if size > MAX_EVALUATIONS:
            raise ConfigError(f, "parameter", f"a grid of {size} points", f"at most {MAX_EVALUATIONS} points")

    study = Study(
        file=path,
        name=name,
        experiment=experiment,
        scenario_file=scenario_file,
        scenario_text=scenario_file.read_text(encoding="utf-8-sig"),
        modes=tuple(Mode(m) for m in mode_names),
        resolution_mm=resolution_mm,
        confirm=confirm,
        parameters=parameters,
        objective=objective,
        maximize=maximize,
        constraints=tuple(constraints),
        search=search,
        samples=samples,
        batch=batch,
        seed=seed,
    )
    _check_first_point(study)
    return study


def _check_first_point(study: Study) -> None:
    """The first point must be a scenario `cell` accepts: an unknown key fails here, before any work."""
    point = {p.key: p.first for p in study.parameters}
    try:
        text = materialize(study, point)
        load_scenario(text, study.scenario_file.parent)
    except ConfigError as exc:
        key = exc.key if exc.key in point else next(iter(point))
        index = next((i for i, p in enumerate(study.parameters) if p.key == key), 0)
        raise ConfigError(
            str(study.file),
            f"parameter[{index}].key",
            key,
            f"a scenario key and value that {study.scenario_file.name} accepts "
            f"({ConfigError(None, exc.key, exc.value, exc.allowed)})",
        ) from None


def _tokens(key: str) -> list[str | int]:
    out: list[str | int] = []
    for part in key.split("."):
        name, _, index = part.partition("[")
        out.append(name)
        if index:
            out.append(int(index.rstrip("]")))
    return out


def set_key(data: dict[str, Any], key: str, value: Any) -> None:
    """Set a dotted, optionally indexed key in parsed TOML (tables are created as needed).

    Raises:
        ConfigError: The key runs through a value that is not a table, or indexes past a list.
    """
    tokens = _tokens(key)
    node: Any = data
    for tok, nxt in zip(tokens[:-1], tokens[1:], strict=True):
        if isinstance(tok, int):
            if not isinstance(node, list) or tok >= len(node):
                raise ConfigError(None, key, value, f"an index into an existing list (index {tok})")
            node = node[tok]
        else:
            if not isinstance(node, dict):
                raise ConfigError(None, key, value, f"a key inside a table ({tok})")
            node = node.setdefault(tok, [] if isinstance(nxt, int) else {})
    last = tokens[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise ConfigError(None, key, value, f"an index into an existing list (index {last})")
        node[last] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ConfigError(None, key, value, f"a key inside a table ({last})")


def materialize(study: Study, point: dict[str, Any]) -> str:
    """The scenario text of one point: the base scenario with each parameter set (TOML, keys sorted as read).

    A list index the base does not hold is filled from the scenario's default (`layout.arm_base_mm[0]`
    on a scenario without `arm_base_mm` starts from `[100, 350, 100]`). A relative mesh path is made
    absolute, so the text runs from any folder.
    """
    data = tomllib.loads(study.scenario_text)
    for key, value in point.items():
        _fill_default_list(data, key)
        set_key(data, key, _plain(value))
    mandrel = data.get("mandrel")
    if isinstance(mandrel, dict) and isinstance(mandrel.get("path"), str):
        mandrel["path"] = str((study.scenario_file.parent / mandrel["path"]).resolve())
    return tomli_w.dumps(data)


#: Scenario lists a parameter may index without the base holding them, with their defaults
#: (`scenarios/README.md`, `[layout]`).
_LIST_DEFAULTS = {"layout.arm_base_mm": [100.0, 350.0, 100.0], "layout.platform_base_mm": [0.0, 0.0, 60.0]}


def _fill_default_list(data: dict[str, Any], key: str) -> None:
    name = key.split("[", maxsplit=1)[0]
    if "[" not in key or name not in _LIST_DEFAULTS:
        return
    table, _, leaf = name.rpartition(".")
    node = data.setdefault(table, {})
    if isinstance(node, dict) and leaf not in node:
        node[leaf] = list(_LIST_DEFAULTS[name])


def _plain(value: Any) -> Any:
    """numpy scalars as Python numbers (TOML writes only these)."""
    return value.item() if isinstance(value, np.generic) else value


def grid(parameters: Sequence[Parameter]) -> Iterator[dict[str, Any]]:
    """Every point of a grid, the last parameter varying fastest."""
    for combo in np.ndindex(*(len(p.values) for p in parameters)):
        yield {p.key: p.values[i] for p, i in zip(parameters, combo, strict=True)}


def random_points(parameters: Sequence[Parameter], count: int, seed: int) -> list[dict[str, Any]]:
    """`count` points drawn with numpy's PCG64 seeded by `seed`: uniform in bounds, uniform among values."""
    rng = np.random.default_rng(seed)
    points = []
    for _ in range(count):
        point: dict[str, Any] = {}
        for p in parameters:
            if p.bounds is None:
                point[p.key] = p.values[int(rng.integers(len(p.values)))]
            elif p.integer:
                point[p.key] = int(rng.integers(int(p.bounds[0]), int(p.bounds[1]) + 1))
            else:
                point[p.key] = float(rng.uniform(*p.bounds))
        points.append(point)
    return points
