"""The headline search's speed: wall time of the three-mode bowl-radius search (goal <= 60 s)."""

from __future__ import annotations

import statistics

from cell.bench import Row
from cell.resources import scenarios_path
from cell.study import bowl_radius, scenario


def rows(repeats: int) -> list[Row]:
    sc = scenario.load(scenarios_path() / "bowl_paper.toml")
    times, last = [], None
    for _ in range(max(1, min(repeats, 3))):  # a search takes about a minute; three is plenty for a median
        last = bowl_radius.bowl_radius(sc)
        times.append(last.wall_time)
    assert last is not None  # at least one repeat ran
    result = last.as_dict()
    return [
        Row(
            "bowl_radius_s",
            statistics.median(times),
            "s",
            goal=60.0,
            higher_is_better=False,
            extra={
                "samples_s": times,
                "still_mm": result["still_mm"],
                "paper_mm": result["paper_mm"],
                "optimized_mm": result["optimized_mm"],
            },
        )
    ]
