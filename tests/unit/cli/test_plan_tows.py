"""`cell plan` judges the tows as `cell run` does: the same per-tow quality, the same refusal."""

from __future__ import annotations

import json
from pathlib import Path

from cell.cli import main
from cell.layup.paths import ToolPath
from cell.resources import scenarios_path
from cell.study import pipeline, scenario

PLATE = """
name = "small"
[mandrel]
kind = "plane"
length_mm = 60
width_mm = 40
[layup]
tow_width_mm = 6.35
tows = 4
plies_deg = [0, 90]
"""


def test_quality_json_carries_the_tow_quality_of_cell_run(tmp_path: Path, capsys) -> None:
    file = tmp_path / "small.toml"
    file.write_text(PLATE)
    out = tmp_path / "out"
    assert main(["plan", str(file), "--out", str(out)]) == 0
    assert "tows: coverage" in capsys.readouterr().out
    written = json.loads((out / "quality.json").read_text())
    # The program written is the one judged, and the figures are those `summary.json` would carry for it.
    program = ToolPath.load(out / "path.npz")
    assert program.digest() == written["digest"]
    sc = scenario.load(file, simulate=False)
    expected = json.loads(json.dumps(pipeline.tow_quality_of(sc, program).as_dict()))
    assert written["tow_quality"] == expected
    assert written["tow_quality"]["cuts"] == written["tow_quality"]["adds"] > 0


def test_a_layup_with_every_tow_dropped_is_refused_like_cell_run(tmp_path: Path, capsys) -> None:
    # The paper's bowl program with the tow planner free to drop what breaks a limit: its flange hoops
    # (radii 65 to 90 mm) and dome circles all steer far tighter than 1350 mm, so no tow is left.
    text = (scenarios_path() / "bowl_paper.toml").read_text().replace("drop_tows = false", "drop_tows = true")
    file = tmp_path / "dropped.toml"
    file.write_text(text)
    out = tmp_path / "out"
    assert main(["plan", str(file), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "every tow dropped" in err and "Traceback" not in err
    assert not out.exists()
    assert main(["run", str(file), "--out", str(tmp_path / "run")]) == 2
    assert "every tow dropped" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
