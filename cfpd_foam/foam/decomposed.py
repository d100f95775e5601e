"""Read a decomposed OpenFOAM case (``processor*/`` directories) as one FoamCase.

``decomposePar`` (and a parallel solver) leaves, in each ``processorK/``, the
subdomain's ``constant/polyMesh`` with the addressing into the undecomposed mesh
and the subdomain's time directories:

- ``pointProcAddressing``: the global point of each local point;
- ``cellProcAddressing``: the global cell of each local cell;
- ``faceProcAddressing``: per local face, ``±(global face + 1)``; negative when the
  local face is the global one turned over (its local owner is the global neighbour;
  OpenFOAM's ``face::reverseFace`` keeps the first point and reverses the rest);
- ``boundaryProcAddressing``: the global patch of each local patch (-1: processor).

From these this module rebuilds the undecomposed polyMesh and the cell and patch
values of U and grad(U) exactly as ``reconstructPar`` / ``reconstructParMesh``
would (same point, face and cell numbering, values copied, no arithmetic), so
``foam.load_case`` builds the same TetMesh and vertex fields from either.  The time
read is the latest one that holds U in every processor directory (or the one asked
for, which must exist in all of them).
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .case import (
    FieldData,
    FoamCase,
    FoamCaseError,
    PatchInfo,
    _describe_cells,
    _foam_file,
    _read_boundary,
    _read_faces,
    _read_field,
    _read_labels,
    _read_points,
    list_times,
)

__all__ = ["DecomposedCase", "decomposed_case", "open_decomposed", "processor_dirs"]

log = logging.getLogger(__name__)

_PROC = re.compile(r"^processor(\d+)$")
_ADDRESSING = ("pointProcAddressing", "faceProcAddressing", "cellProcAddressing")
_MESH_FILES = ("points", "faces", "owner", "neighbour", "boundary", *_ADDRESSING,
               "boundaryProcAddressing")
_PROCESSOR_PATCH_TYPES = ("processor", "processorCyclic")


def processor_dirs(case_dir: str | Path) -> list[Path]:
    """The ``processorK`` directories of a case, in increasing K (empty if none)."""
    case_dir = Path(case_dir)
    if not case_dir.is_dir():
        return []
    found = [(int(m.group(1)), d) for d in case_dir.iterdir()
             if d.is_dir() and (m := _PROC.match(d.name))]
    return [d for _, d in sorted(found)]


def _has(path: Path) -> bool:
    return path.is_file() or path.with_name(path.name + ".gz").is_file()


def _has_u(d: Path, t: str) -> bool:
    return _has(d / t / "U")


def _has_grad(d: Path, t: str) -> bool:
    return _has(d / t / "grad(U)")


def _reconstructed_has(case_dir: Path, time: str | float | None) -> bool:
    """True when the case itself (not processor*/) has a mesh and the time to read."""
    if not _has(case_dir / "constant" / "polyMesh" / "points"):
        return False
    solved = [t for t in list_times(case_dir) if _has_u(case_dir, t)]
    if time is None or str(time) == "latestTime":
        return any(float(t) != 0.0 for t in solved)
    return any(abs(float(t) - float(time)) <= 1e-12 * max(1.0, abs(float(time)))
               for t in solved)


@dataclass
class DecomposedCase:
    """A decomposed case at one time, ready to be read.

    Attributes:
        path: case directory; time: the time directory read in every processor.
        processors: ``processor0 .. processorN-1``.
    """

    path: Path
    time: str
    processors: list[Path]

    def mesh_files(self) -> list[Path]:
        """Every processor's polyMesh and addressing files (for cache keys)."""
        out = []
        for d in self.processors:
            pm = d / "constant" / "polyMesh"
            for name in _MESH_FILES:
                for p in (pm / name, pm / (name + ".gz")):
                    if p.is_file():
                        out.append(p)
        return out

    def field_files(self) -> list[Path]:
        """U and grad(U) of every processor at ``time`` (those that exist)."""
        out = []
        for d in self.processors:
            for name in ("U", "grad(U)"):
                for p in (d / self.time / name, d / self.time / (name + ".gz")):
                    if p.is_file():
                        out.append(p)
        return out

    def read(self) -> FoamCase:
        """The undecomposed FoamCase (see the module docstring)."""
        return _assemble(self)


