"""Single-collector efficiency against particle size in the Happel cell, beside theory.

    .venv/bin/python scripts/collector_efficiency.py [--case foam_cases/collector]
        [--n 2000] [--d 0.01 0.03 ... 10] [--dt 0.1] [--hamaker 1e-20] [--no-vdw]
        [--out bench_out/collector]
    .venv/bin/python scripts/collector_efficiency.py --levels CASE1 CASE2 CASE3 ... [--n 2000]
        [--d ...] [--out bench_out/collector]

eta = I / (pi a_c^2 U C0) (Yao et al. 1971; Tufenkji & Elimelech 2004): n Brownian
particles per size (density 1050 kg/m^3, water at 293.15 K) injected flux-weighted on the
cell's inflow hemisphere, gravity along the flow (-z), deposit when they touch the
collector; eta = (deposited / injected) (Q_in + v_s A_in) / (pi a_c^2 U).  Each size is run
with van der Waals attraction to the collector (wallForces.dlvo, Hamaker --hamaker, no
double layer) and again without surface forces (skipped with --no-vdw).  Beside: the classical sum
eta_D + eta_I + eta_G = 4.04 A_s^(1/3) Pe^(-2/3) + 1.5 A_s N_R^2 + v_s/U and the
Tufenkji-Elimelech (2004) correlation (``cfpd_foam.validation.collector``).  Writes
<out>.csv, <out>.json and <out>.png and prints the table with 95 % Wilson intervals.

With --levels (the mesh convergence): the same particles (seed, n, sizes, dt) on each of
the given solved cells (coarse to fine), with van der Waals (without surface forces if
--no-vdw is given); writes <out>_levels.csv, .json, .md (the table of the
collector's README: each level's hs, size and checkMesh quality, and eta with its 95 %
interval at each size, beside the classical sum and TE) and .png (eta against d_p per level).
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np

from cfpd_foam.foam import load_case
from cfpd_foam.validation.collector import (
    cell_geometry,
    dimensionless_groups,
    efficiency_run,
    theory,
)
from cfpd_foam.validation.meshlevels import (
    checkmesh_quality,
    level_size,
    merge_level_files,
    with_ext,
)

D_DEFAULT_UM = [0.01, 0.03, 0.1, 0.3, 1.0, 2.0, 4.0, 10.0]
COLUMNS = ["diameter_m", "N_Pe", "N_R", "N_G", "eta", "eta_lo95", "eta_hi95", "deposited",
           "n", "eta_no_vdw", "eta_no_vdw_lo95", "eta_no_vdw_hi95", "eta_D_levich", "eta_I",
           "eta_G", "eta_classical", "eta_D_TE", "eta_I_TE", "eta_G_TE", "eta_0_TE",
           "escaped", "active", "wall_s"]


def plot(rows: list[dict], geo, args, path: Path, title: str) -> None:
    """eta against d_p (log-log) with the classical sum, its terms and TE; writes a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = np.geomspace(8e-9, 1.2e-5, 200)
    th = [theory(dimensionless_groups(x, geo, rho_p=args.density, rho_f=args.rho_f,
                                      mu=args.mu, temperature=args.temperature, g=9.81,
                                      hamaker=args.hamaker), geo.porosity) for x in d]
    fig, ax = plt.subplots(figsize=(6.6, 4.6))
    ax.plot(d * 1e6, [t["eta_classical"] for t in th], "k-",
            label=r"classical sum $\eta_D+\eta_I+\eta_G$")
    ax.plot(d * 1e6, [t["eta_D_levich"] for t in th], "k:", lw=1,
            label=r"$\eta_D = 4.04 A_s^{1/3} Pe^{-2/3}$")
    ax.plot(d * 1e6, [t["eta_I"] for t in th], "k-.", lw=1, label=r"$\eta_I = 1.5 A_s N_R^2$")
    ax.plot(d * 1e6, [t["eta_G"] for t in th], "k--", lw=1, label=r"$\eta_G = v_s/U$")
    ax.plot(d * 1e6, [t["eta_0_TE"] for t in th], "C3-",
            label=f"Tufenkji & Elimelech 2004 (A = {args.hamaker:.0e} J)")
    dp = np.array([r["diameter_m"] for r in rows]) * 1e6
    eta = np.array([r["eta"] for r in rows])
    err = np.array([[r["eta"] - r["eta_lo95"], r["eta_hi95"] - r["eta"]] for r in rows]).T
    ax.errorbar(dp, np.maximum(eta, 1e-5), yerr=err, fmt="o", color="C0", capsize=3,
                label="cfpd_foam, van der Waals (95 % Wilson)")
    if all(r.get("eta_no_vdw") is not None for r in rows):
        ax.plot(dp * 1.06, [max(r["eta_no_vdw"], 1e-5) for r in rows], "s", mfc="none",
                color="C1", label="cfpd_foam, no surface forces")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_ylim(1e-4, 2.0)
    ax.set_xlabel(r"particle diameter $d_p$ [$\mu$m]")
    ax.set_ylabel(r"single-collector efficiency $\eta$")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def levels_table(levels: list[dict]) -> str:
    """Markdown tables: the levels (hs, size, checkMesh quality), then eta (95 % Wilson
    interval) at each size on each level beside the classical sum and TE."""
    lines = ["| hs [um] | tets | points | max non-orth. (mean) [deg] | max skewness "
             "| max aspect ratio |", "|---|---|---|---|---|---|"]
    for lv in levels:
        q = lv["quality"]
        lines.append(f"| {lv['hs_m'] * 1e6:.2f} | {q['cells']:,} | "
                     f"{q['points']:,} | {q['max_non_orth_deg']:.1f} "
                     f"({q['mean_non_orth_deg']:.1f}) | {q['max_skewness']:.2f} | "
                     f"{q['max_aspect_ratio']:.1f} |")
    lines += ["", "| d_p [um] | " + " | ".join(f"hs = {lv['hs_m'] * 1e6:.2f} um"
                                               for lv in levels)
              + " | classical sum | TE |", "|" + "---|" * (3 + len(levels))]
    for j, r0 in enumerate(levels[0]["runs"]):
        cells = " | ".join(f"{lv['runs'][j]['eta']:.3f} ({lv['runs'][j]['eta_lo95']:.3f}–"
                           f"{lv['runs'][j]['eta_hi95']:.3f})" for lv in levels)
        lines.append(f"| {r0['diameter_m'] * 1e6:g} | {cells} | {r0['eta_classical']:.3g} | "
                     f"{r0['eta_0_TE']:.3g} |")
    for j, r0 in enumerate(levels[0]["interception"]):
        cells = " | ".join(f"{lv['interception'][j]['eta']:.3f} "
                           f"({lv['interception'][j]['eta_lo95']:.3f}–"
                           f"{lv['interception'][j]['eta_hi95']:.3f})" for lv in levels)
        lines.append(f"| {r0['diameter_m'] * 1e6:g}, interception only | {cells} | "
                     f"{r0['eta_I']:.2g} (Happel) | |")
    return "\n".join(lines) + "\n"


