"""The test family's panels (cell/mandrels/family.py): closed solids with the curvature they claim."""

from __future__ import annotations

import numpy as np
import pytest

from cell.mandrels.family import FAMILY, KINDS, Panel


def test_every_kind_and_its_mirror_is_in_the_family_with_radii_40_to_400_mm():
    assert {p.kind for p in FAMILY} == set(KINDS)
    assert {p.kind for p in FAMILY if p.concave} == set(KINDS)
    radii = [p.radius for p in FAMILY]
    assert min(radii) == pytest.approx(0.04) and max(radii) == pytest.approx(0.4)


@pytest.mark.parametrize("panel", FAMILY, ids=lambda p: p.name)
def test_the_radius_of_curvature_is_the_panels(panel):
    x, y = panel.top_grid()
    k1, k2 = panel.curvatures(x, y)
    kmax = np.max(np.maximum(np.abs(k1), np.abs(k2)))
    assert 0.9 * panel.radius <= 1 / kmax <= 1.001 * panel.radius
    if panel.kind != "cone":  # the nominal radius is the centre's smallest principal radius
        c1, c2 = panel.curvatures(np.zeros(1), np.zeros(1))
        assert 1 / max(abs(c1[0]), abs(c2[0])) == pytest.approx(panel.radius, rel=1e-4)
    # The mirror turns the mean curvature over (z -> -z); the Gaussian curvature keeps its sign.
    mk1, mk2 = Panel(panel.kind, panel.radius, not panel.concave).curvatures(x, y)
    assert np.allclose(mk1 + mk2, -(k1 + k2), atol=1e-6) and np.allclose(mk1 * mk2, k1 * k2, atol=1e-6)


@pytest.mark.parametrize("panel", FAMILY[:4], ids=lambda p: p.name)
def test_the_mesh_is_a_closed_solid_on_the_chuck_with_fine_top_facets(panel):
    mesh = panel.mesh()
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    lo, hi = mesh.bounds
    assert lo[2] == pytest.approx(0.0) and np.allclose(hi[:2], [panel.span / 2, panel.length / 2])
    assert hi[2] - lo[2] >= panel.edge
    top = mesh.face_normals[:, 2] > 0.5
    # Neighbouring top facets turn by at most about the facet angle (twice: the grid's diagonal split).
    adj = mesh.face_adjacency[top[mesh.face_adjacency].all(axis=1)]
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", mesh.face_normals[adj[:, 0]], mesh.face_normals[adj[:, 1]]), -1, 1))
    assert turn.max() <= 2 * max(panel.resolution() / panel.radius, 1e-9) + 1e-9


def test_curvatures_match_the_closed_forms_at_the_centre():
    # z = x y / r: k = -1/r, +1/r; z = x^2/(2r) - y^2/(4r): k = -1/(2r), +1/r; a sphere-like crown: both > 0.
    r = 0.2
    k1, k2 = Panel("twist", r).curvatures(np.zeros(1), np.zeros(1))
    assert np.allclose([k1[0], k2[0]], [-1 / r, 1 / r], rtol=1e-5)
    k1, k2 = Panel("saddle", r).curvatures(np.zeros(1), np.zeros(1))
    assert np.allclose([k1[0], k2[0]], [-1 / (2 * r), 1 / r], rtol=1e-5)
    k1, k2 = Panel("wave", r).curvatures(np.zeros(1), np.zeros(1))
    assert np.allclose([k1[0], k2[0]], [-1 / r, -1 / r], rtol=1e-5)  # a crest: curving down both ways


def test_an_unknown_kind_is_refused():
    with pytest.raises(Exception, match="kind"):
        Panel("dome", 0.1)
