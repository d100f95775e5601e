"""Many-body hydrodynamics: seconds per Brownian FT step and peak memory against N.

    .venv/bin/python scripts/bench_hydro.py [--n 10 100 1000 3000] [--reps 3]
        [--methods cholesky lanczos inertial-dense inertial-lanczos]
        [--cholesky-max-n 1000] [--precond 25] [--no-wall-cost]
        [--wall-run CASE [--wall-n 100000]] [--out bench_out/bench_hydro.json]

Each (N, method) runs in its own process (so that its peak resident memory is its own):
spheres of radius a = 1 um at volume fraction 5 % in a ball, water at 293 K, dt = 1 ms,
interactions on, no walls, one BLAS thread; one warm-up step (compilation, caches), then
the median wall time (and process CPU time, both threads) of ``--reps`` calls of
``overdamped_step``.  The Lanczos path uses the vectorised matrix-free product
(``rpy_fast``) and the cluster preconditioner (``precond``) with each cluster size of
``--precond`` (1: scaling to unit diagonal only).  Prints a table and writes JSON,
with the N where Lanczos becomes faster than Cholesky.  The wall functions' cost per
particle (normal + parallel mobility, what the fused kernel would call) is measured
against a loop that only reads the gap.  The inertial methods time the exact OU step
with the full resistance at dt = tau_p (solid spheres of density 2000 kg/m^3):
'inertial-dense' the grand resistance and its eigen-decomposition (``inertial``),
'inertial-lanczos' the matrix-free step (``inertial_mf``), and report the N where the
matrix-free one wins (``inertial_auto_n``).  ``--wall-run CASE`` (a solved copy of
foam_cases/channel) times the wall-hindered self mobility for ``--wall-n`` non-interacting
Brownian spheres (1 um, in a box 10-190 um from the walls, 20 steps of 1 ms, one thread,
``cfpd_foam.track`` with warm kernel caches) against the same run without hindrance:
fused driver without hindrance, with it (the step kernel's path), and with it on the
lockstep driver (``hydro_forces``); the row is the tracking CPU time and its ratio to
the run without hindrance (particle-steps/s relative to it).  No timing is asserted
anywhere.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

A, MU, KT, DT = 1.0e-6, 1.0e-3, 4.05e-21, 1.0e-3
RHO_P = 2000.0


def _cloud(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    r = A * (n / 0.05) ** (1 / 3)
    p = rng.normal(size=(n, 3))
    p *= (r * rng.uniform(0, 1, n) ** (1 / 3) / np.linalg.norm(p, axis=1))[:, None]
    return p, np.full(n, A)


def child(n: int, method: str, reps: int, precond: int = 25) -> dict:
    """One (N, method) measurement in this process."""
    from cfpd_foam.physics.hydro import HydroOptions, overdamped_step

    rng = np.random.default_rng(n)
    pos, a = _cloud(n, rng)
    z3 = np.zeros((n, 3))
    force = np.zeros((n, 3))
    force[:, 2] = -1e-14
    opts = HydroOptions(sqrt_method=method, precond_size=max(1, precond))
    times, cpu, iters = [], [], 0
    for k in range(reps + 1):
        t0 = time.perf_counter()
        c0 = time.process_time()
        s = overdamped_step(
            pos, a, force, z3, z3, z3, np.zeros((n, 3, 3)), mu=MU, kT=KT, dt=DT,
            normals=z3, wall_gap=np.full(n, np.inf), options=opts, rng=rng,
        )
        if k:
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        iters = s.lanczos_iterations
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {"n": n, "method": method, "s_per_step": statistics.median(times),
            "cpu_s_per_step": statistics.median(cpu),
            "lanczos_iterations": iters, "peak_rss_mb": rss,
            "precond_size": precond if method == "lanczos" else None,
            "matrix_free": method == "lanczos" and n > opts.dense_max_n}


def child_inertial(n: int, method: str, reps: int) -> dict:
    """One (N, method) measurement of the inertial step with full interactions (dt = the
    spheres' tau_p, Brownian): 'inertial-dense' (``grand.grand_resistance`` and the
    eigen-decomposition of ``inertial.InertialPropagator``, what the driver does up to
    ``inertial_auto_n``) or 'inertial-lanczos' (``inertial_mf``)."""
    from cfpd_foam.physics.hydro import HydroOptions
    from cfpd_foam.physics.hydro.grand import grand_resistance
    from cfpd_foam.physics.hydro.inertial import InertialPropagator
    from cfpd_foam.physics.hydro.inertial_mf import matrix_free_inertial_step

    rng = np.random.default_rng(n)
    pos, a = _cloud(n, rng)
    mass = RHO_P * 4.0 / 3.0 * np.pi * a**3
    inertia = 0.4 * mass * a**2
    dt = float(mass[0] / (6.0 * np.pi * MU * a[0]))
    vel = rng.normal(size=(n, 6)) * np.sqrt(KT / mass)[:, None]
    vel[:, 3:] *= np.sqrt(mass / inertia)[:, None]
    force = np.zeros((n, 6))
    force[:, 2] = -1e-14
    zero = np.zeros((n, 6))
    opts = HydroOptions()
    times, cpu, iters = [], [], 0
    for k in range(reps + 1):
        z = rng.standard_normal((2, n, 6))
        t0 = time.perf_counter()
        c0 = time.process_time()
        if method == "inertial-dense":
            gr = grand_resistance(pos, a, np.zeros((n, 3, 3)), mu=MU, normals=zero[:, :3],
                                  wall_gap=np.full(n, np.inf), options=opts)
            prop = InertialPropagator(mass, inertia, gr.blocks[0][1], kT=KT, dt=dt)
            prop.step(vel, force, zero, z.reshape(2, -1))
        else:
            st = matrix_free_inertial_step(pos, a, vel, mass, inertia, force, zero, mu=MU,
                                           kT=KT, dt=dt, z=z, options=opts)
            iters = st.iterations
        if k:
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {"n": n, "method": method, "s_per_step": statistics.median(times),
            "cpu_s_per_step": statistics.median(cpu), "lanczos_iterations": iters,
            "peak_rss_mb": rss, "precond_size": None,
            "matrix_free": method == "inertial-lanczos"}


def wall_cost(n: int = 100_000, reps: int = 20) -> dict:
    """ns per particle of ``wall_factor_row`` (all six wall factors of the hindered step)
    in a numba loop, against the same loop reading the gap only."""
    import numba as nb

    from cfpd_foam.physics.hydro.wall import wall_factor_row

    @nb.njit
    def with_wall(h, a, out):
        for i in range(h.shape[0]):
            fn, dfn, fp, frp, frn, g = wall_factor_row(h[i], a[i])
            out[i] = fn + fp + frp + frn + g + dfn * a[i]

    @nb.njit
    def without(h, a, out):
        for i in range(h.shape[0]):
            out[i] = h[i] / a[i]

    rng = np.random.default_rng(0)
    a = np.full(n, A)
    h = A * (1.0 + rng.exponential(2.0, n))
    out = np.empty(n)
    res = {}
    for name, fn in (("with_wall", with_wall), ("gap_only", without)):
        fn(h, a, out)
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn(h, a, out)
            ts.append(time.perf_counter() - t0)
        res[name + "_ns_per_particle"] = 1e9 * statistics.median(ts) / n
    return res


_WALL_SETS = ("particle.diameter=1e-6", "particle.density=1050", "output.tracks=false",
              "output.positions=false", "output.hdf5=false", "injection.type=box",
              "injection.min=(1e-3 1e-5 1e-5)", "injection.max=(9e-3 9e-5 1.9e-4)")
_HINDER = ("hydrodynamics.enabled=true", "hydrodynamics.interactions=false",
           "hydrodynamics.wallHindrance=true")


def wall_run(case: str, n: int, reps: int = 3) -> dict:
    """Tracking CPU time [s] of ``n`` non-interacting Brownian spheres near the walls of
    ``case``, without hindrance, with it (fused) and with it on the lockstep driver: a
    first untimed run of each warms the kernel caches, then ``reps`` rounds run the
    variants one after the other (so that a slow spell of a shared machine falls on all
    of them); the ratio is that of the medians."""
    variants = {"no hindrance (fused)": (), "wall hindrance (fused)": _HINDER,
                "wall hindrance (lockstep)": ("driver=lockstep",) + _HINDER}
    cmds = {}
    for k, (name, extra) in enumerate(variants.items()):
        tag = f"bench_wall_{k}"
        cmd = [sys.executable, "-m", "cfpd_foam.track", case, "--n", str(n), "--model",
               "brownian", "--dt", "1e-3", "--end-time", "0.02", "--write-interval", "0.02",
               "--threads", "1", "--name", tag, "--overwrite", "--no-progress"]
        for x in _WALL_SETS + extra:
            cmd += ["--set", x]
        cmds[name] = (cmd, Path(case) / "postProcessing" / "cfpd" / tag / "summary.json")
        subprocess.run(cmd, check=True, capture_output=True)
    times: dict[str, list[float]] = {name: [] for name in variants}
    for _rep in range(reps):
        for name, (cmd, summ) in cmds.items():
            subprocess.run(cmd, check=True, capture_output=True)
            times[name].append(json.loads(summ.read_text())["timings"]["tracking_cpu_s"])
    out = {name: {"tracking_cpu_s": t, "median_s": float(np.median(t)), "min_s": min(t)}
           for name, t in times.items()}
    base = out["no hindrance (fused)"]["median_s"]
    for r in out.values():
        r["ratio_to_no_hindrance"] = base / r["median_s"]
    return {"n": n, "steps": 20, "reps": reps, "runs": out}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10, 100, 1000, 3000])
    ap.add_argument("--methods", nargs="+", default=["cholesky", "lanczos"],
                    help="cholesky lanczos (overdamped step) inertial-dense "
                         "inertial-lanczos (inertial step, dt = tau_p)")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--cholesky-max-n", type=int, default=1000,
                    help="skip Cholesky above this N (6N x 6N dense factor)")
    ap.add_argument("--precond", type=int, nargs="+", default=[25],
                    help="cluster sizes of the Lanczos preconditioner to measure")
    ap.add_argument("--no-wall-cost", action="store_true",
                    help="skip the wall functions' cost per particle")
    ap.add_argument("--wall-run", metavar="CASE",
                    help="time the wall-hindered self mobility in this solved channel case")
    ap.add_argument("--wall-n", type=int, default=100_000)
    ap.add_argument("--wall-reps", type=int, default=3)
    ap.add_argument("--out", default="bench_out/bench_hydro.json")
    ap.add_argument("--child", nargs=4, metavar=("N", "METHOD", "REPS", "PRECOND"),
                    help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        nc, mc, rc = int(args.child[0]), args.child[1], int(args.child[2])
        res = (child_inertial(nc, mc, rc) if mc.startswith("inertial")
               else child(nc, mc, rc, int(args.child[3])))
        print(json.dumps(res))
        return 0
    # one BLAS thread: the dense kernels are then timed for what they cost, not for
    # threads contending on a shared machine
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    rows = []
    for n in args.n:
        for m in args.methods:
            if m in ("cholesky", "inertial-dense") and n > args.cholesky_max_n:
                why = f"N > --cholesky-max-n {args.cholesky_max_n}"
                rows.append({"n": n, "method": m, "skipped": why})
                continue
            for pc in args.precond if m == "lanczos" else [0]:
                p = subprocess.run([sys.executable, __file__, "--child", str(n), m,
                                    str(args.reps), str(pc)],
                                   capture_output=True, text=True, check=True, env=env)
                rows.append(json.loads(p.stdout.strip().splitlines()[-1]))
                r = rows[-1]
                print(f"N={n:5d} {m:9s} precond {pc:3d} {r['s_per_step']:9.4f} s/step "
                      f"(cpu {r['cpu_s_per_step']:.4f} s) {r['peak_rss_mb']:8.1f} MB"
                      f"  lanczos iterations {r['lanczos_iterations']}", flush=True)
    def first_win(dense: str, krylov: str) -> int | None:
        for n in args.n:
            c = [r for r in rows if r["n"] == n and r["method"] == dense and "s_per_step" in r]
            la = [r for r in rows if r["n"] == n and r["method"] == krylov
                  and "s_per_step" in r]
            if c and la and la[0]["s_per_step"] < c[0]["s_per_step"]:
                return n
        return None

    wins = first_win("cholesky", "lanczos")
    wins_inertial = first_win("inertial-dense", "inertial-lanczos")
    wc = wall_cost() if not args.no_wall_cost else {}
    wr = wall_run(args.wall_run, args.wall_n, args.wall_reps) if args.wall_run else {}
    print("\n| N | method | s/step | CPU s/step | peak RSS MB | Lanczos iterations |\n"
          "|---|---|---|---|---|---|")
    for r in rows:
        if "skipped" in r:
            print(f"| {r['n']} | {r['method']} | skipped ({r['skipped']}) | | | |")
        else:
            mf = " (matrix-free)" if r["matrix_free"] else ""
            pc = f", clusters {r['precond_size']}" if r["precond_size"] else ""
            print(f"| {r['n']} | {r['method']}{mf}{pc} | {r['s_per_step']:.4g} | "
                  f"{r['cpu_s_per_step']:.4g} | {r['peak_rss_mb']:.0f} | "
                  f"{r['lanczos_iterations']} |")
    print(f"\nLanczos faster than Cholesky from N = {wins} (of the N measured)")
    print(f"inertial: matrix-free faster than dense from N = {wins_inertial}")
    if wc:
        print(f"wall functions: {wc['with_wall_ns_per_particle']:.1f} ns/particle "
              f"(gap only {wc['gap_only_ns_per_particle']:.1f} ns)")
    if wr:
        print(f"\nwall hindrance, {wr['n']:.0e} non-interacting, ratio to no hindrance "
              f"({wr['steps']} steps, tracking CPU s):")
        print("| run | median [s] | min [s] | ratio (medians) |")
        for name, r in wr["runs"].items():
            print(f"| {name} | {r['median_s']:.3f} | {r['min_s']:.3f} | "
                  f"{r['ratio_to_no_hindrance']:.2f} |")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"machine": platform.platform(), "rows": rows,
                               "lanczos_wins_from_n": wins,
                               "inertial_lanczos_wins_from_n": wins_inertial,
                               "wall_cost": wc, "wall_run": wr}, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
