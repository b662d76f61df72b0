"""`cell run --perturb N` without simulating: the worst case and the verdicts over given summaries, the
`[perturb]` table, and the step budget of N models."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cell.errors import ConfigError
from cell.resources import scenarios_path
from cell.sim import perturb
from cell.study import robust, scenario
from cell.study.scenario import Tolerances

TOL = Tolerances()  # limits: normal 0.5 deg, tracking and contact 0.1 mm, chain 0.01 mm
MACHINE = ["normal_error", "tracking_error", "contact_error", "collisions", "chain_residual", "warnings"]


def summary(tracking: float, contact: float = 0.03, collisions: int = 0, process_ok: bool = True, **extra) -> dict:
    """A `summary.json` of a simulated run with these figures and the verdicts they lead to."""
    checks = {
        "normal_error": True,
        "tracking_error": tracking < 0.1,
        "contact_error": contact < 0.1,
        "collisions": collisions == 0,
        "chain_residual": True,
        "warnings": True,
        **extra,
        "coverage": process_ok,
    }
    machine = all(v for k, v in checks.items() if k != "coverage")
    return {
        "max_normal_error_deg": 0.01,
        "max_tracking_error_mm": tracking,
        "max_contact_error_mm": contact,
        "max_chain_residual_mm": 0.003,
        "collisions": [{"geom1": "a", "geom2": "b"}] * collisions,
        "warnings": {},
        "checks": checks,
        "mechanical_valid": machine,
        "valid": machine and process_ok,
    }


def model(i: int, s: dict | None, fault: str | None = None) -> robust.ModelRun:
    draw = perturb.Draw(i, {"arm/link1": 1.0}, {}, {}, {}, np.zeros(3))
    return robust.ModelRun(draw, s, fault)


def compare(nominal: dict, *runs: robust.ModelRun, machine: list[str] = MACHINE) -> robust.Robustness:
    return robust.compare(TOL, nominal, machine, runs, len(runs), 0, perturb.Bounds())


def rows(result: robust.Robustness) -> dict[str, robust.Row]:
    return {r.check: r for r in result.rows}


def test_the_worst_is_the_largest_figure_and_every_failing_model_is_named():
    r = compare(summary(0.03), model(1, summary(0.05)), model(2, summary(0.2, 0.12)), model(3, summary(0.15)))
    t = rows(r)["tracking_error"]
    assert (t.nominal, t.worst, t.worst_model, t.limit) == (0.03, 0.2, 2, pytest.approx(0.1))
    assert t.nominal_ok and not t.worst_ok and t.failed_models == (2, 3)
    c = rows(r)["contact_error"]
    assert (c.worst, c.worst_model, c.failed_models) == (0.12, 2, (2,))
    n = rows(r)["normal_error"]
    assert n.worst_ok and n.failed_models == ()
    assert not r.robust and not r.mechanical_robust
    line = robust.worst_line(r)
    assert "not robust over 3" in line and "tracking_error 0.2 mm in model 2" in line and "fails" in line


def test_robust_is_the_and_over_the_nominal_and_every_perturbed_model():
    ok = summary(0.03)
    assert compare(ok, model(1, summary(0.05)), model(2, summary(0.06))).robust
    assert not compare(summary(0.12), model(1, summary(0.05))).robust  # the nominal fails
    assert not compare(ok, model(1, summary(0.05)), model(2, summary(0.05, collisions=1))).robust
    # A process failure is the plan's: every model has it, so none is valid, but the machine is robust.
    r = compare(summary(0.03, process_ok=False), model(1, summary(0.05, process_ok=False)))
    assert not r.robust and r.mechanical_robust
    assert "coverage" not in rows(r)  # the process checks are not compared: they do not depend on the model


def test_a_physics_fault_fails_the_model_and_is_a_row_of_its_own():
    r = compare(summary(0.03), model(1, summary(0.05)), model(2, None, "closed chain drifting open at t = 1 s"))
    f = rows(r)[robust.FAULT]
    assert not f.worst_ok and f.failed_models == (2,) and f.worst_model == 2
    assert rows(r)["tracking_error"].worst_model == 1  # the others are judged on the models that ran
    assert not r.robust
    assert r.as_dict()["faults"] == [{"model": 2, "fault": "closed chain drifting open at t = 1 s"}]
    assert "model 2 stopped by a physics fault (closed chain" in robust.worst_line(r)


def test_a_check_without_a_known_figure_is_reported_by_its_verdict():
    nominal = summary(0.03, clearance=True)
    r = compare(nominal, model(1, summary(0.03, clearance=True)), model(2, summary(0.03, clearance=False)),
                machine=[*MACHINE, "clearance"])  # fmt: skip
    c = rows(r)["clearance"]
    assert (c.nominal, c.worst, c.limit) == (None, None, None)
    assert c.nominal_ok and not c.worst_ok and c.failed_models == (2,) and c.worst_model == 2
    assert "worst clearance fails in model 2" in robust.worst_line(r)


def test_when_all_pass_the_line_names_the_check_nearest_its_limit():
    r = compare(summary(0.03, 0.02), model(1, summary(0.04, 0.09)), model(2, summary(0.06, 0.05)))
    line = robust.worst_line(r)
    assert r.robust and line.startswith("robust over 2") and "contact_error 0.09 mm in model 1" in line


def test_an_unexecutable_nominal_program_is_skipped_and_not_robust():
    nominal = {"checks": {"coverage": True}, "valid": False, "mechanical_valid": False}
    r = robust.compare(TOL, nominal, list(robust.FIGURES), (), 3, 0, perturb.Bounds(), "not executable")
    assert not r.robust and r.skipped == "not executable" and r.runs == ()
    assert all(row.worst_model is None for row in r.rows)
    assert "not executable" in robust.worst_line(r)


def test_write_adds_the_section_to_the_summary_and_one_file_per_model(tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps({**summary(0.03), "scenario": "x"}))
    r = compare(summary(0.03), model(1, summary(0.05)), model(2, None, "NaN in qacc"))
    robust.write(r, tmp_path)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["scenario"] == "x" and s["robust"] is False and s["perturbed"] == json.loads(json.dumps(r.as_dict()))
    assert sorted(p.name for p in (tmp_path / "perturbed").iterdir()) == ["model_01.json", "model_02.json"]
    one = json.loads((tmp_path / "perturbed" / "model_01.json").read_text())
    assert one["max_tracking_error_mm"] == 0.05 and one["perturbation"]["model"] == 1 and one["fault"] is None
    two = json.loads((tmp_path / "perturbed" / "model_02.json").read_text())
    assert two["fault"] == "NaN in qacc" and "checks" not in two


def test_comparable_drops_the_timing_only():
    s = {"wall_time_s": 1.0, "sim_wall_time_s": 0.5, "realtime_factor": 20.0, "max_tracking_error_mm": 0.03}
    assert robust.comparable(s) == {"max_tracking_error_mm": 0.03}


# --- the [perturb] table --------------------------------------------------------------------------------
def plane_with(tmp_path, table: str):
    f = tmp_path / "plane.toml"
    f.write_text((scenarios_path() / "plane.toml").read_text() + "\n[perturb]\n" + table + "\n")
    return f


def test_the_perturb_table_is_read_in_si(tmp_path):
    table = 'mass_pct = 5\ngain_pct = 0\nfriction_factor = 3\ntool_offset_mm = 0.25\nsampling = "corners"'
    sc = scenario.load(plane_with(tmp_path, table))
    b = sc.perturb_bounds
    assert (b.mass, b.gain, b.friction, b.sampling) == (0.05, 0.0, 3.0, perturb.Sampling.CORNERS)
    assert b.tool_offset == pytest.approx(2.5e-4)
    assert scenario.load(scenarios_path() / "plane.toml").perturb_bounds == perturb.Bounds()


@pytest.mark.parametrize(
    "line",
    [
        "mass_pct = -1",
        "mass_pct = 60",
        "gain_pct = 100",
        "friction_factor = 0.5",
        "tool_offset_mm = -0.1",
        "tool_offset_mm = 10",
        'sampling = "worst"',
        "gain = 20",
        'mass_pct = "ten"',
    ],
)
def test_a_bad_perturb_key_is_one_config_error_naming_it(tmp_path, line):
    key = line.split(" =")[0]
    with pytest.raises(ConfigError) as err:
        scenario.load(plane_with(tmp_path, line))
    message = str(err.value)
    assert "\n" not in message and "plane.toml" in message and f"perturb.{key}" in message


def test_n_models_must_fit_the_step_budget(tmp_path):
    sc = scenario.load(scenarios_path() / "plane.toml")
    est = sc.work()
    f = tmp_path / "plane.toml"
    f.write_text((scenarios_path() / "plane.toml").read_text() + f"\n[budget]\nmax_steps = {3 * est.steps}\n")
    tight = scenario.load(f)
    assert robust.check_models(2, tight) == 2  # 3 runs: the nominal and two perturbed
    with pytest.raises(ConfigError, match=r"--perturb.*at most 2 models.*budget.max_steps"):
        robust.check_models(3, tight)


def test_a_collision_in_a_perturbed_model_is_named_with_its_count():
    r = compare(summary(0.03), model(1, summary(0.03, collisions=2)))
    c = rows(r)["collisions"]
    assert (c.nominal, c.worst, c.worst_model, c.failed_models) == (0.0, 2.0, 1, (1,))
    assert "worst collisions 2 pairs in model 1 (nominal 0, none allowed) fails" in robust.worst_line(r)
