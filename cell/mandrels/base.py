"""What every mandrel provides: surface queries, parametric patches, boundaries, mesh, MuJoCo geometry."""

from __future__ import annotations

import abc
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import ClassVar

import mujoco
import numpy as np
import trimesh

from cell.errors import ModelError
from cell.mandrels.patches import Patch
from cell.math import as_batch

#: Visual colour of every mandrel: a pale tooling-board tan (material-free rgba).
RGBA_MANDREL = (0.80, 0.68, 0.48, 1.0)
#: Colour of the collision geoms (group 3, hidden by default in the viewer).
RGBA_COLLISION = (0.85, 0.25, 0.25, 0.35)
#: Density of the mandrel solid [kg/m^3]: aluminium tooling (6061, 2700 kg/m^3).
DENSITY = 2700.0
#: Points closer than this to the surface are on it [m].
ON_SURFACE = 1e-9


@dataclass(frozen=True, eq=False)
class SurfaceQuery:
    """Result of a closest-point query, batched over N points (mandrel frame).

    Attributes:
        point: Closest surface points (N, 3) [m].
        normal: Outward unit normals at those points (N, 3), out of the material (toward the tool).
        distance: Signed distance (N,) [m], positive outside the material.
        patch: Index (N,) into the mandrel's ``patch_names`` (for a mesh mandrel: the triangle index).
    """

    point: np.ndarray
    normal: np.ndarray
    distance: np.ndarray
    patch: np.ndarray


@dataclass(frozen=True, eq=False)
class LayupSamples:
    """Points that sample the layup surface for area integrals (coverage, gaps, overlaps).

    Attributes:
        point: Sample points (S, 3) [m].
        normal: Outward normals (S, 3).
        area: Surface area each sample stands for (S,) [m^2].
        patch: Patch (or triangle) index of each sample (S,).
    """

    point: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    patch: np.ndarray


