"""Per-step checks of a layup: roller normality, roller axis, contact distance, tracking, collisions, the
closed chains and MuJoCo warnings.

The geometric checks are batched over the logged control steps (`geometric`, at the roller's centre, and
`across_width`, under every segment that lays a tow, from its contacts); the physics checks read the
live `MjData` (`collisions`, `cell.robots.chains.chain_residual`, `cell.faults.warnings`). `step` runs
all of them on one state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from cell import faults
from cell.robots import chains, rss6
from cell.sim import roller

if TYPE_CHECKING:  # annotations only: the checks load neither the mandrels nor the composer
    from cell.mandrels import Mandrel
    from cell.sim.workcell import Workcell


@dataclass(frozen=True)
class GeometricChecks:
    """Roller checks over K steps (NaN where not applicable).

    Attributes:
        normal_error_deg: (K,) angle between z_tool and the inward surface normal at the closest point.
        axis_error_deg: (K,) deviation of the roller axis y_tool from perpendicular to the path tangent.
        contact_error_mm: (K,) signed distance of the contact line from the surface (+ = above it), less
            the standoff its rigid segment has there by the part's shape (`site_standoff`).
        tracking_error_mm: (K,) distance of the simulated contact point from its target (`geometric`), in
            the mandrel frame.
    """

    normal_error_deg: np.ndarray
    axis_error_deg: np.ndarray
    contact_error_mm: np.ndarray
    tracking_error_mm: np.ndarray
    #: Across the width (`across_width`): (K, n) per roller segment, NaN where it lays no tow; None when
    #: the segments were not logged.
    segment_normal_error_deg: np.ndarray | None = None
    segment_contact_error_mm: np.ndarray | None = None


def across_width(
    mandrel: Mandrel,
    tool_rel: np.ndarray,
    target_rel: np.ndarray,
    gap: np.ndarray,
    contact: np.ndarray,
    laid: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The roller checks under every segment that lays a tow, at the segments' own contacts with the
    mandrel (`cell.sim.runner` logs the deepest of each segment at every control step): (K, n) normal
    error [deg] and contact error [mm], NaN where a segment lays no tow or touches nothing (a laid
    segment that touches nothing fails `segment_contact`).

    The contact error is the signed distance from the part's true surface (as at the centre) of the
    segment's surface at its contact: MuJoCo's contact point (midway between the segment and the mandrel's
    collision geometry) moved half the contact distance along the part's normal. On an exact collision
    geometry it is the contact's distance (negative: the soft contact's penetration); on a convex
    decomposition it adds the pieces' deviation from the part there.

    The normal error is the angle between the part's normal at the segment's contact point, seen from the
    tool, and the part's normal at the same point of the planned tool (the contact point carried from the
    simulated tool pose to the planned one), seen from the planned tool: the part's own normals (exact or
    smooth, as at the centre; not MuJoCo's contact normal, which its convex solver gives to about
    0.05 deg). A wide roller on a doubly curved or twisted part is not normal to it under its outer
    segments by the part's shape (2.1 deg of lead under the outer tows of a 38 mm roller on the 400 mm
    twist, and a segment on a dome touches it at its inner end); that is the plan's, the same in both
    frames, and the roller conformity judges it. What remains is the execution's error under each
    segment: the tool's tilt, and the turn of the part between where a segment touches and where the plan
    has that point (the tool's tracking error, amplified under the outer segments of a curved part).

    Args:
        tool_rel: Simulated tool poses in the mandrel frame, (K, 4, 4).
        target_rel: Planned tool poses in the mandrel frame, (K, 4, 4).
        gap: (K, n) each segment's deepest contact distance with the mandrel [m], NaN without one.
        contact: (K, n, 3) where that contact is, in the mandrel frame [m].
        laid: (K, n) bool, the segments that lay a tow at each step.
    """
    out_n, out_c = np.full(gap.shape, np.nan), np.full(gap.shape, np.nan)
    rows, segs = np.nonzero(laid & np.isfinite(gap))
    if not len(rows):
        return out_n, out_c
    patches = tuple(mandrel.layup_patches)
    touched = mandrel.query(contact[rows, segs], patches=patches)
    actual = touched.normal
    # The contact point as the tool sees it, carried to the planned tool pose.
    offset = np.einsum("kji,kj->ki", tool_rel[rows, :3, :3], contact[rows, segs] - tool_rel[rows, :3, 3])
    under = target_rel[rows, :3, 3] + np.einsum("kij,kj->ki", target_rel[rows, :3, :3], offset)
    planned = mandrel.query(under, signed=False, patches=patches).normal
    seen = np.einsum("kji,kj->ki", tool_rel[rows, :3, :3], actual)  # in the tool frame
    meant = np.einsum("kji,kj->ki", target_rel[rows, :3, :3], planned)  # in the planned tool frame
    out_n[rows, segs] = np.degrees(_angle(seen, meant))
    # MuJoCo's contact point is midway between the segment and the mandrel's collision geometry: the
    # segment's surface is half the contact distance from it, along the part's normal.
    out_c[rows, segs] = 1e3 * (touched.distance + 0.5 * gap[rows, segs])
    return out_n, out_c


