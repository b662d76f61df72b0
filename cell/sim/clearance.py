"""Near-miss clearance between the two machines: the arm side (arm and head) and the platform side
(platform, stage, chuck and mandrel), over a run, at every physics step.

For every logged state, the pairs whose bounding spheres come within the clearance are measured with
`mujoco.mj_geomDistance`; the closest approach of each pair under the clearance, without touching, is a
near miss (touching is a collision, which the runner reports at every physics step). Between two logged
states (a control step, ``substeps`` physics steps) a pair may pass closer than at either, as a head passes
over an edge: where a pair's distance at a logged state is within the clearance plus how far its two geoms
moved over the step before it (their centres' travel plus their bounding radius times their turn), the
physics steps in between are measured too, on states interpolated between the two logged ones
(`mj_differentiatePos` / `mj_integratePos`: exact for the joints' constant-velocity motion over one
step, within microns of the simulated states). Contact margins would find them during the run at no extra
pass, but MuJoCo 4 makes a pair inside its margin an active constraint, which would push the machines
apart before they touch (checked: a sphere 1 mm inside a 2 mm margin and gap is pushed out).
"""

from __future__ import annotations

import mujoco
import numpy as np

#: Name prefixes of the two sides (geoms of the composed cell, `cell.sim.workcell`).
ARM_SIDE = "arm/"
PLATFORM_SIDE = "platform/"


def side_geoms(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Colliding geoms of the arm side, (a,), and of the platform side, (p,), that could touch each other."""
    arm, plat = [], []
    for g in range(model.ngeom):
        if not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue
        name = model.geom(g).name
        if name.startswith(ARM_SIDE):
            arm.append(g)
        elif name.startswith(PLATFORM_SIDE):
            plat.append(g)
    arm_a, plat_a = np.array(arm, dtype=int), np.array(plat, dtype=int)
    ct, ca = model.geom_contype, model.geom_conaffinity
    can = ((ct[arm_a][:, None] & ca[plat_a][None, :]) | (ct[plat_a][None, :] & ca[arm_a][:, None])) != 0
    keep_a, keep_p = can.any(axis=1), can.any(axis=0)
    return arm_a[keep_a], plat_a[keep_p]


def near_misses(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    t: np.ndarray,
    clearance: float,
    skip: np.ndarray | None = None,
    substeps: int = 1,
) -> list[tuple[str, str, float, float]]:
    """Near misses over a run from its logged states.

    Args:
        model: The compiled cell.
        qpos: Logged positions, (K, nq).
        t: Their times, (K,) [s].
        clearance: Smallest allowed distance between the sides [m].
        skip: (ngeom, ngeom) bool pairs to leave out (the roller's segments on the mandrel).
        substeps: Physics steps per logged step: a pair that may dip under the clearance between two logged
            states is measured at each of them too (interpolated).

    Returns:
        (geom1, geom2, first time [s], closest distance [m]) per pair that came within `clearance` at a
        positive distance.
    """
    if clearance <= 0.0 or len(qpos) == 0:
        return []
    arm, plat = side_geoms(model)
    allowed = np.ones((len(arm), len(plat)), dtype=bool)
    if skip is not None:
        allowed &= ~skip[np.ix_(arm, plat)]
    data = mujoco.MjData(model)
    reach = model.geom_rbound[arm][:, None] + model.geom_rbound[plat][None, :] + clearance
    fromto = np.zeros(6)
    seen: dict[tuple[int, int], list[float]] = {}

    def measure(i: int, j: int, when: float, distmax: float) -> float:
        d = mujoco.mj_geomDistance(model, data, int(arm[i]), int(plat[j]), distmax, fromto)
        if 0.0 < d < clearance:
            entry = seen.setdefault((int(arm[i]), int(plat[j])), [when, d])
            entry[0], entry[1] = min(entry[0], when), min(entry[1], d)
        return d

    velocity = np.zeros(model.nv)
    previous: tuple[np.ndarray, np.ndarray] | None = None
    for k in range(len(qpos)):
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        pos, rot = data.geom_xpos.copy(), data.geom_xmat.reshape(-1, 3, 3).copy()
        # How far each geom's points moved over the step before this state (none for the first).
        moved = np.zeros(model.ngeom)
        if previous is not None:
            turn = np.einsum("gij,gij->g", rot, previous[1])  # trace(R_prev^T R) = 1 + 2 cos(angle)
            angle = np.arccos(np.clip(0.5 * (turn - 1.0), -1.0, 1.0))
            moved = np.linalg.norm(pos - previous[0], axis=1) + model.geom_rbound * angle
        slack = moved[arm][:, None] + moved[plat][None, :]
        gap = np.linalg.norm(pos[arm][:, None, :] - pos[plat][None, :, :], axis=-1)
        between = []
        for i, j in zip(*np.nonzero((gap < reach + slack) & allowed), strict=True):
            d = measure(i, j, float(t[k]), clearance + slack[i, j])
            if k > 0 and substeps > 1 and d < clearance + slack[i, j]:
                between.append((i, j))
        if between:  # the physics steps since the last logged state, interpolated
            mujoco.mj_differentiatePos(model, velocity, 1.0, qpos[k - 1], qpos[k])
            for s in range(1, substeps):
                frac = s / substeps
                data.qpos[:] = qpos[k - 1]
                mujoco.mj_integratePos(model, data.qpos, velocity, frac)
                mujoco.mj_kinematics(model, data)
                for i, j in between:
                    measure(i, j, float(t[k - 1] + frac * (t[k] - t[k - 1])), clearance)
        previous = (pos, rot)
    return [(model.geom(a).name, model.geom(b).name, v[0], v[1]) for (a, b), v in seen.items()]
