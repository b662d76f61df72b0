"""Progress bars for the long commands (tqdm), drawn on stderr when it is a terminal and silent otherwise."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from tqdm import tqdm


def on_terminal() -> bool:
    """True when stderr is a terminal: the only case in which a bar is drawn."""
    return sys.stderr.isatty()


@contextmanager
def fraction_bar(label: str) -> Iterator[Callable[[float], None]]:
    """A bar fed with the fraction done, for the `progress` callbacks of the run, the video and the report.

    Yields:
        A callback taking the fraction done, in [0, 1].
    """
    with tqdm(
        total=1.0,
        desc=label,
        file=sys.stderr,
        disable=not on_terminal(),
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}",
    ) as bar:

        def advance(fraction: float) -> None:
            bar.update(min(max(fraction, 0.0), 1.0) - bar.n)

        yield advance


@contextmanager
def step_bar(label: str, total: int | None = None) -> Iterator[Callable[[str], None]]:
    """A bar of named steps, for callbacks that announce each step as it starts (`cell bowl-radius`).

    Args:
        label: What the command is doing.
        total: Number of steps, or None when it is not known beforehand (a counter is drawn).

    Yields:
        A callback taking the name of the step that starts; the previous one counts as done.
    """
    with tqdm(total=total, desc=label, unit="step", file=sys.stderr, disable=not on_terminal()) as bar:
        started = False

        def start(step: str) -> None:
            nonlocal started
            if started:
                bar.update(1)
            started = True
            bar.set_postfix_str(step)

        yield start
        if started:
            bar.update(1)


@contextmanager
def count_bar(label: str, total: int) -> Iterator[Callable[[int, int, int], None]]:
    """A bar of evaluations, with how many failed and the ETA (`cell study`).

    Yields:
        A callback taking (done, failed, total); the total may change (a search that stops early).
    """
    with tqdm(total=total, desc=label, unit="eval", file=sys.stderr, disable=not on_terminal()) as bar:

        def advance(done: int, failed: int, total: int) -> None:
            bar.total = total
            bar.set_postfix_str(f"failed {failed}", refresh=False)
            bar.update(done - bar.n)

        yield advance