def open_decomposed(case_dir: str | Path, time: str | float | None = None) -> DecomposedCase:
    """Check a decomposed case and choose its time.

    Args:
        case_dir: the case directory (the one holding ``processor*/``).
        time: time to read (None or "latestTime": the latest that holds U in every
            processor directory, preferring one that also holds grad(U)).

    Raises:
        FoamCaseError: no or missing processor directories, missing addressing, no time
            common to all processors, the asked time missing in some.
    """
    case_dir = Path(case_dir).resolve()
    if not (case_dir / "system" / "controlDict").is_file():
        raise FoamCaseError(
            f"{case_dir}: not an OpenFOAM case (no system/controlDict). Give the case "
            "directory, the one that holds system/ and the processor* folders."
        )
    procs = processor_dirs(case_dir)
    if not procs:
        collated = sorted(d.name for d in case_dir.glob("processors[0-9]*") if d.is_dir())
        if collated:
            raise FoamCaseError(
                f"{case_dir}: {', '.join(collated)} is a collated decomposition, which cfpd_foam "
                "does not read. Decompose with 'decomposePar -fileHandler uncollated' (one "
                "processorK directory per rank), or reconstruct the case (reconstructPar)."
            )
        raise FoamCaseError(f"{case_dir}: no processor* directories; the case is not decomposed.")
    numbers = [int(_PROC.match(d.name).group(1)) for d in procs]
    missing = sorted(set(range(max(numbers) + 1)) - set(numbers))
    n_dict = _subdomains_in_dict(case_dir)
    if n_dict is not None and n_dict > max(numbers) + 1:
        missing += list(range(max(numbers) + 1, n_dict))
    if missing:
        raise FoamCaseError(
            f"{case_dir}: the decomposition is incomplete: "
            f"{', '.join(f'processor{k}' for k in missing)} missing (found "
            f"{', '.join(d.name for d in procs)}). Decompose the case again (decomposePar -force) "
            "and rerun the solver, or read a reconstructed case."
        )
    for d in procs:
        pm = d / "constant" / "polyMesh"
        for name in ("points", "faces", "owner", "neighbour", "boundary", *_ADDRESSING):
            if not _has(pm / name):
                raise FoamCaseError(
                    f"{pm / name}: missing. A decomposed case needs each processor's polyMesh "
                    "with its pointProcAddressing, faceProcAddressing and cellProcAddressing "
                    "(written by decomposePar). Decompose the case again (decomposePar -force)."
                )
    return DecomposedCase(case_dir, _common_time(case_dir, procs, time), procs)


def decomposed_case(case_dir: str | Path, time: str | float | None = None,
                    decomposed: bool | None = None) -> DecomposedCase | None:
    """The decomposed case to read, or None to read the case as reconstructed.

    Args:
        decomposed: True: read ``processor*/`` (error if there are none); False: never;
            None: read ``processor*/`` when the case has them and has no mesh of its own or
            no solved time of its own (or not the time asked for).
    """
    case_dir = Path(case_dir).resolve()
    if decomposed is False:
        return None
    if decomposed is None:
        if _reconstructed_has(case_dir, time) or not (
                processor_dirs(case_dir) or any(case_dir.glob("processors[0-9]*"))):
            return None
        log.info("reading the decomposed case in %s/processor*", case_dir)
    return open_decomposed(case_dir, time)


def _subdomains_in_dict(case_dir: Path) -> int | None:
    """numberOfSubdomains of system/decomposeParDict (None: no such file or entry)."""
    f, _ = _foam_file(case_dir / "system" / "decomposeParDict")
    if f is None:
        return None
    try:
        return int(f["numberOfSubdomains"])
    except (KeyError, TypeError, ValueError):
        return None


