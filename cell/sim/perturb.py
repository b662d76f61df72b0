"""Perturbed cells: the nominal cell's `MjSpec` with its masses, servo gains, joint friction and tool offset
changed within bounds, for `cell run --perturb N` (`cell.study.robust`).

The controller keeps the nominal model (the runner's feed-forward comes from it, `runner.run(plant=...)`);
only the simulated plant changes. The bounds, their defaults and their reasons are in `scenarios/README.md`
(`[perturb]`). Each model is drawn from its own generator, seeded by (seed, model index), so model i
is the same whatever N.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from cell.errors import ModelError
from cell.sim.workcell import CellConfig, compose

#: The body the head hangs from the flange by: its offset in the flange frame is the tool's calibration.
HEAD_BODY = "arm/head/head"


class Sampling(enum.Enum):
    """How each perturbation is drawn inside its bounds.

    UNIFORM: uniformly in [lo, hi] (a sample of the spread a machine's parameters have).
    CORNERS: lo or hi with equal odds (the box's corners: where a response monotone in each parameter is
        worst; a worst-case flavour for few models).
    """

    UNIFORM = "uniform"
    CORNERS = "corners"


@dataclass(frozen=True)
class Bounds:
    """How far a perturbed model may stray from the nominal one.

    Attributes:
        mass: Relative mass change of every moving body, ± (0.1: ±10 %); its inertia scales with it.
        gain: Relative change of every position servo's kp and, independently, kv, ± (0.2: ±20 %).
        friction: Largest factor on every joint's friction loss (2.0: from 1× to 2×); >= 1.
        tool_offset: Length of the tool's calibration error, a shift of the head on the flange [m].
        sampling: Uniform in the bounds, or at their corners.
    """

    mass: float = 0.10
    gain: float = 0.20
    friction: float = 2.0
    tool_offset: float = 1e-4
    sampling: Sampling = Sampling.UNIFORM

    def as_dict(self) -> dict[str, object]:
        """The bounds in the scenario's `[perturb]` words and units."""
        return {
            "mass_pct": 100.0 * self.mass,
            "gain_pct": 100.0 * self.gain,
            "friction_factor": self.friction,
            "tool_offset_mm": 1e3 * self.tool_offset,
            "sampling": self.sampling.value,
        }


@dataclass(frozen=True)
class Draw:
    """One perturbed model: the factor on each nominal parameter and the tool offset.

    Attributes:
        index: Model number, 1..N.
        mass: Factor on each moving body's mass and inertia, by body name.
        kp: Factor on each position servo's stiffness, by actuator name.
        kv: Factor on each position servo's damping, by actuator name.
        friction: Factor on each joint's friction loss, by joint name (joints with friction only).
        tool_offset: Shift of the head in the flange frame, (3,) [m].
    """

    index: int
    mass: dict[str, float]
    kp: dict[str, float]
    kv: dict[str, float]
    friction: dict[str, float]
    tool_offset: np.ndarray

    def as_dict(self) -> dict[str, object]:
        """JSON-ready, the tool offset in mm."""
        return {
            "model": self.index,
            "mass_factor": self.mass,
            "kp_factor": self.kp,
            "kv_factor": self.kv,
            "friction_factor": self.friction,
            "tool_offset_mm": [1e3 * float(v) for v in self.tool_offset],
        }


def moving_bodies(model: mujoco.MjModel) -> list[int]:
    """Bodies with mass that are not welded to the world (the others carry no dynamics)."""
    return [b for b in range(1, model.nbody) if model.body_weldid[b] != 0 and model.body_mass[b] > 0]


def servos(model: mujoco.MjModel) -> list[int]:
    """Position servos: force = kp (ctrl - q) - kv q̇ on a joint (gain kp, bias -kp, -kv)."""
    return [
        a
        for a in range(model.nu)
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        and model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
        and model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE
        and model.actuator_biasprm[a, 1] < 0
        and model.actuator_biasprm[a, 1] == -model.actuator_gainprm[a, 0]
    ]


def frictional_joints(model: mujoco.MjModel) -> list[int]:
    """Joints with a friction loss (on their first degree of freedom)."""
    return [j for j in range(model.njnt) if model.dof_frictionloss[model.jnt_dofadr[j]] > 0]


def draw(model: mujoco.MjModel, bounds: Bounds, seed: int, index: int) -> Draw:
    """Draw model `index`'s perturbation of the nominal compiled `model`.

    The generator is seeded by (seed, index) and always consumes the same numbers, so zero bounds give
    factors of exactly 1 and a zero offset, and model i does not depend on how many are drawn.
    """
    rng = np.random.default_rng([seed, index])
    bodies, acts, joints = moving_bodies(model), servos(model), frictional_joints(model)

    def unit(n: int) -> np.ndarray:  # in [-1, 1]
        u = rng.uniform(-1.0, 1.0, n)
        return np.where(u < 0, -1.0, 1.0) if bounds.sampling is Sampling.CORNERS else u

    mass = 1.0 + bounds.mass * unit(len(bodies))
    kp = 1.0 + bounds.gain * unit(len(acts))
    kv = 1.0 + bounds.gain * unit(len(acts))
    friction = 1.0 + (bounds.friction - 1.0) * 0.5 * (1.0 + unit(len(joints)))
    direction = rng.normal(size=3)
    offset = bounds.tool_offset * direction / np.linalg.norm(direction)
    return Draw(
        index=index,
        mass={model.body(b).name: float(f) for b, f in zip(bodies, mass, strict=True)},
        kp={model.actuator(a).name: float(f) for a, f in zip(acts, kp, strict=True)},
        kv={model.actuator(a).name: float(f) for a, f in zip(acts, kv, strict=True)},
        friction={model.joint(j).name: float(f) for j, f in zip(joints, friction, strict=True)},
        tool_offset=offset,
    )


def apply(spec: mujoco.MjSpec, nominal: mujoco.MjModel, perturbation: Draw) -> None:
    """Edit `spec` (the nominal cell's, as `workcell.compose` returns it) into the perturbed plant.

    - Mass: each geom of a body (or its explicit inertial) is scaled, so mass and inertia scale together
      and the centre of mass stays. Gravity compensation stays the nominal weight (the arm's controller
      compensates the masses it was given, not the real ones): gravcomp is divided by the factor.
    - Gains: kp (gain and bias) and kv are set explicitly from the nominal compiled values (a servo defined
      by `dampratio` gets its compiled kv times the factor).
    - Friction: each joint's friction loss times its factor.
    - Tool: the head's body shifted on the flange by the offset (the roller and the tool site with it).

    Raises:
        ModelError: The spec does not hold an element the draw names.
    """
    try:
        for name, f in perturbation.mass.items():
            body = spec.body(name)
            if body.explicitinertial:
                body.mass *= f
                body.inertia = np.asarray(body.inertia) * f
                body.fullinertia = np.asarray(body.fullinertia) * f
            for geom in body.geoms:
                if math.isnan(geom.mass):
                    geom.density *= f
                else:
                    geom.mass *= f
            if body.gravcomp:
                body.gravcomp /= f
        for name, f in perturbation.kp.items():
            a = nominal.actuator(name).id
            act = spec.actuator(name)
            kp = f * float(nominal.actuator_gainprm[a, 0])
            act.gainprm[0] = kp
            act.biasprm[1] = -kp
            act.biasprm[2] = perturbation.kv[name] * float(nominal.actuator_biasprm[a, 2])
        for name, f in perturbation.friction.items():
            spec.joint(name).frictionloss *= f
        head = spec.body(HEAD_BODY)
        head.pos = np.asarray(head.pos) + perturbation.tool_offset
    except (KeyError, AttributeError, TypeError) as exc:
        raise ModelError(f"cannot perturb the cell: {exc}") from None


def plant(config: CellConfig, perturbation: Draw) -> mujoco.MjModel:
    """The perturbed cell, compiled: the nominal composition of `config` with `apply`'s edits."""
    spec, nominal = compose(config)
    apply(spec, nominal, perturbation)
    try:
        return spec.compile()
    except Exception as exc:  # MuJoCo raises a bare ValueError naming the problem
        raise ModelError(f"the perturbed cell (model {perturbation.index}) does not compile: {exc}") from None
