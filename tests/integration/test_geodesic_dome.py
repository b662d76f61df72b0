"""The geodesic dome (`scenarios/bowl_geodesic.toml`): convergence cuts as real tow cuts, against the sphere.

Planning its ~130 courses and their tows takes about ten seconds, so these are in the slow tier.
"""

from __future__ import annotations

import numpy as np
import pytest

from cell.layup import paths, tows
from cell.layup.quality import sheet
from cell.resources import scenarios_path
from cell.study import pipeline, scenario

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def planned() -> tuple:
    sc = scenario.load(scenarios_path() / "bowl_geodesic.toml", simulate=False)
    course_level = paths.plan(sc.mandrel, sc.layup)
    program, report = tows.plan_tows(sc.mandrel, sc.layup)
    return sc, course_level, program, report


def _theta(sc: scenario.Scenario, p: np.ndarray) -> np.ndarray:
    d = np.atleast_2d(p) - sc.mandrel.centre
    return np.arctan2(np.hypot(d[:, 0], d[:, 1]), d[:, 2])


def test_a_convergence_cut_sits_where_the_azimuth_spacing_leaves_the_rule_free(planned):
    sc, course_level, _, report = planned
    r = sc.mandrel.radius
    rule = sc.layup.rules[0].coverage_rule
    w = sc.layup.tow_width  # one tow per dome course (the outer two are dropped for steering)
    sels = {int(course_level.course[s[0]]): s for s in course_level.courses()}
    dome = {c for c, s in sels.items() if course_level.points[s, 2].max() > sc.mandrel.thickness + 1e-6}
    rows = {row[0]: row for row in course_level.notes["convergence"] if row[0] in dome}
    n = len(dome)  # the converging ones and course 0, which runs over the pole
    assert len(rows) == n - 1
    pitch = 2 * np.pi / n
    cuts = {
        d["course"]: d["arc_mm"][0] * 1e-3
        for d in report.decisions
        if d["decision"].startswith("tows cut where the neighbouring courses converge")
    }
    checked = 0
    ring = sorted(dome)  # the dome's courses round the circle, the last one next to the first
    for cid, (_, rank, left, right) in rows.items():
        if rank != 0 or cid not in cuts:
            continue
        k = ring.index(cid)
        # Between the two neighbouring courses, one pitch away each side.
        assert {left, right} == {ring[k - 1], ring[(k + 1) % n]}
        start = _theta(sc, course_level.points[sels[cid][0]])[0]
        theta = start - cuts[cid] / r  # the meridian's arc length is R dtheta
        # The neighbours, one pitch each side, stand R sin(theta) pitch apart along the circle of latitude:
        # the tow between them keeps 2 s / w - 1 of its width free. It is cut where that reaches the rule.
        s = r * np.sin(theta) * pitch
        # The flat-strip relation is exact to O((w / R)^2) = 0.4 %: the band's edges and the tow's cross
        # line are arcs on the sphere.
        assert 2 * s / w - 1 == pytest.approx(rule, abs=0.01)
        checked += 1
    assert checked >= 40  # every odd course


def test_convergence_cuts_are_tow_cuts_in_the_program(planned):
    _, course_level, program, report = planned
    conv = [d for d in report.decisions if d["decision"].startswith("tows cut where the neighbouring")]
    # Every converging course is cut but the few of high rank whose neighbours stay far apart to the pole.
    assert 0.9 * len(course_level.notes["convergence"]) <= len(conv) <= len(course_level.notes["convergence"])
    sels = {int(course_level.course[s[0]]): s for s in course_level.courses()}
    for d in conv:
        assert 0 < d["arc_mm"][0] * 1e-3 < course_level.arc_length[sels[d["course"]][-1]]
    # Each cut is an event of the program: a laid piece ends there (its add and cut counted per tow).
    counts = report.counts(program.tows)
    assert counts["cuts"] == counts["adds"] >= len(conv)
    assert counts["cuts_per_tow"][1] >= len(conv)  # the central tow, the one a dome course lays


def test_the_dome_is_covered_to_the_coverage_rule(planned):
    sc, _, program, _ = planned
    sh = sheet(sc.mandrel, program, tows.centrelines(sc.mandrel, program))
    on_dome = sc.mandrel.query(sh.samples, signed=False).patch == sc.mandrel.patch_names.index("dome")
    inside = sh.inside & on_dome
    covered = float(sh.area[inside & (sh.layers > 0)].sum() / sh.area[inside].sum())
    assert covered >= sc.tolerances.min_coverage


def test_the_process_checks_name_what_fails(planned):
    sc, _, program, _ = planned
    tq = pipeline.tow_quality_of(sc, program)
    checks, failed = pipeline.process_checks(sc, program, tq)
    assert checks["min_cut_length"]
    assert {f["check"] for f in failed} == {k for k, ok in checks.items() if not ok}
