"""cell.sim.platform_model: the platform's MJCF from its geometry, its internal collisions and cone limits."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from cell.errors import ModelError
from cell.math import se3
from cell.robots import rss6 as P
from cell.robots.chains import chain_residual
from cell.sim import platform_model as PM
from cell.sim import workcell

#: Geometries other than the reference: longer rods, another pair of hexagons, a shorter crank.
OTHERS = {
    "L170": P.Geometry(L=0.170),
    "hexagons": P.Geometry(b=0.240, d=0.030, a=0.140, c=0.050),
    "r35_cones30": P.Geometry(r=0.035, cone_bottom=np.deg2rad(30.0), cone_top=np.deg2rad(35.0)),
}
#: The XML prints lengths to 10 nm and quaternions to 1e-8 (bracket axes to 1e-8).
PRINT_TOL = 1e-7


def test_reference_geometry_is_the_xml_model():
    xml = mujoco.MjModel.from_xml_path(str(P.MODEL_XML))
    gen = PM.model(P.REFERENCE)
    sizes = ("nq", "nv", "nu", "neq", "njnt", "nbody", "ngeom", "nsite", "ntendon", "npair", "nexclude", "nsensor")
    assert [getattr(gen, s) for s in sizes] == [getattr(xml, s) for s in sizes]
    for field in ("body_mass", "eq_data", "key_ctrl", "site_quat"):
        np.testing.assert_allclose(getattr(gen, field), getattr(xml, field), atol=1e-12, err_msg=field)
    np.testing.assert_allclose(gen.body_inertia, xml.body_inertia, rtol=1e-6, atol=1e-12)
    for field in (
        "body_pos",
        "body_quat",
        "geom_size",
        "geom_pos",
        "geom_quat",
        "site_pos",
        "jnt_range",
        "actuator_ctrlrange",
        "tendon_range",
        "key_qpos",
        "qpos0",
    ):
        np.testing.assert_allclose(getattr(gen, field), getattr(xml, field), atol=PRINT_TOL, err_msg=field)
    for kind in ("body", "geom", "site", "joint", "actuator", "tendon", "equality"):
        n = getattr(xml, {"joint": "njnt", "equality": "neq"}.get(kind, f"n{kind}"))
        names = [getattr(xml, kind)(i).name for i in range(n)]
        assert names == [getattr(gen, kind)(i).name for i in range(n)]


@pytest.fixture(scope="module", params=sorted(OTHERS))
def other(request: pytest.FixtureRequest) -> tuple[P.Geometry, mujoco.MjModel]:
    g = OTHERS[request.param]
    return g, PM.model(g)


def test_model_dimensions_are_the_geometry(other):
    g, model = other
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    for k in range(6):
        i = k + 1
        crank = model.body(f"crank{i}").id
        np.testing.assert_allclose(data.xpos[crank], g.base[k], atol=1e-12)
        axis = data.xmat[crank].reshape(3, 3) @ model.jnt_axis[model.joint(f"crank{i}").id]
        np.testing.assert_allclose(axis, g.crank_axes[k], atol=1e-12)
        tip = data.site_xpos[model.site(f"crank{i}_tip").id]
        np.testing.assert_allclose(tip, g.base[k] + g.r * g.crank_zeros[k], atol=1e-12)
        rod_tip = data.site_xpos[model.site(f"rod{i}_tip").id]
        assert np.linalg.norm(rod_tip - tip) == pytest.approx(g.L, abs=1e-12)
        assert np.linalg.norm(rod_tip - data.site_xpos[model.site(f"anchor{i}").id]) < 1e-12
        np.testing.assert_allclose(model.jnt_range[model.joint(f"crank{i}").id], g.crank_limits, atol=1e-15)
    np.testing.assert_allclose(P.top_pose(model, data), g.home, atol=1e-12)
    assert chain_residual(model, data) < 1e-12
    # The same sections at other lengths: a crank arm weighs 2.5 kg/m, a rod tube 0.5 kg/m.
    arm = model.geom("crank1_arm").id
    rod = model.geom("rod1_tube").id
    assert model.geom_size[arm, 1] == pytest.approx(g.r / 2)  # a capsule's half-length
    assert model.body_mass[model.body("rod1").id] == pytest.approx(0.5 * g.L + 0.04)
    assert model.geom_size[rod, 1] == pytest.approx(g.L / 2)


def test_set_configuration_closes_the_loops_of_another_geometry(other):
    g, model = other
    data = mujoco.MjData(model)
    rng = np.random.default_rng(21)
    xyz = rng.uniform(-0.02, 0.02, (300, 3)) + [0, 0, g.home_height]
    T = se3.from_xyz_rpy(xyz, np.deg2rad(rng.uniform(-6, 6, (300, 3))))
    T = T[P.ik(T, g).pose_valid][:8]
    assert len(T) == 8
    for target in T:
        P.set_configuration(model, data, target, g)
        assert chain_residual(model, data) < 1e-9
        np.testing.assert_allclose(P.top_pose(model, data), target, atol=1e-9)


def test_a_home_off_the_crank_zero_is_refused():
    tilted = P.Geometry(home_height=P.REFERENCE.home_height - 0.01)
    with pytest.raises(ModelError, match="θ = 0"):
        PM.spec(tilted)


def _workspace(g: P.Geometry, n: int, seed: int) -> tuple[np.ndarray, P.PlatformIK]:
    """Poses over and past the workspace (±50 mm, ±25°) where every leg reaches: (M, 4, 4) and their IK."""
    rng = np.random.default_rng(seed)
    xyz = rng.uniform(-1, 1, (n, 3)) * [0.05, 0.055, 0.07] + [0, 0, g.home_height]
    T = se3.from_xyz_rpy(xyz, np.deg2rad(rng.uniform(-25, 25, (n, 3))))
    sol = P.ik(T, g)
    reach = np.isfinite(sol.theta).all(axis=1)
    return T[reach], P.ik(T[reach], g)


@pytest.mark.parametrize("name", ["reference", "r35_cones30"])
def test_cone_tendons_are_the_iks_cone_limits(name):
    """A leg's cone tendons pass their limit exactly where the IK says a ball joint is past its cone."""
    g = P.REFERENCE if name == "reference" else OTHERS[name]
    model = PM.model(g)
    data = mujoco.MjData(model)
    T, sol = _workspace(g, 20000, seed=31)
    lo, hi = model.tendon_range.T
    compared = cone = 0
    for target, theta, reason in zip(T, sol.theta, sol.reason, strict=True):
        P.set_configuration(model, data, target, g, theta=theta)
        past = ((data.ten_length < lo) | (data.ten_length > hi)).reshape(6, 2).any(axis=1)
        known = (reason == P.IKReason.OK) | (reason == P.IKReason.BALL_JOINT_CONE)  # cone state known
        np.testing.assert_array_equal(past[known], reason[known] == P.IKReason.BALL_JOINT_CONE)
        compared += int(known.sum())
        cone += int((reason == P.IKReason.BALL_JOINT_CONE).sum())
        limits = data.efc_type == mujoco.mjtConstraint.mjCNSTR_LIMIT_TENDON
        assert limits.sum() == int(((data.ten_length < lo) | (data.ten_length > hi)).sum())  # a limit row each
    assert compared > 1000 and cone > 40  # both sides of the limit were tried


