"""The layup program: every course decomposed, joined by lift-off / transit / approach moves, and timed.

The result is a joint trajectory for the 13 actuated joints (arm J1..J6, cranks 1..6, stage) sampled at
the control period, with the tool-in-mandrel target of every layup sample for the tracking check.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cell.errors import ShapeError
from cell.planning.decompose import (
    Chain,
    Course,
    CourseMotion,
    Settings,
    WaypointFailure,
    arm_track,
    decompose_course,
    interpolate_poses,
)
from cell.planning.decompose import platform_track as _platform_track
from cell.planning.timing import TimingStatus, parametrize
from cell.robots import rss6, vp6242

#: Joint order of the 13 actuated joints.
JOINTS = (
    "arm1",
    "arm2",
    "arm3",
    "arm4",
    "arm5",
    "arm6",
    "crank1",
    "crank2",
    "crank3",
    "crank4",
    "crank5",
    "crank6",
    "stage",
)


@dataclass(frozen=True)
class Limits:
    """Joint speed and acceleration limits of the 13 actuated joints.

    Attributes:
        vmax: (13,) [rad/s]. amax: (13,) [rad/s²].
    """

    vmax: np.ndarray = field(
        default_factory=lambda: np.r_[
            np.full(6, vp6242.MAX_JOINT_SPEED),
            # 710LP-class crank motors geared to ~1 rad/s
            np.full(6, 1.0),
            # AGR75 class stage, derated to 60 rpm
            2.0 * np.pi,
        ]
    )
    amax: np.ndarray = field(default_factory=lambda: np.r_[np.full(6, 2.0), np.full(6, 4.0), 8.0])


@dataclass(frozen=True)
class ProgramSettings:
    """How the program is built.

    Attributes:
        speed: Layup speed along the path [m/s].
        retract: Lift-off distance of the roller before a transit [m].
        transit_points: Waypoints of a transit move.
        control_dt: Sample period of the trajectory = control period [s].
        limits: Joint limits.
        return_home: End the program back at home.
    """

    speed: float = 0.05
    retract: float = 0.015
    transit_points: int = 25
    control_dt: float = 0.005
    limits: Limits = field(default_factory=Limits)
    return_home: bool = True


@dataclass(frozen=True)
class Program:
    """A timed layup program.

    Attributes:
        t: Sample times, (K,) [s].
        q: Joint targets, (K, 13) [rad] in `JOINTS` order.
        qd: Joint velocity targets, (K, 13) [rad/s].
        rel: Tool-in-mandrel target, (K, 4, 4); meaningful where `layup` is true.
        top: Platform top pose at each sample, (K, 4, 4) (platform FK of the crank targets).
        layup: (K,) the roller is laying tow (tracking, normal and contact are checked there).
        course: (K,) course id, -1 during transits.
        motions: The decomposed courses.
        failures: Places that cannot be executed (course -1 and reason "return home: ..." for the move back
            to home).
        timing_ok: Every segment was time-parametrised.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    rel: np.ndarray
    top: np.ndarray
    layup: np.ndarray
    course: np.ndarray
    motions: tuple[CourseMotion, ...]
    failures: tuple[WaypointFailure, ...]
    timing_ok: bool

    @property
    def valid(self) -> bool:
        return not self.failures and self.timing_ok

    @property
    def cycle_time(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    @property
    def waypoints(self) -> int:
        return int(sum(len(m.course.rel) for m in self.motions))


def home_joints(settings: Settings) -> np.ndarray:
    """The 13 joints at home, (13,) [rad]."""
    return np.r_[vp6242.HOME, settings.geometry.home_theta, 0.0]


def _lift(rel: np.ndarray, distance: float) -> np.ndarray:
    """Tool poses moved back along their own −z (off the surface) by `distance`."""
    out = rel.copy()
    out[:, :3, 3] -= distance * rel[:, :3, 2]
    return out


def _lift_states(
    motion: CourseMotion, at: int, chain: Chain, settings: Settings, retract: float, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Joint states of a straight lift-off from waypoint `at` of a course, (n, 13), with failure strings."""
    rel = motion.course.rel[at : at + 1]
    lifts = np.concatenate([_lift(rel, d) for d in np.linspace(0.0, retract, n)])
    top = np.repeat(motion.top[at : at + 1], n, axis=0)
    stage = np.full(n, motion.course.stage[at])
    targets = np.linalg.inv(chain.world_T_arm) @ chain.mandrel_world(top, stage) @ lifts
    track = arm_track(targets, motion.q[at, :6], chain.flange_T_tool, settings)
    return np.hstack([track.q, np.repeat(motion.q[at : at + 1, 6:], n, axis=0)]), track.failure


def _transit(
    q_a: np.ndarray, top_a: np.ndarray, q_b: np.ndarray, top_b: np.ndarray, n: int, settings: Settings
) -> tuple[np.ndarray, np.ndarray]:
    """A joint-space move between two lifted states: arm and stage linear, platform pose interpolated and
    solved by IK so that every intermediate platform pose is checked. Returns (n, 13) and failures."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    q = (1 - s) * q_a + s * q_b
    tops = interpolate_poses(top_a, top_b, n)
    ptrack = _platform_track(tops, settings)
    q[:, 6:12] = ptrack.theta
    return q, ptrack.failure


def build(
    courses: list[Course],
    chain: Chain,
    settings: Settings,
    program: ProgramSettings | None = None,
    speed: np.ndarray | None = None,
) -> Program:
    """Decompose and time a whole layup program.

    Args:
        courses: The courses in layup order.
        chain: Cell transforms.
        settings: Decomposition settings (mode, tolerances).
        program: Speeds, retract and control period.
        speed: Layup speed limit at each waypoint of the courses, concatenated in layup order,
            (sum of the courses' waypoints,) [m/s] (an external path's `speed_mm_s`); default:
            `program.speed` everywhere.
    """
    program = program or ProgramSettings()
    sizes = [len(c.rel) for c in courses]
    if speed is not None and np.shape(speed) != (sum(sizes),):
        raise ShapeError("speed", np.shape(speed), f"({sum(sizes)},), one per waypoint of the courses")
    course_speed = np.split(np.asarray(speed, float), np.cumsum(sizes)[:-1]) if speed is not None else None
    lim = program.limits
    q_prev = home_joints(settings)
    top_prev = np.asarray(settings.geometry.home)
    motions: list[CourseMotion] = []
    failures: list[WaypointFailure] = []
    # (q, arc, rel, course, speed)
    pieces: list[tuple[np.ndarray, np.ndarray, np.ndarray | None, int, float | np.ndarray]] = []
    for n, course in enumerate(courses):
        motion = decompose_course(course, chain, q_prev[:6], settings, top_prev)
        motions.append(motion)
        for i in np.flatnonzero(motion.failure != ""):
            failures.append(WaypointFailure(course=course.course_id, waypoint=int(i), reason=str(motion.failure[i])))
        if not motion.valid:
            continue
        approach, f_in = _lift_states(motion, 0, chain, settings, program.retract, 5)
        transit, f_tr = _transit(q_prev, top_prev, approach[-1], motion.top[0], program.transit_points, settings)
        for f in (*f_in, *f_tr):
            if f:
                failures.append(WaypointFailure(course=course.course_id, waypoint=-1, reason=f"approach: {f}"))
                break
        pieces.append(
            (np.vstack([transit, approach[::-1]]), np.zeros(len(transit) + len(approach)), None, -1, program.speed)
        )
        v = program.speed if course_speed is None else course_speed[n]
        pieces.append((motion.q, course.arc, course.rel, course.course_id, v))
        lift, f_out = _lift_states(motion, len(course.rel) - 1, chain, settings, program.retract, 5)
        if any(f_out):
            reason = f"lift-off: {f_out[f_out != ''][0]}"
            failures.append(WaypointFailure(course=course.course_id, waypoint=-1, reason=reason))
        pieces.append((lift, np.zeros(len(lift)), None, -1, program.speed))
        q_prev, top_prev = lift[-1], motion.top[-1]
    if program.return_home and pieces:
        back, f_back = _transit(
            q_prev,
            top_prev,
            home_joints(settings),
            np.asarray(settings.geometry.home),
            program.transit_points,
            settings,
        )
        if any(f_back):
            # The program must end at home: a return through a pose the platform cannot take fails it.
            failures.append(WaypointFailure(course=-1, waypoint=-1, reason=f"return home: {f_back[f_back != ''][0]}"))
        pieces.append((back, np.zeros(len(back)), None, -1, program.speed))

    ts: list[np.ndarray] = []
    qs, qds, layup, course_ids = [], [], [], []
    t0, timing_ok = 0.0, True
    for q, arc, rel, cid, v in pieces:
        timed = parametrize(q, arc, lim.vmax, lim.amax, speed=v, dt=program.control_dt)
        if timed.status is not TimingStatus.OK:
            timing_ok = False
            failures.append(WaypointFailure(course=cid, waypoint=-1, reason="timing: no feasible parametrisation"))
            continue
        start = 1 if ts else 0  # segments meet at rest at the same state: drop the duplicate sample
        ts.append(t0 + timed.t[start:])
        t0 = t0 + timed.duration
        qs.append(timed.q[start:])
        qds.append(timed.qd[start:])
        k = len(timed.t) - start
        layup.append(np.full(k, rel is not None))
        course_ids.append(np.full(k, cid))
    if not ts:
        empty = np.zeros((0, 13))
        return Program(
            np.zeros(0),
            empty,
            empty,
            np.zeros((0, 4, 4)),
            np.zeros((0, 4, 4)),
            np.zeros(0, bool),
            np.zeros(0, int),
            tuple(motions),
            tuple(failures),
            timing_ok,
        )
    q = np.vstack(qs)
    rel, top = planned_rel(q, chain, settings)
    return Program(
        t=np.concatenate(ts),
        q=q,
        qd=np.vstack(qds),
        rel=rel,
        top=top,
        layup=np.concatenate(layup),
        course=np.concatenate(course_ids),
        motions=tuple(motions),
        failures=tuple(failures),
        timing_ok=timing_ok,
    )


def planned_rel(q: np.ndarray, chain: Chain, settings: Settings) -> tuple[np.ndarray, np.ndarray]:
    """The tool-in-mandrel pose the planned joints give, (K, 4, 4), through the same chain as the model,
    and the platform top poses on the way, (K, 4, 4).

    At the waypoints it is the path itself (the IK is exact); between them it is the motion the joint
    splines command, e.g. an exact circle while the stage turns under a still roller, where interpolating
    the path's points would cut the chord.
    """
    tool = chain.world_T_arm @ vp6242.fk(q[:, :6], tool=chain.flange_T_tool)
    still = np.all(np.abs(q[:, 6:12] - q[:1, 6:12]) < 1e-12)
    if still:
        top0 = rss6.fk(q[:1, 6:12], T0=np.asarray(settings.geometry.home)[None], geometry=settings.geometry).pose
        top = np.repeat(top0, len(q), axis=0)
    else:
        top = _platform_fk_along(q[:, 6:12], settings)
    return np.linalg.inv(chain.mandrel_world(top, q[:, 12])) @ tool, top


def _platform_fk_along(theta: np.ndarray, settings: Settings) -> np.ndarray:
    """Platform poses along a crank trajectory, each solve started from the previous pose."""
    g = settings.geometry
    out = np.empty((len(theta), 4, 4))
    guess = np.asarray(g.home)[None]
    for start in range(0, len(theta), 256):
        block = theta[start : start + 256]
        sol = rss6.fk(block, T0=np.repeat(guess, len(block), axis=0), geometry=g)
        out[start : start + len(block)] = sol.pose
        guess = sol.pose[-1:]
    return out
