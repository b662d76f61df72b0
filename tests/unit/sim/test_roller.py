"""The segmented compliant roller: pressed on a flat plate by a known force, its sensors read that force."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cell.resources import models_path
from cell.sim import roller


def _pressed_on_plate(force: float, tilt_deg: float = 0.0, steps: int = 3000) -> tuple:
    """The afp_head on a vertical slide, its roller pressed onto a plate by `force` [N] (no gravity)."""
    head = mujoco.MjSpec.from_file(str(models_path() / "afp_head" / "afp_head.xml"))
    r = roller.segmented_roller(width=8 * 6.35e-3, segments=8, radius=0.015, force=50.0)
    roller.add_to_head(head, r, np.array([0.0, 0.0, 0.135]))
    spec = mujoco.MjSpec()
    spec.option.timestep = 1e-3
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = (0.0, 0.0, 0.0)
    plate = spec.worldbody.add_geom(
        name="plate", type=mujoco.mjtGeom.mjGEOM_BOX, size=(0.1, 0.1, 0.005), pos=(0, 0, -0.005)
    )
    half = np.radians(tilt_deg) / 2
    plate.quat = (np.cos(half), np.sin(half), 0.0, 0.0)
    plate.contype, plate.conaffinity = 4, 3 | roller.SEGMENT_CONTYPE
    # The head hangs upside down (tool z pointing down, -world z) just above the plate.
    carrier = spec.worldbody.add_body(name="carrier", pos=(0, 0, 0.15 + 1e-4), quat=(0, 1, 0, 0))
    carrier.add_joint(name="lift", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=(0, 0, -1), damping=200.0)
    frame = carrier.add_frame()
    frame.attach_body(head.body("head"), "head/", "")
    roller.add_sensors(spec, r, "head/")
    model = spec.compile()
    data = mujoco.MjData(model)
    index = roller.index(model, r, "head/")
    body = model.body("carrier").id
    for _ in range(steps):
        data.xfrc_applied[body, 2] = -force
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    return model, data, index, r


def test_the_pressed_roller_reads_the_applied_force_and_the_segments_share_it_evenly() -> None:
    model, data, index, r = _pressed_on_plate(50.0)
    seg = index.forces(data.sensordata)
    assert seg.sum() == pytest.approx(50.0, rel=0.05)
    assert seg.min() / seg.max() > 0.99  # a flat plate under a level roller: equal shares
    # The contacts' own normal forces sum to the same force: the sensors read what the part feels.
    normal = 0.0
    wrench = np.zeros(6)
    for i in range(data.ncon):
        mujoco.mj_contactForce(model, data, i, wrench)
        normal += wrench[0]
    assert normal == pytest.approx(50.0, rel=0.05)
    # Each slide is pushed back until its spring carries its share: preload + k q = F / n.
    assert data.qpos[index.qpos] == pytest.approx(np.full(8, r.deflection(50.0)), rel=0.05)


def test_a_tilted_plate_loads_the_low_side_more() -> None:
    _, data, index, _ = _pressed_on_plate(50.0, tilt_deg=1.0)
    seg = index.forces(data.sensordata)
    assert seg.sum() == pytest.approx(50.0, rel=0.05)
    assert np.all(np.diff(seg) < 0) or np.all(np.diff(seg) > 0)  # monotonic across the width


def test_the_segments_share_the_force_across_a_curved_part() -> None:
    # A roller as wide as the bowl's dome is round (50.8 mm on R = 50 mm): the edge segments sit
    # y^2 / (2 R) higher than the centre ones. With every segment deflected by its sagitta below the
    # centre one, their forces preload + k q differ by at most k * 4.8 mm, well inside the 0.5 ratio.
    r = roller.segmented_roller(width=0.0508, segments=8, radius=0.015, force=50.0)
    sag = r.centres() ** 2 / (2 * 0.05)
    q = r.deflection(50.0) + sag.mean() - sag
    assert np.all(q > 0.0) and np.all(q < roller.TRAVEL)
    f = r.preload + r.stiffness * q
    assert f.sum() == pytest.approx(50.0)
    assert f.min() / f.max() > 0.5
