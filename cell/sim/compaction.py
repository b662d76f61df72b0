"""Compaction force control: the arm presses the roller on the part with a set force.

Three pieces, used by the runner and the pipeline:

- `with_presses`: the program gets a hold of `ramp` seconds at the start and the end of every course, in
  which the arm stands still on the surface while the set force ramps up (approach) or down (lift-off),
  so the roller never lands or leaves with an impact.
- `ArmLoad` / `arm_load`: for every control step, the arm's joint direction that moves the tool along
  z_tool (J⁻¹ [z; 0]) and the joints' static load per newton at the roller (Jᵀ z).
- `ForceLaw`: a PI law on the sensed total segment force. The arm's joint target is offset by the load
  feed-forward F a / kp (the servos' static deflection under the force, on every joint) and by the
  roller compression F / k plus the PI correction along the tool normal.
- `capacity`: the largest normal force the arm can exert at the roller in each pose with its joint force
  ranges, τ = g(q) + F Jᵀ z within ±τ_max, and the margin over the set force.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from cell.math import se3
from cell.planning.program import Program
from cell.robots import rss6, vp6242
from cell.sim.roller import TRAVEL, Roller

if TYPE_CHECKING:  # annotations only: the composer imports the roller, not this module
    from cell.mandrels import Mandrel
    from cell.sim.workcell import Workcell


@dataclass(frozen=True)
class ForceSettings:
    """Compaction settings (scenario `[process]`).

    Attributes:
        force: Set compaction force [N]; 0 switches force control off (the roller then only touches).
        ramp: Duration of the approach and lift-off force ramps [s].
        gain: Proportional gain as a fraction of the roller stiffness's inverse [-].
        integral_time: Integral time of the PI law [s].
        max_rate: Fastest change of the PI correction [m/s]: a one-step spike of the sensed force (a
            contact point jumping on the part) must not kick the arm.
    """

    force: float = 50.0
    ramp: float = 0.15
    gain: float = 0.5
    integral_time: float = 0.05
    max_rate: float = 0.02


def _smoothstep(x: np.ndarray) -> np.ndarray:
    return x * x * (3.0 - 2.0 * x)


def with_presses(program: Program, ramp: float) -> tuple[Program, np.ndarray]:
    """The program with a still hold of 3 `ramp` [s] before and `ramp` after every course, and the press level.

    Returns:
        The new program (uniformly resampled times) and the press level s in [0, 1] per sample, (K',):
        0 in the air, ramping up in the hold before a course (then 1 for two ramps), 1 while laying,
        ramping down after it.
    """
    k = len(program.t)
    if k < 2 or ramp <= 0.0:
        return program, program.layup.astype(float)
    dt = float(program.t[1] - program.t[0])
    n = max(1, int(np.ceil(ramp / dt)))
    # After the ramp up, the arm stays still at the full force for two ramps more: the segments, the force
    # law and the arm's servos settle before the part starts to move under the roller (a shorter wait
    # left 0.1 mm across the course at the start of the bowl's first dome course, decaying over 0.2 s).
    m = 2 * n
    up = _smoothstep(np.arange(1, n + 1) / (n + 1))
    lay = program.layup
    starts = np.flatnonzero(lay & ~np.r_[False, lay[:-1]])
    ends = np.flatnonzero(lay & ~np.r_[lay[1:], False])
    index: list[int] = []
    level: list[float] = []
    hold: list[bool] = []
    cursor = 0
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        index += list(range(cursor, a)) + [a] * (n + m)
        level += [0.0] * (a - cursor) + list(up) + [1.0] * m
        hold += [False] * (a - cursor) + [True] * (n + m)
        index += list(range(a, b + 1)) + [b] * n
        level += [1.0] * (b + 1 - a) + list(up[::-1])
        hold += [False] * (b + 1 - a) + [True] * n
        cursor = b + 1
    index += list(range(cursor, k))
    level += [0.0] * (k - cursor)
    hold += [False] * (k - cursor)
    idx = np.array(index)
    held = np.array(hold)
    qd = program.qd[idx].copy()
    qd[held] = 0.0
    out = dataclasses.replace(
        program,
        t=program.t[0] + dt * np.arange(len(idx)),
        q=program.q[idx],
        qd=qd,
        rel=program.rel[idx],
        top=program.top[idx],
        layup=np.where(held, False, program.layup[idx]),
        course=program.course[idx],
    )
    return out, np.array(level)


@dataclass(frozen=True)
class ArmLoad:
    """The arm's Jacobian terms along the tool normal, per control step.

    Attributes:
        direction: Joint motion per metre of tool motion along z_tool, J⁻¹ [z; 0], (K, 6) [rad/m].
        load: Joint torque per newton pushed along z_tool at the roller, Jᵀ z, (K, 6) [N m/N].
        gravity: Gravity torques the arm's actuators hold (head and roller included), (K, 6) [N m].
        jacobian: The tool site's Jacobian in the world, rows (v, ω), (K, 6, 6).
        rotation: The tool site's orientation in the world, (K, 3, 3).
        position: The tool site's position in the world, (K, 3) [m].
    """

    direction: np.ndarray
    load: np.ndarray
    gravity: np.ndarray
    jacobian: np.ndarray
    rotation: np.ndarray
    position: np.ndarray

    def torques(self, wrench_tool: np.ndarray) -> np.ndarray:
        """Joint torques that balance a wrench on the tool, (K, 6) [N m].

        Args:
            wrench_tool: Force and moment the part exerts on the roller, about the tool site, in the tool
                frame, (K, 6) [N, N m].
        """
        f = np.einsum("kij,kj->ki", self.rotation, wrench_tool[:, :3])
        m = np.einsum("kij,kj->ki", self.rotation, wrench_tool[:, 3:])
        return -np.einsum("kji,kj->ki", self.jacobian, np.hstack([f, m]))


def arm_load(cell: Workcell, q_arm: np.ndarray, site: str = "arm/head/tool") -> ArmLoad:
    """`ArmLoad` of the arm at joint states `q_arm`, (K, 6) [rad], from the compiled cell's model."""
    model = cell.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    sid = model.site(site).id
    qadr = cell.arm_qpos
    dofs = model.jnt_dofadr[model.actuator_trnid[cell.actuators[:6], 0]]
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    k = len(q_arm)
    direction, load, gravity = np.zeros((k, 6)), np.zeros((k, 6)), np.zeros((k, 6))
    jacobian, rotation, position = np.zeros((k, 6, 6)), np.zeros((k, 3, 3)), np.zeros((k, 3))
    for i in range(k):
        data.qpos[qadr] = q_arm[i]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jacp, jacr, sid)
        rotation[i] = data.site_xmat[sid].reshape(3, 3)
        position[i] = data.site_xpos[sid]
        z = rotation[i][:, 2]
        jac = jacobian[i] = np.vstack([jacp[:, dofs], jacr[:, dofs]])
        direction[i] = np.linalg.solve(jac, np.r_[z, 0.0, 0.0, 0.0])
        load[i] = jac[:3].T @ z
        mujoco.mj_rne(model, data, 0, data.qfrc_bias)  # zero velocity: gravity only
        gravity[i] = data.qfrc_bias[dofs]
    return ArmLoad(direction, load, gravity, jacobian, rotation, position)


