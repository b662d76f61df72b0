"""The analytic mandrels of the paper's case study: plane plate, bowl and Y-shape (paper section 5)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import mujoco
import numpy as np
import trimesh

from cell.errors import ConfigError, ModelError
from cell.mandrels.base import (
    ON_SURFACE,
    Mandrel,
    add_collision_geom,
    add_geom_pair,
    add_mesh_asset,
    add_visual_geom,
)
from cell.mandrels.meshing import chain_edges, fan_faces, grid_faces, make_solid, orient_outward, strip_faces
from cell.mandrels.patches import AnnulusPatch, CylinderPatch, Patch, RectPatch, SpherePatch
from cell.math import as_batch

_Z = (0.0, 0.0, 1.0)


def _positive(name: str, value: float) -> None:
    if not (np.isfinite(value) and value > 0):
        raise ConfigError(None, name, value, "a finite length > 0 [m]")


def _circle(centre: np.ndarray, e1: np.ndarray, e2: np.ndarray, radius: float, n: int) -> np.ndarray:
    t = np.linspace(0.0, 2 * np.pi, n + 1)
    return centre + radius * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2)


def _segments(length: float, resolution: float, minimum: int = 1) -> int:
    return max(minimum, int(np.ceil(length / resolution)))


@dataclass(frozen=True, eq=False)
class Plate(Mandrel):
    """Plane plate: a box ``length`` x ``width`` x ``thickness`` [m] standing on its bottom face.

    Frame: origin at the centre of the bottom face, x along ``length``, z up. The layup surface is the
    top face z = thickness, parametrised as ``point(x, y)`` with x in [-length/2, length/2] and y in
    [-width/2, width/2]. Patches: top, side_xp, side_xn, side_yp, side_yn, bottom. MuJoCo: one box (exact).
    """

    length: float = 0.200
    width: float = 0.200
    thickness: float = 0.010
    kind: ClassVar[str] = "plane"

    def __post_init__(self) -> None:
        for k in ("length", "width", "thickness"):
            _positive(k, getattr(self, k))

    def _patches(self) -> tuple[Patch, ...]:
        a, b, t = self.length / 2, self.width / 2, self.thickness
        x, y, z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), _Z
        return (
            RectPatch("top", True, (0.0, 0.0, t), x, y, a, b),
            RectPatch("side_xp", False, (a, 0.0, t / 2), y, z, b, t / 2),
            RectPatch("side_xn", False, (-a, 0.0, t / 2), z, y, t / 2, b),
            RectPatch("side_yp", False, (0.0, b, t / 2), z, x, t / 2, a),
            RectPatch("side_yn", False, (0.0, -b, t / 2), x, z, a, t / 2),
            RectPatch("bottom", False, (0.0, 0.0, 0.0), y, x, b, a),
        )

    def contains(self, points: np.ndarray) -> np.ndarray:
        p = as_batch(points, (3,), "points")
        return (
            (np.abs(p[:, 0]) < self.length / 2)
            & (np.abs(p[:, 1]) < self.width / 2)
            & (p[:, 2] > 0)
            & (p[:, 2] < self.thickness)
        )

    def boundaries(self, resolution: float = 0.002) -> list[np.ndarray]:
        a, b, t = self.length / 2, self.width / 2, self.thickness
        corners = np.array([[-a, -b, t], [a, -b, t], [a, b, t], [-a, b, t], [-a, -b, t]])
        out = [corners[:1]]
        for p, q in zip(corners[:-1], corners[1:], strict=True):
            n = _segments(float(np.linalg.norm(q - p)), resolution)
            out.append(p + np.linspace(0, 1, n + 1)[1:, None] * (q - p))
        return [np.concatenate(out)]

    def mesh(self, resolution: float = 0.002) -> trimesh.Trimesh:
        """The box as 12 triangles (exact; ``resolution`` is not needed)."""
        box = trimesh.creation.box(extents=(self.length, self.width, self.thickness))
        box.apply_translation((0.0, 0.0, self.thickness / 2))
        return box

    def _mj_pieces(self, child: mujoco.MjSpec, body: mujoco.MjsBody) -> None:
        add_geom_pair(
            body,
            "plate",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[self.length / 2, self.width / 2, self.thickness / 2],
            pos=[0.0, 0.0, self.thickness / 2],
        )


@dataclass(frozen=True, eq=False)
class Bowl(Mandrel):
    """Bowl: a hemisphere dome of ``radius`` R, convex and up, on a flat annular flange.

    The flange is a disc of radius R + ``flange_width`` and height ``thickness`` [m] standing on the
    mount; the dome's centre is the centre of the disc's top face. Frame: origin at the centre of the
    bottom face, z up (the dome's axis). The paper's "plane surface" is the flange, its "curved surface"
    the dome. Patches: dome, flange, rim, underside. Parametric forms:

    - dome ``point(theta, phi)``: polar angle theta in [0, pi/2] from +z, azimuth phi in [0, 2 pi) from +x;
    - flange ``point(rho, phi)``: radius rho in [R, R + flange_width], azimuth phi in [0, 2 pi).

    MuJoCo: the flange is a cylinder (exact). The dome is drawn as a mesh and collides as a sphere
    primitive (exact and smooth: a tessellated dome makes a pressed roller bounce on its facets); the
    sphere's lower half lies inside the flange and below it, among the stage's own bodies, which MuJoCo
    never collides with their child, the mandrel.
    """

    radius: float = 0.050
    flange_width: float = 0.040
    thickness: float = 0.010
    kind: ClassVar[str] = "bowl"

    def __post_init__(self) -> None:
        for k in ("radius", "flange_width", "thickness"):
            _positive(k, getattr(self, k))

    @property
    def outer_radius(self) -> float:
        return self.radius + self.flange_width

    @property
    def centre(self) -> np.ndarray:
        """Centre of the dome's sphere [m]."""
        return np.array([0.0, 0.0, self.thickness])

    def _patches(self) -> tuple[Patch, ...]:
        t, r, ro = self.thickness, self.radius, self.outer_radius
        x = (1.0, 0.0, 0.0)
        return (
            SpherePatch("dome", True, (0.0, 0.0, t), r, _Z, x, np.pi / 2, (((0.0, 0.0, -1.0), np.pi / 2),)),
            AnnulusPatch("flange", True, (0.0, 0.0, t), _Z, x, r, ro),
            CylinderPatch("rim", False, (0.0, 0.0, 0.0), _Z, x, (0.0, 1.0, 0.0), ro, 0.0, t),
            AnnulusPatch("underside", False, (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), x, 0.0, ro),
        )

    def contains(self, points: np.ndarray) -> np.ndarray:
        p = as_batch(points, (3,), "points")
        rho = np.hypot(p[:, 0], p[:, 1])
        disc = (rho < self.outer_radius) & (p[:, 2] > 0) & (p[:, 2] < self.thickness)
        dome = (np.linalg.norm(p - self.centre, axis=1) < self.radius) & (p[:, 2] >= self.thickness)
        return disc | dome

    def boundaries(self, resolution: float = 0.002) -> list[np.ndarray]:
        """The flange's outer edge and the dome-flange seam."""
        c, x, y = self.centre, np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
        return [
            _circle(c, x, y, rad, _segments(2 * np.pi * rad, resolution, 16))
            for rad in (self.outer_radius, self.radius)
        ]

    def _profile(self, resolution: float, with_flange: bool = True) -> np.ndarray:
        t, r = self.thickness, self.radius
        n_arc = _segments(np.pi / 2 * r, resolution, 8)
        th = np.linspace(np.pi / 2, 0.0, n_arc + 1)
        arc = np.stack([r * np.sin(th), t + r * np.cos(th)], 1)
        arc[-1, 0] = 0.0
        if with_flange:
            ro = self.outer_radius
            return np.concatenate([[[0.0, 0.0], [ro, 0.0], [ro, t]], arc])
        return np.concatenate([[[0.0, t]], arc])

    def mesh(self, resolution: float = 0.002) -> trimesh.Trimesh:
        sections = _segments(2 * np.pi * self.outer_radius, resolution, 16)
        return trimesh.creation.revolve(self._profile(resolution), sections=sections)

    def dome_mesh(self, resolution: float = 0.002) -> trimesh.Trimesh:
        """The dome alone as a closed convex solid (the half ball above the flange's top face)."""
        sections = _segments(2 * np.pi * self.radius, resolution, 16)
        return trimesh.creation.revolve(self._profile(resolution, with_flange=False), sections=sections)

    def _mj_pieces(self, child: mujoco.MjSpec, body: mujoco.MjsBody) -> None:
        add_geom_pair(
            body,
            "flange",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[self.outer_radius, self.thickness / 2, 0.0],
            pos=[0.0, 0.0, self.thickness / 2],
        )
        add_mesh_asset(child, "mandrel_dome", self.dome_mesh(resolution=min(0.003, self.radius / 8)))
        add_visual_geom(body, "dome", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="mandrel_dome")
        add_collision_geom(
            body, "dome", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[self.radius, 0.0, 0.0], pos=list(self.centre)
        )


#: Azimuths of the Y-shape's branches A, B, C about z [rad].
Y_BRANCHES = {"A": 0.0, "B": 2 * np.pi / 3, "C": 4 * np.pi / 3}


@dataclass(frozen=True, eq=False)
class YShape(Mandrel):
    """Y-shape: three cylindrical branches A, B, C joined at a ball node, on a post.

    Frame: origin at the centre of the post's bottom face (the mount), z up. The node is a ball of
    ``node_radius`` centred at (0, 0, ``height``); the branches are cylinders of ``branch_radius``
    whose axes lie in the plane z = height at azimuths 0 (A), 120 (B) and 240 deg (C) and run from the
    node centre to flat end faces at ``branch_length``; the post is a cylinder of ``post_radius`` from the
    mount up into the ball. The node radius must exceed branch_radius / sin 60 deg so that neighbouring
    branches meet inside the ball: every crease is then a circle where a cylinder enters the ball, at
    s0 = sqrt(node_radius^2 - branch_radius^2) from the node centre.

    Patches: branch_A, branch_B, branch_C, node, end_A, end_B, end_C, post, base. Branch k is
    parametrised as ``point(s, psi) = N + s a_k + r (cos psi z + sin psi (z x a_k))`` with s in
    [s0, branch_length] along the axis a_k and psi in [0, 2 pi) from the top (+z), increasing toward the
    next branch (A toward B). The layup surface is the branches and the node.

    MuJoCo: one sphere, three cylinders and a cylinder post, all exact primitives. Their union is the
    concave solid, so the crotches between branches are free space in MuJoCo as in `query`.
    """

    branch_radius: float = 0.020
    branch_length: float = 0.100
    node_radius: float = 0.028
    post_radius: float = 0.012
    height: float = 0.120
    kind: ClassVar[str] = "y_shape"

    def __post_init__(self) -> None:
        for k in ("branch_radius", "branch_length", "node_radius", "post_radius", "height"):
            _positive(k, getattr(self, k))
        r, rn = self.branch_radius, self.node_radius
        if rn <= r / np.sin(np.pi / 3) * (1 + 1e-6):
            raise ConfigError(None, "node_radius", rn, f"> branch_radius / sin 60 deg = {r / np.sin(np.pi / 3)} m")
        if self.post_radius >= self.s0:
            raise ConfigError(
                None, "post_radius", self.post_radius, f"< sqrt(node_radius^2 - branch_radius^2) = {self.s0} m"
            )
        if self.branch_length <= self.s0:
            raise ConfigError(None, "branch_length", self.branch_length, f"> {self.s0} m (the crease)")
        if self.height <= max(self.node_radius, self.branch_radius):
            raise ConfigError(None, "height", self.height, f"> node_radius = {self.node_radius} m")

    @property
    def s0(self) -> float:
        """Axial position of the branch-node creases from the node centre [m]."""
        return float(np.sqrt(self.node_radius**2 - self.branch_radius**2))

    @property
    def node(self) -> np.ndarray:
        """Node centre (3,) [m]."""
        return np.array([0.0, 0.0, self.height])

    @staticmethod
    def axis(branch: str) -> np.ndarray:
        """Unit axis of ``branch`` ("A", "B" or "C"), from the node outward."""
        a = Y_BRANCHES[branch]
        return np.array([np.cos(a), np.sin(a), 0.0])

    @property
    def post_top(self) -> float:
        """Height where the post enters the ball [m]."""
        return float(self.height - np.sqrt(self.node_radius**2 - self.post_radius**2))

    def _patches(self) -> tuple[Patch, ...]:
        r, rn, n = self.branch_radius, self.node_radius, tuple(self.node)
        branches, ends, holes = [], [], []
        for k in Y_BRANCHES:
            a = self.axis(k)
            t = np.cross(_Z, a)
            branches.append(
                CylinderPatch(f"branch_{k}", True, n, tuple(a), _Z, tuple(t), r, self.s0, self.branch_length)
            )
            ends.append(
                AnnulusPatch(f"end_{k}", False, tuple(self.node + self.branch_length * a), tuple(a), _Z, 0.0, r)
            )
            holes.append((tuple(a), float(np.arcsin(r / rn))))
        holes.append(((0.0, 0.0, -1.0), float(np.arcsin(self.post_radius / rn))))
        node = SpherePatch("node", True, n, rn, _Z, (1.0, 0.0, 0.0), np.pi, tuple(holes))
        post = CylinderPatch(
            "post", False, (0.0, 0.0, 0.0), _Z, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), self.post_radius, 0.0, self.post_top
        )
        base = AnnulusPatch("base", False, (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), 0.0, self.post_radius)
        return (*branches, node, *ends, post, base)

    def contains(self, points: np.ndarray) -> np.ndarray:
        p = as_batch(points, (3,), "points")
        d = p - self.node
        inside = np.linalg.norm(d, axis=1) < self.node_radius
        for k in Y_BRANCHES:
            a = self.axis(k)
            s = d @ a
            radial = np.linalg.norm(d - s[:, None] * a, axis=1)
            inside |= (s > 0) & (s < self.branch_length) & (radial < self.branch_radius)
        inside |= (np.hypot(p[:, 0], p[:, 1]) < self.post_radius) & (p[:, 2] > 0) & (p[:, 2] < self.height)
        return inside

    def boundaries(self, resolution: float = 0.002) -> list[np.ndarray]:
        """The three branch ends (A, B, C) and the circle where the post enters the node."""
        r = self.branch_radius
        n = _segments(2 * np.pi * r, resolution, 16)
        out = [
            _circle(self.node + self.branch_length * self.axis(k), np.array(_Z), np.cross(_Z, self.axis(k)), r, n)
            for k in Y_BRANCHES
        ]
        out.append(
            _circle(
                np.array([0.0, 0.0, self.post_top]),
                np.array([1.0, 0, 0]),
                np.array([0, 1.0, 0]),
                self.post_radius,
                _segments(2 * np.pi * self.post_radius, resolution, 16),
            )
        )
        return out

    def mesh(self, resolution: float = 0.002) -> trimesh.Trimesh:
        """Watertight mesh: the ball (icosphere minus the holes) stitched to the branch and post tubes."""
        rn, r, rp = self.node_radius, self.branch_radius, self.post_radius
        tubes = [(self.axis(k), r, self.s0, self.branch_length) for k in Y_BRANCHES]
        tubes.append((np.array([0.0, 0.0, -1.0]), rp, np.sqrt(rn**2 - rp**2), self.height))
        # The icosphere must resolve the narrowest band of ball between two holes (a few edges across).
        gap = min(
            np.arccos(np.clip(a @ b, -1, 1)) - np.arcsin(ra / rn) - np.arcsin(rb / rn)
            for i, (a, ra, _, _) in enumerate(tubes)
            for (b, rb, _, _) in tubes[i + 1 :]
        )
        level = int(np.clip(np.ceil(np.log2(1.1 * rn / min(resolution, gap * rn / 4))), 2, 7))
        ball = trimesh.creation.icosphere(subdivisions=level, radius=rn)
        verts = [ball.vertices + self.node]
        edge_angle = float(np.mean(ball.edges_unique_length)) / rn
        # Drop every face with a vertex near a hole so that the hole rims stay clear of the crease circles.
        vdir = ball.vertices[ball.faces] / rn
        keep = np.ones(len(ball.faces), bool)
        for a, rad, _, _ in tubes:
            keep &= np.all(vdir @ a < np.cos(np.arcsin(rad / rn) + 0.5 * edge_angle), axis=1)
        faces = [ball.faces[keep]]
        count = len(ball.vertices)
        sub = trimesh.Trimesh(ball.vertices, ball.faces[keep], process=False)
        boundary = trimesh.grouping.group_rows(sub.edges_sorted, require_count=1)
        loops = chain_edges(sub.edges_sorted[boundary])
        if len(loops) != len(tubes):
            raise ModelError(f"YShape.mesh: the node's holes merged at resolution {resolution} m; use a finer one")
        for a, rad, s_in, s_out in tubes:
            # The ball's hole rim nearest this tube's axis; the tube's rings take the rim vertices'
            # azimuths about the axis, so the strip from the rim to the crease circle cannot fold.
            loop = max(loops, key=lambda lp: float(np.mean(_directions(ball.vertices[lp]) @ a)))[:-1]
            e1 = np.array(_Z) if abs(a[2]) < 0.5 else np.array([1.0, 0.0, 0.0])
            e2 = np.cross(a, e1)
            d = ball.vertices[loop]
            psi = np.arctan2(d @ e2, d @ e1)
            n_c = len(loop)
            n_s = _segments(s_out - s_in, resolution)
            s = np.linspace(s_in, s_out, n_s + 1)
            ring = rad * (np.cos(psi)[:, None] * e1 + np.sin(psi)[:, None] * e2)
            tube = (self.node + s[:, None, None] * a + ring[None]).reshape(-1, 3)
            verts.append(tube)
            verts.append((self.node + s_out * a)[None])
            faces.append(grid_faces(n_s + 1, n_c, offset=count))
            faces.append(fan_faces(count + n_s * n_c + np.arange(n_c), count + len(tube)))
            faces.append(strip_faces(loop, count + np.arange(n_c)))
            count += len(tube) + 1
        v = np.concatenate(verts)
        f = np.concatenate(faces)
        outward = self.query(v[f].mean(axis=1), signed=False).normal
        return make_solid(v, orient_outward(v, f, outward))

    def _mj_pieces(self, child: mujoco.MjSpec, body: mujoco.MjsBody) -> None:
        add_geom_pair(
            body, "node", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[self.node_radius, 0, 0], pos=list(self.node)
        )
        for k in Y_BRANCHES:
            end = self.node + self.branch_length * self.axis(k)
            add_geom_pair(
                body,
                f"branch_{k}",
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[self.branch_radius, 0, 0],
                fromto=[*self.node, *end],
            )
        add_geom_pair(
            body,
            "post",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[self.post_radius, 0, 0],
            fromto=[0.0, 0.0, 0.0, 0.0, 0.0, self.height],
        )


def _directions(points: np.ndarray) -> np.ndarray:
    return points / np.linalg.norm(points, axis=1, keepdims=True)


__all__ = ["ON_SURFACE", "Bowl", "Plate", "YShape", "Y_BRANCHES"]
