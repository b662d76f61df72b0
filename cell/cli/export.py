"""`cell export RESULTS_DIR --post NAME --out DIR`: a run's program for the machine, through a post-processor."""

from __future__ import annotations

import argparse
from pathlib import Path

from cell.export import posts
from cell.export.program import from_results
from cell.output import atomic_dir


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write a run's program for the machine through a post-processor")
    p.add_argument("results", type=Path, metavar="RESULTS_DIR", help="results folder written by `cell run`")
    p.add_argument(
        "--post",
        default="json",
        help="post-processor: " + ", ".join(f"{k} ({v.target})" for k, v in posts.POSTS.items()),
    )
    p.add_argument("--out", type=Path, required=True, help="export folder")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    posts.post(args.post)  # an unknown post is refused before any work
    exported, ctx = from_results(args.results)
    with atomic_dir(
        args.out, inputs=[args.results / "scenario.toml"], command=f"cell export --post {args.post}"
    ) as tmp:
        head = posts.export(exported, ctx, args.post, tmp)
    rows, period = head["rows"], 1e3 * exported.period
    print(f"{args.post}: {rows} rows at {period:g} ms, {len(exported.events)} events in {args.out}/")
    return 0
