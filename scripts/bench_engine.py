"""Engine throughput on a bundled case: particle-steps per second, as a table and JSON.

    .venv/bin/python scripts/bench_engine.py [--case foam_cases/pipe] [--n 10000 100000]
        [--threads 1 2] [--steps 200] [--dt 1e-3] [--models brownian inertial tracer]
        [--out bench_out/bench_engine.json]

Particles are injected uniformly by volume in the pipe's first half (r <= 0.95 R), d = 1 um,
rho = 1000 kg/m^3, walls deposit on contact (interception).  Each configuration runs once to
compile/warm up, then ``--reps`` times; the median wall time of the kernel calls is reported
(start-up and output are not included: see scripts/bench_vs_openfoam for those).  No timing
is asserted anywhere; this only measures.
"""

from __future__ import annotations

import argparse
import itertools
import json
import platform
import statistics
import time
from pathlib import Path

import numba
import numpy as np

from cfpd_foam import config as cfgmod
from cfpd_foam.foam import load_case
from cfpd_foam.simulate import prepare, run


def one(case, model, n, dt, steps, threads, reps, seed=1, driver="fused", lift=False):
    over = {"driver": driver, "forces.saffmanMeiLift.enabled": str(lift).lower(),
            "model": model, "nParticles": str(n), "deltaT": str(dt),
            "endTime": str(dt * steps), "writeInterval": str(dt * steps),
            "injection.type": "box", "injection.min": "(0.5e-3 -0.5e-3 -0.5e-3)",
            "injection.max": "(5.5e-3 0.5e-3 0.5e-3)", "seed": str(seed),
            "particle.diameter": "1e-6", "particle.density": "1000"}
    cfg = cfgmod.load_config(case, over)
    lc = load_case(case)
    times, job = [], None
    for rep in range(reps + 1):
        job = prepare(cfg, lc)
        numba.set_num_threads(threads)
        t0 = time.perf_counter()
        run(job)
        dt_wall = time.perf_counter() - t0
        if rep > 0:
            times.append(dt_wall)
    med = statistics.median(times)
    st = job.setup.stats.sum(axis=0)
    fates = np.bincount(job.particles.fate, minlength=3)
    return {
        "model": model, "driver": driver, "lift": lift, "N": n, "dt_s": dt, "steps": steps,
        "threads": threads,
        "wall_s_median": med, "wall_s_all": times,
        "particle_steps_per_s": n * steps / med,
        "face_crossings_per_particle_step": float(st[0]) / (n * steps),
        "fates": {"active": int(fates[0]), "deposited": int(fates[1]), "escaped": int(fates[2])},
        "rejected_steps": int(st[3]),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", type=Path, default=Path("foam_cases/pipe"))
    ap.add_argument("--n", type=int, nargs="+", default=[10000, 100000])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--models", nargs="+", default=["brownian", "inertial", "tracer"])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--drivers", nargs="+", default=["fused", "lockstep"])
    ap.add_argument("--lift", nargs="+", default=["off", "on"],
                    help="Saffman-Mei lift off and/or on (inertial and brownian models)")
    ap.add_argument("--out", type=Path, default=Path("bench_out/bench_engine.json"))
    a = ap.parse_args(argv)
    rows = []
    for model in a.models:
        lifts = ["off"] if model == "tracer" else a.lift
        for lift, n, th in itertools.product(lifts, a.n, a.threads):
            fused = None
            for drv in a.drivers:
                r = one(a.case, model, n, a.dt, a.steps, th, a.reps, driver=drv,
                        lift=lift == "on")
                if drv == "fused":
                    fused = r["particle_steps_per_s"]
                r["ratio_to_fused"] = r["particle_steps_per_s"] / fused if fused else None
                rows.append(r)
                print(f"{model:9s} lift={lift:3s} {drv:8s} N={n:>8d} threads={th} "
                      f"dt={a.dt:g}: {r['particle_steps_per_s'] / 1e6:8.2f} M particle-steps/s "
                      f"({r['wall_s_median']:.3f} s; {r['face_crossings_per_particle_step']:.3f} "
                      f"crossings/step; fates {r['fates']})", flush=True)
    lc = load_case(a.case)
    out = {"benchmark": "cfpd_foam engine throughput", "case": str(a.case),
           "n_tets": lc.mesh.n_tets, "host": {"cpu": platform.processor() or platform.machine(),
                                              "numba": numba.__version__},
           "date": time.strftime("%Y-%m-%dT%H:%M:%S"), "results": rows}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(out, indent=2))
    print(f"\n{'model':9s} {'lift':4s} {'driver':8s} {'N':>8s} {'thr':>3s} {'M steps/s':>10s} "
          f"{'/fused':>7s} {'cross/step':>10s}")
    for r in rows:
        ratio = f"{r['ratio_to_fused']:7.2f}" if r["ratio_to_fused"] else "      -"
        print(f"{r['model']:9s} {('on' if r['lift'] else 'off'):4s} {r['driver']:8s} "
              f"{r['N']:>8d} {r['threads']:>3d} {r['particle_steps_per_s'] / 1e6:>10.2f} "
              f"{ratio} {r['face_crossings_per_particle_step']:>10.3f}")
    print(f"written {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
