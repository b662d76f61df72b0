"""`cell study`'s refusals, before any evaluation (no Ray started)."""

from __future__ import annotations

import sys

import pytest

from cell.cli import main
from cell.errors import CellError
from cell.studies import engine


def test_bad_study_is_one_line_exit_2_nothing_written(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text('[base]\nscenario = "bowl"\n[[parameter]]\nkey = "mandrel.radius_mm"\nvalues = [50]\n[oops]\n')
    out = tmp_path / "out"
    assert main(["study", str(study), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cell: error:") and "oops" in err and "\n" not in err
    assert not out.exists()


def test_unknown_bundled_study_lists_the_names(tmp_path, capsys):
    assert main(["study", "no_such_study", "--out", str(tmp_path / "o")]) == 2
    assert "smoke" in capsys.readouterr().err


def test_missing_ray_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(CellError, match=r"pip install \"afp-cell\[study\]\""):
        engine.Engine().start()


@pytest.mark.parametrize("address", ["ray://host", "http://h:1", "ray://:1"])
def test_malformed_address(address):
    with pytest.raises(engine.EngineError, match="--address"):
        engine.check_reachable(address)
