"""The 13-DOF workcell composed from its part models with `mujoco.MjSpec`.

Arm + head, platform + stage + chuck + mandrel, attached with prefixes:

- ``arm/``: the Denso VP6242 (`models/denso_vp6242`), its base at `Layout.world_T_arm` in the world;
- ``head/``: the AFP head (`models/afp_head`) on the arm's `attachment_site`;
- ``platform/``: the 6-RSS platform (`models/rss6`, built for `CellConfig.geometry` by
  `cell.sim.platform_model`), its base at `Layout.world_T_platform`;
- ``stage/``: the rotary stage (`models/rotary_stage`) on the platform's top face;
- ``mandrel/``: the mandrel geometry and its `mandrel` site, on the chuck face.

Frames and the default layout are documented in `models/cell/README.md`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from cell.errors import ModelError
from cell.mandrels import Mandrel
from cell.math import se3
from cell.planning.decompose import Chain
from cell.resources import models_path
from cell.robots import afp_head, rss6, vp6242
from cell.sim import platform_model
from cell.sim import roller as roller_model

ARM_XML = models_path() / "denso_vp6242" / "vp6242.xml"
HEAD_XML = models_path() / "afp_head" / "afp_head.xml"
STAGE_XML = models_path() / "rotary_stage" / "rotary_stage.xml"

#: Roller axle centre in the head frame [m]: the tool site less one radius along z.
ROLLER_AXLE = (0.0, 0.0, afp_head.TOOL_OFFSET - afp_head.ROLLER_RADIUS)
#: `stage_base` -> `chuck_face` of `models/rotary_stage` at stage angle 0 [m].
STAGE_TO_CHUCK = 0.058 + 0.053


#: Default arm base position in the world [m]: 0.35 m out on the +y side (the stage's working azimuth),
#: 0.10 m to the side so the forearm crosses the dome's meridian rather than lying in it (which would take
#: the wrist through q5 = 0 on the way up the dome), on a 0.10 m pedestal. See models/cell/README.md.
DEFAULT_ARM_BASE = (0.10, 0.35, 0.10)


def arm_facing_platform(
    position: Sequence[float] | np.ndarray, platform_xy: Sequence[float] | np.ndarray = (0.0, 0.0)
) -> np.ndarray:
    """Arm base pose at `position` [m], turned so that its +x points at the platform axis, (4, 4)."""
    x, y, z = position
    yaw = np.arctan2(platform_xy[1] - y, platform_xy[0] - x)
    return se3.from_xyz_rpy((x, y, z), (0.0, 0.0, yaw))


@dataclass(frozen=True)
class Layout:
    """Where the two robots stand.

    Attributes:
        world_T_arm: Pose of the arm base in the world, (4, 4) [m].
        world_T_platform: Pose of the platform base frame in the world, (4, 4) [m].
        stage_yaw: Rotation of the stage on the platform's mount about the normal [rad]. The planner works
            at the stage's azimuth 0 (its +x), so this turns the working side of the mandrel to the vp6242.
    """

    world_T_arm: np.ndarray = field(default_factory=lambda: arm_facing_platform(DEFAULT_ARM_BASE))
    # The rss6 base frame is the deck top; its floor plate reaches 60 mm below it.
    world_T_platform: np.ndarray = field(default_factory=lambda: se3.from_xyz_rpy((0.0, 0.0, 0.06)))
    stage_yaw: float = np.pi / 2


@dataclass(frozen=True)
class CellConfig:
    """Everything that shapes the composed model.

    Attributes:
        layout: Robot placement.
        mandrel: A mandrel from `cell.mandrels`, or None.
        course_width: Roller width = tows x tow width [m].
        lock_platform: True: the cranks are held at home by joint equalities (the 7-DOF machine of today).
        timestep: Physics time step [s].
        geometry: Platform geometry: the planner's, and the platform model's (`cell.sim.platform_model`).
        roller_segments: Compliant roller segments across the width (`cell.sim.roller`), one per tow.
        compaction_force: Set compaction force the segments' springs are set for [N].
    """

    layout: Layout = field(default_factory=Layout)
    mandrel: Mandrel | None = None
    course_width: float = 4 * 6.35e-3
    lock_platform: bool = False
    timestep: float = 1e-3
    geometry: rss6.Geometry = field(default_factory=rss6.Geometry)
    roller_segments: int = 4
    compaction_force: float = 50.0

    @property
    def roller(self) -> roller_model.Roller:
        """The compliant roller of this cell, set for its compaction force."""
        return roller_model.segmented_roller(
            self.course_width, self.roller_segments, afp_head.ROLLER_RADIUS, self.compaction_force
        )


def _load(path: str | Path) -> mujoco.MjSpec:
    """A part model without its keyframes (the cell writes its own `home` key)."""
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises a bare ValueError naming the XML problem
        raise ModelError(f"{path}: cannot load model: {exc}") from None
    return _without_keys(spec)


def _without_keys(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    for key in list(spec.keys):
        spec.delete(key)
    return spec


def _match_options(child: mujoco.MjSpec, parent: mujoco.MjSpec) -> None:
    """The parent's physics options win on attach; copying them first keeps MuJoCo from warning."""
    child.option.timestep = parent.option.timestep
    child.option.integrator = parent.option.integrator


