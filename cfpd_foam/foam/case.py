"""Read a solved OpenFOAM case: times, polyMesh, cell and patch values of U and grad(U).

Parsing is done by foamlib (ASCII, binary and gzip-compressed files); this
module turns what it returns into flat numpy arrays and checks that the case
is one cfpd_foam can use: a reconstructed case and the fields U and grad(U) at the
chosen time.  Any polyMesh is read (tetrahedra, hexahedra, prisms, polyhedra); ``foam.
polytets`` decomposes the non-tetrahedral ones.

Conventions: OpenFOAM's ``grad(U)`` tensor is T_ij = d U_j / d x_i.  This
module returns the *velocity gradient* ``gradU[c, i, j] = d U_i / d x_j`` (the
chapter's d_j U_i), i.e. the transpose of what OpenFOAM writes.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np


class FoamCaseError(Exception):
    """A case that cannot be read; the message says where and what to do."""


@dataclass
class PatchInfo:
    """One boundary patch of the polyMesh.

    Attributes:
        name: patch name, e.g. ``"walls"``.
        type: polyMesh patch type (``wall``, ``patch``, ``symmetry``, ...).
        start: index of the patch's first face in the face list.
        size: number of faces.
    """

    name: str
    type: str
    start: int
    size: int


@dataclass
class FieldData:
    """Cell and patch values of one field.

    Attributes:
        cells: (C, 3) for U [m/s], (C, 3, 3) velocity gradient [1/s] for grad(U).
        patch_values: per patch name, (n_faces, ...) face values, or None when the
            file stores no value (e.g. ``zeroGradient``, ``noSlip``).
        patch_bc: per patch name, the boundary-condition type written in the file.
    """

    cells: np.ndarray
    patch_values: dict[str, np.ndarray | None]
    patch_bc: dict[str, str]


@dataclass
class FoamCase:
    """A solved OpenFOAM case at one time.

    Attributes:
        path: case directory.
        time: name of the time directory that was read (e.g. ``"2.5"``).
        points: (P, 3) mesh points [m].
        faces: (F, 3) point indices of each face when every face is a triangle, else None.
        face_offsets: (F+1,), face_points: the point indices of face f are
            ``face_points[face_offsets[f]:face_offsets[f+1]]`` (any polygon).
        owner: (F,) owner cell of each face.
        neighbour: (F_internal,) neighbour cell of each internal face.
        n_cells: number of cells C.
        patches: boundary patches in file order.
        U: velocity field.
        gradU: velocity-gradient field (d U_i / d x_j, see module docstring).
        cell_kinds: e.g. ``"400 hexahedra"`` (counts of each cell shape).
        is_tet: every cell is a tetrahedron (4 triangular faces).
    """

    path: Path
    time: str
    points: np.ndarray
    faces: np.ndarray | None
    face_offsets: np.ndarray
    face_points: np.ndarray
    owner: np.ndarray
    neighbour: np.ndarray
    n_cells: int
    patches: list[PatchInfo]
    U: FieldData
    gradU: FieldData
    cell_kinds: str = ""
    is_tet: bool = True


_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def _foam_file(path: Path):
    """(foamlib file, path) of ``path`` or ``path.gz``, its list sizes checked first
    (``listcheck``: a count that does not match would make foamlib hang); (None, path)
    if neither exists."""
    f, p, _ = _foam_file_bytes(path)
    return f, p


def _foam_file_bytes(path: Path):
    """``_foam_file`` and the file's decompressed bytes (None if it does not exist)."""
    from foamlib import FoamFieldFile, FoamFile

    from .listcheck import check_field_lists, check_mesh_lists, read_bytes

    for p in (path, path.with_name(path.name + ".gz")):
        if p.is_file():
            mesh_file = p.parent.name == "polyMesh"
            data = read_bytes(p)
            if not data.strip():
                raise FoamCaseError(f"{p}: the file is empty. Write it again (rerun the "
                                    f"{'mesh conversion' if mesh_file else 'solver'}).")
            if mesh_file:
                if path.name != "boundary":
                    check_mesh_lists(p, data)
                return FoamFile(p), p, data
            check_field_lists(p, data)
            return FoamFieldFile(p), p, data
        if p.exists():
            raise FoamCaseError(f"{p}: is not a file. Expected an OpenFOAM file there.")
    return None, path, None


