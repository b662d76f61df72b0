"""`cell study` on an embedded Ray: the bundled smoke study (CI's), resuming, failures as rows, bad addresses.

Ray takes seconds to start, so the module shares one local instance of 2 CPUs (`Engine` joins it).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cell.cli import main
from cell.studies import driver, spec
from cell.studies.engine import Engine
from cell.studies.evaluate import Task, load_scenario
from cell.study import pipeline

pytestmark = pytest.mark.slow

ray = pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "studies" / "smoke.toml"
#: Summary keys that time the run (wall clock), which two runs of the same scenario never share.
TIMES = {"wall_time_s", "sim_wall_time_s", "realtime_factor", "file"}


@pytest.fixture(scope="module")
def engine():
    with Engine(workers=2) as e:
        e.start()
        yield e
    ray.shutdown()


@pytest.fixture(scope="module")
def smoke(engine, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("study") / "smoke"
    assert main(["study", str(SMOKE), "--out", str(out), "--workers", "2"]) == 0
    return out


def _rows(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / driver.EVALS).glob("*.json"))]


def _timeless(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in TIMES}


def test_smoke_grid_equals_four_direct_runs(smoke):
    rows = _rows(smoke)
    assert len(rows) == 4
    assert {r["status"] for r in rows} == {"ok"}
    for row in rows:
        direct = pipeline.execute(load_scenario(row["text"])).summary.as_dict()
        # Bit-identical figures: every float of the summary, not approximately
        assert _timeless(row["result"]) == _timeless(direct)


def test_smoke_outputs(smoke):
    info = json.loads((smoke / "study.json").read_text())
    assert info["evaluations"] == 4 and info["computed"] == 4 and info["failed"] == 0
    lines = (smoke / "results.csv").read_text().splitlines()
    assert len(lines) == 1 + 4
    rows = _rows(smoke)
    feasible = [r for r in rows if r["metrics"]["mechanical_valid"]]
    fastest = min(feasible, key=lambda r: r["metrics"]["cycle_time_s"])
    assert (smoke / "best.toml").read_text() == fastest["text"]
    assert info["best"]["params"] == fastest["params"]
    for name in ("report.html", "history.png", "heatmap.png", "manifest.json"):
        assert (smoke / name).is_file()
    assert "cell study: smoke" in (smoke / "report.html").read_text()


def test_rerun_computes_nothing(smoke, capsys):
    before = {p.name: p.stat().st_mtime_ns for p in (smoke / driver.EVALS).glob("*.json")}
    assert main(["study", str(SMOKE), "--out", str(smoke), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["computed"] == 0 and info["evaluations"] == 4
    after = {p.name: p.stat().st_mtime_ns for p in (smoke / driver.EVALS).glob("*.json")}
    assert set(after) == set(before)


def test_a_study_stopped_after_two_evaluations_resumes(engine, tmp_path):
    study = spec.load(SMOKE)
    evals = tmp_path / driver.EVALS
    rows, computed = driver.run(study, engine, evals, limit=2)
    assert computed == 2 and len(rows) == 2
    first = {p.name: p.read_bytes() for p in evals.glob("*.json")}
    rows, computed = driver.run(study, engine, evals)
    assert computed == 2 and len(rows) == 4
    assert {p.name: p.read_bytes() for p in evals.glob("*.json") if p.name in first} == first


def test_a_failing_evaluation_is_a_row_with_its_reason(engine, tmp_path):
    body = SMOKE.read_text().replace("values = [45, 50]", "values = [45, 5000]")
    path = tmp_path / "bad.toml"
    path.write_text(body)
    study = spec.load(path)
    rows, computed = driver.run(study, engine, tmp_path / driver.EVALS)
    assert computed == 4
    failed = [r for r in rows if r["status"] == "failed"]
    assert [r["params"]["mandrel.radius_mm"] for r in failed] == [5000, 5000]
    assert all("mandrel.radius_mm = 5000" in r["reason"] and "ConfigError" in r["reason"] for r in failed)
    assert all(r["status"] == "ok" for r in rows if r["params"]["mandrel.radius_mm"] == 45)


def test_an_exception_in_a_task_is_a_failed_row(engine, tmp_path):
    store = driver.Store(tmp_path / driver.EVALS)
    t = Task("run", "this is not toml = = =", {"k": 1})
    counter = driver.Counter(1, None)
    (row,) = driver.evaluate_all([t], engine, store, counter)
    assert row["status"] == "failed" and "syntax" in row["reason"]


@pytest.mark.parametrize("address", ["ray://127.0.0.1:1", "127.0.0.1:1", "not an address"])
def test_unreachable_address_is_one_line_exit_2(tmp_path, capsys, address):
    out = tmp_path / "never"
    assert main(["study", str(SMOKE), "--out", str(out), "--address", address]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cell: error:") and "\n" not in err and "--address" in err
    assert not out.exists()


def test_bowl_radius_workers_equals_the_serial_search(engine, capsys):
    args = ["bowl-radius", "--modes", "still", "--resolution-mm", "5", "--json"]
    assert main([*args, "--workers", "2"]) == 0
    on_ray = json.loads(capsys.readouterr().out)
    # The serial search also answers under the process rules unless told not to; the Ray one does not.
    assert main([*args, "--process-tries", "0"]) == 0
    serial = json.loads(capsys.readouterr().out)
    del on_ray["wall_time_s"], serial["wall_time_s"]
    assert on_ray == serial


def test_bundled_study_by_name(tmp_path, capsys):
    # the name resolves to the bundled file; a bad --workers is refused before any work
    assert main(["study", "smoke", "--out", str(tmp_path / "x"), "--workers", "0"]) == 2
    assert "--workers" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
