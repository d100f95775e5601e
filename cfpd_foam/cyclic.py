"""Cyclic patch pairs: the transform from a patch to its partner, and the kernels' table.

OpenFOAM's ``cyclic`` (conformal: face i of a patch matches face i of its
``neighbourPatch``) and ``cyclicAMI`` (non-conformal) patches join two boundaries of the
mesh: what leaves through one enters through the other, moved by the pair's rigid
transform.  In ``constant/polyMesh/boundary`` (v1912, ``coupledPolyPatch``) the transform
is ``transform translational`` (``separationVector``), ``rotational`` (``rotationAxis``,
``rotationCentre``, optional ``rotationAngle`` [deg]) or ``unknown`` / absent /
``coincidentFullMatch`` / ``noOrdering``, for which OpenFOAM finds it from the face
geometry (``coupledPolyPatch::calcTransformTensors``: a separation when the face normals
are opposite, a rotation from the normals otherwise).  Here:

- translational: ``separationVector`` if given, else the difference of the area-weighted
  centroids of the two patches; the sign is the one that takes the patch onto its
  partner (OpenFOAM's sign conventions for it have changed between versions);
- rotational: about ``rotationAxis`` through ``rotationCentre`` by ``rotationAngle``, or,
  without the angle, by the angle between the two centroids about the axis; the sign
  again the one that takes the patch onto its partner;
- unknown: opposite mean normals give a translation (as above); otherwise the rotation
  that turns the patch's outward normal into the partner's inward one, about an axis
  through the point that takes the centroid onto the partner's.

Every transform is checked: the image of every face centre of the patch must lie on the
partner patch (within the partner's largest face), else the case is refused naming the
boundary file and the patch.

Axisymmetric ``wedge`` patches (the front and back planes of a one-cell-thick wedge) are
paired the same way: a particle whose centre crosses one is rotated about the wedge axis
by the wedge angle onto the other, position, velocity, angular velocity and orientation
alike, and walks on inside the wedge.  A rotation about the axis keeps the distance r to
the axis and the axial coordinate, so the tracked (r, z) motion is that of the full
axisymmetric body, swirl included (a mirror would reverse the swirl).  OpenFOAM v1912's
own tracker instead keeps a particle on the wedge's mid-plane: ``KinematicParcel::move``
takes ``particle::deviationFromMeshCentre`` off every step's displacement, i.e. the
component along the wedge normal (``polyMesh::geometricD`` is -1 there) is set to the
mesh's centre (``meshTools::constrainToMeshCentre``), and ``particle::hitWedgePatch`` is a
fatal "should not be possible".  That projection keeps z but not r off the mid-plane; the
rotation here keeps both.  The pair is found from the patch types (exactly two
``wedge`` patches with faces; otherwise the wedges stay mirrors), the rotation from the
face geometry (the ``unknown`` rule below), checked like a cyclic pair's.  OpenFOAM writes
no value on a wedge face; its face value is the owner cell's turned by half the wedge
angle onto the face (``wedgeFvPatchField``, ``transform(faceT, ...)``), as here.

A transform is ``x' = R x + t`` (R (3, 3) proper orthogonal); velocities and angular
velocities turn with R and the orientation quaternion is pre-multiplied by R's.  The
kernels' table (``CyclicTable``) holds, per patch, R, t and R's quaternion, the partner
patch and the tets along the partner (searched when the walk from the hint fails), and
per boundary triangle a *hint*: a tet on the partner side next to the image of the
triangle's centroid, and a point inside it, from which the walk to the image of the
crossing point starts (``physics.boundaries.cyclic_crossing``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

CYCLIC_TYPES = ("cyclic", "cyclicAMI")
WEDGE = "wedge"
N_XFORM = 16   # R (9, row-major), t (3), quaternion of R (w, x, y, z)


class CyclicError(ValueError):
    """A cyclic pair cannot be used (partner missing, transform that does not match)."""


def wedge_pair(patch_types, patch_sizes=None) -> tuple[int, int] | None:
    """The indices of a mesh's two ``wedge`` patches (those with faces, when ``patch_sizes``
    (P,) is given), or None unless there are exactly two."""
    idx = [i for i, t in enumerate(patch_types) if t == WEDGE
           and (patch_sizes is None or patch_sizes[i] > 0)]
    return (idx[0], idx[1]) if len(idx) == 2 else None


def coupled_mask(patch_types, patch_sizes=None) -> np.ndarray:
    """(P,) bool: patches a particle crosses onto a partner (cyclic, cyclicAMI, and the
    two wedge patches of an axisymmetric case, ``wedge_pair``)."""
    m = np.array([t in CYCLIC_TYPES for t in patch_types], dtype=bool)
    wp = wedge_pair(patch_types, patch_sizes)
    if wp is not None:
        m[list(wp)] = True
    return m


@dataclass
class CyclicTable:
    """The cyclic pairs of a mesh, as the kernels read them (P patches, B triangles).

    Attributes:
        xform: (P, N_XFORM) float64, for a cyclic patch the transform to its partner
            (R row-major, t [m], quaternion of R); identity rows elsewhere.
        partner: (P,) int64 partner patch index, -1 for a patch that is not cyclic.
        hint_tet: (B,) int64 a partner-side tet next to the image of each triangle of a
            cyclic patch (-1 elsewhere); hint_xyz: (B, 3) [m] a point inside it.
        tet_ptr: (P + 1,) int64 and tets: the tets owning each patch's triangles (CSR).
        pairs: one line per pair (names, kind, transform) for the summary.
    """

    xform: np.ndarray
    partner: np.ndarray
    hint_tet: np.ndarray
    hint_xyz: np.ndarray
    tet_ptr: np.ndarray
    tets: np.ndarray
    pairs: list

    @property
    def any(self) -> bool:
        """Whether the mesh has a cyclic pair."""
        return bool((self.partner >= 0).any())

    def arrays(self) -> tuple:
        """(xform, partner, hint_tet, hint_xyz, tet_ptr, tets): the kernels' tuple."""
        return (self.xform, self.partner, self.hint_tet, self.hint_xyz, self.tet_ptr,
                self.tets)


