"""Collision geometry of the cell: the VP6242's wrist housing collides, and a mesh mandrel's convex pieces
get the mandrel's contact bits."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from cell import mandrels
from cell.robots import vp6242
from cell.sim import checks
from cell.sim.workcell import ARM_XML, CellConfig, compile_cell

PANEL = Path(__file__).parents[3] / "scenarios" / "meshes" / "curved_panel.stl"


def _arm_with_probe(point: np.ndarray, radius: float) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The arm alone at `vp6242.HOME` with a free sphere at ``point`` (world = arm base) [m]."""
    spec = mujoco.MjSpec.from_file(str(ARM_XML))
    probe = spec.worldbody.add_body(name="probe", pos=point)
    probe.add_freejoint()
    probe.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[:6] = vp6242.HOME
    mujoco.mj_forward(model, data)
    return model, data


def test_the_wrist_housing_is_the_visual_cylinder_massless_with_the_arms_contact_bits() -> None:
    model = mujoco.MjModel.from_xml_path(str(ARM_XML))
    vis, col, link5 = model.geom("link5b_visual"), model.geom("link5b_collision"), model.geom("link5_collision")
    assert col.type[0] == vis.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
    np.testing.assert_array_equal(col.size, vis.size)
    np.testing.assert_array_equal(col.pos, vis.pos)
    np.testing.assert_array_equal(col.quat, vis.quat)
    assert (col.contype[0], col.conaffinity[0], col.group[0]) == (link5.contype[0], link5.conaffinity[0], 3)
    assert col.bodyid[0] == link5.bodyid[0]
    # The README's link masses stand: the new geom carries none.
    assert model.body_mass[col.bodyid[0]] == pytest.approx(0.6)


def test_a_sphere_at_the_wrist_housing_touches_it_and_only_it() -> None:
    model, data = _arm_with_probe(np.zeros(3), 0.001)
    gid = model.geom("link5b_collision").id
    # A point on the housing's axis 45 mm from the J5 axis: clear of the J5 capsule (30 mm) and of the
    # flange (54 mm on), inside the housing (0 to 62 mm).
    frame = data.body("link5")
    mid = frame.xpos + frame.xmat.reshape(3, 3) @ np.array([0.0, 0.0, 0.045])
    model, data = _arm_with_probe(mid, 0.002)
    found = {frozenset((a, b)) for a, b, _ in checks.collisions(model, data)}
    assert found == {frozenset(("link5b_collision", "probe"))}
    # 2 mm beyond the housing's radius (26 mm) across its axis: free.
    side = data.geom_xmat[gid].reshape(3, 3)[:, 0]
    model, data = _arm_with_probe(mid + (0.026 + 0.004) * side, 0.002)
    assert checks.collisions(model, data) == []


def test_a_mesh_mandrels_pieces_collide_as_the_mandrel(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv(mandrels.convex.CACHE_ENV, str(tmp_path))
    mesh = mandrels.MeshMandrel(str(PANEL))
    cell = compile_cell(CellConfig(mandrel=mesh))
    model = cell.model
    body = model.body("platform/stage/mandrel").id
    pieces = [i for i in range(model.ngeom) if model.geom_bodyid[i] == body and model.geom_group[i] == 3]
    assert len(pieces) == len(mesh.convex_pieces)
    # The contact bits an analytic mandrel's collision geom gets in the cell.
    plate = compile_cell(CellConfig(mandrel=mandrels.Plate())).model.geom("platform/stage/plate_collision")
    bits = (plate.contype[0], plate.conaffinity[0])
    assert bits != (0, 0)
    assert all((model.geom_contype[i], model.geom_conaffinity[i]) == bits for i in pieces)
    visual = model.geom("platform/stage/mesh_visual")
    assert (visual.contype[0], visual.conaffinity[0], visual.group[0]) == (0, 0, 2)
