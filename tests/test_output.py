"""Results folders appear whole or not at all."""

from __future__ import annotations

import pytest

from cell.errors import ConfigError
from cell.output import atomic_dir


def test_new_folder_appears_only_when_complete(tmp_path):
    out = tmp_path / "res"
    with atomic_dir(out) as tmp:
        (tmp / "a.txt").write_text("1")
        assert not out.exists()
    assert (out / "a.txt").read_text() == "1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_existing_folder_is_replaced_whole(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with atomic_dir(out) as tmp:
        (tmp / "new.txt").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == ["new.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_failure_keeps_the_previous_results_and_leaves_nothing(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with pytest.raises(RuntimeError), atomic_dir(out) as tmp:
        (tmp / "half.txt").write_text("half")
        raise RuntimeError("boom")
    assert sorted(p.name for p in out.iterdir()) == ["old.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_a_file_in_the_way_is_a_config_error(tmp_path):
    (tmp_path / "res").write_text("not a folder")
    with pytest.raises(ConfigError, match="--out"), atomic_dir(tmp_path / "res"):
        pass
