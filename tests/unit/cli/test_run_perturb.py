"""`cell run --perturb N` and `--perturb-seed` refuse bad values in one line (exit 2) before anything runs or
is written."""

from __future__ import annotations

import pytest


@pytest.mark.parametrize("value", ["0", "-3", "101", "abc", "2.5", ""])
def test_a_bad_perturb_value_is_exit_2_in_one_line_and_writes_nothing(tmp_path, cli, value):
    out = tmp_path / "out"
    proc = cli("run", "plane", "--out", str(out), "--perturb", value)
    line = proc.stderr.strip()
    assert proc.returncode == 2, proc.stderr
    assert "\n" not in line and "--perturb" in line and "Traceback" not in line
    assert not out.exists()


@pytest.mark.parametrize("value", ["-1", "x", str(2**63)])
def test_a_bad_perturb_seed_is_exit_2_in_one_line(tmp_path, cli, value):
    proc = cli("run", "plane", "--out", str(tmp_path / "out"), "--perturb", "2", "--perturb-seed", value)
    assert proc.returncode == 2 and "--perturb-seed" in proc.stderr and "\n" not in proc.stderr.strip()
    assert not (tmp_path / "out").exists()
