"""A study over a platform key on an embedded Ray: the geometry reaches the planner, the cell and the checks
(R_max changes with the rod length), and each row is the direct `cell bowl-radius` of its scenario."""

from __future__ import annotations

import json
import tomllib

import pytest

from cell.cli import main
from cell.planning.decompose import Mode
from cell.studies import driver
from cell.studies.evaluate import load_scenario
from cell.study import bowl_radius

pytestmark = pytest.mark.slow

pytest.importorskip("ray")

STUDY = """
name = "platform_rod"
[base]
scenario = "bowl_paper"
experiment = "bowl-radius"
modes = ["still"]
resolution_mm = 2
confirm = false
[[parameter]]
key = "platform.L_mm"
values = [160, 150]
[objective]
metric = "r_max_still_mm"
"""


def test_a_rod_length_study_changes_r_max(tmp_path):
    study = tmp_path / "platform_rod.toml"
    study.write_text(STUDY)
    out = tmp_path / "out"
    assert main(["study", str(study), "--out", str(out), "--workers", "2"]) == 0
    rows = {
        json.loads(p.read_text())["params"]["platform.L_mm"]: json.loads(p.read_text())
        for p in (out / driver.EVALS).glob("*.json")
    }
    assert set(rows) == {160, 150} and {r["status"] for r in rows.values()} == {"ok"}
    for length, row in rows.items():
        assert tomllib.loads(row["text"])["platform"]["L_mm"] == length
        sc = load_scenario(row["text"])
        assert sc.decomposition.geometry.L == pytest.approx(length * 1e-3, rel=1e-15)
        direct = bowl_radius.bowl_radius(sc, [Mode.STILL], resolution=2e-3, confirm=False).as_dict()
        assert direct["still_mm"] == row["metrics"]["r_max_still_mm"]
        assert {k: v for k, v in direct.items() if "time" not in k} == {
            k: v for k, v in row["result"].items() if "time" not in k
        }
    # A shorter rod lowers the platform's home and the mandrel with it: the still machine's R_max moves.
    assert rows[150]["metrics"]["r_max_still_mm"] != rows[160]["metrics"]["r_max_still_mm"]
