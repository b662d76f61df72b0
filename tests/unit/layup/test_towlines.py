"""Tow lines computed once per program (`towlines.path_lines`) are the lines each consumer computed on its own,
and the tow planner's events agree with its tow states."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cell.layup import conformity, paths, towlines, tows
from cell.layup.paths import Layup
from cell.layup.plies import PlyRules
from cell.mandrels import Bowl, Plate
from cell.resources import scenarios_path
from cell.study import scenario

TOW, T = 6.35e-3, 4


@pytest.fixture(scope="module")
def bowl_path() -> tuple[Bowl, paths.ToolPath]:
    bowl = Bowl(radius=0.05, flange_width=0.04, thickness=0.01)
    # The middle two tows fed on the second ply: its lines are offset from the other ply's.
    rules = (PlyRules(), PlyRules(active_tows=2))
    return bowl, paths.plan(bowl, Layup(tow_width=TOW, tows=T, pattern="hoop", plies=(0.0, 0.0), rules=rules))


@pytest.fixture(scope="module")
def mesh_path() -> tuple[object, paths.ToolPath]:
    sc = scenario.load(scenarios_path() / "mesh.toml")
    layup = replace(sc.layup, plies=sc.layup.plies[:1], rules=sc.layup.rules[:1] if sc.layup.rules else None)
    return sc.mandrel, paths.plan(sc.mandrel, layup)


def test_path_lines_are_each_courses_own_offsets_bit_for_bit(bowl_path: tuple[Bowl, paths.ToolPath]) -> None:
    bowl, path = bowl_path
    lines = towlines.path_lines(bowl, path)
    assert lines.end.shape == (len(path.points), 2 * T + 1, 3)
    for sel in path.courses():
        rule = path.rules[int(path.ply[sel[0]])] if path.rules else PlyRules()
        u = towlines.edges_and_centres(T, TOW, rule.active_tows)
        end, reach = towlines.lateral_lines(bowl, path.points[sel], path.frames[sel], u, step=TOW / 2)
        # Each point's offsets are its own: the walk over one course gives the same rows as over all.
        np.testing.assert_array_equal(lines.end[sel], end)
        np.testing.assert_array_equal(lines.rows(sel).reach(), reach)
        np.testing.assert_array_equal(lines.u[sel], np.broadcast_to(u, (len(sel), len(u))))
    np.testing.assert_array_equal(lines.centres, tows.centrelines(bowl, path))
    # Tow k spans its edges k and k + 1 with its centre between them, one tow width apart along the dome.
    rel = lines.edges - [0, 0, bowl.thickness]
    on_dome = np.all((np.abs(np.linalg.norm(rel, axis=2) - bowl.radius) < 1e-9) & (rel[..., 2] > 1e-6), axis=1)
    assert on_dome.sum() > 10
    chord = np.linalg.norm(np.diff(lines.edges[on_dome], axis=1), axis=2)
    np.testing.assert_allclose(chord, 2 * bowl.radius * np.sin(TOW / (2 * bowl.radius)), rtol=1e-6)


def test_edges_and_centres_interleave() -> None:
    u = towlines.edges_and_centres(5, TOW, 3)
    o = towlines.offsets(5, TOW, 3)
    np.testing.assert_array_equal(u[1::2], o)
    np.testing.assert_allclose(np.diff(u), TOW / 2, rtol=1e-12)


def test_conformity_is_the_same_with_the_lines_at_hand(mesh_path: tuple[object, paths.ToolPath]) -> None:
    mandrel, path = mesh_path
    lines = towlines.path_lines(mandrel, path)
    assert lines.normal is not None  # a mesh: the projections' normals come with the lines
    np.testing.assert_array_equal(conformity.roller_gaps(mandrel, path, lines), conformity.roller_gaps(mandrel, path))
    np.testing.assert_array_equal(conformity.edge_radii(mandrel, path, lines), conformity.edge_radii(mandrel, path))


def test_tow_events_are_the_edges_of_the_tow_states() -> None:
    plate = Plate(length=0.12, width=0.12, thickness=0.01)
    h = 0.04
    # A triangle at 0.3 rad to the courses: every tow is cut at a slant, some pieces too short to lay.
    rules = PlyRules(boundary=np.array([[-h, -h], [h, -h], [0.0, h]]), coverage_rule=0.5, min_cut_length=0.01)
    path, report = tows.plan_tows(plate, Layup(tow_width=TOW, tows=T, plies=(0.3,), rules=(rules,)))
    assert path.tow_on is not None and len(report.events) > 20 and report.short_pieces
    for sel in path.courses():
        cid = int(path.course[sel[0]])
        arc = path.arc_length[sel]
        for k in range(T):
            ev = [e for e in report.events if e.course == cid and e.tow == k]
            # Adds and cuts alternate along the course, each pair a laid piece at least min_cut_length long.
            assert [e.kind for e in ev] == ["add", "cut"] * (len(ev) // 2)
            s = np.array([e.arc for e in ev]).reshape(-1, 2)
            assert np.all(s[:, 1] - s[:, 0] >= rules.min_cut_length - 1e-12)
            # The tow is on exactly on the segments between an add and its cut (a point at every event).
            mid = 0.5 * (arc[1:] + arc[:-1])
            expected = np.zeros(len(mid), bool)
            for a, b in s:
                expected |= (mid > a) & (mid < b)
            np.testing.assert_array_equal(path.tow_on[sel[:-1], k], expected)


def test_plies_sharing_their_rules_are_laid_as_plies_with_their_own() -> None:
    # Plies with the same `PlyRules` are planned in one batch; equal rules of their own, one batch each.
    plate = Plate(length=0.12, width=0.12, thickness=0.01)
    square = np.array([[-0.03, -0.03], [0.03, -0.03], [0.03, 0.03], [-0.03, 0.03]])
    rule = PlyRules(boundary=square, coverage_rule=0.0)
    plies = (0.0, 0.7)
    shared = tows.plan_tows(plate, Layup(tow_width=TOW, tows=T, plies=plies, rules=(rule,) * 2))
    own = tows.plan_tows(plate, Layup(tow_width=TOW, tows=T, plies=plies, rules=tuple(replace(rule) for _ in plies)))
    assert shared[1].events == own[1].events and len(shared[1].events) > 0
    np.testing.assert_array_equal(shared[0].tow_on, own[0].tow_on)
    np.testing.assert_array_equal(shared[0].points, own[0].points)
