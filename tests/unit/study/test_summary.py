"""`pipeline.Summary`: the figures `summarize` derives from a run, and the `summary.json` form (`as_dict`).

Runs are made up here (no simulation): a log and roller checks with seeded random errors, so each figure
can be compared with its definition.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from cell.layup import paths
from cell.planning.decompose import Failure, WaypointFailure
from cell.planning.program import Program
from cell.resources import scenario as bundled
from cell.sim.checks import GeometricChecks
from cell.sim.runner import RunLog
from cell.study import pipeline, scenario

K = 200
HEAD = ["scenario", "file", "mode", "waypoints", "courses", "reachable", "unreachable", "cycle_time_s"]
SIMULATED = HEAD + [
    "max_normal_error_deg",
    "max_axis_error_deg",
    "max_contact_error_mm",
    "max_tracking_error_mm",
    "collisions",
    "max_chain_residual_mm",
    "warnings",
    "sim_time_s",
    "wall_time_s",
    "sim_wall_time_s",
    "realtime_factor",
    "near_misses",
    "min_clearance_mm",
]
#: The verdicts close every summary: each check, the failed process checks, the machine's verdict and the full one,
#: then which surface normal the planning and the normal check used.
TAIL = ["checks", "failed_checks", "mechanical_valid", "valid", "quality", "tow_quality", "surface_normal"]
SIMULATED += TAIL
UNSIMULATED = HEAD + ["collisions", "warnings", "wall_time_s", *TAIL]


@pytest.fixture(scope="module")
def planned() -> tuple[scenario.Scenario, paths.ToolPath]:
    sc = scenario.load(bundled("bowl_paper"))
    return sc, paths.plan(sc.mandrel, sc.layup)


def _program(failures: tuple[WaypointFailure, ...] = ()) -> Program:
    t = np.linspace(0.0, 2.0, K)
    z = np.zeros((K, 13))
    poses = np.tile(np.eye(4), (K, 1, 1))
    return Program(t, z, z, poses, poses, np.ones(K, bool), np.zeros(K, int), (), failures, True)


def _run(rng: np.random.Generator, **log_fields: object) -> tuple[RunLog, GeometricChecks, np.ndarray]:
    layup = rng.random(K) < 0.7
    z3, z4 = np.zeros((K, 3)), np.zeros((K, 4))
    fields: dict = dict(
        t=np.linspace(0.0, 2.0, K),
        q_target=np.zeros((K, 13)),
        q_actual=np.zeros((K, 13)),
        qpos=np.zeros((K, 20)),
        tool_pos=z3,
        tool_quat=z4,
        mandrel_pos=z3,
        mandrel_quat=z4,
        rel_pos=z3,
        rel_quat=z4,
        target_rel=np.tile(np.eye(4), (K, 1, 1)),
        layup=layup,
        course=np.zeros(K, int),
        chain_residual=rng.uniform(0.0, 5e-6, K),
        wall_time=0.5,
    )
    fields.update(log_fields)
    # Off the layup the errors are large: they must not count.
    big = np.where(layup, 1.0, 100.0)
    geo = GeometricChecks(
        normal_error_deg=big * rng.uniform(0.0, 0.4, K),
        axis_error_deg=big * rng.uniform(0.0, 0.4, K),
        contact_error_mm=big * rng.uniform(-0.09, 0.05, K),
        tracking_error_mm=big * rng.uniform(0.0, 0.09, K),
    )
    return RunLog(**fields), geo, layup


def test_simulated_figures_are_the_maxima_over_the_layup_rows(planned, rng):
    sc, path = planned
    log, geo, lay = _run(rng)
    s = pipeline.summarize(sc, path, _program(), log, geo, wall=3.0)
    assert s.simulated is not None
    assert s.simulated.max_normal_error_deg == geo.normal_error_deg[lay].max()
    assert s.simulated.max_axis_error_deg == geo.axis_error_deg[lay].max()
    assert s.simulated.max_contact_error_mm == np.abs(geo.contact_error_mm[lay]).max()
    assert s.simulated.max_tracking_error_mm == geo.tracking_error_mm[lay].max()
    assert s.simulated.max_chain_residual_mm == pytest.approx(1e3 * log.chain_residual.max(), rel=1e-15)
    assert s.simulated.realtime_factor == pytest.approx(2.0 / 0.5)
    assert all(s.simulated.checks.values()) and s.mechanical_valid and s.reachable


def test_each_check_fails_on_its_own_figure(planned, rng):
    sc, path = planned
    log, geo, lay = _run(rng)
    over = dataclasses.replace(geo, tracking_error_mm=np.where(lay, 0.2, 0.0))  # 0.2 mm > 0.1 mm allowed
    s = pipeline.summarize(sc, path, _program(), log, over, wall=3.0)
    assert s.simulated is not None and not s.valid
    assert [k for k, ok in s.simulated.checks.items() if not ok] == ["tracking_error"]


def test_collisions_are_reported_in_mm_and_fail_the_run(planned, rng):
    sc, path = planned
    log, geo, _ = _run(rng, collisions=(("arm/link6", "platform/top", 1.25, -0.002),))
    s = pipeline.summarize(sc, path, _program(), log, geo, wall=3.0)
    assert s.collisions == (pipeline.Collision("arm/link6", "platform/top", 1.25, -2.0),)
    assert s.simulated is not None and not s.simulated.checks["collisions"] and not s.valid
    assert s.as_dict()["collisions"] == [
        {"geom1": "arm/link6", "geom2": "platform/top", "first_time_s": 1.25, "min_distance_mm": -2.0}
    ]


def test_simulated_summary_json_form(planned, rng):
    sc, path = planned
    log, geo, _ = _run(rng)
    s = pipeline.summarize(sc, path, _program(), log, geo, wall=3.0)
    d = json.loads(json.dumps(s.as_dict()))
    assert list(d) == SIMULATED
    assert d["quality"] == json.loads(json.dumps(paths.quality(path, sc.mandrel).as_dict()))
    assert {k: d["checks"][k] for k in s.simulated.checks} == s.simulated.checks and d["mechanical_valid"] is True
    process = {k: v for k, v in d["checks"].items() if k not in s.simulated.checks}
    assert set(process) == {"coverage", "max_gap", "max_overlap", "steering", "roller_conformity", "min_cut_length"}
    assert d["valid"] == all(process.values()) and {f["check"] for f in d["failed_checks"]} == {
        k for k, ok in process.items() if not ok
    }


def test_unsimulated_summary_json_form(planned):
    sc, path = planned
    failures = (WaypointFailure(0, 5, Failure.ARM_OUT_OF_REACH.value), WaypointFailure(1, -1, "timing: x"))
    s = pipeline.summarize(sc, path, _program(failures), None, None, wall=1.5)
    assert s.simulated is None and not s.reachable and not s.valid and s.cycle_time_s is None
    d = json.loads(json.dumps(s.as_dict()))
    assert list(d) == UNSIMULATED
    assert [WaypointFailure(**u) for u in d["unreachable"]] == list(failures)
    assert d["collisions"] == [] and d["warnings"] == {} and d["wall_time_s"] == 1.5


def test_table_names_the_first_failure(planned):
    sc, path = planned
    failures = (WaypointFailure(0, 5, Failure.ARM_OUT_OF_REACH.value),)
    s = pipeline.summarize(sc, path, _program(failures), None, None, wall=1.5)
    rows = dict(line.split("  ", 1) for line in pipeline.table(s).splitlines())
    assert rows["first failure"].strip() == str(failures[0])
    assert rows["unreachable waypoints"].strip() == "1" and rows["max normal error"].strip() == "-"
