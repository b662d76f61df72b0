"""Scenario runner speed: real-time factor of `bowl.toml` with the roller pressing under force control,
and the runner's overhead over bare mj_step."""

from __future__ import annotations

import statistics
import time

import mujoco

from cell.bench import Row
from cell.resources import scenarios_path
from cell.sim import compaction, runner
from cell.study import pipeline, scenario


def rows(repeats: int) -> list[Row]:
    sc = scenario.load(scenarios_path() / "bowl_paper.toml")
    path, program, cell = pipeline.plan(sc)
    program, press = compaction.with_presses(program, sc.process.ramp)
    factors, overheads = [], []
    for _ in range(max(1, min(repeats, 3))):
        log = pipeline.simulate(sc, cell, path, program, press)
        factors.append(log.sim_time / log.wall_time)
        data = mujoco.MjData(cell.model)
        runner.reset_home(cell, data, program.q[0])
        nsub = round((program.t[1] - program.t[0]) / cell.model.opt.timestep)
        # The same physics: the controls the runner applied, roller contacts included, without its Python.
        assert log.ctrl is not None
        ctrl = log.ctrl
        t0 = time.perf_counter()
        for k in range(1, len(ctrl)):
            data.ctrl[:] = ctrl[k]
            mujoco.mj_step(cell.model, data, nsub)
        bare = time.perf_counter() - t0
        overheads.append(log.wall_time / bare)
    return [
        Row(
            "run_realtime_factor",
            statistics.median(factors),
            "x",
            goal=15.0,
            extra={
                "scenario": "bowl_paper.toml",
                "compaction_force_n": sc.process.force,
                "sim_time_s": log.sim_time,
                "samples": factors,
            },
        ),
        Row(
            "runner_overhead",
            statistics.median(overheads),
            "ratio",
            goal=1.3,
            higher_is_better=False,
            extra={"samples": overheads},
        ),
    ]
