"""The roller presses the tows in the composed cell: the set force is held and sensed, losing the part is a
diagnosed failure, and a force or a weight beyond the arm's joint force ranges is refused before simulating."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from cell.math import se3
from cell.sim import checks, compaction, runner
from cell.study import pipeline, scenario

pytestmark = pytest.mark.slow

PLATE = """
name = "press"
[mandrel]
kind = "plane"
length_mm = 60
width_mm = 60
thickness_mm = 10
[layup]
tow_width_mm = 6.35
tows = 4
plies_deg = [0]
pattern = "parallel"
point_spacing_mm = 5
[layout]
arm_base_mm = [100, 300, 100]
[decomposition]
mode = "optimized"
[process]
compaction_force_n = FORCE
"""


def _plate(folder: Path, force: float) -> Path:
    path = folder / f"press_{force:g}.toml"
    path.write_text(PLATE.replace("FORCE", f"{force:g}"))
    return path


@pytest.fixture(scope="module")
def pressed(tmp_path_factory: pytest.TempPathFactory) -> pipeline.Outcome:
    """One run of the 60 mm plate at 40 N, shared by the tests that read it."""
    return pipeline.execute(scenario.load(_plate(tmp_path_factory.mktemp("press"), 40.0)))


def test_the_set_force_is_held_on_a_flat_plate_and_shared_evenly(pressed: pipeline.Outcome) -> None:
    s, log = pressed.summary, pressed.log
    assert log is not None and log.segment_force is not None and s.compaction is not None
    total = log.segment_force.sum(axis=1)
    # In the middle half of each course (where the steady state is reached) the sensors read the set
    # force ±5 %.
    for course in np.unique(log.course[log.layup]):
        ks = np.flatnonzero(log.layup & (log.course == course))
        steady = total[ks[len(ks) // 4 : 3 * len(ks) // 4]]
        assert np.abs(steady - 40.0).max() < 0.05 * 40.0
    assert s.compaction.min_segment_force_ratio is not None and s.compaction.min_segment_force_ratio > 0.9
    assert s.checks["compaction_force"] and s.checks["segment_contact"] and s.checks["segment_force_ratio"]
    # Off the part the force is zero: the roller lifts off between courses.
    air = log.press == 0.0
    assert np.abs(log.segment_force[air][-10:]).max() == 0.0
    d = s.as_dict()
    assert {"compaction", "force_capacity", "near_misses", "min_clearance_mm"} <= set(d)


def test_every_laying_segment_touches_the_plate_square_across_the_width(pressed: pipeline.Outcome) -> None:
    # The checks across the width read each segment's own contact: on a flat plate every segment that lays
    # a tow sits on it (a soft contact's penetration of microns, the same under each) with its contact
    # normal the plate's +z, so its lead/lag error is the roller's own tilt, at most the centre's whole
    # normal error; the summary's worst figures include them.
    log, geo, s = pressed.log, pressed.geometric, pressed.summary
    assert log is not None and geo is not None and s.simulated is not None and log.segment_laid is not None
    assert geo.segment_contact_error_mm is not None and geo.segment_normal_error_deg is not None
    laying = log.segment_laid & log.layup[:, None]
    contact, normal = geo.segment_contact_error_mm[laying], geo.segment_normal_error_deg[laying]
    assert np.isfinite(contact).all() and np.isfinite(normal).all()  # each laying segment touches
    assert np.all(contact < 0.0) and np.abs(contact).max() < 0.01  # pressed in, by microns
    assert np.ptp(contact) < 0.005
    assert normal.max() <= np.max(geo.normal_error_deg[log.layup]) + 1e-9
    assert np.isnan(geo.segment_contact_error_mm[~laying]).all()
    assert s.simulated.max_contact_error_mm >= np.abs(contact).max()
    assert s.simulated.max_normal_error_deg >= normal.max()


def test_taking_the_mandrel_away_mid_run_drops_the_force_and_fails_the_run(tmp_path: Path) -> None:
    sc = scenario.load(_plate(tmp_path, 40.0))
    path, program, cell = pipeline.plan(sc)
    program, press = compaction.with_presses(program, sc.process.ramp)
    first = np.flatnonzero(program.layup & (program.course == program.course[program.layup][0]))
    mid = program.t[first[len(first) // 2]]  # halfway along the first course
    model = cell.model
    mount = model.body("platform/stage/mandrel_mount").id
    inside = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody):  # parents come first
        inside[b] = b == mount or (b > 0 and inside[model.body_parentid[b]])
    geoms = np.flatnonzero(inside[model.geom_bodyid])
    assert len(geoms)

    def remove(t: float, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        if t >= mid:
            model.geom_contype[geoms] = 0
            model.geom_conaffinity[geoms] = 0

    assert cell.roller is not None
    expected = compaction.expected_contact(sc.mandrel, program.rel, cell.roller.roller, sc.process.force)
    log = runner.run(cell, program, sc.simulation, force=sc.process, press=press, disturb=remove, expected=expected)
    assert log.segment_force is not None
    # Right after the part is gone the roller presses on nothing ...
    after = log.layup & (log.t > mid + 0.02) & (log.t < mid + 0.3)
    assert after.any() and log.segment_force[after].sum(axis=1).max() == 0.0
    # ... until the force law drives it down onto the chuck's jaws: a collision, with both names.
    assert any(a.startswith("arm/head/roller_seg") and "jaws" in b for a, b, _, _ in log.collisions)
    geo = checks.geometric(sc.mandrel, se3.from_pos_quat(log.rel_pos, log.rel_quat), log.target_rel, cell.roller.roller)
    summary = pipeline.summarize(sc, path, program, log, geo, 0.0)
    assert not summary.valid and not summary.checks["compaction_force"] and not summary.checks["collisions"]
    assert summary.compaction is not None and "lost contact" in summary.compaction.diagnosis


def test_a_force_beyond_the_arm_is_refused_before_simulating(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "cell.cli", "run", str(_plate(tmp_path, 900.0)), "--out", str(out), "--json"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 1, proc.stderr
    s = json.loads(proc.stdout)
    cap = s["force_capacity"]
    assert not cap["ok"] and cap["margin_n"] < 0 and cap["limiting_joint"].startswith("arm")
    assert cap["limiting_joint"] in cap["reason"] and "not simulated" in cap["reason"]
    assert "sim_time_s" not in s
    assert not s["checks"]["force_capacity"]


def test_an_arm_cut_to_1_nm_cannot_hold_itself_and_the_run_says_so(tmp_path: Path) -> None:
    # Even with no compaction force: the arm's gravity torque at J2 is over its force range in the air.
    sc = scenario.load(_plate(tmp_path, 0.0))
    path, program, cell = pipeline.plan(sc)
    model = cell.model
    jid = model.actuator_trnid[cell.actuators[:6], 0]
    model.jnt_actfrcrange[jid] = [-1.0, 1.0]
    outcome = pipeline.execute(sc, planned=(path, program, cell))
    s = outcome.summary
    assert outcome.log is None and not s.valid and not s.mechanical_valid  # `cell run` exits 1
    cap = s.force_capacity
    assert cap is not None and not cap.ok and cap.min_capacity_n is not None and cap.min_capacity_n < 0
    assert "cannot hold itself at arm" in cap.reason and "gravity torque" in cap.reason
    assert "cannot hold itself" in pipeline.table(s)
