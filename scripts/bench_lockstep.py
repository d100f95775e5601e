"""The lockstep driver against the fused one on the benchmark's cases: particle-steps/s.

    .venv/bin/python scripts/bench_lockstep.py [--cases DIR ...] [--dts 1e-3 1e-2]
        [--threads 1 2] [--reps 4] [--out bench_out/bench_lockstep.json]

The cases are ``scripts/bench_vs_openfoam``'s (``run.py --stages flow,cases`` writes them
to ``scripts/work/bench_vs_openfoam/cases/N*``: the medium pipe solved by OpenFOAM, with
the particles' start positions in ``positions.npy``).  The run is the benchmark's:
inertial 1 um spheres of 1000 kg/m^3 released at rest, gravity, rebounding walls, no
Faxen term or rotation, to t = 0.2 s.  Both drivers advance copies of the same injected
particles in one process, one after the other, ``--reps`` times after a warm-up of each
(so that a slow spell of a shared machine falls on both); the time is that of
``drivers.advance`` (the stepping, without start-up or output); the ratio is lockstep /
fused in particle-steps/s, of the medians.  No timing is asserted anywhere.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import platform
import statistics
import time
from pathlib import Path

import numba

from cfpd_foam import config as cfgmod
from cfpd_foam.drivers import advance
from cfpd_foam.foam import load_case
from cfpd_foam.simulate import prepare

CASES = Path(__file__).resolve().parent / "work" / "bench_vs_openfoam" / "cases"
END = 0.2


def settings(dt: float) -> dict[str, str]:
    """The benchmark's particle settings (``bench_vs_openfoam/run.py``) for time step dt."""
    return {"model": "inertial", "injection.type": "file",
            "injection.file": '"positions.npy"', "injection.velocity": "zero",
            "particle.diameter": "1e-06", "particle.density": "1000.0",
            "fluid.rho": "1000.0", "fluid.mu": "0.001", "gravity": "(0 0 -9.81)",
            "faxen": "false", "rotation": "false", "patches.walls.type": "rebound",
            "deltaT": repr(dt), "endTime": repr(END), "time": "0"}


def measure(case: Path, dt: float, threads: int, reps: int) -> dict:
    """Seconds of ``advance`` per rep for each driver, and the ratio of the medians."""
    numba.set_num_threads(threads)
    lc = load_case(case, time="0")
    job = prepare(cfgmod.load_config(case, settings(dt)), lc)
    n_steps = int(round(END / dt))
    times: dict[str, list[float]] = {"fused": [], "lockstep": []}
    for rep in range(reps + 1):
        for drv in times:
            p = copy.deepcopy(job.particles)
            s = dataclasses.replace(job.setup, driver=drv, gap=job.setup.gap.copy(),
                                    stats=job.setup.stats.copy())
            t = time.perf_counter()
            advance(lc.mesh, job.flow, p, s, n_steps, 0.0)
            t = time.perf_counter() - t
            if rep:                       # rep 0 warms the kernel caches
                times[drv].append(t)
    n = job.particles.n
    med = {k: statistics.median(v) for k, v in times.items()}
    return {"case": case.name, "n": n, "dt": dt, "steps": n_steps, "threads": threads,
            "seconds": times, "median_s": med,
            "ns_per_particle_step": {k: v / (n * n_steps) * 1e9 for k, v in med.items()},
            "lockstep_over_fused": med["fused"] / med["lockstep"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", type=Path,
                    default=[CASES / "N10000", CASES / "N100000"])
    ap.add_argument("--dts", nargs="+", type=float, default=[1e-3, 1e-2])
    ap.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    ap.add_argument("--reps", type=int, default=4)
    ap.add_argument("--out", type=Path, default=Path("bench_out/bench_lockstep.json"))
    args = ap.parse_args(argv)
    for case in args.cases:
        if not (case / "positions.npy").is_file():
            ap.error(f"{case}: no positions.npy; make the cases with "
                     "scripts/bench_vs_openfoam/run.py --stages flow,cases")
    rows = [measure(case, dt, th, args.reps)
            for th in args.threads for case in args.cases for dt in args.dts]
    print("| N | dt [s] | threads | fused ns/p-step | lockstep ns/p-step | lockstep / fused |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        ns = r["ns_per_particle_step"]
        print(f"| {r['n']} | {r['dt']:g} | {r['threads']} | {ns['fused']:.0f} | "
              f"{ns['lockstep']:.0f} | {r['lockstep_over_fused']:.2f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"machine": platform.platform(), "rows": rows}, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
