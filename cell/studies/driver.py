"""A study's points, evaluated on the engine, each result stored as soon as it finishes.

Each evaluation is kept in ``DIR/evals/<sha256>.json``, the hash of its scenario text, parameters, options
and software version (`evaluate.Task.digest`), written whole (a temporary file renamed into place). A
study rerun with the same folder evaluates only the points whose file is missing. A grid and a random
search know their points beforehand; a TPE search proposes `batch` points at a time and learns from them
in proposal order, so its points, like the others', depend on the seed only, never on the workers or on
which evaluations were already stored.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from cell.planning.decompose import Mode
from cell.studies.engine import Engine
from cell.studies.evaluate import Task, evaluate, load_scenario
from cell.studies.spec import Search, Study, grid, materialize, random_points
from cell.study import bowl_radius

#: Folder of the stored evaluations inside a study's results folder.
EVALS = "evals"

#: Called after each evaluation: (done, failed, total).
Progress = Callable[[int, int, int], None]


class Store:
    """The evaluations stored in a folder, one JSON file per content hash."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def get(self, digest: str) -> dict[str, Any] | None:
        """The stored row of `digest`, or None (also for a damaged file, which is then recomputed)."""
        try:
            row = json.loads((self.folder / f"{digest}.json").read_text())
        except (OSError, ValueError, UnicodeDecodeError):
            return None
        return row if isinstance(row, dict) and row.get("hash") == digest else None

    def put(self, row: dict[str, Any]) -> None:
        """Store a row whole: written to a temporary file, then renamed into place."""
        self.folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".", suffix=".tmp", dir=self.folder)
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(json.dumps(row, indent=1, allow_nan=False) + "\n")
            os.replace(tmp, self.folder / f"{row['hash']}.json")
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise

    def __len__(self) -> int:
        return sum(1 for _ in self.folder.glob("*.json")) if self.folder.is_dir() else 0


def task(study: Study, point: dict[str, Any]) -> Task:
    """The task of one point of a study."""
    return Task(
        experiment=study.experiment.value,
        text=materialize(study, point),
        params=dict(point),
        modes=tuple(m.value for m in study.modes),
        resolution_mm=study.resolution_mm,
        confirm=study.confirm,
    )


def _failed(t: Task, exc: BaseException) -> dict[str, Any]:
    """The row of a task that Ray could not run (a worker that died, an out-of-memory kill)."""
    return {
        "hash": t.digest,
        "params": t.params,
        "status": "failed",
        "reason": f"engine: {type(exc).__name__}: {' '.join(str(exc).split())[:300]}",
        "metrics": {},
        "result": {},
        "wall_s": None,
        "text": t.text,
        "version": t.version,
    }


