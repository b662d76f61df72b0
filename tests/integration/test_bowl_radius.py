"""The headline CI check (docs/spec.md §7): the reachable bowl radius per mode, each R_max confirmed by a full
simulated `cell run`, and R_max + 2 mm failing with its reason."""

from __future__ import annotations

import json

import pytest

from cell.cli import main
from cell.planning.decompose import Mode
from cell.resources import scenarios_path
from cell.study import bowl_radius, pipeline, scenario

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def base() -> scenario.Scenario:
    return scenario.load(scenarios_path() / "bowl_paper.toml")


@pytest.fixture(scope="module")
def report(base) -> dict:
    return bowl_radius.bowl_radius(base).as_dict()


def test_compensation_enlarges_the_workspace(report):
    assert report["still_mm"] > 0
    assert report["paper_mm"] > report["still_mm"]
    assert report["optimized_mm"] >= report["paper_mm"]
    assert report["paper_ratio"] == pytest.approx(report["paper_mm"] / report["still_mm"])
    assert report["resolution_mm"] == 1.0
    for mode in Mode:
        assert report[f"{mode.value}_next_fails"]


@pytest.mark.parametrize("mode", [m.value for m in Mode])
def test_r_max_passes_a_full_run_and_r_max_plus_2_fails(report, base, mode):
    r_max = report[f"{mode}_mm"] * 1e-3
    ok = pipeline.execute(bowl_radius.with_radius(base, r_max, Mode(mode))).summary.as_dict()
    assert ok["mechanical_valid"], ok  # the paper's definition
    assert ok["max_tracking_error_mm"] < 0.1 and ok["max_normal_error_deg"] < 0.5
    assert ok["collisions"] == []
    beyond = bowl_radius.simulate(bowl_radius.with_radius(base, r_max + 2e-3, Mode(mode)))
    assert not beyond.reachable and beyond.reason


def test_cli_prints_json_with_the_keys(tmp_path, capsys):
    out = tmp_path / "br"
    # One radius of the process search (a tow plan of the geodesic bowl at still's R_max) keeps this short.
    assert main(["bowl-radius", "--modes", "still", "--process-tries", "1", "--json", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert {"still_mm", "resolution_mm", "still_next_fails", "paper_reference"} <= set(printed)
    # The second answer, under the full process rules, with the pattern they lead to.
    assert printed["still_process_pattern"] == "geodesic"
    assert printed["still_process_tried_mm"] == [printed["still_mm"]]
    if printed["still_process_mm"] is None:
        assert printed["still_process_fails"]  # names the failed checks
    else:
        assert printed["still_process_mm"] <= printed["still_mm"]
    assert json.loads((out / "bowl_radius.json").read_text()) == printed
    assert (out / "bowl_radius.png").stat().st_size > 1000


def test_reach_depends_on_the_layout_as_the_arm_folds_and_stretches(base):
    def r_max(distance):
        return bowl_radius.search(base, Mode.STILL, layout=bowl_radius.layout_at_distance(base, distance))

    near, mid, far = r_max(0.33), r_max(0.40), r_max(0.46)
    # Close to the platform the elbow folds against its J3 limit on the bowl's near side ...
    assert near.radius < mid.radius and "J3" in near.next_reason
    # ... and far from it the top of the smallest bowl is out of reach.
    assert far.radius == 0.0 and "out of reach" in far.next_reason


def test_the_process_answer_passes_every_check_and_the_next_radius_does_not(base):
    """The process rules' R_max for one mode at few radii: its verdict passes every machine and process
    check, and R_max + 1 mm fails one; with no radius passing, the largest tried names what fails."""
    process = scenario.load(scenarios_path() / "bowl.toml")
    still = bowl_radius.search(base, Mode.STILL)
    found = bowl_radius.process_search(process, Mode.STILL, still.radius, tries=1)
    assert found.pattern == "geodesic"
    if found.radius == 0.0:
        (v,) = found.verdicts
        assert not v.reachable and v.radius == pytest.approx(still.radius)
        checks = ("coverage", "max_gap", "max_overlap", "steering", "roller_conformity", "min_cut_length", "arm")
        assert any(name in v.reason for name in checks), v.reason
    else:
        assert bowl_radius.process_feasible(bowl_radius.with_radius(process, found.radius, Mode.STILL)).reachable
        nxt = bowl_radius.with_radius(process, found.radius + 1e-3, Mode.STILL)
        assert not bowl_radius.process_feasible(nxt).reachable
