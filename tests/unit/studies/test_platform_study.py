"""The bundled platform study: its parameters are [platform] keys inside their bounds, and every corner
of its box is a platform that stands at its home."""

from __future__ import annotations

import itertools
from pathlib import Path

from cell.planning.decompose import Settings
from cell.robots import rss6
from cell.studies import spec
from cell.study.scenario import PLATFORM_KEYS, home_fault

STUDY = Path(__file__).resolve().parents[3] / "studies" / "platform.toml"


def test_the_platform_study_loads_and_stays_inside_the_keys_bounds():
    study = spec.load(STUDY)  # its first point is a valid scenario
    corners = []
    for p in study.parameters:
        table, key = p.key.split(".")
        assert table == "platform"
        _, _, lo, hi = PLATFORM_KEYS[key]
        assert p.bounds is not None and lo <= p.bounds[0] < p.bounds[1] <= hi
        corners.append([(PLATFORM_KEYS[key][0], v * 1e-3) for v in p.bounds])
    for corner in itertools.product(*corners):
        g = rss6.Geometry(**dict(corner))
        assert home_fault(g, Settings()) is None, corner
