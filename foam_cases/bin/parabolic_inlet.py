#!/usr/bin/env python3
"""Write the fully developed (Hagen-Poiseuille) velocity profile of a circular inlet.

    u(r) = 2 U_mean (1 - r^2 / R^2) n_in,   r = distance of the face centre from the axis

evaluated at the face centres of the patch (from ``postProcess -func writeCellCentres``:
the ``value`` of the patch in ``<time>/C``) and written as an OpenFOAM dictionary
fragment ``value nonuniform List<vector> N (...);`` that the case's ``0/U`` includes
(``#includeIfPresent``) in the patch's fixedValue condition.  Faces whose centre lies
beyond R (none on a gmsh wall, whose facets lie inside the circle) get u = 0.

Used by the Allrun scripts of the bundled cases (``-inlet parabolic``); needs numpy and
foamlib (the cfpd_foam virtual environment has both).  SI units.

    parabolic_inlet.py --C 0/C --patch inlet --mean 1e-3 --radius 5e-4 \
        --centre 0 0 0 --direction 1 0 0 --out constant/polyMesh/inletProfile
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--C", required=True, help="volVectorField of cell centres (writeCellCentres)")
    ap.add_argument("--patch", required=True)
    ap.add_argument("--mean", type=float, required=True, help="mean speed U_mean [m/s]")
    ap.add_argument("--radius", type=float, required=True, help="pipe radius R [m]")
    ap.add_argument("--centre", type=float, nargs=3, required=True,
                    help="a point on the pipe axis in the inlet plane [m]")
    ap.add_argument("--direction", type=float, nargs=3, required=True,
                    help="flow direction into the domain (normalised here)")
    ap.add_argument("--out", required=True, help="file to write (dictionary fragment)")
    args = ap.parse_args(argv)
    try:
        import numpy as np
        from foamlib import FoamFieldFile
    except ImportError as exc:
        print(f"parabolic_inlet.py: needs numpy and foamlib ({exc}); run it with the "
              "cfpd_foam virtual environment's python (set PYTHON=.venv/bin/python)",
              file=sys.stderr)
        return 2
    if args.mean <= 0 or args.radius <= 0:
        print("parabolic_inlet.py: --mean and --radius must be > 0", file=sys.stderr)
        return 2
    path = Path(args.C)
    try:
        bf = FoamFieldFile(path).boundary_field
        xc = np.asarray(bf[args.patch]["value"], dtype=float).reshape(-1, 3)
    except (OSError, KeyError) as exc:
        print(f"parabolic_inlet.py: cannot read the face centres of patch '{args.patch}' "
              f"from {path}: {exc!r} (run postProcess -func writeCellCentres first)",
              file=sys.stderr)
        return 2
    n = np.asarray(args.direction, dtype=float)
    n /= np.linalg.norm(n)
    d = xc - np.asarray(args.centre, dtype=float)
    r2 = np.sum(d * d, axis=1) - (d @ n) ** 2
    u = 2.0 * args.mean * np.clip(1.0 - r2 / args.radius**2, 0.0, None)
    vel = u[:, None] * n[None, :]
    lines = [
        "// Written by foam_cases/bin/parabolic_inlet.py: Hagen-Poiseuille profile",
        f"// u = 2 U_mean (1 - r^2/R^2), U_mean = {args.mean:.10g} m/s, R = {args.radius:.10g} m,",
        f"// at the {len(u)} face centres of patch {args.patch}; max {u.max():.6g} m/s",
        f"value nonuniform List<vector> {len(u)}",
        "(",
        *(f"({a:.12g} {b:.12g} {c:.12g})" for a, b, c in vel),
        ");",
        "",
    ]
    Path(args.out).write_text("\n".join(lines))
    print(f"parabolic_inlet.py: {len(u)} faces of {args.patch}, u_max {u.max():.6g} m/s, "
          f"face-mean {u.mean():.6g} m/s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
