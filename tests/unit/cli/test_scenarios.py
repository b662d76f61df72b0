"""Bundled scenarios: found by name from any folder, listed by `cell scenarios`; a path that exists wins."""

from __future__ import annotations

from pathlib import Path

import pytest

import cell
from cell import resources
from cell.cli import main
from cell.config import load_toml
from cell.errors import ConfigError

#: The repository's own scenario folder, which the package data links to.
REPO_SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def test_the_data_is_found_inside_the_package() -> None:
    package = Path(cell.__file__).parent
    assert resources.models_path() == package / "_data" / "models"
    assert resources.scenarios_path() == package / "_data" / "scenarios"
    assert (resources.models_path() / "rss6" / "rss6.xml").is_file()


def test_the_bundled_names_are_the_repository_scenario_files() -> None:
    assert resources.scenario_names() == tuple(sorted(p.stem for p in REPO_SCENARIOS.glob("*.toml")))
    for name in resources.scenario_names():
        assert resources.scenario(name).read_bytes() == (REPO_SCENARIOS / f"{name}.toml").read_bytes()
        assert resources.scenario(f"{name}.toml") == resources.scenario(name)


def test_a_name_is_found_from_any_folder_and_an_existing_path_wins(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert resources.find_scenario("bowl") == resources.scenario("bowl")
    (tmp_path / "bowl").write_text('name = "mine"\n')
    assert resources.find_scenario("bowl") == Path("bowl")


def test_an_unknown_name_lists_the_bundled_ones(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as exc:
        resources.find_scenario("nope")
    assert exc.value.key == "scenario" and exc.value.value == "nope"
    assert all(name in exc.value.allowed for name in resources.scenario_names())


@pytest.mark.parametrize("command", ["run", "plan"])
def test_run_and_plan_refuse_an_unknown_name_in_one_line_writing_nothing(
    command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main([command, "nope", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ", ".join(resources.scenario_names()) in err
    assert list(tmp_path.iterdir()) == []


def test_cell_scenarios_lists_each_one_with_its_description(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(resources.scenario_names())
    for line, name in zip(lines, resources.scenario_names(), strict=True):
        description = load_toml(REPO_SCENARIOS / f"{name}.toml")["description"]
        assert line.split(maxsplit=1) == [name, description]
