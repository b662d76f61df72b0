"""`cell replay EXPORT_DIR [--out DIR]`: simulate an exported program and compare it with the original run."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cell.cli.progress import fraction_bar
from cell.export import replay
from cell.output import atomic_dir


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay", help="simulate an exported program (only its files) and compare it with the original run"
    )
    p.add_argument("export", type=Path, metavar="EXPORT_DIR", help="folder written by `cell export`")
    p.add_argument("--out", type=Path, help="results folder (default: results/<scenario name>-replay)")
    p.add_argument("--json", action="store_true", help="print replay.json")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    with fraction_bar(f"replaying {args.export}") as progress:
        replayed = replay.replay(args.export, progress=progress)
    out = args.out or Path("results") / f"{replayed.outcome.scenario.name}-replay"
    with atomic_dir(out, inputs=[args.export / "program.json"], command="cell replay") as tmp:
        replay.write(replayed, tmp)
    if args.json:
        print(json.dumps(replayed.comparison.as_dict(), indent=2))
    else:
        print(replay.table(replayed))
        print(f"results in {out}/")
    return 0 if replayed.outcome.summary.valid else 1
