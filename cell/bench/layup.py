"""Tow-level planning speed: `plan_tows_overhead`, tow-level over course-level planning (issue 13, item 9)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from functools import partial

from cell.bench.core import Row
from cell.layup import paths, tows
from cell.resources import scenarios_path
from cell.study import scenario


def _wall(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def paired_ratio(
    base: Callable[[], object], other: Callable[[], object], repeats: int
) -> tuple[float, list[float], list[float]]:
    """Median of ``other``'s time over ``base``'s, the two timed back to back in each of ``repeats`` runs
    (after one warm-up of each), so that a change of the machine's load between them cancels out.

    Returns:
        (the median ratio, ``base``'s samples [s], ``other``'s samples [s]).
    """
    base(), other()
    a, b = [], []
    for _ in range(max(1, repeats)):
        a.append(_wall(base))
        b.append(_wall(other))
    return statistics.median(y / x for x, y in zip(a, b, strict=True)), a, b


def rows(repeats: int) -> list[Row]:
    """The ratio of `cell.layup.tows.plan` to `cell.layup.paths.plan` on the plate and the mesh (goal 2)."""
    ratios: list[float] = []
    extra: dict[str, float | list[float]] = {}
    for name in ("plane", "mesh"):
        sc = scenario.load(scenarios_path() / f"{name}.toml")
        ratio, course, tow = paired_ratio(
            partial(paths.plan, sc.mandrel, sc.layup), partial(tows.plan, sc.mandrel, sc.layup), repeats
        )
        ratios.append(ratio)
        extra[f"{name}_course_s"], extra[f"{name}_tows_s"] = statistics.median(course), statistics.median(tow)
    extra["ratios"] = ratios
    return [Row("plan_tows_overhead", max(ratios), "ratio", goal=2.0, higher_is_better=False, extra=extra)]
