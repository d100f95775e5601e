"""Check the sizes of the lists in an OpenFOAM file before foamlib parses it.

A list is written as ``N ( ... )`` (ASCII rows, or N rows of raw bytes in binary format).
When a file holds fewer (or more) rows than its count N says — a truncated copy, a
hand-edited field — foamlib's fast list parsers fail and its general parser then takes
practically forever on a field of 10^4 rows or more (the run hangs at 100 % CPU).  This
module reads the counts and the rows with a few byte searches (``bytes.find`` /
``bytes.count``, no per-row Python) and raises ``FoamCaseError`` naming the file, the
entry, the count the header gives and the rows found.

Checked lists: the ``nonuniform List<T>`` entries of field files (internalField and the
patch values) and the standalone lists of the polyMesh files (points, faces, owner,
neighbour; a binary faceCompactList is two lists).
"""

from __future__ import annotations

import gzip
import re
import zlib
from pathlib import Path

from .case import FoamCaseError

_FIELD_LIST = re.compile(rb"(\w+)\s+nonuniform\s+List<(\w+)>\s+(\d+)\s*\(")
_STANDALONE_LIST = re.compile(rb"(\d+)\s*\(")
_HEADER_END = re.compile(rb"FoamFile\s*\{[^}]*\}")
_ELEMENTS = {b"scalar": 1, b"vector": 3, b"symmTensor": 6, b"tensor": 9, b"label": 1}
_ROWS_END = re.compile(rb"\)\s*\)")
_FORMAT = re.compile(rb"format\s+(\w+)\s*;")
_ARCH = re.compile(rb'arch\s+"([^"]*)"')
_CLASS = re.compile(rb"class\s+(\w+)\s*;")


def read_bytes(path: Path) -> bytes:
    """The content of ``path``, decompressed when it ends in .gz; FoamCaseError naming
    the file if it cannot be read or is a damaged gzip file."""
    try:
        raw = path.read_bytes()
        return gzip.decompress(raw) if path.suffix == ".gz" else raw
    except (EOFError, gzip.BadGzipFile, zlib.error) as exc:
        raise FoamCaseError(
            f"{path}: damaged gzip file ({exc}). The file is truncated or corrupted; "
            "write it again (rerun the solver or the postProcess step)."
        ) from None
    except OSError as exc:
        raise FoamCaseError(f"{path}: cannot be read ({exc.strerror or exc}).") from None


def _sizes(data: bytes) -> tuple[bool, int, int]:
    """(binary, label bytes, scalar bytes) from the FoamFile header."""
    head = data[:4096]
    fm = _FORMAT.search(head)
    binary = bool(fm and fm.group(1) == b"binary")
    label, scalar = 4, 8
    am = _ARCH.search(head)
    if am:
        for part in am.group(1).split(b";"):
            k, _, v = part.partition(b"=")
            if v.isdigit() and k in (b"label", b"scalar"):
                if k == b"label":
                    label = int(v) // 8
                else:
                    scalar = int(v) // 8
    return binary, label, scalar


def _check_one(path: Path, entry: str, data: bytes, start: int, n: int, width: int,
               itemsize: int, binary: bool, rows_in_parens: bool) -> int:
    """Check the list whose rows begin at ``start`` (just after its '('); returns the
    position after its ')'.  width: values per row; rows_in_parens: ASCII rows written
    as ``(a b c)`` or ``3(a b c)`` (else one value per row)."""
    what = f"{path}: entry '{entry}'"
    if binary:
        end = start + n * width * itemsize
        if end >= len(data):
            have = max(0, len(data) - start) // (width * itemsize)
            raise FoamCaseError(
                f"{what}: the header announces {n} rows but the file ends after {have} "
                f"(it is {end + 1 - len(data)} bytes short: truncated). Write the file "
                "again (rerun the solver, or the mesh conversion for polyMesh files)."
            )
        if data[end:end + 1] != b")":
            raise FoamCaseError(
                f"{what}: the list does not end after the {n} rows its header announces "
                "(binary data of another length). The file is damaged; write it again."
            )
        return end + 1
    j = start
    while j < len(data) and data[j:j + 1].isspace():
        j += 1
    if data[j:j + 1] == b")":
        found, end = 0, j
    elif rows_in_parens:
        m = _ROWS_END.search(data, start)
        if m is None:
            found, end = data.count(b"(", start), -1
        else:
            end = m.end() - 1
            found = data.count(b"(", start, end)
    else:
        end = data.find(b")", start)
        found = len(data[start:end if end >= 0 else len(data)].split())
    if end < 0:
        raise FoamCaseError(
            f"{what}: the file ends inside the list ({found} of the {n} rows its header "
            "announces, no closing ')'): truncated. Write the file again."
        )
    if found != n:
        raise FoamCaseError(
            f"{what}: the header announces {n} rows but the list holds {found}. The file "
            "was truncated or edited; write it again (rerun the solver, or the mesh "
            "conversion for polyMesh files)."
        )
    return end + 1


