"""`cell cobot3dp line|sim`: outputs, units, determinism, atomic folders and one-line errors."""

from __future__ import annotations

import csv
import json
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from cell.cli import app
from cell.cobot3dp import cli as command
from cell.output import MANIFEST

#: The checkout this test runs from (put first on a subprocess's path).
CHECKOUT = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True, scope="module")
def only_this_command() -> Iterator[None]:
    # The real `app.main`, with this sub-command registered (the others are not under test here).
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(app, "COMMANDS", ("cell.cobot3dp.cli",))
        yield


def _run(*argv: str) -> int:
    return app.main(["cobot3dp", *argv])


def _read(path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


@pytest.fixture(scope="module")
def line_out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("line") / "run"
    assert _run("line", "--out", str(out)) == 0
    return out


def test_line_writes_the_csv_and_the_scripts_plots(line_out: Path) -> None:
    names = {p.name for p in line_out.iterdir()}
    assert names == {"line.csv", "run.json", MANIFEST, *(p[0] for p in command.LINE_PLOTS)}
    for name, *_ in command.LINE_PLOTS:
        data = (line_out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    table = _read(line_out / "line.csv")
    assert tuple(table) == command.LINE_COLUMNS
    np.testing.assert_allclose(table["s_mm"], -100 + 0.1 * np.arange(2001), atol=1e-9)
    for axis, start in zip("xyz", (250.0, 0.0, 400.0), strict=True):
        np.testing.assert_allclose(table[f"{axis}_mm"], start + table["s_mm"], atol=1e-7)


def test_line_csv_agrees_with_the_scripts_formulas(line_out: Path) -> None:
    t = _read(line_out / "line.csv")
    x, y, z = t["x_mm"], t["y_mm"], t["z_mm"]
    a, r = np.sqrt(y**2 + z**2), np.sqrt(x**2 + y**2 + z**2)
    c, d = (r**2 + 400**2 - 250**2) / 800, (r**2 - 400**2 - 250**2) / 800
    np.testing.assert_allclose(t["theta1_deg"], np.degrees(np.arctan(y / z)), atol=1e-6)
    np.testing.assert_allclose(t["theta2_deg"], np.degrees(np.arccos(c / r) - np.arctan(x / a)), atol=1e-6)
    np.testing.assert_allclose(t["theta3_deg"], np.degrees(np.arcsin(d / 250)), atol=1e-6)
    k = np.stack([t["kx"], t["ky"], t["kz"]], axis=1)
    np.testing.assert_allclose(np.linalg.norm(k, axis=1), 1.0, atol=1e-9)
    w1 = [6**-0.5, 2**-0.5, -(3**-0.5)]
    w2 = [-((2 / 3) ** 0.5), 0, -(3**-0.5)]
    w3 = [6**-0.5, -(2**-0.5), -(3**-0.5)]
    pairs = ((w1, w3), (w2, w1), (w3, w2))
    for col, (num, den) in zip(("phi1_deg", "phi2_deg", "phi3_deg"), pairs, strict=True):
        np.testing.assert_allclose(t[col], np.degrees(np.arctan2(k @ num, k @ den)), atol=1e-6)
    summary = json.loads((line_out / "run.json").read_text())
    assert summary["points"] == 2001 and summary["fk_ik_max_error_mm"] < 1e-9


def test_line_options_change_the_run(tmp_path: Path) -> None:
    out = tmp_path / "exact"
    assert (
        _run(
            "line",
            "--out",
            str(out),
            "--sphere-jacobian",
            "exact",
            "--L1-mm",
            "420",
            "--L2-mm",
            "260",
            "--p",
            "3",
            "--start-mm",
            "240",
            "10",
            "390",
            "--direction",
            "1",
            "-1",
            "0.5",
            "--s-min-mm",
            "-20",
            "--s-max-mm",
            "20",
            "--s-step-mm",
            "0.5",
        )
        == 0
    )
    t = _read(out / "line.csv")
    assert len(t["s_mm"]) == 81
    np.testing.assert_allclose(t["y_mm"], 10 - t["s_mm"], atol=1e-7)
    summary = json.loads((out / "run.json").read_text())
    assert summary["sphere_jacobian"] == "exact" and summary["L1_mm"] == 420 and summary["p"] == 3


@pytest.mark.parametrize(
    "argv",
    [
        ("--L1-mm", "-400"),
        ("--L2-mm", "nan"),
        ("--p", "0"),
        ("--s-step-mm", "0"),
        ("--s-min-mm", "10", "--s-max-mm", "-10"),
        ("--s-step-mm", "1e-6"),
        ("--direction", "0", "0", "0"),
        ("--start-mm", "1000", "0", "0"),
    ],
)
def test_bad_line_values_exit_2_with_one_line_and_leave_nothing(
    tmp_path: Path, argv: tuple[str, ...], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert _run("line", "--out", str(out), *argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("cell: error: ") and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_failed_run_keeps_the_previous_folder(line_out: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    shutil.copytree(line_out, out)  # the previous results: a folder cell wrote, manifest and all
    before = (out / "line.csv").read_bytes()
    assert _run("line", "--out", str(out), "--start-mm", "1000", "0", "0") == 2
    assert [p.name for p in tmp_path.iterdir()] == ["out"] and (out / "line.csv").read_bytes() == before
    assert _run("line", "--out", str(out), "--s-min-mm", "0", "--s-max-mm", "1") == 0
    assert (out / "line.csv").read_bytes() != before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_a_folder_cell_did_not_write_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("previous")
    assert _run("line", "--out", str(out), "--s-min-mm", "0", "--s-max-mm", "1") == 2
    assert "did not write" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_sim_wall_not_reached_is_not_valid(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "wall"
    assert _run("sim", "--mode", "wall", "--out", str(out), "--duration-s", "0.2", "--json") == 1
    summary = json.loads(capsys.readouterr().out)
    assert not summary["valid"] and "never reached" in summary["reason"]
    assert summary["max_penetration_mm"] == 0 and (out / "log.csv").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ("--force-n", "0"),
        ("--force-n", "nan"),
        ("--duration-s", "-1"),
        ("--wall-normal", "0", "0", "0"),
        ("--log-every-ms", "0.1"),
        ("--video", "--width", "5000"),
    ],
)
def test_bad_sim_values_exit_2_and_leave_nothing(tmp_path: Path, argv: tuple[str, ...]) -> None:
    mode = "wall" if "--wall-normal" in argv else "free"
    assert _run("sim", "--mode", mode, "--out", str(tmp_path / "out"), "--duration-s", "0.01", *argv) == 2
    assert list(tmp_path.iterdir()) == []