def _set_pose(element: Any, pose: np.ndarray) -> None:
    element.pos = pose[:3, 3]
    quat = Rotation.from_matrix(pose[:3, :3]).as_quat(scalar_first=True)
    element.quat = quat


def build_spec(config: CellConfig) -> mujoco.MjSpec:
    """Compose the cell as an `MjSpec` (not compiled)."""
    spec = mujoco.MjSpec()
    spec.modelname = "afp_cell"
    spec.option.timestep = config.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # One contact point per convex pair: multi-CCD's several points wander along a roller segment on a
    # flat face and kick the segment (a 10 N spike for one step on a plate); a segment is 6 mm wide.
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_MULTICCD
    # The pressed segments' contact on a mesh mandrel (a convex hull of thousands of vertices): MuJoCo's
    # default 35 GJK/EPA iterations stop short there now and then, and the contact's depth and normal jump
    # for one step (a segment read 0 N or twice its force, the roller kicked 0.17 mm; family_cap_r300).
    # Converged contacts cost no more on the primitives.
    spec.option.ccd_iterations = 1000
    spec.option.ccd_tolerance = 1e-9
    spec.compiler.autolimits = True
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.stat.center = (-0.1, 0.0, 0.3)
    spec.stat.extent = 0.8

    world = spec.worldbody
    spec.add_material(name="floor", rgba=(0.32, 0.36, 0.4, 1.0), reflectance=0.05)
    world.add_light(
        name="key",
        pos=(0.3, -0.6, 1.6),
        dir=(-0.2, 0.4, -1.0),
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        diffuse=(0.7, 0.7, 0.7),
    )
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=(1.5, 1.5, 0.05), material="floor", group=0)

    arm_frame = world.add_frame(name="arm_base")
    _set_pose(arm_frame, config.layout.world_T_arm)
    arm_spec = _load(ARM_XML)
    head_spec = _load(HEAD_XML)
    roller_model.add_to_head(head_spec, config.roller, np.asarray(ROLLER_AXLE))
    # The controller's gravity feed-forward knows the head as its payload, as on the real robot.
    head_spec.body("head").gravcomp = 1.0
    arm_spec.site("attachment_site").attach_body(head_spec.body("head"), "head/", "")
    world_arm = spec.attach(arm_spec, prefix="arm/", frame=arm_frame)
    del world_arm

    platform_frame = world.add_frame(name="platform_base")
    _set_pose(platform_frame, config.layout.world_T_platform)
    platform_spec = _without_keys(platform_model.spec(config.geometry))
    stage_spec = _load(STAGE_XML)
    for child in (arm_spec, head_spec, platform_spec, stage_spec):
        _match_options(child, spec)
    table = stage_spec.body("stage_table")
    chuck = stage_spec.site("chuck_face")
    mandrel_body = table.add_body(name="mandrel_mount", pos=chuck.pos)
    if config.mandrel is not None:
        config.mandrel.add_to(mandrel_body, prefix="")
    else:
        mandrel_body.add_site(name="mandrel", group=4, size=(0.004, 0, 0))
    mount = platform_spec.site("mount")
    mount.quat = Rotation.from_euler("z", config.layout.stage_yaw).as_quat(scalar_first=True)
    mount.attach_body(stage_spec.body("stage_base"), "stage/", "")
    spec.attach(platform_spec, prefix="platform/", frame=platform_frame)

    # Both robots are bolted down: their bases rest on the floor by construction.
    for body in ("arm/base", "platform/base"):
        spec.add_exclude(bodyname1="world", bodyname2=body)

    # Sensors: both end effectors in the world, and the tool relative to the mandrel (docs/spec.md §6).
    for name, obj in (("tool", "arm/head/tool"), ("mandrel", "platform/stage/mandrel")):
        spec.add_sensor(
            name=f"{name}_pos", type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=obj
        )
        spec.add_sensor(
            name=f"{name}_quat", type=mujoco.mjtSensor.mjSENS_FRAMEQUAT, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=obj
        )
    for kind in (mujoco.mjtSensor.mjSENS_FRAMEPOS, mujoco.mjtSensor.mjSENS_FRAMEQUAT):
        suffix = "pos" if kind == mujoco.mjtSensor.mjSENS_FRAMEPOS else "quat"
        spec.add_sensor(
            name=f"tool_in_mandrel_{suffix}",
            type=kind,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            # The roller's contact line, which the segments' deflection carries back from the head's tool site.
            objname=f"arm/head/{roller_model.CONTACT_SITE}",
            reftype=mujoco.mjtObj.mjOBJ_SITE,
            refname="platform/stage/mandrel",
        )

    roller_model.add_sensors(spec, config.roller, "arm/head/")

    if config.lock_platform:
        home = config.geometry.home_theta
        for i in range(6):
            # joint equality: q = polycoef[0] (data[0]); the rest of the polynomial is zero.
            data = np.zeros(12)
            data[0] = home[i]
            # As stiff as the platform's own connects (models/rss6): a brake, not a spring.
            spec.add_equality(
                name=f"lock_crank{i + 1}",
                type=mujoco.mjtEq.mjEQ_JOINT,
                name1=f"platform/crank{i + 1}",
                data=data,
                solref=(0.002, 1.0),
                solimp=(0.99, 0.999, 0.001, 0.5, 2.0),
            )

    return spec


