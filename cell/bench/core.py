"""Benchmark rows for `cell bench`: medians of several timed runs, with ratios against goals."""

from __future__ import annotations

import importlib
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field

#: Benchmark modules, each with `rows(repeats) -> list[Row]`.
SUITES = (
    "cell.bench.arm",
    "cell.bench.platform",
    "cell.cobot3dp.bench",
    "cell.bench.run",
    "cell.bench.bowl_radius",
    "cell.bench.study",
    "cell.bench.workspace",
    "cell.bench.render",
    "cell.bench.memory",
    "cell.bench.layup",
    "cell.bench.mesh",
)


@dataclass(frozen=True)
class Row:
    """One benchmark figure.

    Attributes:
        name: Row key, e.g. ``arm_ik_poses_per_s``.
        value: The measured median.
        unit: Unit of ``value``.
        goal: The goal from the issue, or None.
        higher_is_better: Direction of the goal.
        extra: Further figures (success rate, iteration counts, all samples).
    """

    name: str
    value: float
    unit: str
    goal: float | None = None
    higher_is_better: bool = True
    extra: dict = field(default_factory=dict)

    @property
    def meets_goal(self) -> bool | None:
        if self.goal is None:
            return None
        return self.value >= self.goal if self.higher_is_better else self.value <= self.goal

    @property
    def ratio_to_goal(self) -> float | None:
        """value / goal where higher is better, goal / value otherwise: >= 1 means the goal is met."""
        if self.goal is None or self.value == 0:
            return None
        return self.value / self.goal if self.higher_is_better else self.goal / self.value

    def as_dict(self) -> dict:
        return {
            "value": self.value,
            "unit": self.unit,
            "goal": self.goal,
            "meets_goal": self.meets_goal,
            "ratio_to_goal": self.ratio_to_goal,
            **self.extra,
        }


def median_time(fn: Callable[[], object], repeats: int) -> tuple[float, list[float]]:
    """Median wall time of ``fn()`` over ``repeats`` runs, after one warm-up run.

    Returns:
        (median [s], all samples [s]).
    """
    fn()
    samples = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples), samples


def run(repeats: int = 5, only: tuple[str, ...] = ()) -> list[Row]:
    """Run every suite (or those whose module name ends with one of ``only``)."""
    rows: list[Row] = []
    for name in SUITES:
        if only and not any(name.endswith(o) for o in only):
            continue
        rows.extend(importlib.import_module(name).rows(repeats))
    return rows
