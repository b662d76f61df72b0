"""Bad meshes through `cell plan`: one line naming what is wrong, exit 2, nothing written (issue 14, item 6)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from cell.cli.app import main


def _box_mm() -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=(100.0, 80.0, 20.0))
    box.apply_translation((0, 0, 10.0))
    return box


def _write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """An OBJ written by hand: trimesh's exporter would drop what these tests need (NaN, repeated faces)."""
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def _non_manifold(path: Path) -> None:
    box = _box_mm()
    v = np.concatenate([box.vertices, [[0.0, 0.0, 60.0]]])
    a, b = box.edges_unique[0]
    _write_obj(path, v, np.concatenate([box.faces, [[a, b, len(v) - 1]]]))  # a fin on one edge: 3 faces


def _inside_out(path: Path) -> None:
    box = _box_mm()
    _write_obj(path, box.vertices, box.faces[:, ::-1])


def _nan_vertex(path: Path) -> None:
    box = _box_mm()
    v = box.vertices.copy()
    v[3, 1] = np.nan
    _write_obj(path, v, box.faces)


def _zero_area(path: Path) -> None:
    v = np.array([[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [100.0, 0.0, 0.0], [0.0, 50.0, 0.0]])
    _write_obj(path, v, np.array([[0, 1, 2], [0, 2, 1], [0, 1, 1]]))  # collinear and repeated corners


def _sphere(path: Path) -> None:
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=40.0)  # no face within 5 deg of +z
    _write_obj(path, sphere.vertices + (0, 0, 40.0), sphere.faces)


def _box(path: Path) -> None:
    _write_obj(path, _box_mm().vertices, _box_mm().faces)


#: case -> (mesh writer, extra [mandrel] keys, words the one line must hold)
CASES = {
    "non_manifold": (_non_manifold, "", ("non-manifold", "more than two faces")),
    "inside_out": (_inside_out, "", ("inside out",)),
    "nan_vertices": (_nan_vertex, "", ("NaN", "1 of 8 vertices")),
    "zero_area_faces_only": (_zero_area, "", ("non-zero area", "all 3 are zero")),
    "empty_layup_surface": (_sphere, "layup_max_tilt_deg = 5", ("layup_max_tilt_deg", "no face is tilted less")),
    "mm_read_as_m": (_box, 'units = "m"', ('units = "m"', "100000 mm across", 'units = "mm" it would be 100 mm')),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_bad_mesh_is_one_line_exit_2_and_nothing_written(case, tmp_path, capsys) -> None:
    writer, keys, words = CASES[case]
    writer(tmp_path / "part.obj")
    toml = tmp_path / "bad.toml"
    toml.write_text(f'name = "bad"\n\n[mandrel]\nkind = "mesh"\npath = "part.obj"\n{keys}\n')
    out = tmp_path / "out"
    code = main(["plan", str(toml), "--out", str(out)])
    printed = capsys.readouterr()
    err = printed.err.strip()
    assert code == 2, (code, err)
    assert err.startswith("cell: error: ") and "\n" not in err, err
    assert "bad.toml" in err and "mandrel." in err, err
    for word in words:
        assert word in err, (word, err)
    assert printed.out == "" and not out.exists()


def test_a_metre_mesh_read_as_millimetres_names_both_readings(tmp_path, capsys) -> None:
    box = _box_mm()
    _write_obj(tmp_path / "part.obj", box.vertices / 1e3, box.faces)
    (tmp_path / "bad.toml").write_text('name = "bad"\n\n[mandrel]\nkind = "mesh"\npath = "part.obj"\n')
    code = main(["plan", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err
    assert 'units = "mm" it is 0.1 mm across' in err and 'units = "m" it would be 100 mm' in err, err
    assert not (tmp_path / "out").exists()