def _common_time(case_dir: Path, procs: list[Path], time: str | float | None) -> str:
    per_proc = {d.name: [t for t in list_times(d) if _has_u(d, t)] for d in procs}
    if time is not None and str(time) != "latestTime":
        lacking = []
        name = None
        for d in procs:
            match = [t for t in per_proc[d.name]
                     if abs(float(t) - float(time)) <= 1e-12 * max(1.0, abs(float(time)))]
            if match:
                name = name or match[0]
            else:
                lacking.append(d.name)
        if lacking:
            raise FoamCaseError(
                f"{case_dir}: time {time} with U is not in {', '.join(lacking)} (times with U: "
                f"{_describe_times(per_proc)}). Choose a time every processor holds, or omit it."
            )
        return name
    common = set(per_proc[procs[0].name])
    for d in procs[1:]:
        common &= set(per_proc[d.name])
    common_names = sorted(common, key=float)
    solved = [t for t in common_names if float(t) != 0.0]
    if not solved:
        raise FoamCaseError(
            f"{case_dir}: no solved time (> 0) holds U in every processor directory "
            f"({_describe_times(per_proc)}). Run the solver in parallel to the end "
            "(the case's Allrun -np N), or pass --time 0 to track in the initial field."
        )
    latest = {d.name: (per_proc[d.name][-1] if per_proc[d.name] else None) for d in procs}
    if len(set(latest.values())) > 1:
        log.warning("%s: the processor directories end at different times (%s); reading %s, "
                    "the latest time they all hold", case_dir,
                    ", ".join(f"{k} {v}" for k, v in latest.items()), solved[-1])
    both = [t for t in solved if all(_has_grad(d, t) for d in procs)]
    return both[-1] if both else solved[-1]


def _describe_times(per_proc: dict[str, list[str]]) -> str:
    return "; ".join(f"{k}: {', '.join(v) or 'none'}" for k, v in per_proc.items())


@dataclass
class _Part:
    """One processor's mesh and its addressing into the global mesh."""

    path: Path
    points: np.ndarray
    faces: np.ndarray          # (F_k, 3) local point indices
    owner: np.ndarray
    neighbour: np.ndarray
    patches: list[PatchInfo]
    point_addr: np.ndarray     # (P_k,) global point
    face_addr: np.ndarray      # (F_k,) global face
    face_flip: np.ndarray      # (F_k,) True: local face is the global one turned over
    cell_addr: np.ndarray      # (C_k,) global cell


def _read_part(d: Path) -> _Part:
    pm = d / "constant" / "polyMesh"
    points = _read_points(d)
    offsets, flat = _read_faces(d)
    sizes = np.diff(offsets)
    owner = _read_labels(d, "owner")
    neighbour = _read_labels(d, "neighbour")
    patches = _read_boundary(d)
    paddr = _read_labels(d, "pointProcAddressing")
    faddr = _read_labels(d, "faceProcAddressing")
    caddr = _read_labels(d, "cellProcAddressing")
    n_faces = sizes.size
    n_cells = int(max(owner.max(initial=-1), neighbour.max(initial=-1))) + 1
    for name, arr, n, what in (("pointProcAddressing", paddr, points.shape[0], "points"),
                               ("faceProcAddressing", faddr, n_faces, "faces"),
                               ("cellProcAddressing", caddr, n_cells, "cells"),
                               ("owner", owner, n_faces, "faces")):
        if arr.size != n:
            raise FoamCaseError(
                f"{pm / name}: {arr.size} entries for the {n} {what} of this "
                "processor's mesh. The decomposition is inconsistent; decompose the case again "
                "(decomposePar -force)."
            )
    if np.any(faddr == 0):
        raise FoamCaseError(f"{pm / 'faceProcAddressing'}: holds 0 (entries are ±(face + 1)).")
    if np.any(sizes != 3):
        cell_of_face = np.concatenate([owner, neighbour])
        size_of = np.concatenate([sizes, sizes[: neighbour.size]])
        raise FoamCaseError(
            f"{pm}: the mesh is not purely tetrahedral "
            f"({_describe_cells(size_of, cell_of_face, n_cells)} of {n_cells} cells). "
            "A decomposed case is read directly only for tetrahedral meshes; for this mesh "
            "reconstruct the case first (reconstructPar, then postProcess -func 'grad(U)'), "
            "and cfpd_foam decomposes its cells into tetrahedra itself."
        )
    return _Part(d, points, flat.reshape(-1, 3), owner, neighbour, patches, paddr,
                 np.abs(faddr) - 1, faddr < 0, caddr)


