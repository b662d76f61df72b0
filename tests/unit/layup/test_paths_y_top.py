"""The Y-shape "top" pattern: along the branch tops and over the node, pressed from above."""

from __future__ import annotations

import numpy as np
import pytest

from cell.errors import ConfigError
from cell.layup import paths
from cell.layup.paths import Layup, Motion, ToolPath, layup_from_table, plan, quality
from cell.mandrels import YShape
from cell.math import se3
from cell.robots import afp_head

Y = YShape()
LAYUP = Layup(tows=2, pattern="top")  # 12.7 mm courses: lanes at psi = 0, +-36.4 deg on the branches
PAIRS = (("A", "B"), ("B", "C"), ("C", "A"))


@pytest.fixture(scope="module")
def top() -> ToolPath:
    return plan(Y, LAYUP)


def _patch(path: ToolPath, sel: np.ndarray) -> str:
    names = {Y.patch_names[k] for k in Y.query(path.points[sel], patches=Y.layup_patches).patch}
    assert len(names) == 1, names  # a course lies on one face: it stops short of the creases
    return names.pop()


def _tows(path: ToolPath, ply: int) -> list[list[np.ndarray]]:
    """The courses of a ply grouped into tows, each starting on the pair's first branch."""
    src = f"branch_{PAIRS[ply % 3][0]}"
    tows: list[list[np.ndarray]] = []
    for sel in path.courses():
        if path.ply[sel[0]] == ply:
            if _patch(path, sel) == src or not tows:
                tows.append([])
            tows[-1].append(sel)
    return tows


def test_every_point_lies_on_the_y_with_e2_its_normal_and_e1_along_the_course(top) -> None:
    np.testing.assert_allclose(Y.query(top.points).distance, 0.0, atol=1e-9)
    # On the layup surface: a course's first point is on the edge of a branch's end face.
    np.testing.assert_allclose(top.e2, Y.query(top.points, patches=Y.layup_patches).normal, atol=1e-9)
    f = top.frames
    np.testing.assert_allclose(np.einsum("mji,mjk->mik", f, f), np.broadcast_to(np.eye(3), f.shape), atol=1e-9)
    np.testing.assert_allclose(top.e3, np.cross(top.e2, top.e1), atol=1e-12)  # paper Eq. 28
    for sel in top.courses():
        step = np.diff(top.points[sel], axis=0)
        chord = step / np.linalg.norm(step, axis=1, keepdims=True)
        assert np.all(np.einsum("ij,ij->i", chord, top.e1[sel[:-1]]) > 0.99)  # e1 points the way it is laid
        assert _patch(top, sel) in ("branch_A", "branch_B", "branch_C", "node")


@pytest.mark.parametrize("tilt_deg", [30.0, 60.0])
def test_normals_stay_within_the_tilt_limit_and_lanes_are_one_course_width_apart(tilt_deg, top) -> None:
    layup = Layup(tows=2, pattern="top", max_tilt=np.radians(tilt_deg))
    # 60 deg is the default: the module's plan (a Layup's == is False even for equal fields: compare the tilt)
    path = top if layup.max_tilt == LAYUP.max_tilt else plan(Y, layup)
    assert np.all(path.e2[:, 2] >= np.cos(np.radians(tilt_deg)) - 1e-12)
    branch = path.motion == Motion.ARM
    psi = np.zeros(branch.sum())
    for k in "ABC":
        on = Y.query(path.points[branch]).patch == Y.patch_names.index(f"branch_{k}")
        _, psi[on] = Y.surface(f"branch_{k}").uv(path.points[branch][on])
    arc = Y.branch_radius * np.angle(np.exp(1j * psi))  # signed arc from the top line [m]
    lanes = np.unique(np.round(arc / path.course_width, 9))
    expected = [0.0] if tilt_deg < 36.4 else [-1.0, 0.0, 1.0]  # lanes at 36.4 deg lean too far for 30 deg
    np.testing.assert_allclose(lanes, expected, atol=1e-9)


