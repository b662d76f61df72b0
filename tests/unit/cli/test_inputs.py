"""Every command's inputs are checked: bad input is one line on stderr, exit 2, and nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from cell.cli.app import main

#: The bundled scenarios of this checkout.
SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def _one_line_exit_2(capsys, argv: list[str]) -> str:
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith("cell: error: ") and "\n" not in err and len(err) < 400
    return err


@pytest.mark.parametrize(
    "argv",
    [
        ["arm", "fk", "--q-deg", "nan", "0", "0", "0", "0", "0"],
        ["arm", "fk", "--q-deg", "0", "inf", "0", "0", "0", "0"],
        ["arm", "ik", "--pose", "nan", "0", "300", "180", "0", "0"],
        ["arm", "ik", "--pose", "300", "0", "300", "180", "inf", "0"],
        ["arm", "ik", "--pose", "1e300", "0", "300", "180", "0", "0"],
        ["arm", "ik", "--pose", "300", "0", "300", "180", "0", "0", "--ref-deg", "nan", "0", "0", "0", "0", "0"],
        ["platform", "ik", "--roll-deg", "inf"],
        ["platform", "ik", "--x-mm", "nan"],
        ["platform", "fk", "--theta-deg", "1e300", "0", "0", "0", "0", "0"],
    ],
    ids=lambda a: " ".join(a[:2] + [x for x in a if x in ("nan", "inf", "-inf", "1e300")]),
)
def test_non_finite_numbers_are_refused(capsys, argv):
    err = _one_line_exit_2(capsys, argv)
    assert "finite" in err


def test_a_binary_poses_file_is_refused(capsys, tmp_path):
    poses = tmp_path / "poses.csv"
    poses.write_bytes(bytes(range(256)) * 4)
    out = tmp_path / "out"
    _one_line_exit_2(capsys, ["arm", "ik", "--poses", str(poses), "--out", str(out)])
    poses.write_bytes(b"x_mm,y_mm,z_mm,roll_deg,pitch_deg,yaw_deg\n1,2,3,\0,5,6\n")
    _one_line_exit_2(capsys, ["arm", "ik", "--poses", str(poses), "--out", str(out)])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["poses.csv"]


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("[motion]", "[motoin]", "motoin"),
        ('name = "bowl_paper"', 'name = "bowl_paper"\ncolour = "red"', "colour"),
        ("speed_mm_s = 100", 'speed_mm_s = "fast"', "motion.speed_mm_s"),
        ('mode = "still"', 'mode = "still"\n[simulation]\ntimestep_ms = 9', "simulation.timestep_ms"),
        ("point_spacing_mm = 5", "point_spacing_mm = 1e-6", "layup.point_spacing_mm"),
        ("tows = 8", "tows = 9223372036854775807", "layup.tows"),
    ],
)
def test_plan_validates_the_whole_scenario(capsys, tmp_path, old, new, key):
    text = (SCENARIOS / "bowl_paper.toml").read_text()
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new, 1))
    err = _one_line_exit_2(capsys, ["plan", str(bad), "--out", str(tmp_path / "out")])
    assert str(bad) in err and key in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_plan_checks_its_options_before_planning(capsys, tmp_path):
    _one_line_exit_2(
        capsys, ["plan", str(SCENARIOS / "bowl_paper.toml"), "--out", str(tmp_path / "o"), "--sample-spacing-mm", "nan"]
    )
    assert not any(tmp_path.iterdir())


def test_names_too_long_for_the_filesystem_are_one_line(capsys, tmp_path):
    long = "a" * 1000
    for argv in (
        ["plan", str(tmp_path / f"{long}.toml"), "--out", str(tmp_path / "o")],
        ["plan", str(SCENARIOS / "plane.toml"), "--out", str(tmp_path / long)],
        ["arm", "ik", "--poses", str(tmp_path / f"{long}.csv")],
        ["render", str(tmp_path / long)],
    ):
        err = _one_line_exit_2(capsys, argv)
        assert long not in err
    assert not any(tmp_path.iterdir())


def test_a_fine_quality_sample_spacing_counts_against_the_budget(capsys, tmp_path):
    argv = ["plan", str(SCENARIOS / "y_shape.toml"), "--out", str(tmp_path / "o"), "--sample-spacing-mm", "0.1"]
    err = _one_line_exit_2(capsys, argv)
    assert "--sample-spacing-mm" in err and "budget.max_quality_work" in err
    assert not any(tmp_path.iterdir())
