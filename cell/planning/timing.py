"""Time parametrisation of joint paths with TOPP-RA (toppra): the fastest traversal within the joint
velocity and acceleration limits and the layup speed."""

from __future__ import annotations

import enum
import logging
from dataclasses import dataclass

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint

from cell.errors import ShapeError

logging.getLogger("toppra").setLevel(logging.WARNING)

_JOINT_TO_PATH = 1e-2  # [m/rad]: weight of joint travel in the spline parameter where the arc length stalls
_MAX_GRID = 1000  # TOPP-RA grid points; the constraints hold exactly at them


class TimingStatus(enum.Enum):
    OK = "ok"
    FAILED = "failed"  # toppra found no feasible parametrisation (e.g. a discontinuous joint path)


@dataclass(frozen=True)
class Timed:
    """A time-parametrised joint path.

    Attributes:
        status: Whether the parametrisation succeeded.
        duration: Traversal time [s].
        t: Sample times, (K,) [s], from 0 to `duration`.
        q: Joint positions at `t`, (K, dof).
        qd: Joint velocities at `t`, (K, dof).
        index: Fractional waypoint index reached at `t`, (K,): interpolate anything along the path with it.
    """

    status: TimingStatus
    duration: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    index: np.ndarray


def _segment_limits(speed: np.ndarray, s: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Path speed limit at each grid point, (G,) [m/s], from per-waypoint limits `speed` (M,) at spline
    parameters `s` (M,), non-decreasing.

    A segment between two waypoints is limited by the lower of its ends' speeds. TOPP-RA holds a limit at
    the grid points only, and with constant path acceleration between two grid points the speed there lies
    between its values at both: so each grid point takes the lowest limit of every segment that overlaps
    the grid intervals on either side of it, and no segment is then traversed faster than its limit.
    """
    seg = np.minimum(speed[:-1], speed[1:])
    lo = np.r_[-np.inf, grid[:-1]]
    hi = np.r_[grid[1:], np.inf]
    first = np.asarray(np.searchsorted(s[1:], lo, side="right"))  # the first segment ending after lo
    last = np.asarray(np.searchsorted(s[:-1], hi, side="left"))  # one past the last starting before hi
    # Every grid point's neighbourhood overlaps a segment of positive length (last > first).
    return np.array([seg[first[j] : last[j]].min() for j in range(len(grid))])


def parametrize(
    q: np.ndarray,
    arc: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    *,
    speed: float | np.ndarray,
    dt: float,
) -> Timed:
    """Time-optimal traversal of a waypoint path, sampled every `dt`.

    The path is a cubic spline through the waypoints against their arc length. The layup speed is a
    velocity limit on a pseudo-joint equal to the arc length, so the tool never moves faster than
    `speed` along the path while every joint stays within its limits. The path starts and ends at rest.

    Args:
        q: Joint waypoints, (M, dof) [rad].
        arc: Path length at each waypoint, (M,), non-decreasing [m]. Where it stalls (a stage turn about
            a point on the axis) the joints' own motion carries the spline parameter.
        vmax: Joint speed limits, (dof,) [rad/s].
        amax: Joint acceleration limits, (dof,) [rad/s²].
        speed: Path speed limit [m/s]: one for the whole path, or one per waypoint, (M,) (a segment is
            limited by the lower of its ends).
        dt: Sample period of the output [s].
    """
    q = np.asarray(q, dtype=float)
    arc = np.asarray(arc, dtype=float)
    if q.ndim != 2 or arc.shape != (q.shape[0],):
        raise ShapeError("q/arc", q.shape, "(M, dof) with arc (M,)")
    dof = q.shape[1]
    varying = np.ndim(speed) > 0
    if varying and np.shape(speed) != arc.shape:
        raise ShapeError("speed", np.shape(speed), f"a float or ({len(arc)},), one per waypoint")
    # Spline parameter: arc length, or joint travel scaled to metres where the tool does not move.
    step = np.maximum(np.diff(arc), _JOINT_TO_PATH * np.abs(np.diff(q, axis=0)).max(axis=1, initial=0.0))
    if q.shape[0] < 2 or step.sum() <= 0.0:
        return Timed(TimingStatus.OK, 0.0, np.zeros(1), q[:1].copy(), np.zeros_like(q[:1]), np.zeros(1))
    u = np.r_[0.0, np.cumsum(step)]
    keep = np.r_[True, step > 1e-12]
    index = np.arange(len(arc), dtype=float)[keep]
    scale = u[keep][-1]
    q, arc, u = q[keep], arc[keep], u[keep]
    s = u / scale
    # Two pseudo-joints ride along: the arc length (its speed limit is the layup speed) and the waypoint
    # index (unlimited), which tells where on the path each sample is.
    way = np.hstack([q, (arc - arc[0])[:, None], index[:, None]])
    path = toppra.SplineInterpolator(s, way)
    free = 1e9
    alim = np.vstack([np.c_[-amax, amax], [[-free, free], [-free, free]]])
    grid = s if len(s) <= _MAX_GRID else np.linspace(0.0, 1.0, _MAX_GRID)
    velocity: toppra.constraint.LinearConstraint
    if varying:
        at_grid = _segment_limits(np.asarray(speed, dtype=float), np.r_[0.0, np.cumsum(step)] / scale, grid)
        fixed = np.c_[-vmax, vmax]
        lookup = {float(g): v for g, v in zip(grid, at_grid, strict=True)}

        def vlim_at(x: float) -> np.ndarray:
            v = lookup[float(x)]  # toppra asks at the grid points only
            return np.vstack([fixed, [[-v, v], [-free, free]]])

        velocity = toppra.constraint.JointVelocityConstraintVarying(vlim_at)
    else:
        scalar = float(speed)
        velocity = toppra.constraint.JointVelocityConstraint(
            np.vstack([np.c_[-vmax, vmax], [[-scalar, scalar], [-free, free]]])
        )
    instance = toppra.algorithm.TOPPRA(
        [velocity, toppra.constraint.JointAccelerationConstraint(alim)],
        path,
        gridpoints=grid,
        parametrizer="ParametrizeConstAccel",
    )
    traj = instance.compute_trajectory(0.0, 0.0)
    if traj is None:
        return Timed(
            TimingStatus.FAILED, float("nan"), np.zeros(0), np.zeros((0, dof)), np.zeros((0, dof)), np.zeros(0)
        )
    duration = float(traj.duration)
    t = np.arange(0.0, duration, dt)
    t = np.append(t, duration) if t[-1] < duration - 1e-12 else t
    sampled = traj(t)
    qds = traj(t, 1)[:, :dof]
    qds[-1] = 0.0
    idx = np.clip(sampled[:, dof + 1], 0.0, index[-1])
    return Timed(TimingStatus.OK, duration, t, sampled[:, :dof], qds, idx)
