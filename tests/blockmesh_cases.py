"""Small blockMesh cases written from Python and solved with OpenFOAM (tests only).

``periodic_channel``: a plane channel, cyclic (translational) in x and z, no-slip walls
at y = 0 and y = h, driven by OpenFOAM's ``meanVelocityForce`` (mean velocity Ubar), solved
laminar with simpleFoam: plane Poiseuille flow u(y) = 6 Ubar (y/h)(1 - y/h).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np

BASHRC = Path("/usr/share/openfoam/etc/bashrc")

HEADER = """FoamFile
{{
    version     2.0;
    format      ascii;
    class       {cls};
    object      {obj};
}}
"""

CONTROL = """application simpleFoam;
startFrom startTime; startTime 0; stopAt endTime; endTime {end}; deltaT 1;
writeControl timeStep; writeInterval {end}; purgeWrite 0; writeFormat ascii;
writePrecision 10; writeCompression off; timeFormat general; timePrecision 6;
runTimeModifiable false;
"""

SCHEMES = """ddtSchemes { default steadyState; }
gradSchemes { default Gauss linear; }
divSchemes { default none; div(phi,U) bounded Gauss linear;
             div((nuEff*dev2(T(grad(U))))) Gauss linear; }
laplacianSchemes { default Gauss linear corrected; }
interpolationSchemes { default linear; }
snGradSchemes { default corrected; }
"""

SOLUTION = """solvers
{
    p { solver GAMG; smoother GaussSeidel; tolerance 1e-10; relTol 0.01; }
    U { solver smoothSolver; smoother symGaussSeidel; tolerance 1e-11; relTol 0.01; }
}
SIMPLE
{
    nNonOrthogonalCorrectors 0; pRefCell 0; pRefValue 0; consistent yes;
    residualControl { p 1e-8; U 1e-9; }
}
relaxationFactors { equations { U 0.9; } fields { p 1; } }
"""


def _write(case: Path, rel: str, cls: str, body: str) -> None:
    p = case / rel
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(HEADER.format(cls=cls, obj=p.name) + body)


def solve(case: Path, end: int) -> Path:
    """blockMesh, simpleFoam (``end`` iterations at most), grad(U); the case."""
    _write(case, "system/controlDict", "dictionary", CONTROL.format(end=end))
    _write(case, "system/fvSchemes", "dictionary", SCHEMES)
    _write(case, "system/fvSolution", "dictionary", SOLUTION)
    _write(case, "constant/turbulenceProperties", "dictionary", "simulationType laminar;\n")
    script = (f"source {BASHRC} >/dev/null 2>&1; set -e; blockMesh > log.blockMesh 2>&1; "
              "simpleFoam > log.simpleFoam 2>&1; "
              "postProcess -func 'grad(U)' -latestTime > log.grad 2>&1")
    res = subprocess.run(["bash", "-c", script], cwd=case, capture_output=True, text=True)
    if res.returncode != 0:
        logs = "".join(f"\n--- {p.name}\n{p.read_text()[-2000:]}" for p in case.glob("log.*"))
        raise RuntimeError(f"solving {case} failed:{logs}")
    return case


def periodic_channel(case: Path, L: float = 0.1, h: float = 0.02, w: float = 0.01,
                     cells: tuple[int, int, int] = (10, 10, 2), Ubar: float = 0.01,
                     nu: float = 1e-4, end: int = 2000) -> Path:
    """Write and solve the periodic channel (module docstring) in ``case``.

    x in [0, L] (cyclic pair ``left``/``right``), y in [0, h] (walls ``bottom``/``top``),
    z in [0, w] (cyclic pair ``front``/``back``); ``cells`` hexahedra; Ubar [m/s] the
    mean velocity along x, nu [m^2/s] the viscosity.
    """
    nx, ny, nz = cells
    _write(case, "system/blockMeshDict", "dictionary", f"""scale 1;
vertices ((0 0 0) ({L} 0 0) ({L} {h} 0) (0 {h} 0)
          (0 0 {w}) ({L} 0 {w}) ({L} {h} {w}) (0 {h} {w}));
