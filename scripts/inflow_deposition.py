"""Brownian nanoparticles injected on the pipe's inlet: fates against the time step, with
the inflow patch reflecting (the default) and, for comparison, letting them escape.

    .venv/bin/python scripts/inflow_deposition.py [--case foam_cases/pipe] [--n 2000]
        [--end 2] [--dt 1e-2 1e-3 1e-4] [--diameter 1.5e-9] [--out bench_out/inflow.json]

The inlet Peclet number U d_h / D (U the mean inlet speed, d_h the inlet's hydraulic
diameter, D = kT / (6 pi mu a)) is printed: where it is large, the fluid upstream carries a
particle that diffused back across the inlet straight in again, so the fraction leaving
through the inlet must be about zero, and deposition must converge as dt falls.  Prints a
table and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from cfpd_foam.config import load_config
from cfpd_foam.foam import load_case
from cfpd_foam.patches import patch_fluxes
from cfpd_foam.simulate import K_BOLTZMANN, prepare, run


def one(case, lc, n, end, dt, d, inlet_action):
    over = {"model": "brownian", "nParticles": str(n), "deltaT": str(dt), "endTime": str(end),
            "writeInterval": str(end), "particle.diameter": str(d), "seed": "5",
            "injection.type": "patch", "injection.patch": "inlet"}
    if inlet_action:
        over["patches.inlet.type"] = inlet_action
    cfg = load_config(case, over)
    job = prepare(cfg, lc)
    t0 = time.perf_counter()
    run(job)
    wall = time.perf_counter() - t0
    p = job.particles
    names = lc.mesh.patch_names
    out = {"dt_s": dt, "inlet": inlet_action or "default (reflect)", "N": n, "wall_s": wall}
    for fate, label in ((1, "deposited"), (2, "escaped")):
        for k, name in enumerate(names):
            c = int(np.sum((p.fate == fate) & (p.patch == k)))
            if c:
                out[f"{label}_{name}"] = c / n
    out["active"] = float(np.mean(p.fate == 0))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", type=Path, default=Path("foam_cases/pipe"))
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--end", type=float, default=2.0)
    ap.add_argument("--dt", type=float, nargs="+", default=[1e-2, 1e-3, 1e-4])
    ap.add_argument("--diameter", type=float, default=1.5e-9)
    ap.add_argument("--out", type=Path, default=Path("bench_out/inflow.json"))
    a = ap.parse_args(argv)
    lc = load_case(a.case)
    cfg = load_config(a.case, {})
    mesh = lc.mesh
    inlet = mesh.patch_names.index("inlet")
    faces = np.flatnonzero(mesh.bface_patch == inlet)
    tri = mesh.bface_xyz[faces].reshape(-1, 3, 3)
    area = float(np.sum(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0],
                                                      tri[:, 2] - tri[:, 0]), axis=1)))
    q_in = -float(patch_fluxes(mesh, lc.U_vert)[inlet])
    d_h = 2.0 * math.sqrt(area / math.pi)     # a circular inlet
    D = K_BOLTZMANN * cfg.temperature / (6 * math.pi * cfg.fluid.mu * a.diameter / 2)
    pe = (q_in / area) * d_h / D
    print(f"inlet: area {area:.4g} m^2, mean inflow {q_in / area:.4g} m/s, d_h {d_h:.4g} m; "
          f"D = {D:.3g} m^2/s; Peclet U d_h / D = {pe:.3g}")
    rows = []
    for action in (None, "escape"):
        for dt in a.dt:
            r = one(a.case, lc, a.n, a.end, dt, a.diameter, action)
            rows.append(r)
            print(json.dumps(r), flush=True)
    keys = sorted({k for r in rows for k in r} - {"dt_s", "inlet", "N", "wall_s"})
    print(f"\n{'inlet':18s} {'dt [s]':>8s} " + " ".join(f"{k:>18s}" for k in keys))
    for r in rows:
        print(f"{r['inlet']:18s} {r['dt_s']:>8.0e} "
              + " ".join(f"{r.get(k, 0.0):>18.4f}" for k in keys))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps({"peclet": pe, "diffusivity_m2_s": D, "rows": rows}, indent=2))
    print(f"written {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