class Mandrel(abc.ABC):
    """Base of the mandrels (each a frozen dataclass with SI parameters).

    Frame: origin at the mounting point, the centre of the base face that sits on the chuck jaws; z along
    the chuck (stage) axis, up, the platform normal. Everything in metres.

    A subclass provides its faces (`_patches`), containment (`contains`), the layup surface's boundary
    curves (`boundaries`), a watertight mesh (`mesh`) and its MuJoCo geoms (`_mj_pieces`); the queries,
    samples and `add_to` follow from those.
    """

    kind: ClassVar[str] = ""

    # -- the faces ---------------------------------------------------------------------------------------
    @cached_property
    def patches(self) -> tuple[Patch, ...]:
        """The patches whose union is the solid's boundary (for a mesh mandrel: empty)."""
        return self._patches()

    @abc.abstractmethod
    def _patches(self) -> tuple[Patch, ...]:
        """The patches, built once (`patches` caches them)."""

    @property
    def normal_model(self) -> str:
        """Which normal the planning and the roller normal check use, in words (for reports)."""
        return "exact: the analytic surface's normal"

    def source_files(self) -> tuple[Path, ...]:
        """The files the mandrel is read from (none for an analytic one): inputs a results folder may not hold."""
        return ()

    @property
    def patch_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.patches)

    @property
    def layup_patches(self) -> tuple[int, ...]:
        """Indices of the patches that form the layup surface."""
        return tuple(i for i, p in enumerate(self.patches) if p.layup)

    def surface(self, name: str) -> Patch:
        """The parametric form of patch ``name`` (``point(u, v)``, ``normal(u, v)``, ``domain``)."""
        for p in self.patches:
            if p.name == name:
                return p
        raise ModelError(f"{type(self).__name__} has no patch {name!r}; it has {list(self.patch_names)}")

    # -- queries -----------------------------------------------------------------------------------------
    @abc.abstractmethod
    def contains(self, points: np.ndarray) -> np.ndarray:
        """True (N,) where a point is strictly inside the material."""

    def query(self, points: np.ndarray, signed: bool = True, patches: tuple[int, ...] | None = None) -> SurfaceQuery:
        """Closest surface point, outward normal there, signed distance and patch for points (N, 3) [m].

        Exact for the analytic mandrels, inside and outside: the boundary is the union of the patches, so
        the closest boundary point is the nearest of the patches' own closest points. With
        ``signed=False`` the distance is unsigned (cheaper for mesh mandrels). With ``patches`` the closest
        point is sought on those patches only (e.g. a flange course's ends on the dome seam keep the
        flange's normal); the sign still refers to the whole solid.
        """
        p = as_batch(points, (3,), "points")
        best = np.full(len(p), np.inf)
        cp = np.zeros_like(p)
        nn = np.zeros_like(p)
        idx = np.zeros(len(p), dtype=int)
        for k, patch in enumerate(self.patches):
            if patches is not None and k not in patches:
                continue
            c, n = patch.closest(p)
            d = np.linalg.norm(p - c, axis=1)
            better = d < best
            best = np.where(better, d, best)
            cp[better], nn[better], idx[better] = c[better], n[better], k
        if signed:
            best = np.where(self.contains(p), -best, best)
        return SurfaceQuery(point=cp, normal=nn, distance=best, patch=idx)

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (N,) [m] from the mandrel solid, positive outside: the collision check's input."""
        return self.query(points).distance

    def on_layup(self, points: np.ndarray, tol: float = 1e-7) -> np.ndarray:
        """True (N,) where a point lies on the layup surface (within ``tol`` [m])."""
        q = self.query(points, signed=False)
        return (q.distance <= tol) & np.isin(q.patch, self.layup_patches)

    # -- geometry ----------------------------------------------------------------------------------------
    @abc.abstractmethod
    def boundaries(self, resolution: float = 0.002) -> list[np.ndarray]:
        """Boundary curves of the layup surface: closed (K, 3) polylines [m], first point repeated last."""

    @abc.abstractmethod
    def mesh(self, resolution: float = 0.002) -> trimesh.Trimesh:
        """Watertight triangle mesh of the solid, edges about ``resolution`` [m] long."""

    def layup_samples(self, spacing: float) -> LayupSamples:
        """Cell-centred samples of the layup surface, about ``spacing`` [m] apart, with their areas."""
        pts, nrm, area, patch = [], [], [], []
        for k in self.layup_patches:
            pa = self.patches[k]
            (u0, u1), (v0, v1) = pa.domain
            mid_u, mid_v = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
            t = np.linspace(0.0, 1.0, 65)
            lu = max(_curve_length(pa, u0 + t * (u1 - u0), np.full(65, vv)) for vv in (v0, mid_v, v1))
            lv = max(_curve_length(pa, np.full(65, uu), v0 + t * (v1 - v0)) for uu in (u0, mid_u, u1))
            nu = max(1, int(np.ceil(lu / spacing)))
            nv = max(1, int(np.ceil(lv / spacing)))
            uc = u0 + (np.arange(nu) + 0.5) * (u1 - u0) / nu
            vc = v0 + (np.arange(nv) + 0.5) * (v1 - v0) / nv
            uu, vv = (a.ravel() for a in np.meshgrid(uc, vc, indexing="ij"))
            keep = pa.in_domain(uu, vv)
            uu, vv = uu[keep], vv[keep]
            pts.append(pa.point(uu, vv))
            nrm.append(pa.normal(uu, vv))
            area.append(pa.area_element(uu, vv) * (u1 - u0) / nu * (v1 - v0) / nv)
            patch.append(np.full(len(uu), k))
        return LayupSamples(np.concatenate(pts), np.concatenate(nrm), np.concatenate(area), np.concatenate(patch))

    # -- MuJoCo ------------------------------------------------------------------------------------------
    @abc.abstractmethod
    def _mj_pieces(self, child: mujoco.MjSpec, body: mujoco.MjsBody) -> None:
        """Add the mesh assets to ``child`` and the geoms (`add_geom_pair`) to ``body``."""

    def add_to(self, body: mujoco.MjsBody, prefix: str = "") -> None:
        """Add the mandrel to ``body`` of an MjSpec: a welded child body ``{prefix}mandrel``.

        It carries visual geoms (group 2, no contacts, ``RGBA_MANDREL``), collision geoms (group 3) and a
        site ``{prefix}mandrel`` (group 4) at the mandrel frame origin, which coincides with ``body``'s
        frame. Its mass and inertia are those of the solid (``DENSITY``), set explicitly because the
        collision pieces overlap. Geoms are named ``{prefix}<piece>_visual`` and ``_collision``; mesh
        assets ``{prefix}mandrel_*`` (``mandrel/mandrel_*`` when the prefix is empty).
        """
        child = mujoco.MjSpec()
        mb = child.worldbody.add_body(name="mandrel")
        self._mj_pieces(child, mb)
        mb.add_site(name="mandrel", group=4, size=[0.004, 0, 0], rgba=[0.2, 0.8, 0.2, 1])
        solid = _inertia_solid(self.mesh(resolution=max(self._inertia_resolution(), 1e-4)))
        mass = solid.volume * DENSITY
        inertia = solid.moment_inertia * DENSITY  # about the centre of mass, in the mandrel frame
        mb.explicitinertial = True
        mb.mass = float(mass)
        mb.ipos = solid.center_mass
        mb.fullinertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
        # MjSpec warns on attaching with an empty prefix, so attach under a stand-in and strip it after.
        stand_in = prefix or "mandrel/"
        attached = body.add_frame().attach_body(mb, stand_in, "")
        if not prefix:
            for element in (attached, *attached.geoms, *attached.sites):
                element.name = element.name.removeprefix(stand_in)

    def _inertia_resolution(self) -> float:
        return 0.004


