"""A small writer of VTK XML PolyData (``.vtp``) with raw appended binary data.

Written with numpy alone (no VTK objects are built), so that a frame of 10^4 particles at
every output time costs about a millisecond rather than the ~15 ms of building a pyvista
PolyData and writing it through VTK (90 ms with zlib).  Format: VTK XML file format
version 1.0 ("VTK User's Guide", the XML file formats chapter): ``header_type="UInt64"``;
each appended block is a UInt64 byte count followed by the little-endian array bytes;
cells as ``connectivity`` + ``offsets`` (end of each cell); field-data string arrays in
ASCII (character codes, each string ended by 0), as VTK itself writes them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .atomic import atomic_path

_TYPES = {
    np.dtype("<f8"): "Float64", np.dtype("<f4"): "Float32", np.dtype("<i8"): "Int64",
    np.dtype("<i4"): "Int32", np.dtype("<i2"): "Int16", np.dtype("i1"): "Int8",
    np.dtype("u1"): "UInt8", np.dtype("<u8"): "UInt64",
}


class _Appended:
    """Collects the appended blocks and writes their DataArray tags."""

    def __init__(self) -> None:
        self.blocks: list[bytes | np.ndarray] = []
        self.offset = 0

    def array(self, name: str, data: np.ndarray, indent: str) -> str:
        a = np.ascontiguousarray(data)
        if a.dtype.byteorder == ">":
            a = a.astype(a.dtype.newbyteorder("<"))
        if a.dtype == np.bool_:
            a = a.astype(np.uint8)
        vtype = _TYPES.get(a.dtype)
        if vtype is None:
            raise TypeError(f"array {name!r}: dtype {a.dtype} has no VTK type here")
        ncomp = 1 if a.ndim == 1 else int(np.prod(a.shape[1:]))
        tag = (f'{indent}<DataArray type="{vtype}" Name={quoteattr(name)} '
               f'NumberOfComponents="{ncomp}" format="appended" offset="{self.offset}"/>')
        head = np.array([a.nbytes], dtype="<u8").tobytes()
        self.blocks += [head, a]
        self.offset += len(head) + a.nbytes
        return tag


def _string_array(name: str, values: Sequence[str], indent: str) -> str:
    codes = []
    for s in values:
        codes += list(s.encode("utf-8")) + [0]
    return (f'{indent}<Array type="String" Name={quoteattr(name)} '
            f'NumberOfTuples="{len(values)}" format="ascii">\n{indent}  '
            + " ".join(map(str, codes)) + f"\n{indent}</Array>")


def write_polydata(path: str | Path, points: np.ndarray, *,
                   verts: bool = False, line_counts: np.ndarray | None = None,
                   point_data: Mapping[str, np.ndarray] | None = None,
                   cell_data: Mapping[str, np.ndarray] | None = None,
                   field_strings: Mapping[str, Sequence[str]] | None = None) -> Path:
    """Write a ``.vtp`` atomically.

    Args:
        path: output file.
        points: (P, 3) coordinates [m] (float64 or float32).
        verts: one vertex cell per point (a point cloud).
        line_counts: (L,) points per polyline, consecutive blocks of ``points`` (tracks).
        point_data: name -> (P,) or (P, k) arrays; cell_data: name -> (C,) or (C, k)
            arrays, C = P with ``verts``, L with ``line_counts``.
        field_strings: name -> list of strings (field data).
    Returns:
        the path written.
    """
    pts = np.asarray(points).reshape(-1, 3)
    n = pts.shape[0]
    app = _Appended()
    i2, i3, i4 = "  " * 2, "  " * 3, "  " * 4
    out = ['<?xml version="1.0"?>',
           '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
           'header_type="UInt64">', "  <PolyData>"]
    if field_strings:
        out.append(f"{i2}<FieldData>")
        out += [_string_array(k, list(v), i3) for k, v in field_strings.items()]
        out.append(f"{i2}</FieldData>")
    n_verts = n if verts else 0
    counts = np.zeros(0, np.int64) if line_counts is None else np.asarray(line_counts,
                                                                           np.int64)
    out.append(f'{i2}<Piece NumberOfPoints="{n}" NumberOfVerts="{n_verts}" '
               f'NumberOfLines="{counts.size}" NumberOfStrips="0" NumberOfPolys="0">')
    for tag, data in (("PointData", point_data), ("CellData", cell_data)):
        out.append(f"{i3}<{tag}>")
        out += [app.array(k, v, i4) for k, v in (data or {}).items()]
        out.append(f"{i3}</{tag}>")
    out += [f"{i3}<Points>", app.array("Points", pts, i4), f"{i3}</Points>"]
    for tag, conn, offs in (
            ("Verts", np.arange(n_verts, dtype=np.int64),
             np.arange(1, n_verts + 1, dtype=np.int64)),
            ("Lines", np.arange(int(counts.sum()), dtype=np.int64), np.cumsum(counts))):
        out += [f"{i3}<{tag}>", app.array("connectivity", conn, i4),
                app.array("offsets", offs.astype(np.int64), i4), f"{i3}</{tag}>"]
    out += [f"{i2}</Piece>", "  </PolyData>", '  <AppendedData encoding="raw">', "   _"]
    head = "\n".join(out).encode("ascii")
    tail = b'\n  </AppendedData>\n</VTKFile>\n'
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(head)
        for b in app.blocks:
            fh.write(b if isinstance(b, bytes) else memoryview(b).cast("B"))
        fh.write(tail)
    return path
