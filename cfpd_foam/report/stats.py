"""Numbers of the run report: binomial confidence intervals, residence times, and the
dimensionless groups of the particles."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..io.run_reader import ParticleTable
from ..particles import ACTIVE, DEPOSITED, ESCAPED

Z95 = 1.959963984540054  # two-sided 95 % standard normal quantile


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k / n (Wilson 1927).

    Bounds (centre +- half width) with centre = (k + z^2/2) / (n + z^2) and half width
    z / (n + z^2) sqrt(k (n - k) / n + z^2 / 4); it stays inside [0, 1] and keeps its
    coverage near k = 0 and k = n, where the normal (Wald) interval collapses.

    Args:
        k: successes (0 <= k <= n); n: trials; z: normal quantile (1.96: 95 %).
    Returns:
        (lower, upper); (nan, nan) when n == 0.
    """
    if not 0 <= k <= n:
        raise ValueError(f"wilson_interval: need 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return math.nan, math.nan
    z2 = z * z
    centre = (k + 0.5 * z2) / (n + z2)
    half = z / (n + z2) * math.sqrt(k * (n - k) / n + 0.25 * z2)
    lo = 0.0 if k == 0 else max(0.0, min(k / n, centre - half))
    hi = 1.0 if k == n else min(1.0, max(k / n, centre + half))
    return lo, hi


def residence_times(table: ParticleTable, t_end: float) -> dict[str, np.ndarray]:
    """Time from injection to the end of each particle's track [s], by fate.

    ``deposited`` / ``escaped``: t_fate - t_inject; ``active``: t_end - t_inject (the run
    ended first, so these are lower bounds: right-censored).
    """
    out = {}
    for name, code in (("deposited", DEPOSITED), ("escaped", ESCAPED)):
        sel = table.fate == code
        out[name] = (table.t_fate - table.t_inject)[sel]
    out["active"] = float(t_end) - table.t_inject[table.fate == ACTIVE]
    return out


def time_stats(t: np.ndarray) -> dict[str, float | int | None]:
    """count, mean, median, 10th and 90th percentile, max of times t [s] (None if empty)."""
    if t.size == 0:
        return {"count": 0, "mean": None, "median": None, "p10": None, "p90": None,
                "max": None}
    p10, med, p90 = np.percentile(t, [10, 50, 90])
    return {"count": int(t.size), "mean": float(t.mean()), "median": float(med),
            "p10": float(p10), "p90": float(p90), "max": float(t.max())}


def dimensionless(diag: Mapping[str, Any]) -> list[tuple[str, str, str]]:
    """Rows (quantity, value, definition) from the run summary's ``particles`` entry
    (computed by the tracker at injection), with the Peclet number added for Brownian
    particles: Pe = U_ref L_ref / D with the Stokes number's U_ref (largest vertex speed)
    and L_ref (smallest extent of the mesh), D = kT / (6 pi mu a) (median particle)."""
    if "tau_p_s" not in diag:
        return [("model", str(diag.get("model", "?")),
                 "massless tracers: no tau_p, Stokes, Reynolds or Peclet number")]

    def g(x: Any) -> str:
        return "-" if x is None else f"{x:.3g}"

    tau, st, re = diag["tau_p_s"], diag["Stokes"], diag["Re_p"]
    u_ref, l_ref = st.get("U_ref_m_s"), st.get("L_ref_m")
    rows = [
        ("tau_p [s]", f"{g(tau['min'])} / {g(tau['median'])} / {g(tau['max'])}",
         "min / median / max; tau_p = m / (6 pi mu a)"),
        ("dt / tau_p", f"{g(diag['dt_over_tau_p']['min'])} .. "
         f"{g(diag['dt_over_tau_p']['max'])}", "range over the particles"),
        ("Stokes St", f"{g(st['median'])} / {g(st['max'])}",
         f"median / max; St = tau_p U_ref / L_ref, U_ref = {g(u_ref)} m/s (largest vertex "
         f"speed), L_ref = {g(l_ref)} m (smallest extent of the mesh)"),
        ("particle Reynolds Re_p", f"{g(re['median'])} / {g(re['max'])}",
         "median / max; Re_p = 2 a |u_slip| rho_f / mu, u_slip the larger of the injection "
         "and the terminal settling slip"),
        ("terminal slip [m/s]", f"{g(diag['terminal_slip_m_s']['median'])} / "
         f"{g(diag['terminal_slip_m_s']['max'])}", "median / max; Stokes settling speed"),
    ]
    dcoef = diag.get("diffusivity_m2_s") or 0.0
    if dcoef > 0 and u_ref and l_ref:
        rows.append(("Brownian diffusivity D [m^2/s]", g(dcoef),
                     "median particle; D = kT / (6 pi mu a)"))
        rows.append(("Peclet Pe", g(u_ref * l_ref / dcoef),
                     "Pe = U_ref L_ref / D (U_ref, L_ref as for St; median D)"))
    return rows
