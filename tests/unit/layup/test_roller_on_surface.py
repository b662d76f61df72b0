"""A course whose roller would hang past the mould's edge is moved across itself by the whole tows that lay
nothing there (`cell.layup.tows.layout`): the roller stays on the layup surface, and the laid tows are the
same."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import trimesh

from cell.layup import paths, tows
from cell.layup.paths import Layup, ToolPath
from cell.layup.plies import PlyRules
from cell.layup.towlines import path_lines
from cell.mandrels import MeshMandrel

TOW = 6.35e-3
T = 4
#: A flat 100 x 70 mm mould whose courses along x start flush with its -y edge: the third course's roller
#: reaches 6.2 mm past the +y edge. The part is the mould trimmed by 8 mm all round.
LENGTH, WIDTH, TRIM = 0.1, 0.07, 0.008


@pytest.fixture(scope="module")
def mould(tmp_path_factory) -> MeshMandrel:
    path = tmp_path_factory.mktemp("mould") / "mould.stl"
    trimesh.creation.box((1e3 * LENGTH, 1e3 * WIDTH, 10.0)).export(path)
    return MeshMandrel(str(path))


def _layup() -> Layup:
    hx, hy = 0.5 * LENGTH - TRIM, 0.5 * WIDTH - TRIM
    boundary = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    rules = PlyRules(boundary=boundary, coverage_rule=0.0, min_gap_length=0.0, overtravel=0.0)
    return Layup(tow_width=TOW, tows=T, plies=(0.0,), rules=(rules,))


def _laid(path: ToolPath) -> shapely.Geometry:
    """The laid tows' union on the flat top, in x-y."""
    boxes = []
    o = tows.offsets(T, TOW)
    for sel in path.courses():
        for k in range(T):
            for i in np.flatnonzero(path.tow_on[sel[:-1], k]):
                a, b, n = path.points[sel[i], :2], path.points[sel[i + 1], :2], path.e3[sel[i], :2]
                h = 0.5 * TOW * n
                boxes.append(shapely.Polygon([a + o[k] * n - h, b + o[k] * n - h, b + o[k] * n + h, a + o[k] * n + h]))
    return shapely.union_all(boxes)


def _roller_off(mould: MeshMandrel, program: ToolPath) -> np.ndarray:
    """(M,) the laying points where an edge of the roller (the course's outer tow edges) is past the top."""
    stop = path_lines(mould, program).stop
    return program.tow_on.any(axis=1) & np.isfinite(stop[:, [0, 2 * T]]).any(axis=1)


def test_the_course_past_the_edge_moves_onto_the_mould_and_lays_the_same_tows(mould) -> None:
    course_level = paths.plan(mould, _layup())
    before, _, _ = tows._layout(mould, course_level, None, False, None)
    after, report = tows.layout(mould, course_level)
    # As planned, the last course's roller hangs past the mould's edge where it lays.
    assert _roller_off(mould, before).any()
    # Moved, no laying roller leaves the top, and the tows laid cover the same ground.
    assert not _roller_off(mould, after).any()
    a, b = _laid(before), _laid(after)
    assert a.symmetric_difference(b).area < 1e-9 * a.area
    # The move is a planner decision: whole tows, towards the laid ones, and the tows it moved over the
    # neighbouring course are not laid.
    moves = [d for d in report.decisions if "shift_mm" in d]
    assert moves and all(abs(d["shift_mm"] / (1e3 * TOW) - round(d["shift_mm"] / (1e3 * TOW))) < 1e-9 for d in moves)
    for d in moves:
        k = round(d["shift_mm"] / (1e3 * TOW))
        assert sorted(d["tows"]) == (list(range(T - k, T)) if k > 0 else list(range(-k)))
