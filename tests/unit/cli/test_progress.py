"""Progress bars: drawn on a terminal only, full at the end."""

from __future__ import annotations

import io

import pytest

from cell.cli import progress


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_nothing_is_drawn_when_stderr_is_not_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    err = io.StringIO()
    monkeypatch.setattr("sys.stderr", err)
    with progress.fraction_bar("simulating") as advance:
        for k in range(11):
            advance(k / 10)
    with progress.step_bar("searching", total=2) as start:
        start("still")
        start("paper")
    assert err.getvalue() == ""


def test_a_fraction_bar_ends_full_on_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    err = _Terminal()
    monkeypatch.setattr("sys.stderr", err)
    with progress.fraction_bar("simulating") as advance:
        for k in range(5):
            advance(k / 4)
    text = err.getvalue()
    assert "simulating" in text and "100%" in text


def test_a_step_bar_counts_every_step_it_was_told_of(monkeypatch: pytest.MonkeyPatch) -> None:
    err = _Terminal()
    monkeypatch.setattr("sys.stderr", err)
    with progress.step_bar("bowl radius", total=3) as start:
        for mode in ("still", "paper", "optimized"):
            start(mode)
    last = err.getvalue().replace("\r", "\n").strip().splitlines()[-1]
    assert "3/3" in last and "optimized" in last


def test_a_count_bar_shows_done_failed_and_the_total(monkeypatch: pytest.MonkeyPatch) -> None:
    err = _Terminal()
    monkeypatch.setattr("sys.stderr", err)
    with progress.count_bar("study smoke", 0) as advance:
        for done in range(1, 5):
            advance(done, done // 3, 4)
    text = err.getvalue()
    assert "study smoke" in text and "4/4" in text and "failed 1" in text
