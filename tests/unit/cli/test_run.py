"""`cell run` on bad input: one line naming the file, the key and the value, exit code 2, nothing written,
and never a results folder the scenario's name could steer or a folder cell did not write."""

from __future__ import annotations

import pytest

from cell.output import write_manifest
from cell.resources import scenarios_path

BAD_SCENARIOS = {
    "unknown key": (
        "[motion]\nspeed_mm_s = 100\n",
        "[motion]\nspeed_mm_s = 100\nwarp_factor = 9\n",
        "motion.warp_factor",
    ),
    "wrong type": ("speed_mm_s = 100", 'speed_mm_s = "fast"', "motion.speed_mm_s"),
    "out of range": ("radius_mm = 50", "radius_mm = -5", "mandrel.radius_mm"),
    "bad choice": ('mode = "still"', 'mode = "levitate"', "decomposition.mode"),
    "syntax": ("[motion]", "[motion", "syntax"),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENARIOS))
def test_bad_scenario_is_one_line_exit_2_and_writes_nothing(case, tmp_path, cli):
    old, new, key = BAD_SCENARIOS[case]
    text = (scenarios_path() / "bowl_paper.toml").read_text()
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new, 1))
    out = tmp_path / "out"
    proc = cli("run", str(bad), "--out", str(out))
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip()
    assert "\n" not in line and "Traceback" not in line
    assert str(bad) in line and key in line
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_missing_mesh_is_exit_2(tmp_path, cli):
    text = (scenarios_path() / "mesh.toml").read_text().replace("meshes/curved_panel.stl", "meshes/nope.stl")
    bad = tmp_path / "mesh.toml"
    bad.write_text(text)
    proc = cli("run", str(bad), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and "nope.stl" in proc.stderr and "\n" not in proc.stderr.strip()
    assert not (tmp_path / "out").exists()


def test_scenario_without_a_mandrel_is_exit_2(tmp_path, cli):
    bad = tmp_path / "no_mandrel.toml"
    bad.write_text('[layup]\ntows = 4\n[decomposition]\nmode = "still"\n')
    proc = cli("run", str(bad), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and "mandrel" in proc.stderr and str(bad) in proc.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name", ["/tmp/evil", "../../x", "a/b", ".hidden", "x" * 65, "a..b"])
def test_scenario_name_cannot_steer_the_results_folder(name, tmp_path, cli, monkeypatch):
    text = (scenarios_path() / "bowl_paper.toml").read_text().replace('name = "bowl_paper"', f'name = "{name}"')
    assert f'name = "{name}"' in text
    bad = tmp_path / "named.toml"
    bad.write_text(text)
    monkeypatch.chdir(tmp_path)  # the default results folder is results/<name> under the working folder
    proc = cli("run", str(bad))
    assert proc.returncode == 2 and "name" in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["named.toml"]


def test_run_refuses_a_folder_it_did_not_write_before_simulating(tmp_path, cli):
    docs = tmp_path / "mydocs"
    docs.mkdir()
    (docs / "thesis.txt").write_text("years")
    proc = cli("run", str(scenarios_path() / "bowl_paper.toml"), "--out", str(docs))
    assert proc.returncode == 2 and "did not write" in proc.stderr and proc.stderr.count("\n") == 1
    assert [p.name for p in docs.iterdir()] == ["thesis.txt"]


def test_run_refuses_the_folder_holding_its_scenario(tmp_path, cli):
    (tmp_path / "s").mkdir()
    sc = tmp_path / "s" / "bowl_paper.toml"
    sc.write_text((scenarios_path() / "bowl_paper.toml").read_text())
    write_manifest(tmp_path / "s", "cell run")  # a results folder, rerun from its own scenario copy
    proc = cli("run", str(sc), "--out", str(tmp_path / "s"))
    assert proc.returncode == 2 and "input file" in proc.stderr and proc.stderr.count("\n") == 1
    assert sc.is_file()
