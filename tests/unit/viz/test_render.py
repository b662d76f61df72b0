"""Rendering without a simulated run: the placed-tow overlay of a straight course and the video's frame
times (the off-screen GL backends, each in a fresh interpreter, are in tests/integration/test_gl_render.py)."""

from __future__ import annotations

import numpy as np
import pytest

from cell.errors import RenderError
from cell.mandrels import Plate
from cell.viz.render import TOW_SEGMENT, Recording, frame_rows, laid_tows


def _line_on_plate(y0: float, length: float = 0.1) -> Recording:
    """The roller laying a straight course along +x at y = y0 on the top of the default plate."""
    n = 201
    x = np.linspace(-length / 2, length / 2, n)
    rel_pos = np.column_stack([x, np.full(n, y0), np.full(n, Plate().thickness)])
    # Tool x along +x, z into the plate: a half turn about x (scalar-first quaternion).
    rel_quat = np.tile([0.0, 1.0, 0.0, 0.0], (n, 1))
    return Recording(
        t=np.linspace(0.0, 1.0, n),
        qpos=np.zeros((n, 1)),
        mandrel_pos=np.zeros((n, 3)),
        mandrel_quat=np.tile([1.0, 0, 0, 0], (n, 1)),
        rel_pos=rel_pos,
        rel_quat=rel_quat,
        layup=np.ones(n, bool),
        course=np.zeros(n, int),
    )


def test_flat_course_is_one_band_and_stops_at_the_edge() -> None:
    plate, w, tows = Plate(), 8 * 6.35e-3, 8
    full = laid_tows(_line_on_plate(0.0), w, tows, plate).tows
    assert np.allclose(full.width, w) and np.allclose(full.points[:, 1], 0.0)
    assert full.length.sum() == pytest.approx(0.1, rel=1e-9)
    assert len(full) == int(np.ceil(0.1 / TOW_SEGMENT))
    # A quarter of the course width over the edge: the two outer tows hang in the air and are not drawn.
    y0 = plate.width / 2 - w / 4
    edge = laid_tows(_line_on_plate(y0), w, tows, plate).tows
    assert np.allclose(edge.width, 6 * w / tows)
    assert np.all(edge.points[:, 1] + edge.width / 2 <= plate.width / 2 + 1e-9)


def test_frame_rows_sample_the_log_at_video_times() -> None:
    t = np.arange(0, 1001) * 0.005  # 5 s at 5 ms
    rows = frame_rows(t, fps=10, speedup=2)
    assert len(rows) == 26 and rows[0] == 0 and rows[-1] == 1000
    assert np.allclose(t[rows], np.arange(26) * 0.2)
    with pytest.raises(RenderError):
        frame_rows(t, fps=0)