blocks (hex (0 1 2 3 4 5 6 7) ({nx} {ny} {nz}) simpleGrading (1 1 1));
boundary
(
    left   {{ type cyclic; neighbourPatch right; faces ((0 4 7 3)); }}
    right  {{ type cyclic; neighbourPatch left;  faces ((1 2 6 5)); }}
    bottom {{ type wall; faces ((0 1 5 4)); }}
    top    {{ type wall; faces ((3 7 6 2)); }}
    front  {{ type cyclic; neighbourPatch back;  faces ((0 3 2 1)); }}
    back   {{ type cyclic; neighbourPatch front; faces ((4 5 6 7)); }}
);
""")
    _write(case, "constant/transportProperties", "dictionary",
           f"transportModel Newtonian;\nnu {nu};\n")
    _write(case, "system/fvOptions", "dictionary", f"""momentumSource
{{
    type meanVelocityForce; selectionMode all; fields (U); Ubar ({Ubar} 0 0);
}}
""")
    _write(case, "0/U", "volVectorField", f"""dimensions [0 1 -1 0 0 0 0];
internalField uniform ({Ubar} 0 0);
boundaryField
{{
    #includeEtc "caseDicts/setConstraintTypes"
    "(bottom|top)" {{ type noSlip; }}
}}
""")
    _write(case, "0/p", "volScalarField", """dimensions [0 2 -2 0 0 0 0];
internalField uniform 0;
boundaryField
{
    #includeEtc "caseDicts/setConstraintTypes"
    "(bottom|top)" { type zeroGradient; }
}
""")
    return solve(case, end)


def wedge_pipe(case: Path, R: float = 1e-3, L: float = 2e-3, wedge_deg: float = 5.0,
               cells: tuple[int, int] = (20, 4), Ubar: float = 0.01, omega: float = 0.0,
               nu: float = 1.5e-5, end: int = 3000) -> Path:
    """Write and solve an axisymmetric wedge of a periodic pipe in ``case``.

    Axis x, radius R [m], length L [m] (cyclic pair ``inlet``/``outlet``), a wedge of
    ``wedge_deg`` degrees symmetric about the x-y plane, one cell thick (patches ``front``
    and ``back`` of type wedge, the collapsed ``axis`` an empty patch without faces);
    ``cells`` = (radial, axial) divisions, prisms at the axis.  ``meanVelocityForce`` drives
    the mean axial speed Ubar [m/s]; the wall (``walls``) turns about x at ``omega``
    [rad/s] (rotatingWallVelocity).  The steady laminar solution (simpleFoam) is the exact
    Navier-Stokes one: u_x = 2 Ubar (1 - r^2/R^2) and a rigid swirl u_phi = omega r.
    """
    nr, nx = cells
    h = 0.5 * np.deg2rad(wedge_deg)
    yc, zs = float(R * np.cos(h)), float(R * np.sin(h))
    _write(case, "system/blockMeshDict", "dictionary", f"""scale 1;
vertices ((0 0 0) ({L} 0 0) ({L} {yc!r} {-zs!r}) (0 {yc!r} {-zs!r})
          ({L} {yc!r} {zs!r}) (0 {yc!r} {zs!r}));
blocks (hex (0 1 2 3 0 1 4 5) ({nx} {nr} 1) simpleGrading (1 1 1));
edges (arc 3 5 (0 {R} 0) arc 2 4 ({L} {R} 0));
boundary
(
    inlet  {{ type cyclic; neighbourPatch outlet; faces ((0 0 5 3)); }}
    outlet {{ type cyclic; neighbourPatch inlet;  faces ((1 2 4 1)); }}
    walls  {{ type wall; faces ((3 5 4 2)); }}
    front  {{ type wedge; faces ((0 1 4 5)); }}
    back   {{ type wedge; faces ((0 3 2 1)); }}
    axis   {{ type empty; faces ((0 1 1 0)); }}
);
""")
    _write(case, "constant/transportProperties", "dictionary",
           f"transportModel Newtonian;\nnu {nu};\n")
    _write(case, "system/fvOptions", "dictionary", f"""momentumSource
{{
    type meanVelocityForce; selectionMode all; fields (U); Ubar ({Ubar} 0 0);
}}
""")
    _write(case, "0/U", "volVectorField", f"""dimensions [0 1 -1 0 0 0 0];
internalField uniform ({Ubar} 0 0);
boundaryField
{{
    #includeEtc "caseDicts/setConstraintTypes"
    walls {{ type rotatingWallVelocity; origin (0 0 0); axis (1 0 0); omega {omega};
             value uniform (0 0 0); }}
}}
""")
    _write(case, "0/p", "volScalarField", """dimensions [0 2 -2 0 0 0 0];
internalField uniform 0;
boundaryField
{
    #includeEtc "caseDicts/setConstraintTypes"
    walls { type zeroGradient; }
}
""")
    return solve(case, end)
