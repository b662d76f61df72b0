"""The shipped convex decompositions are a cache layer under the user's (`tests/integration/test_prebuilt.py`
checks there is one for every bundled mesh)."""

from __future__ import annotations

from pathlib import Path

import trimesh

from cell.mandrels import convex


def test_no_prebuilt_lookup_is_a_cold_decomposition(tmp_path: Path) -> None:
    # `cell bench`'s cold figure: prebuilt=False ignores the shipped entries (a convex box: no CoACD).
    box = trimesh.creation.box((0.1, 0.1, 0.01))
    pieces = convex.decompose(box, cache=tmp_path, prebuilt=False)
    assert not pieces.from_cache and len(pieces) == 1
    assert convex.decompose(box, cache=tmp_path).from_cache
