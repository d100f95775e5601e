"""Command line: ``python -m cfpd_foam.track CASE [options]``.

Reads the solved case (U and grad(U), latest time by default), the settings in
``CASE/constant/trackProperties`` (all optional; command-line options override them),
injects the particles, moves them through the frozen flow and writes, under
``CASE/postProcessing/cfpd/<run>/``:

- ``tracks.vtp``: one PolyLine per particle (point data time, velocity, speed; cell data
  id, fate, patch) — open it in ParaView;
- ``positions/positions_NNNN.vtp`` + ``positions.pvd``: the particles at every output
  time, for animation;
- ``trajectories.h5``: tracks, per-particle results and the final state (restartable);
- ``summary.json``: counts per fate and patch (injected = active + deposited + escaped),
  transit times, injection report, particle diagnostics (tau_p, Re_p, St), timings.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from . import config as cfgmod
from .foam import FoamCaseError, load_case
from .inject import InjectionError

log = logging.getLogger("cfpd_foam")

# command-line option -> trackProperties key
_OPTION_KEYS = {
    "model": "model", "integrator": "integrator", "n": "nParticles", "seed": "seed",
    "dt": "deltaT", "end_time": "endTime", "write_interval": "writeInterval",
    "time": "time", "name": "name", "injection": "injection.type",
    "patch": "injection.patch", "diameter": "particle.diameter",
    "density": "particle.density", "temperature": "temperature",
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (``--help`` text includes the trackProperties schema)."""
    p = argparse.ArgumentParser(
        prog="python -m cfpd_foam.track",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=__doc__,
        epilog="Settings (constant/trackProperties entries; defaults in brackets):\n\n"
        + cfgmod.format_schema(),
    )
    p.add_argument("case", type=Path, help="the solved OpenFOAM case directory")
    p.add_argument("--model", choices=cfgmod.MODELS, help="particle model")
    p.add_argument("--integrator", choices=cfgmod.INTEGRATORS, help="time integrator")
    p.add_argument("-n", "--n", type=int, metavar="N", help="number of particles")
    p.add_argument("--seed", type=int, help="random seed")
    p.add_argument("--dt", type=str, metavar="S", help="time step deltaT [s]")
    p.add_argument("--end-time", type=str, metavar="S", help="endTime [s]")
    p.add_argument("--write-interval", type=str, metavar="S", help="writeInterval [s]")
    p.add_argument("--time", type=str, help="flow time to read (default latest)")
    p.add_argument("--injection", choices=cfgmod.INJECTION_TYPES, help="injection type")
    p.add_argument("--patch", help="injection patch (injection type patch)")
    p.add_argument("--diameter", type=str, metavar="M", help="particle diameter [m]")
    p.add_argument("--density", type=str, metavar="KG_M3", help="particle density [kg/m^3]")
    p.add_argument("--temperature", type=str, metavar="K", help="temperature [K]")
    p.add_argument("--name", help="run name (default run_NNN, the next free number)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing named run")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any entry, e.g. --set injection.min='(0 0 0)'")
    p.add_argument("--threads", type=int, help="number of threads (default: all cores)")
    p.add_argument("--no-cache", action="store_true", help="do not read/write .cfpd_cache/")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    return p


