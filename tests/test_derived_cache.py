"""The cache of derived arrays (cfpd_foam/foam/derived_cache.py) and its use by LoadedCase."""

from __future__ import annotations

import numpy as np
import pytest

from cfpd_foam.flow import flow_tables
from cfpd_foam.foam import load_case
from cfpd_foam.foam.derived_cache import MAX_PER_KIND, cache_key, cached_arrays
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