def geometric(
    mandrel: Mandrel, tool_rel: np.ndarray, target_rel: np.ndarray, segments: roller.Roller | None = None
) -> GeometricChecks:
    """Checks of the roller against the mandrel and the path.

    With the roller's ``segments``, the contact line's target is where the plan puts it when the segment
    that carries it rests on the part (`site_standoff`): raised off the path point where the part curves
    up across that segment. Without them, the path point itself.

    Args:
        mandrel: A `cell.mandrels` mandrel (its `query(points)` gives closest points and outward normals).
        tool_rel: Simulated tool poses in the mandrel frame, (K, 4, 4).
        target_rel: Path targets in the mandrel frame, (K, 4, 4).
        segments: The roller's segments (`cell.sim.roller.Roller`) or None.
    """
    pos = tool_rel[:, :3, 3]
    # The closest point on the layup surface: at a plate's edge the closest point of the whole solid may
    # fall on a side face, whose normal says nothing about the roller on the top.
    q = mandrel.query(pos, patches=tuple(mandrel.layup_patches))
    normal = np.degrees(_angle(tool_rel[:, :3, 2], -q.normal))
    # The roller axis should be perpendicular to the tangent: its error is 90° minus their angle.
    axis = np.abs(90.0 - np.degrees(_angle(tool_rel[:, :3, 1], target_rel[:, :3, 0])))
    lift = np.zeros(len(pos)) if segments is None else site_standoff(mandrel, target_rel, segments)
    # Raised off the part: against z_tool, which points into it.
    expected = target_rel[:, :3, 3] - lift[:, None] * target_rel[:, :3, 2]
    tracking = 1e3 * np.linalg.norm(pos - expected, axis=1)
    return GeometricChecks(
        normal_error_deg=normal,
        axis_error_deg=axis,
        contact_error_mm=1e3 * (q.distance - lift),
        tracking_error_mm=tracking,
    )


