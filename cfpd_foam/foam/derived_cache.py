"""On-disk cache of arrays derived from a case (wall lists, flow tables).

Entries live beside the TetMesh cache in ``<case>/.cfpd_cache/`` as uncompressed .npz
files named ``<kind>-<mesh key>-<key>.npz``; the key hashes every input the arrays
depend on, so a stale entry is never read.  Kinds that depend on run settings (the wall
lists depend on the particle radius) keep their ``MAX_PER_KIND`` newest entries.
"""

from __future__ import annotations

import hashlib
import logging
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

MAX_PER_KIND = 8


def cache_key(*parts: object) -> str:
    """A 16-hex-digit key of ``parts`` (arrays by their bytes, shape and dtype)."""
    h = hashlib.sha1()
    for p in parts:
        if isinstance(p, np.ndarray):
            h.update(str((p.shape, p.dtype.str)).encode())
            h.update(np.ascontiguousarray(p).tobytes())
        else:
            h.update(repr(p).encode())
        h.update(b"|")
    return h.hexdigest()[:16]


def cached_arrays(cache_dir: Path | None, kind: str, key: str,
                  build: Callable[[], dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The arrays of entry (kind, key): read from ``cache_dir`` or built and written there.

    Args:
        cache_dir: the case's ``.cfpd_cache`` directory; None disables the cache.
        kind: entry kind, e.g. ``"walls-<mesh key>"``; key: ``cache_key`` of the inputs.
        build: computes the arrays (name -> ndarray) on a miss.

    An unreadable entry is rebuilt; a cache that cannot be written is skipped with a
    warning (the run goes on).
    """
    if cache_dir is None:
        return build()
    path = cache_dir / f"{kind}-{key}.npz"
    if path.is_file():
        try:
            with np.load(path, allow_pickle=False) as z:
                out = {k: z[k] for k in z.files}
            os.utime(path)          # most recently used: kept by the pruning below
            return out
        except Exception as exc:  # noqa: BLE001 - truncated, flipped bytes, not a zip...
            log.warning("ignoring unreadable cache entry %s (%s: %s); rebuilding it", path,
                        type(exc).__name__, exc)
            try:
                path.unlink(missing_ok=True)
            except OSError:
                pass
    out = build()
    try:
        existed = path.is_file()
        write_npz(path, **out)
        if not existed:
            _written.append(path)
        _prune(cache_dir, kind)
    except OSError as exc:
        log.warning("cannot write cache entry %s (%s); continuing without", path, exc)
    return out


def write_npz(path: Path, **arrays: np.ndarray) -> None:
    """``np.savez(path, **arrays)`` atomically: into a temporary file of this process in
    the same folder, then ``os.replace`` onto ``path`` (readers see the old entry or the
    new one, never a part).  The temporary file is removed if writing fails."""
    from ..io.atomic import atomic_path

    with atomic_path(path) as tmp:
        np.savez(tmp, **arrays)


# entries this process wrote for the first time (``discard_written``)
_written: list[Path] = []


def mark_written() -> int:
    """A mark of the entries written so far, for ``discard_written``."""
    return len(_written)


def discard_written(mark: int, prefix: str = "walls-") -> int:
    """Delete the entries of kinds starting with ``prefix`` that this process wrote after
    ``mark`` (a failed run leaves no wall lists behind: they can be large).  Returns the
    number of bytes freed."""
    freed = 0
    for p in _written[mark:]:
        if p.name.startswith(prefix):
            try:
                freed += p.stat().st_size
                p.unlink()
            except OSError:
                pass
    del _written[mark:]
    return freed


def _prune(cache_dir: Path, kind: str) -> None:
    entries = sorted(cache_dir.glob(f"{kind}-*.npz"), key=lambda p: p.stat().st_mtime,
                     reverse=True)
    for old in entries[MAX_PER_KIND:]:
        if ".tmp" not in old.name:
            old.unlink(missing_ok=True)
    # temporary files of writers that were killed (older than an hour)
    now = time.time()
    for tmp in cache_dir.glob("*.tmp*.npz"):
        try:
            if now - tmp.stat().st_mtime > 3600:
                tmp.unlink()
        except OSError:
            pass
