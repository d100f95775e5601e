"""``python -m cfpd_foam report RUN_DIR``: (re)write the report of a finished run.

Writes into RUN_DIR: report.md, capture_efficiency.png, residence_time.png,
deposition.vtp (wall faces with deposited count and flux), deposition_axial.csv and .png
(deposition against the flow axis), tracks.png and deposition_map.png (off-screen
pictures).  Exit codes: 0 written, 2 usage error (bad option, not a finished run folder),
1 failure (a file could not be read or written).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from ..io.deposition import parse_axis
from ..io.run_reader import RunReadError


def build_parser(prog: str = "python -m cfpd_foam report") -> argparse.ArgumentParser:
    """The argument parser of the report command."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path, help="a finished run: CASE/postProcessing/cfpd/<run>")
    p.add_argument("--axis", metavar="AXIS",
                   help="axial direction for deposition_axial.csv: x, y, z or 'ax ay az' "
                   "(default: from the inflow to the outflow patches)")
    p.add_argument("--bins", type=int, default=40, metavar="N",
                   help="number of axial bins (default 40)")
    p.add_argument("--no-render", action="store_true",
                   help="no pyvista pictures (tracks.png, deposition_map.png)")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    return p


def main(argv: list[str] | None = None, prog: str = "python -m cfpd_foam report") -> int:
    """Entry point; returns the exit code (0 ok, 2 usage error, 1 failure)."""
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        axis = parse_axis(args.axis) if args.axis is not None else None
    except ValueError as exc:
        parser.error(f"--axis: {exc}")
    if args.bins < 1:
        parser.error(f"--bins {args.bins}: expected a positive number of bins")
    from .run_report import write_report

    try:
        rep = write_report(args.run_dir, axis=axis, bins=args.bins, render=not args.no_render)
    except RunReadError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:
        print(f"error: the report of {args.run_dir} failed: {exc}", file=sys.stderr)
        return 1
    for note in rep.notes:
        print(f"note: {note}", file=sys.stderr)
    print(f"report: {rep.path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
