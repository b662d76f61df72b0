"""Compaction force control pieces: the press holds, the force capacity, the PI law, the stage's load."""

from __future__ import annotations

import copy
import dataclasses

import mujoco
import numpy as np
import pytest

from cell import mandrels
from cell.layup import towlines
from cell.math import se3
from cell.planning.program import Program
from cell.robots import vp6242
from cell.sim import compaction, roller, runner
from cell.sim.workcell import CellConfig, compile_cell


def _program() -> Program:
    k = 20
    layup = np.zeros(k, bool)
    layup[5:12] = True
    q = np.cumsum(np.ones((k, 13)), axis=0)
    return Program(
        t=0.005 * np.arange(k),
        q=q,
        qd=np.ones((k, 13)),
        rel=np.tile(np.eye(4), (k, 1, 1)),
        top=np.tile(np.eye(4), (k, 1, 1)),
        layup=layup,
        course=np.where(layup, 0, -1),
        motions=(),
        failures=(),
        timing_ok=True,
    )


def test_press_holds_stand_still_around_each_course_and_keep_the_layup() -> None:
    p = _program()
    out, level = compaction.with_presses(p, ramp=0.02)
    n, m = 4, 8  # 20 ms at 5 ms, and twice that at the full force before the course
    assert len(out.t) == len(p.t) + 2 * n + m
    assert np.allclose(np.diff(out.t), 0.005)
    assert out.layup.sum() == p.layup.sum()  # the holds lay nothing
    np.testing.assert_array_equal(out.q[out.layup], p.q[p.layup])
    held = (level > 0) & ~out.layup
    assert held.sum() == 2 * n + m and np.all(out.qd[held] == 0.0)
    assert np.all(level[out.layup] == 1.0) and np.all(level[~out.layup & ~held] == 0.0)
    assert np.all(level[held][n : n + m] == 1.0)
    ramp = level[held][:n]
    assert np.all(np.diff(ramp) > 0) and 0.0 < ramp[0] and ramp[-1] < 1.0


def test_capacity_is_the_first_joint_to_reach_its_limit() -> None:
    # Two poses; joint torque tau = g + F a must stay within +-tau_max.
    load = compaction.ArmLoad(
        direction=np.zeros((2, 6)),
        load=np.array([[0.4, -0.2, 0, 0, 0, 0], [0.1, 0, 0, 0, 0, 0]]),
        gravity=np.array([[10.0, -20.0, 0, 0, 0, 0], [59.0, 0, 0, 0, 0, 0]]),
        jacobian=np.zeros((2, 6, 6)),
        rotation=np.zeros((2, 3, 3)),
        position=np.zeros((2, 3)),
    )
    tau = np.full(6, 60.0)
    cap = compaction.capacity(load, tau, force=50.0)
    # pose 0: joint 0 allows (60 - 10) / 0.4 = 125 N, joint 1 (60 - 20) / 0.2 = 200 N; pose 1: 10 N.
    assert cap.force_max == pytest.approx([125.0, 10.0])
    assert list(cap.joint) == [0, 0]
    assert cap.worst == 1 and cap.margin == pytest.approx(-40.0)
    # With the force range cut to 1 N m the arm cannot hold itself: the capacity is negative.
    assert compaction.capacity(load, np.full(6, 1.0), 50.0).force_max.max() < 0.0


def test_the_force_law_settles_on_a_spring() -> None:
    r = roller.segmented_roller(width=0.0508, segments=8, radius=0.015, force=50.0)
    law = compaction.ForceLaw(compaction.ForceSettings(force=50.0), r, dt=0.005)
    # An ideal position servo on the preloaded springs, the nominal depth 10 % short (a stiffer part).
    depth0, measured = 0.9 * r.deflection(50.0), 0.0
    for _ in range(400):
        target, correction = law.update(1.0, measured)
        depth = depth0 + correction
        measured = r.segments * (r.preload + r.stiffness * depth) if depth > 0 else 0.0
    assert target == 50.0 and measured == pytest.approx(50.0, rel=1e-3)
    assert law.update(0.0, measured) == (0.0, 0.0) and law.integral == 0.0  # lift-off resets the law


def test_capacity_counts_the_force_asked_in_each_pose() -> None:
    # Two poses of one joint: capacity 100 N in the first, 60 N in the second. Asked 80 N in the first and
    # nothing in the second (the roller in the air), the least spare force is the first's 20 N.
    z = np.zeros((2, 6))
    load = compaction.ArmLoad(z, np.array([[1.0, 0, 0, 0, 0, 0], [1.0, 0, 0, 0, 0, 0]]), z, z, z, z)
    load = dataclasses.replace(load, gravity=np.array([[0.0, 0, 0, 0, 0, 0], [40.0, 0, 0, 0, 0, 0]]))
    cap = compaction.capacity(load, np.array([100.0, 1e9, 1e9, 1e9, 1e9, 1e9]), np.array([80.0, 0.0]))
    assert cap.force_max == pytest.approx([100.0, 60.0])
    assert cap.margin == pytest.approx(20.0) and cap.worst == 0