def _parsed(f, p: Path, get):
    """``get(f)`` with foamlib's parse errors turned into a FoamCaseError naming ``p``."""
    try:
        return get(f)
    except FoamCaseError:
        raise
    except Exception as exc:  # foamlib raises its own decode errors (and others)
        raise FoamCaseError(
            f"{p}: cannot be parsed ({type(exc).__name__}: {str(exc)[:300]}). The file is "
            "damaged or not an OpenFOAM file; write it again."
        ) from None


def list_times(case_dir: str | Path) -> list[str]:
    """Names of the numeric time directories of a case, in increasing time order."""
    case_dir = Path(case_dir)
    times = [d.name for d in case_dir.iterdir() if d.is_dir() and _NUMBER.match(d.name)]
    return sorted(times, key=float)


def check_case_dir(case_dir: Path, decomposed_ok: bool = True) -> None:
    """Raise FoamCaseError unless case_dir is a case with a mesh (its own, or, if
    ``decomposed_ok``, in processor*/ for ``foam.decomposed``)."""
    if case_dir.is_file():
        raise FoamCaseError(f"{case_dir}: is a file, not a folder. Give the path of the "
                            "OpenFOAM case folder (the one that holds system/ and constant/).")
    if not case_dir.is_dir():
        raise FoamCaseError(f"{case_dir}: no such directory. Give the path of an OpenFOAM case.")
    if not (case_dir / "system" / "controlDict").is_file():
        raise FoamCaseError(
            f"{case_dir}: not an OpenFOAM case (no system/controlDict). "
            "Give the case directory, the one that holds system/, constant/ and the time folders."
        )
    if not (case_dir / "constant" / "polyMesh" / "points").exists() and not (
        case_dir / "constant" / "polyMesh" / "points.gz"
    ).exists():
        if any(case_dir.glob("processor*/constant/polyMesh")):
            if decomposed_ok:
                return
            raise FoamCaseError(
                f"{case_dir}: the case is decomposed (processor*/) and was not reconstructed. "
                "Run 'reconstructParMesh -constant' and 'reconstructPar' in the case first."
            )
        raise FoamCaseError(
            f"{case_dir}/constant/polyMesh: no mesh. Run the case's Allrun (or gmshToFoam) first."
        )


def select_time(case_dir: str | Path, time: str | float | None = None) -> str:
    """The time directory to read: ``time`` if given (matched numerically), else the latest
    time that holds U and grad(U) (else the latest with U, and reading will say how to write
    grad(U)).  Raises FoamCaseError naming the available times."""
    case_dir = Path(case_dir)
    times = list_times(case_dir)
    with_u = [t for t in times if (case_dir / t / "U").exists() or (case_dir / t / "U.gz").exists()]
    if time is None or str(time) == "latestTime":
        if not with_u:
            hint = ""
            if any(case_dir.glob("processor*/[0-9]*/U*")):
                hint = " The results are in processor*/: run 'reconstructPar' first."
            raise FoamCaseError(
                f"{case_dir}: no time directory holds a U field (times: {times or 'none'}). "
                f"Solve the flow first (the case's Allrun).{hint}"
            )
        if [t for t in with_u if float(t) != 0.0] == [] and with_u:
            raise FoamCaseError(
                f"{case_dir}: only the initial conditions (time {with_u[0]}) hold U; the flow "
                "has not been solved. Run the solver (the case's Allrun), or pass --time 0 "
                "to track in the initial field."
            )
        # prefer the latest time that also holds grad(U): a case shared with a Lagrangian
        # solver may have later output times with U only
        both = [t for t in with_u if (case_dir / t / "grad(U)").exists()
                or (case_dir / t / "grad(U).gz").exists()]
        return both[-1] if both else with_u[-1]
    for t in times:
        if abs(float(t) - float(time)) <= 1e-12 * max(1.0, abs(float(time))):
            return t
    raise FoamCaseError(
        f"{case_dir}: time {time} not found; the case has times {times}. "
        "Choose one of them (option --time / entry 'time') or omit it for the latest."
    )