def overrides_from_args(args: argparse.Namespace) -> dict:
    """Dotted-key overrides from the parsed options."""
    out = {}
    for opt, key in _OPTION_KEYS.items():
        val = getattr(args, opt, None)
        if val is not None:
            out[key] = str(val) if not isinstance(val, str) else val
    for item in args.set:
        if "=" not in item:
            raise cfgmod.ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. deltaT=1e-4")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def run_case(case: Path, overrides: dict | None = None, overwrite: bool = False,
             threads: int | None = None, use_cache: bool = True, progress_bar: bool = False
             ) -> tuple[Path, dict]:
    """Run one tracking job and write its outputs.

    Returns:
        (run directory, summary dict).
    """
    from .io.hdf5 import write_hdf5
    from .io.rundir import new_run_dir
    from .io.summary import summarize, write_summary
    from .io.trajectory import mark_fates, new_trajectory, record, track_selection
    from .io.vtk import write_positions_series, write_tracks
    from .simulate import prepare, run, start_kernels

    timings = {}
    from .foam.case import check_case_dir

    t0 = time.perf_counter()
    check_case_dir(Path(case))
    cfg = cfgmod.load_config(case, overrides)
    for note in cfg.notes:
        log.info("%s", note)
    loaded = load_case(case, cfg.time, use_cache=use_cache)
    timings["read_case_s"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    job = prepare(cfg, loaded)
    timings["inject_s"] = time.perf_counter() - t1
    p = job.particles
    inj = job.injection.report()
    log.info("case %s at time %s (%s): %d tets, %d patches; %d particles injected (%s)",
             case, loaded.time, loaded.dimension, loaded.mesh.n_tets,
             len(loaded.mesh.patch_names), p.n, inj)
    if job.injection.rejected_positions.shape[0]:
        log.warning("%d requested positions were not injected (%d outside the mesh, %d closer "
                    "than the radius to a wall); they are listed in rejected_positions.csv",
                    job.injection.rejected_positions.shape[0], job.injection.rejected_outside,
                    job.injection.rejected_near_wall)
    run_dir = new_run_dir(case, cfg.name, overwrite=overwrite)
    n_out = int(np.ceil((cfg.end_time - cfg.injection.time) / cfg.write_interval - 1e-9)) + 2
    traj = new_trajectory(p.n, n_out, index=track_selection(p.n, cfg.output.max_track_particles))

    def on_output(k, t, particles):
        mark_fates(traj, particles)
        record(traj, k, t, particles)

    bar = None
    if progress_bar:
        try:
            from tqdm import tqdm
            bar = tqdm(total=100, unit="%", desc="tracking", leave=False)
        except ImportError:
            bar = None

    def progress(f):
        if bar is not None:
            bar.n = int(100 * f)
            bar.refresh()

    t_k = time.perf_counter()
    start_kernels(job, threads)
    timings["kernels_s"] = time.perf_counter() - t_k
    t2 = time.perf_counter()
    t_end = run(job, on_output, progress, threads)
    timings["tracking_s"] = time.perf_counter() - t2
    if bar is not None:
        bar.close()
    extra = {
        "case": str(loaded.path), "flow_time": loaded.time, "run": run_dir.name,
        "end_time_s": t_end, "n_tets": loaded.mesh.n_tets, "dimension": loaded.dimension,
        "patches": dict(zip(loaded.mesh.patch_names, loaded.mesh.patch_types, strict=True)),
        "injection": inj, "particles": job.diagnostics,
        "engine": {"driver": job.setup.driver, "force_terms": list(job.setup.terms),
                   **job.setup.counters()},
        "timings": timings, "settings": cfgmod.config_as_dict(cfg),
    }
    summary = summarize(p, loaded.mesh.patch_names, extra)
    t3 = time.perf_counter()
    if cfg.output.tracks:
        write_tracks(run_dir / "tracks.vtp", traj, p, loaded.mesh.patch_names)
    if cfg.output.positions:
        write_positions_series(run_dir, traj, p)
    if cfg.output.hdf5:
        write_hdf5(run_dir / "trajectories.h5", traj, p, {"summary": summary},
                   loaded.mesh.patch_names)
    if job.injection.rejected_positions.shape[0]:
        np.savetxt(run_dir / "rejected_positions.csv", job.injection.rejected_positions,
                   delimiter=",", header="x,y,z", comments="")
    timings["write_s"] = time.perf_counter() - t3
    summary["timings"] = timings
    write_summary(run_dir / "summary.json", summary)
    return run_dir, summary


def format_diagnostics(d: dict) -> str:
    """One line per particle diagnostic at injection (tau_p, dt/tau_p, Re_p, St)."""
    if "tau_p_s" not in d:
        return f"particles: {d.get('model', '?')} (massless: no tau_p, Re_p or St)"
    lines = [
        f"particles: {d['model']}; tau_p {d['tau_p_s']['min']:.3g}..{d['tau_p_s']['max']:.3g} s,"
        f" dt/tau_p {d['dt_over_tau_p']['min']:.3g}..{d['dt_over_tau_p']['max']:.3g}",
        f"  Re_p median {d['Re_p']['median']:.3g}, max {d['Re_p']['max']:.3g};"
        f" Stokes median {d['Stokes']['median']:.3g}, max {d['Stokes']['max']:.3g};"
        f" terminal slip max {d['terminal_slip_m_s']['max']:.3g} m/s",
    ]
    if d.get("diffusivity_m2_s"):
        lines.append(f"  Brownian diffusivity (median) {d['diffusivity_m2_s']:.3g} m^2/s")
    for w in d.get("warnings", []):
        lines.append(f"  WARNING: {w}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code (0 ok, 2 user error)."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s")
    from .io.summary import format_summary

    try:
        run_dir, summary = run_case(args.case, overrides_from_args(args), args.overwrite,
                                    args.threads, not args.no_cache,
                                    progress_bar=not args.no_progress and sys.stderr.isatty())
    except (FoamCaseError, cfgmod.ConfigError, InjectionError, FileExistsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(format_summary(summary))
    print(format_diagnostics(summary.get("particles", {})))
    print(f"output: {run_dir}")
    if not args.quiet:
        print(json.dumps(summary.get("timings", {}), indent=None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
