"""`cell.layup.leads.trim`: a course runs from one point before its first add to one after its last cut."""

from __future__ import annotations

import numpy as np

from cell.layup import leads
from cell.layup.paths import ToolPath


def _path(tow_on: np.ndarray, course: np.ndarray) -> ToolPath:
    m = len(course)
    x = np.arange(m) * 5e-3
    return ToolPath(
        points=np.c_[x, np.zeros(m), np.zeros(m)],
        frames=np.tile(np.eye(3), (m, 1, 1)),
        arc_length=x - x[np.searchsorted(course, course)],
        course=course,
        ply=np.zeros(m, int),
        stage_angle=np.zeros(m),
        motion=np.zeros(m, int),
        nominal=np.tile([1.0, 0.0, 0.0], (m, 1)),
        tows=2,
        tow_width=6.35e-3,
        ply_angles=(0.0,),
        pattern="parallel",
        min_steering_radius=1.35,
        tow_on=tow_on,
    )


def test_trim_keeps_the_laid_span_and_one_point_of_lead() -> None:
    course = np.array([0] * 8 + [1] * 4 + [2] * 5)
    on = np.zeros((17, 2), bool)
    on[3:5, 0] = True  # course 0 lays segments 3-4 (points 3..5)
    on[14, 1] = True  # course 2 lays its segment 2 (points 14..15)
    out = leads.trim(_path(on, course))
    # Course 0 keeps points 2..6, course 1 (nothing laid) is dropped, course 2 keeps 13..16.
    assert np.allclose(out.points[:, 0] / 5e-3, [2, 3, 4, 5, 6, 13, 14, 15, 16])
    assert out.course.tolist() == [0] * 5 + [2] * 4
    # Every laid segment survives with its state; arc lengths restart at each course's first point.
    assert out.tow_on.sum() == on.sum()
    assert np.allclose(out.arc_length / 5e-3, [0, 1, 2, 3, 4, 0, 1, 2, 3])


def test_a_path_laid_everywhere_is_unchanged() -> None:
    course = np.array([0] * 4 + [1] * 4)
    path = _path(np.ones((8, 2), bool), course)
    assert leads.trim(path) is path
