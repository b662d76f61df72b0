"""External paths: a CSV planned elsewhere (here by a small generator of this test, not by `cell plan`)
reads into the `ToolPath` the planner would make, and every kind of bad file is one line naming it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cell.cli.app import main
from cell.errors import ConfigError
from cell.layup import external
from cell.layup.paths import Layup, Motion, ToolPath, layup_from_table
from cell.mandrels import Plate
from cell.study import pipeline, scenario

PLATE = Plate(length=0.1016, width=0.1016, thickness=0.01)
LAYUP: Layup = layup_from_table({"tows": 4, "tow_width_mm": 6.35, "plies_deg": [0, 90]}, "test.toml")


def generate(
    angle_deg: float, offsets_mm: list[float], half_mm: float = 40.0, step_mm: float = 4.0
) -> list[list[float]]:
    """Straight courses on the plate's top (z = 10 mm) along `angle_deg`, one per offset, alternating in
    direction; rows of course, x, y, z [mm], n (0, 0, 1) and the fibre direction."""
    a = np.deg2rad(angle_deg)
    d, o = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    rows = []
    for c, off in enumerate(offsets_mm):
        s = np.arange(-half_mm, half_mm + 1e-9, step_mm) * (1 if c % 2 == 0 else -1)
        sign = 1.0 if c % 2 == 0 else -1.0
        for v in s:
            x, y = v * d + off * o
            rows.append([c, x, y, 10.0, 0.0, 0.0, 1.0, sign * d[0], sign * d[1], 0.0])
    return rows


def write(path: Path, header: list[str], rows: list[list[float]]) -> Path:
    path.write_text(",".join(header) + "\n" + "".join(",".join(repr(float(v)) for v in r) + "\n" for r in rows))
    return path


HEADER = ["course", "x_mm", "y_mm", "z_mm", "nx", "ny", "nz", "fibre_x", "fibre_y", "fibre_z"]


def test_a_generated_path_reads_as_the_planner_would_make_it(tmp_path: Path) -> None:
    rows = generate(30.0, [-12.7, 12.7])
    ext = external.read(write(tmp_path / "c.csv", HEADER, rows), PLATE, LAYUP, 1e-4)
    p = ext.path
    assert ext.speed is None and p.n_courses == 2 and len(p.points) == len(rows)
    # Straight courses: the arc length is the distance from the course's first point, exactly.
    for sel in p.courses():
        np.testing.assert_allclose(
            p.arc_length[sel], np.linalg.norm(p.points[sel] - p.points[sel[0]], axis=1), atol=1e-15
        )
    # Frames: tool x along the fibre, e2 the outward normal, e3 = e2 x e1; orthonormal.
    np.testing.assert_allclose(p.e2, np.tile([0.0, 0.0, 1.0], (len(rows), 1)))
    np.testing.assert_allclose(
        np.einsum("kij,kil->kjl", p.frames, p.frames), np.tile(np.eye(3), (len(rows), 1, 1)), atol=1e-15
    )
    np.testing.assert_allclose(p.e3, np.cross(p.e2, p.e1))
    # The stage turns each course's chord to its +x: -30 deg for the first, -30 + 180 (wrapped) for the second.
    assert np.allclose(np.rad2deg(p.stage_angle[p.course == 0]), -30.0)
    assert np.allclose(np.rad2deg(p.stage_angle[p.course == 1]), 150.0)
    assert np.all(p.motion == Motion.ARM) and np.all(p.tow_on)
    np.testing.assert_allclose(p.nominal, p.e1)


def test_the_fibre_defaults_to_the_tangent_and_normals_are_normalised(tmp_path: Path) -> None:
    rows = [r[:4] + [0.0, 0.0, 3.0] for r in generate(0.0, [0.0])]
    p = external.read(write(tmp_path / "c.csv", HEADER[:7], rows), PLATE, LAYUP, 1e-4).path
    np.testing.assert_allclose(p.e1, np.tile([1.0, 0.0, 0.0], (len(rows), 1)), atol=1e-15)
    np.testing.assert_allclose(p.e2[:, 2], 1.0)


def test_tow_states_ply_speed_and_stage_columns(tmp_path: Path) -> None:
    rows = generate(90.0, [0.0])
    header = [*HEADER, "speed_mm_s", "ply", "stage_deg", "tow0_on", "tow1_on", "tow2_on", "tow3_on"]
    rows = [[*r, 80.0, 1.0, -90.0, 1.0, float(i % 2), 0.0, 1.0] for i, r in enumerate(rows)]
    ext = external.read(write(tmp_path / "c.csv", header, rows), PLATE, LAYUP, 1e-4)
    assert ext.speed is not None
    np.testing.assert_allclose(ext.speed, 0.08, rtol=1e-15)
    assert np.all(ext.path.ply == 1) and np.allclose(np.rad2deg(ext.path.stage_angle), -90.0)
    assert ext.path.tow_on is not None
    np.testing.assert_array_equal(ext.path.tow_on[:, 1], np.arange(len(rows)) % 2 == 1)


def _refused(tmp_path: Path, header: list[str], rows: list[list[float]], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        external.read(write(tmp_path / "bad.csv", header, rows), PLATE, LAYUP, 1e-4)


def test_bad_files_are_one_line_each(tmp_path: Path) -> None:
    rows = generate(0.0, [0.0, 12.7])
    _refused(tmp_path, HEADER[1:], [r[1:] for r in rows], "columns = 'course missing'|columns = course missing")
    nan = [list(r) for r in rows]
    nan[3][2] = float("nan")
    _refused(tmp_path, HEADER, nan, "line 5 y_mm = 'nan'")
    zero = [list(r) for r in rows]
    zero[4][4:7] = [0.0, 0.0, 0.0]
    _refused(tmp_path, HEADER, zero, "line 6 normal")
    off = [list(r) for r in rows]
    off[7][3], off[9][3] = 10.3, 12.0  # 0.3 mm and 2 mm off the top: the worst is named, with its distance
    _refused(tmp_path, HEADER, off, r"line 11 x_mm,y_mm,z_mm = '?2 mm off the surface")
    split = [list(r) for r in rows] + [list(rows[0])]
    _refused(tmp_path, HEADER, split, f"line {len(split) + 1} course = 0 .*consecutive")
    _refused(tmp_path, [*HEADER, "tow0_on"], [[*r, 1.0] for r in rows], "tow states")
    _refused(tmp_path, [*HEADER, "colour"], [[*r, 1.0] for r in rows], "column = 'colour'|column = colour")
    _refused(tmp_path, [*HEADER, "ply"], [[*r, 2.0] for r in rows], r"ply = 2.0 .*\[0, 1\]")
    fast = [[*r, 50.0 if i != 6 else 1200.0] for i, r in enumerate(rows)]
    _refused(tmp_path, [*HEADER, "speed_mm_s"], fast, r"line 8 speed_mm_s = 1200.0 .*\[1, 1000\] mm/s")


def test_cell_plan_lays_an_external_path_as_read_and_keeps_its_file(tmp_path: Path) -> None:
    """`cell plan` of a scenario with `[path] file` writes the external path (the same points as read),
    not a planned one, and refuses an `--out` that would replace the path file's folder."""

    rows = generate(0.0, [-12.7, 12.7])
    write(tmp_path / "courses.csv", HEADER, rows)
    (tmp_path / "ext.toml").write_text(
        'name = "ext"\n[mandrel]\nkind = "plane"\nlength_mm = 101.6\nwidth_mm = 101.6\nthickness_mm = 10\n'
        '[layup]\ntows = 4\n[path]\nfile = "courses.csv"\n'
    )
    assert main(["plan", str(tmp_path / "ext.toml"), "--out", str(tmp_path / "plan")]) == 0
    planned = ToolPath.load(tmp_path / "plan" / "path.csv")
    np.testing.assert_allclose(1e3 * planned.points, np.asarray(rows)[:, 1:4], atol=1e-9)
    assert planned.n_courses == 2
    assert main(["plan", str(tmp_path / "ext.toml"), "--out", str(tmp_path)]) == 2
    assert (tmp_path / "courses.csv").is_file()


