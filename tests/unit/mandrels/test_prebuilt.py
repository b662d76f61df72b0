"""The convex decompositions shipped with cell (`cell/_data/convex`): one valid entry for every bundled mesh
and every test-family panel, read as a run reads it, so a fresh install decomposes none of them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from cell import resources
from cell.mandrels import convex
from cell.mandrels.mesh import MeshMandrel
from cell.study import family, scenario


def _bundled_meshes(tmp: Path) -> list[tuple[str, MeshMandrel]]:
    out = []
    for name in resources.scenario_names():
        sc = scenario.load(resources.scenario(name), simulate=False)
        if isinstance(sc.mandrel, MeshMandrel):
            out.append((name, sc.mandrel))
    for panel in family.FAMILY:
        sc = scenario.load(family.write(panel, tmp / panel.name), simulate=False)
        assert isinstance(sc.mandrel, MeshMandrel)
        out.append((panel.name, sc.mandrel))
    return out


@pytest.mark.slow
def test_every_bundled_mesh_has_a_valid_prebuilt_entry(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(convex.CACHE_ENV, str(tmp_path / "empty-cache"))  # the user's cache is empty
    meshes = _bundled_meshes(tmp_path)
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


def test_no_prebuilt_lookup_is_a_cold_decomposition(tmp_path: Path) -> None:
    # `cell bench`'s cold figure: prebuilt=False ignores the shipped entries (a convex box: no CoACD).
    box = trimesh.creation.box((0.1, 0.1, 0.01))
    pieces = convex.decompose(box, cache=tmp_path, prebuilt=False)
    assert not pieces.from_cache and len(pieces) == 1
    assert convex.decompose(box, cache=tmp_path).from_cache
