"""The layup program: a course the arm reaches is programmed, timed and returned home; a return move
through a pose the platform cannot take is a failure of the program."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cell.planning.decompose import Chain, Course, Mode, Settings
from cell.planning.program import ProgramSettings, build, home_joints
from cell.robots import rss6, vp6242


def _translation(x: float, y: float, z: float) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


#: Flange to roller: 120 mm along the flange z-axis (the head's offset, rounded).
TOOL = _translation(0.0, 0.0, 0.12)
#: The platform top at home [m] (its base frame to its `top` site).
HOME_TOP = np.asarray(rss6.Geometry().home)


def _chain() -> Chain:
    """A cell whose mandrel frame sits where the arm's tool is at home, 50 mm above the platform top."""
    tool_home = vp6242.fk(vp6242.HOME[None], tool=TOOL)[0]
    stage = _translation(0.0, 0.0, 0.05)
    base = _translation(*(tool_home[:3, 3] - HOME_TOP[:3, 3] - stage[:3, 3]))
    return Chain(
        world_T_arm=np.eye(4), world_T_platform=base, top_T_stage=stage, stage_T_mandrel=np.eye(4), flange_T_tool=TOOL
    )


def _course(chain: Chain) -> Course:
    """A course the arm lays at home: J1 sweeps ±3° about home, the stage still, platform at home."""
    q = np.repeat(vp6242.HOME[None], 13, axis=0)
    q[:, 0] = np.deg2rad(np.linspace(-3.0, 3.0, 13))
    stage = np.zeros(len(q))
    rel = np.linalg.inv(chain.mandrel_world(np.repeat(HOME_TOP[None], len(q), axis=0), stage)) @ vp6242.fk(q, tool=TOOL)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(rel[:, :3, 3], axis=0), axis=1))]
    return Course(rel=rel, stage=stage, arc=arc, course_id=0)


def _inv_cond(top: np.ndarray) -> float:
    """1 / cond(Â) of the platform at a top pose, (4, 4)."""
    g = rss6.Geometry()
    theta = rss6.ik(top[None], g).theta
    a_hat, _ = rss6.normalised_jacobians(top[None], theta, g)
    sv = np.linalg.svd(a_hat[0], compute_uv=False)
    return float(sv[-1] / sv[0])


@pytest.fixture(scope="module")
def chain() -> Chain:
    return _chain()


@pytest.mark.parametrize("mode", [Mode.STILL, Mode.PAPER])
def test_a_reachable_course_is_programmed_and_ends_at_home(chain: Chain, mode: Mode) -> None:
    settings = Settings(mode=mode)
    program = build([_course(chain)], chain, settings)
    assert program.failures == () and program.valid
    np.testing.assert_allclose(program.q[-1], home_joints(settings), atol=1e-9)
    np.testing.assert_allclose(program.qd[[0, -1]], 0.0, atol=1e-9)  # starts and ends at rest
    assert np.all(np.diff(program.t) > 0) and program.layup.sum() > 0


def test_a_return_move_the_platform_cannot_take_fails_the_program(chain: Chain) -> None:
    # In paper mode the course is laid at the compensation pose, where Â is better conditioned than at
    # home. A margin between the two accepts the course and rejects home, where the return move ends (the
    # approach, which starts there, fails too: the return's failure must be listed as its own).
    paper = np.asarray(rss6.paper_compensation_pose(rss6.Geometry()))
    at_home, at_paper = _inv_cond(HOME_TOP), _inv_cond(paper)
    assert at_home < at_paper
    settings = Settings(mode=Mode.PAPER, min_inv_cond_a=0.5 * (at_home + at_paper))
    courses = [_course(chain)]

    program = build(courses, chain, settings)
    assert all(m.valid for m in program.motions)  # every waypoint of the course is fine
    back = [f.as_dict() for f in program.failures if f.reason.startswith("return home")]
    assert back == [{"course": -1, "waypoint": -1, "reason": "return home: platform: near a singularity"}]
    assert not program.valid

    # The failure is the return move's: without it, the program lists none.
    one_way = build(courses, chain, settings, dataclasses.replace(ProgramSettings(), return_home=False))
    assert not [f for f in one_way.failures if f.reason.startswith("return home")]


def _long_course(chain: Chain, n: int = 241) -> Course:
    """A longer course at home: J1 sweeps ±30° (0.22 m of tool travel on a 0.21 m radius), the stage still."""
    q = np.repeat(vp6242.HOME[None], n, axis=0)
    q[:, 0] = np.deg2rad(np.linspace(-30.0, 30.0, n))
    stage = np.zeros(n)
    rel = np.linalg.inv(chain.mandrel_world(np.repeat(HOME_TOP[None], n, axis=0), stage)) @ vp6242.fk(q, tool=TOOL)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(rel[:, :3, 3], axis=0), axis=1))]
    return Course(rel=rel, stage=stage, arc=arc, course_id=0)


def test_per_waypoint_speeds_bind_zone_by_zone(chain: Chain) -> None:
    course = _long_course(chain)
    n, cut = len(course.rel), 60  # 50 mm/s up to waypoint 60 (55 mm), then 150 mm/s (165 mm)
    speed = np.where(np.arange(n) <= cut, 0.05, 0.15)
    settings = Settings(mode=Mode.STILL)
    program = build([course], chain, settings, speed=speed)
    assert program.valid
    lay = np.flatnonzero(program.layup)
    pos = program.rel[lay, :3, 3]
    v = np.linalg.norm(np.diff(pos, axis=0), axis=1) / np.diff(program.t[lay])
    # The nearest waypoint of each sample; a sample interval (< 1 mm) stays within its waypoint's segments.
    near = np.argmin(np.linalg.norm(pos[:-1, None] - course.rel[None, :, :3, 3], axis=2), axis=1)
    slow, fast = near <= cut - 2, (near >= cut + 2) & (near <= n - 3)
    # Tolerance 1e-5 relative: TOPP-RA bounds the arc-length pseudo-joint, whose waypoints are the chords'
    # sum, while the tool follows the joints' splines round the 0.21 m radius circle, longer than the chords
    # by (h / R)² / 24 = 8e-7 for h = 0.92 mm (toppra's own margin keeps it below the limit otherwise).
    assert v[slow].max() <= 0.05 * (1 + 1e-5)
    assert v[fast].max() <= 0.15 * (1 + 1e-5)
    # Both zones are long enough to reach their limit in their middle.
    assert v[near == cut // 2].min() == pytest.approx(0.05, rel=5e-3)
    assert v[near == (cut + n) // 2].min() == pytest.approx(0.15, rel=5e-3)


def test_a_constant_speed_array_times_exactly_as_the_scalar(chain: Chain) -> None:
    course, settings = _long_course(chain, 31), Settings(mode=Mode.STILL)
    program = ProgramSettings(speed=0.08)
    scalar = build([course], chain, settings, program)
    array = build([course], chain, settings, program, speed=np.full(len(course.rel), 0.08))
    np.testing.assert_array_equal(scalar.t, array.t)
    np.testing.assert_array_equal(scalar.q, array.q)
    np.testing.assert_array_equal(scalar.qd, array.qd)
