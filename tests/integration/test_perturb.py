"""`cell run --perturb N` end to end on a coarse plate (one ply, 10 mm point spacing): the section and the
per-model files, bit-identical figures for the same seed, the nominal summary from zero bounds, and a
0.1 mm tool offset taken up by the force law (into the plate) or read back as tracking error (along it)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from cell.cli import main
from cell.resources import scenarios_path
from cell.robots import vp6242
from cell.sim import perturb
from cell.sim.workcell import compile_cell
from cell.study import pipeline, robust, scenario

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def plate(tmp_path_factory):
    text = (scenarios_path() / "plane.toml").read_text()
    for old, new in (
        ('name = "plane"', 'name = "plane_coarse"'),
        ("plies_deg = [0, 45, 90, -45]", "plies_deg = [0]"),
        ("point_spacing_mm = 5", "point_spacing_mm = 10"),
    ):
        assert old in text
        text = text.replace(old, new)
    f = tmp_path_factory.mktemp("perturb") / "plane_coarse.toml"
    f.write_text(text)
    return f


@pytest.fixture(scope="module")
def nominal(plate):
    sc = scenario.load(plate)
    cell = compile_cell(pipeline.cell_config(sc))
    outcome = pipeline.execute(sc, planned=pipeline.plan(sc, cell))
    assert outcome.summary.simulated is not None
    return outcome, cell


def test_cell_run_perturb_writes_the_worst_case_beside_the_nominal(plate, nominal, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["run", str(plate), "--out", str(out), "--perturb", "2", "--perturb-seed", "1"])
    printed = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    p = s["perturbed"]
    assert code == (0 if s["valid"] and s["robust"] else 1)
    assert s["robust"] == p["robust"] and (p["models"], p["seed"]) == (2, 1)
    # The nominal verdict and figures are those of a run without --perturb.
    plain = {k: v for k, v in s.items() if k not in ("perturbed", "robust")}
    assert robust.comparable(plain) == robust.comparable(json.loads(json.dumps(nominal[0].summary.as_dict())))
    machine = list(nominal[0].summary.simulated.checks)
    assert [r["check"] for r in p["checks"]] == machine
    models = [json.loads((out / "perturbed" / f"model_0{i}.json").read_text()) for i in (1, 2)]
    figures = {"tracking_error": "max_tracking_error_mm", "contact_error": "max_contact_error_mm"}
    for row in p["checks"]:
        assert row["nominal_ok"] == s["checks"][row["check"]]
        assert row["failed_models"] == [m["perturbation"]["model"] for m in models if not m["checks"][row["check"]]]
        if row["check"] in figures:
            values = [m[figures[row["check"]]] for m in models]
            assert row["worst"] == max(values) and row["worst_model"] == 1 + int(np.argmax(values))
    assert p["robust"] == (s["valid"] and all(m["valid"] for m in models))
    manifest = json.loads((out / "manifest.json").read_text())["files"]
    assert {"perturbed/model_01.json", "perturbed/model_02.json"} <= set(manifest)
    assert "Perturbed models" in (out / "report.html").read_text()
    line = next(x for x in printed.splitlines() if "perturbed models" in x)
    assert ("not robust" in line) == (not p["robust"]) and "worst " in line and "in model" in line


def test_the_same_seed_gives_bit_identical_figures(nominal):
    outcome, cell = nominal
    a, b = (robust.run(outcome, 1, seed=5, cell=cell) for _ in range(2))
    assert a.runs[0].draw.as_dict() == b.runs[0].draw.as_dict()
    assert robust.comparable(a.runs[0].summary) == robust.comparable(b.runs[0].summary)
    other = robust.run(outcome, 1, seed=6, cell=cell)
    assert other.runs[0].summary["max_tracking_error_mm"] != a.runs[0].summary["max_tracking_error_mm"]


def test_zero_bounds_reproduce_the_nominal_summary_exactly(nominal):
    outcome, cell = nominal
    zero = perturb.Bounds(mass=0.0, gain=0.0, friction=1.0, tool_offset=0.0)
    run = robust.run(dataclasses.replace(outcome, scenario=dataclasses.replace(outcome.scenario, perturb_bounds=zero)),
                     1, seed=0, cell=cell)  # fmt: skip
    assert robust.comparable(run.runs[0].summary) == robust.comparable(outcome.summary.as_dict())
    assert run.robust == outcome.summary.valid
    assert all(r.worst == r.nominal for r in run.rows)


@pytest.mark.parametrize("axis", [2, 0])
def test_a_tool_offset_is_taken_up_by_the_force_law_or_read_as_tracking_error(nominal, axis):
    """The head shifted by 0.1 mm on the flange. Along the tool's z (into the plate) the force law takes it
    up: on every laid step the arm's flange stands 0.1 mm further back along its z than in the nominal run,
    and the roller's contact and tracking errors are the nominal ones. Along x (the course, in the plate's
    plane) the position-controlled arm does not see it: the flange stays where it was, the contact error
    too, and the tracking error (the distance to the path target) grows by at most 0.1 mm (triangle
    inequality), nearly in full somewhere."""
    outcome, cell = nominal
    offset = np.zeros(3)
    offset[axis] = 1e-4
    draw = perturb.Draw(1, {}, {}, {}, {}, offset)
    shifted = pipeline.execute(
        outcome.scenario,
        planned=(outcome.path, outcome.planned, cell),
        plant=perturb.plant(cell.config, draw),
    )
    lay = outcome.log.layup
    assert len(shifted.log.t) == len(outcome.log.t)  # the same program, the same steps
    before, after = vp6242.fk(outcome.log.q_actual[lay, :6]), vp6242.fk(shifted.log.q_actual[lay, :6])
    moved = 1e3 * np.einsum("kji,kj->ki", before[:, :3, :3], after[:, :3, 3] - before[:, :3, 3])  # flange frame
    d_contact = shifted.geometric.contact_error_mm[lay] - outcome.geometric.contact_error_mm[lay]
    d_tracking = shifted.geometric.tracking_error_mm[lay] - outcome.geometric.tracking_error_mm[lay]
    assert np.abs(d_contact).max() < 1e-3  # measured: 9e-5 mm
    if axis == 2:
        assert np.abs(moved - [0.0, 0.0, -0.1]).max() < 0.01  # measured: within 0.005 mm
        assert np.abs(d_tracking).max() < 0.01  # measured: 0.0054 mm
        assert shifted.summary.checks == outcome.summary.checks
    else:
        assert np.abs(moved).max() < 0.005
        assert np.all(d_tracking <= 0.1 + 5e-3) and d_tracking.max() >= 0.09  # measured: 0.061 to 0.102 mm
