"""Accuracy figures of a solved pipe case (the bundled pipe's geometry and flow, any mesh).

Used by tests/test_pipe_hex.py on the tetrahedral and the hexahedral pipe, and for the
README's table (``python tests/pipe_figures.py CASE...``).

- Poiseuille error of the vertex field: ``test_flow.poiseuille_errors`` (the metric of
  the tet pipe's own test).
- Gravitational settling: N heavy particles (d = 8 um, rho_p = 2500: v_s = 5.2e-5 m/s,
  tau_p = 8.9e-6 s; 44 % of them settle) injected at x0 = 2 mm, flux-weighted over the
  section for the Poiseuille profile, gravity -z.  Without inertia or diffusion a
  particle at (y, z0) falls straight down while moving along x at u(r), so it reaches
  the wall within the remaining length L' = L - x0 iff
  q(y, z0) = int_{z_w}^{z0} u(y, z) dz <= v_s L',
  z_w = -sqrt((R - a)^2 - y^2) (its surface touches the wall);
  q = 2U [(1 - y^2/R^2)(z0 - z_w) - (z0^3 - z_w^3) / (3 R^2)].  Each particle's fate is
  predicted from its own injection point, so the comparison has no sampling noise.
- Diffusional deposition: N Brownian particles (d = 2.7 nm in water at 293.15 K,
  D = 1.59e-10 m^2/s) injected the same way; the fraction deposited within L' against
  Gormley & Kennedy (1949) for a fully developed laminar tube flow with flux-weighted
  inlet concentration, their small-mu series for mu = pi D L' / Q = 0.0051 < 0.02:
  1 - P = 2.56 mu^(2/3) - 1.2 mu - 0.177 mu^(4/3) = 6.95 % (Hinds, Aerosol Technology,
  writes it with mu' = D L' / Q as 5.50 mu'^(2/3) - 3.77 mu' = 6.98 %).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

R, L, UMEAN = 0.5e-3, 10e-3, 1e-3
X0 = 2e-3
KT = 1.380649e-23 * 293.15
MU = 1e-3


def flux_weighted_section(n: int, seed: int, x0: float = X0) -> np.ndarray:
    """(n, 3) points at x = x0, distributed over the section as the Poiseuille flux
    (r^2/R^2 = 1 - sqrt(1 - u), u uniform)."""
    rng = np.random.default_rng(seed)
    r = R * np.sqrt(1.0 - np.sqrt(1.0 - rng.random(n)))
    th = rng.uniform(0.0, 2.0 * np.pi, n)
    return np.column_stack([np.full(n, x0), r * np.cos(th), r * np.sin(th)])


def settles(pts: np.ndarray, vs: float, a: float) -> np.ndarray:
    """(n,) bool: the particle at pts (n, 3) reaches the wall within L - x (see above)."""
    y, z0 = pts[:, 1], pts[:, 2]
    zw = -np.sqrt(np.maximum((R - a) ** 2 - y**2, 0.0))
    q = 2 * UMEAN * ((1 - y**2 / R**2) * (z0 - zw) - (z0**3 - zw**3) / (3 * R**2))
    return q <= vs * (L - pts[:, 0])


def gormley_kennedy(D: float, length: float) -> float:
    """Deposited fraction 1 - P of Gormley & Kennedy for mu = pi D length / Q < 0.02."""
    m = math.pi * D * length / (math.pi * R**2 * UMEAN)
    assert m < 0.02
    return 2.56 * m ** (2 / 3) - 1.2 * m - 0.177 * m ** (4 / 3)


def _run(case: Path, name: str, pts: np.ndarray, kw: dict):
    from test_track import _final_state

    from cfpd_foam.track import run_case

    np.savetxt(case / f"{name}_positions.csv", pts, delimiter=",", header="x,y,z",
               comments="")
    base = {"output.positions": "false", "output.hdf5": "true", "output.tracks": "false",
            "injection.type": "file", "injection.file": f'"{name}_positions.csv"',
            "injection.velocity": "fluid", "name": name, "rotation": "false"}
    base.update(kw)
    run, s = run_case(case, base, overwrite=True)
    p = _final_state(run)
    o = np.argsort(p.id)
    return p, o, s


def settling_figures(case: Path, n: int = 4000, seed: int = 11) -> dict:
    """Settling run on ``case``: the deposited fraction, the analytic one, and the
    fraction of particles whose fate differs from the prediction."""
    from cfpd_foam.particles import ACTIVE, DEPOSITED

    d, rho_p = 8e-6, 2500.0
    vs = 2 * (rho_p - 1000.0) * 9.81 * (d / 2) ** 2 / (9 * MU)
    pts = flux_weighted_section(n, seed)
    pts = pts[np.hypot(pts[:, 1], pts[:, 2]) < 0.97 * R]   # clear of the faceted wall
    p, o, s = _run(case, "settle", pts, {
        "model": "inertial", "deltaT": "0.02", "endTime": "60", "writeInterval": "10",
        "particle.diameter": str(d), "particle.density": str(rho_p),
        "gravity": "(0 0 -9.81)"})
    pred = settles(pts, vs, d / 2)
    dep = p.fate[o] == DEPOSITED
    return {"n": int(p.n), "active": int((p.fate == ACTIVE).sum()),
            "rejected_steps": int(s["engine"]["rejected_steps"]),
            "deposited": float(dep.mean()), "analytic": float(pred.mean()),
            "mismatch": float((dep != pred).mean())}


def diffusion_figures(case: Path, n: int = 2000, seed: int = 12) -> dict:
    """Brownian run on ``case``: deposited fraction within L - x0 (and the still active
    ones), Gormley-Kennedy's."""
    from cfpd_foam.particles import ACTIVE, DEPOSITED

    d = 2.7e-9
    D = KT / (3 * math.pi * MU * d)
    pts = flux_weighted_section(n, seed)
    pts = pts[np.hypot(pts[:, 1], pts[:, 2]) < 0.97 * R]
    p, o, s = _run(case, "diffuse", pts, {
        "model": "brownian", "deltaT": "0.01", "endTime": "60", "writeInterval": "10",
        "particle.diameter": str(d), "particle.density": "1050"})
    return {"n": int(p.n), "active": int((p.fate == ACTIVE).sum()),
            "rejected_steps": int(s["engine"]["rejected_steps"]),
            "deposited": float((p.fate == DEPOSITED).mean()),
            "analytic": gormley_kennedy(D, L - X0), "D": D}


def all_figures(case: Path) -> dict:
    """Poiseuille errors, settling and diffusion figures of a solved pipe case."""
    from test_flow import poiseuille_errors

    from cfpd_foam.foam import load_case

    lc = load_case(case)
    return {"n_tets": int(lc.mesh.n_tets), "poiseuille": poiseuille_errors(lc),
            "settling": settling_figures(case), "diffusion": diffusion_figures(case)}


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    import json

    for c in sys.argv[1:]:
        print(c, json.dumps(all_figures(Path(c)), indent=1, default=float))
