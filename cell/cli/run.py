"""`cell run SCENARIO --out DIR`: simulate a layup and write its log, summary, figures and report.html (and
with `--video` its video.mp4), atomically. With `--perturb N`, the same program also runs on N perturbed
cells (`cell.study.robust`): the worst case of each check goes into `summary.json`'s `perturbed` section,
the per-model summaries into `perturbed/`, and the exit code needs `robust` as well as `valid`."""

from __future__ import annotations

import argparse
from contextlib import nullcontext
from pathlib import Path

from cell.cli.progress import fraction_bar
from cell.errors import ConfigError
from cell.output import atomic_dir
from cell.resources import find_scenario
from cell.study import pipeline, robust, scenario
from cell.viz import report


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="simulate a scenario: plan, decompose, simulate, check, write results")
    p.add_argument("scenario", help="scenario TOML file, or the name of a bundled one (`cell scenarios` lists them)")
    p.add_argument("--out", type=Path, help="results folder (default: results/<scenario name>)")
    p.add_argument("--mode", choices=("still", "paper", "optimized"), help="override [decomposition] mode")
    p.add_argument("--video", action="store_true", help="also render video.mp4 (shown in report.html)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument(
        "--perturb",
        metavar="N",
        help="also run the program on N perturbed cells (masses, servo gains, joint friction, tool offset "
        "within the scenario's [perturb] bounds) and report the worst case of each check; exit 0 only if "
        "every model is valid",
    )
    p.add_argument(
        "--perturb-seed",
        default="0",
        metavar="SEED",
        help="seed of the perturbed models (default 0): the same seed gives the same models",
    )
    p.set_defaults(func=_run)


def _integer(option: str, text: str) -> int:
    """An option's integer, else one `ConfigError` line naming it (exit 2, unlike argparse's usage text)."""
    try:
        return int(text)
    except ValueError:
        raise ConfigError(None, option, text, "an integer") from None


def _run(args: argparse.Namespace) -> int:
    sc = scenario.load(find_scenario(args.scenario), mode=args.mode)
    seed = robust.check_seed(_integer("--perturb-seed", args.perturb_seed))
    models = None if args.perturb is None else robust.check_models(_integer("--perturb", args.perturb), sc)
    out = args.out or Path("results") / sc.name
    inputs = [sc.file, *sc.mandrel.source_files(), *([sc.path_file] if sc.path_file else [])]
    with atomic_dir(out, inputs=inputs, command="cell run") as tmp:
        with fraction_bar(f"simulating {sc.name}") as progress:
            outcome = pipeline.execute(sc, progress=progress)
        pipeline.write(outcome, tmp)
        perturbed = None
        if models is not None:
            with fraction_bar(f"{models} perturbed models") as progress:
                perturbed = robust.run(outcome, models, seed, progress=progress)
            robust.write(perturbed, tmp)
        # The figures and report.html are cheap and always written; the video only when asked for.
        video = args.video or sc.output.video
        with fraction_bar("rendering") if video else nullcontext(None) as progress:
            report.write_media(outcome, tmp, progress=progress, video=video)
    s = outcome.summary
    if args.json:
        print((out / "summary.json").read_text(), end="")
    else:
        print(pipeline.table(s))
        if perturbed is not None:
            print(robust.worst_line(perturbed))
        print(f"results in {out}/")
    return 0 if s.valid and (perturbed is None or perturbed.robust) else 1
