"""The runner: MuJoCo steps the cell with its position actuators following the program's joint targets.

No qpos is written once the run starts. Each control step logs the targets and actual joints, both
end-effector poses and the tool-in-mandrel pose from the sensors, the chain residual and contacts. A MuJoCo
warning, a NaN or a chain residual over its bound stops the run with a `PhysicsError` that says what
happened, when, and where.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from cell import faults
from cell.errors import PhysicsError
from cell.math import se3
from cell.planning.program import Program
from cell.robots import chains, rss6
from cell.sim import checks, compaction
from cell.sim import roller as roller_model
from cell.sim.workcell import Workcell


@dataclass(frozen=True)
class SimSettings:
    """Runner settings.

    Attributes:
        max_chain_residual: Largest equality-constraint violation tolerated before the run stops [m].
        settle: Time held at the final target after the program ends [s].
    """

    max_chain_residual: float = 1e-4
    settle: float = 0.2


@dataclass(frozen=True)
class RunLog:
    """What the runner recorded, one row per control step (K rows).

    Attributes:
        t: (K,) [s]. q_target, q_actual: (K, 13) [rad] (arm, cranks, stage); q_target is the program's
            (an exported program's joint targets); the force law's press offsets are `q_press`.
        qpos: (K, nq) the whole simulated state's positions, for replay (`cell render`).
        tool_pos, tool_quat: tool site in the world, (K, 3) [m], (K, 4) scalar first.
        mandrel_pos, mandrel_quat: mandrel site in the world.
        rel_pos, rel_quat: tool site in the mandrel frame (MuJoCo reftype sensors).
        target_rel: (K, 4, 4) path target in the mandrel frame. layup: (K,) bool. course: (K,) int.
        chain_residual: (K,) [m].
        collisions: (geom1, geom2, first time [s], deepest distance [m]) of every pair that touched.
        warnings: MuJoCo warning counters at the end (all zero, or the run would have stopped).
        wall_time: [s]. steps: physics steps taken.
        tow_on: (K, T) bool, which tows the head is feeding at each step (`cell.layup.tows.state_at`, set
            by the pipeline from the program's per-tow states); None when not known.
    """

    t: np.ndarray
    q_target: np.ndarray
    q_actual: np.ndarray
    qpos: np.ndarray
    tool_pos: np.ndarray
    tool_quat: np.ndarray
    mandrel_pos: np.ndarray
    mandrel_quat: np.ndarray
    rel_pos: np.ndarray
    rel_quat: np.ndarray
    target_rel: np.ndarray
    layup: np.ndarray
    course: np.ndarray
    chain_residual: np.ndarray
    collisions: tuple[tuple[str, str, float, float], ...] = field(default_factory=tuple)
    warnings: dict[str, int] = field(default_factory=dict)
    wall_time: float = 0.0
    steps: int = 0
    tow_on: np.ndarray | None = None
    # --- compaction (cell.sim.compaction) ---
    #: segment_force: (K, n) each roller segment's force on the part [N]; force_set: (K,) set force [N];
    #: press: (K,) press level in [0, 1] (0 in the air, 1 while laying).
    segment_force: np.ndarray | None = None
    force_set: np.ndarray | None = None
    press: np.ndarray | None = None
    #: q_press: (K, 6) the arm's press offsets added to q_target (press depth and PI correction) [rad].
    #: ctrl: (K, nu) the controls applied over the interval ending at each row (row 0: the initial ones), so a
    #: bare loop can step the same physics (`cell bench` runner_overhead).
    q_press: np.ndarray | None = None
    ctrl: np.ndarray | None = None
    #: segment_laid: (K, n) the segments the force law counts: those pressing a laid tow
    #: (`compaction.Expected.laid`); force_set is asked of them.
    segment_laid: np.ndarray | None = None
    #: segment_gap: (K, n) each segment's deepest contact with the mandrel [m] (its signed distance; NaN
    #: where it touches nothing), and segment_contact (K, n, 3) where that contact is (world frame [m]):
    #: the roller checks across the width (`checks.across_width`).
    segment_gap: np.ndarray | None = None
    segment_contact: np.ndarray | None = None

    @property
    def sim_time(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0


def reset_home(cell: Workcell, data: mujoco.MjData, q0: np.ndarray) -> None:
    """Put the cell at the program's first joint targets (before the run), with the chains closed."""
    mujoco.mj_resetDataKeyframe(cell.model, data, cell.model.key("home").id)
    data.qpos[cell.arm_qpos] = q0[:6]
    data.qpos[cell.stage_qpos] = q0[12]
    data.ctrl[cell.actuators] = q0
    mujoco.mj_forward(cell.model, data)


def run(
    cell: Workcell,
    program: Program,
    settings: SimSettings | None = None,
    progress: Callable[[float], None] | None = None,
    plant: mujoco.MjModel | None = None,
    force: compaction.ForceSettings | None = None,
    press: np.ndarray | None = None,
    disturb: Callable[[float, mujoco.MjModel, mujoco.MjData], None] | None = None,
    expected: compaction.Expected | None = None,
) -> RunLog:
    """Simulate a program.

    Args:
        cell: The compiled cell.
        program: The timed joint targets.
        settings: Fault bounds.
        progress: Called with the fraction done, now and then.
        plant: The model simulated when it is not the one the controller knows (`cell.model`, which the
            feed-forward terms come from): a perturbed cell (`cell.sim.perturb`), same structure.
        force: Compaction force control (None or a zero force: the arm follows the program only).
        press: Press level per program sample, (K,) in [0, 1] (`compaction.with_presses`).
        disturb: Called as disturb(t, model, data) every control step (tests: take the mandrel away).
        expected: The contact expected on the planned surface per program sample
            (`compaction.expected_contact`): press depth and wrench feed-forward. None: a flat part.

    Raises:
        PhysicsError: on a MuJoCo warning, a NaN, or a chain residual over its bound.
    """
    settings = settings or SimSettings()
    known = cell.model
    model = known if plant is None else plant
    data = mujoco.MjData(model)
    dt = float(program.t[1] - program.t[0]) if len(program.t) > 1 else 0.005
    nsub = max(1, round(dt / model.opt.timestep))
    settle = int(np.ceil(settings.settle / dt))
    k_total = len(program.t) + settle
    q_cmd = np.vstack([program.q, np.repeat(program.q[-1:], settle, axis=0)])
    qd_cmd = np.vstack([program.qd, np.zeros((settle, 13))])
    # Velocity feed-forward through the servo target: kp (q* + kv/kp q̇* − q) − kv q̇ = kp (q* − q) + kv (q̇* − q̇).
    # The target of the interval ending at t_k is held through it (zero-order hold): holding q*(t_k) would
    # put the servo dt/2 ahead on average, so it holds the interval's mid-point q*(t_k - dt/2) instead.
    # The feed-forward also covers the joints' own viscous damping, which the controller knows (a motor's
    # viscous friction is identified at commissioning): (kv + b) q̇* / kp.
    kp = -known.actuator_biasprm[cell.actuators, 1]
    kv = -known.actuator_biasprm[cell.actuators, 2]
    damping = known.dof_damping[known.jnt_dofadr[known.actuator_trnid[cell.actuators, 0]]]
    # The target is held through each control period (zero-order hold), and MuJoCo applies a step's ctrl
    # from the step's start: over a period's nsub steps the servo sees it on average (dt + h)/2 early, so
    # the held target is the program's state that much before the period's end.
    hold = 0.5 * (dt + model.opt.timestep)
    ctrl = q_cmd + ((kv + damping) / kp - hold) * qd_cmd
    # Inertia feed-forward for the stage: its mass-matrix entry is the inertia about its axis of everything
    # it turns (a heavy mandrel would otherwise lag by I q̈ / kp while it speeds up and slows down).
    qdd_cmd = np.gradient(qd_cmd, dt, axis=0)
    ctrl[:, 12] += stage_inertia(cell) * qdd_cmd[:, 12] / kp[12]
    # ... and for the arm, its inverse dynamics along the program without gravity (the servos' gravity
    # compensation holds that): M(q) q̈ + c(q, q̇) q̇, or it lags by that over kp where it speeds up, slows
    # down and turns (0.1 mm along the course where a course starts at 1 m/s²).
    ctrl[:, :6] += arm_inertia_torques(cell, q_cmd[:, :6], qd_cmd[:, :6], qdd_cmd[:, :6]) / kp[:6]
    # Gravity feed-forward for the cranks (the arm has its own through actuatorgravcomp): the torques that
    # hold the platform, stage and mandrel, expressed as a target offset τ / kp.
    ctrl[:, 6:12] += (
        platform_gravity_torques(
            cell, q_cmd, np.concatenate([program.top, np.repeat(program.top[-1:], settle, axis=0)])
        )
        / kp[6:12]
    )

    # --- compaction: load feed-forward and PI force law along the tool normal ---
    press_level = np.r_[press, np.zeros(settle)] if press is not None else np.zeros(k_total)
    law = None
    pressing = np.flatnonzero(press_level > 0.0)
    n_seg = cell.roller.roller.segments if cell.roller is not None else 0
    # The segments the law counts (those pressing a laid tow) and the share of the set force asked of them.
    laid = np.ones((k_total, n_seg), bool)
    share = np.ones(k_total)
    if expected is not None:
        laid = np.vstack([expected.laid, np.repeat(expected.laid[-1:], settle, axis=0)])
        share = np.r_[expected.share, np.full(settle, expected.share[-1])]
    level = press_level * share  # the law's level: the asked force over the set force
    if force is not None and force.force > 0.0 and cell.roller is not None and len(pressing):
        law = compaction.ForceLaw(force, cell.roller.roller, dt)
        load = compaction.arm_load(cell, q_cmd[pressing, :6])
        direction = np.zeros((k_total, 6))
        direction[pressing] = load.direction
        if expected is not None:
            depth = np.r_[expected.depth, np.full(settle, expected.depth[-1])][pressing]
            wrench = np.vstack([expected.wrench, np.repeat(expected.wrench[-1:], settle, axis=0)])[pressing]
        else:
            depth = np.full(len(pressing), cell.roller.roller.deflection(force.force))
            wrench = np.zeros((len(pressing), 6))
            wrench[:, 2] = -1.0  # the part pushes back along −z_tool
        # The servos' static deflection under the roller's wrench, per newton of set force: τ / kp.
        deflection = np.zeros((k_total, 6))
        deflection[pressing] = load.torques(wrench) / kp[:6]
        # The platform's cranks hold the roller's push on the mandrel too (per newton of set force).
        tops = np.concatenate([program.top, np.repeat(program.top[-1:], settle, axis=0)])[pressing]
        crank_load = np.zeros((k_total, 6))
        crank_load[pressing] = compaction.platform_torques(cell, q_cmd[pressing, 6:12], tops, load, wrench) / kp[6:12]
        # ... and the stage, which the push turns about its axis wherever it is not along it.
        stage_load = np.zeros(k_total)
        stage_load[pressing] = compaction.stage_torques(cell, tops, load, wrench) / kp[12]
        # The press depth exactly (IK); the PI's small correction goes along J⁻¹ [z; 0].
        deep = np.zeros((k_total, 6))
        deep[pressing] = compaction.press_joints(q_cmd[pressing, :6], cell.chain.flange_T_tool, depth)
    # The sensed force on the laid segments as one dot product per control step.
    seg_sensors = cell.roller.sensors if cell.roller is not None else np.zeros(0, int)
    laid_weight = laid.astype(float)
    force_set = np.zeros(k_total)
    press_q = np.zeros((k_total, 6))  # the arm's press offsets (the servos' load deflection excluded)
    skip = roller_model.compaction_pairs(model)
    pressing_contacts = 0
    seg_of = np.full(model.ngeom, -1)
    if cell.roller is not None:
        seg_of[cell.roller.geoms] = np.arange(n_seg)
    seg_gap = np.full((k_total, n_seg), np.nan)
    seg_point = np.full((k_total, n_seg, 3), np.nan)

    reset_home(cell if plant is None else replace(cell, model=plant), data, program.q[0])
    act, qadr = cell.actuators, cell.joint_qpos
    arm_act, crank_act = act[:6], act[6:12]
    sens = cell.sensor_slices
    log_q = np.empty((k_total, 13))
    log_qpos = np.empty((k_total, model.nq))
    log_s = np.empty((k_total, model.nsensordata))
    log_ctrl = np.empty((k_total, model.nu))
    residual = np.empty(k_total)
    seen: dict[tuple[str, str], list[float]] = {}
    t_sim = np.arange(k_total) * dt
    wall0 = time.perf_counter()
    report_every = max(1, k_total // 100)
    # Row 0 is the initial state; row k the state at t_k = k dt, reached by servoing during the interval
    # before it towards the program's state at t_k. State and target in a row are of the same instant.
    sites = chains.connect_sites(model)
    log_q[0], log_s[0], residual[0] = data.qpos[qadr], data.sensordata, chains.chain_gap(data, sites)
    log_ctrl[0] = data.ctrl
    log_qpos[0] = data.qpos
    # mj_step evaluates the sensors before it integrates, so after it they describe the state one step
    # back. Splitting the period's last step instead (mj_step1: positions, velocities, sensors and contacts
    # of the new state; mj_step2, after the next ctrl is set: forces and integration) logs sensors of the
    # same instant as qpos without computing anything twice.
    mujoco.mj_step1(model, data)
    for k in range(1, k_total):
        data.ctrl[act] = ctrl[k]
        if disturb is not None:
            disturb(k * dt, model, data)
        if law is not None and cell.roller is not None and (level[k] > 0.0 or law.integral):
            measured = float(data.sensordata[seg_sensors] @ laid_weight[k])
            target, correction = law.update(level[k], measured)
            force_set[k] = target
            press_q[k] = press_level[k] * deep[k] + correction * direction[k]
            fed = press_level[k] * law.settings.force  # the whole roller's expected force (laid or not)
            data.ctrl[arm_act] += fed * deflection[k] + press_q[k]
            data.ctrl[crank_act] += fed * crank_load[k]
            data.ctrl[act[12]] += fed * stage_load[k]
        log_ctrl[k] = data.ctrl
        mujoco.mj_step2(model, data)
        # Contacts are read at every physics step (each mj_step detects those of the state it starts from);
        # between control steps only when there are more than the roller's pressing contacts last seen.
        for _ in range(nsub - 1):
            mujoco.mj_step(model, data)
            if data.ncon > pressing_contacts:
                pressing_contacts = _record_contacts(model, data, skip, seen)
        mujoco.mj_step1(model, data)
        log_q[k] = data.qpos[qadr]
        log_qpos[k] = data.qpos
        log_s[k] = data.sensordata
        residual[k] = chains.chain_gap(data, sites)
        pressing_contacts = _record_contacts(model, data, skip, seen) if data.ncon else 0
        if pressing_contacts:
            _segment_contacts(data, seg_of, skip, seg_gap[k], seg_point[k])
        # Warning counters persist, so reading them every few steps still catches every fault.
        if k % 64 == 0 or k == k_total - 1 or residual[k] > settings.max_chain_residual:
            _check_faults(data, residual[k], settings, k * dt)
        if progress is not None and k % report_every == 0:
            progress(k / k_total)
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(1.0)
    pad = np.zeros(settle, dtype=bool)
    target_rel = np.concatenate([program.rel, np.repeat(program.rel[-1:], settle, axis=0)])
    return RunLog(
        t=t_sim,
        q_target=q_cmd,
        q_actual=log_q,
        qpos=log_qpos,
        tool_pos=log_s[:, sens["tool_pos"]],
        tool_quat=log_s[:, sens["tool_quat"]],
        mandrel_pos=log_s[:, sens["mandrel_pos"]],
        mandrel_quat=log_s[:, sens["mandrel_quat"]],
        rel_pos=log_s[:, sens["tool_in_mandrel_pos"]],
        rel_quat=log_s[:, sens["tool_in_mandrel_quat"]],
        target_rel=target_rel,
        layup=np.concatenate([program.layup, pad]),
        course=np.concatenate([program.course, np.full(settle, -1)]),
        chain_residual=residual,
        collisions=tuple((a, b, float(v[0]), float(v[1])) for (a, b), v in seen.items()),
        warnings=faults.warnings(data),
        wall_time=wall,
        steps=(k_total - 1) * nsub,
        segment_force=cell.roller.forces(log_s) if cell.roller is not None else None,
        force_set=force_set,
        press=press_level,
        q_press=press_q,
        ctrl=log_ctrl,
        segment_laid=laid if expected is not None else None,
        segment_gap=seg_gap if n_seg else None,
        segment_contact=seg_point if n_seg else None,
    )


def _record_contacts(model: mujoco.MjModel, data: mujoco.MjData, skip: np.ndarray, seen: dict) -> int:
    """Add every contact that is not the roller pressing on the mandrel (`checks.collisions`) to `seen` as a
    collision; return the number of pressing contacts."""
    hits = checks.collisions(model, data, skip)
    for g1, g2, dist in hits:
        entry = seen.setdefault((g1, g2), [data.time, dist])
        entry[1] = min(entry[1], dist)
    return data.ncon - len(hits)


def _segment_contacts(
    data: mujoco.MjData, seg_of: np.ndarray, skip: np.ndarray, gap: np.ndarray, point: np.ndarray
) -> None:
    """Each roller segment's deepest contact with the mandrel: its distance into ``gap`` (n,) [m] and its
    position into ``point`` (n, 3) [m] (world)."""
    geom, dist, pos = data.contact.geom, data.contact.dist, data.contact.pos
    for j in np.flatnonzero(skip[geom[:, 0], geom[:, 1]]):
        first = seg_of[geom[j, 0]]
        seg = first if first >= 0 else seg_of[geom[j, 1]]
        if not dist[j] >= gap[seg]:  # the first (NaN) or a deeper contact
            gap[seg] = dist[j]
            point[seg] = pos[j]


def stage_inertia(cell: Workcell) -> float:
    """Inertia about the stage axis of the table, chuck and mandrel, plus the motor's armature [kg m²]."""
    model = cell.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    dof = model.jnt_dofadr[model.joint("platform/stage/stage").id]
    return float(full[dof, dof])


def arm_inertia_torques(cell: Workcell, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """The arm's joint torques that move it along (q, q̇, q̈), gravity left out, (K, 6) [N m].

    Recursive Newton-Euler (`mj_rne`) on the controller's model, plus the joints' armature, the arm in the
    program's state and the rest of the cell at home (the arm is a tree of its own, so nothing else enters
    its rows; the roller's segments ride on their slides). Where the arm stands still the torques are zero
    and not computed.
    """
    model = cell.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    qadr, dof = cell.joint_qpos[:6], model.jnt_dofadr[model.actuator_trnid[cell.actuators[:6], 0]]
    out = np.zeros((len(q), 6))
    full, still = np.zeros(model.nv), np.zeros(model.nv)
    for k in np.flatnonzero(np.any(qd != 0.0, axis=1) | np.any(qdd != 0.0, axis=1)):
        data.qpos[qadr] = q[k]
        data.qvel[:] = 0.0
        data.qacc[:] = 0.0
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_comVel(model, data)
        mujoco.mj_rne(model, data, 0, still)  # gravity alone
        data.qvel[dof], data.qacc[dof] = qd[k], qdd[k]
        mujoco.mj_comVel(model, data)
        mujoco.mj_rne(model, data, 1, full)
        out[k] = (full - still)[dof]
    return out + model.dof_armature[dof] * qdd  # the motors' reflected inertia, which Newton-Euler leaves out


def platform_gravity_torques(cell: Workcell, q: np.ndarray, top: np.ndarray) -> np.ndarray:
    """Crank torques that balance the weight carried by the platform, (K, 6) [N m].

    The load is everything above the rods (platform, stage, chuck, mandrel), lumped at its centre of mass,
    which is fixed in the top frame (the stage turns it about its own axis). By virtual work with the
    twist map υ = A⁻¹ B θ̇ (paper Eq. 25), τ = −(A⁻¹ B)ᵀ W for the gravity wrench W about the top origin.
    """
    model, g = cell.model, cell.config.geometry
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    body = model.body("platform/platform").id
    mass = float(model.body_subtreemass[body])
    site = model.site("platform/top").id
    world_T_top = se3.from_rotation_translation(data.site_xmat[site].reshape(3, 3), data.site_xpos[site])
    com_top = se3.inverse(world_T_top) @ np.r_[data.subtree_com[body], 1.0]
    base_rot = cell.chain.world_T_platform[:3, :3]
    force = base_rot.T @ (mass * model.opt.gravity)  # in the platform base frame
    lever = (top @ com_top)[:, :3] - top[:, :3, 3]
    wrench = np.hstack([np.broadcast_to(force, lever.shape), np.cross(lever, force)])
    jac = rss6.jacobians(top, q[:, 6:12], g)
    twist_map = np.linalg.solve(jac.A, jac.B)
    return -np.einsum("kji,kj->ki", twist_map, wrench)


def _check_faults(data: mujoco.MjData, residual: float, settings: SimSettings, t: float) -> None:
    faults.check(data, t=t)
    if residual > settings.max_chain_residual:
        raise PhysicsError(
            f"closed chain drifting open at t = {t:.3f} s: equality residual "
            f"{residual * 1e3:.4g} mm > {settings.max_chain_residual * 1e3:.4g} mm allowed"
        )