def test_each_segment_presses_the_tow_under_its_centre() -> None:
    # y_tool = -e3 and tow k lies at e3 offset (k + 1/2 - T/2) w: segment i presses tow T - 1 - i.
    r = roller.segmented_roller(8 * 6.35e-3, 8, 0.015, 50.0)
    tow_on = np.eye(8, dtype=bool)
    assert np.array_equal(compaction.segment_laid(tow_on, r), tow_on[:, ::-1])
    for k, y in enumerate(-towlines.offsets(8, 6.35e-3)):
        assert np.argmin(np.abs(r.centres() - y)) == np.flatnonzero(compaction.segment_laid(tow_on[k], r))[0]
    # Two segments per tow: both halves of a tow's width press it.
    fine = roller.segmented_roller(4 * 6.35e-3, 8, 0.015, 50.0)
    laid = compaction.segment_laid(np.array([True, False, False, False]), fine)
    assert laid.tolist() == [False] * 6 + [True] * 2


def test_the_stage_feed_forward_balances_the_push_mujoco_applies_to_the_mandrel() -> None:
    # The roller's push on the mandrel (the opposite of the part's wrench on the roller, at the tool site),
    # applied to the mandrel's body by MuJoCo (mj_applyFT), loads the stage's hinge with a generalized force
    # that the feed-forward torque must cancel, for an arbitrary wrench with every component.
    cell = compile_cell(CellConfig(mandrel=mandrels.Plate()))
    model = cell.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    site = model.site("platform/top").id
    world_T_top = se3.from_rotation_translation(data.site_xmat[site].reshape(3, 3), data.site_xpos[site])
    top = (se3.inverse(cell.chain.world_T_platform) @ world_T_top)[None]
    load = compaction.arm_load(cell, np.asarray(vp6242.HOME)[None])
    wrench = np.array([[3.0, -2.0, -40.0, 0.2, -0.1, 0.05]])  # on the roller, tool frame
    tau = compaction.stage_torques(cell, top, load, wrench)
    force = -load.rotation[0] @ wrench[0, :3]
    moment = -load.rotation[0] @ wrench[0, 3:]
    qfrc = np.zeros(model.nv)
    body = model.site_bodyid[model.site("platform/stage/mandrel").id]  # the body the mandrel is on
    mujoco.mj_applyFT(model, data, force, moment, load.position[0], body, qfrc)
    dof = model.jnt_dofadr[np.flatnonzero(model.jnt_qposadr == cell.stage_qpos)[0]]
    assert abs(qfrc[dof]) > 0.1  # the push does turn the stage here
    assert tau[0] == pytest.approx(-qfrc[dof], rel=1e-9, abs=1e-12)


def test_the_arm_feed_forward_is_its_inverse_dynamics_without_gravity() -> None:
    # The torques are M(q) q̈ + c(q, q̇) of the arm's joints (the roller's segments held on their slides),
    # with M and c from MuJoCo's forward pass on the cell with gravity off (the servos' compensation holds
    # it): Newton-Euler and the mass matrix agree, velocity terms included.
    cell = compile_cell(CellConfig(mandrel=mandrels.Plate()))
    rng = np.random.default_rng(3)
    q = np.asarray(vp6242.HOME)[None] + 0.3 * rng.standard_normal((3, 6))
    qd, qdd = 0.8 * rng.standard_normal((3, 6)), 2.0 * rng.standard_normal((3, 6))
    qd[0] = 0.0  # at rest: M q̈ alone
    tau = runner.arm_inertia_torques(cell, q, qd, qdd)
    free = copy.copy(cell.model)
    free.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
    data = mujoco.MjData(free)
    dof = free.jnt_dofadr[free.actuator_trnid[cell.actuators[:6], 0]]
    full = np.zeros((free.nv, free.nv))
    for k in range(3):
        mujoco.mj_resetDataKeyframe(free, data, free.key("home").id)
        data.qpos[cell.joint_qpos[:6]], data.qvel[dof] = q[k], qd[k]
        mujoco.mj_forward(free, data)
        mujoco.mj_fullM(free, data, full)
        expected = full[np.ix_(dof, dof)] @ qdd[k] + data.qfrc_bias[dof]
        np.testing.assert_allclose(tau[k], expected, rtol=1e-9, atol=1e-9)
    assert np.abs(tau[0]).max() > 0.1  # it moves the arm: not a vacuous zero
    # Standing still, no torque.
    assert not runner.arm_inertia_torques(cell, q, 0 * qd, 0 * qdd).any()
