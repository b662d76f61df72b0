"""Study files, their points and the evaluation store (no Ray, no simulation)."""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path

import pytest

from cell.errors import ConfigError
from cell.studies import driver, outputs, spec
from cell.studies.evaluate import Task, load_scenario, run_metrics

ROOT = Path(__file__).resolve().parents[3]
STUDIES = ROOT / "studies"


def _write(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(body)
    return path


GRID = """
name = "t"
[base]
scenario = "bowl"
[[parameter]]
key = "mandrel.radius_mm"
values = [45, 50, 55]
[[parameter]]
key = "layout.arm_base_mm[0]"
range = [90, 110]
step = 10
"""


@pytest.mark.parametrize("name", ["smoke", "arm_layout", "capability"])
def test_bundled_studies_load(name):
    study = spec.load(STUDIES / f"{name}.toml")
    assert study.parameters


def test_grid_is_the_product_last_parameter_fastest(tmp_path):
    study = spec.load(_write(tmp_path, GRID))
    points = list(spec.grid(study.parameters))
    assert len(points) == 3 * 3
    assert points[0] == {"mandrel.radius_mm": 45, "layout.arm_base_mm[0]": 90}
    assert points[1] == {"mandrel.radius_mm": 45, "layout.arm_base_mm[0]": 100}
    assert len({json.dumps(p, sort_keys=True) for p in points}) == 9


def test_materialize_sets_each_key_and_keeps_the_rest(tmp_path):
    study = spec.load(_write(tmp_path, GRID))
    point = {"mandrel.radius_mm": 55, "layout.arm_base_mm[0]": 110}
    data = tomllib.loads(spec.materialize(study, point))
    base = tomllib.loads(study.scenario_text)
    assert data["mandrel"]["radius_mm"] == 55
    # bowl.toml has no [layout]: the list starts from the documented default, one entry replaced
    assert data["layout"]["arm_base_mm"] == [110, 350.0, 100.0]
    assert data["layup"] == base["layup"]
    sc = load_scenario(spec.materialize(study, point))
    assert sc.mandrel.radius == pytest.approx(0.055)
    assert sc.layout.world_T_arm[0, 3] == pytest.approx(0.110)


def test_range_steps_are_exact_decimals(tmp_path):
    body = GRID.replace("range = [90, 110]\nstep = 10", "range = [0.1, 0.5]\nstep = 0.1").replace(
        "layout.arm_base_mm[0]", "decomposition.platform_share"
    )
    study = spec.load(_write(tmp_path, body))
    assert study.parameters[1].values == (0.1, 0.2, 0.3, 0.4, 0.5)


def test_random_points_are_seeded_and_in_bounds(tmp_path):
    body = GRID.replace("range = [90, 110]\nstep = 10", "bounds = [80.0, 120.0]") + '[search]\nkind = "random"\n'
    study = spec.load(_write(tmp_path, body))
    a = spec.random_points(study.parameters, 20, seed=3)
    assert a == spec.random_points(study.parameters, 20, seed=3)
    assert a != spec.random_points(study.parameters, 20, seed=4)
    xs = [p["layout.arm_base_mm[0]"] for p in a]
    assert all(80.0 <= x <= 120.0 for x in xs)
    assert {p["mandrel.radius_mm"] for p in a} <= {45, 50, 55}


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (("values = [45, 50, 55]", "values = []"), "parameter[0].values"),
        (("step = 10", "step = 0"), "parameter[1].step"),
        (("step = 10", "step = 10\nbounds = [1, 2]"), "parameter[1]"),
        (('scenario = "bowl"', 'scenario = "bowl"\nwhat = 1'), "base.what"),
        (('key = "mandrel.radius_mm"', 'key = "mandrel.radius_typo_mm"'), "parameter[0].key"),
        (('key = "mandrel.radius_mm"', 'key = "mandrel..x"'), "parameter[0].key"),
        (("values = [45, 50, 55]", 'values = ["big"]'), "parameter[0].key"),
        (('scenario = "bowl"', 'scenario = "no_such_scenario"'), "scenario"),
    ],
)
def test_bad_study_is_one_config_error_naming_the_key(tmp_path, edit, key):
    path = _write(tmp_path, GRID.replace(*edit))
    with pytest.raises(ConfigError) as err:
        spec.load(path)
    assert err.value.key == key
    assert "\n" not in str(err.value)


def test_bounds_need_a_random_or_tpe_search(tmp_path):
    path = _write(tmp_path, GRID.replace("range = [90, 110]\nstep = 10", "bounds = [80, 120]"))
    with pytest.raises(ConfigError, match="bounds"):
        spec.load(path)


def test_unknown_objective_metric(tmp_path):
    path = _write(tmp_path, GRID + '[objective]\nmetric = "speed"\n')
    with pytest.raises(ConfigError) as err:
        spec.load(path)
    assert err.value.key == "objective.metric"


