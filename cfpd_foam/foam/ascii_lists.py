"""Fast readers of the ASCII integer lists of a polyMesh: ``faces`` (a faceList,
``N ( 4(a b c d) 3(a b c) ... )``) and ``owner`` / ``neighbour`` (a labelList,
``N ( a b c ... )``).

foamlib parses these into one numpy array per face (3 x 10^6 of them for a 10^6-hexahedron
mesh), which takes longer than the whole decomposition.  Here one numba pass over the bytes
reads the labels straight into CSR arrays.  The reader is strict: anything but digits,
white space and parentheses in the list (a comment, a sign, a label of more than 18
digits), or rows that do not follow the ``n(...)`` pattern with n labels, and it returns
None, so that the caller falls back to foamlib, which reports what is wrong.
``listcheck`` has already checked the count of rows against the header.
"""

from __future__ import annotations

import re

import numba as nb
import numpy as np

_HEADER_END = re.compile(rb"FoamFile\s*\{[^}]*\}")
_FORMAT = re.compile(rb"format\s+(\w+)\s*;")
_CLASS = re.compile(rb"class\s+(\w+)\s*;")
_LIST_START = re.compile(rb"\s*(\d+)\s*\(")
_COMMENT = re.compile(rb"\s*(//[^\n]*\n|/\*.*?\*/)", re.S)


def _list_body(data: bytes, cls: bytes) -> tuple[int, np.ndarray] | None:
    """(count N, the bytes of the list between its parentheses) of an ASCII polyMesh file
    of class ``cls``, or None if the file is not that (binary, another class, no list)."""
    head = data[:8192]
    fm = _FORMAT.search(head)
    cm = _CLASS.search(head)
    if (fm and fm.group(1) != b"ascii") or not cm or cm.group(1) != cls:
        return None
    hm = _HEADER_END.search(head)
    pos = hm.end() if hm else 0
    while (m := _COMMENT.match(data, pos)) is not None:
        pos = m.end()
    m = _LIST_START.match(data, pos)
    if m is None:
        return None
    end = data.rfind(b")")
    if end < m.end():
        return None
    return int(m.group(1)), np.frombuffer(data, dtype=np.uint8)[m.end():end]


@nb.njit(cache=True)
def _parse_faces(buf, n_faces):
    """CSR (offsets (N+1,), flat) of ``n(a b c ...)`` rows in buf (uint8), or
    (empty, empty) if buf is not exactly n_faces such rows."""
    bad = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    offsets = np.zeros(n_faces + 1, dtype=np.int64)
    flat = np.empty(buf.size // 2 + 1, dtype=np.int64)
    n = buf.size
    i = 0
    k = 0        # labels read
    f = 0        # faces read
    while True:
        while i < n and (buf[i] == 32 or 9 <= buf[i] <= 13):
            i += 1
        if i == n:
            break
        if f == n_faces:
            return bad
        # the row's size
        size = 0
        nd = 0
        while i < n and 48 <= buf[i] <= 57:
            size = size * 10 + (buf[i] - 48)
            nd += 1
            i += 1
        if nd == 0 or nd > 18 or size < 1:
            return bad
        while i < n and (buf[i] == 32 or 9 <= buf[i] <= 13):
            i += 1
        if i == n or buf[i] != 40:          # '('
            return bad
        i += 1
        for _ in range(size):
            while i < n and (buf[i] == 32 or 9 <= buf[i] <= 13):
                i += 1
            v = 0
            nd = 0
            while i < n and 48 <= buf[i] <= 57:
                v = v * 10 + (buf[i] - 48)
                nd += 1
                i += 1
            if nd == 0 or nd > 18:
                return bad
            flat[k] = v
            k += 1
        while i < n and (buf[i] == 32 or 9 <= buf[i] <= 13):
            i += 1
        if i == n or buf[i] != 41:          # ')'
            return bad
        i += 1
        f += 1
        offsets[f] = k
    if f != n_faces:
        return bad
    return offsets, flat[:k].copy()


@nb.njit(cache=True)
def _parse_labels(buf, count):
    """The ``count`` labels (white-space separated) of buf (uint8), or an empty array if
    buf is not exactly that."""
    out = np.empty(count, dtype=np.int64)
    n = buf.size
    i = 0
    k = 0
    while True:
        while i < n and (buf[i] == 32 or 9 <= buf[i] <= 13):
            i += 1
        if i == n:
            break
        if k == count:
            return np.zeros(0, dtype=np.int64)
        v = 0
        nd = 0
        while i < n and 48 <= buf[i] <= 57:
            v = v * 10 + (buf[i] - 48)
            nd += 1
            i += 1
        if nd == 0 or nd > 18:
            return np.zeros(0, dtype=np.int64)
        out[k] = v
        k += 1
    if k != count:
        return np.zeros(0, dtype=np.int64)
    return out


def read_ascii_faces(data: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """(offsets (F+1,), flat point labels) of an ASCII ``faces`` file (its decompressed
    bytes), or None when it is not a plain ASCII faceList (the caller uses foamlib)."""
    found = _list_body(data, b"faceList")
    if found is None:
        return None
    count, body = found
    offsets, flat = _parse_faces(body, count)
    if offsets.size != count + 1:
        return None
    return offsets, flat


def read_ascii_labels(data: bytes) -> np.ndarray | None:
    """The labels (N,) of an ASCII labelList file (``owner``, ``neighbour``), or None
    when it is not a plain ASCII labelList (the caller uses foamlib)."""
    found = _list_body(data, b"labelList")
    if found is None:
        return None
    count, body = found
    out = _parse_labels(body, count)
    return out if out.size == count else None
