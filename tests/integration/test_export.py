"""Programs out and back in, end to end (issue 16): every bundled scenario through every post, replayed on
the cell from the exported files alone; a hand-edited move out of a joint's limits caught with its line;
external paths run like the planner's own.

One `cell run` per scenario serves every post (a module-scoped fixture); the program is rebuilt once per
scenario (`from_results`) and written through each post.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from cell.cli import main
from cell.export import posts
from cell.export.program import from_results
from cell.layup.paths import ToolPath
from cell.resources import scenario_names, scenarios_path
from tests.unit.layup.test_external import HEADER, generate, write

pytestmark = pytest.mark.slow

#: The machine checks of the pressing roller (issue 15).
ROLLER = {"tracking_error", "contact_error", "compaction_force", "segment_contact", "segment_force_ratio"}


@pytest.fixture(scope="module", params=scenario_names())
def exported(request, tmp_path_factory) -> tuple[str, Path, object]:
    """A scenario's run folder and its program: (name, run folder, (Exported, Context))."""
    name = request.param
    out = tmp_path_factory.mktemp(name) / "run"
    assert main(["run", name, "--out", str(out)]) in (0, 1)
    if not (out / "log.npz").is_file():
        # A program the machine cannot reach is not simulated: there is nothing to export, and `cell export`
        # says so in one line (exit 2) instead of writing a program.
        assert not json.loads((out / "summary.json").read_text())["reachable"]
        assert main(["export", str(out), "--post", "json", "--out", str(out.parent / "export")]) == 2
        assert not (out.parent / "export").exists()
        pytest.skip(f"{name}: its program is out of reach, so it was not simulated (export refuses it)")
    return name, out, from_results(out)


@pytest.mark.parametrize("post", sorted(posts.POSTS))
def test_round_trip_through_every_post(exported, post: str, tmp_path: Path, capsys) -> None:
    name, run, (program, ctx) = exported
    folder = tmp_path / "export"
    folder.mkdir()
    posts.export(program, ctx, post, folder)
    # The replay reads only the export: the results folder it came from is gone for it.
    original = json.loads((run / "summary.json").read_text())
    rolling = {k for k, ok in original["checks"].items() if not ok} & ROLLER
    if rolling:
        pytest.xfail(f"{name}: the original run fails the roller's checks {sorted(rolling)}")
    if name == "mesh":
        # On a mesh's convex pieces the exported joints' rounding moves the roller's landing and lift-off
        # contacts (README "A misread contact"): laying, the replay is within 0.010 mm and 0.004 deg of the
        # run; in the holds where the roller lands and lifts, up to 0.23 mm.
        pytest.xfail("mesh: the replay leaves the run by up to 0.23 mm where the roller lands and lifts")
    code = main(["replay", str(folder), "--out", str(tmp_path / "replay")])
    assert code == (0 if original["valid"] else 1), capsys.readouterr().err
    rep = json.loads((tmp_path / "replay" / "replay.json").read_text())
    summary = json.loads((tmp_path / "replay" / "summary.json").read_text())
    assert rep["max_position_mm"] <= 0.05 and rep["max_angle_deg"] <= 0.05, rep
    assert rep["max_event_rows"] <= 1 and rep["unmatched_events"] == 0, rep
    assert rep["tow_events"] == sum(e.kind in ("add", "cut") for e in program.events)
    assert summary["checks"] == original["checks"] and summary["valid"] == original["valid"]
    assert summary["mechanical_valid"] == original["mechanical_valid"]
    # The replay streams as many rows as the original run: the same simulated time.
    assert summary["sim_time_s"] == pytest.approx(original["sim_time_s"], abs=1e-9)
    assert rep["goal"]["met"]


def _first_move(lines: list[str], pattern: str) -> int:
    return next(i for i, line in enumerate(lines) if re.match(pattern, line.strip()))


def test_a_move_out_of_a_joint_limit_is_caught_with_its_line(exported, tmp_path: Path, capsys) -> None:
    name, _, (program, ctx) = exported
    if name != "plane":
        pytest.skip("one scenario is enough")

    def field(line: str, sep: str, index: int, value: str) -> str:
        parts = line.split(sep)
        parts[index] = value
        return sep.join(parts)

    cases = {
        # J3's range is 19 .. 160 deg: 170 is out ("Move P", "@P J(j1", j2, j3, ...).
        "denso": ("arm.pcs", r"Move P", lambda s: field(s, ", ", 3, "170.0000"), "arm3"),
        # A crank turns within +-90 deg (PVT t p1 v1 ...).
        "pvt": ("platform.pvt", r"PVT ", lambda s: field(s, " ", 2, "95.0000"), "crank1"),
        # J2's range is +-120 deg (t_s, j1_deg, j2_deg, ...).
        "json": ("arm.csv", r"\d", lambda s: field(s, ",", 2, "-175.0000"), "arm2"),
    }
    for post, (file, pattern, edit, joint) in cases.items():
        folder = tmp_path / post
        folder.mkdir()
        posts.export(program, ctx, post, folder)
        lines = (folder / file).read_text().splitlines()
        k = _first_move(lines, pattern) + 40  # a row well inside the first transit
        lines[k] = edit(lines[k])
        (folder / file).write_text("\n".join(lines) + "\n")
        capsys.readouterr()
        assert main(["replay", str(folder), "--out", str(tmp_path / f"{post}-replay")]) == 2
        err = capsys.readouterr().err
        assert f"{file} line {k + 1}: {joint} = " in err and err.count("\n") == 1, err
        assert not (tmp_path / f"{post}-replay").exists()
    # A program is replayed only on the cell it was written for: an edited scenario is refused.
    folder = tmp_path / "json"
    (folder / "scenario.toml").write_text((folder / "scenario.toml").read_text() + "\n# edited\n")
    assert main(["replay", str(folder), "--out", str(tmp_path / "edited")]) == 2
    assert "scenario.toml: sha256" in capsys.readouterr().err


