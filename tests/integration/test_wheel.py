"""The built wheel works without the source tree: it carries its models and scenarios and finds them.

The wheel is built from a copy of the checkout and installed into a fresh virtual environment outside it.
That environment sees the third-party packages of the one running the tests through a path entry (so the
test downloads nothing), but neither the checkout nor its editable install: `cell` can only come from
the wheel. Every command then runs from an empty temporary folder.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from cell.resources import scenario
from cell.sim import workcell
from cell.study import pipeline
from cell.study import scenario as scenario_file

CHECKOUT = Path(__file__).resolve().parents[2]
#: What the wheel must carry from the top-level data folders.
DATA_SUFFIXES = {".xml", ".stl", ".obj", ".md", ".toml", ".csv"}
#: Not copied into the build: VCS data, environments, build leftovers, results.
IGNORED = shutil.ignore_patterns(".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", "results", "tests")

pytestmark = pytest.mark.slow


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict[str, str]]:
    """(wheel, venv, environment) with the wheel installed into a fresh venv."""
    root = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    source = root / "source"
    shutil.copytree(CHECKOUT, source, symlinks=True, ignore=IGNORED)
    dist = root / "dist"
    build = _run([sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "-q", "-w", str(dist)], root, env)
    assert build.returncode == 0, build.stderr
    (wheel,) = dist.glob("*.whl")

    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    purelib = Path(
        subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    # A plain path entry: its own .pth files (the editable install of the checkout) are not processed.
    ours = dict.fromkeys([*site.getsitepackages(), sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]])
    (purelib / "zz_test_dependencies.pth").write_text("".join(f"{p}\n" for p in ours if Path(p) != purelib))
    install = _run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", str(wheel)], root, env
    )
    assert install.returncode == 0, install.stderr
    return wheel, venv, env


def test_the_wheel_carries_every_model_and_scenario_file(installed: tuple[Path, Path, dict[str, str]]) -> None:
    wheel, _, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    for folder in ("models", "scenarios"):
        expected = {
            f"cell/_data/{p.relative_to(CHECKOUT).as_posix()}"
            for p in (CHECKOUT / folder).rglob("*")
            if p.suffix.lower() in DATA_SUFFIXES
        }
        assert expected and expected <= names, sorted(expected - names)


def test_cell_comes_from_the_wheel(installed: tuple[Path, Path, dict[str, str]], tmp_path: Path) -> None:
    _, venv, env = installed
    proc = _run([str(venv / "bin" / "python"), "-c", "import cell; print(cell.__file__)"], tmp_path, env)
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()).is_relative_to(venv)


def test_named_run_scenarios_and_scene_work_from_an_empty_folder(
    installed: tuple[Path, Path, dict[str, str]], tmp_path: Path
) -> None:
    _, venv, env = installed
    cell = str(venv / "bin" / "cell")
    work = tmp_path / "empty"
    work.mkdir()

    listed = _run([cell, "scenarios"], work, env)
    assert listed.returncode == 0, listed.stderr
    bundled = sorted(p.stem for p in (CHECKOUT / "scenarios").glob("*.toml"))
    assert [line.split()[0] for line in listed.stdout.splitlines()] == bundled

    # The plate is the bundled layup that passes every machine and process check, so its run exits 0. No
    # bundled bowl does yet (scenarios/README.md, "What the bundled scenarios fail"): the paper's program is
    # mechanically valid but fails the process checks, the geodesic one fails reach near the pole, coverage
    # on the flange and the overlap at the pole. When one passes, this should run `cell run bowl`.
    run = _run([cell, "run", "plane", "--out", "R"], work, env)
    assert run.returncode == 0, run.stderr
    summary = json.loads((work / "R" / "summary.json").read_text())
    assert summary["valid"] is True
    assert {"log.npz", "report.html", "manifest.json", "scenario.toml"} <= {p.name for p in (work / "R").iterdir()}

    scene = _run([cell, "scene", "bowl", "--out", "bowl.xml"], work, env)
    assert scene.returncode == 0, scene.stderr
    check = "import sys, mujoco; m = mujoco.MjModel.from_xml_path(sys.argv[1]); print(m.nq, m.nu, m.neq, m.nmesh)"
    compiled = _run([str(venv / "bin" / "python"), "-c", check, str(work / "bowl.xml")], work, env)
    assert compiled.returncode == 0, compiled.stderr
    _, model = workcell.compose(pipeline.cell_config(scenario_file.load(scenario("bowl"))))
    assert [int(v) for v in compiled.stdout.split()] == [model.nq, model.nu, model.neq, model.nmesh]
