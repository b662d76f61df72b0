"""Memory stays proportional: 10 minutes of simulated time use at most 2x the memory per simulated second
of a 30 s program. Proven on the runner with a cheap program (the cell held at its first target, 5 ms
physics steps, a 50 ms control period), since its log is what grows with the simulated time."""

from __future__ import annotations

import dataclasses
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from cell.planning.program import Program
from cell.sim import runner
from cell.study import pipeline, scenario

#: The bundled scenarios of this checkout.
SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"

pytestmark = pytest.mark.slow

CONTROL_DT = 0.05


def _hold(program: Program, seconds: float) -> Program:
    """The program's first target held for `seconds` [s]."""
    k = round(seconds / CONTROL_DT)

    def rep(a: np.ndarray) -> np.ndarray:
        return np.repeat(a[:1], k, axis=0)

    return Program(
        t=np.arange(k) * CONTROL_DT,
        q=rep(program.q),
        qd=np.zeros((k, program.q.shape[1])),
        rel=rep(program.rel),
        top=rep(program.top),
        layup=np.zeros(k, bool),
        course=np.full(k, -1),
        motions=(),
        failures=(),
        timing_ok=True,
    )


def _peak_per_second(cell, program: Program, settings) -> float:
    tracemalloc.start()
    try:
        log = runner.run(cell, program, settings)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return peak / log.sim_time


def test_ten_minutes_use_at_most_twice_the_memory_per_second_of_thirty_seconds():
    sc = dataclasses.replace(scenario.load(SCENARIOS / "bowl_paper.toml"), timestep=5e-3)
    _, program, cell = pipeline.plan(sc)
    short = _peak_per_second(cell, _hold(program, 30.0), sc.simulation)
    long = _peak_per_second(cell, _hold(program, 600.0), sc.simulation)
    assert long <= 2.0 * short, (long, short)
