"""`cell run SCENARIO --out DIR`: simulate a layup and write its log, summary, figures and report.html (and
with `--video` its video.mp4), atomically."""

from __future__ import annotations

import argparse
import json
from contextlib import nullcontext
from pathlib import Path

from cell.cli.progress import fraction_bar
from cell.output import atomic_dir
from cell.resources import find_scenario
from cell.study import pipeline, scenario
from cell.viz import report


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="simulate a scenario: plan, decompose, simulate, check, write results")
    p.add_argument("scenario", help="scenario TOML file, or the name of a bundled one (`cell scenarios` lists them)")
    p.add_argument("--out", type=Path, help="results folder (default: results/<scenario name>)")
    p.add_argument("--mode", choices=("still", "paper", "optimized"), help="override [decomposition] mode")
    p.add_argument("--video", action="store_true", help="also render video.mp4 (shown in report.html)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    sc = scenario.load(find_scenario(args.scenario), mode=args.mode)
    out = args.out or Path("results") / sc.name
    inputs = [sc.file, *sc.mandrel.source_files(), *([sc.path_file] if sc.path_file else [])]
    with atomic_dir(out, inputs=inputs, command="cell run") as tmp:
        with fraction_bar(f"simulating {sc.name}") as progress:
            outcome = pipeline.execute(sc, progress=progress)
        pipeline.write(outcome, tmp)
        # The figures and report.html are cheap and always written; the video only when asked for.
        video = args.video or sc.output.video
        with fraction_bar("rendering") if video else nullcontext(None) as progress:
            report.write_media(outcome, tmp, progress=progress, video=video)
    s = outcome.summary
    if args.json:
        print(json.dumps(s.as_dict(), indent=2))
    else:
        print(pipeline.table(s))
        print(f"results in {out}/")
    return 0 if s.valid else 1
