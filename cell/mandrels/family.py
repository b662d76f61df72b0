"""A test family of doubly curved panels as closed meshes (issue 14, item 3).

Each panel is a block ``span`` x ``length`` [m] (x across, y along) standing on a flat bottom at z = 0,
whose top is a parametric surface z = ``edge`` + h(x, y) - min h: a saddle, a wave whose curvature
changes sign, a cone section, a twisted panel or an elliptic cap, each with a nominal radius of
curvature ``radius`` [m] on the top (`Panel`), and its mirrored (concave) version h -> -h. `FAMILY` is the set the
tests and `scripts/family_table.py` run; `Panel.mesh` writes any member as a watertight trimesh whose
top facets turn by at most `FACET_ANGLE` between neighbours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from cell.errors import ConfigError
from cell.mandrels.meshing import make_solid, orient_outward

#: The shapes of the family.
KINDS = ("saddle", "wave", "cone", "twist", "cap")
#: Largest turn of the top's facet normals between neighbouring vertices [rad]: a fine ordinary mesh.
FACET_ANGLE = float(np.radians(0.3))
#: Largest facet edge [m], and smallest (a tight radius is not meshed finer than this).
MAX_EDGE, MIN_EDGE = 2e-3, 1e-3
#: The bundled curved panel's footprint [m] (scenarios/meshes/make_curved_panel.py): sized to the cell.
SPAN = 0.1016


@dataclass(frozen=True)
class Panel:
    """One member of the family.

    Attributes:
        kind: One of `KINDS`.
        radius: Nominal radius of curvature of the top [m] (40 to 400 mm in `FAMILY`): the smallest
            principal radius at the centre (saddle, twist, cap crown, wave crest) or at the cone's narrow
            end; the smallest over the whole top is at most 10 % less (tested).
        concave: The mirrored version (h -> -h: a convex cap becomes a dish).
        span: Extent along x [m].
        length: Extent along y [m].
        edge: Thickness at the top's lowest point [m].
    """

    kind: str
    radius: float
    concave: bool = False
    span: float = SPAN
    length: float = SPAN
    edge: float = 0.02

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(None, "kind", self.kind, f"one of {list(KINDS)}")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ConfigError(None, "radius", self.radius, "a finite radius > 0 [m]")

    @property
    def name(self) -> str:
        """e.g. ``cap_r150_concave``: kind, radius in mm and the mirror."""
        return f"{self.kind}_r{1e3 * self.radius:.0f}" + ("_concave" if self.concave else "")

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The top's height h(x, y) [m] above its own reference (before the block's offset)."""
        r = self.radius
        if self.kind == "saddle":  # principal radii +r and -2r at the centre
            h = x**2 / (2 * r) - y**2 / (4 * r)
        elif self.kind == "wave":  # one full wave each way: curvature changes sign, smallest radius r
            k = 2 * np.pi / self.span
            h = np.cos(k * x) * np.cos(k * y) / (r * k**2)
        elif self.kind == "cone":  # a cone about y, its radius from r to 1.5 r along the panel
            rho = r * (1.25 + 0.5 * y / self.length)
            h = np.sqrt(np.maximum(rho**2 - x**2, 0.0)) - rho
        elif self.kind == "twist":  # z = x y / r: principal radii +/- r at the centre
            h = x * y / r
        else:  # cap: the top of an ellipsoid, radii r across and 2 r along at its crown
            c = 2.0 * max(self.span, self.length)
            a, b = np.sqrt(r * c), np.sqrt(2 * r * c)
            h = c * np.sqrt(np.maximum(1 - (x / a) ** 2 - (y / b) ** 2, 0.0))
        return -h if self.concave else h

    def curvatures(self, x: np.ndarray, y: np.ndarray, step: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
        """Principal curvatures k1 <= k2 (N,) [1/m] of the top at (x, y) [m], upward normal, from central
        differences of `height` with ``step`` [m]."""
        h, e = self.height, step
        hx = (h(x + e, y) - h(x - e, y)) / (2 * e)
        hy = (h(x, y + e) - h(x, y - e)) / (2 * e)
        hxx = (h(x + e, y) - 2 * h(x, y) + h(x - e, y)) / e**2
        hyy = (h(x, y + e) - 2 * h(x, y) + h(x, y - e)) / e**2
        hxy = (h(x + e, y + e) - h(x + e, y - e) - h(x - e, y + e) + h(x - e, y - e)) / (4 * e**2)
        g = 1 + hx**2 + hy**2
        gauss = (hxx * hyy - hxy**2) / g**2
        mean = ((1 + hy**2) * hxx - 2 * hx * hy * hxy + (1 + hx**2) * hyy) / (2 * g**1.5)
        root = np.sqrt(np.maximum(mean**2 - gauss, 0.0))
        return mean - root, mean + root

    def top_grid(self, n: int = 81) -> tuple[np.ndarray, np.ndarray]:
        """An (n x n) grid of the top's footprint, flattened: x (n^2,), y (n^2,) [m]."""
        gx, gy = np.meshgrid(
            np.linspace(-self.span / 2, self.span / 2, n), np.linspace(-self.length / 2, self.length / 2, n)
        )
        return gx.ravel(), gy.ravel()

    def resolution(self) -> float:
        """Facet edge length [m]: `FACET_ANGLE` x radius, within [`MIN_EDGE`, `MAX_EDGE`]."""
        return float(np.clip(FACET_ANGLE * self.radius, MIN_EDGE, MAX_EDGE))

    def mesh(self) -> trimesh.Trimesh:
        """The panel as a watertight solid [m]: the top grid, four walls and a flat bottom at z = 0."""
        h = self.resolution()
        nx = int(np.ceil(self.span / h)) + 1
        ny = int(np.ceil(self.length / h)) + 1
        x, y = np.meshgrid(
            np.linspace(-self.span / 2, self.span / 2, nx), np.linspace(-self.length / 2, self.length / 2, ny)
        )
        top = self.height(x, y)
        z = top - top.min() + self.edge
        v_top = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
        v_bot = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
        idx = np.arange(nx * ny).reshape(ny, nx)
        a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
        top_f = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
        n = nx * ny
        bot_f = top_f[:, ::-1] + n
        ring = np.r_[idx[0, :], idx[1:, -1], idx[-1, -2::-1], idx[-2:0:-1, 0]]
        r1 = np.roll(ring, -1)
        walls = np.concatenate([np.stack([ring, r1, r1 + n], 1), np.stack([ring, r1 + n, ring + n], 1)])
        verts = np.concatenate([v_top, v_bot])
        faces = np.concatenate([top_f, bot_f, walls])
        # Outward: up on the top, down on the bottom, away from the axis on the walls.
        tri = verts[faces]
        centre = tri.mean(axis=1)
        outward = np.zeros_like(centre)
        outward[: len(top_f), 2] = 1.0
        outward[len(top_f) : len(top_f) + len(bot_f), 2] = -1.0
        w = slice(len(top_f) + len(bot_f), None)
        outward[w, :2] = centre[w, :2]
        mesh = make_solid(verts, orient_outward(verts, faces, outward))
        mesh.fix_normals()
        return mesh


#: The family the tests run: every kind and its mirror, radii 40 to 400 mm.
FAMILY: tuple[Panel, ...] = (
    Panel("saddle", 0.4),
    Panel("saddle", 0.2, concave=True),
    Panel("wave", 0.4),
    Panel("wave", 0.2, concave=True),
    Panel("cone", 0.1),
    Panel("cone", 0.2, concave=True),
    Panel("twist", 0.4),
    Panel("twist", 0.25, concave=True),
    Panel("cap", 0.3),
    Panel("cap", 0.15, concave=True),
    Panel("cap", 0.04),
)


__all__ = ["FACET_ANGLE", "FAMILY", "KINDS", "MAX_EDGE", "MIN_EDGE", "SPAN", "Panel"]
