"""Cost of collisions in the engine: particle-steps per second of the lockstep driver with
collisions on against the same run without them (nothing asserted).

    .venv/bin/python scripts/bench_collisions.py [--case foam_cases/channel]
        [--n 10000 100000] [--steps 20] [--threads 1] [--out bench_out/bench_collisions.json]

On the solved channel, inertial spheres injected at random in a box (dilute: d = 2 um in
the whole channel section, volume fraction ~1e-5 at 1e5; dense: d = 20 um in a 1 x 0.6 x
0.6 mm box, ~7 % at 1e4), deltaT 1e-3 s, `steps` steps, the engine's own path
(``simulate.prepare`` / ``simulate.run``), median of 3 runs after a warm-up.  Prints a
table and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SETS = {
    "dilute": {"particle.diameter": "2e-6", "injection.min": "(1e-3 0.05e-3 0.05e-3)",
               "injection.max": "(9e-3 0.95e-3 0.95e-3)"},
    "dense": {"particle.diameter": "20e-6", "injection.min": "(1e-3 0.2e-3 0.2e-3)",
              "injection.max": "(2e-3 0.8e-3 0.8e-3)"},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default=str(ROOT / "foam_cases" / "channel"))
    ap.add_argument("--n", type=int, nargs="+", default=[10000, 100000])
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default=str(ROOT / "bench_out" / "bench_collisions.json"))
    args = ap.parse_args()
    os.environ["NUMBA_NUM_THREADS"] = str(args.threads)
    from cfpd_foam import config as cfgmod
    from cfpd_foam.foam import load_case
    from cfpd_foam.simulate import prepare, run

    lc = load_case(args.case)
    rows = []
    for name, extra in SETS.items():
        for n in args.n:
            if name == "dense" and n > 10000:
                continue          # the dense box holds ~1e4 spheres of 20 um
            res = {}
            for col in ("false", "true"):
                over = {"model": "inertial", "nParticles": str(n), "deltaT": "1e-3",
                        "endTime": str(1e-3 * args.steps), "writeInterval": "1",
                        "injection.type": "box", "particle.density": "2500",
                        "driver": "lockstep", "collisions.enabled": col, "seed": "1", **extra}
                cfg = cfgmod.load_config(args.case, over)
                times = []
                for rep in range(4):
                    job = prepare(cfg, lc)
                    t = time.perf_counter()
                    run(job)
                    if rep:
                        times.append(time.perf_counter() - t)
                times.sort()
                res[col] = (times[1], job.setup.counters())
            t0, t1 = res["false"][0], res["true"][0]
            c = res["true"][1]
            rows.append({"set": name, "n": n, "steps": args.steps, "threads": args.threads,
                         "s_without": t0, "s_with": t1,
                         "Mps_without": n * args.steps / t0 / 1e6,
                         "Mps_with": n * args.steps / t1 / 1e6, "cost_ratio": t1 / t0,
                         "collisions": c.get("pair_collisions", 0),
                         "max_overlap": c.get("max_overlap", 0.0)})
            r = rows[-1]
            print(f"{name:7s} N={n:7d}  without {r['Mps_without']:6.2f} M/s  with "
                  f"{r['Mps_with']:6.2f} M/s  cost x{r['cost_ratio']:.2f}  "
                  f"collisions {r['collisions']}", flush=True)
    print("\n| set | N | M p-steps/s without | with | cost ratio | collisions |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['set']} | {r['n']} | {r['Mps_without']:.2f} | {r['Mps_with']:.2f} | "
              f"{r['cost_ratio']:.2f} | {r['collisions']} |")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=1))
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