def run_levels(a: argparse.Namespace) -> int:
    """The mesh convergence (--levels): every size on every level; writes <out>_levels.*."""
    hamaker = 0.0 if a.no_vdw else a.hamaker
    levels = []
    for case in a.levels:
        quality = checkmesh_quality(case).as_dict()
        hs = level_size(case, "hs")
        lc = load_case(case)
        runs = []
        for d_um in a.d:
            t0 = time.perf_counter()
            r = efficiency_run(case, lc, d_um * 1e-6, a.n, seed=a.seed, rho_p=a.density,
                               dt=a.dt, end=a.end, hamaker=hamaker)
            r["wall_s"] = time.perf_counter() - t0
            runs.append(r)
            print(f"{case} (hs = {hs:g} m): d = {d_um:6.3g} um: eta = {r['eta']:.4g} "
                  f"[{r['eta_lo95']:.4g}, {r['eta_hi95']:.4g}], classical "
                  f"{r['eta_classical']:.4g}; {r['counts']}, {r['wall_s']:.1f} s", flush=True)
        # interception alone (no Brownian force, no gravity, no surface forces): the mesh's
        # spurious part, against Happel's 1.5 A_s N_R^2
        icpt = []
        for d_um in a.interception:
            r = efficiency_run(case, lc, d_um * 1e-6, a.n, seed=a.seed, rho_p=a.density,
                               dt=a.dt, end=a.end, brownian=False, gravity=False)
            icpt.append(r)
            print(f"{case}: d = {d_um:6.3g} um, interception only: eta = {r['eta']:.4g} "
                  f"[{r['eta_lo95']:.4g}, {r['eta_hi95']:.4g}], Happel {r['eta_I']:.3g}; "
                  f"{r['counts']}", flush=True)
        levels.append({"case": str(case), "hs_m": hs, "quality": quality, "runs": runs,
                       "interception": icpt})
    meta = {"n_per_size": a.n, "dt_s": a.dt, "end_s": a.end, "hamaker_J": hamaker,
            "density_kg_m3": a.density, "seed": a.seed, "d_um": a.d,
            "interception_d_um": a.interception, "levels": levels}
    write_levels(meta, a.out)
    return 0