def platform_torques(
    cell: Workcell, theta: np.ndarray, top: np.ndarray, load: ArmLoad, wrench_tool: np.ndarray
) -> np.ndarray:
    """Crank torques that balance the roller's force on the mandrel, (K, 6) [N m].

    The part pushes the roller with `wrench_tool`'s force, so the roller pushes the mandrel back with its
    opposite at the tool site. By virtual work with the twist map υ = A⁻¹ B θ̇ (paper Eq. 25), as for the
    platform's gravity feed-forward (`cell.sim.runner.platform_gravity_torques`).

    Args:
        cell: The compiled `Workcell`.
        theta: Crank angles, (K, 6) [rad].
        top: Platform top poses in the platform base frame, (K, 4, 4).
        load: The arm's `ArmLoad` at the same steps (tool site pose in the world).
        wrench_tool: The part's wrench on the roller in the tool frame, (K, 6).
    """
    base = cell.chain.world_T_platform
    on_mandrel = -np.einsum("kij,kj->ki", load.rotation, wrench_tool[:, :3]) @ base[:3, :3]  # base frame
    point = (load.position - base[:3, 3]) @ base[:3, :3]
    wrench = np.hstack([on_mandrel, np.cross(point - top[:, :3, 3], on_mandrel)])
    jac = rss6.jacobians(top, theta, cell.config.geometry)
    return -np.einsum("kji,kj->ki", np.linalg.solve(jac.A, jac.B), wrench)