def _set_contact_bits(spec: mujoco.MjSpec) -> None:
    """The roller's segments press on the mandrel; every other pair collides as its models say.

    contact happens where (contype1 & conaffinity2) or (contype2 & conaffinity1). Cell geoms use bit 1,
    the platform's chains bit 2 (see models/rss6). The segments take contype 8 with conaffinity 3
    (`cell.sim.roller`); the mandrel takes contype 4 and conaffinity 3 | 8, so it touches the segments
    (the compaction contact) and everything else (a collision), and the segments touch each other not.
    """
    for geom in spec.body("platform/stage/mandrel_mount").find_all(mujoco.mjtObj.mjOBJ_GEOM):
        if geom.contype or geom.conaffinity:
            geom.contype, geom.conaffinity = 4, 3 | roller_model.SEGMENT_CONTYPE


def _add_home_key(spec: mujoco.MjSpec, model: mujoco.MjModel, config: CellConfig) -> None:
    """A `home` keyframe of the whole cell: arm at `vp6242.HOME`, platform and stage at home."""
    qpos = model.qpos0.copy()
    ctrl = np.zeros(model.nu)
    for j, name in enumerate(ARM_JOINTS):
        jid = model.joint(name).id
        qpos[model.jnt_qposadr[jid]] = vp6242.HOME[j]
    for i, act in enumerate(_actuators_for(model, ARM_JOINTS + CRANK_JOINTS + (STAGE_JOINT,))):
        ctrl[act] = np.r_[vp6242.HOME, config.geometry.home_theta, 0.0][i]
    spec.add_key(name="home", qpos=qpos, ctrl=ctrl)


ARM_JOINTS = tuple(f"arm/joint{i}" for i in range(1, 7))
CRANK_JOINTS = tuple(f"platform/crank{i}" for i in range(1, 7))
STAGE_JOINT = "platform/stage/stage"
SENSORS = ("tool_pos", "tool_quat", "mandrel_pos", "mandrel_quat", "tool_in_mandrel_pos", "tool_in_mandrel_quat")


