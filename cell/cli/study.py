"""`cell study STUDY.toml --out DIR`: a design study (sweep or optimisation of scenario keys) on Ray."""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

from cell.cli.progress import count_bar
from cell.errors import ConfigError
from cell.output import atomic_dir, check_out, read_manifest, write_manifest
from cell.studies import driver, outputs, spec
from cell.studies.engine import Engine


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("study", help="a design study: sweep or optimise scenario keys, evaluated as Ray tasks")
    p.add_argument("study", help="study TOML file, or a bundled study's name (smoke, arm_layout, capability)")
    p.add_argument(
        "--out", type=Path, required=True, help="results folder; a rerun into it computes only what is missing"
    )
    p.add_argument(
        "--address",
        help="a Ray cluster: ray://HOST:PORT (its client server) or HOST:PORT (its head node); default: RAY_ADDRESS, "
        "else Ray embedded on this machine",
    )
    p.add_argument("--workers", type=int, help="evaluations at once (default: every core, or the cluster's CPUs)")
    p.add_argument("--json", action="store_true", help="print study.json")
    p.set_defaults(func=_run)


def workers(value: int | None) -> int | None:
    """A `--workers` value, checked (None: every core)."""
    if value is not None and not 1 <= value <= 4096:
        raise ConfigError(None, "--workers", value, "an integer in 1 .. 4096")
    return value


def _run(args: argparse.Namespace) -> int:
    n = workers(args.workers)
    study = spec.load(spec.find_study(args.study))
    inputs = [study.file, study.scenario_file]
    check_out(args.out, inputs)
    t0 = time.perf_counter()
    with Engine(args.address, n) as engine, atomic_dir(args.out, inputs=inputs, command="cell study") as tmp:
        # The evaluations go into the results folder itself as they finish (a killed study keeps them);
        # the folder is marked as cell's, so the rerun may replace it with the finished study.
        out = args.out.resolve()
        out.mkdir(parents=True, exist_ok=True)
        if read_manifest(out) is None:  # new or empty (atomic_dir refuses any other folder)
            write_manifest(out, "cell study (unfinished)")
        evals = out / driver.EVALS
        with count_bar(f"study {study.name}", 0) as progress:
            rows, computed = driver.run(study, engine, evals, progress)
        if evals.is_dir():
            shutil.copytree(evals, tmp / driver.EVALS)
        info = outputs.write(study, rows, tmp, computed, time.perf_counter() - t0)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(table(info))
        print(f"results in {args.out}/")
    return 0 if info["best"] is not None else 1


def table(info: dict) -> str:
    """The study in a few lines: counts and the best point."""
    lines = [
        f"study {info['study']}: {info['evaluations']} evaluations ({info['computed']} computed, "
        f"{info['failed']} failed, {info['feasible']} feasible) in {info['wall_time_s']:.1f} s",
    ]
    top = info["best"]
    if top is None:
        lines.append("no feasible point")
    else:
        lines.append(f"best {info['objective']} = {top['objective']:.6g} at {json.dumps(top['params'])}")
    return "\n".join(lines)
