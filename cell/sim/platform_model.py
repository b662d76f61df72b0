"""The 6-RSS platform's MJCF for any `cell.robots.rss6.Geometry`, built with `mujoco.MjSpec`.

`models/rss6/rss6.xml` is the template: it holds the mechanism's topology (six crank-rod chains closed by
``connect`` equalities), the default classes with every physical constant and its source (servos,
armatures, damping, solver settings, materials), the actuators, sensors, contact pairs and exclusions, and
the numbers of the reference layout (docs/spec.md §3). `spec` loads it and sets every number that depends
on the geometry: anchors, crank frames and lengths, rod frames and lengths, the plate, the motors around
the base, the ball-joint cone limits and the ``home`` keyframe. ``spec(rss6.REFERENCE)`` is the XML file
itself (tests/unit/sim/test_platform_model.py compares them), so the file stays the documented, loadable
model of the reference layout (``models/rss6/scene.xml`` includes it) and a scenario's ``[platform]`` table
changes the geometry without a second copy of the physics.

Cone limits (docs/spec.md §3, `rss6.ik`): a ball joint's MJCF ``range`` bounds its total rotation from the
reference, the rod's idle spin included, and the IK's limits are not of that form: the rod end at the
crank tip limits the rod's angle out of the crank's plane of motion (a band, the pin turning freely with
the crank) and the top joint is a ``connect`` equality, with no joint to carry a limit. So each limit is a
limited spatial tendon between two sites at distance ℓ from the ball's centre, one on each side, whose
length is a function of the joint's angle only (`cone_tendon_ranges`): the MJCF limit is the IK's, exactly,
and the spin does not count.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from cell.errors import ModelError
from cell.robots import rss6

#: The template: the reference layout's model.
TEMPLATE_XML = rss6.MODEL_XML

#: Reference sizes of the parts whose size follows the geometry; each is scaled from these.
_REF = rss6.REFERENCE
_REF_BASE_RADIUS = rss6.circumradius(_REF.b, _REF.d)
_REF_TOP_RADIUS = rss6.circumradius(_REF.a, _REF.c)
#: The deck (100 mm radius) stands inside the anchor circle by the reference's 28.58 mm, the floor plate
#: (210 mm) outside it by 81.42 mm, clear of the motors' ends (72 mm out).
_DECK_INSET = _REF_BASE_RADIUS - 0.100
_FLOOR_MARGIN = 0.210 - _REF_BASE_RADIUS
#: The plate (125 mm radius, 2.0 kg of 15 mm aluminium) overhangs the top anchors by 19.17 mm.
_PLATE_MARGIN = 0.125 - _REF_TOP_RADIUS
_PLATE_MASS = 2.0
#: The motors sit on the radial crank axes from 12 mm to 72 mm outside the anchor, their brackets at 42 mm
#: out and 36 mm below the axes.
_MOTOR_SPAN = (0.012, 0.072)
_BRACKET_OUT, _BRACKET_DOWN = 0.042, 0.036
#: Crank arm 0.1 kg per 40 mm and rod tube 0.08 kg per 160 mm: the same sections at another length.
_ARM_MASS_PER_M = 0.1 / 0.040
_ROD_MASS_PER_M = 0.08 / 0.160
#: The rod's collision capsule is the rod less its 12 mm ball housings at each end.
_ROD_END = 0.012
#: The ball stud from the top joint centre up to the plate's underside.
_STUD = 0.010
#: Distance ℓ of a cone tendon's sites from the ball's centre, as a fraction of L.
CONE_SITE_FRACTION = 0.25


def _rod_frame(n: np.ndarray) -> np.ndarray:
    """(3, 3) rod body frame in its crank's frame: z along the rod n, x = ẑ_crank × n (horizontal in the
    crank's frame), as models/rss6/rss6.xml has it."""
    x = np.cross([0.0, 0.0, 1.0], n)
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(n, x), n))