class Counter:
    """Evaluations done, failed and computed (not read back), reported to `progress` after each."""

    def __init__(self, total: int, progress: Progress | None) -> None:
        self.total, self.done, self.failed, self.progress = total, 0, 0, progress
        self.computed = 0

    def add(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failed += row["status"] != "ok"
        if self.progress:
            self.progress(self.done, self.failed, self.total)


def evaluate_all(
    tasks: Sequence[Task], engine: Engine, store: Store, counter: Counter, limit: int | None = None
) -> list[dict[str, Any]]:
    """The rows of `tasks`, in order: stored ones read back, the others evaluated on the engine and stored.

    Args:
        limit: Evaluate at most this many missing tasks (the rest are returned as None); for tests that
            stop a study part-way.
    """
    rows: list[dict[str, Any] | None] = [store.get(t.digest) for t in tasks]
    for row in rows:
        if row is not None:
            counter.add(row)
    missing = [i for i, r in enumerate(rows) if r is None]
    if limit is not None:
        missing = missing[:limit]
    for j, value, error in engine.map(evaluate, [tasks[i] for i in missing]):
        i = missing[j]
        row = value if error is None else _failed(tasks[i], error)
        if error is None:  # an engine failure is not the point's: a rerun tries it again
            store.put(row)
            counter.computed += 1
        rows[i] = row
        counter.add(row)
    return [r for r in rows if r is not None]


def run(
    study: Study, engine: Engine, folder: Path, progress: Progress | None = None, limit: int | None = None
) -> tuple[list[dict[str, Any]], int]:
    """Evaluate a study's points.

    Args:
        study: The study.
        engine: A started engine.
        folder: Where evaluations are stored (`EVALS` inside the results folder).
        progress: Called after each evaluation with (done, failed, total).
        limit: Evaluate at most this many points not stored yet (tests: a study stopped part-way).

    Returns:
        The rows in the order the points were proposed, and how many were computed (not read back).
    """
    store = Store(folder)
    if study.search is Search.TPE:
        return _tpe(study, engine, store, progress, limit)
    if study.search is Search.GRID:
        points = list(grid(study.parameters))
    else:
        points = random_points(study.parameters, study.samples, study.seed)
    counter = Counter(len(points), progress)
    rows = evaluate_all([task(study, p) for p in points], engine, store, counter, limit)
    return rows, counter.computed


def score(study: Study, row: dict[str, Any]) -> float | None:
    """The row's objective (None when it failed, has no value or breaks a constraint)."""
    if row["status"] != "ok":
        return None
    m = row["metrics"]
    value = m.get(study.objective)
    if value is None or not all(c.holds(m.get(c.metric)) for c in study.constraints):
        return None
    return float(value)


def _tpe(
    study: Study, engine: Engine, store: Store, progress: Progress | None, limit: int | None
) -> tuple[list[dict[str, Any]], int]:
    """Optuna's TPE, asked `batch` points at a time; infeasible points are told through its constraints."""
    import optuna  # noqa: PLC0415 (an optional dependency of the study extra)

    optuna.logging.set_verbosity(optuna.logging.WARNING)

    def violations(trial: optuna.trial.FrozenTrial) -> Sequence[float]:
        return trial.user_attrs.get("violations", [1.0])

    sampler = optuna.samplers.TPESampler(
        seed=study.seed, constraints_func=violations if study.constraints else None, n_startup_trials=study.batch
    )
    opt = optuna.create_study(direction="maximize" if study.maximize else "minimize", sampler=sampler)
    counter = Counter(study.samples, progress)
    rows: list[dict[str, Any]] = []
    while len(rows) < study.samples:
        if limit is not None and counter.computed >= limit:
            break
        trials = [opt.ask() for _ in range(min(study.batch, study.samples - len(rows)))]
        points = [_suggest(study, t) for t in trials]
        left = None if limit is None else limit - counter.computed
        batch = evaluate_all([task(study, p) for p in points], engine, store, counter, left)
        if len(batch) < len(trials):
            rows.extend(batch)
            break
        for trial, row in zip(trials, batch, strict=True):
            rows.append(row)
            m = row["metrics"]
            value = m.get(study.objective)
            if row["status"] != "ok" or value is None:
                opt.tell(trial, state=optuna.trial.TrialState.FAIL)
                continue
            trial.set_user_attr("violations", [c.violation(m.get(c.metric)) for c in study.constraints])
            opt.tell(trial, float(value))
    return rows, counter.computed


def _suggest(study: Study, trial: Any) -> dict[str, Any]:
    point: dict[str, Any] = {}
    for p in study.parameters:
        if p.bounds is None:
            # By index: Optuna's categorical choices must be plain scalars, scenario values may be lists.
            point[p.key] = p.values[trial.suggest_categorical(p.key, list(range(len(p.values))))]
        elif p.integer:
            point[p.key] = trial.suggest_int(p.key, int(p.bounds[0]), int(p.bounds[1]))
        else:
            point[p.key] = trial.suggest_float(p.key, *p.bounds)
    return point


def best(study: Study, rows: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """The feasible row with the best objective (the first such in proposal order on a tie)."""
    scored = [(s, i) for i, r in enumerate(rows) if (s := score(study, r)) is not None]
    if not scored:
        return None
    sign = -1.0 if study.maximize else 1.0
    return rows[min(scored, key=lambda si: (sign * si[0], si[1]))[1]]


def mode_task(item: tuple[str, str, float, bool]) -> bowl_radius.ModeResult:
    """One mode of `cell bowl-radius` from a scenario text (a Ray task: text in, result out)."""
    text, mode, resolution, confirm = item
    return bowl_radius.one_mode(load_scenario(text), Mode(mode), resolution, confirm=confirm)


def bowl_radius_on(
    engine: Engine, text: str, modes: Sequence[Mode], resolution: float, confirm: bool = True
) -> bowl_radius.Report:
    """`cell bowl-radius --workers N`: each mode's search and its confirming runs as one Ray task.

    Each mode searches from the bottom of the range (the serial search starts a mode at the previous
    mode's answer), so the answers are those of the serial search wherever reach is lost once as R grows.
    """
    t0 = time.perf_counter()
    items = [(text, m.value, resolution, confirm) for m in modes]
    results: list[bowl_radius.ModeResult | None] = [None] * len(items)
    for i, value, error in engine.map(mode_task, items):
        if error is not None:
            raise error
        results[i] = value
    sc = load_scenario(text)
    done = tuple(r for r in results if r is not None)
    return bowl_radius.Report(done, resolution, time.perf_counter() - t0, sc.layout)