def check_field_lists(path: Path, data: bytes) -> None:
    """Check every ``<entry> nonuniform List<T> N (...)`` of a field file (``data`` its
    decompressed content).  Raises FoamCaseError on a count that does not match."""
    binary, label, scalar = _sizes(data)
    pos = 0
    entry = "internalField"
    while True:
        m = _FIELD_LIST.search(data, pos)
        if m is None:
            return
        kind = m.group(2)
        width = _ELEMENTS.get(kind)
        if width is None:
            pos = m.end()
            continue
        key = m.group(1).decode(errors="replace")
        entry = key if key == "internalField" else f"boundaryField/.../{key}"
        if key == "value":
            patch = _enclosing_key(data, m.start())
            entry = f"boundaryField/{patch}/value" if patch else "a boundary value"
        size = label if kind == b"label" else scalar
        pos = _check_one(path, entry, data, m.end(), int(m.group(3)), width, size, binary,
                         width > 1)


def _enclosing_key(data: bytes, pos: int) -> str:
    """The name of the sub-dictionary around ``pos`` (the word before the last '{')."""
    brace = data.rfind(b"{", 0, pos)
    if brace < 0:
        return ""
    words = data[max(0, brace - 200):brace].split()
    return words[-1].decode(errors="replace").strip('"') if words else ""


def check_mesh_lists(path: Path, data: bytes) -> None:
    """Check the standalone list(s) of a polyMesh file: points, faces (faceList or
    faceCompactList), owner, neighbour.  Raises FoamCaseError on a count mismatch."""
    binary, label, scalar = _sizes(data)
    name = path.name.removesuffix(".gz")
    hm = _HEADER_END.search(data[:8192])
    pos = hm.end() if hm else 0
    cm = _CLASS.search(data[:8192])
    cls = cm.group(1) if cm else b""
    if name == "points":
        n_lists, width, size, parens = 1, 3, scalar, True
    elif name == "faces" and cls == b"faceCompactList":
        n_lists, width, size, parens = 2, 1, label, False
    elif name == "faces":
        n_lists, width, size, parens = 1, 1, label, True
        if binary:
            return          # a binary faceList is written as a faceCompactList
    else:
        n_lists, width, size, parens = 1, 1, label, False
    for k in range(n_lists):
        m = _skip_comments_to_list(data, pos)
        if m is None:
            return          # no list where one is expected: foamlib reports it
        entry = name if n_lists == 1 else f"{name} ({('offsets', 'point labels')[k]})"
        pos = _check_one(path, entry, data, m.end(), int(m.group(1)), width, size, binary,
                         parens)


def _skip_comments_to_list(data: bytes, pos: int) -> re.Match[bytes] | None:
    """The ``N (`` list header at ``pos`` after white space and comments, else None."""
    while True:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data.startswith(b"//", pos):
            nl = data.find(b"\n", pos)
            pos = len(data) if nl < 0 else nl + 1
        elif data.startswith(b"/*", pos):
            e = data.find(b"*/", pos + 2)
            pos = len(data) if e < 0 else e + 2
        else:
            break
    return _STANDALONE_LIST.match(data, pos)
