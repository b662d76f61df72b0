"""The passive cobot's runs repeated: the same outputs, byte for byte, from the same inputs (the simulation,
`cell cobot3dp sim` and `cell cobot3dp line`). Two full runs each: the slow tier (moved from
tests/unit/cobot3dp/)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cell.cli import app
from cell.cobot3dp import cli as command
from cell.cobot3dp import sim
from cell.output import MANIFEST
from tests.unit.cobot3dp.test_cli import _read

pytestmark = pytest.mark.slow


def _run(*argv: str) -> int:
    return app.main(["cobot3dp", *argv])


def test_simulation_is_deterministic() -> None:
    script = sim.FREE_SCRIPT[:2]
    cobot = sim.load()
    a = sim.simulate(cobot, script, 0.8, log_every=25)
    b = sim.simulate(cobot, script, 0.8, log_every=25)  # the same model again: a run leaves nothing in it
    c = sim.simulate(sim.load(), script, 0.8, log_every=25)  # and a fresh load
    for name in sim.SimLog.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        np.testing.assert_array_equal(getattr(a, name), getattr(c, name), err_msg=name)


def test_line_is_byte_identical_when_run_again(tmp_path: Path) -> None:
    assert _run("line", "--out", str(tmp_path / "first")) == 0
    assert _run("line", "--out", str(tmp_path / "again")) == 0
    for name in ("line.csv", "run.json", "steering_phi1.png"):
        assert (tmp_path / "again" / name).read_bytes() == (tmp_path / "first" / name).read_bytes(), name


def test_sim_free_writes_a_log_and_is_byte_identical(tmp_path: Path) -> None:
    runs = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert _run("sim", "--mode", "free", "--out", str(out), "--duration-s", "0.45") == 0
        runs.append(out)
    assert {p.name for p in runs[0].iterdir()} == {"log.csv", "summary.json", MANIFEST}
    for name in ("log.csv", "summary.json"):
        assert (runs[0] / name).read_bytes() == (runs[1] / name).read_bytes(), name
    log = _read(runs[0] / "log.csv")
    assert tuple(log) == command.SIM_COLUMNS
    np.testing.assert_allclose(np.diff(log["t_s"]), 0.005, atol=1e-12)
    summary = json.loads((runs[0] / "summary.json").read_text())
    assert summary["valid"] and summary["push_direction_error_deg"][0] < 1
    assert np.isnan(log["wall_distance_mm"]).all()
