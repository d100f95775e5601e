"""Tetrahedral decomposition of polyMesh cells (``foam.polytets``) on hand-made meshes.

Every check is exact up to round-off: the tets of a cell fill it (their volumes add up to
OpenFOAM's cell volume), neighbouring tets share their face, the boundary triangles
cover the boundary, and cells that no decomposition about their centre can split are
refused by name.
"""

from __future__ import annotations

import numpy as np
import pytest

from cfpd_foam.foam.polytets import (
    DecompositionError,
    cell_centres_volumes,
    decompose_polymesh,
    face_centres_areas,
)
from cfpd_foam.mesh import build_tetmesh

HEX_FACES = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (0, 4, 7, 3), (1, 2, 6, 5)]


def polymesh(points, cells):
    """OpenFOAM-ordered polyMesh arrays from cells given as outward-oriented faces.

    Returns (points, offsets, flat, owner, neighbour, n_cells, starts, sizes) with one
    boundary patch holding every boundary face."""
    seen: dict[tuple, int] = {}
    faces, own, nbr = [], [], []
    for c, cfaces in enumerate(cells):
        for f in cfaces:
            key = tuple(sorted(f))
            if key in seen:
                nbr[seen[key]] = c
            else:
                seen[key] = len(faces)
                faces.append(list(f))
                own.append(c)
                nbr.append(-1)
    nbr = np.array(nbr)
    order = np.concatenate([np.flatnonzero(nbr >= 0), np.flatnonzero(nbr < 0)])
    faces = [faces[i] for i in order]
    own, nbr = np.array(own)[order], nbr[order]
    n_int = int((nbr >= 0).sum())
    sizes = np.array([len(f) for f in faces])
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    flat = np.concatenate([np.array(f) for f in faces])
    return (np.asarray(points, float), offsets, flat, own, nbr[:n_int], len(cells),
            np.array([n_int]), np.array([len(faces) - n_int]))


def hex_block(n, jitter=0.0, seed=0):
    """n^3 unit hexahedra in [0, n]^3, interior points moved by up to ``jitter``."""
    g = np.arange(n + 1)
    idx = np.arange((n + 1) ** 3).reshape(n + 1, n + 1, n + 1)
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3).astype(float)
    inner = np.all((pts > 0) & (pts < n), axis=1)
    pts[inner] += jitter * np.random.default_rng(seed).uniform(-1, 1, (inner.sum(), 3))
    cells = []
    for i in range(n):
        for j in range(n):
            for k in range(n):
                v = [idx[i, j, k], idx[i + 1, j, k], idx[i + 1, j + 1, k], idx[i, j + 1, k],
                     idx[i, j, k + 1], idx[i + 1, j, k + 1], idx[i + 1, j + 1, k + 1],
                     idx[i, j + 1, k + 1]]
                cells.append([tuple(v[q] for q in f) for f in HEX_FACES])
    return pts, cells


def check_decomposition(args, planar=True):
    """Decompose and check; planar: every face is planar, so the tets of a cell add up to
    OpenFOAM's cell volume (warped faces: the fan triangulation bounds a slightly
    different volume than OpenFOAM's face-centre pyramids; the total is still exact)."""
    pt = decompose_polymesh(*args)
    t = pt.topo
    m = build_tetmesh(pt.points, t.tets, t.neighbours, t.bfaces, t.bface_patch, t.bface_tet,
                      ["walls"], ["wall"], tet_cell=pt.tet_cell)
    n_cells = args[5]
    # the tets fill each cell (OpenFOAM's volume), positively oriented
    assert np.all(m.volume > 0)
    if planar:
        np.testing.assert_allclose(
            np.bincount(pt.tet_cell, weights=m.volume, minlength=n_cells), pt.cell_volumes,
            rtol=1e-12)
    # neighbours: symmetric, and the shared face has the same three vertices on both sides
    nb = t.neighbours
    c, k = np.nonzero(nb >= 0)
    d = nb[c, k]
    back = np.argmax(nb[d] == c[:, None], axis=1)
    assert np.all(nb[d, back] == c)
    mine = np.sort(np.delete(t.tets[c], 0, axis=1) * 0 + _face(t.tets[c], k), axis=1)
    theirs = np.sort(_face(t.tets[d], back), axis=1)
    np.testing.assert_array_equal(mine, theirs)
    # every boundary triangle once, all of them covering the boundary area
    assert (nb < 0).sum() == t.bfaces.shape[0]
    return pt, m


def _face(tets, k):
    keep = np.ones((tets.shape[0], 4), dtype=bool)
    keep[np.arange(tets.shape[0]), k] = False
    return tets[keep].reshape(-1, 3)


def _area(m):
    x = m.bface_xyz.reshape(-1, 3, 3)
    return 0.5 * np.linalg.norm(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), axis=1).sum()


