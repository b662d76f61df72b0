"""Perturbed cells: each edit changes the compiled model by exactly the drawn amount and nothing else, the
draws are reproducible and inside their bounds, and zero bounds give the nominal model byte for byte."""

from __future__ import annotations

import dataclasses
import os
import tempfile

import mujoco
import numpy as np
import pytest

from cell import mandrels
from cell.sim import perturb
from cell.sim.perturb import Bounds, Sampling
from cell.sim.workcell import CellConfig, compose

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
    roller = nominal.geom("arm/head/roller_collision").id
    np.testing.assert_allclose(flange.T @ (dp.geom_xpos[roller] - dn.geom_xpos[roller]), d.tool_offset, atol=1e-12)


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