def _actuators_for(model: mujoco.MjModel, joints: tuple[str, ...]) -> np.ndarray:
    """Actuator ids driving the named joints, in that order."""
    out = []
    for name in joints:
        jid = model.joint(name).id
        hits = np.flatnonzero(
            (model.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT) & (model.actuator_trnid[:, 0] == jid)
        )
        if len(hits) != 1:
            raise ModelError(f"joint {name} has {len(hits)} actuators; the cell needs exactly one")
        out.append(int(hits[0]))
    return np.array(out)


def compose(config: CellConfig | None = None) -> tuple[mujoco.MjSpec, mujoco.MjModel]:
    """Build and compile the cell with its contact bits and `home` key: the spec (e.g. for
    `MjSpec.to_xml`) and its compiled model."""
    config = config or CellConfig()
    spec = build_spec(config)
    _set_contact_bits(spec)
    try:
        model = spec.compile()
    except Exception as exc:
        raise ModelError(f"the composed cell does not compile: {exc}") from None
    _add_home_key(spec, model, config)
    return spec, spec.compile()


def compile_cell(config: CellConfig | None = None) -> Workcell:
    """Build, compile and index the cell."""
    config = config or CellConfig()
    _, model = compose(config)
    joints = ARM_JOINTS + CRANK_JOINTS + (STAGE_JOINT,)
    qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in joints])
    slices = {}
    for name in SENSORS:
        sid = model.sensor(name).id
        adr, dim = model.sensor_adr[sid], model.sensor_dim[sid]
        slices[name] = slice(int(adr), int(adr + dim))
    cell = Workcell(
        model=model,
        config=config,
        joint_qpos=qadr,
        actuators=_actuators_for(model, joints),
        sensor_slices=slices,
        chain=_chain(model, config),
        roller=roller_model.index(model, config.roller, "arm/head/"),
    )
    return cell


def _chain(model: mujoco.MjModel, config: CellConfig) -> Chain:
    """The constant transforms of the cell, read from the compiled model at home (stage at 0)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_kinematics(model, data)
    top = model.site("platform/top").id
    table = model.body("platform/stage/stage_table").id
    mandrel = model.site("platform/stage/mandrel").id
    world_T_top = se3.from_rotation_translation(data.site_xmat[top].reshape(3, 3), data.site_xpos[top])
    world_T_table = se3.from_rotation_translation(data.xmat[table].reshape(3, 3), data.xpos[table])
    world_T_mandrel = se3.from_rotation_translation(data.site_xmat[mandrel].reshape(3, 3), data.site_xpos[mandrel])
    base = config.layout.world_T_platform
    if np.abs(se3.compose(se3.inverse(base), world_T_top) - config.geometry.home).max() > 1e-6:
        raise ModelError("the platform model's home does not match its geometry's (cell.robots.rss6.Geometry.home)")
    return Chain(
        world_T_arm=config.layout.world_T_arm,
        world_T_platform=base,
        top_T_stage=se3.compose(se3.inverse(world_T_top), world_T_table),
        stage_T_mandrel=se3.compose(se3.inverse(world_T_table), world_T_mandrel),
        flange_T_tool=afp_head.flange_T_tool(),
    )


@dataclass(frozen=True)
class Workcell:
    """A compiled cell and the indices the runner needs.

    Attributes:
        model: The compiled model.
        config: What it was built from.
        joint_qpos: qpos addresses of the 13 actuated joints (arm J1..J6, cranks 1..6, stage), (13,).
        actuators: Their actuator ids, (13,).
        sensor_slices: `sensordata` slices of the tool, mandrel and tool-in-mandrel sensors.
        chain: Constant transforms for the decomposition.
        roller: The compliant roller's segments (`cell.sim.roller`).
    """

    model: mujoco.MjModel
    config: CellConfig
    joint_qpos: np.ndarray
    actuators: np.ndarray
    sensor_slices: dict
    chain: Chain
    roller: roller_model.RollerIndex | None = None

    @property
    def arm_qpos(self) -> np.ndarray:
        return self.joint_qpos[:6]

    @property
    def crank_qpos(self) -> np.ndarray:
        return self.joint_qpos[6:12]

    @property
    def stage_qpos(self) -> int:
        return int(self.joint_qpos[12])