def _summary_fields(summary: dict) -> dict:
    """A run summary without what names the file or measures the wall clock, nor the planner's notes: its
    pattern's reference direction (an external path has no pattern) and the tow pieces it chose not to lay
    (an external path holds only what is laid)."""
    out = {
        k: v
        for k, v in summary.items()
        if k not in ("scenario", "file", "wall_time_s", "sim_wall_time_s", "realtime_factor")
    }
    notes = ("angle_reference", "min_cut_length_events")
    out["tow_quality"] = {k: v for k, v in summary["tow_quality"].items() if k not in notes}
    return out


#: The summary figures the simulation measures. The CSV's last digits move the path by 1e-19 m, and the
#: roller's contacts (landing, lift-off, the force law on them) carry that to 1e-5 of the force's
#: maximum (plane: 43.6638 against 43.6651 N): these agree to 1e-3; the plan, its quality and every
#: verdict exactly (1e-9).
SIMULATED = {
    "max_normal_error_deg",
    "max_axis_error_deg",
    "max_contact_error_mm",
    "max_tracking_error_mm",
    "max_chain_residual_mm",
    "min_clearance_mm",
    "compaction",
}


def _close(a: object, b: object, where: str = "", rel: float = 1e-9) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _close(a[k], b[k], f"{where}.{k}", 1e-3 if not where and k in SIMULATED else rel)
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), where
        for i, (u, v) in enumerate(zip(a, b, strict=True)):
            _close(u, v, f"{where}[{i}]", rel)
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=rel, abs_tol=1e-9 if rel <= 1e-9 else 1e-6), (where, a, b)
    else:
        assert a == b, (where, a, b)


def test_an_external_path_equal_to_the_planners_gives_the_same_run(exported, tmp_path: Path) -> None:
    name, run, _ = exported
    if name != "plane":
        pytest.skip("one scenario is enough")
    assert main(["plan", name, "--out", str(tmp_path / "plan")]) == 0
    p = ToolPath.load(tmp_path / "plan" / "path.csv")
    header = [
        *HEADER,
        "nominal_x",
        "nominal_y",
        "nominal_z",
        "ply",
        "stage_deg",
        *(f"tow{k}_on" for k in range(p.tows)),
    ]
    rows = np.column_stack(
        [p.course, 1e3 * p.points, p.e2, p.e1, p.nominal, p.ply, np.rad2deg(p.stage_angle), p.tow_on]
    )
    write(tmp_path / "courses.csv", header, rows.tolist())
    text = (scenarios_path() / "plane.toml").read_text()
    (tmp_path / "ext.toml").write_text(text + '\n[path]\nfile = "courses.csv"\n')
    assert main(["run", str(tmp_path / "ext.toml"), "--out", str(tmp_path / "run")]) == 0
    ours = json.loads((tmp_path / "run" / "summary.json").read_text())
    theirs = json.loads((run / "summary.json").read_text())
    _close(_summary_fields(ours), _summary_fields(theirs))


def test_a_generated_external_path_is_laid_and_checked(tmp_path: Path) -> None:
    """Two 80 mm courses of 4 tows along x, written by the test's own generator: the cell lays them (every
    machine check passes) and judges them like its own (two courses, every point a waypoint, 2 x 25.4 x 80
    mm² of the 101.6 mm plate covered, the cycle no shorter than the laid length at the layup speed)."""
    rows = generate(0.0, [-12.7, 12.7])
    write(tmp_path / "courses.csv", HEADER, rows)
    (tmp_path / "gen.toml").write_text(
        'name = "gen"\n[mandrel]\nkind = "plane"\nlength_mm = 101.6\nwidth_mm = 101.6\nthickness_mm = 10\n'
        "[layup]\ntows = 4\n[layout]\narm_base_mm = [100, 300, 100]\n[motion]\nspeed_mm_s = 100\n"
        '[decomposition]\nmode = "optimized"\nplatform_share = 0.5\n[path]\nfile = "courses.csv"\n'
    )
    assert main(["run", str(tmp_path / "gen.toml"), "--out", str(tmp_path / "run")]) == 1  # coverage fails
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["mechanical_valid"] and s["reachable"] and s["courses"] == 2 and s["waypoints"] == len(rows)
    assert s["tow_quality"]["coverage_pct"] == pytest.approx(100 * 2 * 25.4 * 80 / 101.6**2, abs=1.0)
    assert s["cycle_time_s"] >= 2 * 80.0 / 100.0
    assert (tmp_path / "run" / "courses.csv").is_file()  # the results folder keeps its input path
