"""Course leads: a course runs from just before its first tow add to just after its last cut.

The course-level planner runs each course across the whole layup surface, and the tow planner
(`cell.layup.tows`) cuts the tows at the part's boundary, so a course's ends can lie far outside the part with
no tow fed. The pressing roller (`cell.sim.roller`) rides on the surface over them, and where they reach the
mandrel's edge its outer segments ride on the edge, whose slanted contact pushes the arm sideways. A real
head lands just before its first add and lifts just after its last cut: `trim` keeps one point of lead (at
most the point spacing) on either side of the laid span of every course, and drops a course that lays nothing.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from cell.layup.paths import POINT_FIELDS, ToolPath


def trim(path: ToolPath) -> ToolPath:
    """The path with every course trimmed to its laid span and one point of lead either side.

    A course with no tow on anywhere is dropped; arc lengths restart at each trimmed course's first point.
    A path that lays every tow everywhere is returned unchanged.
    """
    on = np.asarray(np.asarray(path.tow_on, dtype=bool).any(axis=1))
    if on.all():
        return path
    keep = np.zeros(len(on), bool)
    arc = np.asarray(path.arc_length, float).copy()
    for sel in path.courses():
        laid = np.flatnonzero(on[sel])
        if len(laid) == 0:
            continue
        # tow_on[i] is the state of the segment from point i to i + 1: the laid span ends at point last + 1.
        a = max(int(laid[0]) - 1, 0)
        b = min(int(laid[-1]) + 2, len(sel) - 1)
        rows = sel[a : b + 1]
        keep[rows] = True
        arc[rows] -= arc[rows[0]]
    fields: dict[str, Any] = {name: np.asarray(getattr(path, name))[keep] for name in (*POINT_FIELDS, "tow_on")}
    fields["arc_length"] = arc[keep]
    return replace(path, **fields)
