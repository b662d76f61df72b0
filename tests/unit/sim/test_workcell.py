"""The composed 13-DOF cell: it compiles and holds still, its sensors agree with the kinematic chain, the
roller checks read exact angles, and collisions are reported with the geoms' names."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cell import faults, mandrels
from cell.math import se3
from cell.robots import chains, rss6, vp6242
from cell.sim import checks
from cell.sim.workcell import CellConfig, compile_cell

MANDRELS = {"plate": mandrels.Plate(), "bowl": mandrels.Bowl(radius=0.06), "y_shape": mandrels.YShape()}


def settle(cell, data, seconds=0.5):
    for _ in range(round(seconds / cell.model.opt.timestep)):
        mujoco.mj_step(cell.model, data)


def home_data(cell):
    data = mujoco.MjData(cell.model)
    mujoco.mj_resetDataKeyframe(cell.model, data, cell.model.key("home").id)
    mujoco.mj_forward(cell.model, data)
    return data


@pytest.mark.parametrize("kind", sorted(MANDRELS))
@pytest.mark.parametrize("lock", [False, True])
def test_cell_steps_from_home_without_warnings(kind, lock):
    cell = compile_cell(CellConfig(mandrel=MANDRELS[kind], lock_platform=lock))
    data = home_data(cell)
    tool0 = data.site("arm/head/tool").xpos.copy()
    settle(cell, data, 1.0)
    assert faults.warnings(data) == {}
    assert checks.collisions(cell.model, data) == []
    assert chains.chain_residual(cell.model, data) < 1e-5
    assert np.linalg.norm(data.site("arm/head/tool").xpos - tool0) < 1e-4
    assert cell.model.nu == 13
    # 6 connects close the chains; locking adds a brake per crank (the 7-DOF machine).
    assert cell.model.neq == (12 if lock else 6)


@pytest.mark.parametrize("gravity", [False, True])
def test_mandrel_sensor_equals_platform_fk_stage_and_chuck(gravity):
    cell = compile_cell(CellConfig(mandrel=MANDRELS["bowl"]))
    # Without gravity the connects carry no load, so the simulated chain is exactly the kinematic one;
    # with it, their compliance (solref 2 ms) lets the stage's weight move the mandrel a few microns.
    tol = 2e-5 if gravity else 1e-6
    if not gravity:
        cell.model.opt.gravity[:] = 0.0
    data = home_data(cell)
    offset = se3.from_xyz_rpy((0.01, -0.008, 0.006), np.deg2rad((3.0, -2.0, 4.0)))
    target = offset @ np.asarray(rss6.REFERENCE.home)
    theta = rss6.ik(target).theta[0]
    data.ctrl[cell.actuators[6:12]] = theta
    data.ctrl[cell.actuators[12]] = 0.7
    settle(cell, data, 1.5)
    cranks = data.qpos[cell.crank_qpos]
    top = rss6.fk(cranks[None], T0=target[None]).pose
    stage = np.array([data.qpos[cell.stage_qpos]])
    expected = cell.chain.mandrel_world(top, stage)[0]
    s = cell.sensor_slices
    pos, quat = data.sensordata[s["mandrel_pos"]], data.sensordata[s["mandrel_quat"]]
    assert np.linalg.norm(pos - expected[:3, 3]) < tol
    rot = Rotation.from_quat(quat, scalar_first=True).as_matrix()
    assert Rotation.from_matrix(rot.T @ expected[:3, :3]).magnitude() < tol / 0.05
    assert abs(stage[0] - 0.7) < 1e-3  # the stage servo really turned


def _place_roller(cell, data, point, normal, tangent, tilt_deg=0.0):
    """Drive the arm's qpos (no simulation) so the roller sits on `point` with z_tool = -normal."""
    frame = np.eye(4)
    z = -normal
    x = tangent - np.dot(tangent, z) * z
    x /= np.linalg.norm(x)
    frame[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    frame[:3, :3] = frame[:3, :3] @ Rotation.from_euler("x", tilt_deg, degrees=True).as_matrix()
    frame[:3, 3] = point
    site = cell.model.site("platform/stage/mandrel").id
    mandrel_world = np.eye(4)
    mandrel_world[:3, :3] = data.site_xmat[site].reshape(3, 3)
    mandrel_world[:3, 3] = data.site_xpos[site]
    target = np.linalg.inv(cell.chain.world_T_arm) @ mandrel_world @ frame
    chosen = vp6242.solve(target[None], vp6242.HOME, tool=cell.chain.flange_T_tool)
    assert chosen.valid[0]
    data.qpos[cell.arm_qpos] = chosen.q[0]
    mujoco.mj_forward(cell.model, data)
    s = cell.sensor_slices
    rel = se3.from_pos_quat(
        data.sensordata[s["tool_in_mandrel_pos"]][None], data.sensordata[s["tool_in_mandrel_quat"]][None]
    )
    return rel, frame


@pytest.mark.parametrize("tilt", [0.0, 5.0])
def test_normal_error_reads_the_roller_tilt(tilt):
    bowl = MANDRELS["bowl"]
    cell = compile_cell(CellConfig(mandrel=bowl))
    data = home_data(cell)
    polar = np.deg2rad(35.0)
    centre = bowl.query(np.array([[0.0, 0.0, 1.0]])).point[0] - np.array([0.0, 0.0, bowl.radius])
    normal = np.array([np.sin(polar), 0.0, np.cos(polar)])  # on the stage azimuth 0, which faces the arm
    point = centre + bowl.radius * normal
    tangent = np.array([0.0, 1.0, 0.0])  # hoop direction
    rel, target = _place_roller(cell, data, point, normal, tangent, tilt)
    geo = checks.geometric(bowl, rel, target[None])
    assert abs(geo.normal_error_deg[0] - tilt) < 1e-6
    assert abs(geo.contact_error_mm[0]) < 1e-6
    assert geo.tracking_error_mm[0] < 1e-6


def test_deliberate_arm_platform_collision_is_reported():
    cell = compile_cell(CellConfig(mandrel=MANDRELS["plate"]))
    data = home_data(cell)
    # Put the roller 5 mm into the platform plate's rim, outside the plate mandrel.
    plate_top = np.asarray(rss6.REFERENCE.home)[2, 3] + 0.025
    target = (
        np.linalg.inv(cell.chain.world_T_arm)
        @ cell.chain.world_T_platform
        @ se3.from_xyz_rpy((0.0, 0.115, plate_top - 0.005), (0.0, 180.0, 0.0), degrees=True)
    )
    chosen = vp6242.solve(target[None], vp6242.HOME, tool=cell.chain.flange_T_tool)
    assert chosen.valid[0]
    data.qpos[cell.arm_qpos] = chosen.q[0]
    mujoco.mj_forward(cell.model, data)
    found = checks.collisions(cell.model, data)
    pairs = {frozenset((a, b)) for a, b, _ in found}
    roller = [p for p in pairs if any(n.startswith("arm/head/roller_seg") for n in p)]
    assert any(any(n.startswith("platform/") for n in p) for p in roller), found
