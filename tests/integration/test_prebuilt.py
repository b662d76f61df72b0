"""The convex decompositions shipped with cell (`cell/_data/convex`): one valid entry for every bundled mesh
and every test-family panel, read as a run reads it, so a fresh install decomposes none of them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cell import resources
from cell.mandrels import convex
from cell.study import family


@pytest.mark.slow
def test_every_bundled_mesh_has_a_valid_prebuilt_entry(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(convex.CACHE_ENV, str(tmp_path / "empty-cache"))  # the user's cache is empty
    meshes = family.bundled_meshes(tmp_path)
    assert {"mesh", "family_saddle_r400", "twist_r400"} <= {name for name, _ in meshes}
    for name, mandrel in meshes:
        key = convex.cache_key(mandrel.trimesh, mandrel.collision)
        entry = convex.read_entry(resources.convex_path() / f"{key}.npz", key)
        assert entry is not None, f"{name}: no pre-built decomposition (python scripts/prebuild_convex.py)"
        pieces = convex.decompose(mandrel.trimesh, mandrel.collision)
        assert pieces.from_cache and len(pieces) == len(entry[0]), name
        for got, shipped in zip(pieces.vertices, entry[0], strict=True):
            np.testing.assert_array_equal(got, shipped)
    assert not list((tmp_path / "empty-cache").glob("**/*.npz"))  # nothing decomposed, nothing written
