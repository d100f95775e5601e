"""The cache of derived arrays (cfpd_foam/foam/derived_cache.py) and its use by LoadedCase."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from cfpd_foam.flow import flow_tables
from cfpd_foam.foam import load_case
from cfpd_foam.foam.derived_cache import (
    MAX_PER_KIND,
    cache_key,
    cached_arrays,
    discard_written,
    mark_written,
)
from cfpd_foam.mesh import wall_candidates


def test_cached_arrays_builds_once_then_reads(tmp_path):
    calls = []

    def build():
        calls.append(1)
        return {"x": np.arange(5.0), "i": np.array([3, 1], np.int64)}

    a = cached_arrays(tmp_path, "demo-m", "k1", build)
    b = cached_arrays(tmp_path, "demo-m", "k1", build)
    assert len(calls) == 1
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
        assert a[k].dtype == b[k].dtype
    cached_arrays(tmp_path, "demo-m", "k2", build)       # another key: built again
    assert len(calls) == 2
    cached_arrays(None, "demo-m", "k1", build)           # cache off: always built
    assert len(calls) == 3


def test_unreadable_entry_is_rebuilt(tmp_path, caplog):
    (tmp_path / "demo-m-k.npz").write_bytes(b"not an npz")
    out = cached_arrays(tmp_path, "demo-m", "k", lambda: {"x": np.ones(2)})
    np.testing.assert_array_equal(out["x"], 1.0)
    assert "unreadable" in caplog.text
    np.testing.assert_array_equal(np.load(tmp_path / "demo-m-k.npz")["x"], 1.0)


def test_pruning_keeps_the_newest_entries_of_a_kind(tmp_path):
    for j in range(MAX_PER_KIND + 3):
        cached_arrays(tmp_path, "walls-m", f"k{j}", lambda: {"x": np.zeros(1)})
    cached_arrays(tmp_path, "flowtables-m", "f", lambda: {"x": np.zeros(1)})
    assert len(list(tmp_path.glob("walls-m-*.npz"))) == MAX_PER_KIND
    assert (tmp_path / "flowtables-m-f.npz").is_file()


def test_cache_key_depends_on_array_contents_and_dtype():
    m = np.array([True, False, True])
    assert cache_key(m, 1e-6) == cache_key(m.copy(), 1e-6)
    assert cache_key(m, 1e-6) != cache_key(~m, 1e-6)
    assert cache_key(m, 1e-6) != cache_key(m, 1.0000001e-6)
    assert cache_key(m) != cache_key(m.astype(np.int8))


@pytest.mark.slow
def test_case_wall_lists_and_flow_tables_from_cache_equal_fresh(pipe_case):
    lc = load_case(pipe_case)
    kinds = np.array([t == "wall" for t in lc.mesh.patch_types])
    reach = 0.7e-5
    ptr1, idx1 = lc.wall_lists(kinds, reach)          # built or read
    ptr2, idx2 = lc.wall_lists(kinds, reach)          # read
    ref_ptr, ref_idx = wall_candidates(lc.mesh, kinds, reach)
    for p, i in ((ptr1, idx1), (ptr2, idx2)):
        np.testing.assert_array_equal(p, ref_ptr)
        np.testing.assert_array_equal(i, ref_idx)
    assert list(lc.cache_dir.glob(f"walls-{lc.mesh_key}-*.npz"))
    f = lc.flow(1000.0, 1e-3)
    ref = flow_tables(lc.mesh, lc.U_vert, lc.G_vert)
    for k in ("uvt", "ovt", "lapU"):
        np.testing.assert_array_equal(getattr(f, k), ref[k])
    assert f.mu == 1e-3 and f.rho == 1000.0


def _corrupt(path, how: str) -> None:
    """Damage a cache file: truncate it, flip bytes in its middle, or fill it with noise."""
    data = bytearray(path.read_bytes())
    if how == "truncated":
        data = data[: len(data) // 2]
    elif how == "flipped":
        mid = len(data) // 2
        data[mid:mid + 64] = bytes(b ^ 0xFF for b in data[mid:mid + 64])
    else:
        data = bytearray(np.random.default_rng(0).bytes(len(data)))
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("how", ["truncated", "flipped", "random"])
def test_corrupt_entry_is_rebuilt_with_a_warning(tmp_path, caplog, how):
    arrays = {"x": np.arange(4000.0), "i": np.arange(10, dtype=np.int64)}
    cached_arrays(tmp_path, "walls-m", "k", lambda: arrays)
    _corrupt(tmp_path / "walls-m-k.npz", how)
    calls = []

    def build():
        calls.append(1)
        return arrays

    out = cached_arrays(tmp_path, "walls-m", "k", build)
    assert calls == [1] and "unreadable cache entry" in caplog.text
    np.testing.assert_array_equal(out["x"], arrays["x"])
    # healed: the next read comes from the rewritten entry
    cached_arrays(tmp_path, "walls-m", "k", build)
    assert calls == [1]


def test_failed_write_leaves_no_temporary_file(tmp_path, monkeypatch):
    def broken_savez(file, **kw):
        Path(file).write_bytes(b"PK partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", broken_savez)
    out = cached_arrays(tmp_path, "walls-m", "k", lambda: {"x": np.ones(3)})
    np.testing.assert_array_equal(out["x"], 1.0)        # the run goes on
    assert list(tmp_path.iterdir()) == []


def test_discard_written_removes_only_new_wall_lists(tmp_path):
    cached_arrays(tmp_path, "walls-m", "old", lambda: {"x": np.ones(3)})
    mark = mark_written()
    cached_arrays(tmp_path, "walls-m", "new", lambda: {"x": np.ones(3)})
    cached_arrays(tmp_path, "flowtables-m", "f", lambda: {"x": np.ones(3)})
    assert discard_written(mark) > 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["flowtables-m-f.npz", "walls-m-old.npz"]


@pytest.mark.parametrize("how", ["truncated", "flipped", "random"])
def test_corrupt_case_cache_is_healed(pipe_case, tmp_path, caplog, how):
    from cfpd_foam.foam.case import list_times

    case = tmp_path / "pipe"
    case.mkdir()
    for d in ("system", "constant", list_times(pipe_case)[-1]):
        shutil.copytree(pipe_case / d, case / d, ignore=shutil.ignore_patterns(".cfpd_cache"))
    ref = load_case(case)                      # builds and writes the cache
    files = sorted((case / ".cfpd_cache").glob("*.npz"))
    assert {p.name.split("-")[0] for p in files} == {"tetmesh", "fields"}
    for p in files:                            # both entries damaged
        _corrupt(p, how)
        lc = load_case(case)
        assert not lc.from_cache and "unusable" in caplog.text
        np.testing.assert_array_equal(lc.U_vert, ref.U_vert)
        np.testing.assert_array_equal(lc.mesh.tets, ref.mesh.tets)
        assert load_case(case).from_cache      # healed
        caplog.clear()
    assert not list((case / ".cfpd_cache").glob("*.tmp*"))
