"""Perturbed cells: each edit changes the compiled model by exactly the drawn amount and nothing else, the
draws are reproducible and inside their bounds, zero bounds give the nominal model byte for byte, and the
controller (the runner's feed-forward) does not know the perturbation."""

from __future__ import annotations

import dataclasses
import os
import tempfile

import mujoco
import numpy as np
import pytest

from cell import mandrels
from cell.planning.program import Program
from cell.robots import vp6242
from cell.sim import perturb, runner
from cell.sim.perturb import Bounds, Sampling
from cell.sim.workcell import CellConfig, compile_cell, compose

CONFIG = CellConfig(mandrel=mandrels.Plate())


@pytest.fixture(scope="module")
def nominal() -> mujoco.MjModel:
    return compose(CONFIG)[1]


def model_bytes(model: mujoco.MjModel) -> bytes:
    fd, path = tempfile.mkstemp(suffix=".mjb")
    os.close(fd)
    try:
        mujoco.mj_saveModel(model, path)
        with open(path, "rb") as fh:
            return fh.read()
    finally:
        os.remove(path)


def at_home(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return data


def test_zero_bounds_give_the_nominal_model_byte_for_byte(nominal):
    zero = perturb.draw(nominal, Bounds(mass=0.0, gain=0.0, friction=1.0, tool_offset=0.0), seed=3, index=1)
    assert set(zero.mass.values()) == set(zero.kp.values()) == set(zero.friction.values()) == {1.0}
    assert model_bytes(perturb.plant(CONFIG, zero)) == model_bytes(nominal)


def test_the_same_seed_gives_the_same_models_and_another_seed_others(nominal):
    a, b = (perturb.draw(nominal, Bounds(), seed=7, index=2) for _ in range(2))
    assert a.as_dict() == b.as_dict()
    assert model_bytes(perturb.plant(CONFIG, a)) == model_bytes(perturb.plant(CONFIG, b))
    for other in (perturb.draw(nominal, Bounds(), seed=8, index=2), perturb.draw(nominal, Bounds(), seed=7, index=3)):
        assert other.mass != a.mass and other.kp != a.kp and not np.allclose(other.tool_offset, a.tool_offset)


def test_each_perturbation_changes_the_compiled_model_by_the_drawn_amount(nominal):
    d = perturb.draw(nominal, Bounds(), seed=0, index=1)
    p = perturb.plant(CONFIG, d)
    assert d.mass and d.kp and d.friction
    for name, f in d.mass.items():
        b = nominal.body(name).id
        assert p.body_mass[b] == pytest.approx(f * nominal.body_mass[b], rel=1e-12)
        np.testing.assert_allclose(p.body_inertia[b], f * nominal.body_inertia[b], rtol=1e-12)
        np.testing.assert_allclose(p.body_ipos[b], nominal.body_ipos[b], atol=1e-15)
        # The controller compensates the weight it was given, not the real one.
        assert p.body_gravcomp[b] * p.body_mass[b] == pytest.approx(nominal.body_gravcomp[b] * nominal.body_mass[b])
    for name in d.kp:
        a = nominal.actuator(name).id
        kp, kv = nominal.actuator_gainprm[a, 0], -nominal.actuator_biasprm[a, 2]
        assert kv > 0
        assert p.actuator_gainprm[a, 0] == pytest.approx(d.kp[name] * kp, rel=1e-12)
        assert -p.actuator_biasprm[a, 1] == pytest.approx(d.kp[name] * kp, rel=1e-12)
        assert -p.actuator_biasprm[a, 2] == pytest.approx(d.kv[name] * kv, rel=1e-12)
    for name, f in d.friction.items():
        j = nominal.joint(name).id
        dof = nominal.jnt_dofadr[j]
        assert p.dof_frictionloss[dof] == pytest.approx(f * nominal.dof_frictionloss[dof], rel=1e-12)
    # The tool: the head (roller and tool site with it) shifted by the offset in the flange frame.
    assert np.linalg.norm(d.tool_offset) == pytest.approx(1e-4, rel=1e-12)
    dn, dp = at_home(nominal), at_home(p)
    flange = dn.xmat[nominal.body("arm/link6").id].reshape(3, 3)
    for site in ("arm/head/tool",):
        shift = dp.site(site).xpos - dn.site(site).xpos
        np.testing.assert_allclose(flange.T @ shift, d.tool_offset, atol=1e-12)
    for g in (nominal.geom(f"arm/head/roller_seg{i}").id for i in (0, 3)):  # the roller's end segments
        np.testing.assert_allclose(flange.T @ (dp.geom_xpos[g] - dn.geom_xpos[g]), d.tool_offset, atol=1e-12)


def test_nothing_else_changes(nominal):
    d = perturb.draw(nominal, Bounds(), seed=0, index=1)
    p = perturb.plant(CONFIG, d)
    head = nominal.body(perturb.HEAD_BODY).id
    others = np.arange(nominal.nbody) != head
    np.testing.assert_array_equal(p.body_pos[others], nominal.body_pos[others])
    for field in ("qpos0", "jnt_range", "dof_damping", "dof_armature", "geom_size", "actuator_forcerange", "eq_data"):
        np.testing.assert_array_equal(getattr(p, field), getattr(nominal, field), err_msg=field)
    untouched = [b for b in range(nominal.nbody) if nominal.body(b).name not in d.mass]
    np.testing.assert_array_equal(p.body_mass[untouched], nominal.body_mass[untouched])


@pytest.mark.parametrize("sampling", list(Sampling))
def test_draws_stay_inside_their_bounds_and_corners_sit_on_them(nominal, sampling):
    bounds = Bounds(mass=0.1, gain=0.2, friction=2.0, tool_offset=2e-4, sampling=sampling)
    draws = [perturb.draw(nominal, bounds, seed=0, index=i) for i in range(1, 21)]
    mass = np.array([list(d.mass.values()) for d in draws])
    gains = np.array([list(d.kp.values()) + list(d.kv.values()) for d in draws])
    friction = np.array([list(d.friction.values()) for d in draws])
    offsets = np.linalg.norm([d.tool_offset for d in draws], axis=1)
    np.testing.assert_allclose(offsets, 2e-4, rtol=1e-12)
    if sampling is Sampling.CORNERS:
        np.testing.assert_allclose(np.abs(mass - 1.0), 0.1, rtol=1e-12)
        np.testing.assert_allclose(np.abs(gains - 1.0), 0.2, rtol=1e-12)
        assert set(np.round(friction.ravel(), 12)) == {1.0, 2.0}
    else:
        assert np.all(np.abs(mass - 1.0) <= 0.1) and np.all(np.abs(gains - 1.0) <= 0.2)
        assert np.all((friction >= 1.0) & (friction <= 2.0))
        # Uniform: the draws spread over the interval, not on its ends.
        assert 0.02 < np.abs(mass - 1.0).mean() < 0.08
    # Both signs, and every body drawn on its own (no two models alike).
    assert (mass < 1).any() and (mass > 1).any() and len({tuple(m) for m in mass}) == len(draws)


def test_what_is_perturbed(nominal):
    d = perturb.draw(nominal, Bounds(), seed=0, index=1)
    # Every moving body with mass (the mandrel too), every position servo, every joint with friction.
    assert {"arm/link1", "arm/link6", "arm/head/head", "platform/platform", "platform/rod3"} <= set(d.mass)
    assert "arm/base" not in d.mass and "world" not in d.mass
    assert "platform/stage/mandrel" in d.mass
    assert len(d.kp) == len(d.kv) == 13
    assert set(d.friction) == {f"arm/joint{i}" for i in range(1, 7)}


def test_a_draw_naming_a_missing_element_is_a_model_error(nominal):
    d = perturb.draw(nominal, Bounds(), seed=0, index=1)
    bad = dataclasses.replace(d, friction={"arm/joint9": 2.0})
    with pytest.raises(perturb.ModelError, match="cannot perturb"):
        perturb.plant(CONFIG, bad)


# --- the controller does not know the perturbation ---------------------------------------------------------
def spin_program(cell, omega: float = 1.0, seconds: float = 1.5, dt: float = 0.005) -> Program:
    """The cell held at home while the stage speeds up smoothly to `omega` [rad/s] over 0.5 s and holds it."""
    t = np.arange(round(seconds / dt) + 1) * dt
    ramp = np.clip(t / 0.5, 0.0, 1.0)
    qd_stage = omega * ramp**2 * (3 - 2 * ramp)  # smoothstep: no jump in acceleration at the ends
    q_stage = np.concatenate([[0.0], np.cumsum(0.5 * (qd_stage[1:] + qd_stage[:-1]) * dt)])
    k = len(t)
    q = np.tile(np.r_[vp6242.HOME, cell.config.geometry.home_theta, 0.0], (k, 1))
    q[:, 12] = q_stage
    qd = np.zeros((k, 13))
    qd[:, 12] = qd_stage
    eye = np.broadcast_to(np.eye(4), (k, 4, 4)).copy()
    top = np.broadcast_to(cell.config.geometry.home, (k, 4, 4)).copy()
    return Program(t, q, qd, eye, top, np.zeros(k, bool), np.full(k, -1), (), (), True)


@pytest.fixture(scope="module")
def cell():
    return compile_cell(CONFIG)


def lag(log, joint: int) -> np.ndarray:
    """Actual minus target of one joint over the last 0.5 s [rad]."""
    steady = log.t > log.t[-1] - 0.5
    return (log.q_actual - log.q_target)[steady, joint]


def test_a_servo_damping_the_controller_does_not_know_lags_by_dkv_omega_over_kp(cell):
    """At a constant stage speed ω the servo force kp (ctrl - q) - kv' q̇ balances with the target fed
    forward by the nominal kv: the stage lags by (kv' - kv) ω / kp more than on the nominal plant. A
    controller that knew kv' (the plant as its own cell) would not lag."""
    program = spin_program(cell)
    settings = runner.SimSettings(settle=0.0)
    name = "platform/stage/stage"
    a = cell.model.actuator(name).id
    kp, kv = cell.model.actuator_gainprm[a, 0], -cell.model.actuator_biasprm[a, 2]
    draw = perturb.Draw(1, {}, {name: 1.0}, {name: 1.2}, {}, np.zeros(3))
    plant = perturb.plant(CONFIG, draw)
    nominal = lag(runner.run(cell, program, settings), 12)
    unknown = lag(runner.run(cell, program, settings, plant=plant), 12)
    known = lag(runner.run(dataclasses.replace(cell, model=plant), program, settings), 12)
    expected = -(1.2 - 1.0) * kv * 1.0 / kp
    assert abs(expected) > 1e-3
    np.testing.assert_allclose(unknown - nominal, expected, rtol=0.02)
    np.testing.assert_allclose(known - nominal, 0.0, atol=0.02 * abs(expected))


def test_a_heavier_arm_the_controller_does_not_know_sags_by_its_extra_weight_over_kp(cell):
    """Arm links 10 % heavier, the gravity compensation still the nominal weight: at rest each joint gives
    way by the extra gravity torque over its stiffness, 0.1 · (nominal compensation torque) / kp."""
    program = spin_program(cell, omega=0.0)
    links = {f"arm/link{i}": 1.1 for i in range(1, 7)} | {"arm/head/head": 1.1}
    plant = perturb.plant(CONFIG, perturb.Draw(1, links, {}, {}, {}, np.zeros(3)))
    settings = runner.SimSettings(settle=0.0)
    nominal = runner.run(cell, program, settings)
    heavy = runner.run(cell, program, settings, plant=plant)
    data = mujoco.MjData(cell.model)
    data.qpos[:] = nominal.qpos[-1]
    mujoco.mj_forward(cell.model, data)
    acts = cell.actuators[:6]
    kp = cell.model.actuator_gainprm[acts, 0]
    dofs = cell.model.jnt_dofadr[cell.model.actuator_trnid[acts, 0]]
    expected = -0.1 * data.qfrc_gravcomp[dofs] / kp
    sag = heavy.q_actual[-1, :6] - nominal.q_actual[-1, :6]
    assert np.abs(expected).max() > 1e-4
    np.testing.assert_allclose(sag, expected, rtol=0.03, atol=1e-6)
