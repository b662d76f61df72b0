"""The program's events: the exact places of a path's tow adds and cuts, and the rows of a state table."""

from __future__ import annotations

import numpy as np

from cell.export.program import path_tow_arcs, tow_events
from cell.layup.paths import ToolPath


def test_a_paths_adds_and_cuts_are_where_its_segment_states_change() -> None:
    m = 5
    points = np.c_[np.arange(m) * 0.01, np.zeros(m), np.zeros(m)]
    frames = np.repeat(np.eye(3)[None], m, axis=0)
    on = np.zeros((m, 2), bool)
    on[1:3, 0] = True  # tow 0 laid on segments 1 and 2: added at point 1, cut at point 3
    on[:, 1] = True  # tow 1 laid all along: added at the start, cut at the course's end
    path = ToolPath(
        points=points,
        frames=frames,
        arc_length=points[:, 0].copy(),
        course=np.zeros(m, np.int64),
        ply=np.zeros(m, np.int64),
        stage_angle=np.zeros(m),
        motion=np.zeros(m, np.int64),
        nominal=frames[:, :, 0],
        tows=2,
        tow_width=0.00635,
        ply_angles=(0.0,),
        pattern="parallel",
        min_steering_radius=1.35,
        tow_on=on,
    )
    arcs = path_tow_arcs(path)
    assert arcs == {(0, 0, "add"): [0.01], (0, 0, "cut"): [0.03], (0, 1, "add"): [0.0], (0, 1, "cut"): [0.04]}


def test_state_rows_give_an_add_at_the_first_fed_row_and_a_cut_at_the_first_unfed_one() -> None:
    course = np.array([-1, 0, 0, 0, 0, -1, 1, 1, -1])
    io = np.zeros((9, 1), bool)
    io[2:4, 0] = io[6:8, 0] = True
    events = tow_events(course, io, np.arange(9.0))
    assert [(e.kind, e.row, e.course) for e in events] == [("add", 2, 0), ("cut", 4, 0), ("add", 6, 1), ("cut", 8, 1)]