def _read_points(case_dir: Path) -> np.ndarray:
    f, p = _foam_file(case_dir / "constant" / "polyMesh" / "points")
    if f is None:
        raise FoamCaseError(f"{p}: missing. The polyMesh is incomplete; regenerate the mesh.")
    pts = _parsed(f, p, lambda f: np.asarray(f[None], dtype=np.float64))
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise FoamCaseError(f"{p}: expected a list of 3-vectors, got shape {pts.shape}.")
    return _finite(pts, p, "points", "points")


def _read_labels(case_dir: Path, name: str) -> np.ndarray:
    from .ascii_lists import read_ascii_labels

    f, p, data = _foam_file_bytes(case_dir / "constant" / "polyMesh" / name)
    if f is None:
        raise FoamCaseError(f"{p}: missing. The polyMesh is incomplete; regenerate the mesh.")
    fast = read_ascii_labels(data)
    if fast is not None:
        return fast
    return _parsed(f, p, lambda f: np.asarray(f[None], dtype=np.int64).ravel())


def _read_faces(case_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """Faces as (offsets (F+1,), flat point indices)."""
    from .ascii_lists import read_ascii_faces

    f, p, data = _foam_file_bytes(case_dir / "constant" / "polyMesh" / "faces")
    if f is None:
        raise FoamCaseError(f"{p}: missing. The polyMesh is incomplete; regenerate the mesh.")
    fast = read_ascii_faces(data)
    if fast is not None:
        return fast
    data = _parsed(f, p, lambda f: f[None])
    if (isinstance(data, tuple) and len(data) == 2 and isinstance(data[0], np.ndarray)
            and str(f.class_) == "faceCompactList"):
        # binary faceCompactList: (offsets (F+1,), flat point labels)
        return np.asarray(data[0], dtype=np.int64), np.asarray(data[1], dtype=np.int64)
    if isinstance(data, np.ndarray) and data.ndim == 2:
        n, k = data.shape
        return np.arange(0, n * k + 1, k, dtype=np.int64), data.astype(np.int64).ravel()
    sizes = np.fromiter((len(x) for x in data), dtype=np.int64, count=len(data))
    offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    flat = np.concatenate([np.asarray(x, dtype=np.int64) for x in data])
    return offsets, flat


def _read_boundary(case_dir: Path) -> list[PatchInfo]:
    f, p = _foam_file(case_dir / "constant" / "polyMesh" / "boundary")
    if f is None:
        raise FoamCaseError(f"{p}: missing. The polyMesh is incomplete; regenerate the mesh.")
    raw = _parsed(f, p, lambda f: f[None])
    items = raw.items() if isinstance(raw, dict) else raw
    patches = []
    try:
        for item in items:
            name, d = item
            patches.append(
                PatchInfo(str(name), str(d["type"]), int(d["startFace"]), int(d["nFaces"]))
            )
    except (TypeError, ValueError, KeyError) as exc:
        raise FoamCaseError(
            f"{p}: expected a list of patches 'name {{ type ...; nFaces N; startFace S; }}' "
            f"({type(exc).__name__}: {exc}). The file is damaged; regenerate the mesh."
        ) from None
    return patches


def boundary_entries(path: Path) -> dict[str, dict]:
    """Per patch name, all its entries in the polyMesh ``boundary`` file at ``path`` (or
    ``path.gz``): type, nFaces, startFace and, for coupled patches, neighbourPatch,
    transform, separationVector, rotationAxis, ... as foamlib parses them."""
    f, p = _foam_file(Path(path))
    if f is None:
        raise FoamCaseError(f"{p}: missing. The polyMesh is incomplete; regenerate the mesh.")
    raw = _parsed(f, p, lambda f: f[None])
    items = raw.items() if isinstance(raw, dict) else raw
    try:
        return {str(name): dict(d) for name, d in items}
    except (TypeError, ValueError) as exc:
        raise FoamCaseError(f"{p}: expected a list of patches 'name {{ type ...; }}' "
                            f"({type(exc).__name__}: {exc}). The file is damaged; "
                            "regenerate the mesh.") from None


def _describe_cells(face_sizes: np.ndarray, cell_of_face: np.ndarray, n_cells: int) -> str:
    n_faces = np.bincount(cell_of_face, minlength=n_cells)
    n_tri = np.bincount(cell_of_face, weights=(face_sizes == 3), minlength=n_cells).astype(int)
    n_quad = np.bincount(cell_of_face, weights=(face_sizes == 4), minlength=n_cells).astype(int)
    kinds = {
        "tetrahedra": (n_faces == 4) & (n_tri == 4),
        "pyramids": (n_faces == 5) & (n_tri == 4) & (n_quad == 1),
        "prisms": (n_faces == 5) & (n_tri == 2) & (n_quad == 3),
        "hexahedra": (n_faces == 6) & (n_quad == 6),
    }
    other = ~np.any(np.stack(list(kinds.values())), axis=0)
    parts = [f"{int(m.sum())} {k}" for k, m in kinds.items() if m.any()]
    if other.any():
        parts.append(f"{int(other.sum())} other polyhedra")
    return ", ".join(parts)


def _read_field(case_dir: Path, time: str, name: str, patches: list[PatchInfo],
                n_cells: int, rank: int, how_to_write: str) -> FieldData:
    f, p = _foam_file(case_dir / time / name)
    if f is None:
        raise FoamCaseError(f"{case_dir / time / name}: missing. {how_to_write}")
    shape = (3,) if rank == 1 else (9,)
    try:
        internal = f.internal_field
        bfield = f.boundary_field
    except Exception as exc:  # foamlib raises its own parse errors
        raise FoamCaseError(f"{p}: cannot be parsed as a field file ({exc}).") from exc
    cells = _as_values(internal, n_cells, shape, p, "internalField")
    patch_values: dict[str, np.ndarray | None] = {}
    patch_bc: dict[str, str] = {}
    for patch in patches:
        if patch.name not in bfield:
            raise FoamCaseError(
                f"{p}: boundaryField has no entry for patch '{patch.name}'. "
                "The field does not belong to this mesh; rerun the solver."
            )
        entry = bfield[patch.name]
        patch_bc[patch.name] = str(entry.get("type", ""))
        if "value" in entry and patch.size > 0:
            patch_values[patch.name] = _as_values(
                entry["value"], patch.size, shape, p, f"boundaryField/{patch.name}/value",
                "faces")
        else:
            patch_values[patch.name] = None
    if rank == 2:
        # OpenFOAM writes T_ij = dU_j/dx_i; return dU_i/dx_j
        cells = cells.reshape(-1, 3, 3).transpose(0, 2, 1).copy()
        for k, v in patch_values.items():
            if v is not None:
                patch_values[k] = v.reshape(-1, 3, 3).transpose(0, 2, 1).copy()
    return FieldData(cells=cells, patch_values=patch_values, patch_bc=patch_bc)


def _as_values(value, n: int, shape: tuple[int, ...], path: Path, entry: str,
               what: str = "cells") -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape == shape:  # uniform
        return _finite(np.broadcast_to(arr, (n, *shape)).copy(), path, entry, what)
    if arr.shape != (n, *shape):
        raise FoamCaseError(
            f"{path}: entry '{entry}' has shape {arr.shape}, expected ({n}, {shape[0]}). "
            "The field and the mesh do not match; rerun the solver on this mesh."
        )
    return _finite(np.ascontiguousarray(arr), path, entry, what)


def _finite(arr: np.ndarray, path: Path, entry: str, what: str = "cells") -> np.ndarray:
    """``arr`` (n, ...) unchanged if every value is finite, else FoamCaseError naming the
    file, the entry and the first rows (cells, faces or points) holding NaN or inf."""
    bad = ~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1)
    if bad.any():
        rows = np.flatnonzero(bad)
        first = ", ".join(str(int(i)) for i in rows[:10]) + (", ..." if rows.size > 10 else "")
        raise FoamCaseError(
            f"{path}: entry '{entry}' holds non-finite values (nan or inf) in {rows.size} of "
            f"{arr.shape[0]} {what} (first, counting from 0: {first}). The solution diverged "
            "or the file was damaged; rerun the solver (check its log) and write it again."
        )
    return arr


