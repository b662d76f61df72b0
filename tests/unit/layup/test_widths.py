"""Gap and overlap widths between neighbouring tows read exactly from their edges, whatever the tow width
(not to the sample grid's resolution: issue 13, item 5)."""

from __future__ import annotations

import numpy as np
import pytest

from cell.layup.paths import ToolPath
from cell.layup.plies import PlyRules
from cell.layup.quality import _where, tow_quality
from cell.mandrels import Plate

PLATE = Plate(length=0.1, width=0.1, thickness=0.01)
INCH = 25.4e-3


def _courses(lines: list[tuple[np.ndarray, np.ndarray]], w: float, rules: tuple[PlyRules, ...] = ()) -> ToolPath:
    """One-tow courses on the plate's top, each from its points (n, 2) [m] and unit direction (2,)."""
    pts, e1, arc, course = [], [], [], []
    for k, (xy, d) in enumerate(lines):
        pts.append(np.column_stack([xy, np.full(len(xy), PLATE.thickness)]))
        e1.append(np.tile([d[0], d[1], 0.0], (len(xy), 1)))
        arc.append(np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
        course.append(np.full(len(xy), k))
    p, t = np.concatenate(pts), np.concatenate(e1)
    e2 = np.broadcast_to([0.0, 0.0, 1.0], t.shape)
    frames = np.stack([t, e2, np.cross(e2, t)], axis=2)
    z = np.zeros(len(p), np.int64)
    return ToolPath(
        p,
        frames,
        np.concatenate(arc),
        np.concatenate(course),
        z,
        z * 0.0,
        z,
        t,
        1,
        w,
        (0.0,),
        "parallel",
        1.35,
        rules=rules,
    )


def _parallel(w: float, y1: float, length: float = 0.06) -> ToolPath:
    """Two straight tows along +x, centred on y = 0 and y = y1, in a boundary that holds exactly both."""
    x = np.linspace(-length / 2, length / 2, 25)
    lo, hi = -w / 2, max(w / 2, y1 + w / 2)
    box = np.array([[-length / 2, lo], [length / 2, lo], [length / 2, hi], [-length / 2, hi]])
    d = np.array([1.0, 0.0])
    return _courses(
        [(np.column_stack([x, 0 * x]), d), (np.column_stack([x, 0 * x + y1]), d)], w, (PlyRules(boundary=box),)
    )


@pytest.mark.parametrize("w", [INCH / 8, INCH / 4, INCH / 2])
@pytest.mark.parametrize("gap", [0.35e-3, 0.05e-3])
def test_a_known_gap_between_parallel_tows_reads_its_width(w: float, gap: float) -> None:
    q = tow_quality(PLATE, _parallel(w, w + gap))
    assert q.max_gap == pytest.approx(gap, abs=0.02e-3)
    assert q.max_overlap == pytest.approx(0.0, abs=0.02e-3)


@pytest.mark.parametrize("w", [INCH / 8, INCH / 4, INCH / 2])
def test_a_known_overlap_between_parallel_tows_reads_its_width(w: float) -> None:
    q = tow_quality(PLATE, _parallel(w, w - 0.35e-3))
    assert q.max_overlap == pytest.approx(0.35e-3, abs=0.02e-3)
    assert q.max_gap == pytest.approx(0.0, abs=0.02e-3)
    assert q.overlap_at is not None and q.overlap_at.course in (0, 1)


def test_touching_tows_have_neither_gap_nor_overlap() -> None:
    q = tow_quality(PLATE, _parallel(INCH / 8, INCH / 8))
    assert q.max_gap == pytest.approx(0.0, abs=1e-9) and q.max_overlap == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("deg", [5.0, 10.0])
def test_converging_tows_read_the_analytic_overlap_at_the_cut(deg: float) -> None:
    """Tow B runs at an angle theta towards tow A (along +x, centred on y = 0) and is cut square to itself
    while its near corner P is inside A: the widest overlap is B's cut line inside A, (w/2 - P_y) / cos(theta)."""
    w, th = INCH / 8, np.radians(deg)
    a = np.column_stack([np.linspace(-0.03, 0.045, 151), np.zeros(151)])
    d = np.array([np.cos(th), -np.sin(th)])
    c = np.array([np.sin(th), np.cos(th)])  # B's across direction, away from A
    start = np.array([0.0, w + 0.5e-3])
    # B's cut puts its near corner 1.0 mm (across A) inside A's edge.
    p_y = w / 2 - 1.0e-3
    length = (start[1] - w / 2 * c[1] - p_y) / np.sin(th)
    b = start + np.linspace(0.0, length, 401)[:, None] * d
    q = tow_quality(PLATE, _courses([(a, np.array([1.0, 0.0])), (b, d)], w), spacing=w / 8)
    assert q.max_overlap == pytest.approx((w / 2 - p_y) / np.cos(th), abs=0.02e-3)


def test_a_place_midway_between_two_courses_keeps_its_name_when_a_course_moves_by_rounding() -> None:
    """The widest gap's place is the nearest program place; of two equally near (the gap's centre midway
    between two courses) it is the first, also when a course read back from a file moved by a rounding."""
    x = np.linspace(-0.03, 0.03, 7)
    d = np.array([1.0, 0.0])
    for shift in (0.0, -1e-15, 1e-15):
        path = _courses(
            [(np.column_stack([x, 0 * x - 0.01]), d), (np.column_stack([x, 0 * x + 0.01 + shift]), d)], INCH / 8
        )
        where = _where(path, path.points[:, None, :], np.array([0.0, 0.0, PLATE.thickness]))
        assert where is not None and (where.course, where.tow, where.arc) == (0, 0, pytest.approx(0.03))
