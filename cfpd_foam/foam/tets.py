"""Tetrahedra and their face connectivity from a purely tetrahedral OpenFOAM polyMesh."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class TetTopology:
    """Connectivity of a tetrahedral mesh.

    Attributes:
        tets: (C, 4) int64 vertex indices, positively oriented (det > 0).
        neighbours: (C, 4) int64; entry k is the tet across the face opposite
            vertex k, or ``-(b + 1)`` for boundary face b.
        bfaces: (B, 3) int64 vertex indices of the boundary faces.
        bface_patch: (B,) int32 patch index of each boundary face.
        bface_tet: (B,) int64 tet that owns each boundary face.
    """

    tets: np.ndarray
    neighbours: np.ndarray
    bfaces: np.ndarray
    bface_patch: np.ndarray
    bface_tet: np.ndarray


def tets_from_polymesh(
    points: np.ndarray,
    faces: np.ndarray,
    owner: np.ndarray,
    neighbour: np.ndarray,
    n_cells: int,
    patch_starts: np.ndarray,
    patch_sizes: np.ndarray,
) -> TetTopology:
    """Build tets and face neighbours from an OpenFOAM tet polyMesh.

    Args:
        points: (P, 3) [m].
        faces: (F, 3) triangle faces (internal faces first, then patch faces).
        owner: (F,) owner cell per face; neighbour: (Fi,) for the internal faces.
        n_cells: C.
        patch_starts, patch_sizes: (n_patches,) face ranges of the patches.

    Returns:
        TetTopology; vertex k of tet c is opposite its face k.
    """
    n_int = neighbour.size
    n_faces = faces.shape[0]
    cell_f = np.concatenate([owner, neighbour])
    face_f = np.concatenate([np.arange(n_faces), np.arange(n_int)])
    order = np.argsort(cell_f, kind="stable")
    cell_faces = face_f[order].reshape(n_cells, 4)

    # vertices: the owner-side face 0 plus the apex not on it
    f0 = faces[cell_faces[:, 0]]
    f1 = faces[cell_faces[:, 1]]
    apex = np.where(
        (f1[:, :1] != f0[:, 0:1]) & (f1[:, :1] != f0[:, 1:2]) & (f1[:, :1] != f0[:, 2:3]),
        f1[:, 0:1],
        np.where(
            (f1[:, 1:2] != f0[:, 0:1]) & (f1[:, 1:2] != f0[:, 1:2]) & (f1[:, 1:2] != f0[:, 2:3]),
            f1[:, 1:2],
            f1[:, 2:3],
        ),
    )[:, 0]
    tets = np.column_stack([f0, apex]).astype(np.int64)
    x = points[tets]
    det = np.einsum("ij,ij->i", np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), x[:, 3] - x[:, 0])
    flip = det < 0
    tets[flip, 1], tets[flip, 2] = tets[flip, 2].copy(), tets[flip, 1].copy()

    # which local vertex each of the cell's faces is opposite to
    tsum = tets.sum(axis=1)
    neighbours = np.empty((n_cells, 4), dtype=np.int64)
    for j in range(4):
        f = cell_faces[:, j]
        missing = tsum - faces[f].sum(axis=1)
        k = np.argmax(tets == missing[:, None], axis=1)
        own = owner[f]
        nbr_of_f = np.concatenate([neighbour, [-1]])[np.minimum(f, n_int)]
        other = np.where(f < n_int, np.where(own == np.arange(n_cells), nbr_of_f, own),
                         -(f - n_int) - 1)
        neighbours[np.arange(n_cells), k] = other

    bface_patch = np.empty(n_faces - n_int, dtype=np.int32)
    for i, (s, n) in enumerate(zip(patch_starts, patch_sizes, strict=True)):
        bface_patch[s - n_int: s - n_int + n] = i
    return TetTopology(
        tets=tets,
        neighbours=neighbours,
        bfaces=faces[n_int:].astype(np.int64),
        bface_patch=bface_patch,
        bface_tet=owner[n_int:].astype(np.int64),
    )
