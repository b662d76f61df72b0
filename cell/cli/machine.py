"""`--scenario`: the machine of a scenario (its platform geometry and layout) for the commands that show the
machine without running it (`cell platform`, `cell workspace`)."""

from __future__ import annotations

import argparse

from cell.resources import find_scenario
from cell.robots import rss6
from cell.sim.workcell import Layout
from cell.study import scenario


def add_option(p: argparse.ArgumentParser) -> None:
    """Add `--scenario` to a command's parser."""
    p.add_argument(
        "--scenario",
        help="take the platform geometry ([platform]) and the layout from this scenario file or bundled name "
        "(default: the reference machine, docs/spec.md)",
    )


def machine(args: argparse.Namespace) -> tuple[rss6.Geometry, Layout | None]:
    """The platform geometry and the layout of `--scenario`, or the reference ones (layout None: the default).

    Raises:
        ConfigError: The scenario is missing or bad.
    """
    if getattr(args, "scenario", None) is None:
        return rss6.REFERENCE, None
    sc = scenario.load(find_scenario(args.scenario), simulate=False)
    return sc.decomposition.geometry, sc.layout