def merge_levels(paths: list[Path], out: Path) -> int:
    """--merge: one table from the <out>_levels.json files of separate --levels runs (the
    same particles and sizes; levels sorted coarse to fine)."""
    try:
        same = ("n_per_size", "dt_s", "end_s", "hamaker_J", "density_kg_m3", "seed", "d_um",
                "interception_d_um")
        meta = merge_level_files(paths, same, "hs_m")
    except ValueError as exc:
        raise SystemExit(str(exc)) from None
    write_levels(meta, out)
    return 0


def write_levels(meta: dict, out_base: Path) -> None:
    """<out>_levels.csv, .json, .md and .png of a convergence study (meta as run_levels)."""
    levels = meta["levels"]
    out = out_base.with_name(out_base.name + "_levels")
    out.parent.mkdir(parents=True, exist_ok=True)
    keys = [k for k in COLUMNS if not k.startswith("eta_no_vdw")]
    with open(with_ext(out, ".csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "hs_m", "cells", "max_non_orth_deg", "max_skewness",
                    "max_aspect_ratio", *keys])
        for lv in levels:
            q = lv["quality"]
            for r in lv["runs"]:
                w.writerow([lv["case"], lv["hs_m"], q["cells"], q["max_non_orth_deg"],
                            q["max_skewness"], q["max_aspect_ratio"], *[r.get(k) for k in keys]])
    with_ext(out, ".json").write_text(json.dumps(meta, indent=1))
    table = levels_table(levels)
    with_ext(out, ".md").write_text(table)
    plot_levels(levels, meta, with_ext(out, ".png"))
    print(table)
    print(f"wrote {with_ext(out, '.csv')}, .json, .md, .png")