def test_cone_tendon_lengths_are_functions_of_the_angles_only():
    """Spinning a rod about its own axis changes no tendon length (a ball range would count the spin)."""
    model = PM.model()
    data = mujoco.MjData(model)
    target = P.paper_compensation_pose()
    P.set_configuration(model, data, target)
    before = data.ten_length.copy()
    adr = model.jnt_qposadr[model.joint("rod3").id]
    spin = np.empty(4)
    mujoco.mju_axisAngle2Quat(spin, [0.0, 0.0, 1.0], 0.7)  # about the rod's own z
    q = np.empty(4)
    mujoco.mju_mulQuat(q, data.qpos[adr : adr + 4].copy(), spin)
    data.qpos[adr : adr + 4] = q
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.ten_length, before, atol=1e-12)


def test_no_internal_contact_over_the_valid_workspace():
    model = PM.model()
    data = mujoco.MjData(model)
    T, sol = _workspace(P.REFERENCE, 8000, seed=32)
    valid = sol.pose_valid
    assert valid.sum() > 150
    for target, theta in zip(T[valid], sol.theta[valid], strict=True):
        P.set_configuration(model, data, target, theta=theta)
        assert data.ncon == 0


def _segment_distance(p1, q1, p2, q2) -> float:
    """Closest distance between segments p1q1 and p2q2 [m]: the distance from a point of p1q1 to p2q2 is
    convex along p1q1, so a bounded scalar minimisation finds its minimum."""
    d2 = q2 - p2

    def to_second(s: float) -> float:
        a = p1 + (q1 - p1) * s
        t = np.clip(np.dot(a - p2, d2) / np.dot(d2, d2), 0.0, 1.0)
        return float(np.linalg.norm(a - p2 - t * d2))

    return float(minimize_scalar(to_second, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-10}).fun)