def test_the_pairs_go_a_to_b_b_to_c_c_to_a_each_one_tow_from_free_end_to_free_end(top) -> None:
    length, r, rn, rho = Y.branch_length, Y.branch_radius, Y.node_radius, paths.ROLLER_RADIUS
    # The roller (a cylinder of radius rho) on a branch at axial s touches the ball first in the plane of
    # the axis and the normal: its centre, sqrt(s^2 + (r + rho)^2) from the node centre, must be rn + rho away.
    s_fit = np.sqrt((rn + rho) ** 2 - (r + rho) ** 2)
    assert sorted(set(top.ply.tolist())) == [0, 1, 2]
    for ply, (src, dst) in enumerate(PAIRS):
        tows = _tows(top, ply)
        assert len(tows) == 3  # the lanes at -1, 0, +1 course widths
        for tow in tows:
            names = [_patch(top, sel) for sel in tow]
            assert names == [f"branch_{src}", "node", f"branch_{dst}"]
            first, node, last = tow
            s_first = (top.points[first] - Y.node) @ Y.axis(src)
            s_last = (top.points[last] - Y.node) @ Y.axis(dst)
            assert s_first[0] == pytest.approx(length) and s_last[-1] == pytest.approx(length)
            assert np.all(np.diff(s_first) < 0) and np.all(np.diff(s_last) > 0)  # inward, then outward
            # The planner's roller model may miss a cut of (rho tan 5 deg)^2 / (2 rn) = 0.03 mm by the ball.
            for s_end in (s_first[-1], s_last[0]):
                assert s_fit - 4e-5 < s_end < s_fit + 1e-6
            # Stage: the branch being laid is turned to the stage's +x; over the node the stage turns on
            # from one branch's angle to the next's, never back.
            for sel, k in ((first, src), (last, dst)):
                turned = np.cos(top.stage_angle[sel])[:, None] * Y.axis(k) + np.sin(top.stage_angle[sel])[
                    :, None
                ] * np.cross([0.0, 0.0, 1.0], Y.axis(k))
                np.testing.assert_allclose(turned, np.broadcast_to([1.0, 0.0, 0.0], turned.shape), atol=1e-12)
                assert np.all(top.motion[sel] == Motion.ARM)
            assert np.all(top.motion[node] == Motion.BOTH)
            stage = top.stage_angle[np.concatenate(tow)]
            assert np.all(np.diff(stage) <= 1e-12)
            assert stage[0] - stage[-1] == pytest.approx(2 * np.pi / 3)
            # Each course is continuous: no point farther from the next than the spacing, no stage jump.
            for sel in tow:
                assert np.linalg.norm(np.diff(top.points[sel], axis=0), axis=1).max() <= LAYUP.point_spacing + 1e-12
                assert np.abs(np.diff(top.stage_angle[sel])).max() < np.radians(3.0)
    # A pair's last lane ends on its second branch where the next pair's first lane starts: one tow over all.
    for ply in (0, 1):
        end, start = _tows(top, ply)[-1][-1][-1], _tows(top, ply + 1)[0][0][0]
        np.testing.assert_array_equal(top.points[end], top.points[start])


def test_the_node_courses_start_and_end_where_the_roller_just_clears_the_branches(top) -> None:
    rho, w = paths.ROLLER_RADIUS, top.course_width
    # A finer roller model than the planner's: 720 points round its rim in 21 planes across its width.
    phi, u = np.meshgrid(np.linspace(0, 2 * np.pi, 720, endpoint=False), np.linspace(-w / 2, w / 2, 21))
    local = np.column_stack([rho * np.sin(phi.ravel()), rho * (1 - np.cos(phi.ravel())), u.ravel()])
    for sel in top.courses():
        if top.motion[sel[0]] != Motion.BOTH:
            continue
        for i in (sel[0], sel[-1]):
            clearance = Y.clearance(top.points[i] + local @ top.frames[i].T).min()
            assert -0.004 * rho < clearance < 1e-4  # touching: cut in by less than the planner's 0.4 %
        # A millimetre further towards the crease the roller cuts in.
        for i, sign in ((sel[0], -1.0), (sel[-1], 1.0)):
            back = top.points[i] + sign * 1e-3 * top.e1[i]
            back = Y.node + Y.node_radius * (back - Y.node) / np.linalg.norm(back - Y.node)
            assert Y.clearance(back + local @ top.frames[i].T).min() < -1e-5
    # Over the node the tool turns little between points in the world, whatever the stage does.
    for sel in top.courses():
        world = np.einsum("nij,njk->nik", se3.rz(top.stage_angle[sel]), top.frames[sel])
        rel = np.einsum("nji,njk->nik", world[:-1], world[1:])
        angle = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1))
        assert angle.max() <= paths._MAX_TURN + 1e-9


def test_quality_reports_the_covered_top_band_of_each_branch(top) -> None:
    r, length, rn, rho, w = Y.branch_radius, Y.branch_length, Y.node_radius, paths.ROLLER_RADIUS, top.course_width
    s_fit = np.sqrt((rn + rho) ** 2 - (r + rho) ** 2)
    q = quality(top, Y)
    assert q.cut_restarts == 3 * 3 * 3 - 1 - 2  # every lift (2 per tow) and new lane; none between pairs
    assert q.steering_violations > 0  # the offset lanes over the ball are small circles
    assert q.max_angle_deviation == pytest.approx(0.0, abs=1e-12)  # the branch courses run along the axes
    # Three lanes abut across the top: 3 w of the circumference, from the free end to where the roller stops.
    band = 3 * w / (2 * np.pi * r) * (length - s_fit) / (length - Y.s0)
    # A course's band reaches half a point spacing beyond its end points (quality's along-course rule).
    slack = band * LAYUP.point_spacing / (length - s_fit)
    for ply, (src, dst) in zip(q.plies, PAIRS, strict=True):
        for k in (src, dst):
            assert band - 0.005 < ply.patch_coverage[f"branch_{k}"] < band + slack + 0.005
        assert ply.patch_coverage["node"] > 0.1
        assert ply.overlap_area < 1e-6  # neighbouring lanes one course width apart do not overlap


def test_max_tilt_is_read_in_degrees_and_validated() -> None:
    assert layup_from_table({"max_tilt_deg": 30}, "s.toml").max_tilt == pytest.approx(np.radians(30))
    with pytest.raises(ConfigError, match=r"s.toml: layup.max_tilt_deg = 0"):
        layup_from_table({"max_tilt_deg": 0}, "s.toml")
    assert paths.PATTERNS["y_shape"] == ("wrap", "top")  # "wrap" stays the default
    assert paths.ROLLER_RADIUS == afp_head.ROLLER_RADIUS  # the roller the planner keeps clear is the head's