def stage_torques(cell: Workcell, top: np.ndarray, load: ArmLoad, wrench_tool: np.ndarray) -> np.ndarray:
    """Stage torques that balance the roller's push on the mandrel, (K,) [N m].

    The roller pushes the mandrel with the opposite of the part's wrench on it, at the tool site. Off a
    plane normal to the stage axis (a curved part's tilted normal, a course beside the axis) that push
    turns the stage about its axis; its servo alone would give way by τ / kp (a 50 N push on the curved
    panel's outer courses turned it 2 mrad, 0.17 mm at the roller).

    Args:
        cell: The compiled `Workcell`.
        top: Platform top poses in the platform base frame, (K, 4, 4).
        load: The arm's `ArmLoad` at the same steps (tool site pose in the world).
        wrench_tool: The part's wrench on the roller in the tool frame, (K, 6).
    """
    model = cell.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_kinematics(model, data)
    joint = int(np.flatnonzero(model.jnt_qposadr == cell.stage_qpos)[0])  # the stage's hinge
    site = model.site("platform/top").id
    world_T_top = se3.from_rotation_translation(data.site_xmat[site].reshape(3, 3), data.site_xpos[site])
    top_T_world = se3.inverse(world_T_top)
    anchor = top_T_world[:3, :3] @ data.xanchor[joint] + top_T_world[:3, 3]  # in the top frame (fixed)
    axis = top_T_world[:3, :3] @ data.xaxis[joint]
    world = cell.chain.world_T_platform @ top  # the top in the world at each step
    anchor_w = np.einsum("kij,j->ki", world[:, :3, :3], anchor) + world[:, :3, 3]
    axis_w = np.einsum("kij,j->ki", world[:, :3, :3], axis)
    force = -np.einsum("kij,kj->ki", load.rotation, wrench_tool[:, :3])  # on the mandrel, world
    moment = -np.einsum("kij,kj->ki", load.rotation, wrench_tool[:, 3:])
    external = np.einsum("ki,ki->k", axis_w, np.cross(load.position - anchor_w, force) + moment)
    return -external


def segment_laid(tow_on: np.ndarray, roller: Roller) -> np.ndarray:
    """Which segments press a tow being laid, (K, n), from the tows' states (K, T) (`ToolPath.tow_on`).

    Tow k's centreline lies at e3 offset (k + 1/2 − T/2) w (`cell.layup.towlines.offsets`), and y_tool is
    −e3 (`cell.planning.decompose.tool_in_mandrel`): the segment whose centre lies on tow k's width
    presses it (one segment per tow: segment i presses tow T − 1 − i).
    """
    tows = tow_on.shape[-1]
    w = roller.width / tows
    k = np.clip(np.floor(0.5 * tows - roller.centres() / w).astype(int), 0, tows - 1)
    return np.asarray(tow_on, bool)[..., k]


@dataclass(frozen=True)
class Expected:
    """The roller's contact expected from the plan, per pressing step.

    Attributes:
        depth: Press depth that gives every segment over the part its share of the set force on the
            planned surface, (K,) [m].
        wrench: The part's wrench on the roller per newton of set force, about the tool site in the tool
            frame, (K, 6) [N/N, N m/N].
        laid: Which segments press a tow being laid, (K, n): the force law and the segment checks count
            these (a segment whose tow is cut lays nothing).
        share: The fraction of the set force asked for on the laid segments, (K,): laid segments over all
            segments, so the compaction pressure per tow stays the set one when tows are cut.
    """

    depth: np.ndarray
    wrench: np.ndarray
    laid: np.ndarray
    share: np.ndarray


