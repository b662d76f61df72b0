"""Near-miss clearance between the two machines: the arm side (arm and head) and the platform side
(platform, stage, chuck and mandrel), over a run's logged states.

For every logged state, the pairs whose bounding spheres come within the clearance are measured with
`mujoco.mj_geomDistance`; the closest approach of each pair under the clearance, without touching, is a
near miss (touching is a collision, which the runner reports at every physics step). Contact margins would
find them during the run at no extra pass, but MuJoCo 4 makes a pair inside its margin an active
constraint, which would push the machines apart before they touch.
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
) -> list[tuple[str, str, float, float]]:
    """Near misses over logged states.

    Args:
        model: The compiled cell.
        qpos: Logged positions, (K, nq).
        t: Their times, (K,) [s].
        clearance: Smallest allowed distance between the sides [m].
        skip: (ngeom, ngeom) bool pairs to leave out (the roller's segments on the mandrel).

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
    for k in range(len(qpos)):
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        gap = np.linalg.norm(data.geom_xpos[arm][:, None, :] - data.geom_xpos[plat][None, :, :], axis=-1)
        for i, j in zip(*np.nonzero((gap < reach) & allowed), strict=True):
            d = mujoco.mj_geomDistance(model, data, int(arm[i]), int(plat[j]), clearance, fromto)
            if 0.0 < d < clearance:
                entry = seen.setdefault((int(arm[i]), int(plat[j])), [float(t[k]), d])
                entry[1] = min(entry[1], d)
    return [(model.geom(a).name, model.geom(b).name, v[0], v[1]) for (a, b), v in seen.items()]