def plot_levels(levels: list[dict], meta: dict, path: Path) -> None:
    """eta against d_p, one series per level, with the classical sum; writes a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.6, 4.6))
    r0 = levels[0]["runs"]
    dp = np.array([r["diameter_m"] for r in r0]) * 1e6
    ax.plot(dp, [r["eta_classical"] for r in r0], "k-", label="classical sum")
    ax.plot(dp, [r["eta_0_TE"] for r in r0], "C3--", label="Tufenkji & Elimelech 2004")
    for k, lv in enumerate(levels):
        eta = np.array([r["eta"] for r in lv["runs"]])
        err = np.array([[r["eta"] - r["eta_lo95"], r["eta_hi95"] - r["eta"]]
                        for r in lv["runs"]]).T
        ax.errorbar(dp * 1.04**k, np.maximum(eta, 1e-5), yerr=err, fmt="o", color=f"C{k}",
                    capsize=2, label=f"hs = {lv['hs_m'] * 1e6:.2f} um "
                    f"({lv['quality']['cells']:,} tets)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"particle diameter $d_p$ [$\mu$m]")
    ax.set_ylabel(r"single-collector efficiency $\eta$")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(f"Happel cell, mesh convergence, {meta['n_per_size']} particles per point, "
                 f"dt = {meta['dt_s']} s", fontsize=8)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", type=Path, default=Path("foam_cases/collector"))
    ap.add_argument("--n", type=int, default=2000, help="particles per size")
    ap.add_argument("--d", type=float, nargs="+", default=D_DEFAULT_UM,
                    help="particle diameters [um]")
    ap.add_argument("--density", type=float, default=1050.0, help="particle density [kg/m^3]")
    ap.add_argument("--dt", type=float, default=0.1, help="particle time step [s]")
    ap.add_argument("--end", type=float, default=600.0, help="end time [s]")
    ap.add_argument("--hamaker", type=float, default=1e-20, help="Hamaker constant [J]")
    ap.add_argument("--no-vdw", action="store_true",
                    help="skip the runs without surface forces (only the van der Waals ones)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("bench_out/collector"),
                    help="output path without suffix (.csv, .json, .png)")
    ap.add_argument("--levels", type=Path, nargs="+", default=None, metavar="CASE",
                    help="mesh convergence: solved collector cells at several mesh sizes")
    ap.add_argument("--interception", type=float, nargs="*", default=[1.0], metavar="D_UM",
                    help="with --levels: sizes [um] also run without Brownian force, gravity "
                    "and surface forces (interception alone: the mesh's spurious part)")
    ap.add_argument("--merge", type=Path, nargs="+", default=None, metavar="JSON",
                    help="build the --levels table from the <out>_levels.json files of "
                    "separate --levels runs (written to <out>_levels.*)")
    a = ap.parse_args(argv)
    if a.n < 1 or a.dt <= 0 or a.end <= 0 or a.hamaker <= 0:
        ap.error("--n, --dt, --end and --hamaker must be positive")
    if a.merge:
        return merge_levels(a.merge, a.out)
    if a.levels:
        return run_levels(a)
    lc = load_case(a.case)
    geo = cell_geometry(a.case, lc)
    rows = []
    for d_um in a.d:
        t0 = time.perf_counter()
        r = efficiency_run(a.case, lc, d_um * 1e-6, a.n, seed=a.seed, rho_p=a.density,
                           dt=a.dt, end=a.end, hamaker=a.hamaker)
        r["eta_no_vdw"] = r["eta_no_vdw_lo95"] = r["eta_no_vdw_hi95"] = None
        if not a.no_vdw:
            r0 = efficiency_run(a.case, lc, d_um * 1e-6, a.n, seed=a.seed, rho_p=a.density,
                                dt=a.dt, end=a.end, hamaker=0.0)
            r["eta_no_vdw"], r["eta_no_vdw_lo95"], r["eta_no_vdw_hi95"] = (
                r0["eta"], r0["eta_lo95"], r0["eta_hi95"])
            r["counts_no_vdw"] = r0["counts"]
        r["wall_s"] = time.perf_counter() - t0
        c = r["counts"]
        r["escaped"] = sum(v for k, v in c.items() if k.startswith("escaped"))
        r["active"] = c["active"]
        rows.append(r)
        nv = "-" if r["eta_no_vdw"] is None else f"{r['eta_no_vdw']:.4g}"
        print(f"d = {d_um:6.3g} um: eta = {r['eta']:.4g} [{r['eta_lo95']:.4g}, "
              f"{r['eta_hi95']:.4g}] (no vdW {nv}), classical {r['eta_classical']:.4g}, "
              f"TE {r['eta_0_TE']:.4g}; {c}, {r['wall_s']:.1f} s", flush=True)
    args_for_plot = argparse.Namespace(density=a.density, rho_f=998.2, mu=998.2 * 1.0034e-6,
                                       temperature=293.15, hamaker=a.hamaker)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    with open(with_ext(a.out, ".csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([r.get(k) for k in COLUMNS])
    meta = {"case": str(a.case), "n_per_size": a.n, "dt_s": a.dt, "end_s": a.end,
            "hamaker_J": a.hamaker, "density_kg_m3": a.density,
            "definition": "eta = I / (pi a_c^2 U C0) = (N_dep/N_inj) Q_in / (pi a_c^2 U)",
            "a_c_m": geo.a_c, "U_m_s": geo.U, "porosity": geo.porosity, "Q_in_m3_s": geo.q_in,
            "rows": rows}
    with_ext(a.out, ".json").write_text(json.dumps(meta, indent=1))
    title = (f"Happel cell f = {geo.porosity}, d_c = {2e3 * geo.a_c:.2g} mm, U = {geo.U:.2g} "
             f"m/s, {a.n} particles per point, dt = {a.dt} s ({a.case})")
    plot(rows, geo, args_for_plot, with_ext(a.out, ".png"), title)
    print(f"{'d [um]':>7} {'Pe':>9} {'eta':>8} {'lo95':>8} {'hi95':>8} {'no vdW':>8} "
          f"{'classic':>8} {'eta_D':>8} {'eta_I':>8} {'eta_G':>8} {'TE':>8}")
    for r in rows:
        nv = "-" if r["eta_no_vdw"] is None else f"{r['eta_no_vdw']:.4g}"
        print(f"{r['diameter_m'] * 1e6:7.3g} {r['N_Pe']:9.3g} {r['eta']:8.4g} "
              f"{r['eta_lo95']:8.4g} {r['eta_hi95']:8.4g} {nv:>8} {r['eta_classical']:8.4g} "
              f"{r['eta_D_levich']:8.4g} {r['eta_I']:8.4g} {r['eta_G']:8.4g} "
              f"{r['eta_0_TE']:8.4g}")
    print(f"wrote {with_ext(a.out, '.csv')}, .json, .png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
