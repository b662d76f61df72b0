"""Scenario runner speed: real-time factor of `bowl.toml`, and the runner's overhead over bare mj_step."""

from __future__ import annotations

import statistics
import time

import mujoco

from cell.bench import Row
from cell.resources import scenarios_path
from cell.sim import runner
from cell.study import pipeline, scenario


def rows(repeats: int) -> list[Row]:
    sc = scenario.load(scenarios_path() / "bowl_paper.toml")
    _, program, cell = pipeline.plan(sc)
    factors, overheads = [], []
    for _ in range(max(1, min(repeats, 3))):
        log = runner.run(cell, program, sc.simulation)
        factors.append(log.sim_time / log.wall_time)
        data = mujoco.MjData(cell.model)
        runner.reset_home(cell, data, program.q[0])
        nsub = round((program.t[1] - program.t[0]) / cell.model.opt.timestep)
        t0 = time.perf_counter()
        for _ in range(log.steps // nsub):
            mujoco.mj_step(cell.model, data, nsub)
        bare = time.perf_counter() - t0
        overheads.append(log.wall_time / bare)
    return [
        Row(
            "run_realtime_factor",
            statistics.median(factors),
            "x",
            goal=20.0,
            extra={"scenario": "bowl_paper.toml", "sim_time_s": log.sim_time, "samples": factors},
        ),
        Row(
            "runner_overhead",
            statistics.median(overheads),
            "ratio",
            goal=1.25,
            higher_is_better=False,
            extra={"samples": overheads},
        ),
    ]
