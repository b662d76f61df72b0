"""The 3-D passive cobot in MuJoCo: the model against the kinematics, no-slip rolling, and the controllers."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from cell.cobot3dp import kinematics as kin
from cell.cobot3dp import sim
from cell.errors import PhysicsError

#: Stated bounds. Rolling: while the steering holds an axis k, the wheels slip less than this fraction of
#: the sphere's equator speed, and the sphere turns about k within AXIS_BOUND.
SLIP_BOUND = 1e-3
AXIS_BOUND = np.radians(0.1)
#: The wheels' rolling speed against the surface speed |ω × r_i| (paper Eq. 7), relative to |ω| R.
ROLLING_BOUND = 1e-2
#: Free mode: the handle's displacement over a push, against the push direction.
FREE_BOUND = np.radians(1.0)
#: Virtual wall: the deepest the handle may go into it.
PENETRATION_BOUND = 1e-3


@pytest.fixture(scope="module")
def cobot() -> sim.Cobot:
    return sim.load()


def _warnings(data: mujoco.MjData) -> int:
    return sum(data.warning[i].number for i in range(len(data.warning)))


def test_model_numbers_are_the_scripts(cobot: sim.Cobot) -> None:
    assert cobot.params == kin.CobotParams(l1=0.4, l2=0.25, p=2.0)
    assert cobot.model.nu == 3
    # Only the steering hinges are actuated: the device is passive.
    names = {cobot.model.joint(cobot.model.actuator_trnid[a, 0]).name for a in range(cobot.model.nu)}
    assert names == {"wheel1_steer", "wheel2_steer", "wheel3_steer"}
    assert cobot.model.joint("sphere").type == mujoco.mjtJoint.mjJNT_BALL


def test_home_is_at_rest_with_no_warnings(cobot: sim.Cobot) -> None:
    model, data = cobot.model, mujoco.MjData(cobot.model)
    mujoco.mj_resetDataKeyframe(model, data, model.keyframe("home").id)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(sim.handle_position(cobot, data), [0.25, 0.0, 0.4], atol=1e-12)
    for _ in range(1000):
        mujoco.mj_step(model, data)
    assert _warnings(data) == 0
    assert np.abs(data.qvel).max() < 1e-6
    contacts = sim.wheel_contacts(cobot, data)
    np.testing.assert_allclose(contacts.normal_force, 100.0, rtol=0.01)  # the preload springs


def test_model_handle_is_the_fk_and_the_loops_close(cobot: sim.Cobot) -> None:
    data = mujoco.MjData(cobot.model)
    rng = np.random.default_rng(0)
    theta = rng.uniform([-0.4, -0.3, -0.6], [0.4, 0.3, 0.6], size=(20, 3))
    for t in theta:
        sim.set_configuration(cobot, data, t, np.zeros(3))
        np.testing.assert_allclose(sim.handle_position(cobot, data), kin.fk(t[None])[0], atol=1e-12)
        eq = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        assert eq.sum() == 7 and np.abs(data.efc_pos[eq]).max() < 1e-12  # weld (6) and cable (1)
        np.testing.assert_allclose(
            data.xmat[cobot.sphere_body].reshape(3, 3), kin.sphere_rotation(t[None])[0], atol=1e-12
        )


def test_wheels_touch_at_the_contact_directions_on_their_steering_axes(cobot: sim.Cobot) -> None:
    model, data = cobot.model, mujoco.MjData(cobot.model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    centre = data.xpos[model.body("base").id]
    assert data.ncon == 3
    for c in range(data.ncon):
        con = data.contact[c]
        wheel = int(np.flatnonzero((cobot.wheel_geoms == con.geom1) | (cobot.wheel_geoms == con.geom2))[0])
        np.testing.assert_allclose(
            (con.pos - centre) / np.linalg.norm(con.pos - centre), kin.WHEEL_CONTACTS[wheel], atol=1e-9
        )
        fork = model.body(f"wheel{wheel + 1}_fork").id
        np.testing.assert_allclose(data.xmat[fork].reshape(3, 3) @ [0, 0, 1], -kin.WHEEL_CONTACTS[wheel], atol=1e-9)
        # At φ = 0 the steering frame is the module's WHEEL_FRAMES.
        np.testing.assert_allclose(
            data.xmat[model.body(f"wheel{wheel + 1}_mount").id].reshape(3, 3), kin.WHEEL_FRAMES[wheel], atol=1e-8
        )


def _rolling_cases() -> list[tuple[np.ndarray, np.ndarray]]:
    s = np.array([-80.0, -30.0, 0.0, 40.0, 90.0]) * 1e-3
    theta = kin.ik(kin.line([0.25, 0, 0.4], [1, 1, 1], s)).theta
    cases = list(zip(theta, kin.axis_for_direction(theta, [1, 1, 1]), strict=True))
    rng = np.random.default_rng(1)
    while len(cases) < 9:
        k = rng.normal(size=3)
        k /= np.linalg.norm(k)
        if np.linalg.norm(np.cross(k, kin.WHEEL_CONTACTS), axis=1).min() > 0.2:
            cases.append((np.zeros(3), k))
    return cases


@pytest.mark.parametrize(("theta", "k"), _rolling_cases())
def test_steered_wheels_roll_without_slip_about_the_commanded_axis(
    cobot: sim.Cobot, theta: np.ndarray, k: np.ndarray
) -> None:
    model, data = cobot.model, mujoco.MjData(cobot.model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    sim.set_configuration(cobot, data, theta, kin.steering_angles(k[None])[0])
    roll = [model.joint(f"wheel{i}_roll").dofadr[0] for i in (1, 2, 3)]
    rho = model.geom("wheel1").size[0]
    # The operator pushes the handle along the one direction the steering allows, steering held.
    force = 6.0 * kin.handle_direction(theta[None], k[None])[0]
    worst = np.zeros(3)
    for step in range(300):
        data.xfrc_applied[cobot.handle_body, :3] = force
        mujoco.mj_step(model, data)
        if step < 100:
            continue
        omega = sim.sphere_angular_velocity(cobot, data)
        equator = np.linalg.norm(omega) * cobot.sphere_radius
        contacts = sim.wheel_contacts(cobot, data)
        axis = np.arccos(min(1.0, abs(omega @ k) / np.linalg.norm(omega)))
        rolling = np.abs(np.abs(data.qvel[roll]) * rho - contacts.surface_speed).max() / equator
        worst = np.maximum(worst, [contacts.slip.max() / equator, axis, rolling])
    assert _warnings(data) == 0
    assert np.linalg.norm(sim.sphere_angular_velocity(cobot, data)) > 0.1  # it did turn
    assert worst[0] < SLIP_BOUND, worst
    assert worst[1] < AXIS_BOUND, np.degrees(worst[1])
    assert worst[2] < ROLLING_BOUND, worst


def test_sphere_turns_at_the_exact_jacobian_not_the_scripts(cobot: sim.Cobot) -> None:
    model, data = cobot.model, mujoco.MjData(cobot.model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    controller = sim.Controller(cobot)
    for _ in range(500):
        data.ctrl[:] = controller.update(data, sim.handle_force(cobot, data)).phi
        data.xfrc_applied[cobot.handle_body, :3] = 3.0
        mujoco.mj_step(model, data)
    theta, rates = sim.joint_angles(cobot, data), sim.joint_rates(cobot, data)
    omega = sim.sphere_angular_velocity(cobot, data)
    exact = kin.sphere_velocity_jacobian(theta[None])[0] @ rates
    script = kin.sphere_jacobian(theta[None])[0] @ rates
    assert np.linalg.norm(omega - exact) < 1e-3 * np.linalg.norm(omega)
    assert np.linalg.norm(omega - script) > 2e-2 * np.linalg.norm(omega)
    assert np.linalg.norm(sim.handle_position(cobot, data) - [0.25, 0.0, 0.4]) > 0.01  # the handle moved


def test_force_sensor_reads_the_operator_force(cobot: sim.Cobot) -> None:
    push = sim.Push(0.0, 1.0, (2.0, -4.0, 3.0))
    log = sim.simulate(cobot, (push,), 0.3, log_every=20)
    plateau = log.t > 0.15
    np.testing.assert_allclose(log.sensed[plateau], log.force[plateau], atol=0.05)


def _angle(v: np.ndarray, d: np.ndarray) -> np.ndarray:
    return np.arccos(np.clip(v @ d / np.linalg.norm(v, axis=-1), -1, 1))


def _free_push(cobot: sim.Cobot, direction: np.ndarray) -> tuple[float, float, float]:
    """Angle of the displacement over the push plateau, worst angle of the velocity on it, travel [m]."""
    push = sim.Push(0.0, 0.4, tuple(6.0 * direction))
    log = sim.simulate(cobot, (push,), 0.4, log_every=4)
    x = log.x[sim.plateau(log, (push,))]
    dx = x[-1] - x[0]
    return float(_angle(dx, direction)), float(_angle(np.diff(x, axis=0), direction).max()), float(np.linalg.norm(dx))


def _directions() -> list[np.ndarray]:
    fixed = [[1, 1, 1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
    rng = np.random.default_rng(2)
    out = [np.array(d, dtype=float) / np.linalg.norm(d) for d in fixed]
    out += [d / np.linalg.norm(d) for d in rng.normal(size=(3, 3))]
    return out


#: The directions the fast tier pushes along (the diagonal, straight down, a random one); the other seven
#: of `_directions` are pushed in tests/integration/test_cobot3dp_free_mode.py.
FAST = (0, 6, 7)


@pytest.mark.parametrize("direction", [_directions()[i] for i in FAST], ids=lambda d: np.array2string(d, precision=2))
def test_free_mode_moves_the_handle_along_the_push(cobot: sim.Cobot, direction: np.ndarray) -> None:
    error, worst_velocity, travel = _free_push(cobot, direction)
    assert travel > 5e-3
    assert error < FREE_BOUND, np.degrees(error)
    assert worst_velocity < FREE_BOUND, np.degrees(worst_velocity)


def test_non_finite_operator_force_raises_physics_error(
    cobot: sim.Cobot, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the working folder
    with pytest.raises(PhysicsError, match="mjWARN_BADQACC|not finite"):
        sim.simulate(cobot, (sim.Push(0.0, 1.0, (np.nan, 0.0, 0.0)),), 0.1)


def test_weak_preload_is_diagnosed_as_lost_contact(tmp_path) -> None:
    spec = mujoco.MjSpec.from_file(str(sim.SCENE))
    for i in (1, 2, 3):
        spec.joint(f"wheel{i}_preload").springref = -0.01  # springs pull the wheels off the sphere
    path = tmp_path / "weak.xml"
    path.write_text(spec.to_xml())
    with pytest.raises(PhysicsError, match="lost contact"):
        sim.simulate(sim.load(path), (), 0.2)