def expected_contact(
    mandrel: Mandrel, rel: np.ndarray, roller: Roller, force: float, laid: np.ndarray | None = None
) -> Expected:
    """The segments' expected heights, forces and normals on the planned surface.

    Args:
        mandrel: A `cell.mandrels` mandrel.
        rel: Planned tool poses in the mandrel frame, (K, 4, 4).
        roller: The segments.
        force: Set force [N].
        laid: (K, n) the segments whose tow is laid (`segment_laid`); None: those with at least half their
            width over the layup surface.
    """
    k, n = len(rel), roller.segments
    y = roller.centres()
    points = rel[:, None, :3, 3] + y[None, :, None] * rel[:, None, :3, 1]
    q = mandrel.query(points.reshape(-1, 3), patches=tuple(mandrel.layup_patches))
    normal = q.normal.reshape(k, n, 3)
    gap = points - q.point.reshape(k, n, 3)
    height = np.einsum("kni,kni->kn", gap, normal)  # of the undeflected segment above the surface [m]
    # The fraction of each segment's width over the layup surface, from 5 points across it.
    pitch = roller.width / n
    across = np.linspace(-0.4, 0.4, 5) * pitch
    fraction = np.zeros((k, n))
    for dy in across:
        pts = points + dy * rel[:, None, :3, 1]
        qq = mandrel.query(pts.reshape(-1, 3), patches=tuple(mandrel.layup_patches))
        g = pts - qq.point.reshape(k, n, 3)
        nn = qq.normal.reshape(k, n, 3)
        off = np.linalg.norm(g - np.einsum("kni,kni->kn", g, nn)[..., None] * nn, axis=-1)
        fraction += (off < 1e-4) / len(across)
    laid = fraction >= 0.5 if laid is None else np.asarray(laid, bool)
    # Where no tow is laid but the roller still presses (a hold before a tow is added), the segments over
    # the part carry the force instead.
    laid = np.where(laid.any(axis=1, keepdims=True), laid, fraction >= 0.5)
    share = laid.sum(axis=1) / n
    # A segment with any of its width over the part touches it, at the edge, with its whole spring force,
    # whether its tow is laid or cut: the press depth gives each one the set pressure, F / n.
    contact = fraction > 0.0
    width_share = fraction.sum(axis=1) / n
    # Depth d such that the sum of preload + k (d - h_i) over the touching segments is that force, within
    # the segments' travel.
    depth = np.full(k, roller.deflection(force))
    for _ in range(8):
        touching = contact & (depth[:, None] > height)
        count = np.maximum(touching.sum(axis=1), 1)
        depth = (width_share * force - count * roller.preload) / (count * roller.stiffness) + np.where(
            touching, height, 0.0
        ).sum(axis=1) / count
        depth = np.clip(depth, 0.0, 0.8 * TRAVEL)
    defl = np.where(touching, depth[:, None] - height, 0.0)
    seg_force = np.where(touching, roller.preload + roller.stiffness * defl, 0.0)
    # The part pushes each segment out of it, along its outward normal (−z_tool for a level roller), at the
    # segment's deflected contact point; force and moment about the tool site in the tool frame.
    n_tool = np.einsum("kji,knj->kni", rel[:, :3, :3], normal)
    f = seg_force[..., None] * n_tool
    arm = np.zeros((k, n, 3))
    arm[..., 1] = y
    arm[..., 2] = -defl  # the deflected segment's contact lies its deflection back along −z_tool
    wrench = np.hstack([f.sum(axis=1), np.cross(arm, f).sum(axis=1)]) / max(force, 1e-9)
    return Expected(depth=depth, wrench=wrench, laid=laid, share=share)


