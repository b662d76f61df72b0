"""`cell run` end to end: the bundled scenarios are laid within the goals, runs are deterministic, the
platform modes keep the relative pose, physics faults stop a run, and the console command's errors are one
line with its exit code (the in-process checks of bad input are in `tests/unit/cli/test_run.py`)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cell.cli import main
from cell.errors import PhysicsError
from cell.math import se3
from cell.resources import scenarios_path
from cell.sim import checks, runner
from cell.study import pipeline, scenario
from tests.integration.test_report import TINY

pytestmark = pytest.mark.slow

GOALS = {"max_normal_error_deg": 0.5, "max_tracking_error_mm": 0.1, "max_chain_residual_mm": 0.01}


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cell.cli", *args], capture_output=True, text=True, check=False)


@pytest.fixture(scope="module")
def bowl_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bowl") / "run"
    assert main(["run", str(scenarios_path() / "bowl_paper.toml"), "--out", str(out)]) == 1  # the process checks fail
    return out


#: The process checks each bundled scenario fails, and why (scenarios/README.md, "What the bundled
#: scenarios fail"). An empty set: the layup is valid and `cell run` exits 0.
PROCESS_FAILURES = {
    # The paper's program: dome circles steer at centimetres, the rigid roller stands 6.1 mm off the dome,
    # the top circle's band laps over itself at the pole and leaves the pole itself bare inside its inner
    # tow, and the flange's outermost tow is cut at the rim.
    "bowl_paper": {"coverage", "max_gap", "max_overlap", "steering", "roller_conformity"},
    # The bowl as an AFP engineer lays it (geodesic dome ply to a polar opening, radial flange ply, the
    # corner and the cap left to hand-laid patches): valid with its explicit tolerances (its single-tow
    # courses lap their neighbours by (1 - r) w / 2 before each cut and leave up to r w after it, at least
    # w / 3 = 1.06 mm at any rule r: max_gap_mm and max_overlap_mm 1.1).
    "bowl": set(),
    "plane": set(),
    "mesh": {"coverage", "max_gap"},
    # The "top" pattern lays one band along the top of each branch: most of the surface stays bare.
    "y_shape": {"coverage", "max_gap"},
}
PROCESS = ("coverage", "max_gap", "max_overlap", "steering", "roller_conformity", "min_cut_length")


def assert_process(summary: dict, name: str) -> None:
    failed = {k for k in PROCESS if not summary["checks"][k]}
    assert failed == PROCESS_FAILURES[name], summary["failed_checks"]
    assert {f["check"] for f in summary["failed_checks"]} == failed
    assert summary["valid"] == (not failed)


def assert_goals(summary: dict) -> None:
    assert summary["mechanical_valid"] and summary["reachable"] and summary["unreachable"] == []
    for key, bound in GOALS.items():
        assert summary[key] < bound, (key, summary[key])
    assert summary["collisions"] == [] and summary["warnings"] == {}
    assert summary["cycle_time_s"] > 0 and summary["realtime_factor"] > 0


def test_bowl_meets_the_goals(bowl_run):
    summary = json.loads((bowl_run / "summary.json").read_text())
    assert_goals(summary)
    assert_process(summary, "bowl_paper")
    assert summary["mode"] == "still"
    log = np.load(bowl_run / "log.npz")
    # The recorded roller errors are those of the simulated mechanism: recompute them from the sensors.
    sc = scenario.load(scenarios_path() / "bowl_paper.toml")
    rel = se3.from_pos_quat(log["rel_pos"], log["rel_quat"])
    geo = checks.geometric(sc.mandrel, rel, log["target_rel"], pipeline.cell_config(sc).roller)
    lay = log["layup"]
    assert np.isclose(geo.tracking_error_mm[lay].max(), summary["max_tracking_error_mm"])
    # The normal error is the worst at the roller's centre and under its laying segments (log.npz).
    width = log["segment_normal_error_deg"][lay]
    assert np.isclose(max(geo.normal_error_deg[lay].max(), np.nanmax(width)), summary["max_normal_error_deg"])
    assert np.isfinite(width[log["segment_laid"][lay]]).all()  # every laying segment touched the part
    # The stage really turned: a full turn per course on the bowl.
    assert np.ptp(log["q_actual"][:, 12]) > 2 * np.pi - 1e-3
    # Targets (the program's and the force law's press offsets) and actual joints stay close everywhere,
    # not only while laying.
    target = log["q_target"].copy()
    target[:, :6] += log["q_press"]
    assert np.abs(log["q_actual"] - target).max() < np.deg2rad(1.0)


@pytest.mark.parametrize("name", ["bowl", "plane", "mesh", "y_shape"])
def test_other_bundled_scenarios_meet_the_goals(name, tmp_path):
    out = tmp_path / name
    assert main(["run", str(scenarios_path() / f"{name}.toml"), "--out", str(out)]) == (
        1 if PROCESS_FAILURES[name] else 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert_goals(summary)
    assert_process(summary, name)
    # The results folder is self-contained: its scenario copy loads there (a mesh comes along).
    copy = scenario.load(out / "scenario.toml")
    assert type(copy.mandrel) is type(scenario.load(scenarios_path() / f"{name}.toml").mandrel)


def test_same_scenario_twice_gives_identical_logs(bowl_run, tmp_path):
    out = tmp_path / "again"
    assert main(["run", str(scenarios_path() / "bowl_paper.toml"), "--out", str(out)]) == 1
    assert (bowl_run / "log.npz").read_bytes() == (out / "log.npz").read_bytes()
    assert (bowl_run / "path.npz").read_bytes() == (out / "path.npz").read_bytes()


@pytest.mark.parametrize("mode", ["paper", "optimized"])
def test_moving_platform_keeps_the_relative_pose(mode):
    sc = scenario.load(scenarios_path() / "bowl_paper.toml", mode=mode)
    outcome = pipeline.execute(sc)
    s = outcome.summary.as_dict()
    assert_goals(s)
    log = outcome.log
    # The platform really is away from home, and the mandrel moved in the world accordingly ...
    home = sc.decomposition.geometry.home_theta
    assert np.abs(log.q_actual[:, 6:12] - home).max() > np.deg2rad(1.0)
    # ... while the tool stays on the path in the mandrel frame (sensor reftype = mandrel site).
    assert s["max_tracking_error_mm"] < 0.1


def test_unreachable_bowl_exits_1_and_lists_the_waypoints(tmp_path):
    text = (scenarios_path() / "bowl_paper.toml").read_text().replace("radius_mm = 50", "radius_mm = 200")
    bad = tmp_path / "big_bowl.toml"
    bad.write_text(text)
    out = tmp_path / "out"
    proc = cli("run", str(bad), "--out", str(out), "--json")
    assert proc.returncode == 1
    summary = json.loads(proc.stdout)
    assert not summary["reachable"] and not summary["valid"]
    assert summary["unreachable"] and all({"course", "waypoint", "reason"} <= set(u) for u in summary["unreachable"])
    assert (out / "summary.json").exists()


def test_physics_fault_stops_the_run():
    sc = scenario.load(scenarios_path() / "bowl_paper.toml")
    _, program, cell = pipeline.plan(sc)
    # A residual bound no closed chain can meet: the runner must stop with a diagnosis, not log on.
    with pytest.raises(PhysicsError, match="closed chain drifting open"):
        runner.run(cell, program, runner.SimSettings(max_chain_residual=1e-12))


def test_unstable_time_step_is_a_physics_fault_with_no_output(tmp_path):
    # At 5 ms the stiff connects open by ~0.06 mm: over a 0.02 mm fault bound, the run must stop.
    text = (
        scenarios_path() / "bowl_paper.toml"
    ).read_text() + "\n[simulation]\ntimestep_ms = 5\nfault_chain_residual_mm = 0.02\n"
    bad = tmp_path / "coarse.toml"
    bad.write_text(text)
    proc = cli("run", str(bad), "--out", str(tmp_path / "out"))
    assert proc.returncode == 1 and "physics fault" in proc.stderr and "\n" not in proc.stderr.strip()
    assert not (tmp_path / "out").exists()


def test_the_y_shape_scenario_is_mechanically_valid() -> None:
    sc = scenario.load(scenarios_path() / "y_shape.toml")
    assert sc.layup.pattern == "top"
    summary = pipeline.execute(sc).summary.as_dict()
    assert summary["reachable"] and summary["mechanical_valid"], summary
    # One band along the top of each branch: coverage and the gap beside the band fail, nothing else
    # (scenarios/README.md, "What the bundled scenarios fail").
    assert {f["check"] for f in summary["failed_checks"]} == {"coverage", "max_gap"} and not summary["valid"]
    assert summary["max_normal_error_deg"] < 0.5 and summary["max_tracking_error_mm"] < 0.1
    assert summary["collisions"] == [] and summary["sim_time_s"] < 60


def test_bad_input_is_one_line_and_exit_2_from_the_console_command(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((scenarios_path() / "bowl_paper.toml").read_text().replace("radius_mm = 50", "radius_mm = -5", 1))
    proc = cli("run", str(bad), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert str(bad) in proc.stderr and "mandrel.radius_mm" in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_a_layup_whose_tows_are_all_dropped_is_refused_in_one_line(tmp_path, capsys):
    # The report test's tiny bowl with the tow planner's default: every hoop is tighter than the steering
    # limit, every tow is dropped, and there is no program to run: a refusal (2), not an internal error (3).
    f = tmp_path / "tiny.toml"
    f.write_text(TINY.replace("drop_tows = false", "drop_tows = true"))
    assert main(["run", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cell: error: ") and "every tow dropped" in err and "\n" not in err, err
    assert not (tmp_path / "out").exists()