def test_planar_hexahedra():
    """Unit cubes: 12 tets each (two per face), centres at the cube centres, no face split."""
    pts, cells = hex_block(3)
    pt, m = check_decomposition(polymesh(pts, cells))
    assert m.n_tets == 12 * 27 and pt.centre_faces.size == 0
    assert _area(m) == pytest.approx(6 * 9, rel=1e-12)
    g = np.arange(3) + 0.5
    want = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    np.testing.assert_allclose(pt.cell_centres, want, atol=1e-14)
    # cell c's centre is vertex P + c
    np.testing.assert_array_equal(pt.points[pts.shape[0]:], pt.cell_centres)


def test_warped_hexahedra():
    """Interior points moved by up to 0.3 h: the faces are not planar; the decomposition
    still fills the cells exactly and conforms across every face."""
    pts, cells = hex_block(4, jitter=0.3, seed=3)
    pt, m = check_decomposition(polymesh(pts, cells), planar=False)
    assert m.volume.sum() == pytest.approx(64.0, rel=1e-12)
    assert _area(m) == pytest.approx(6 * 16, rel=1e-12)


def test_strongly_warped_face_is_split_from_its_centre():
    """The face x = 2 between the two middle cells of a 3^3 block twisted into a saddle
    (two opposite corners moved by +0.5 h in x, the other two by -0.5 h): a fan from its
    first point gives a tet below MIN_TET_FRACTION of its cell, so that face (and no
    other) is triangulated from its centre (4 triangles about one extra vertex)."""
    pts, cells = hex_block(3)
    pts = pts.copy()
    for q, s in (((2, 1, 1), 1), ((2, 2, 2), 1), ((2, 2, 1), -1), ((2, 1, 2), -1)):
        pts[np.flatnonzero(np.all(pts == q, axis=1))[0], 0] += 0.5 * s
    args = polymesh(pts, cells)
    pt, m = check_decomposition(args, planar=False)
    assert pt.centre_faces.size == 1
    f = pt.centre_faces[0]
    fp = pts[args[2][args[1][f]: args[1][f + 1]]]
    np.testing.assert_array_equal(np.sort(fp[:, 0]), [1.5, 1.5, 2.5, 2.5])   # the saddle
    assert m.volume.sum() == pytest.approx(27.0, rel=1e-12)
    assert m.n_tets == 12 * 27 + 2 * 2     # the split face: 4 triangles instead of 2
    # the extra vertex is OpenFOAM's face centre
    fctr, _ = face_centres_areas(args[0], args[1], args[2])
    n0 = pts.shape[0] + args[5]
    np.testing.assert_array_equal(pt.points[n0:], fctr[pt.centre_faces])


def test_prism_pyramid_and_tet_cells():
    """A unit cube cut into a prism, a pyramid and a tet (mixed faces): the pieces fill it."""
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1],
                  [1, 1, 1], [0, 1, 1]], float)
    # prism: the half x + y <= 1 ... as the triangle (0, 1, 3) extruded in z
    prism = [(0, 3, 1), (4, 5, 7), (0, 1, 5, 4), (0, 4, 7, 3), (1, 3, 7, 5)]
    # the other half (1, 2, 3) x z: a pyramid on the quad (1, 3, 7, 5) with apex 2 ...
    pyramid = [(1, 5, 7, 3), (1, 2, 5), (3, 7, 2), (5, 2, 7), (1, 3, 2)]
    # ... and the tet (2, 5, 6, 7) that remains
    tet = [(2, 6, 5), (2, 7, 6), (5, 6, 7), (5, 7, 2)]
    pt, m = check_decomposition(polymesh(p, [prism, pyramid, tet]))
    assert pt.cell_volumes.sum() == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(pt.cell_volumes, [0.5, 1 / 3, 1 / 6], rtol=1e-12)
    assert _area(m) == pytest.approx(6.0, rel=1e-12)


def test_concave_cell_is_refused_by_name():
    """A thin L-shaped prism (its centroid lies outside it): no tet decomposition about the
    centre exists; the error names the cell."""
    xy = np.array([[0, 0], [1, 0], [1, 0.1], [0.1, 0.1], [0.1, 1], [0, 1]])
    p = np.vstack([np.column_stack([xy, np.zeros(6)]), np.column_stack([xy, np.ones(6)])])
    cap = (5, 4, 3, 2, 1, 0)
    faces = [cap, tuple(i + 6 for i in range(6))]
    faces += [(i, (i + 1) % 6, (i + 1) % 6 + 6, i + 6) for i in range(6)]
    args = polymesh(p, [faces])
    with pytest.raises(DecompositionError, match=r"1 cells .* \(cells 0\)"):
        decompose_polymesh(*args)
    # and its volume is still right by OpenFOAM's formula (0.19)
    fctr, farea = face_centres_areas(args[0], args[1], args[2])
    _, vol = cell_centres_volumes(fctr, farea, args[3], args[4], 1)
    assert vol[0] == pytest.approx(0.19, rel=1e-12)