def press_joints(q_arm: np.ndarray, tool: np.ndarray, depth: float) -> np.ndarray:
    """Joint offsets that move the tool `depth` [m] along its own z (into the part), exactly, by IK.

    Args:
        q_arm: Arm joints, (K, 6) [rad].
        tool: Flange-to-tool transform, (4, 4).
        depth: Press depth [m], scalar or (K,).

    Returns:
        (K, 6) [rad]; the linear J⁻¹ [z; 0] d would be off by about d² / (2 × link length), 0.1 mm at 5 mm.
    """
    if len(q_arm) == 0:
        return np.zeros_like(q_arm)
    pose = vp6242.fk(q_arm, tool)
    pose[:, :3, 3] += np.broadcast_to(depth, len(q_arm))[:, None] * pose[:, :3, 2]
    sel = vp6242.solve(pose, q_arm, tool)
    return np.where(sel.valid[:, None], sel.q - q_arm, 0.0)


@dataclass(frozen=True)
class Capacity:
    """The arm's compaction force capacity over the pressing steps.

    Attributes:
        force_max: Largest normal force at the roller in each pose, (K,) [N] (negative: the arm cannot
            even hold itself there).
        joint: The joint that limits it in each pose, (K,) (0-based).
        margin: Smallest spare force, min(force_max − F) over the poses [N].
        worst: Index of the pose with the smallest spare force.
    """

    force_max: np.ndarray
    joint: np.ndarray
    margin: float
    worst: int


def capacity(load: ArmLoad, tau_max: np.ndarray, force: float | np.ndarray) -> Capacity:
    """Largest F with |g + F Jᵀ z| ≤ τ_max on every joint, per pose.

    Args:
        load: The arm's load terms, (K, 6) each.
        tau_max: Joint force limits, (6,) [N m].
        force: The force asked in each pose [N], scalar or (K,) (0 where the roller is in the air: the arm
            must still hold itself there).
    """
    a, g = load.load, load.gravity
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(a > 1e-12, (tau_max - g) / a, np.inf)
        down = np.where(a < -1e-12, (tau_max + g) / -a, np.inf)
    per_joint = np.minimum(up, down)
    # A joint whose gravity torque alone is over its limit cannot hold the pose at any force.
    per_joint = np.where(np.abs(g) > tau_max, -np.abs(g) + tau_max, per_joint)
    joint = np.argmin(per_joint, axis=1)
    fmax = per_joint[np.arange(len(a)), joint]
    if not len(fmax):
        return Capacity(fmax, joint, float("inf"), 0)
    spare = fmax - np.broadcast_to(force, fmax.shape)
    worst = int(np.argmin(spare))
    return Capacity(fmax, joint, float(spare[worst]), worst)


@dataclass
class ForceLaw:
    """PI force law along the tool normal (state: the integral), stepped once per control period.

    Attributes:
        settings: Set force and gains.
        roller: The segments (feed-forward: their deflection at the set force; gain: their spring rate).
        dt: Control period [s].
    """

    settings: ForceSettings
    roller: Roller
    dt: float
    integral: float = 0.0
    correction: float = 0.0

    def update(self, level: float, measured: float) -> tuple[float, float]:
        """The set force [N] and the PI correction of the press depth along z_tool [m], for press level
        `level` in [0, 1] and the sensed total force `measured` [N]."""
        if level <= 0.0:
            self.integral = self.correction = 0.0
            return 0.0, 0.0
        target = level * self.settings.force
        error = target - measured
        kp = self.settings.gain / self.roller.total_stiffness
        ti = self.settings.integral_time
        # Anti-windup: the correction stays within a quarter of the segments' travel either way, so a
        # roller off the part cannot drive the arm through it.
        limit = 0.25 * TRAVEL
        # Scalar clamps in plain floats: this runs every control step (numpy's clip costs ~5 us a call).
        wind = limit * ti / kp
        self.integral = min(max(self.integral + error * self.dt, -wind), wind)
        wanted = min(max(kp * (error + self.integral / ti), -limit), limit)
        step = self.settings.max_rate * self.dt
        self.correction += min(max(wanted - self.correction, -step), step)
        return target, self.correction
