"""`bowl_radius._confirm`: the static search's R_max stepped down to a radius whose simulated run is valid.

The simulated run is replaced by a rule on the radius, so that the search's bookkeeping is tested alone:
which radii it simulates and which it answers.
"""

from __future__ import annotations

import pytest

from cell.planning.decompose import Mode
from cell.study import bowl_radius
from cell.study.bowl_radius import ModeResult, Verdict


def confirm(monkeypatch, valid, r_max_mm: float) -> tuple[ModeResult, list[float]]:
    """`_confirm` of a static answer ``r_max_mm`` when a simulated run of radius R [mm] is valid iff
    ``valid(R)``; also the radii simulated, in order [mm]."""
    tried: list[float] = []

    def simulate(r: float) -> Verdict:
        mm = round(r * 1e3, 6)
        tried.append(mm)
        return Verdict(r, valid(mm), "" if valid(mm) else f"simulated run fails at {mm:g} mm")

    monkeypatch.setattr(bowl_radius, "with_radius", lambda sc, r, mode=None, layout=None: r)
    monkeypatch.setattr(bowl_radius, "simulate", simulate)
    static = ModeResult(Mode.STILL, r_max_mm * 1e-3, "J3 limit", ())
    return bowl_radius._confirm(None, static, 1e-3, None), tried  # type: ignore[arg-type]


def test_a_valid_static_answer_is_kept_with_its_reason(monkeypatch):
    result, tried = confirm(monkeypatch, lambda r: True, 68)
    assert result.radius == pytest.approx(0.068) and result.next_reason == "J3 limit"
    assert tried == [68]


def test_a_few_failures_step_down_one_resolution_at_a_time(monkeypatch):
    result, tried = confirm(monkeypatch, lambda r: r <= 65, 68)
    assert result.radius == pytest.approx(0.065)
    assert tried == [68, 67, 66, 65]
    assert result.next_reason == "simulated run fails at 66 mm"


def test_many_failures_are_searched_to_the_largest_valid_radius(monkeypatch):
    # The layout study's far arm: the transit to the first course presses the roller into bowls of 121 mm
    # and more, while the static search reaches 127 mm. Five one-step tries fail (127 to 123); the answer
    # is the largest valid radius, 120 mm, not 0.
    result, tried = confirm(monkeypatch, lambda r: r <= 120, 127)
    assert result.radius == pytest.approx(0.120)
    assert result.next_reason == "simulated run fails at 121 mm"
    assert tried[:5] == [127, 126, 125, 124, 123]
    assert 113 in tried and 120 in tried and 121 in tried  # 10 mm down from 123, then the bisection
    assert len(tried) <= 5 + 1 + 4


def test_no_valid_radius_above_the_search_floor_is_zero(monkeypatch):
    result, tried = confirm(monkeypatch, lambda r: False, 45)
    assert result.radius == 0.0
    assert min(tried) >= 30 and result.next_reason.startswith("simulated run fails at")
