"""Measure the test family (cell/mandrels/family.py) with `cell run`'s pipeline and print the README table.

Usage: ``python scripts/family_table.py [--plan-only] [--json rows.json] [NAME ...]`` (default: every
panel of FAMILY).
Each panel's scenario is written into a temporary folder, planned with strategy = "auto" and simulated.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

from cell.study.family import FAMILY, run, table


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("names", nargs="*", help="panel names (default: all)")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    parser.add_argument(
        "--plan-only", action="store_true", help="plan and time, no simulation (valid: the planning-level verdict)"
    )
    args = parser.parse_args(argv)
    panels = [p for p in FAMILY if not args.names or p.name in args.names]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for panel in panels:
            rows.append(run(panel, Path(tmp) / panel.name, simulate=not args.plan_only))
            print(f"{panel.name}: done", file=sys.stderr, flush=True)
    print(table(rows))
    if args.json is not None:
        args.json.write_text(json.dumps([dataclasses.asdict(r) for r in rows], indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