def _assemble(dec: DecomposedCase) -> FoamCase:
    parts = [_read_part(d) for d in dec.processors]
    where = f"{dec.path}/processor*/constant/polyMesh"
    n_points = max(int(p.point_addr.max(initial=-1)) for p in parts) + 1
    n_faces = max(int(p.face_addr.max(initial=-1)) for p in parts) + 1
    n_cells = max(int(p.cell_addr.max(initial=-1)) for p in parts) + 1

    cell_count = np.bincount(np.concatenate([p.cell_addr for p in parts]), minlength=n_cells)
    if np.any(cell_count != 1):
        bad = np.flatnonzero(cell_count != 1)
        raise FoamCaseError(
            f"{where}/cellProcAddressing: {bad.size} of {n_cells} cells are in "
            f"{'no' if cell_count[bad[0]] == 0 else 'more than one'} processor (first: cell "
            f"{int(bad[0])}). The processor directories are not one decomposition; decompose "
            "the case again (decomposePar -force)."
        )

    points = np.zeros((n_points, 3))
    have_point = np.zeros(n_points, dtype=bool)
    faces = np.full((n_faces, 3), -1, dtype=np.int64)
    owner = np.full(n_faces, -1, dtype=np.int64)
    neighbour = np.full(n_faces, -1, dtype=np.int64)
    for p in parts:
        points[p.point_addr] = p.points
        have_point[p.point_addr] = True
        gf = p.point_addr[p.faces]
        gf = np.where(p.face_flip[:, None], gf[:, [0, 2, 1]], gf)
        faces[p.face_addr] = gf
        n_int = p.neighbour.size
        own = p.cell_addr[p.owner]
        nei = np.full(own.size, -1, dtype=np.int64)
        nei[:n_int] = p.cell_addr[p.neighbour]
        # a turned-over face: the local owner is the global neighbour
        g_own = np.where(p.face_flip, nei, own)
        g_nei = np.where(p.face_flip, own, nei)
        set_own = g_own >= 0
        set_nei = g_nei >= 0
        owner[p.face_addr[set_own]] = g_own[set_own]
        neighbour[p.face_addr[set_nei]] = g_nei[set_nei]
    if not have_point.all() or np.any(faces < 0) or np.any(owner < 0):
        raise FoamCaseError(
            f"{where}: the processors' addressing does not cover the whole mesh "
            f"({int((~have_point).sum())} points, {int((faces[:, 0] < 0).sum())} faces without "
            "a processor). Decompose the case again (decomposePar -force)."
        )
    internal = neighbour >= 0
    n_int = int(internal.sum())
    if not internal[:n_int].all():
        raise FoamCaseError(
            f"{where}/faceProcAddressing: the internal faces are not numbered first. "
            "The decomposition is inconsistent; decompose the case again (decomposePar -force)."
        )

    patches, slots = _global_patches(parts, n_int, n_faces, where)
    U = _assemble_field(dec, parts, patches, slots, n_cells, "U", 1,
                        "Solve the flow first (the case's Allrun -np N runs the solver).")
    gradU = _assemble_field(
        dec, parts, patches, slots, n_cells, "grad(U)", 2,
        f"Write it with:  mpirun -np {len(parts)} postProcess -parallel -func 'grad(U)' "
        f"-time {dec.time}  (the case's Allrun -np N does this).")
    return FoamCase(path=dec.path, time=dec.time, points=points, faces=faces,
                    face_offsets=np.arange(0, 3 * n_faces + 1, 3, dtype=np.int64),
                    face_points=faces.ravel().copy(), owner=owner,
                    neighbour=neighbour[:n_int].copy(), n_cells=n_cells, patches=patches,
                    U=U, gradU=gradU, cell_kinds=f"{n_cells} tetrahedra", is_tet=True)


