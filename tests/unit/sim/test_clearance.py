"""Near misses: an arm-side geom 1 mm from a platform-side geom is reported with both names and its
distance; 3 mm away it is not; touching it is left to the collision check."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cell.sim import clearance


def _model() -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(name="platform/block", type=mujoco.mjtGeom.mjGEOM_BOX, size=(0.01, 0.01, 0.01))
    body = spec.worldbody.add_body(name="arm/link")
    body.add_joint(name="lift", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=(0, 0, 1))
    body.add_geom(name="arm/head", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(0.01, 0, 0))
    return spec.compile()


def test_a_near_miss_1_mm_away_is_reported_with_both_names() -> None:
    model = _model()
    # The sphere's centre at block top + radius + gap: gaps of 3, 1 and -0.1 mm over three states.
    gaps = np.array([3e-3, 1e-3, -1e-4])
    qpos = (0.02 + gaps)[:, None]
    found = clearance.near_misses(model, qpos, np.array([0.0, 1.0, 2.0]), 2e-3)
    ((a, b, first, dist),) = found
    assert {a, b} == {"platform/block", "arm/head"}
    assert first == 1.0 and dist == pytest.approx(1e-3, abs=1e-9)


def test_clear_or_switched_off_reports_nothing() -> None:
    model = _model()
    assert clearance.near_misses(model, np.array([[0.023]]), np.array([0.0]), 2e-3) == []
    assert clearance.near_misses(model, np.array([[0.021]]), np.array([0.0]), 0.0) == []


def _blade() -> mujoco.MjModel:
    """A thin vertical blade (platform side) whose top edge is at z = 0, and a 10 mm sphere (arm side) on
    a slide along x at height 11 mm: it passes 1 mm over the edge at x = 0."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(
        name="platform/blade", type=mujoco.mjtGeom.mjGEOM_BOX, size=(2.5e-4, 0.02, 0.02), pos=(0, 0, -0.02)
    )
    body = spec.worldbody.add_body(name="arm/link", pos=(0, 0, 0.011))
    body.add_joint(name="across", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=(1, 0, 0))
    body.add_geom(name="arm/head", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(0.01, 0, 0))
    return spec.compile()


def test_a_near_miss_between_two_logged_states_is_found_at_the_physics_steps() -> None:
    # Logged 15 mm either side of the edge (clear by 7 mm and more): only the physics steps between them
    # pass over it, first within 2 mm at the 4th of 10 (3 mm short of the edge: 1.34 mm), 1 mm clear at
    # the middle one.
    model = _blade()
    qpos, t = np.array([[-0.015], [0.015]]), np.array([0.0, 0.005])
    assert clearance.near_misses(model, qpos, t, 2e-3) == []  # the logged states alone see nothing
    ((a, b, first, dist),) = clearance.near_misses(model, qpos, t, 2e-3, substeps=10)
    assert {a, b} == {"platform/blade", "arm/head"}
    assert dist == pytest.approx(1e-3, abs=1e-9) and first == pytest.approx(0.002)
