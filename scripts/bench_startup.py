"""Start-up cost: read a case, build the TetMesh and vertex values, locate injected particles.

    .venv/bin/python scripts/bench_startup.py [--res medium fine] [--n 100000]
        [--out bench_out/bench_startup.json]

For each resolution it makes a copy of foam_cases/pipe under scripts/work/startup_<res>/,
meshes it (the pipe's Allrun -mesh-only), writes a U field with a few icoFoam steps and
grad(U) (the read/build cost does not depend on convergence), then, in fresh
subprocesses, times

- cold: no cache — parse polyMesh + fields with foamlib, build tets, neighbours,
  barycentric inverses and vertex values, write the cache;
- warm: from the cache beside the case;
- locate: place N particles (uniform by volume, r <= 0.95 R) with the KD-tree + walk;

and reports wall time and peak resident memory (ru_maxrss) of each, plus bytes per
particle of a ParticleSet.  Prints a table and writes JSON.  Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "scripts" / "work"
FOAM_BASHRC = "/usr/share/openfoam/etc/bashrc"

CHILD = r"""
import json, resource, sys, time
import numpy as np
t0 = time.perf_counter()
from cfpd_foam.foam import load_case
from cfpd_foam.mesh import centroid_tree, locate
t_import = time.perf_counter() - t0
case, mode, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
t = time.perf_counter()
lc = load_case(case, use_cache=(mode != "nocache"))
t_load = time.perf_counter() - t
rss_load = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
out = {"mode": mode, "import_s": t_import, "load_s": t_load, "from_cache": lc.from_cache,
       "n_tets": lc.mesh.n_tets, "rss_after_load_MiB": rss_load}
if n:
    rng = np.random.default_rng(12345)
    R = 0.5e-3
    x = rng.uniform(0.5e-3, 5.5e-3, n)
    r = 0.95 * R * np.sqrt(rng.random(n))
    th = rng.uniform(0, 2 * np.pi, n)
    p = np.column_stack([x, r * np.cos(th), r * np.sin(th)])
    locate(lc.mesh, p[:10])                     # compile / load kernels
    t = time.perf_counter()
    tree = centroid_tree(lc.mesh)
    cells = locate(lc.mesh, p, tree)
    out["locate_s"] = time.perf_counter() - t
    out["located"] = int((cells >= 0).sum())
    from cfpd_foam.particles import make_particles
    ps = make_particles(p, 0.5e-6, 1000.0, cells)
    out["particleset_bytes_per_particle"] = sum(
        getattr(ps, f).nbytes for f in ps.__dataclass_fields__) / n
out["peak_rss_MiB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps(out))
"""


def sh(cmd: str, cwd: Path) -> None:
    full = f"set +eu; source {FOAM_BASHRC} >/dev/null 2>&1; set -eu; {cmd}"
    res = subprocess.run(["bash", "-c", full], cwd=cwd, capture_output=True, text=True)
    if res.returncode:
        sys.exit(f"failed in {cwd}: {cmd}\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}")


def make_case(res: str) -> Path:
    """A meshed pipe copy with U after a few icoFoam steps and grad(U)."""
    root = WORK / f"startup_{res}"
    case = root / "pipe"
    if (case / ".ready").exists():
        return case
    if root.exists():
        if not (root / ".bench_startup").exists():
            sys.exit(f"{root} exists and was not made by this script; remove it yourself")
        shutil.rmtree(root)
    root.mkdir(parents=True)
    (root / ".bench_startup").touch()
    shutil.copytree(ROOT / "foam_cases" / "bin", root / "bin")
    shutil.copytree(ROOT / "foam_cases" / "pipe", case, ignore=shutil.ignore_patterns(
        ".cfpd_cache", "postProcessing", "[1-9]*", "log.*", "*.msh", "polyMesh", "0.*"))
    t = time.perf_counter()
    subprocess.run(["bash", str(case / "Allrun"), "-res", res, "-mesh-only"], check=True,
                   capture_output=True)
    t_mesh = time.perf_counter() - t
    sh("foamDictionary system/controlDict -entry endTime -set 2e-4 >/dev/null && "
       "foamDictionary system/controlDict -entry deltaT -set 1e-4 >/dev/null && "
       "foamDictionary system/controlDict -entry writeInterval -set 2e-4 >/dev/null && "
       "icoFoam > log.icoFoam.bench 2>&1 && "
       "postProcess -func 'grad(U)' -latestTime > log.grad.bench 2>&1", case)
    (case / ".ready").write_text(json.dumps({"mesh_s": t_mesh}))
    return case


def child(case: Path, mode: str, n: int) -> dict:
    env = dict(os.environ)
    res = subprocess.run([sys.executable, "-c", CHILD, str(case), mode, str(n)],
                         capture_output=True, text=True, env=env)
    if res.returncode:
        sys.exit(res.stderr[-3000:])
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--res", nargs="+", default=["medium", "fine"])
    ap.add_argument("--n", type=int, default=100000)
    ap.add_argument("--out", type=Path, default=ROOT / "bench_out" / "bench_startup.json")
    a = ap.parse_args(argv)
    rows = []
    for res in a.res:
        case = make_case(res)
        shutil.rmtree(case / ".cfpd_cache", ignore_errors=True)
        cold = child(case, "cold", a.n)        # builds and writes the cache
        warm = child(case, "warm", a.n)        # reads the cache
        nocache = child(case, "nocache", 0)    # build only, no cache written or read
        rows.append({"res": res, "cold": cold, "warm": warm, "nocache": nocache})
        print(f"{res:7s} {cold['n_tets']:>9d} tets: cold load {cold['load_s']:.2f} s "
              f"(peak {cold['peak_rss_MiB']:.0f} MiB), warm {warm['load_s']:.2f} s "
              f"(peak {warm['peak_rss_MiB']:.0f} MiB), locate {a.n} in "
              f"{warm['locate_s']:.2f} s, import {warm['import_s']:.2f} s, "
              f"{warm['particleset_bytes_per_particle']:.0f} B/particle", flush=True)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps({"benchmark": "cfpd_foam start-up", "n_locate": a.n,
                                 "results": rows}, indent=2))
    print(f"written {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
