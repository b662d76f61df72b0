"""The segmented compliant compaction roller, built into the head with `mujoco.MjSpec`.

The roller is a row of `segments` cylinders across its width, one per tow, each on its own slide along
−z_tool (towards the head; a pressed segment has q > 0), as on pneumatic segmented AFP rollers: a preloaded
soft spring holds the segment on its stop at q = 0 with `preload`, and pressing it further adds `rate` per
metre, so the segments share the force evenly even where the part curves across the roller's width (a
50 mm roller on a 50 mm dome lifts its edge by 4.8 mm). The silicone cover's own compliance is the segment
contact's softness. Each segment's normal force is read by a `touch` sensor on its lower half (the contact
force itself), every physics step; the runner reads it every control step. The segments collide with the
mandrel (contact bit 8 against the mandrel's conaffinity, `cell.sim.workcell`); every other contact of a
segment is a collision.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

#: Segment joints, bodies, geoms, sites and sensors are named `roller_seg{i}`... under the head's prefix.
PREFIX = "roller_seg"
#: The roller's contact line: a site on the middle segment (for an even count, the one just past the
#: centre) at y_tool = 0 and the undeflected rim, so it moves with the roller's deflection.
CONTACT_SITE = "roller_contact"
#: Contact type bit of the segments; the mandrel's conaffinity includes it (`cell.sim.workcell`).
SEGMENT_CONTYPE = 8
#: Gap between neighbouring segments [m]: they never touch each other.
SEGMENT_GAP = 2e-4
#: Contact detection buffer (MuJoCo's `gap`) of a segment [m]: its contacts are looked for from this far
#: away, and press only once they touch (the margin stays 0). MuJoCo's convex solver misses a contact
#: microns deep now and then (a segment resting 2.4 µm into a convex piece read no contact for a step,
#: fell free and struck 0.16 mm deep); looking from a gap away it finds the distance, and the depth.
SEGMENT_GAP_BUFFER = 1e-5
#: Segment travel on its slide [m], and the deflection at which it carries its share of the set force.
TRAVEL = 10e-3
NOMINAL_DEFLECTION = 4e-3
#: Preload on the stop as a fraction of a segment's share of the set force (the rest comes from the rate
#: over the nominal deflection): 0.7 keeps the force within ±30 % of the share over the whole travel.
PRELOAD_FRACTION = 0.7
#: Damping ratio of a segment on its spring (assumed; silicone and piston seal losses).
DAMPING_RATIO = 0.5
#: Segment mass per metre of width: aluminium hub (r 10 mm) and silicone (r 10..15 mm) [kg/m].
MASS_PER_WIDTH = np.pi * (0.010**2 * 2700.0 + (0.015**2 - 0.010**2) * 1100.0)
#: Mass the slide carries besides the segment (piston rod, joint armature) [kg] (assumed).
ARMATURE = 0.04


@dataclass(frozen=True)
class Roller:
    """The roller's segments.

    Attributes:
        segments: Number of segments across the width.
        width: Roller width [m].
        radius: Roller radius [m].
        stiffness: Spring rate of one segment [N/m].
        preload: Force of one segment on its stop at q = 0 [N].
        damping: Damper of one segment [N s/m].
        mass: Moving mass of one segment [kg].
    """

    segments: int
    width: float
    radius: float
    stiffness: float
    preload: float
    damping: float
    mass: float

    @property
    def total_stiffness(self) -> float:
        """Spring rate of the whole roller, all segments in parallel [N/m]."""
        return self.segments * self.stiffness

    def deflection(self, force: float) -> float:
        """Deflection of every segment [m] when the roller carries `force` [N] on a flat part."""
        return max(0.0, (force / self.segments - self.preload) / self.stiffness)

    def centres(self) -> np.ndarray:
        """Segment centres along y_tool, (segments,) [m], symmetric about the tool site."""
        pitch = self.width / self.segments
        return (np.arange(self.segments) - 0.5 * (self.segments - 1)) * pitch


def segmented_roller(width: float, segments: int, radius: float, force: float) -> Roller:
    """A roller of `width` [m] in `segments`, its springs set for the compaction `force` [N]."""
    share = max(force, 1.0) / segments
    k = (1.0 - PRELOAD_FRACTION) * share / NOMINAL_DEFLECTION
    m = MASS_PER_WIDTH * width / segments
    return Roller(
        segments=segments,
        width=width,
        radius=radius,
        stiffness=k,
        preload=PRELOAD_FRACTION * share,
        damping=2.0 * DAMPING_RATIO * np.sqrt(k * (m + ARMATURE)),
        mass=m,
    )


def add_to_head(head: mujoco.MjSpec, roller: Roller, axle: np.ndarray) -> None:
    """Replace the head's rigid roller by segments.

    Args:
        head: The `models/afp_head` spec (before attach); its `roller_collision` geom is deleted and its
            `roller_visual` kept as the (non-colliding) hub picture, resized to the width.
        roller: The segments.
        axle: Roller axis centre in the head frame, (3,) [m]; the segments' slides are along −z.
    """
    body = head.body("head")
    head.delete(head.geom("roller_collision"))
    head.geom("roller_visual").size = (roller.radius, 0.5 * roller.width, 0.0)
    half = 0.5 * (roller.width / roller.segments - SEGMENT_GAP)
    for i, y in enumerate(roller.centres()):
        seg = body.add_body(name=f"{PREFIX}{i}", pos=(axle[0], axle[1] + y, axle[2]), gravcomp=1.0)
        seg.add_joint(
            name=f"{PREFIX}{i}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=(0.0, 0.0, -1.0),
            stiffness=roller.stiffness,
            # spring force −k (q − ref) = −preload at q = 0: the segment rests on its stop, preloaded.
            springref=-roller.preload / roller.stiffness,
            damping=roller.damping,
            armature=ARMATURE,
            range=(0.0, TRAVEL),
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
        seg.add_geom(
            name=f"{PREFIX}{i}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=(roller.radius, half, 0.0),
            quat=(np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0),  # cylinder axis z -> y_tool
            mass=roller.mass,
            group=3,
            contype=SEGMENT_CONTYPE,
            conaffinity=3,
            # The segment turns on its bearing: the tangential force is its rolling resistance, neglected,
            # so the contact is frictionless (condim 1; priority makes the segment's condim win).
            condim=1,
            priority=1,
            gap=SEGMENT_GAP_BUFFER,
            # The contact is the stiff side of the series pair: the silicone is the spring above.
            solref=(0.002, 1.0),
            solimp=(0.99, 0.999, 1e-4, 0.5, 2.0),
            rgba=(0.2, 0.2, 0.2, 1.0),
        )
        if i == roller.segments // 2:
            seg.add_site(name=CONTACT_SITE, pos=(0.0, -y, roller.radius), group=4, size=(0.002, 0.0, 0.0))
        # The touch sensor's volume: the segment's half towards the part, 1 mm beyond its rim and its ends.
        # A touch sensor counts only its own body's contacts, so the volume may overlap the neighbours';
        # it must hold a contact at the very end of the segment, where a flat part's contact point jumps.
        seg.add_site(
            name=f"{PREFIX}{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=(0.0, 0.0, 0.5 * roller.radius + 5e-4),
            size=(roller.radius + 1e-3, half + 1e-3, 0.5 * roller.radius + 5e-4),
            group=4,
        )


def add_sensors(spec: mujoco.MjSpec, roller: Roller, prefix: str) -> None:
    """A `touch` sensor per segment, named `{PREFIX}{i}_force` [N]."""
    for i in range(roller.segments):
        spec.add_sensor(
            name=f"{PREFIX}{i}_force",
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{prefix}{PREFIX}{i}",
        )


@dataclass(frozen=True)
class RollerIndex:
    """Where the segments live in a compiled model.

    Attributes:
        roller: The segments' parameters.
        sensors: `sensordata` indices of each segment's touch sensor, (n,).
        qpos: qpos addresses of the segments' slides, (n,).
        geoms: Geom ids of the segments, (n,).
    """

    roller: Roller
    sensors: np.ndarray
    qpos: np.ndarray
    geoms: np.ndarray

    def forces(self, sensordata: np.ndarray) -> np.ndarray:
        """Each segment's normal force on the part, (..., n) [N] (touch sensors: an acceleration-stage
        reading, so after `mj_step1` it is that of the previous physics step)."""
        return sensordata[..., self.sensors]


def index(model: mujoco.MjModel, roller: Roller, prefix: str) -> RollerIndex:
    """Index the segments of a compiled model (joints named `{prefix}{PREFIX}{i}`)."""
    n = roller.segments
    sensors = [model.sensor_adr[model.sensor(f"{PREFIX}{i}_force").id] for i in range(n)]
    qpos = [model.jnt_qposadr[model.joint(f"{prefix}{PREFIX}{i}").id] for i in range(n)]
    geoms = [model.geom(f"{prefix}{PREFIX}{i}").id for i in range(n)]
    return RollerIndex(roller, np.array(sensors), np.array(qpos), np.array(geoms))


def compaction_pairs(model: mujoco.MjModel, mandrel_body: str = "platform/stage/mandrel_mount") -> np.ndarray:
    """(ngeom, ngeom) bool: the roller segment / mandrel geom pairs, whose contact is compaction, not a
    collision. Segments are the geoms named `...{PREFIX}{i}`; the mandrel is `mandrel_body`'s subtree."""
    out = np.zeros((model.ngeom, model.ngeom), dtype=bool)
    names = [model.geom(g).name for g in range(model.ngeom)]
    seg = [g for g, n in enumerate(names) if n.rsplit("/", 1)[-1].startswith(PREFIX)]
    try:
        mount = model.body(mandrel_body).id
    except KeyError:
        return out
    inside = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody):  # bodies are numbered parents first
        inside[b] = b == mount or (b > 0 and inside[model.body_parentid[b]])
    mandrel = np.flatnonzero(inside[model.geom_bodyid])
    seg_ids = np.array(seg, dtype=int)
    out[np.ix_(seg_ids, mandrel)] = out[np.ix_(mandrel, seg_ids)] = True
    return out
