"""A `cell plan` or `cell run` killed by SIGINT or SIGKILL at any moment leaves no partial `--out`: the
folder is the previous good result or the new whole one, and the next run cleans up what a kill left."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cell.output import file_digest, read_manifest

#: The bundled scenarios of this checkout.
SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"

pytestmark = pytest.mark.slow

#: When to kill: seconds after the start (import, load, plan, simulate), or "partial" = as soon as the
#: hidden temporary results folder appears (while the results are being written).
MOMENTS = {"plan": (0.5, 2.0, 4.0, "partial"), "run": (3.0, "partial")}


def _start(command: str, scenario: Path, out: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.Popen(
        [sys.executable, "-m", "cell.cli", command, str(scenario), "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
    )


def _whole(out: Path) -> dict:
    """The folder's manifest, after checking every file it lists is there with its digest."""
    manifest = read_manifest(out)
    assert manifest is not None, f"{out} has no manifest"
    for name, digest in manifest["files"].items():
        assert file_digest(out / name) == digest, name
    return manifest


def _made_from(out: Path) -> str:
    """The name of the scenario whose result `out` holds (`cell plan`: quality.json, `cell run`: summary.json)."""
    for name in ("quality.json", "summary.json"):
        if (out / name).is_file():
            return Path(str(json.loads((out / name).read_text())["scenario"])).stem
    raise AssertionError(f"{out} holds no quality.json or summary.json")


def _partials(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.glob(f".{out.name}.*") if p.name.endswith(".partial"))


def _kill_at(proc: subprocess.Popen, out: Path, moment: float | str, sig: int) -> None:
    start = time.monotonic()
    while proc.poll() is None and time.monotonic() - start < 300:
        if moment == "partial" and _partials(out):
            break
        if moment != "partial" and time.monotonic() - start >= moment:
            break
        time.sleep(0.005)
    if proc.poll() is None:
        proc.send_signal(sig)
    proc.wait(timeout=300)


@pytest.mark.parametrize(("command", "old", "new"), [("plan", "bowl_paper", "plane"), ("run", "plane", "bowl_paper")])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_a_killed_command_keeps_the_previous_result(tmp_path, command, old, new, sig):
    out = tmp_path / "res"
    first = _start(command, SCENARIOS / f"{old}.toml", out)
    assert first.wait(timeout=600) in (0, 1), first.stderr.read().decode()
    good = _whole(out)
    for moment in MOMENTS[command]:
        proc = _start(command, SCENARIOS / f"{new}.toml", out)
        _kill_at(proc, out, moment, sig)
        err = proc.stderr.read().decode().strip()
        now = _whole(out)  # never partial: the old result, or the new one if it finished first
        # Finished = the new result is in place. A signal that lands after the commit (while the last lines
        # print, or while Python shuts down) ends a process whose work is done: its exit code is no guide.
        finished = now != good
        assert now == good or _made_from(out) == new, (moment, proc.returncode, err)
        if sig == signal.SIGINT and not finished:
            if proc.returncode == 130:  # caught by cell: one line, no traceback
                assert "Traceback" not in err and "\n" not in err, err
            assert _partials(out) == [], moment  # Ctrl-C cleans up after itself
        good = now
    # What SIGKILL left behind is cleaned by the next run into the same place.
    last = _start(command, SCENARIOS / f"{old}.toml", out)
    assert last.wait(timeout=600) in (0, 1)
    _whole(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]