def _global_patches(parts: list[_Part], n_int: int, n_faces: int, where: str
                    ) -> tuple[list[PatchInfo], list[list[tuple[int, np.ndarray]]]]:
    """The global patches (names, types, start, size) and, per processor, per local patch,
    (global patch index or -1, the global faces of its faces)."""
    names: list[str] = []
    types: dict[str, str] = {}
    slots: list[list[tuple[int, np.ndarray]]] = []
    faces_of: dict[str, list[np.ndarray]] = {}
    for p in parts:
        mine = []
        for lp in p.patches:
            gfaces = p.face_addr[lp.start:lp.start + lp.size]
            if lp.type in _PROCESSOR_PATCH_TYPES:
                mine.append((-1, gfaces))
                continue
            if lp.name not in types:
                names.append(lp.name)
                types[lp.name] = lp.type
                faces_of[lp.name] = []
            elif types[lp.name] != lp.type:
                raise FoamCaseError(
                    f"{p.path}/constant/polyMesh/boundary: patch '{lp.name}' is of type "
                    f"'{lp.type}' here but '{types[lp.name]}' in another processor. "
                    "Decompose the case again (decomposePar -force)."
                )
            faces_of[lp.name].append(gfaces)
            mine.append((names.index(lp.name), gfaces))
        slots.append(mine)
    patches = []
    start = n_int
    for name in names:
        g = np.sort(np.concatenate(faces_of[name]))
        if g.size and not np.array_equal(g, np.arange(start, start + g.size)):
            raise FoamCaseError(
                f"{where}/faceProcAddressing: the faces of patch '{name}' are not one block "
                "of the global face list. Decompose the case again (decomposePar -force)."
            )
        patches.append(PatchInfo(name, types[name], start, int(g.size)))
        start += int(g.size)
    if start != n_faces:
        raise FoamCaseError(
            f"{where}: the patches hold {start - n_int} faces but the mesh has "
            f"{n_faces - n_int} boundary faces. Decompose the case again (decomposePar -force)."
        )
    return patches, slots


def _assemble_field(dec: DecomposedCase, parts: list[_Part], patches: list[PatchInfo],
                    slots: list[list[tuple[int, np.ndarray]]], n_cells: int, name: str,
                    rank: int, how_to_write: str) -> FieldData:
    shape = (3,) if rank == 1 else (3, 3)
    cells = np.zeros((n_cells, *shape))
    values: dict[str, np.ndarray | None] = {}
    bc: dict[str, str] = {}
    with_values: dict[str, list[str]] = {pt.name: [] for pt in patches}
    without: dict[str, list[str]] = {pt.name: [] for pt in patches}
    for p, mine in zip(parts, slots, strict=True):
        fd = _read_field(p.path, dec.time, name, p.patches, p.cell_addr.size, rank,
                         how_to_write)
        cells[p.cell_addr] = fd.cells
        for lp, (gi, gfaces) in zip(p.patches, mine, strict=True):
            if gi < 0:
                continue
            gp = patches[gi]
            t = fd.patch_bc[lp.name]
            if bc.setdefault(gp.name, t) != t:
                raise FoamCaseError(
                    f"{p.path}/{dec.time}/{name}: patch '{gp.name}' has boundary condition "
                    f"'{t}' here but '{bc[gp.name]}' in another processor. The processors' "
                    "fields do not belong to one run; rerun the solver in parallel."
                )
            v = fd.patch_values[lp.name]
            if lp.size == 0:
                continue
            if v is None:
                without[gp.name].append(p.path.name)
                continue
            with_values[gp.name].append(p.path.name)
            if values.get(gp.name) is None:
                values[gp.name] = np.zeros((gp.size, *shape))
            values[gp.name][gfaces - gp.start] = v
        for gp in patches:
            values.setdefault(gp.name, None)
    for gp in patches:
        if with_values[gp.name] and without[gp.name]:
            raise FoamCaseError(
                f"{dec.path}/processor*/{dec.time}/{name}: patch '{gp.name}' has face values in "
                f"{', '.join(with_values[gp.name])} but none in {', '.join(without[gp.name])}. "
                "Rerun the solver in parallel."
            )
        bc.setdefault(gp.name, "")
    return FieldData(cells=cells, patch_values=values, patch_bc=bc)
