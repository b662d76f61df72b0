"""The study engine's speed: parallel efficiency of evaluations on 2 workers (goal >= 0.8 on 2 cores) and
the fixed cost of starting Ray and running a first task (goal <= 5 s)."""

from __future__ import annotations

import importlib.util
import os
import statistics
import time

from cell.bench import Row
from cell.studies import driver, spec
from cell.studies.engine import Engine
from cell.studies.evaluate import evaluate

#: The study whose evaluations are timed: the smoke grid (four `cell run`s of small bowls).
STUDY = "smoke.toml"


def first_task(_: object) -> str:
    """What a worker does before its first evaluation: import the pipeline (a Ray task)."""
    from cell.study import pipeline  # noqa: PLC0415 (the import is what is timed)

    return pipeline.__name__


def overhead_s() -> float:
    """Wall time from nothing to a first task's result: start Ray, start a worker, import `cell` there [s]."""
    t0 = time.perf_counter()
    with Engine(workers=1) as engine:
        list(engine.map(first_task, [None]))
        elapsed = time.perf_counter() - t0
    return elapsed


def rates(study_file: str = STUDY) -> tuple[float, float]:
    """Evaluations per second of the study's points (each twice) on 1 and on 2 workers, on one warm Ray of 2 CPUs."""
    study = spec.load(spec.find_study(study_file))
    # Each point twice: eight evaluations, so that two workers finish together more nearly.
    tasks = [driver.task(study, p) for p in spec.grid(study.parameters)] * 2
    out = []
    with Engine(workers=2) as engine:
        list(engine.map(first_task, [None, None]))  # both workers started and warm
        for n in (1, 2):
            engine.workers = n
            t0 = time.perf_counter()
            rows = [r for _, r, _ in engine.map(evaluate, tasks)]
            out.append(len(rows) / (time.perf_counter() - t0))
    return out[0], out[1]


def rows(repeats: int) -> list[Row]:
    if importlib.util.find_spec("ray") is None:
        return []  # the study extra is not installed: nothing to time
    overheads = [overhead_s() for _ in range(max(1, min(repeats, 3)))]
    one, two = rates()
    # Other work on the machine takes cores from the workers: the figures hold for a load below the cores.
    load = os.getloadavg()[0]
    return [
        Row(
            "study_parallel_efficiency",
            two / one / 2.0,
            "ratio",
            goal=0.8,
            extra={
                "evals_per_s_1_worker": one,
                "evals_per_s_2_workers": two,
                "study": f"studies/{STUDY}",
                "load_average_1min": load,
            },
        ),
        Row(
            "study_overhead_s",
            statistics.median(overheads),
            "s",
            goal=5.0,
            higher_is_better=False,
            extra={"samples_s": overheads, "load_average_1min": load},
        ),
    ]