def _capsule(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> tuple[np.ndarray, np.ndarray, float]:
    g = model.geom(name).id
    axis = data.geom_xmat[g].reshape(3, 3)[:, 2] * model.geom_size[g, 1]
    return data.geom_xpos[g] - axis, data.geom_xpos[g] + axis, float(model.geom_size[g, 0])


def test_rod_contacts_are_capsule_overlaps():
    """Swinging rod 1 about its ball: a rod-rod or rod-crank contact exists exactly where the capsules overlap."""
    model = PM.model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(33)
    adr = model.jnt_qposadr[model.joint("rod1").id]
    others = [f"rod{j}_collision" for j in range(2, 7)] + [f"crank{j}_collision" for j in range(2, 7)]
    hits = 0
    for _ in range(80):
        mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
        data.qpos[adr : adr + 4] = rng.normal(size=4)
        data.qpos[adr : adr + 4] /= np.linalg.norm(data.qpos[adr : adr + 4])
        mujoco.mj_forward(model, data)
        touching = {
            frozenset((model.geom(int(c.geom[0])).name, model.geom(int(c.geom[1])).name))
            for c in data.contact[: data.ncon]
        }
        p1, q1, r1 = _capsule(model, data, "rod1_collision")
        for name in others:
            p2, q2, r2 = _capsule(model, data, name)
            gap = _segment_distance(p1, q1, p2, q2) - r1 - r2
            if abs(gap) < 1e-6:
                continue  # too close to call
            assert (frozenset(("rod1_collision", name)) in touching) == (gap < 0), (name, gap)
            hits += gap < 0
    assert hits >= 3, hits


def test_the_cell_composes_the_scenarios_geometry():
    g = OTHERS["L170"]
    cell = workcell.compile_cell(workcell.CellConfig(geometry=g))
    ref = workcell.compile_cell(workcell.CellConfig())
    assert cell.model.nq == ref.model.nq and cell.model.ntendon == ref.model.ntendon
    rise = g.home_height - P.REFERENCE.home_height
    np.testing.assert_allclose(cell.chain.world_T_platform, ref.chain.world_T_platform)
    data, data_ref = mujoco.MjData(cell.model), mujoco.MjData(ref.model)
    for m, d in ((cell.model, data), (ref.model, data_ref)):
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        mujoco.mj_forward(m, d)
    mandrel = cell.model.site("platform/stage/mandrel").id
    delta = data.site_xpos[mandrel] - data_ref.site_xpos[mandrel]
    np.testing.assert_allclose(delta, [0.0, 0.0, rise], atol=1e-12)
    assert chain_residual(cell.model, data) < 1e-9