def site_standoff(mandrel: Mandrel, target_rel: np.ndarray, segments: roller.Roller) -> np.ndarray:
    """How far the roller's contact site stands above the part when the plan's roller line rests on it,
    (K,) [m].

    The site is on the middle segment (`cell.sim.roller.CONTACT_SITE`) at y_tool = 0: for an even count
    at that segment's inner end. A segment is a rigid cylinder on its own slide: it rests on the part
    where the part comes highest under it, so where the part curves up across it (concave across the
    roller) it touches at its outer end and the site stands off by the part's rise between them (0.07 mm
    for a 6.35 mm segment on a part curved at 290 mm across it; the silicone cover closes that, as the
    plan's roller conformity judges, but a rigid segment does not). This is that rise along the planned
    roller line (the path point and y_tool), sampled at 9 points across the segment.
    """
    n = segments.segments
    half = 0.5 * (segments.width / n - roller.SEGMENT_GAP)
    across = segments.centres()[n // 2] + np.linspace(-half, half, 9)
    k = len(target_rel)
    line = target_rel[:, None, :3, 3] + across[None, :, None] * target_rel[:, None, :3, 1]
    patches = tuple(mandrel.layup_patches)
    under = mandrel.query(line.reshape(-1, 3), patches=patches).distance.reshape(k, len(across))
    at = mandrel.query(target_rel[:, :3, 3], patches=patches).distance
    return np.maximum(at - under.min(axis=1), 0.0)


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between row vectors [rad]; atan2 keeps full precision near 0 and π, unlike arccos."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))


def collisions(
    model: mujoco.MjModel, data: mujoco.MjData, skip: np.ndarray | None = None
) -> list[tuple[str, str, float]]:
    """Every active contact as (geom1, geom2, distance [m]), but the roller's segments on the mandrel.

    The segments press on the mandrel (`cell.sim.roller`): that contact is compaction. Any other contact
    is a collision.

    Args:
        skip: (ngeom, ngeom) bool pairs to leave out; default `cell.sim.roller.compaction_pairs(model)`.
    """
    skip = roller.compaction_pairs(model) if skip is None else skip
    geom, dist = data.contact.geom, data.contact.dist
    # A contact found in a geom's detection buffer (MuJoCo's gap) but short of its margin is not active:
    # the segments look from `roller.SEGMENT_GAP_BUFFER` away.
    active = data.contact.exclude == 0
    return [
        (geom_label(model, geom[i, 0]), geom_label(model, geom[i, 1]), float(dist[i]))
        for i in np.flatnonzero(~skip[geom[:, 0], geom[:, 1]] & active)
    ]


def geom_label(model: mujoco.MjModel, geom: int) -> str:
    """A geom's name, or `body#index` for an unnamed geom."""
    name = model.geom(geom).name
    return name or f"{model.body(model.geom_bodyid[geom]).name}#{geom}"


@dataclass(frozen=True)
class StepReport:
    """All checks on one state."""

    geometric: GeometricChecks
    collisions: list[tuple[str, str, float]]
    chain_residual: float
    warnings: dict[str, int]


def step(
    model: mujoco.MjModel, data: mujoco.MjData, mandrel: Mandrel, tool_rel: np.ndarray, target_rel: np.ndarray
) -> StepReport:
    """Every check on the current state, with the tool and target poses in the mandrel frame, (4, 4)."""
    geo = geometric(mandrel, tool_rel[None], target_rel[None])
    return StepReport(geo, collisions(model, data), chains.chain_residual(model, data), faults.warnings(data))


def static_collisions(
    cell: Workcell, q: np.ndarray, top: np.ndarray, every: int = 1
) -> list[tuple[int, str, str, float]]:
    """Collisions of the cell placed (not simulated) at joint states, for planning before a run.

    Args:
        cell: A `cell.sim.workcell.Workcell`.
        q: Joint states, (M, 13) [rad] (arm, cranks, stage).
        top: Platform top poses that close the chains at those cranks, (M, 4, 4).
        every: Check every n-th state only.

    Returns:
        (state index, geom1, geom2, distance [m]) per contact.
    """
    model = cell.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    skip = roller.compaction_pairs(model)
    out: list[tuple[int, str, str, float]] = []
    for i in range(0, len(q), every):
        data.qpos[cell.arm_qpos] = q[i, :6]
        data.qpos[cell.stage_qpos] = q[i, 12]
        rss6.set_configuration(model, data, top[i], cell.config.geometry, theta=q[i, 6:12], prefix="platform/")
        out.extend((i, a, b, d) for a, b, d in collisions(model, data, skip))
    return out
