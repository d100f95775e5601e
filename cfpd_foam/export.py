"""``python -m cfpd_foam export RUN_DIR``: a finished run's particles (and tracks) as CSV.

Writes RUN_DIR/particles.csv (or --output): one row per injected particle with its fate,
the patch of the fate, its final position and velocity (the fate point for a particle
that deposited or escaped), size, density, injection and fate times.  --tracks also writes
tracks.csv: one row per recorded track point (id, time, position).  Exit codes: 0 written,
2 usage error (bad option, not a finished run folder), 1 failure (a file could not be read
or written).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .io.run_reader import (
    ParticleTable,
    RunReadError,
    TrackLines,
    check_run_dir,
    read_particles,
    read_tracks,
)
from .particles import FATE_NAMES

FORMATS = ("csv",)

PARTICLE_COLUMNS = ("id", "fate", "patch", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s",
                    "diameter_m", "density_kg_m3", "t_inject_s", "t_fate_s", "residence_s")


def _col(x: np.ndarray) -> np.ndarray:
    """Floats as text with 17 significant digits (exact round trip); NaN as empty."""
    x = np.asarray(x, dtype=np.float64)
    out = np.char.mod("%.17g", x).astype(object)
    out[~np.isfinite(x)] = ""
    return out


def write_particles_csv(path: str | Path, table: ParticleTable) -> Path:
    """Write one CSV row per particle (columns ``PARTICLE_COLUMNS``; fate and patch by name,
    patch empty while active, t_fate and residence_s empty while active)."""
    path = Path(path)
    names = np.array(list(table.patch_names) + [""], dtype=object)
    fate = np.array([FATE_NAMES[int(f)] for f in range(3)], dtype=object)[table.fate]
    cols = [table.id.astype(str).astype(object), fate, names[table.patch],
            *(_col(table.r[:, k]) for k in range(3)), *(_col(table.v[:, k]) for k in range(3)),
            _col(2.0 * table.a), _col(table.rho), _col(table.t_inject), _col(table.t_fate),
            _col(table.t_fate - table.t_inject)]
    rows = [",".join(r) for r in zip(*cols, strict=True)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(",".join(PARTICLE_COLUMNS) + "\n" + "".join(r + "\n" for r in rows))
    return path


def write_tracks_csv(path: str | Path, tracks: TrackLines) -> Path:
    """Write one CSV row per track point: ``id, time_s, x_m, y_m, z_m`` (a track's points
    in time order, its last point the fate point if it has one)."""
    path = Path(path)
    ids = np.repeat(tracks.ids, tracks.counts).astype(str).astype(object)
    cols = [ids, _col(tracks.times), *(_col(tracks.points[:, k]) for k in range(3))]
    rows = [",".join(r) for r in zip(*cols, strict=True)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("id,time_s,x_m,y_m,z_m\n" + "".join(r + "\n" for r in rows))
    return path


def build_parser(prog: str = "python -m cfpd_foam export") -> argparse.ArgumentParser:
    """The argument parser of the export command."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path, help="a finished run: CASE/postProcessing/cfpd/<run>")
    p.add_argument("--format", choices=FORMATS, default="csv", help="output format (csv)")
    p.add_argument("-o", "--output", type=Path, metavar="FILE",
                   help="particle file to write (default RUN_DIR/particles.csv)")
    p.add_argument("--tracks", action="store_true",
                   help="also write the recorded tracks (RUN_DIR/tracks.csv, or beside "
                   "--output as <name>_tracks.csv)")
    return p


def main(argv: list[str] | None = None, prog: str = "python -m cfpd_foam export") -> int:
    """Entry point; returns the exit code (0 ok, 2 usage error, 1 failure)."""
    args = build_parser(prog).parse_args(argv)
    try:
        run = check_run_dir(args.run_dir)
        table = read_particles(run)
        if table is None:
            raise RunReadError(f"{run}: no trajectories.h5 (the run had output.hdf5 false), "
                               "so there are no per-particle results to export. Run the case "
                               "again with output.hdf5 true.")
        tracks = read_tracks(run) if args.tracks else None
    except RunReadError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = args.output or run / "particles.csv"
    try:
        written = [write_particles_csv(out, table)]
        if tracks is not None:
            tpath = (run / "tracks.csv" if args.output is None
                     else out.with_name(out.stem + "_tracks.csv"))
            written.append(write_tracks_csv(tpath, tracks))
    except OSError as exc:
        print(f"error: cannot write {out}: {exc}", file=sys.stderr)
        return 1
    for w in written:
        print(f"written: {w}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
