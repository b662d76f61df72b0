"""The built wheel works without the source tree: it carries its models and scenarios and finds them.

The wheel is built from a copy of the checkout and installed into a fresh virtual environment outside it.
That environment sees the third-party packages of the one running the tests through a path entry (so the
test downloads nothing), but neither the checkout nor its editable install: `cell` can only come from
the wheel. Every command then runs from an empty temporary folder.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import site
import subprocess
import sys
import sysconfig
import urllib.request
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

    # The README's first command: the bundled bowl, laid and judged by every machine and process check
    # (with its two explicit tolerances, scenarios/README.md "The bundled bowl"), exits 0 with its results.
    run = _run([cell, "run", "bowl", "--out", "B"], work, env, timeout=1200)
    assert run.returncode == 0, run.stderr
    summary = json.loads((work / "B" / "summary.json").read_text())
    assert summary["valid"] is True and summary["mechanical_valid"] is True and not summary["failed_checks"]
    assert {"log.npz", "report.html", "manifest.json", "scenario.toml"} <= {p.name for p in (work / "B").iterdir()}
    assert not [p for p in work.iterdir() if p.name != "B"]  # nothing half-written beside it

    scene = _run([cell, "scene", "bowl", "--out", "bowl.xml"], work, env)
    assert scene.returncode == 0, scene.stderr
    check = "import sys, mujoco; m = mujoco.MjModel.from_xml_path(sys.argv[1]); print(m.nq, m.nu, m.neq, m.nmesh)"
    compiled = _run([str(venv / "bin" / "python"), "-c", check, str(work / "bowl.xml")], work, env)
    assert compiled.returncode == 0, compiled.stderr
    _, model = workcell.compose(pipeline.cell_config(scenario_file.load(scenario("bowl"))))
    assert [int(v) for v in compiled.stdout.split()] == [model.nq, model.nu, model.neq, model.nmesh]


#: One cheap invocation of each command the README's "Commands" table lists, run from the wheel in a folder
#: where `cell run plane --out R` has run. Each is (arguments, expected exit code, a file it must write).
COMMANDS: dict[str, list[tuple[list[str], int, str | None]]] = {
    "run": [(["run", "bowl_paper", "--out", "BP"], 1, "BP/summary.json")],
    "scenarios": [(["scenarios"], 0, None)],
    "scene": [(["scene", "--out", "bare.xml"], 0, "bare.xml")],
    "render": [(["render", "R", "--width-px", "160", "--height-px", "120", "--speedup", "50"], 0, "R/video.mp4")],
    "view": [],  # a server: started and read by `test_cell_view_serves_the_run_from_the_wheel`
    "plan": [(["plan", "bowl_geodesic", "--out", "P"], 0, "P/quality.json")],
    "export": [(["export", "R", "--post", "json", "--out", "E"], 0, "E/program.json")],
    "replay": [(["replay", "E", "--out", "RR"], 0, "RR/replay.json")],
    "bowl-radius": [
        (["bowl-radius", "--modes", "still", "--resolution-mm", "10", "--process-tries", "0", "--out", "BR"], 0, None)
    ],
    "study": [(["study", "smoke", "--out", "S", "--workers", "2"], 0, "S/results.csv")],
    "workspace": [(["workspace", "limits"], 0, None)],
    "arm": [(["arm", "fk", "--q-deg", "0", "0", "90", "0", "0", "0"], 0, None)],
    "platform": [(["platform", "ik", "--roll-deg", "2"], 0, None)],
    "cobot3dp": [(["cobot3dp", "line", "--out", "C"], 0, None)],
    "bench": [(["bench", "--only", "arm", "--repeats", "1"], 0, None)],
}


def _readme_commands() -> set[str]:
    """The command names of the README's "Commands" table."""
    text = (CHECKOUT / "README.md").read_text()
    table = text.split("## Commands", 1)[1].split("\n## ", 1)[0]
    return set(re.findall(r"^\| `cell ([a-z0-9-]+)", table, flags=re.MULTILINE))


@pytest.fixture(scope="module")
def plate_run(installed: tuple[Path, Path, dict[str, str]], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An empty folder in which the wheel's `cell run plane --out R` has run."""
    _, venv, env = installed
    work = tmp_path_factory.mktemp("readme")
    run = _run([str(venv / "bin" / "cell"), "run", "plane", "--out", "R"], work, env)
    assert run.returncode == 0, run.stderr
    return work


def test_every_readme_command_works_from_the_wheel(
    installed: tuple[Path, Path, dict[str, str]], plate_run: Path
) -> None:
    _, venv, env = installed
    assert _readme_commands() == set(COMMANDS), "a README command without a wheel check, or the reverse"
    for name, calls in COMMANDS.items():
        for args, code, written in calls:
            proc = _run([str(venv / "bin" / "cell"), *args], plate_run, env, timeout=600)
            assert proc.returncode == code, (name, proc.returncode, proc.stderr[-2000:])
            assert "Traceback" not in proc.stderr, (name, proc.stderr[-2000:])
            if written is not None:
                assert (plate_run / written).is_file(), (name, written)
    # The paper's program on the bowl is laid (every machine check passes), but its latitude circles fail
    # the process checks, so the run exits 1 (scenarios/README.md, "What the bundled scenarios fail").
    paper = json.loads((plate_run / "BP" / "summary.json").read_text())
    assert paper["mechanical_valid"] is True and paper["valid"] is False
    assert paper["failed_checks"] and all(c["check"] in paper["checks"] for c in paper["failed_checks"])


def test_cell_view_serves_the_run_from_the_wheel(installed: tuple[Path, Path, dict[str, str]], plate_run: Path) -> None:
    _, venv, env = installed
    server = subprocess.Popen(
        [str(venv / "bin" / "cell"), "view", "R", "--port", "0"],
        cwd=plate_run,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert server.stdout is not None
        url = None
        for line in server.stdout:
            found = re.search(r"http://[0-9.]+:[0-9]+\S*", line)
            if found:
                url = found.group(0)
                break
        assert url is not None, "cell view printed no address"
        with urllib.request.urlopen(url, timeout=30) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
    finally:
        server.terminate()
        server.wait(timeout=30)
