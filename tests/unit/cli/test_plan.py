"""`cell plan`: the fibre path of a scenario and its quality, written atomically; nothing on an error.
The bundled Y-shape, mesh and bowl scenarios, slower to plan (the bowl's 302 courses: a minute), are
checked the same way in `tests/integration/test_plan.py`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from cell.cli import plan as plan_command
from cell.errors import ConfigError
from cell.layup.paths import ToolPath
from cell.output import MANIFEST, write_manifest
from cell.resources import scenarios_path


def _cell_plan(*argv: str) -> int:
    parser = argparse.ArgumentParser()
    plan_command.register(parser.add_subparsers())
    args = parser.parse_args(["plan", *argv])
    return args.func(args)


def check_cell_plan(name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`cell plan` of the bundled scenario `name` replaces its earlier results with the path and quality."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "stale.txt").write_text("from an earlier run")
    write_manifest(out, "cell plan")
    assert _cell_plan(str(scenarios_path() / f"{name}.toml"), "--out", str(out), "--json") == 0
    report = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in out.iterdir()) == sorted([*plan_command.OUTPUTS, MANIFEST])
    assert json.loads((out / "quality.json").read_text())["digest"] == report["digest"]
    assert ToolPath.load(out / "path.csv").digest() == report["digest"]
    assert ToolPath.load(out / "path.npz").digest() == report["digest"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no temporary folders left
    # The Y "top" scenario lays one lane along the top of each pair of branches: a band, not the surface.
    # The plate's tows are cut at its part, a 50.8 mm square in the middle of the 203.2 mm mould plate (1/16
    # of its top): the trimmed course bands cover ~14 % of the plate's top (the tows themselves cover the
    # part: tests/unit/layup). The bowl's plies leave out its polar cap and the ring about the flange-dome
    # corner (a separate patch each): its courses cover 65 % of the dome, and its tows 97.9 % of the ply.
    assert report["quality"]["coverage_pct"] > {"y_shape": 5, "plane": 100 / 16, "bowl": 60}.get(name, 75)
    if name == "bowl":
        assert report["tow_quality"]["coverage_pct"] > 97.5


def test_cell_plan_writes_the_program_and_its_quality(tmp_path: Path, capsys) -> None:
    check_cell_plan("plane", tmp_path, capsys)


def test_cell_plan_leaves_nothing_on_error(tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('[mandrel]\nkind = "bowl"\nradius_mm = 50\n[layup]\ntows = 4\nspeed = 3\n')
    with pytest.raises(ConfigError, match=r"bad.toml: layup.speed"):
        _cell_plan(str(bad), "--out", str(tmp_path / "out"))
    assert [p.name for p in tmp_path.iterdir()] == ["bad.toml"]
