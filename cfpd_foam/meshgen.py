"""Small structured tetrahedral meshes for tests and examples (no OpenFOAM needed)."""

from __future__ import annotations

import numpy as np

from .mesh import TetMesh, tetmesh_from_tets

# Kuhn (Freudenthal) split of the unit cube along its 0-7 diagonal; corner i = x + 2y + 4z.
# Every cube is split the same way, so faces of neighbouring cubes match.
KUHN6 = np.array([[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7],
                  [0, 4, 6, 7]])
CUBE5 = np.array([[0, 3, 5, 6], [0, 1, 3, 5], [0, 2, 3, 6], [0, 4, 5, 6], [3, 5, 6, 7]])
BOX_PATCHES = ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"]


def box_tets(n: tuple[int, int, int], lo=(0.0, 0.0, 0.0), hi=(1.0, 1.0, 1.0)
             ) -> tuple[np.ndarray, np.ndarray]:
    """Points (P, 3) [m] and tets (C, 4) of a box of n = (nx, ny, nz) cubes, 6 tets each."""
    nx, ny, nz = n
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    gx, gy, gz = (np.linspace(lo[d], hi[d], k + 1) for d, k in enumerate(n))
    X, Y, Z = np.meshgrid(gx, gy, gz, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])

    def pid(i, j, k):
        return (i * (ny + 1) + j) * (nz + 1) + k

    i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    i, j, k = i.ravel(), j.ravel(), k.ravel()
    corners = np.stack([pid(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1))
                        for c in range(8)], axis=1)
    tets = corners[:, KUHN6].reshape(-1, 4)
    return pts, tets


def box_patch_of_face(lo, hi):
    """A ``patch_of_face`` function naming the six sides of a box (see BOX_PATCHES)."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)

    def f(bx: np.ndarray) -> np.ndarray:
        c = bx.mean(axis=1)
        tol = 1e-9 * np.max(hi - lo)
        out = np.full(c.shape[0], -1)
        for d in range(3):
            out[np.abs(c[:, d] - lo[d]) < tol] = 2 * d
            out[np.abs(c[:, d] - hi[d]) < tol] = 2 * d + 1
        return out

    return f


def box_mesh(n=(4, 4, 4), lo=(0.0, 0.0, 0.0), hi=(1.0, 1.0, 1.0),
             patch_types=("wall",) * 6) -> TetMesh:
    """A TetMesh of a box with one patch per side (names BOX_PATCHES)."""
    pts, tets = box_tets(n, lo, hi)
    return tetmesh_from_tets(pts, tets, box_patch_of_face(lo, hi), list(BOX_PATCHES),
                             list(patch_types))