def test_a_speed_per_point_times_the_course_zone_by_zone(tmp_path: Path) -> None:
    """A straight course on the plate, 50 mm/s for its first 15 mm and 100 mm/s for the next 65 mm: the
    run's program never lays faster than a zone's speed and reaches it in the middle of the long zone; a
    constant column times the course exactly as the same speed in the scenario."""
    x = np.arange(-40.0, 40.0 + 1e-9, 1.0)
    zone = np.where(x <= -25.0, 50.0, 100.0)
    rows = [[0, v, 0.0, 10.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, z] for v, z in zip(x, zone, strict=True)]
    write(tmp_path / "zones.csv", [*HEADER, "speed_mm_s"], rows)
    write(tmp_path / "flat.csv", [*HEADER, "speed_mm_s"], [[*r[:-1], 80.0] for r in rows])
    write(tmp_path / "none.csv", HEADER, [r[:-1] for r in rows])
    head = (
        'name = "ext"\n[mandrel]\nkind = "plane"\nlength_mm = 101.6\nwidth_mm = 101.6\nthickness_mm = 10\n'
        '[layup]\ntows = 4\n[layout]\narm_base_mm = [100, 300, 100]\n[decomposition]\nmode = "still"\n'
    )
    for name, extra in (("zones", ""), ("flat", ""), ("none", "[motion]\nspeed_mm_s = 80\n")):
        (tmp_path / f"{name}.toml").write_text(head + extra + f'[path]\nfile = "{name}.csv"\n')
    sc = scenario.load(tmp_path / "zones.toml")
    assert sc.program.speed == pytest.approx(0.05)  # the program's one speed (budget, export): the slowest
    _, program, cell = pipeline.plan(sc)
    assert program.valid
    lay = np.flatnonzero(program.layup)
    pos = 1e3 * program.rel[lay, :3, 3]
    v = np.linalg.norm(np.diff(pos, axis=0), axis=1) / np.diff(program.t[lay])  # [mm/s]
    at = pos[:-1, 0]  # a sample interval is < 1 mm: it lies in the zone of its start, 2 mm from a border
    # Tolerance 1e-5 relative: the course is straight, so the tool's travel is the arc length TOPP-RA
    # bounds; what remains is the solver's tolerance and the IK's (1e-9 m over a 5 ms sample).
    assert v[at <= -27.0].max() <= 50.0 * (1 + 1e-5)
    assert v[at >= -23.0].max() <= 100.0 * (1 + 1e-5)
    assert v[np.abs(at - 7.5) < 1.0].max() == pytest.approx(100.0, rel=1e-4)
    assert v[np.abs(at + 32.5) < 1.0].max() == pytest.approx(50.0, rel=1e-4)
    # A constant column: the same timing as the scenario's single speed.
    flat = pipeline.plan(scenario.load(tmp_path / "flat.toml"), cell)[1]  # the same cell: one compile
    none = pipeline.plan(scenario.load(tmp_path / "none.toml"), cell)[1]
    np.testing.assert_array_equal(flat.t, none.t)
    np.testing.assert_array_equal(flat.q, none.q)