def read_case(case_dir: str | Path, time: str | float | None = None) -> FoamCase:
    """Read the mesh and the U and grad(U) fields of a solved tetrahedral case.

    Args:
        case_dir: the OpenFOAM case directory.
        time: time to read (number or name); None or "latestTime" for the latest time
            that holds U.

    Returns:
        FoamCase with flat numpy arrays (SI units).

    Raises:
        FoamCaseError: not a case, not reconstructed, time not found, a field missing.
    """
    case_dir = Path(case_dir).resolve()
    check_case_dir(case_dir, decomposed_ok=False)
    tname = select_time(case_dir, time)
    points = _read_points(case_dir)
    offsets, flat = _read_faces(case_dir)
    owner = _read_labels(case_dir, "owner")
    neighbour = _read_labels(case_dir, "neighbour")
    patches = _read_boundary(case_dir)
    n_faces = len(offsets) - 1
    if owner.size != n_faces:
        raise FoamCaseError(
            f"{case_dir}/constant/polyMesh/owner: {owner.size} entries for {n_faces} faces."
        )
    n_cells = int(owner.max()) + 1 if owner.size else 0
    if neighbour.size:
        n_cells = max(n_cells, int(neighbour.max()) + 1)
    sizes = np.diff(offsets)
    cell_of_face = np.concatenate([owner, neighbour])
    size_of = np.concatenate([sizes, sizes[: neighbour.size]])
    faces_per_cell = np.bincount(cell_of_face, minlength=n_cells)
    if np.any(sizes < 3):
        bad = int(np.flatnonzero(sizes < 3)[0])
        raise FoamCaseError(
            f"{case_dir}/constant/polyMesh/faces: face {bad} has {int(sizes[bad])} points "
            "(a face needs at least 3). The mesh is broken; regenerate it and run checkMesh."
        )
    is_tet = bool(np.all(sizes == 3) and np.all(faces_per_cell == 4))
    faces = flat.reshape(-1, 3) if np.all(sizes == 3) else None
    write_u = "Solve the flow first (the case's Allrun runs the solver)."
    write_grad = (
        "Write it with:  postProcess -func 'grad(U)' -time " + tname
        + "  (or the solver's -postProcess -func 'grad(U)' -latestTime)."
    )
    U = _read_field(case_dir, tname, "U", patches, n_cells, 1, write_u)
    gradU = _read_field(case_dir, tname, "grad(U)", patches, n_cells, 2, write_grad)
    return FoamCase(
        path=case_dir, time=tname, points=points, faces=faces, face_offsets=offsets,
        face_points=flat, owner=owner, neighbour=neighbour, n_cells=n_cells, patches=patches,
        U=U, gradU=gradU, cell_kinds=_describe_cells(size_of, cell_of_face, n_cells),
        is_tet=is_tet,
    )


def mesh_files(case_dir: str | Path) -> list[Path]:
    """The polyMesh files whose content defines the mesh (for cache keys)."""
    pm = Path(case_dir) / "constant" / "polyMesh"
    out = []
    for name in ("points", "faces", "owner", "neighbour", "boundary"):
        for p in (pm / name, pm / (name + ".gz")):
            if p.is_file():
                out.append(p)
    return out
