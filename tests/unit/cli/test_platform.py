"""`cell platform ik|fk` and the platform bench rows."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cell import bench
from cell.bench import platform as platform_bench
from cell.cli import app
from cell.math import se3
from cell.robots import rss6 as P
from cell.study import workspace


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = app.main(argv)
    return code, capsys.readouterr().out


def test_the_command_and_the_suite_are_registered() -> None:
    assert "cell.cli.platform" in app.COMMANDS
    assert "cell.bench.platform" in bench.SUITES


def test_ik_then_fk_round_trips_in_mm_and_degrees(capsys: pytest.CaptureFixture[str]) -> None:
    pose = {"x-mm": 12.5, "y-mm": -7.0, "z-mm": 160.0, "roll-deg": 3.0, "pitch-deg": -4.0, "yaw-deg": 6.0}
    argv = ["platform", "ik", "--json"] + [a for k, v in pose.items() for a in (f"--{k}", str(v))]
    code, out = _run(argv, capsys)
    ik = json.loads(out)
    assert code == 0 and ik["pose_valid"] and ik["reason"] == ["OK"] * 6
    T = se3.from_xyz_rpy(np.array([12.5, -7.0, 160.0]) * 1e-3, np.deg2rad([3.0, -4.0, 6.0]))
    np.testing.assert_allclose(ik["theta_deg"], np.rad2deg(P.ik(T).theta[0]), atol=1e-12)

    code, out = _run(["platform", "fk", "--json", "--theta-deg", *map(str, ik["theta_deg"])], capsys)
    fk = json.loads(out)
    assert code == 0 and fk["status"] == "CONVERGED"
    for key, value in pose.items():
        assert fk["pose"][key.replace("-", "_")] == pytest.approx(value, abs=1e-7)


def test_ik_defaults_to_home_and_knows_the_compensation_pose(capsys: pytest.CaptureFixture[str]) -> None:
    code, out = _run(["platform", "ik", "--json"], capsys)
    assert code == 0 and json.loads(out)["theta_deg"] == pytest.approx([0.0] * 6, abs=1e-9)
    code, out = _run(["platform", "ik", "--paper-compensation", "--json"], capsys)
    comp = json.loads(out)
    assert code == 0 and comp["pose"]["roll_deg"] == pytest.approx(4.0)
    assert comp["pose"]["y_mm"] == pytest.approx(13.0)
    assert comp["pose"]["z_mm"] == pytest.approx(P.REFERENCE.home_height * 1e3 + 8.0)


def test_unreachable_pose_exits_1_and_says_why(capsys: pytest.CaptureFixture[str]) -> None:
    code, out = _run(["platform", "ik", "--z-mm", "260"], capsys)
    assert code == 1 and "OUT_OF_REACH" in out
    code, out = _run(["platform", "ik", "--z-mm", "260", "--json"], capsys)
    assert json.loads(out)["theta_deg"] == [None] * 6


def test_bench_rows_are_measured() -> None:
    rows = {r.name: r for r in platform_bench.rows(1)}
    assert set(rows) == {"platform_ik_legs_per_s", "platform_fk_us_median", "platform_scene_steps_per_s"}
    assert all(np.isfinite(r.value) and r.value > 0 for r in rows.values())
    assert rows["platform_fk_us_median"].extra["converged"] == 1.0
    assert rows["platform_fk_us_median"].extra["median_iterations"] >= 2


def _short_rods(tmp_path: Path) -> Path:
    f = tmp_path / "short_rods.toml"
    f.write_text('name = "short_rods"\n[mandrel]\nkind = "plane"\n[platform]\nL_mm = 150\n')
    return f


def test_the_scenario_platform_is_the_one_ik_and_fk_solve(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    g = P.Geometry(L=0.150)
    f = str(_short_rods(tmp_path))
    code, out = _run(["platform", "ik", "--json", "--x-mm", "5", "--scenario", f], capsys)
    ik = json.loads(out)
    assert code == 0
    assert g.home_height is not None and ik["pose"]["z_mm"] == pytest.approx(g.home_height * 1e3, abs=1e-9)
    T = se3.from_xyz_rpy(np.array([5e-3, 0.0, g.home_height]), np.zeros(3))
    np.testing.assert_allclose(ik["theta_deg"], np.rad2deg(P.ik(T, g).theta[0]), atol=1e-12)
    code, out = _run(["platform", "fk", "--json", "--scenario", f, "--theta-deg", *map(str, ik["theta_deg"])], capsys)
    assert code == 0 and json.loads(out)["pose"]["x_mm"] == pytest.approx(5.0, abs=1e-7)


def test_workspace_limits_follow_the_scenario_platform(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out = _run(["workspace", "limits", "--json", "--scenario", str(_short_rods(tmp_path))], capsys)
    assert code == 0
    assert json.loads(out) == workspace.limits(workspace.Criteria(), P.Geometry(L=0.150)).as_dict()


def test_a_missing_scenario_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = app.main(["platform", "ik", "--scenario", str(tmp_path / "none.toml")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "none.toml" in err


def test_a_reader_that_leaves_early_is_no_internal_error() -> None:
    # `cell platform ik --json | head -1`: the pipe closes before cell writes; cell stops quietly (141).
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; time.sleep(1.5); from cell.cli import main; sys.exit(main())",
            "platform",
            "ik",
            "--json",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141 and err == ""