def _quat(R: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternion of a rotation matrix, w ≥ 0."""
    q = Rotation.from_matrix(R).as_quat(scalar_first=True)
    return q if q[0] >= 0 else -q


def cone_tendon_ranges(geometry: rss6.Geometry) -> dict[str, tuple[float, float]]:
    """Length ranges [m] of the two cone tendons of a leg (the same for every leg).

    ``top``: sites P − ℓ n (on the rod) and P + ℓ s (on the platform, s the socket axis) are 2ℓ cos(φ/2)
    apart, φ the rod's angle from its socket: φ ≤ cone_top ⟺ length ≥ 2ℓ cos(cone_top / 2). The upper
    end, 3ℓ, is never reached (both sites are ℓ from the ball's centre).
    ``end``: sites B + ℓ n (rod) and B + ℓ a (crank, a its hinge axis) are ℓ √(2 (1 − n·a)) apart: the
    misalignment |n·a| ≤ sin(cone_bottom) ⟺ ℓ √(2 (1 − sin cone_bottom)) ≤ length ≤ ℓ √(2 (1 + sin cone_bottom)).
    """
    ell = CONE_SITE_FRACTION * geometry.L
    top = 2.0 * ell * np.cos(0.5 * geometry.cone_top)
    s = np.sin(geometry.cone_bottom)
    return {
        "top": (float(top), 3.0 * ell),
        "end": (float(ell * np.sqrt(2.0 * (1.0 - s))), float(ell * np.sqrt(2.0 * (1.0 + s)))),
    }


def spec(geometry: rss6.Geometry = rss6.REFERENCE) -> mujoco.MjSpec:
    """The platform model of a geometry, assembled at its home, as an `MjSpec` (not compiled).

    Args:
        geometry: The platform's dimensions and limits; its home must have every crank at θ = 0 (the
            level home of `rss6.Geometry` without ``home_height``), where the model is assembled.

    Returns:
        The spec of models/rss6/rss6.xml with every geometric number set from ``geometry``.

    Raises:
        ModelError: The template does not load, or the geometry's home is not at θ = 0.
    """
    theta = np.asarray(geometry.home_theta)
    if np.abs(theta).max() > 1e-9:
        raise ModelError(
            f"the platform model is assembled with every crank at θ = 0; this geometry's home has cranks at "
            f"{np.round(np.rad2deg(theta), 3).tolist()} deg (leave home_height unset for the level home)"
        )
    try:
        s = mujoco.MjSpec.from_file(str(TEMPLATE_XML))
    except Exception as exc:  # MuJoCo raises a bare ValueError naming the XML problem
        raise ModelError(f"{TEMPLATE_XML}: cannot load the platform template: {exc}") from None
    g = geometry
    assert g.crank_zeros is not None and g.crank_axes is not None  # set by Geometry.__post_init__
    base_radius = rss6.circumradius(g.b, g.d)
    top_radius = rss6.circumradius(g.a, g.c)
    deck = base_radius - _DECK_INSET
    floor = base_radius + _FLOOR_MARGIN
    for name in ("deck", "deck_collision"):
        _set_radius(s.geom(name), deck)
    for name in ("floor_plate", "floor_plate_collision"):
        _set_radius(s.geom(name), floor)

    n_home = rss6.rod_directions(g.home[None], theta[None], g)[0]
    ell = CONE_SITE_FRACTION * g.L
    lo, hi = g.crank_limits
    arm = np.array([0.0, 0.0, 0.0, g.r, 0.0, 0.0])
    for k in range(6):
        i = k + 1
        radial = g.base[k] / np.linalg.norm(g.base[k])
        for name in (f"motor{i}", f"motor{i}_collision"):
            s.geom(name).fromto = np.r_[g.base[k] + _MOTOR_SPAN[0] * radial, g.base[k] + _MOTOR_SPAN[1] * radial]
        bracket = s.geom(f"bracket{i}")
        bracket.pos = g.base[k] + _BRACKET_OUT * radial - [0.0, 0.0, _BRACKET_DOWN]
        bracket.alt.zaxis = radial

        crank = s.body(f"crank{i}")
        world_R_crank = np.column_stack((g.crank_zeros[k], g.crank_planes[k], g.crank_axes[k]))
        crank.pos = g.base[k]
        crank.quat = _quat(world_R_crank)
        s.joint(f"crank{i}").range = (lo, hi)
        s.actuator(f"crank{i}").ctrlrange = (lo, hi)
        s.geom(f"crank{i}_arm").fromto = arm
        s.geom(f"crank{i}_arm").mass = _ARM_MASS_PER_M * g.r
        s.geom(f"crank{i}_collision").fromto = arm
        s.site(f"crank{i}_tip").pos = (g.r, 0.0, 0.0)
        s.site(f"crank{i}_cone").pos = (g.r, 0.0, ell)

        rod = s.body(f"rod{i}")
        rod.pos = (g.r, 0.0, 0.0)
        rod.quat = _quat(_rod_frame(world_R_crank.T @ n_home[k]))
        s.geom(f"rod{i}_tube").fromto = (0.0, 0.0, 0.0, 0.0, 0.0, g.L)
        s.geom(f"rod{i}_tube").mass = _ROD_MASS_PER_M * g.L
        s.geom(f"rod{i}_collision").fromto = (0.0, 0.0, _ROD_END, 0.0, 0.0, g.L - _ROD_END)
        s.geom(f"rod{i}_ball_top").pos = (0.0, 0.0, g.L)
        s.site(f"rod{i}_tip").pos = (0.0, 0.0, g.L)
        s.site(f"rod{i}_cone_bottom").pos = (0.0, 0.0, ell)
        s.site(f"rod{i}_cone_top").pos = (0.0, 0.0, g.L - ell)

        s.site(f"anchor{i}").pos = g.top[k]
        s.site(f"anchor{i}_cone").pos = g.top[k] + ell * g.top_sockets[k]
        s.geom(f"stud{i}").fromto = np.r_[g.top[k], g.top[k] + [0.0, 0.0, _STUD]]
        for side, (length_lo, length_hi) in cone_tendon_ranges(g).items():
            s.tendon(f"cone{i}_{side}").range = (length_lo, length_hi)

    s.body("platform").pos = (0.0, 0.0, g.home_height)
    plate = top_radius + _PLATE_MARGIN
    for name in ("plate", "plate_collision"):
        _set_radius(s.geom(name), plate)
    s.geom("plate").mass = _PLATE_MASS * (plate / (_REF_TOP_RADIUS + _PLATE_MARGIN)) ** 2

    key = s.key("home")
    key.qpos = _assembled_qpos(s)
    key.ctrl = theta
    return s


def _set_radius(geom: mujoco.MjsGeom, radius: float) -> None:
    """A cylinder's radius [m], its half-height kept."""
    size = np.array(geom.size)
    size[0] = radius
    geom.size = size


def _assembled_qpos(s: mujoco.MjSpec) -> np.ndarray:
    """qpos0 of the spec (the XML assembly, which is home)."""
    try:
        model = s.compile()
    except Exception as exc:
        raise ModelError(f"the platform model does not compile: {exc}") from None
    return model.qpos0.copy()


def model(geometry: rss6.Geometry = rss6.REFERENCE) -> mujoco.MjModel:
    """`spec` compiled."""
    return spec(geometry).compile()
