"""Cost of the pair search and of one collision step, single thread (nothing asserted).

    .venv/bin/python scripts/bench_pairs.py [--n 10000 100000] [--out bench_out/bench_pairs.json]

Two sets of spheres in free space, no overlaps at the start:

- dilute: volume fraction 1e-3, radii log-uniform over 1-10 um, random positions (the
  overlapping ones dropped);
- dense: volume fraction 0.2, radii uniform over 1-1.5 um, a jittered cubic lattice;

velocities normal with 1 mm/s per component, dt = 0.2 ms (rms displacement 0.35 um),
density 1000 kg/m^3, e_n = 0.9, e_t = 1.  Times ``candidate_pairs`` (reach 0 and reach
1 um) and ``resolve_pair_collisions``, the best of 3 after a warm-up call.  Prints a
table and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cfpd_foam.physics.pairs.cells import candidate_pairs  # noqa: E402
from cfpd_foam.physics.pairs.contact import resolve_pair_collisions  # noqa: E402


def spheres(kind: str, n0: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(pos (N, 3), a (N,)) of the set ``kind`` with about n0 spheres [m]."""
    if kind == "dilute":
        a = 1e-6 * 10 ** rng.uniform(0, 1, n0)
        side = ((4 / 3 * np.pi * a**3).sum() / 1e-3) ** (1 / 3)
        pos = rng.uniform(0, side, (n0, 3))
        _, J = candidate_pairs(pos, a, np.ones(n0, bool), 0.0)
        keep = np.ones(n0, bool)
        keep[J] = False
        return pos[keep], a[keep]
    k = round(n0 ** (1 / 3))
    a = rng.uniform(1e-6, 1.5e-6, k**3)
    s = (4 / 3 * np.pi * (a**3).mean() / 0.2) ** (1 / 3)
    g = np.arange(k) * s
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return pos + rng.uniform(-1, 1, pos.shape) * (s - 3e-6) / 2 * 0.99, a


def best(f, k: int = 3) -> tuple[float, object]:
    f()
    ts, r = [], None
    for _ in range(k):
        t = time.perf_counter()
        r = f()
        ts.append(time.perf_counter() - t)
    return min(ts), r


def measure(kind: str, n0: int, rng: np.random.Generator) -> dict:
    """One row of the table for the set ``kind`` of about n0 spheres."""
    pos, a = spheres(kind, n0, rng)
    n = a.size
    act = np.ones(n, bool)
    v = rng.normal(0, 1e-3, (n, 3))
    dt = 2e-4
    m = 1000.0 * 4 / 3 * np.pi * a**3
    t0, (I0, _) = best(lambda: candidate_pairs(pos, a, act, 0.0))
    t1, (I1, _) = best(lambda: candidate_pairs(pos, a, act, 1e-6))

    def step():
        return resolve_pair_collisions(pos, v * dt, v.copy(), np.zeros((n, 3)), a, m,
                                       np.full(n, 0.4), 0.9, 1.0, act, dt)

    t2, (ncoll, ov) = best(step)
    return dict(set=kind, n=int(n), search_reach0_s=t0, pairs_reach0=int(I0.size),
                search_reach1um_s=t1, pairs_reach1um=int(I1.size), collision_step_s=t2,
                collisions=int(ncoll), max_overlap=float(ov))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--out", type=Path, default=Path("bench_out/bench_pairs.json"))
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    rows = [measure(kind, n0, rng) for kind in ("dilute", "dense") for n0 in args.n]
    print(f"{'set':7} {'N':>7} {'search r=0':>11} {'search r=1um':>13} {'pairs':>7} "
          f"{'collision step':>15} {'collisions':>10}")
    for r in rows:
        print(f"{r['set']:7} {r['n']:7d} {r['search_reach0_s'] * 1e3:9.1f}ms "
              f"{r['search_reach1um_s'] * 1e3:11.1f}ms {r['pairs_reach1um']:7d} "
              f"{r['collision_step_s'] * 1e3:13.1f}ms {r['collisions']:10d}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"threads": 1, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