def test_digest_covers_text_params_options_and_version():
    base = Task("run", "a = 1\n", {"k": 1})
    assert base.digest == Task("run", "a = 1\n", {"k": 1}).digest
    others = [
        Task("run", "a = 2\n", {"k": 1}),
        Task("run", "a = 1\n", {"k": 2}),
        Task("bowl-radius", "a = 1\n", {"k": 1}),
        Task("run", "a = 1\n", {"k": 1}, resolution_mm=2.0),
        Task("run", "a = 1\n", {"k": 1}, version="another"),
    ]
    assert len({base.digest, *(t.digest for t in others)}) == 1 + len(others)


def test_store_round_trip_and_damaged_file(tmp_path):
    store = driver.Store(tmp_path / "evals")
    row = {"hash": "ab" * 32, "status": "ok", "metrics": {"x": 1.5}}
    store.put(row)
    assert store.get(row["hash"]) == row
    assert len(store) == 1
    (tmp_path / "evals" / f"{row['hash']}.json").write_text("{not json")
    assert store.get(row["hash"]) is None
    assert not list((tmp_path / "evals").glob(".*.tmp"))


def test_best_respects_constraints_and_goal(tmp_path):
    body = GRID + '[objective]\nmetric = "cycle_time_s"\n[[constraint]]\nmetric = "mechanical_valid"\n'
    study = spec.load(_write(tmp_path, body))
    rows = [
        {"status": "ok", "metrics": {"cycle_time_s": 10.0, "mechanical_valid": False}},
        {"status": "ok", "metrics": {"cycle_time_s": 20.0, "mechanical_valid": True}},
        {"status": "failed", "metrics": {}},
        {"status": "ok", "metrics": {"cycle_time_s": 15.0, "mechanical_valid": True}},
    ]
    assert driver.best(study, rows) is rows[3]
    assert driver.score(study, rows[0]) is None


def test_least_margin_is_the_tightest_error_over_its_limit():
    summary = {
        "valid": True,
        "mechanical_valid": True,
        "reachable": True,
        "cycle_time_s": 3.0,
        "tow_quality": {"coverage_pct": 99.5},
        "max_normal_error_deg": 0.25,
        "max_tracking_error_mm": 0.09,
        "max_contact_error_mm": 0.01,
    }
    limits = {"max_normal_error_deg": 0.5, "max_tracking_error_mm": 0.1, "max_contact_error_mm": 0.1}
    assert run_metrics(summary, limits)["least_margin"] == pytest.approx(0.1)


def test_outputs_of_a_four_parameter_study(tmp_path):
    study = spec.load(STUDIES / "arm_layout.toml")
    points = spec.random_points(study.parameters, 6, seed=1)
    rows = []
    for i, p in enumerate(points):
        r_max = None if i == 2 else 60.0 + i
        rows.append(
            {
                "hash": f"{i:064x}",
                "params": p,
                "status": "failed" if r_max is None else "ok",
                "reason": "ConfigError: x" if r_max is None else "",
                "metrics": {} if r_max is None else {"r_max_min_mm": r_max, "r_max_still_mm": r_max},
                "result": {},
                "wall_s": 1.0,
                "text": f"name = 'p{i}'\n",
            }
        )
    info = outputs.write(study, rows, tmp_path, computed=6, wall_s=2.0)
    assert info["best"]["params"] == points[5] and info["failed"] == 1 and info["feasible"] == 5
    assert (tmp_path / "best.toml").read_text() == "name = 'p5'\n"
    assert len((tmp_path / "results.csv").read_text().splitlines()) == 7
    for name in ("parallel.png", "history.png", "report.html", "study.json"):
        assert (tmp_path / name).stat().st_size > 0


class FakeEngine:
    """Stands in for Ray: each task's objective is a smooth function of its parameters (no simulation)."""

    def __init__(self) -> None:
        self.calls = 0

    def map(self, fn, items):
        for i, t in enumerate(items):
            self.calls += 1
            x = [t.params[k] for k in sorted(t.params)]
            r = 100.0 - sum((v - 100.0) ** 2 for v in x[:3]) / 100.0
            metrics = {"r_max_min_mm": r, "r_max_still_mm": r}
            yield i, {"hash": t.digest, "params": t.params, "status": "ok", "reason": "", "metrics": metrics}, None


def test_tpe_points_depend_on_seed_and_batch_only(tmp_path):
    study = spec.load(STUDIES / "arm_layout.toml")
    short = dataclasses.replace(study, samples=4)
    rows8, computed8 = driver.run(dataclasses.replace(study, samples=8), FakeEngine(), tmp_path / "a")
    rows4, _ = driver.run(short, FakeEngine(), tmp_path / "b")
    assert computed8 == 8
    assert [r["params"] for r in rows4] == [r["params"] for r in rows8[:4]]
    # the longer study into the shorter one's folder computes only the 4 points it lacks
    engine = FakeEngine()
    rows, computed = driver.run(dataclasses.replace(study, samples=8), engine, tmp_path / "b")
    assert computed == 4 and engine.calls == 4
    assert [r["params"] for r in rows] == [r["params"] for r in rows8]
