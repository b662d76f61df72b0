"""`cell export`, `cell replay` and `[path] file` refuse bad input with one line, exit 2, nothing written."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from tests.unit.cli.conftest import Ran

SCENARIO = """name = "ext"
[mandrel]
kind = "plane"
length_mm = 101.6
width_mm = 101.6
thickness_mm = 10
[layup]
tows = 4
[path]
file = "courses.csv"
"""


def test_a_bad_external_path_writes_nothing(cli: Callable[..., Ran], tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text(SCENARIO)
    rows = "".join(f"0,{x},0,10.5,0,0,1\n" for x in (-20, 0, 20))  # 0.5 mm above the plate's top
    (tmp_path / "courses.csv").write_text("course,x_mm,y_mm,z_mm,nx,ny,nz\n" + rows)
    out = tmp_path / "out"
    ran = cli("run", str(tmp_path / "s.toml"), "--out", str(out))
    assert ran.returncode == 2 and not out.exists()
    assert ran.stderr.count("\n") == 1 and "courses.csv: line 2 x_mm,y_mm,z_mm" in ran.stderr and "0.5 mm" in ran.stderr
    (tmp_path / "s.toml").write_text(SCENARIO + "surface_tolerance_mm = 1\n")
    (tmp_path / "courses.csv").write_text("course,x_mm,y_mm,z_mm,nx,ny\n" + rows)
    ran = cli("run", str(tmp_path / "s.toml"), "--out", str(out))
    assert ran.returncode == 2 and not out.exists() and "nz missing" in ran.stderr


def test_export_and_replay_refuse_what_they_cannot_read(cli: Callable[..., Ran], tmp_path: Path) -> None:
    out = tmp_path / "out"
    ran = cli("export", str(tmp_path), "--post", "fanuc", "--out", str(out))
    assert ran.returncode == 2 and "--post = 'fanuc'" in ran.stderr and not out.exists()
    ran = cli("export", str(tmp_path), "--out", str(out))
    assert ran.returncode == 2 and "scenario.toml = 'missing'" in ran.stderr and not out.exists()
    ran = cli("replay", str(tmp_path), "--out", str(out))
    assert ran.returncode == 2 and "program.json" in ran.stderr and not out.exists()


def test_an_external_path_may_not_take_a_results_files_name(cli: Callable[..., Ran], tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text(SCENARIO.replace("courses.csv", "path.csv"))
    (tmp_path / "path.csv").write_text("course,x_mm,y_mm,z_mm,nx,ny,nz\n0,0,0,10,0,0,1\n0,5,0,10,0,0,1\n")
    ran = cli("run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"))
    assert ran.returncode == 2 and "path.file = 'path.csv'" in ran.stderr and not (tmp_path / "out").exists()
