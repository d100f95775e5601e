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
        except (OSError, ValueError, KeyError) as exc:
            log.warning("ignoring unreadable cache entry %s (%s)", path, exc)
    out = build()
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.stem + f".tmp{os.getpid()}.npz")
        np.savez(tmp, **out)
        tmp.replace(path)
        _prune(cache_dir, kind)
    except OSError as exc:
        log.warning("cannot write cache entry %s (%s); continuing without", path, exc)
    return out


def _prune(cache_dir: Path, kind: str) -> None:
    entries = sorted(cache_dir.glob(f"{kind}-*.npz"), key=lambda p: p.stat().st_mtime,
                     reverse=True)
    for old in entries[MAX_PER_KIND:]:
        if ".tmp" not in old.name:
            old.unlink(missing_ok=True)