def rotation_matrix(axis, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` [rad] about unit ``axis`` (3,) (right-handed)."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def matrix_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix R (3, 3) (Shepperd's method)."""
    tr = np.trace(R)
    i = int(np.argmax([tr, R[0, 0], R[1, 1], R[2, 2]]))
    if i == 0:
        w = 0.5 * np.sqrt(1.0 + tr)
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
             (R[1, 0] - R[0, 1]) / (4 * w)]
    else:
        j, k = (i % 3) + 1, ((i + 1) % 3) + 1
        a, b, c = i - 1, j - 1, k - 1
        s = 0.5 * np.sqrt(1.0 + R[a, a] - R[b, b] - R[c, c])
        q = [0.0] * 4
        q[0] = (R[c, b] - R[b, c]) / (4 * s)
        q[i] = s
        q[j] = (R[b, a] + R[a, b]) / (4 * s)
        q[k] = (R[c, a] + R[a, c]) / (4 * s)
    q = np.array(q)
    return q / np.linalg.norm(q) * (1.0 if q[0] >= 0 else -1.0)


def _vec(entry: dict, key: str, where: str) -> np.ndarray | None:
    if key not in entry:
        return None
    try:
        v = np.asarray(entry[key], dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise CyclicError(f"{where}: entry '{key}' must be a vector (x y z); got "
                          f"{entry[key]!r}") from None
    return v


def pair_transform(entry: dict, where: str, cA: np.ndarray, aA: np.ndarray,
                   cB: np.ndarray, aB: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """The transform (R (3, 3), t (3,), description) taking patch A onto its partner B.

    Args:
        entry: A's entries in ``constant/polyMesh/boundary`` (transform, separationVector,
            rotationAxis, rotationCentre, rotationAngle [deg]).
        where: names the file and patch in errors.
        cA, aA: (N, 3) A's face centres [m] and outward area vectors [m^2]; cB, aB: B's.
    """
    areaA, areaB = np.linalg.norm(aA, axis=1), np.linalg.norm(aB, axis=1)
    CA = (areaA[:, None] * cA).sum(axis=0) / areaA.sum()
    CB = (areaB[:, None] * cB).sum(axis=0) / areaB.sum()
    nA = aA.sum(axis=0)
    nB = aB.sum(axis=0)
    nA /= max(np.linalg.norm(nA), 1e-300)
    nB /= max(np.linalg.norm(nB), 1e-300)
    kind = str(entry.get("transform", "unknown"))
    I3 = np.eye(3)

    def best(cands):
        # the candidate (R, t) that takes A's centroid closest to B's
        errs = [np.linalg.norm(R @ CA + t - CB) for R, t in cands]
        return cands[int(np.argmin(errs))]

    if kind == "translational":
        s = _vec(entry, "separationVector", where)
        s = CB - CA if s is None else s
        R, t = best([(I3, s), (I3, -s)])
        desc = f"translation ({t[0]:.6g} {t[1]:.6g} {t[2]:.6g}) m"
    elif kind == "rotational":
        axis = _vec(entry, "rotationAxis", where)
        if axis is None or np.linalg.norm(axis) == 0:
            raise CyclicError(f"{where}: 'transform rotational' needs 'rotationAxis "
                              "(x y z)' (non-zero). Add it to the patch's entry.")
        centre = _vec(entry, "rotationCentre", where)
        centre = np.zeros(3) if centre is None else centre
        k = axis / np.linalg.norm(axis)
        if "rotationAngle" in entry:
            ang = np.deg2rad(float(entry["rotationAngle"]))
        else:
            u, v = CA - centre, CB - centre
            u, v = u - (u @ k) * k, v - (v @ k) * k
            ang = float(np.arctan2(np.cross(u, v) @ k, u @ v))
        cands = []
        for a in (ang, -ang):
            R = rotation_matrix(k, a)
            cands.append((R, centre - R @ centre))
        R, t = best(cands)
        used = ang if R is cands[0][0] else -ang
        desc = (f"rotation by {np.rad2deg(used):.6g} deg about ({k[0]:.6g} {k[1]:.6g} "
                f"{k[2]:.6g}) through ({centre[0]:.6g} {centre[1]:.6g} {centre[2]:.6g})")
    else:
        # OpenFOAM's 'unknown' (and the matching-only kinds): from the geometry
        c = float(nA @ -nB)
        if c > 1.0 - 1e-8:
            R, t = I3, CB - CA
            desc = f"translation ({t[0]:.6g} {t[1]:.6g} {t[2]:.6g}) m (from the geometry)"
        else:
            ax = np.cross(nA, -nB)
            ang = float(np.arctan2(np.linalg.norm(ax), c))
            R = rotation_matrix(ax / np.linalg.norm(ax), ang)
            # centre c on the axis line: (I - R) c = CB - R CA (least squares)
            centre = np.linalg.lstsq(I3 - R, CB - R @ CA, rcond=None)[0]
            t = centre - R @ centre
            desc = f"rotation by {np.rad2deg(ang):.6g} deg (from the geometry)"
    return R, t, desc


def check_transform(R: np.ndarray, t: np.ndarray, cA: np.ndarray, cB: np.ndarray,
                    rB: np.ndarray, where: str, partner: str) -> None:
    """CyclicError unless the image of every face centre cA (N, 3) lies on the partner's
    faces (within the largest face radius of rB (M,) [m] of a partner face centre cB)."""
    img = cA @ R.T + t
    d, _ = cKDTree(cB).query(img)
    tol = 1.5 * float(rB.max())
    bad = d > tol
    if bad.any():
        raise CyclicError(
            f"{where}: the transform to '{partner}' does not take the patch onto it: "
            f"{int(bad.sum())} of {d.size} face centres land {float(d.max()):.3g} m from "
            f"the nearest face of '{partner}' (faces there are {tol / 1.5:.3g} m across). "
            "Check 'transform', 'separationVector', 'rotationAxis', 'rotationCentre' and "
            "'rotationAngle' of the pair.")


def _tri_geometry(mesh, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroids (F, 3), outward area vectors (F, 3), circumscribing radii (F,) of
    boundary triangles ``faces`` of a TetMesh."""
    x = mesh.bface_xyz[faces].reshape(-1, 3, 3)
    c = x.mean(axis=1)
    area = 0.5 * np.linalg.norm(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), axis=1)
    out = -mesh.bface_normal[faces] * area[:, None]
    r = np.linalg.norm(x - c[:, None], axis=2).max(axis=1)
    return c, out, r


def identity_table(mesh) -> CyclicTable:
    """The table of a mesh without cyclic patches (the kernels still get the arrays)."""
    npatch = len(mesh.patch_names)
    xf = np.zeros((npatch, N_XFORM))
    xf[:, [0, 4, 8, 12]] = 1.0
    nb = mesh.bface_patch.shape[0]
    return CyclicTable(xform=xf, partner=np.full(npatch, -1, np.int64),
                       hint_tet=np.full(nb, -1, np.int64), hint_xyz=np.zeros((nb, 3)),
                       tet_ptr=np.zeros(npatch + 1, np.int64), tets=np.zeros(0, np.int64),
                       pairs=[])


def cyclic_table(mesh, entries: dict[str, dict], where: str = "constant/polyMesh/boundary"
                 ) -> CyclicTable:
    """The CyclicTable of a TetMesh whose ``patch_types`` name cyclic patches.

    Args:
        mesh: the TetMesh.
        entries: per patch name, its entries in ``constant/polyMesh/boundary``
            (``foam.case.boundary_entries``).
        where: the boundary file, for the messages.
    Raises:
        CyclicError naming the file and patch (partner missing or not cyclic, transform
        that does not take the patch onto its partner).
    """
    tab = identity_table(mesh)
    names = list(mesh.patch_names)
    sizes = np.bincount(mesh.bface_patch, minlength=len(names))
    cyc = [int(i) for i in np.flatnonzero(coupled_mask(mesh.patch_types, sizes))]
    if not cyc:
        return tab
    wp = wedge_pair(mesh.patch_types, sizes)
    faces_of = {i: np.flatnonzero(mesh.bface_patch == i) for i in range(len(names))}
    ptr = np.zeros(len(names) + 1, np.int64)
    tet_lists = []
    for i in range(len(names)):
        tl = np.unique(mesh.bface_tet[faces_of[i]]) if i in cyc else np.zeros(0, np.int64)
        tet_lists.append(tl)
        ptr[i + 1] = ptr[i] + tl.size
    tab.tet_ptr = ptr
    tab.tets = np.concatenate(tet_lists).astype(np.int64)
    for i in cyc:
        name = names[i]
        w = f"{where}: patch '{name}' ({mesh.patch_types[i]})"
        entry = entries.get(name, {})
        if mesh.patch_types[i] == WEDGE:
            j = wp[1] if i == wp[0] else wp[0]
            entry = {"transform": "unknown"}     # the rotation from the face geometry
            other = names[j]
            R, t, desc = _pair_from_faces(mesh, entry, w, faces_of[i], faces_of[j], other)
            _store(mesh, tab, i, j, R, t, faces_of[i], faces_of[j])
            if i < j:
                tab.pairs.append(f"{name} <-> {other} (wedge): {desc}")
            continue
        other = entry.get("neighbourPatch")
        if other is None:
            raise CyclicError(f"{w}: no 'neighbourPatch' entry. Name the partner patch.")
        other = str(other)
        if other not in names:
            raise CyclicError(f"{w}: neighbourPatch '{other}' is not a patch of the mesh "
                              f"(patches: {', '.join(names)}).")
        j = names.index(other)
        if mesh.patch_types[j] not in CYCLIC_TYPES or str(
                entries.get(other, {}).get("neighbourPatch")) != name:
            raise CyclicError(f"{w}: its neighbourPatch '{other}' is not a cyclic patch "
                              f"whose neighbourPatch is '{name}'. Fix the pair.")
        fa, fb = faces_of[i], faces_of[j]
        if fa.size == 0 or fb.size == 0:
            continue      # an empty patch (e.g. on a processor) has nothing to cross
        R, t, desc = _pair_from_faces(mesh, entry, w, fa, fb, other)
        _store(mesh, tab, i, j, R, t, fa, fb)
        if i < j:
            tab.pairs.append(f"{name} <-> {other} ({mesh.patch_types[i]}): {desc}")
    return tab


def _pair_from_faces(mesh, entry: dict, w: str, fa: np.ndarray, fb: np.ndarray,
                     other: str) -> tuple[np.ndarray, np.ndarray, str]:
    """``pair_transform`` of boundary triangles fa onto fb of a TetMesh, checked."""
    cA, aA, _ = _tri_geometry(mesh, fa)
    cB, aB, rB = _tri_geometry(mesh, fb)
    R, t, desc = pair_transform(entry, w, cA, aA, cB, aB)
    check_transform(R, t, cA, cB, rB, w, other)
    return R, t, desc


def _store(mesh, tab: CyclicTable, i: int, j: int, R: np.ndarray, t: np.ndarray,
           fa: np.ndarray, fb: np.ndarray) -> None:
    """Patch i's row of the table: the transform onto j and the partner-side hints (the
    partner triangle nearest to each triangle's image, its owner tet)."""
    tab.xform[i, :9] = R.ravel()
    tab.xform[i, 9:12] = t
    tab.xform[i, 12:] = matrix_quaternion(R)
    tab.partner[i] = j
    cB = mesh.bface_xyz[fb].reshape(-1, 3, 3).mean(axis=1)
    cA = mesh.bface_xyz[fa].reshape(-1, 3, 3).mean(axis=1)
    _, near = cKDTree(cB).query(cA @ R.T + t)
    ht = mesh.bface_tet[fb[near]]
    tab.hint_tet[fa] = ht
    tab.hint_xyz[fa] = mesh.centroids[ht]


def read_entries(case_dir: str | Path) -> tuple[dict[str, dict], str]:
    """Per patch name, its entries in the case's ``constant/polyMesh/boundary`` (or the
    first processor's, for a decomposed case), and that file's path."""
    from .foam.case import boundary_entries

    case_dir = Path(case_dir)
    p = case_dir / "constant" / "polyMesh" / "boundary"
    if not (p.is_file() or p.with_name("boundary.gz").is_file()):
        procs = sorted(case_dir.glob("processor*/constant/polyMesh/boundary*"))
        if procs:
            p = procs[0].with_name("boundary")
    return boundary_entries(p), str(p)


def coupled_face_values(fc, cells: np.ndarray, k: int) -> dict[str, np.ndarray]:
    """Face values of a cell field on the cyclic patches of a read case, from both sides.

    OpenFOAM writes no value on a cyclic patch; the face value it uses is the linear
    interpolate of the owner cell and of the partner face's owner cell, the latter
    transformed to this side.  Here the partner face is the one nearest to the face
    centre's image (face i of a conformal pair; the nearest face of a cyclicAMI partner:
    an approximation of the AMI weights), the weight w = d_n / (d_o + d_n) from the normal
    distances of the two cell centres to the faces.

    Args:
        fc: the FoamCase (``foam.case.read_case``); cells: (C, k) the cell values
            (k = 3: a vector, 9: a velocity gradient dU_i/dx_j, row-major).
    Returns:
        per cyclic patch name, (n_faces, k) face values.
    Raises:
        CyclicError as ``cyclic_table``.
    """
    from .foam.polytets import cell_centres_volumes, face_centres_areas

    pats = [p for p in fc.patches if p.type in CYCLIC_TYPES and p.size > 0]
    wp = wedge_pair([p.type for p in fc.patches], [p.size for p in fc.patches])
    if not pats and wp is None:
        return {}
    entries, where = read_entries(fc.path)
    fctr, farea = face_centres_areas(fc.points, fc.face_offsets, fc.face_points)
    out = {}
    if wp is not None:
        out.update(_wedge_face_values(fc, wp, cells, k, fctr, farea, where))
    cctr, _ = cell_centres_volumes(fctr, farea, fc.owner, fc.neighbour, fc.n_cells)
    by_name = {p.name: p for p in fc.patches}
    for pa in pats:
        w = f"{where}: patch '{pa.name}' ({pa.type})"
        other = str(entries.get(pa.name, {}).get("neighbourPatch"))
        pb = by_name.get(other)
        if pb is None or pb.size == 0:
            raise CyclicError(f"{w}: neighbourPatch '{other}' is not a patch of the mesh "
                              "with faces. Name the partner patch.")
        fa = np.arange(pa.start, pa.start + pa.size)
        fb = np.arange(pb.start, pb.start + pb.size)
        R, t, _ = pair_transform(entries.get(pa.name, {}), w, fctr[fa], farea[fa],
                                 fctr[fb], farea[fb])
        _, near = cKDTree(fctr[fb]).query(fctr[fa] @ R.T + t)
        fbn = fb[near]
        oa, ob = fc.owner[fa], fc.owner[fbn]
        na = farea[fa] / np.linalg.norm(farea[fa], axis=1)[:, None]
        nb = farea[fbn] / np.linalg.norm(farea[fbn], axis=1)[:, None]
        d_o = np.abs(np.einsum("ij,ij->i", fctr[fa] - cctr[oa], na))
        d_n = np.abs(np.einsum("ij,ij->i", fctr[fbn] - cctr[ob], nb))
        wgt = d_n / np.maximum(d_o + d_n, 1e-300)
        # the partner's value on this side: R^T maps the partner's frame back
        vb = cells[ob].reshape(-1, 3) if k == 3 else cells[ob].reshape(-1, 3, 3)
        vb = vb @ R if k == 3 else np.einsum("ji,njk,kl->nil", R, vb, R)
        out[pa.name] = (wgt[:, None] * cells[oa].reshape(-1, k)
                        + (1.0 - wgt[:, None]) * vb.reshape(-1, k))
    return out


def rotation_axis_angle(R: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit axis (3,) and angle [rad] in [0, pi] of a rotation matrix R (3, 3)."""
    ang = float(np.arccos(np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0)))
    ax = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    n = np.linalg.norm(ax)
    return (ax / n if n > 0 else np.array([1.0, 0.0, 0.0])), ang


def _wedge_face_values(fc, wp: tuple[int, int], cells: np.ndarray, k: int,
                       fctr: np.ndarray, farea: np.ndarray, where: str
                       ) -> dict[str, np.ndarray]:
    """Face values on the two wedge patches: the owner cell's value turned by half the
    wedge angle onto the face (OpenFOAM's ``wedgeFvPatchField``).  For patch A with the
    rotation R (axis k, angle alpha) onto B, the face's frame is the cell's (the mid-plane)
    turned by -alpha/2: U_f = H U_c, G_f = H G_c H^T with H = rotation(k, -alpha/2)."""
    out = {}
    pa, pb = fc.patches[wp[0]], fc.patches[wp[1]]
    for a, b in ((pa, pb), (pb, pa)):
        w = f"{where}: patch '{a.name}' (wedge)"
        fa = np.arange(a.start, a.start + a.size)
        fb = np.arange(b.start, b.start + b.size)
        R, _, _ = pair_transform({"transform": "unknown"}, w, fctr[fa], farea[fa],
                                 fctr[fb], farea[fb])
        axis, ang = rotation_axis_angle(R)
        H = rotation_matrix(axis, -0.5 * ang)
        c = cells[fc.owner[fa]]
        if k == 3:
            out[a.name] = c @ H.T
        else:
            out[a.name] = np.einsum("ij,njk,lk->nil", H, c.reshape(-1, 3, 3),
                                    H).reshape(-1, 9)
    return out


def _interpolate(mesh, pts: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation (in the tets) of vertex values (V, k) at pts (N, 3) [m];
    returns (values (N, k), found (N,) bool)."""
    from .mesh import locate

    cell = locate(mesh, pts)
    found = cell >= 0
    c = np.maximum(cell, 0)
    g = mesh.geo[c]
    d = pts - g[:, :3]
    l123 = np.einsum("nij,nj->ni", g[:, 3:].reshape(-1, 3, 3), d)
    lam = np.column_stack([1.0 - l123.sum(axis=1), l123])
    out = np.einsum("nk,nkj->nj", lam, values[mesh.tets[c]])
    return out, found


def turn_wedge_vertices(mesh, table: CyclicTable, U: np.ndarray, G: np.ndarray) -> int:
    """Put the boundary values of an axisymmetric wedge onto the wedge planes (in place).

    The faces of the other patches of a one-cell wedge (walls, inlets) have their centres
    on the mid-plane, and so have the values imposed there (a rotating wall's Omega x r);
    a vertex on a wedge plane that takes such a value gets it turned about the axis by
    half the wedge angle onto its plane (U <- H U, G <- H G H^T, H as in
    ``_wedge_face_values``).  A vertex on the axis (on both wedge planes) keeps only the
    axial component of U, as an axisymmetric field has there.  Returns the number of
    vertices changed.
    """
    wp = [int(p) for p in np.flatnonzero(table.partner >= 0)
          if mesh.patch_types[p] == WEDGE]
    if len(wp) != 2:
        return 0
    coupled = table.partner >= 0
    nv = mesh.points.shape[0]
    on = {p: np.zeros(nv, bool) for p in wp}
    for p in wp:
        on[p][mesh.bfaces[mesh.bface_patch == p].ravel()] = True
    on_other = np.zeros(nv, bool)
    on_other[mesh.bfaces[~coupled[mesh.bface_patch]].ravel()] = True
    axis_v = on[wp[0]] & on[wp[1]]
    n = 0
    for p in wp:
        R = table.xform[p, :9].reshape(3, 3)
        k, ang = rotation_axis_angle(R)
        H = rotation_matrix(k, -0.5 * ang)
        v = np.flatnonzero(on[p] & on_other & ~axis_v)
        U[v] = U[v] @ H.T
        G[v] = np.einsum("ij,njk,lk->nil", H, G[v], H)
        n += v.size
    v = np.flatnonzero(axis_v)
    U[v] = np.outer(U[v] @ k, k)
    return n + v.size


def average_across_pairs(mesh, table: CyclicTable, U: np.ndarray, G: np.ndarray) -> int:
    """Make the vertex values continuous across the cyclic pairs (in place).

    A vertex on a cyclic patch (and on no other patch, so that wall and inlet vertices
    keep their imposed values) gets the mean of its own value and of the value
    interpolated at its image on the partner side, turned back: U <- (U + R^T U') / 2,
    G <- (G + R^T G' R) / 2 (G (V, 3, 3) dU_i/dx_j).  On a conformal pair the image is a
    vertex, so both sides then hold the same value (transformed); on a cyclicAMI pair
    the two sides agree to the interpolation error.  Returns the number of vertices
    changed.
    """
    if not table.any:
        return 0
    cyc_patch = table.partner >= 0
    on_cyc = np.zeros(mesh.points.shape[0], bool)
    on_other = np.zeros(mesh.points.shape[0], bool)
    cyc_face = cyc_patch[mesh.bface_patch]
    on_cyc[mesh.bfaces[cyc_face].ravel()] = True
    on_other[mesh.bfaces[~cyc_face].ravel()] = True
    U0 = U.copy()
    G0 = G.reshape(-1, 9).copy()
    both = np.concatenate([U0, G0], axis=1)
    n = 0
    for p in np.flatnonzero(cyc_patch):
        verts = np.unique(mesh.bfaces[mesh.bface_patch == p])
        verts = verts[on_cyc[verts] & ~on_other[verts]]
        if verts.size == 0:
            continue
        R = table.xform[p, :9].reshape(3, 3)
        t = table.xform[p, 9:12]
        val, found = _interpolate(mesh, mesh.points[verts] @ R.T + t, both)
        v = verts[found]
        Ub = val[found, :3] @ R                          # R^T U'
        Gb = np.einsum("ji,njk,kl->nil", R, val[found, 3:].reshape(-1, 3, 3), R)
        U[v] = 0.5 * (U0[v] + Ub)
        G[v] = 0.5 * (G0[v].reshape(-1, 3, 3) + Gb)
        n += v.size
    return n
