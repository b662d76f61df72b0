"""`plan_tows_overhead` times the two planners back to back: the median of the paired ratios."""

from __future__ import annotations

import itertools

import pytest

from cell.bench import layup


def test_paired_ratio_is_the_median_of_back_to_back_ratios(monkeypatch: pytest.MonkeyPatch) -> None:
    # A fake clock: each call of a timed function advances it by that function's next duration [s].
    now = [0.0]
    monkeypatch.setattr(layup.time, "perf_counter", lambda: now[0])
    durations = {"base": itertools.cycle([1.0, 2.0, 4.0]), "other": itertools.cycle([3.0, 3.0, 4.0])}

    def timed(name: str) -> None:
        now[0] += next(durations[name])

    ratio, base, other = layup.paired_ratio(lambda: timed("base"), lambda: timed("other"), 3)
    # The warm-up takes the first duration of each; then (2, 3), (4, 4), (1, 3): ratios 1.5, 1, 3.
    assert base == [2.0, 4.0, 1.0] and other == [3.0, 4.0, 3.0]
    assert ratio == 1.5
