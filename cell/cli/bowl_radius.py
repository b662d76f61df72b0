"""`cell bowl-radius`: the largest reachable bowl radius per platform mode (docs/spec.md §7), the project's headline."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cell.cli.progress import step_bar
from cell.cli.study import workers
from cell.errors import ConfigError
from cell.output import atomic_dir
from cell.planning.decompose import Mode
from cell.resources import find_scenario
from cell.studies import driver
from cell.studies.engine import Engine
from cell.study import bowl_radius, scenario


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bowl-radius", help="largest reachable bowl radius: still, paper and optimized modes")
    p.add_argument(
        "--scenario",
        default="bowl_paper",
        help="bowl scenario (a file or a bundled name) giving the layup program, layout and tolerances "
        "(default: the paper's program, the bundled bowl_paper)",
    )
    p.add_argument("--modes", nargs="+", choices=[m.value for m in Mode], default=[m.value for m in Mode])
    p.add_argument("--resolution-mm", type=float, default=1.0)
    p.add_argument(
        "--paper-layout",
        action="store_true",
        help="first move the arm to the distance where `still` reaches the paper's 62 mm",
    )
    p.add_argument(
        "--process-scenario",
        default="bowl",
        help="bowl scenario whose layup the full process rules lead to (a file or a bundled name; default: "
        "the bundled bowl, geodesic dome and radial flange plies), for the second answer per mode",
    )
    p.add_argument(
        "--process-tries",
        type=int,
        default=3,
        help="radii the process search tries per mode, from its R_max down by 10 mm (default 3; 0: skip it)",
    )
    p.add_argument(
        "--workers",
        type=int,
        help="run the modes (each with its confirming runs) as Ray tasks on this many workers "
        "(`cell study`'s engine; needs the study extra; the process-rule search stays serial and is not run)",
    )
    p.add_argument(
        "--address", help="with --workers: a Ray cluster (ray://HOST:PORT or HOST:PORT); default RAY_ADDRESS"
    )
    p.add_argument("--out", type=Path, help="folder for bowl_radius.json and bowl_radius.png")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if not 0.1 <= args.resolution_mm <= 10.0:
        raise ConfigError(None, "--resolution-mm", args.resolution_mm, "0.1 .. 10 mm")
    path = find_scenario(args.scenario)
    sc = scenario.load(path)
    if getattr(sc.mandrel, "radius", None) is None:
        raise ConfigError(str(path), "mandrel.kind", type(sc.mandrel).__name__, '"bowl"')

    if not 0 <= args.process_tries <= 20:
        raise ConfigError(None, "--process-tries", args.process_tries, "an integer in [0, 20]")
    process = None
    if args.process_tries > 0:
        process_path = find_scenario(args.process_scenario)
        process = scenario.load(process_path)
        if getattr(process.mandrel, "radius", None) is None:
            raise ConfigError(str(process_path), "mandrel.kind", type(process.mandrel).__name__, '"bowl"')
    res = args.resolution_mm * 1e-3
    if args.workers is not None and args.paper_layout:
        raise ConfigError(
            None, "--workers", args.workers, "no --workers with --paper-layout (its distance search is serial)"
        )
    if args.paper_layout:
        # The distance bisection takes as many steps as it needs: a counter, not a bar.
        with step_bar("bowl radius, paper layout") as note:
            distance, report = bowl_radius.paper_layout(sc, resolution=res, progress=note)
        out = report.as_dict()
        out["paper_layout_distance_mm"] = distance * 1e3
    elif args.workers is not None:
        modes = [Mode(m) for m in args.modes]
        with Engine(args.address, workers(args.workers)) as engine:
            report = driver.bowl_radius_on(engine, sc.text, modes, res)
        out = report.as_dict()
    else:
        modes = [Mode(m) for m in args.modes]
        with step_bar("bowl radius", total=len(modes)) as note:
            report = bowl_radius.bowl_radius(
                sc, modes, resolution=res, progress=note, process=process, process_tries=args.process_tries
            )
        out = report.as_dict()
    if args.out is not None:
        with atomic_dir(args.out, command="cell bowl-radius") as tmp:
            (tmp / "bowl_radius.json").write_text(json.dumps(out, indent=2) + "\n")
            bowl_radius.plot(out, tmp / "bowl_radius.png")
    print(json.dumps(out, indent=2) if args.json else table(out))
    return 0


def table(out: dict) -> str:
    """The headline table: our cell next to the paper."""
    ref = out["paper_reference"]
    lines = [f"{'mode':12s} {'R_max [mm]':>11s} {'ratio':>7s} {'paper [mm]':>11s}  next radius fails because"]
    paper = {"still": ref["still_mm"], "paper": ref["paper_mm"], "optimized": None}
    for mode in ("still", "paper", "optimized"):
        if f"{mode}_mm" not in out:
            continue
        ratio = out.get(f"{mode}_ratio", 1.0 if mode == "still" else None)
        ratio_txt = "" if ratio is None else f"{ratio:.2f}"
        ref_txt = "-" if paper[mode] is None else f"{paper[mode]:g}"
        radius, reason = out[f"{mode}_mm"], out[f"{mode}_next_fails"]
        lines.append(f"{mode:12s} {radius:11.0f} {ratio_txt:>7s} {ref_txt:>11s}  {reason}")
        if f"{mode}_process_fails" in out:
            p = out[f"{mode}_process_mm"]
            tried = ", ".join(f"{r:g}" for r in out[f"{mode}_process_tried_mm"])
            lines.append(
                f"{'':12s} {'none' if p is None else f'{p:.0f}':>11s}  under the full process rules "
                f"({out[f'{mode}_process_pattern']}; tried {tried} mm): {out[f'{mode}_process_fails'] or '-'}"
            )
    lines.append(
        f"resolution {out['resolution_mm']:g} mm; arm base at {out['arm_base_mm']} mm; "
        f"searched in {out['wall_time_s']:.1f} s"
    )
    if "paper_layout_distance_mm" in out:
        lines.append(f"paper layout: arm base {out['paper_layout_distance_mm']:.0f} mm from the platform axis")
    return "\n".join(lines)
