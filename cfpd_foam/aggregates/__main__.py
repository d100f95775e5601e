"""``python -m cfpd_foam.aggregates CASE``: track rigid aggregates through a solved case.

Exit codes as the tracker's: 0 done, 2 a usage or settings error (one line ``error:``),
1 a failure (a file could not be read or written).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path


def _kv(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected key=value, got {text!r}")
    k, v = text.split("=", 1)
    return k.strip(), v.strip()


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit code."""
    p = argparse.ArgumentParser(
        prog="python -m cfpd_foam.aggregates",
        description="Track rigid aggregates of spheres (dimers, chains, fractals or a file "
                    "of members) through a solved OpenFOAM case. Shapes: "
                    "constant/aggregateProperties (or --shape key=value); everything else: "
                    "constant/trackProperties (or --set key=value). Writes "
                    "postProcessing/cfpd_aggregates/<run>/.")
    p.add_argument("case", type=Path)
    p.add_argument("--n", type=int, help="number of aggregates (nParticles)")
    p.add_argument("--dt", type=float, help="time step deltaT [s]")
    p.add_argument("--end-time", type=float, help="endTime [s]")
    p.add_argument("--model", choices=("inertial", "brownian"),
                   help="inertial: deterministic; brownian: with Brownian motion")
    p.add_argument("--name", help="run folder name (default run_001, run_002, ...)")
    p.add_argument("--set", action="append", type=_kv, default=[], metavar="KEY=VALUE",
                   help="a trackProperties entry, e.g. injection.type=box")
    p.add_argument("--shape", action="append", type=_kv, default=[], metavar="KEY=VALUE",
                   help="an aggregateProperties entry, e.g. type=fractal, members=20")
    args = p.parse_args(argv)
    from ..foam.case import FoamCaseError
    from ..inject import InjectionError
    from ..settings_types import ConfigError
    from .run import new_folder, prepare, run_job

    over = dict(args.set)
    for key, val in (("nParticles", args.n), ("deltaT", args.dt), ("endTime", args.end_time),
                     ("model", args.model)):
        if val is not None:
            over[key] = str(val)
    try:
        from ..config import apply_overrides

        # values read with OpenFOAM syntax, as --set's (numbers, words, nested lists)
        shape, _given = apply_overrides({}, dict(args.shape))
        job = prepare(args.case, over, shape)
        folder = new_folder(args.case, args.name)
        summary = run_job(job, folder)
    except (ConfigError, FoamCaseError, InjectionError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    a = summary["aggregates"]
    print(f"{folder}: {a['injected']} aggregates: {a['active']} active, {a['deposited']} "
          f"deposited, {a['escaped']} escaped, {a['invalid']} invalid "
          f"({summary['timing']['aggregate_steps_per_s']:.3g} aggregate-steps/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