def _inertia_solid(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A closed solid for mass properties: the mesh, else its hull, else its bounding box (>= 1 mm thick)."""
    if mesh.is_volume:
        return mesh
    try:
        hull = mesh.convex_hull
        if hull.is_volume and hull.volume > 1e-12:
            return hull
    except Exception:  # a flat or degenerate mesh has no hull (qhull raises)
        pass
    lo, hi = mesh.bounds
    box = trimesh.creation.box(extents=np.maximum(hi - lo, 1e-3))
    box.apply_translation((lo + hi) / 2)
    return box


def _curve_length(pa: Patch, u: np.ndarray, v: np.ndarray) -> float:
    p = pa.point(u, v)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def add_geom_pair(body: mujoco.MjsBody, name: str, **kwargs: object) -> mujoco.MjsGeom:
    """Add one visual geom (`add_visual_geom`) and one collision geom (`add_collision_geom`) of the same
    shape, and return the collision geom."""
    add_visual_geom(body, name, **kwargs)
    return add_collision_geom(body, name, **kwargs)


def add_visual_geom(body: mujoco.MjsBody, name: str, **kwargs: object) -> mujoco.MjsGeom:
    """Add a visual geom ``{name}_visual``: group 2, contype = conaffinity = 0, massless (density 0: the
    mandrel body's inertia is set from the solid as a whole)."""
    return body.add_geom(
        name=f"{name}_visual", group=2, contype=0, conaffinity=0, density=0, rgba=list(RGBA_MANDREL), **kwargs
    )


def add_collision_geom(body: mujoco.MjsBody, name: str, **kwargs: object) -> mujoco.MjsGeom:
    """Add a collision geom ``{name}_collision``: group 3, massless."""
    return body.add_geom(name=f"{name}_collision", group=3, density=0, rgba=list(RGBA_COLLISION), **kwargs)


def add_mesh_asset(spec: mujoco.MjSpec, name: str, mesh: trimesh.Trimesh) -> None:
    """Add ``mesh`` as an MjSpec mesh asset ``name`` (vertices in the mandrel frame, metres)."""
    spec.add_mesh(
        name=name,
        uservert=np.asarray(mesh.vertices, float).ravel().tolist(),
        userface=np.asarray(mesh.faces, int).ravel().tolist(),
        inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX,
    )
