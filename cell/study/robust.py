"""`cell run --perturb N`: the nominal program run on N perturbed cells, and the worst case of each check.

The program is planned once, on the nominal cell: the controller does not know the perturbation (the
runner's feed-forward comes from the nominal model, `runner.run(plant=...)`). Each perturbed plant is the
nominal composition with `cell.sim.perturb`'s edits, drawn from (seed, model index) within the scenario's
`[perturb]` bounds, and simulated and checked by `pipeline.execute`, as the nominal run is.

`robust` is the AND of `valid` over every model, the nominal one and the N perturbed ones (a physics fault
in a perturbed model fails it); `mechanical_robust` the same of `mechanical_valid`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

from cell.errors import ConfigError, PhysicsError
from cell.sim import perturb
from cell.sim.workcell import Workcell, compile_cell
from cell.study import pipeline
from cell.study.pipeline import Outcome
from cell.study.scenario import Scenario, Tolerances

#: Most perturbed models one run may ask for (a larger population is a design study: `cell study`).
MAX_MODELS = 100
#: The subfolder of the results that holds one summary per perturbed model.
FOLDER = "perturbed"
#: Summary keys that measure the computer, not the run: left out when runs are compared.
TIMING_KEYS = ("wall_time_s", "sim_wall_time_s", "realtime_factor")


@dataclass(frozen=True)
class Figure:
    """How a machine check reads in `summary.json`: its figure, unit and limit (larger is worse)."""

    value: Callable[[dict], float | None]
    unit: str
    limit: Callable[[Tolerances], float]


#: The machine checks with a figure. A check not listed (a newer one) is reported by its verdict alone.
FIGURES: dict[str, Figure] = {
    "normal_error": Figure(lambda s: s.get("max_normal_error_deg"), "deg", lambda t: t.normal_error_deg),
    "tracking_error": Figure(lambda s: s.get("max_tracking_error_mm"), "mm", lambda t: 1e3 * t.tracking_error),
    "contact_error": Figure(lambda s: s.get("max_contact_error_mm"), "mm", lambda t: 1e3 * t.contact_error),
    "chain_residual": Figure(lambda s: s.get("max_chain_residual_mm"), "mm", lambda t: 1e3 * t.chain_residual),
    "collisions": Figure(lambda s: float(len(s.get("collisions", []))), "pairs", lambda t: 0.0),
    "warnings": Figure(lambda s: float(sum(s.get("warnings", {}).values())), "", lambda t: 0.0),
}
#: The row of physics faults (a perturbed run stopped by a `PhysicsError`).
FAULT = "physics_fault"


@dataclass(frozen=True)
class ModelRun:
    """One perturbed model's run.

    Attributes:
        draw: Its perturbation.
        summary: Its verdict (`summary.json`'s content); None when a physics fault stopped it.
        fault: The fault's diagnosis, or None.
    """

    draw: perturb.Draw
    summary: dict | None
    fault: str | None = None

    @property
    def valid(self) -> bool:
        return self.summary is not None and bool(self.summary["valid"])

    @property
    def mechanical_valid(self) -> bool:
        return self.summary is not None and bool(self.summary["mechanical_valid"])

    def as_dict(self) -> dict[str, object]:
        """The model's `perturbed/model_NN.json`: its perturbation, and its summary or its fault."""
        out: dict[str, object] = {"perturbation": self.draw.as_dict(), "fault": self.fault}
        if self.summary is not None:
            out.update(self.summary)
        return out


@dataclass(frozen=True)
class Row:
    """One check, nominal against the worst perturbed model.

    Attributes:
        check: Check name (as in `summary.json`'s `checks`).
        unit: Unit of the figures ("" for a count or a verdict alone).
        limit: The check's limit in that unit (passes below it); None for a verdict alone.
        nominal: The nominal figure; None when the check has none.
        nominal_ok: The nominal model passes.
        worst: The worst figure over the perturbed models (the failing ones first); None likewise.
        worst_model: The model it comes from (1..N); None when no model ran.
        worst_ok: Every perturbed model passes.
        failed_models: The perturbed models that fail the check.
    """

    check: str
    unit: str
    limit: float | None
    nominal: float | None
    nominal_ok: bool
    worst: float | None
    worst_model: int | None
    worst_ok: bool
    failed_models: tuple[int, ...]

    def as_dict(self) -> dict[str, object]:
        return {**asdict(self), "failed_models": list(self.failed_models)}


@dataclass(frozen=True)
class Robustness:
    """The worst case over N perturbed models (`summary.json`'s `perturbed` section, `as_dict`).

    Attributes:
        models: N.
        seed: The draws' seed.
        bounds: The perturbation bounds.
        rows: One per machine check, plus `physics_fault` when a perturbed run faulted.
        runs: Every perturbed model's run, in order.
        robust: Every model, nominal and perturbed, is valid.
        mechanical_robust: Every model passes the machine checks.
        skipped: Why no perturbed model was run (the nominal program is not executable), or None.
    """

    models: int
    seed: int
    bounds: perturb.Bounds
    rows: tuple[Row, ...]
    runs: tuple[ModelRun, ...]
    robust: bool
    mechanical_robust: bool
    skipped: str | None = None

    def as_dict(self) -> dict[str, object]:
        return {
            "models": self.models,
            "seed": self.seed,
            "bounds": self.bounds.as_dict(),
            "robust": self.robust,
            "mechanical_robust": self.mechanical_robust,
            "skipped": self.skipped,
            "checks": [r.as_dict() for r in self.rows],
            "faults": [{"model": r.draw.index, "fault": r.fault} for r in self.runs if r.fault is not None],
        }


def check_models(n: int, scenario: Scenario) -> int:
    """A `--perturb` value, checked: an integer in 1..`MAX_MODELS` whose runs fit the work budget.

    Raises:
        ConfigError: Out of range, or the N + 1 runs' simulated steps over `budget.max_steps`.
    """
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_MODELS:
        raise ConfigError(None, "--perturb", n, f"an integer in 1 .. {MAX_MODELS} (perturbed models)")
    est = scenario.work()
    if (n + 1) * est.steps > scenario.budget.max_steps:
        most = max(0, scenario.budget.max_steps // max(est.steps, 1) - 1)
        raise ConfigError(
            None,
            "--perturb",
            n,
            f"at most {most} models: {n + 1} runs of about {est.steps:.3g} simulated steps are over "
            f"budget.max_steps = {scenario.budget.max_steps:.3g} (raise it in the scenario's [budget] table "
            "if you mean it)",
        )
    return n


def check_seed(seed: int) -> int:
    """A `--perturb-seed` value, checked: an integer in 0 .. 2**63 - 1."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ConfigError(None, "--perturb-seed", seed, "an integer in 0 .. 2**63 - 1")
    return seed


def run(
    outcome: Outcome,
    n: int,
    seed: int = 0,
    progress: Callable[[float], None] | None = None,
    cell: Workcell | None = None,
) -> Robustness:
    """Run the nominal program on `n` perturbed cells and compare each check's worst case with the nominal.

    Args:
        outcome: The nominal run (`pipeline.execute`): its scenario (whose `perturb_bounds` bound the
            draws), path, program and verdict.
        n: Perturbed models.
        seed: Seed of the draws; model i is drawn from (seed, i).
        progress: Called with the fraction of models done.
        cell: The nominal cell the program was planned on (default: compiled again from the scenario,
            which gives the same model).
    """
    scenario, program, nominal = outcome.scenario, outcome.planned, outcome.summary
    bounds = scenario.perturb_bounds
    if program is None:
        raise ValueError("robust.run needs a planned outcome (pipeline.execute), not a replayed export")
    # The planned program, not the simulated one: `execute` adds the press holds to what it is given.
    if not program.valid or nominal.simulated is None:
        why = "the nominal program is not executable: nothing was simulated, on any model"
        return compare(scenario.tolerances, nominal.as_dict(), list(FIGURES), (), n, seed, bounds, why)
    cell = cell or compile_cell(pipeline.cell_config(scenario))
    planned = (outcome.path, program, cell)
    runs = []
    for i in range(1, n + 1):
        draw = perturb.draw(cell.model, bounds, seed, i)
        step = None if progress is None else _share(progress, i - 1, n)
        try:
            perturbed = pipeline.execute(scenario, step, planned, plant=perturb.plant(cell.config, draw))
        except PhysicsError as exc:
            runs.append(ModelRun(draw, None, str(exc)))
        else:
            runs.append(ModelRun(draw, perturbed.summary.as_dict()))
    machine = list(nominal.simulated.checks)
    return compare(scenario.tolerances, nominal.as_dict(), machine, tuple(runs), n, seed, bounds)


def _share(progress: Callable[[float], None], done: int, n: int) -> Callable[[float], None]:
    return lambda f: progress((done + f) / n)


def compare(
    tol: Tolerances,
    nominal: dict,
    machine: list[str],
    runs: tuple[ModelRun, ...],
    n: int,
    seed: int,
    bounds: perturb.Bounds,
    skipped: str | None = None,
) -> Robustness:
    """The worst case of each machine check (`machine`, by name) over `runs`, beside `nominal` (a
    `summary.json` dict); the process checks are the plan's, the same on every model."""
    done = [(r.draw.index, r.summary) for r in runs]
    rows = [_row(name, nominal, done, tol) for name in machine]
    faulted = tuple(r.draw.index for r in runs if r.fault is not None)
    if faulted:
        rows.append(Row(FAULT, "", None, None, True, None, faulted[0], False, faulted))
    return Robustness(
        models=n,
        seed=seed,
        bounds=bounds,
        rows=tuple(rows),
        runs=runs,
        robust=skipped is None and bool(nominal.get("valid")) and all(r.valid for r in runs),
        mechanical_robust=skipped is None
        and bool(nominal.get("mechanical_valid"))
        and all(r.mechanical_valid for r in runs),
        skipped=skipped,
    )


def _row(name: str, nominal: dict, runs: list[tuple[int, dict | None]], tol: Tolerances) -> Row:
    fig = FIGURES.get(name)
    ok_nominal = bool(nominal.get("checks", {}).get(name, False))
    failed = tuple(i for i, s in runs if s is not None and not s["checks"].get(name, False))
    if fig is None:
        worst_model = failed[0] if failed else (runs[0][0] if runs else None)
        return Row(name, "", None, None, ok_nominal, None, worst_model, not failed, failed)
    scored = [(i, fig.value(s)) for i, s in runs if s is not None]
    # The worst: a failing model before a passing one, then the largest figure (None: no figure).
    pick = max(
        scored,
        key=lambda x: (x[0] in failed, -1.0 if x[1] is None else x[1], -x[0]),
        default=(None, None),
    )
    return Row(
        check=name,
        unit=fig.unit,
        limit=fig.limit(tol),
        nominal=fig.value(nominal) if name in nominal.get("checks", {}) else None,
        nominal_ok=ok_nominal,
        worst=pick[1],
        worst_model=pick[0],
        worst_ok=not failed,
        failed_models=failed,
    )


def worst_line(result: Robustness) -> str:
    """One line: the verdict over the models and the worst perturbed check (failing first, then the one
    nearest its limit), with its figure, its nominal figure and the model."""
    head = f"{'robust' if result.robust else 'not robust'} over {result.models} perturbed models"
    if result.skipped:
        return f"{head}: {result.skipped}"
    fault = next((r for r in result.rows if r.check == FAULT), None)
    if fault is not None:
        first = next(r for r in result.runs if r.fault is not None)
        return f"{head}: model {first.draw.index} stopped by a physics fault ({first.fault})"

    def badness(r: Row) -> tuple[bool, float]:
        if r.worst is None or r.limit is None:
            return (not r.worst_ok, 0.0)
        ratio = r.worst / r.limit if r.limit > 0 else (float("inf") if r.worst > 0 else 0.0)
        return (not r.worst_ok, ratio)

    rows = [r for r in result.rows if r.worst_model is not None]
    if not rows:
        return head
    w = max(rows, key=badness)
    verdict = "fails" if not w.worst_ok else "passes"
    if w.worst is None:
        return f"{head}: worst {w.check} {verdict} in model {w.worst_model}"
    nominal = "-" if w.nominal is None else f"{w.nominal:.4g}"
    limit = "none allowed" if w.limit == 0 else f"limit < {w.limit:.4g} {w.unit}"
    return (
        f"{head}: worst {w.check} {w.worst:.4g} {w.unit} in model {w.worst_model} (nominal {nominal}, "
        f"{limit}) {verdict}"
    ).replace("  ", " ")


def write(result: Robustness, folder: Path) -> None:
    """Write `perturbed/model_NN.json` per model and add the `perturbed` section and the `robust` verdict
    to `folder`'s `summary.json` (`pipeline.write` has written it)."""
    sub = folder / FOLDER
    sub.mkdir(exist_ok=True)
    width = max(2, len(str(result.models)))
    for r in result.runs:
        text = json.dumps(r.as_dict(), indent=2, allow_nan=False) + "\n"
        (sub / f"model_{r.draw.index:0{width}d}.json").write_text(text)
    path = folder / "summary.json"
    summary = json.loads(path.read_text())
    summary["robust"] = result.robust
    summary["perturbed"] = result.as_dict()
    path.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")


def comparable(summary: dict) -> dict:
    """A summary without its timing keys (`TIMING_KEYS`): what two runs of the same model must share."""
    return {k: v for k, v in summary.items() if k not in TIMING_KEYS}
