"""Write the pre-built convex decompositions shipped with cell (`cell/_data/convex/`, its README).

Usage: ``python scripts/prebuild_convex.py [--from DIR ...]``: every bundled mesh scenario's mandrel and
every panel of the test family (`cell/mandrels/family.py`, through the scenario `cell.study.family` writes),
decomposed exactly as a run does (`MeshMandrel.convex_pieces`'s mesh and settings). An entry already in a
`--from` cache folder (e.g. ``~/.cache/afp-cell/convex``) is copied after the same checks a run makes;
the rest are decomposed (minutes each for the concave panels). Entries of no bundled mesh are removed.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from cell import resources
from cell.mandrels import convex
from cell.study import family


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--from", dest="sources", type=Path, action="append", default=[], help="a cache to copy")
    args = parser.parse_args(argv)
    target = resources.convex_path()
    keep = set()
    with tempfile.TemporaryDirectory() as tmp:
        for name, mandrel in family.bundled_meshes(Path(tmp)):
            key = convex.cache_key(mandrel.trimesh, mandrel.collision)
            keep.add(f"{key}.npz")
            for source in args.sources:
                entry = source / f"{key}.npz"
                if not (target / entry.name).exists() and convex.read_entry(entry, key) is not None:
                    shutil.copyfile(entry, target / entry.name)
            pieces = convex.decompose(mandrel.trimesh, mandrel.collision, cache=target, prebuilt=False)
            state = "kept" if pieces.from_cache else f"decomposed in {pieces.seconds:.0f} s"
            print(f"{name:28s} {len(pieces):4d} pieces  {key[:12]}  {state}", flush=True)
    for stale in set(p.name for p in target.glob("*.npz")) - keep:
        (target / stale).unlink()
        print(f"removed {stale}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
