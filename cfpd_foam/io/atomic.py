"""Atomic file writes: write to a temporary file beside the target, then ``os.replace``.

A reader (or a run killed mid-write) sees either the previous complete file or the new
complete one, never a truncated file.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def temp_name(path: Path) -> Path:
    """The temporary name used while ``path`` is written (hidden, same folder, per pid)."""
    return path.with_name(f".{path.name}.tmp{os.getpid()}")


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path`` atomically, on any
    exception (KeyboardInterrupt included) it is removed and ``path`` is left as it was.

    The temporary file keeps ``path``'s suffix at the end of its name, so writers that
    choose the format by suffix (numpy's ``.npz``) work on it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_name(path)
    tmp = tmp.with_name(tmp.name + path.suffix)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path
