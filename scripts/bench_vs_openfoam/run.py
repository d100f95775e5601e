#!/usr/bin/env python3
"""Side-by-side benchmark: cfpd_foam vs OpenFOAM v1912 ``uncoupledKinematicParcelFoam``.

Both move the same point particles (one positions file) through the same converged,
frozen pipe flow on the same tetrahedral mesh (foam_cases/pipe geometry, ~1.5e5 tets):
sphere drag + gravity, rebounding walls, fixed deltaT, 200 steps, output only at the end.

    /work/main/.venv/bin/python scripts/bench_vs_openfoam/run.py            # full (~20 min)
    /work/main/.venv/bin/python scripts/bench_vs_openfoam/run.py --quick    # smoke (~4 min)

Everything generated goes to scripts/work/bench_vs_openfoam/ (git-ignored); the results
go to scripts/work/bench_vs_openfoam.json (+ .md), and are copied to this folder as
results.json / results.md. See README.md for what is measured and how.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SCRIPTS_WORK = REPO / "scripts" / "work"
MARKER = ".bench_vs_openfoam_work"          # only directories carrying it are ever wiped

# --------------------------------------------------------------------------- parameters
R, L = 0.5e-3, 10e-3            # pipe radius and length [m] (foam_cases/pipe/pipe.geo)
H_RES = {"coarse": 1.0e-4, "medium": 6.27e-5, "fine": 3.34e-5}   # foam_cases/pipe/Allrun
U_IN = 1e-3                     # plug inlet speed = mean speed [m/s] (Re_D = 1)
X_INJ = (0.5e-3, 5.5e-3)        # injection slab in x [m]
R_INJ = 0.95                    # r <= R_INJ * R (the faceted wall lies inside the circle)
SEED = 12345
DP, RHOP = 1e-6, 1000.0         # particle diameter [m] and density [kg/m^3]
RHO_F, MU_F = 1000.0, 1e-3      # fluid [kg/m^3], [Pa s]
STEPS = 200
MAXCO = 1.0
WALL = "rebound"
FOAM_BASHRC = os.environ.get("FOAM_BASHRC", "/usr/share/openfoam/etc/bashrc")
SOLVER = "uncoupledKinematicParcelFoam"


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def die(msg: str) -> None:
    print(f"ERROR: {msg}", file=sys.stderr, flush=True)
    sys.exit(1)


def fmt_num(x: float) -> str:
    """1e-3 -> '1e-3' (for names)."""
    return f"{x:.0e}".replace("e-0", "e-").replace("e+0", "e")


def median(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def env_list(name, default, conv=float):
    v = os.environ.get(name)
    return [conv(s) for s in re.split(r"[,\s]+", v.strip()) if s] if v else default


# --------------------------------------------------------------------------- options
def parse_args(argv=None):
    e = os.environ.get
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", default=e("BENCH_QUICK", "0") == "1",
                   help="smoke mode: N = 1e4 only, 1 rep, short sweeps (env BENCH_QUICK=1)")
    p.add_argument("--reps", type=int, default=int(e("BENCH_REPS", "0")) or None,
                   help="repetitions of the headline runs (default 3; quick 1; env BENCH_REPS)")
    p.add_argument("--extra-reps", type=int, default=int(e("BENCH_EXTRA_REPS", "0")) or None,
                   help="repetitions of the Brownian/tracer table (default 3; quick 1)")
    p.add_argument("--ns", default=e("BENCH_NS"), help="headline N list, e.g. 1e4,1e5")
    p.add_argument("--dts", default=e("BENCH_DTS"), help="headline deltaT list (1e-3,1e-2)")
    p.add_argument("--cores", default=e("BENCH_CORES", "1,2"),
                   help="core counts: OpenFOAM mpirun -np / cfpd --threads (1,2)")
    p.add_argument("--stages", default=e("BENCH_STAGES", "all"),
                   help="comma list of flow,cases,cold,openfoam,cfpd,extra,sweep,report "
                        "(all; --quick leaves out cold). report alone re-reads runs.jsonl")
    p.add_argument("--res", default=e("BENCH_RES", "medium"), choices=sorted(H_RES),
                   help="mesh resolution as foam_cases/pipe/Allrun -res (medium ~1.5e5 tets)")
    p.add_argument("--flow-case", default=e("BENCH_FLOW_CASE"),
                   help="use this solved case (constant/polyMesh, latest time with U and "
                        "grad(U)) instead of meshing and solving in the work dir")
    p.add_argument("--mesh", default=e("BENCH_MESH", "tet"), choices=("tet", "hex"),
                   help="tet: the gmsh tetrahedral pipe (default); hex: a blockMesh O-grid "
                        "pipe of hexahedra of about the same cell count (HEX_GRID), which "
                        "cfpd_foam decomposes into 12 tets per cell (work dir, JSON and "
                        "results files get the suffix _hex)")
    p.add_argument("--work", default=e("BENCH_WORK"))
    p.add_argument("--json", default=e("BENCH_JSON"))
    p.add_argument("--no-copy", action="store_true",
                   help="do not copy the results to results.json/results.md in this folder")
    p.add_argument("--no-snapshot", action="store_true",
                   help="run cfpd_foam from the live working tree instead of a snapshot "
                        "copied at the start (the snapshot keeps all runs on the same code)")
    p.add_argument("--no-openfoam", action="store_true", help="skip the OpenFOAM runs")
    p.add_argument("--keep-runs", action="store_true",
                   help="append to the work dir's runs.jsonl instead of starting a new one; "
                        "the report uses the last record of every run (e.g. redo some stages)")
    a = p.parse_args(argv)
    global IDLE_WAIT, RETRIES
    if a.quick:     # a smoke test: wait less for a quiet machine
        IDLE_WAIT = float(e("BENCH_IDLE_WAIT", "10"))
        RETRIES = int(e("BENCH_RETRIES", "1"))
    a.reps = a.reps or (1 if a.quick else 3)
    a.extra_reps = a.extra_reps or (1 if a.quick else 3)
    a.ns = [int(float(s)) for s in a.ns.split(",")] if a.ns else \
        ([10_000] if a.quick else [10_000, 100_000])
    a.dts = [float(s) for s in a.dts.split(",")] if a.dts else [1e-3, 1e-2]
    a.cores = [int(s) for s in a.cores.split(",")]
    a.sweep_ns = [1_000, 10_000] if a.quick else [1_000, 10_000, 100_000, 1_000_000]
    a.sweep_dts = [1e-3, 3e-3, 1e-2, 3e-2]
    a.sweep_dt_n = 10_000 if a.quick else 100_000
    a.extra_ns = [10_000] if a.quick else [10_000, 100_000]
    st = a.stages.split(",")
    a.stages = {"flow", "cases", "cold", "openfoam", "cfpd", "extra", "sweep", "report"} \
        if "all" in st else set(st)
    if a.quick and "all" in st:
        a.stages.discard("cold")          # the cold compile alone takes about a minute
    if a.no_openfoam:
        a.stages.discard("openfoam")
    sfx = "_hex" if a.mesh == "hex" else ""
    a.work = Path(a.work or SCRIPTS_WORK / f"bench_vs_openfoam{sfx}").resolve()
    a.json = Path(a.json or SCRIPTS_WORK / f"bench_vs_openfoam{sfx}.json").resolve()
    a.results = f"results{sfx}"
    return a


# --------------------------------------------------------------------------- processes
_FOAM_ENV = None


def foam_env() -> dict:
    """The environment after sourcing the OpenFOAM bashrc (once)."""
    global _FOAM_ENV
    if _FOAM_ENV is None:
        if not Path(FOAM_BASHRC).is_file():
            die(f"OpenFOAM bashrc not found: {FOAM_BASHRC} (set FOAM_BASHRC)")
        out = subprocess.run(
            ["bash", "-c", f'set +eu; . "{FOAM_BASHRC}" >/dev/null 2>&1; env -0'],
            capture_output=True, check=True).stdout
        env = dict(kv.split("=", 1) for kv in out.decode().split("\0") if "=" in kv)
        if not env.get("WM_PROJECT_DIR"):
            die(f"sourcing {FOAM_BASHRC} did not set up OpenFOAM")
        _FOAM_ENV = env
    return dict(_FOAM_ENV)


def sh(cmd, cwd, env=None, logfile=None, check=True):
    """Run a command (untimed), output to logfile."""
    with open(logfile, "w") if logfile else open(os.devnull, "w") as f:
        rc = subprocess.call(cmd, cwd=cwd, env=env, stdout=f, stderr=subprocess.STDOUT)
    if check and rc != 0:
        tail = Path(logfile).read_text(errors="replace")[-3000:] if logfile else ""
        die(f"{' '.join(map(str, cmd))} failed (rc {rc}) in {cwd}\n{tail}")
    return rc


def parse_time_v(path: Path) -> dict:
    out = {}
    if not path.is_file():
        return out
    txt = path.read_text(errors="replace")
    for key, pat, conv in (("max_rss_MiB", r"Maximum resident set size \(kbytes\): (\d+)",
                            lambda s: int(s) / 1024.0),
                           ("user_s", r"User time \(seconds\): ([\d.]+)", float),
                           ("sys_s", r"System time \(seconds\): ([\d.]+)", float),
                           ("cpu_percent", r"Percent of CPU this job got: (\d+)%", int)):
        m = re.search(pat, txt)
        if m:
            out[key] = conv(m.group(1))
    return out


def _cpu_times():
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return v[3] + v[4], sum(v[:8])          # idle + iowait, total


def idle_fraction(window: float = 0.5) -> float:
    i0, t0 = _cpu_times()
    time.sleep(window)
    i1, t1 = _cpu_times()
    return (i1 - i0) / max(t1 - t0, 1)


IDLE_MIN = float(os.environ.get("BENCH_IDLE_MIN", "0.9"))
IDLE_WAIT = float(os.environ.get("BENCH_IDLE_WAIT", "60"))
MAX_OTHER = float(os.environ.get("BENCH_MAX_OTHER", "0.15"))   # cores used by other jobs
RETRIES = int(os.environ.get("BENCH_RETRIES", "3"))
CLK_TCK = os.sysconf("SC_CLK_TCK")


def wait_idle(cores: int) -> float:
    """The machine is shared: wait (up to BENCH_IDLE_WAIT s) until enough CPUs are idle for
    a run on `cores` cores (idle fraction >= BENCH_IDLE_MIN * cores / ncpu: one free core
    is enough for a serial run); returns the idle fraction measured last."""
    # a job on the other core slows a serial run too (shared cache / memory bandwidth):
    # ask for an idle machine whatever the core count
    need = IDLE_MIN
    t_end = time.perf_counter() + IDLE_WAIT
    idle = idle_fraction()
    waited = False
    while idle < need and time.perf_counter() < t_end:
        if not waited:
            log(f"    waiting for idle CPUs (idle {idle:.0%} < {need:.0%}; other jobs)")
            waited = True
        time.sleep(2.0)
        idle = idle_fraction()
    if idle < need:
        log(f"    machine still busy after {IDLE_WAIT:.0f} s (idle {idle:.0%}); running anyway")
    return idle


def timed(cmd, cwd, env, logfile: Path, wait: bool = True, cores: int = 1) -> dict:
    """Run under GNU time -v; wall time from perf_counter around the process."""
    tfile = logfile.with_suffix(".time")
    full = ["/usr/bin/time", "-v", "-o", str(tfile)] + [str(c) for c in cmd]
    subprocess.run(["sync"])
    idle = wait_idle(cores) if wait else idle_fraction()
    j0 = _cpu_times()
    t0 = time.perf_counter()
    with open(logfile, "w") as f:
        rc = subprocess.call(full, cwd=cwd, env=env, stdout=f, stderr=subprocess.STDOUT)
    wall = time.perf_counter() - t0
    j1 = _cpu_times()
    d = {"wall_s": wall, "rc": rc, "log": str(logfile), "idle_before": idle}
    d.update(parse_time_v(tfile))
    # CPU used by other processes during the run, in cores (busy machine time minus ours)
    busy = ((j1[1] - j0[1]) - (j1[0] - j0[0])) / CLK_TCK
    d["other_cores"] = max(0.0, (busy - d.get("user_s", 0) - d.get("sys_s", 0)) / wall)
    return d


def timed_clean(cmd, cwd, env, logfile: Path, cores: int, retry: bool = True,
                reset=None) -> dict:
    """timed() again (up to BENCH_RETRIES times) while other jobs used more than
    BENCH_MAX_OTHER cores during the run; keeps the last attempt, flags it if still busy.
    reset() runs before every attempt (the cold run empties its caches again: a retry
    must not find the kernels the rejected attempt compiled)."""
    attempts = []
    for k in range(RETRIES + 1 if retry else 1):
        if reset is not None:
            reset()
        d = timed(cmd, cwd, env, logfile, True, cores)
        attempts.append(round(d["wall_s"], 3))
        if d["other_cores"] <= MAX_OTHER or d["rc"] != 0:
            break
        if retry and k < RETRIES:
            log(f"    other jobs used {d['other_cores']:.2f} cores during the run "
                f"({d['wall_s']:.2f} s): again")
    d["attempts_wall_s"] = attempts
    d["contended"] = d["other_cores"] > MAX_OTHER
    return d


# --------------------------------------------------------------------------- flow
def flow_stage(a) -> Path:
    """Mesh the project's pipe.geo (Allrun -res settings) and solve the steady flow.

    foam_cases/pipe/Allrun -res medium (icoFoam to t = 1 s) diverged on this mesh when the
    benchmark was written (Courant number 0.4 -> 33 within 60 steps, sigFpe), so the flow
    is solved here with simpleFoam (SIMPLEC, the peer benchmark's settings; same BCs,
    nu = 1e-6) until residualControl stops it. Use --flow-case for an existing solution.
    """
    flow = a.work / "flow"
    done = flow / "flow.json"
    h = H_RES[a.res]
    key = {"res": a.res, "h": h, "U_in": U_IN,
           "geo_sha1": hashlib.sha1((REPO / "foam_cases/pipe/pipe.geo").read_bytes()).hexdigest(),
           "dicts_sha1": hashlib.sha1(b"".join(p.read_bytes() for p in
                                              sorted((HERE / "flow").rglob("*")) if p.is_file())
                                      ).hexdigest()}
    if done.is_file():
        info = json.loads(done.read_text())
        if info.get("key") == key and (flow / info["latest_time"] / "grad(U)").is_file():
            log(f"flow: reusing {flow} ({info['cells']} cells, solved in "
                f"{info['simpleFoam_s']:.0f} s)")
            return flow
    if flow.exists():
        shutil.rmtree(flow)
    flow.mkdir(parents=True)
    env = foam_env()
    log(f"flow: gmsh {REPO / 'foam_cases/pipe/pipe.geo'} -setnumber h {h} (-res {a.res})")
    t0 = time.perf_counter()
    shutil.copytree(HERE / "flow", flow, dirs_exist_ok=True)
    u = flow / "0" / "U"
    u.write_text(u.read_text().replace("@UIN@", repr(U_IN)))
    sh(["gmsh", "-3", "-format", "msh2", "-setnumber", "h", str(h), "-o", "pipe.msh",
        str(REPO / "foam_cases/pipe/pipe.geo")], flow, env, flow / "log.gmsh")
    sh(["gmshToFoam", "pipe.msh"], flow, env, flow / "log.gmshToFoam")
    # gmshToFoam makes every patch 'patch': walls must be 'wall' (noSlip, wall interaction)
    sh(["foamDictionary", "constant/polyMesh/boundary", "-entry", "entry0/walls/type",
        "-set", "wall"], flow, env, flow / "log.foamDictionary")
    sh(["foamDictionary", "constant/polyMesh/boundary", "-entry", "entry0/walls/physicalType",
        "-remove"], flow, env, flow / "log.foamDictionary2")
    if "defaultFaces" in (flow / "constant/polyMesh/boundary").read_text():
        die("gmshToFoam left a defaultFaces patch")
    sh(["checkMesh"], flow, env, flow / "log.checkMesh")
    cm = (flow / "log.checkMesh").read_text()
    if "Mesh OK." not in cm:
        die(f"checkMesh did not say 'Mesh OK.' ({flow / 'log.checkMesh'})")
    t_mesh = time.perf_counter() - t0
    cells = int(re.search(r"\n\s+cells:\s+(\d+)", cm).group(1))
    points = int(re.search(r"points:\s+(\d+)", cm).group(1))
    log(f"flow: {cells} tets, {points} points; simpleFoam ...")
    t0 = time.perf_counter()
    sh(["simpleFoam"], flow, env, flow / "log.simpleFoam")
    t_solve = time.perf_counter() - t0
    txt = (flow / "log.simpleFoam").read_text()
    m = re.search(r"SIMPLE solution converged in (\d+) iterations", txt)
    if not m:
        die("simpleFoam did not converge (residualControl); see log.simpleFoam")
    times = sorted((d.name for d in flow.iterdir() if re.fullmatch(r"\d+(\.\d+)?", d.name)
                    and d.name != "0"), key=float)
    tl = times[-1]
    sh(["postProcess", "-func", "grad(U)", "-latestTime"], flow, env, flow / "log.postProcess")
    if not (flow / tl / "grad(U)").is_file():
        die("postProcess wrote no grad(U)")
    info = {"key": key, "cells": cells, "points": points, "latest_time": tl,
            "simpleFoam_iterations": int(m.group(1)), "simpleFoam_s": t_solve,
            "mesh_s": t_mesh, "solver": "simpleFoam (SIMPLEC, linearUpwind, residualControl "
            "p 1e-6 U 1e-7)"}
    done.write_text(json.dumps(info, indent=1))
    log(f"flow: converged in {m.group(1)} iterations, {t_solve:.0f} s")
    return flow


HEX_GRID = (16, 10, 160)   # O-grid: core square n x n, n x m per outer block, nx along x

HEX_BLOCKMESH = """FoamFile {{ version 2.0; format ascii; class dictionary; object blockMeshDict; }}
// O-grid pipe along x: R = {R} mm, L = {L} mm, core square half-width {a} mm
scale 0.001;
vertices
(
    (0 {ma} {ma}) (0 {a} {ma}) (0 {a} {a}) (0 {ma} {a})
    (0 {mc} {mc}) (0 {c} {mc}) (0 {c} {c}) (0 {mc} {c})
    ({L} {ma} {ma}) ({L} {a} {ma}) ({L} {a} {a}) ({L} {ma} {a})
    ({L} {mc} {mc}) ({L} {c} {mc}) ({L} {c} {c}) ({L} {mc} {c})
);
blocks
(
    hex (0 1 2 3 8 9 10 11) ({n} {n} {nx}) simpleGrading (1 1 1)
    hex (4 5 1 0 12 13 9 8) ({n} {m} {nx}) simpleGrading (1 1 1)
    hex (5 6 2 1 13 14 10 9) ({n} {m} {nx}) simpleGrading (1 1 1)
    hex (6 7 3 2 14 15 11 10) ({n} {m} {nx}) simpleGrading (1 1 1)
    hex (7 4 0 3 15 12 8 11) ({n} {m} {nx}) simpleGrading (1 1 1)
);
edges
(
    arc 4 5 (0 0 -{R}) arc 5 6 (0 {R} 0) arc 6 7 (0 0 {R}) arc 7 4 (0 -{R} 0)
    arc 12 13 ({L} 0 -{R}) arc 13 14 ({L} {R} 0) arc 14 15 ({L} 0 {R}) arc 15 12 ({L} -{R} 0)
);
boundary
(
    inlet {{ type patch; faces ( (0 3 2 1) (4 0 1 5) (5 1 2 6) (6 2 3 7) (7 3 0 4) ); }}
    outlet {{ type patch; faces ( (8 9 10 11) (12 13 9 8) (13 14 10 9) (14 15 11 10)
                                 (15 12 8 11) ); }}
    walls {{ type wall; faces ( (4 5 13 12) (5 6 14 13) (6 7 15 14) (7 4 12 15) ); }}
);
mergePatchPairs ();
"""


def flow_stage_hex(a) -> Path:
    """The hexahedral pipe (``--mesh hex``): blockMesh O-grid of the same R and L as
    pipe.geo (HEX_GRID: 16^2 + 4 x 16 x 10 cells per section x 160 = 143,360 hexahedra,
    against 147,184 tets) with the fully developed Poiseuille field of the same mean speed
    at the cell centres and OpenFOAM's grad(U) of it.  Not simpleFoam: at Re_D = 1 the tet
    case's solution is that profile to 0.5 % (entrance length ~0.06 D), and simpleFoam on
    this mesh ran > 1 h on the shared VM; the trackers' speed does not depend on it."""
    flow = a.work / "flow"
    done = flow / "flow.json"
    n, m, nx = HEX_GRID
    r_mm, l_mm = R * 1e3, L * 1e3
    text = HEX_BLOCKMESH.format(R=r_mm, L=l_mm, a=0.4 * r_mm, ma=-0.4 * r_mm,
                                c=r_mm / math.sqrt(2.0), mc=-r_mm / math.sqrt(2.0),
                                n=n, m=m, nx=nx)
    key = {"mesh": "hex", "grid": HEX_GRID, "U_in": U_IN, "flow": "poiseuille",
           "blockMesh_sha1": hashlib.sha1(text.encode()).hexdigest(),
           "dicts_sha1": hashlib.sha1(b"".join(p.read_bytes() for p in
                                              sorted((HERE / "flow").rglob("*")) if p.is_file())
                                      ).hexdigest()}
    if done.is_file():
        info = json.loads(done.read_text())
        if info.get("key") == key and (flow / info["latest_time"] / "grad(U)").is_file():
            log(f"flow: reusing {flow} ({info['cells']} hexahedra, solved in "
                f"{info['simpleFoam_s']:.0f} s)")
            return flow
    if flow.exists():
        shutil.rmtree(flow)
    flow.mkdir(parents=True)
    env = foam_env()
    t0 = time.perf_counter()
    shutil.copytree(HERE / "flow", flow, dirs_exist_ok=True)
    u = flow / "0" / "U"
    u.write_text(u.read_text().replace("@UIN@", repr(U_IN)))
    (flow / "system" / "blockMeshDict").write_text(text)
    log(f"flow: blockMesh O-grid pipe {HEX_GRID}")
    sh(["blockMesh"], flow, env, flow / "log.blockMesh")
    sh(["checkMesh"], flow, env, flow / "log.checkMesh")
    cm = (flow / "log.checkMesh").read_text()
    if "Mesh OK." not in cm:
        die(f"checkMesh did not say 'Mesh OK.' ({flow / 'log.checkMesh'})")
    t_mesh = time.perf_counter() - t0
    cells = int(re.search(r"\n\s+cells:\s+(\d+)", cm).group(1))
    points = int(re.search(r"points:\s+(\d+)", cm).group(1))
    log(f"flow: {cells} hexahedra, {points} points; Poiseuille field ...")
    t0 = time.perf_counter()
    sh(["foamDictionary", "system/controlDict", "-entry", "writeFormat", "-set", "ascii"],
       flow, env, flow / "log.foamDictionary")
    sh(["postProcess", "-func", "writeCellCentres", "-time", "0"], flow, env,
       flow / "log.writeCellCentres")
    c = _internal_vectors(flow / "0" / "C")
    if c.shape[0] != cells:
        die(f"{flow / '0' / 'C'}: {c.shape[0]} cell centres for {cells} cells")
    tl = "1"
    (flow / tl).mkdir()
    ux = 2.0 * U_IN * (1.0 - (c[:, 1] ** 2 + c[:, 2] ** 2) / R**2)
    rows = "\n".join(f"({v:.12e} 0 0)" for v in ux)
    (flow / tl / "U").write_text(
        'FoamFile { version 2.0; format ascii; class volVectorField; location "1"; '
        "object U; }\ndimensions [0 1 -1 0 0 0 0];\n"
        f"internalField nonuniform List<vector> {cells}\n(\n{rows}\n)\n;\n"
        "boundaryField\n{\n    inlet { type zeroGradient; }\n"
        "    outlet { type zeroGradient; }\n    walls { type noSlip; }\n}\n")
    sh(["postProcess", "-func", "grad(U)", "-time", tl], flow, env, flow / "log.postProcess")
    if not (flow / tl / "grad(U)").is_file():
        die("postProcess wrote no grad(U)")
    info = {"key": key, "cells": cells, "points": points, "latest_time": tl,
            "simpleFoam_iterations": 0, "simpleFoam_s": time.perf_counter() - t0,
            "mesh_s": t_mesh, "solver": "none: fully developed Poiseuille u = 2 U (1 - r^2/R^2) "
            "at the cell centres (the tet case's simpleFoam solution at Re_D = 1 is that "
            "profile to 0.5 %), grad(U) by postProcess"}
    done.write_text(json.dumps(info, indent=1))
    log(f"flow: Poiseuille field written ({info['simpleFoam_s']:.0f} s)")
    return flow


def _internal_vectors(path: Path) -> np.ndarray:
    """(N, 3) internalField of an ASCII volVectorField (nonuniform List<vector>)."""
    text = path.read_text()
    m = re.search(r"internalField\s+nonuniform\s+List<vector>\s+(\d+)\s*\(", text)
    if m is None:
        die(f"{path}: no nonuniform internalField")
    end = text.index("\n)", m.end())
    body = text[m.end():end].replace("(", " ").replace(")", " ")
    return np.array(body.split(), dtype=np.float64).reshape(int(m.group(1)), 3)


def flow_source(a) -> tuple[Path, str, dict]:
    """(case dir, time dir, info) of the solved flow."""
    if a.flow_case:
        fc = Path(a.flow_case).resolve()
        times = sorted((d.name for d in fc.iterdir() if re.fullmatch(r"[\d.eE+-]+", d.name)
                        and (d / "U").is_file() and (d / "grad(U)").is_file()), key=float)
        if not times:
            die(f"{fc}: no time directory with U and grad(U)")
        info = {"flow_case": str(fc), "latest_time": times[-1]}
        cm = fc / "log.checkMesh"
        if cm.is_file():
            t = cm.read_text()
            info["cells"] = int(re.search(r"\n\s+cells:\s+(\d+)", t).group(1))
        return fc, times[-1], info
    flow = a.work / "flow"
    info = json.loads((flow / "flow.json").read_text())
    return flow, info["latest_time"], info


# --------------------------------------------------------------------------- cases
def gen_positions(n: int, seed: int = SEED) -> tuple[np.ndarray, np.ndarray]:
    """N points uniform by volume in x in X_INJ, r <= R_INJ R (the peer's generator).

    Returns (points, their text): the points are parsed back from the text written to
    kinematicCloudPositions, so both solvers get bit-identical positions."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(X_INJ[0], X_INJ[1], n)
    r = R_INJ * R * np.sqrt(rng.uniform(0.0, 1.0, n))
    th = rng.uniform(0.0, 2.0 * np.pi, n)
    txt = np.char.mod("%.10e", np.column_stack([x, r * np.cos(th), r * np.sin(th)]))
    return txt.astype(np.float64), txt


def write_foam_positions(path: Path, txt: np.ndarray) -> None:
    with open(path, "w") as f:
        f.write("FoamFile\n{\n    version 2.0;\n    format ascii;\n    class vectorField;\n"
                "    location \"constant\";\n    object kinematicCloudPositions;\n}\n\n")
        f.write(f"{len(txt)}\n(\n")
        f.write("".join(f"({a} {b} {c})\n" for a, b, c in txt))
        f.write(")\n")


def fill(path: Path, **kw) -> None:
    t = path.read_text()
    for k, v in kw.items():
        t = t.replace(f"@{k}@", str(v))
    if "@" in re.sub(r"//.*", "", t):
        die(f"unfilled placeholder in {path}")
    path.write_text(t)


def case_dir(a, n: int) -> Path:
    return a.work / "cases" / f"N{n}"


def make_case(a, n: int, openfoam: bool) -> Path:
    """One case per N for both solvers: mesh + frozen U (+ grad(U) for cfpd_foam) in 0/,
    the OpenFOAM parcel dictionaries, kinematicCloudPositions and positions.npy (the same
    points), and for OpenFOAM in parallel a decomposed copy (processor*/)."""
    src, tl, _ = flow_source(a)
    d = case_dir(a, n)
    stamp = d / "case.json"
    key = {"src": str(src), "time": tl, "n": n, "seed": SEED, "openfoam": openfoam,
           "U_mtime": (src / tl / "U").stat().st_mtime,
           "dicts": hashlib.sha1(b"".join(p.read_bytes() for p in sorted((HERE / "case").rglob("*"))
                                          if p.is_file())).hexdigest()}
    if stamp.is_file() and json.loads(stamp.read_text()) == key:
        return d
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    shutil.copytree(HERE / "case", d, dirs_exist_ok=True)
    shutil.copytree(src / "constant" / "polyMesh", d / "constant" / "polyMesh")
    for extra in ("runSettings",):   # foam_cases/pipe/Allrun leaves this in polyMesh
        (d / "constant" / "polyMesh" / extra).unlink(missing_ok=True)
    # the frozen flow: U (NOT phi: the compressible solver wants a mass flux and makes its
    # own) and grad(U) (read by cfpd_foam only) go to 0/
    shutil.copy(src / tl / "U", d / "0" / "U")
    shutil.copy(src / tl / "grad(U)", d / "0" / "grad(U)")
    fill(d / "constant" / "kinematicCloudProperties", MAXCO=MAXCO, RHOP=RHOP, DP=DP, WALL=WALL)
    set_control(d, 1e-3, STEPS)
    pts, txt = gen_positions(n)
    np.save(d / "positions.npy", pts)
    if openfoam:
        write_foam_positions(d / "constant" / "kinematicCloudPositions", txt)
        env = foam_env()
        sh(["decomposePar", "-force"], d, env, d / "log.decomposePar")
        # manualInjection reads constant/<positionsFile> as a plain vectorIOField, i.e. per
        # processor from processor<i>/constant/ (decomposePar does not copy it): every rank
        # needs the whole list (each keeps the positions whose cell it owns).
        for pdir in sorted(d.glob("processor*")):
            shutil.copy(d / "constant" / "kinematicCloudPositions",
                        pdir / "constant" / "kinematicCloudPositions")
    stamp.write_text(json.dumps(key))
    return d


def set_control(d: Path, dt: float, steps: int) -> None:
    """controlDict for `steps` steps of dt, written once at the end (t0: endTime 0)."""
    text = (HERE / "case" / "system" / "controlDict").read_text()
    for k, v in (("ENDTIME", repr(round(steps * dt, 12))), ("DELTAT", repr(dt)),
                 ("WRITEINTERVAL", max(steps, 1))):
        text = text.replace(f"@{k}@", str(v))
    (d / "system" / "controlDict").write_text(text)


def clean_foam_output(d: Path) -> None:
    """Remove the time directories (other than 0) and 0/lagrangian written by OpenFOAM."""
    for base in [d] + sorted(d.glob("processor*")):
        for t in base.iterdir():
            if t.is_dir() and re.fullmatch(r"[\d.eE+-]+", t.name) and t.name != "0":
                shutil.rmtree(t)
        shutil.rmtree(base / "0" / "lagrangian", ignore_errors=True)


# --------------------------------------------------------------------------- OpenFOAM runs
def parse_foam_log(path: Path, steps: int) -> dict:
    txt = path.read_text(errors="replace")
    blocks = re.split(r"\n(?=Time = )", txt)[1:]
    parcels, cpu = [], []
    for b in blocks:
        m = re.search(r"Current number of parcels\s*=\s*(\d+)", b)
        parcels.append(int(m.group(1)) if m else None)
        m = re.search(r"ExecutionTime = ([\d.eE+-]+) s", b)
        cpu.append(float(m.group(1)) if m else None)
    fate = {}
    m = list(re.finditer(r"Parcel fate: system \(number, mass\)\s*\n\s*- escape\s*=\s*(\d+)", txt))
    if m:
        fate["system_escape"] = int(m[-1].group(1))
    for pm in re.finditer(r"Parcel fate: patch \(number, mass\) (\S+)\s*\n\s*- escape\s*=\s*"
                          r"(\d+),[^\n]*\n\s*- stick\s*=\s*(\d+)", txt):
        fate[pm.group(1)] = {"escape": int(pm.group(2)), "stick": int(pm.group(3))}
    added = re.findall(r"- parcels added\s*=\s*(\d+)", txt)
    ignored = re.findall(r"(\d+) particles ignored, out of bounds", txt)
    mom = re.findall(r"\|Linear momentum\|\s*=\s*(\S+)", txt)
    mass = re.findall(r"Current mass in system\s*=\s*(\S+)", txt)
    return {
        "n_time_steps": len(blocks),
        # parcels alive at the start of steps 2..steps = at the end of steps 1..steps-1
        "parcels_start_steps_2_on": sum(p or 0 for p in parcels[:max(steps - 1, 0)]),
        "parcels_at_end": parcels[-1] if parcels else None,
        # OpenFOAM's own CPU clock (master rank) from the end of step 1 to the last step
        "cpu_steps_2_on_s": (cpu[-1] - cpu[0]) if len(cpu) >= 2 and None not in
        (cpu[0], cpu[-1]) else None,
        "parcels_added": int(added[-1]) if added else 0,
        "ignored_out_of_bounds": sum(int(x) for x in ignored),
        "fate": fate,
        "mean_parcel_speed_m_s": (float(mom[-1]) / float(mass[-1])) if mom and mass
        and float(mass[-1]) > 0 else None,
        "foam_warnings": txt.count("FOAM Warning"),
        "lost_mentions": len(re.findall(r"\blost\b", txt, flags=re.I)),
        "ended": "\nEnd" in txt,
    }


def count_cloud(d: Path, tname: str) -> dict:
    """Parcels in the written cloud per processor (list size of lagrangian positions)."""
    out = {}
    bases = sorted(d.glob("processor*")) if (d / "processor0" / tname).is_dir() else [d]
    for base in bases:
        f = base / tname / "lagrangian" / "kinematicCloud" / "positions"
        if f.is_file():
            with open(f, errors="replace") as fh:
                head = fh.read(4096)
            m = re.search(r"\}\s*(?://[^\n]*\n\s*)*(\d+)\s*\(", head)
            out[base.name] = int(m.group(1)) if m else None
        else:
            out[base.name] = 0
    return out


def foam_run(a, d: Path, n: int, dt: float, steps: int, np_: int, kind: str, rep: int) -> dict:
    env = foam_env()
    clean_foam_output(d)
    set_control(d, dt, steps)
    tag = f"of_np{np_}_{kind}_N{n}_dt{fmt_num(dt)}_r{rep}"
    logf = a.work / "logs" / f"{tag}.log"
    if np_ == 1:
        cmd = [SOLVER]
    else:
        cmd = ["mpirun", "-np", str(np_)] + (["--allow-run-as-root"] if os.geteuid() == 0
                                             else []) + [SOLVER, "-parallel"]
    res = timed_clean(cmd, d, env, logf, np_)
    rec = {"solver": "openfoam", "cores": np_, "kind": kind, "N": n, "dt": dt, "steps": steps,
           "rep": rep, **res, **parse_foam_log(logf, steps)}
    if steps > 0:
        tname = f"{round(steps * dt, 12):g}"
        rec["cloud_at_end"] = count_cloud(d, tname)
    ok = rec["rc"] == 0 and rec["ended"]
    if steps > 0 and rec["parcels_added"] != n:
        ok = False
        log(f"  {tag}: parcels added {rec['parcels_added']} != N {n}")
    log(f"  {tag}: {res['wall_s']:.2f} s, {res.get('max_rss_MiB', 0):.0f} MiB"
        + ("" if ok else f"  FAILED (rc {rec['rc']}, see {logf})"))
    rec["ok"] = ok
    clean_foam_output(d)
    return rec


# --------------------------------------------------------------------------- cfpd runs
def cfpd_env(a, threads: int, numba_cache: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(a.cfpd_root)
    env["NUMBA_CACHE_DIR"] = str(numba_cache)
    env["CFPD_KERNEL_DIR"] = str(numba_cache / "kernels")   # generated kernels: cold too
    env["NUMBA_NUM_THREADS"] = str(threads)
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env[k] = "1"
    return env


def cfpd_args(model="inertial", dp=DP, wall=WALL, **_):
    """Options for the physics of the benchmark (see README)."""
    out = ["--model", model, "--injection", "file",
           "--set", 'injection.file="positions.npy"', "--set", "injection.velocity=zero",
           "--set", f"particle.diameter={dp!r}", "--set", f"particle.density={RHOP!r}",
           "--set", f"fluid.rho={RHO_F!r}", "--set", f"fluid.mu={MU_F!r}",
           "--set", "gravity=(0 0 -9.81)",
           "--set", "output.tracks=false", "--set", "output.positions=false",
           "--set", "output.hdf5=false"]
    if model == "inertial":
        # OpenFOAM's sphereDrag + gravity: no Faxen term, no rotation
        out += ["--set", "faxen=false", "--set", "rotation=false"]
    if wall:
        out += ["--set", f"patches.walls.type={wall}"]
    return out


def cfpd_run(a, d: Path, n: int, dt: float, steps: int, threads: int, kind: str, rep,
             model="inertial", dp=DP, wall=WALL, no_cache=False, numba_cache=None,
             table="headline", reset=None) -> dict:
    numba_cache = numba_cache or a.numba_cache
    name = f"bench_{table}_{kind}_{model}_d{fmt_num(dp)}_th{threads}_dt{fmt_num(dt)}_r{rep}"
    tag = f"cfpd_{table}_th{threads}_{kind}_{model}_d{fmt_num(dp)}_N{n}_dt{fmt_num(dt)}_r{rep}"
    logf = a.work / "logs" / f"{tag}.log"
    end = round(steps * dt, 12)
    cmd = [sys.executable, "-m", "cfpd_foam.track", str(d), "--time", "0",
           "--dt", repr(dt), "--end-time", repr(end), "--write-interval", repr(end),
           "--threads", str(threads), "--name", name, "--overwrite", "--no-progress"] \
        + cfpd_args(model, dp, wall) + (["--no-cache"] if no_cache else [])
    if table == "warmup":
        res = timed(cmd, a.work, cfpd_env(a, threads, numba_cache), logf, False, threads)
    else:
        res = timed_clean(cmd, a.work, cfpd_env(a, threads, numba_cache), logf, threads,
                          retry=table in ("headline", "extra", "startup"), reset=reset)
    rec = {"solver": "cfpd", "source_sha1": a.cfpd_info["source_sha1"], "table": table,
           "cores": threads, "kind": kind, "N": n, "dt": dt,
           "steps": steps, "rep": rep, "model": model, "dp": dp, "wall": wall,
           "no_cache": no_cache, **res}
    sfile = d / "postProcessing" / "cfpd" / name / "summary.json"
    ok = res["rc"] == 0 and sfile.is_file()
    if ok:
        s = json.loads(sfile.read_text())
        rec["summary"] = {k: s.get(k) for k in ("injected", "active", "deposited", "escaped",
                                                "engine", "timings", "transit_time",
                                                "deposition_time", "injection", "end_time_s")}
        rec["summary"]["scheme"] = (s.get("particles") or {}).get("dt_over_tau_p")
        rec["particle_steps"] = particle_steps(s, n, steps, dt)
        if s.get("injected") != n:
            ok = False
            log(f"  {tag}: injected {s.get('injected')} != N {n}")
        sfile.unlink()          # keep the case small; the record holds what we need
        (sfile.parent).rmdir() if not any(sfile.parent.iterdir()) else None
    rec["ok"] = ok
    t = (rec.get("summary") or {}).get("timings") or {}
    log(f"  {tag}: {res['wall_s']:.2f} s (tracking {t.get('tracking_s', float('nan')):.3f} s),"
        f" {res.get('max_rss_MiB', 0):.0f} MiB" + ("" if ok else f"  FAILED, see {logf}"))
    return rec


def particle_steps(s: dict, n: int, steps: int, dt: float) -> int:
    """Particle-steps done: active particles for every step, plus for every particle that
    deposited or escaped the steps up to its fate (from the per-patch mean fate times)."""
    total = (s.get("active") or 0) * steps
    for key in ("transit_time", "deposition_time"):
        for st in (s.get(key) or {}).values():
            if st and st.get("count"):
                total += int(round(st["count"] * min(steps, math.ceil(st["mean"] / dt))))
    return int(total)


# --------------------------------------------------------------------------- stages
class Recorder:
    def __init__(self, path: Path):
        self.path = path

    def add(self, rec: dict) -> dict:
        with open(self.path, "a") as f:
            f.write(json.dumps(rec) + "\n")
        return rec


def snapshot_cfpd(a) -> None:
    """Copy the cfpd_foam package (working tree) so that every run uses the same code."""
    info = {}
    try:
        info["git_head"] = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO,
                                          capture_output=True, text=True).stdout.strip()
        st = subprocess.run(["git", "status", "--porcelain", "cfpd_foam"], cwd=REPO,
                            capture_output=True, text=True).stdout
        info["git_status_cfpd_foam"] = st.splitlines()
    except OSError:
        pass
    snap = a.work / "cfpd_snapshot"
    if a.no_snapshot:
        a.cfpd_root = REPO
        info["snapshot"] = None
    else:
        # --keep-runs continues a benchmark: keep its snapshot (the same code)
        if snap.exists() and not (a.keep_runs and (snap / "cfpd_foam").is_dir()):
            shutil.rmtree(snap)
        if not snap.exists():
            shutil.copytree(REPO / "cfpd_foam", snap / "cfpd_foam",
                            ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
        a.cfpd_root = snap
        info["snapshot"] = str(snap)
    h = hashlib.sha1()
    for p in sorted((a.cfpd_root / "cfpd_foam").rglob("*.py")):
        h.update(p.relative_to(a.cfpd_root).as_posix().encode())
        h.update(p.read_bytes())
    info["source_sha1"] = h.hexdigest()
    a.cfpd_info = info


def check_cfpd(a) -> None:
    out = subprocess.run([sys.executable, "-c", "import cfpd_foam, cfpd_foam.track, "
                          "cfpd_foam.drivers; print(cfpd_foam.__file__)"],
                         cwd=a.work, env=cfpd_env(a, 1, a.numba_cache), capture_output=True,
                         text=True)
    if out.returncode != 0:
        die("cfpd_foam does not import:\n" + out.stderr[-2000:])
    log(f"cfpd_foam from {out.stdout.strip()}")


def warmup(a, rec: Recorder) -> None:
    """Compile (numba cache) and build every case's .cfpd_cache before timing."""
    for n in sorted(set(a.ns + a.sweep_ns + a.extra_ns + [a.sweep_dt_n])):
        d = case_dir(a, n)
        for model, dp in (("inertial", DP), ("brownian", DP), ("tracer", DP)):
            if model != "inertial" and ("extra" not in a.stages or n != min(a.ns)):
                continue
            r = cfpd_run(a, d, n, 1e-3, 2, max(a.cores), "warmup", 0, model=model, dp=dp,
                         wall=WALL if model == "inertial" else None, table="warmup")
            rec.add(r)
            if not r["ok"]:
                die(f"cfpd_foam warm-up failed, see {r['log']}")


def cold_stage(a, rec: Recorder) -> None:
    """First-ever run: the benchmark's numba cache emptied and no .cfpd_cache (1 step,
    smallest headline N, all cores). It compiles the kernels, so it is also the warm-up."""
    n = min(a.ns)
    d = case_dir(a, n)

    def empty_caches() -> None:
        if a.numba_cache.exists():
            shutil.rmtree(a.numba_cache)
        shutil.rmtree(d / ".cfpd_cache", ignore_errors=True)

    log(f"cold start-up: empty numba cache ({a.numba_cache}), no .cfpd_cache, N = {n}")
    r = rec.add(cfpd_run(a, d, n, 1e-3, 1, max(a.cores), "cold_compile", 1, table="startup",
                         reset=empty_caches))
    if not r["ok"]:
        die(f"cfpd_foam failed, see {r['log']}")


def openfoam_stage(a, rec: Recorder, rep: int, n: int) -> None:
    d = case_dir(a, n)
    for np_ in a.cores:
        rec.add(foam_run(a, d, n, a.dts[0], 0, np_, "t0", rep))
        rec.add(foam_run(a, d, n, a.dts[0], 1, np_, "t1", rep))
        for dt in a.dts:
            rec.add(foam_run(a, d, n, dt, STEPS, np_, "full", rep))


def cfpd_stage(a, rec: Recorder, rep: int, n: int) -> None:
    d = case_dir(a, n)
    for th in a.cores:
        # start-up: first run on the case (no .cfpd_cache) and the second (cache warm)
        shutil.rmtree(d / ".cfpd_cache", ignore_errors=True)
        rec.add(cfpd_run(a, d, n, a.dts[0], 1, th, "t1_nocache", rep))   # writes the cache
        rec.add(cfpd_run(a, d, n, a.dts[0], 1, th, "t1", rep))
        for dt in a.dts:
            rec.add(cfpd_run(a, d, n, dt, STEPS, th, "full", rep))


EXTRA_MODELS = [("brownian", 1e-6), ("brownian", 1e-7), ("tracer", 1e-6)]


def extra_stage(a, rec: Recorder) -> None:
    """cfpd only: Brownian (1 um, 0.1 um) and tracers; walls deposit (+ interception)."""
    log("extra: Brownian / tracer (cfpd_foam only; walls deposit, interception)")
    for rep in range(1, a.extra_reps + 1):
        for n in a.extra_ns:
            d = case_dir(a, n)
            for model, dp in EXTRA_MODELS:
                for th in a.cores:
                    rec.add(cfpd_run(a, d, n, 1e-3, STEPS, th, "full", rep, model=model,
                                     dp=dp, wall=None, table="extra"))


def sweep_stage(a, rec: Recorder) -> None:
    log("sweep: cfpd_foam, N and deltaT")
    th = max(a.cores)
    for n in a.sweep_ns:
        rec.add(cfpd_run(a, case_dir(a, n), n, 1e-3, STEPS, th, "full", 1, table="sweepN"))
    for dt in a.sweep_dts:
        n = a.sweep_dt_n
        rec.add(cfpd_run(a, case_dir(a, n), n, dt, STEPS, th, "full", 1, table="sweepdt"))


# --------------------------------------------------------------------------- report
def run_key(r: dict) -> tuple:
    return tuple(r.get(k) for k in ("solver", "table", "kind", "N", "dt", "steps", "cores",
                                    "rep", "model", "dp", "wall", "no_cache"))


def load_runs(path: Path) -> list[dict]:
    """The records of runs.jsonl; of repeated runs (--keep-runs) the last one."""
    last = {}
    for line in path.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            last[run_key(r)] = r
    return list(last.values())


def sel(runs, **kw):
    out = []
    for r in runs:
        if all(r.get(k) == v for k, v in kw.items()):
            out.append(r)
    return out


def report(a, runs: list[dict], meta: dict) -> dict:
    res = {"meta": meta, "headline": [], "startup": [], "memory": {}, "extra": [],
           "sweep_N": [], "sweep_dt": [], "targets": {}, "problems": []}
    shas = sorted({r["source_sha1"] for r in runs if r.get("source_sha1")})
    if len(shas) > 1:
        res["problems"].append(f"cfpd_foam runs from {len(shas)} source versions {shas}: "
                               "rerun without --keep-runs")
    bad = [r for r in runs if not r.get("ok")]
    for r in bad:
        res["problems"].append(f"run failed: {r['solver']} {r['kind']} N={r['N']} "
                               f"dt={r['dt']} cores={r['cores']} ({r['log']})")
    ns = sorted({r["N"] for r in runs if r.get("kind") == "full" and r.get("table", "headline")
                 == "headline"})
    dts = sorted({r["dt"] for r in runs if r.get("kind") == "full" and
                  r.get("table", "headline") == "headline"})
    cores = sorted({r["cores"] for r in runs if r.get("kind") in ("full",)})
    # ---------------- headline
    for n in ns:
        for dt in dts:
            row_of = {}
            for solver in ("openfoam", "cfpd"):
                for c in cores:
                    base = dict(solver=solver, N=n, cores=c, ok=True)
                    if solver == "cfpd":
                        base["table"] = "headline"
                    full = sel(runs, kind="full", dt=dt, **base)
                    t1 = sel(runs, kind="t1", **base)
                    if not full or not t1:
                        continue
                    t0 = sel(runs, kind="t0", **base)
                    reps = sorted({r["rep"] for r in full})
                    psteps = n * (STEPS - 1)
                    if solver == "openfoam":
                        psteps = int(median([r["parcels_start_steps_2_on"] for r in full]))

                    def clock(r, solver=solver):
                        """The headline clock: process wall time for OpenFOAM (as the peer
                        benchmark), cfpd's own tracking_s timer for cfpd_foam (its start-up
                        noise, +-0.3 s, is larger than the 0.1 s tracking at N = 1e4)."""
                        return r["wall_s"] if solver == "openfoam" else \
                            r["summary"]["timings"]["tracking_s"]

                    def xclock(r, solver=solver):
                        """The cross-check clock: OpenFOAM's ExecutionTime (CPU time of the
                        master rank, steps 2..200, already a difference); cfpd's wall."""
                        return r.get("cpu_steps_2_on_s") if solver == "openfoam" else \
                            r["wall_s"]

                    track = median([clock(r) for r in full]) - median([clock(r) for r in t1])
                    per_rep = []
                    for rp in reps:
                        f_ = [clock(r) for r in full if r["rep"] == rp]
                        o_ = [clock(r) for r in t1 if r["rep"] == rp]
                        if f_ and o_ and f_[0] > o_[0]:
                            per_rep.append(psteps / (f_[0] - o_[0]))
                    if solver == "openfoam":
                        xtrack = median([xclock(r) for r in full])
                    else:
                        xtrack = median([xclock(r) for r in full]) - \
                            median([xclock(r) for r in t1])
                    cpu_f = median([r.get("user_s", 0) + r.get("sys_s", 0) for r in full])
                    cpu_1 = median([r.get("user_s", 0) + r.get("sys_s", 0) for r in t1])
                    tf = median([r["wall_s"] for r in full])
                    t1m = median([r["wall_s"] for r in t1])
                    row = {"solver": solver, "cores": c, "N": n, "dt": dt, "reps": len(reps),
                           "clock": "process wall time" if solver == "openfoam"
                           else "cfpd tracking_s",
                           "T1_s": t1m, "Tfull_s": tf, "tracking_s": track,
                           "particle_steps": psteps,
                           "particle_steps_per_s": psteps / track if track > 0 else None,
                           "particle_steps_per_s_per_rep": per_rep,
                           "crosscheck_clock": "OpenFOAM ExecutionTime (CPU)"
                           if solver == "openfoam" else "process wall time",
                           "particle_steps_per_s_crosscheck": psteps / xtrack
                           if xtrack and xtrack > 0 else None,
                           "tracking_cpu_s": cpu_f - cpu_1,
                           "particle_steps_per_cpu_s": psteps / (cpu_f - cpu_1)
                           if cpu_f > cpu_1 else None,
                           "contended_runs": sum(bool(r.get("contended")) for r in full + t1),
                           "runs": len(full) + len(t1),
                           "other_cores_max": max(r.get("other_cores", 0) for r in full + t1),
                           "peak_rss_MiB": median([r.get("max_rss_MiB") for r in full])}
                    if solver == "openfoam":
                        row["T0_s"] = median([r["wall_s"] for r in t0]) if t0 else None
                        lf = full[0]
                        row["fates"] = {"parcels_added": lf["parcels_added"],
                                        "parcels_at_end": lf["parcels_at_end"],
                                        "fate": lf["fate"], "cloud_at_end": lf.get("cloud_at_end"),
                                        "foam_warnings": lf["foam_warnings"],
                                        "lost_mentions": lf["lost_mentions"],
                                        "mean_parcel_speed_m_s": lf["mean_parcel_speed_m_s"]}
                        row["lost"] = n - (lf["parcels_at_end"] or 0) - sum(
                            v["escape"] + v["stick"] for k, v in lf["fate"].items()
                            if isinstance(v, dict)) - lf["fate"].get("system_escape", 0)
                    else:
                        # start-up = the 1-step run minus one step (cfpd cannot run 0 steps)
                        one = track / (STEPS - 1)
                        row["T0_s"] = t1m - one
                        nc = sel(runs, kind="t1_nocache", **base)
                        row["T0_nocache_s"] = (median([r["wall_s"] for r in nc]) - one) \
                            if nc else None
                        s = full[0]["summary"]
                        eng = s["engine"]
                        row["face_crossings_per_particle_step"] = eng["face_crossings"] / (
                            n * STEPS)
                        row["fates"] = {"injected": s["injected"], "active": s["active"],
                                        "deposited": (s["deposited"] or {}).get("total"),
                                        "escaped": (s["escaped"] or {}).get("total"),
                                        "engine": eng}
                        row["lost"] = n - s["active"] - \
                            ((s["deposited"] or {}).get("total") or 0) - \
                            ((s["escaped"] or {}).get("total") or 0)
                        # the numeric timings only (the summary also holds sub-tables)
                        row["timings_1step"] = {
                            k: median([r["summary"]["timings"][k] for r in t1])
                            for k, v in t1[0]["summary"]["timings"].items()
                            if isinstance(v, (int, float))}
                    row_of[(solver, c)] = row
                    res["headline"].append(row)
            for c in cores:
                if ("openfoam", c) in row_of and ("cfpd", c) in row_of:
                    o, f = row_of[("openfoam", c)], row_of[("cfpd", c)]
                    if o["particle_steps_per_s"] and f["particle_steps_per_s"]:
                        f["ratio_vs_openfoam"] = f["particle_steps_per_s"] / \
                            o["particle_steps_per_s"]
    # ---------------- start-up
    for n in ns:
        for c in cores:
            o = [h for h in res["headline"] if h["solver"] == "openfoam" and h["N"] == n
                 and h["cores"] == c]
            f = [h for h in res["headline"] if h["solver"] == "cfpd" and h["N"] == n
                 and h["cores"] == c]
            cold = sel(runs, solver="cfpd", kind="cold_compile", N=n, cores=c, ok=True)
            row = {"N": n, "cores": c,
                   "openfoam_T0_s": o[0]["T0_s"] if o else None,
                   "openfoam_T1_s": o[0]["T1_s"] if o else None,
                   "cfpd_first_run_s": f[0]["T0_nocache_s"] if f else None,
                   "cfpd_second_run_s": f[0]["T0_s"] if f else None,
                   "cfpd_T1_s": f[0]["T1_s"] if f else None,
                   "cfpd_cold_compile_T1_s": cold[0]["wall_s"] if cold else None,
                   "cfpd_cold_compile_timings": cold[0]["summary"]["timings"] if cold else None,
                   "cfpd_timings_1step": f[0].get("timings_1step") if f else None}
            if o or f:
                res["startup"].append(row)
    # ---------------- memory
    mem = {}
    for solver in ("openfoam", "cfpd"):
        for c in cores:
            pts = {h["N"]: h["peak_rss_MiB"] for h in res["headline"]
                   if h["solver"] == solver and h["cores"] == c and h["dt"] == dts[0]}
            if len(pts) >= 2:
                n0, n1 = min(pts), max(pts)
                mem[f"{solver}_cores{c}"] = {"rss_MiB": pts, "kB_per_particle":
                                             max(0.0, (pts[n1] - pts[n0]) * 1024 / (n1 - n0))}
    sw = {r["N"]: r.get("max_rss_MiB") for r in sel(runs, table="sweepN", ok=True)}
    if len(sw) >= 2:
        n0, n1 = min(sw), max(sw)
        mem["cfpd_sweepN"] = {"rss_MiB": sw, "kB_per_particle": (sw[n1] - sw[n0]) * 1024 /
                              (n1 - n0)}
    res["memory"] = mem
    # ---------------- extra (Brownian / tracer)
    for n in sorted({r["N"] for r in sel(runs, table="extra")}):
        for model, dp in EXTRA_MODELS:
            for c in cores:
                rr = sel(runs, table="extra", N=n, model=model, dp=dp, cores=c, ok=True)
                if not rr:
                    continue
                rates = [r["particle_steps"] / r["summary"]["timings"]["tracking_s"] for r in rr]
                s = rr[0]["summary"]
                res["extra"].append({
                    "model": model, "d_m": dp if model != "tracer" else 0.0, "N": n, "cores": c,
                    "dt": rr[0]["dt"], "reps": len(rr),
                    "particle_steps": rr[0]["particle_steps"],
                    "tracking_s": median([r["summary"]["timings"]["tracking_s"] for r in rr]),
                    "particle_steps_per_s": median(rates), "per_rep": rates,
                    "wall_s": median([r["wall_s"] for r in rr]),
                    "peak_rss_MiB": median([r.get("max_rss_MiB") for r in rr]),
                    "face_crossings_per_particle_step":
                        s["engine"]["face_crossings"] / max(rr[0]["particle_steps"], 1),
                    "injected": s["injected"], "active": s["active"],
                    "deposited": (s["deposited"] or {}).get("total"),
                    "escaped": (s["escaped"] or {}).get("total"),
                    "engine": s["engine"], "dt_over_tau_p": s.get("scheme")})
    # ---------------- sweeps
    for tab, key in (("sweepN", "sweep_N"), ("sweepdt", "sweep_dt")):
        for r in sel(runs, table=tab, ok=True):
            s = r["summary"]
            res[key].append({
                "N": r["N"], "dt": r["dt"], "cores": r["cores"],
                "particle_steps": r["particle_steps"],
                "tracking_s": s["timings"]["tracking_s"],
                "particle_steps_per_s": r["particle_steps"] / s["timings"]["tracking_s"],
                "face_crossings_per_particle_step":
                    s["engine"]["face_crossings"] / max(r["particle_steps"], 1),
                "wall_s": r["wall_s"], "peak_rss_MiB": r.get("max_rss_MiB"),
                "timings": s["timings"], "active": s["active"],
                "escaped": (s["escaped"] or {}).get("total"),
                "deposited": (s["deposited"] or {}).get("total"), "engine": s["engine"]})
    # ---------------- targets
    tg = res["targets"]
    rat = [h["ratio_vs_openfoam"] for h in res["headline"] if h.get("ratio_vs_openfoam")]
    if rat:
        tg["drag_gravity_ratio_min"] = min(rat)
        tg["drag_gravity_ratio_max"] = max(rat)
        tg["drag_gravity_ge_20x"] = min(rat) >= 20
    br = [e for e in res["extra"] if e["model"] == "brownian" and e["N"] == max(a.extra_ns)]
    if br:
        best = max(e["particle_steps_per_s"] for e in br)
        tg["brownian_best_particle_steps_per_s_at_maxN"] = best
        tg["brownian_ge_1e7"] = best >= 1e7
    su = [s for s in res["startup"] if s["openfoam_T0_s"] and s["cfpd_first_run_s"]]
    if su:
        # the condition is 1e5 injected particles (the largest N of the table)
        n_max = max(s["N"] for s in su)
        tg["startup_N"] = n_max
        tg["startup_first_run_le_openfoam"] = all(s["cfpd_first_run_s"] <= s["openfoam_T0_s"]
                                                  for s in su if s["N"] == n_max)
        tg["startup_first_run_le_openfoam_every_N"] = all(
            s["cfpd_first_run_s"] <= s["openfoam_T0_s"] for s in su)
        tg["startup_second_run_le_openfoam_every_N"] = all(
            s["cfpd_second_run_s"] <= s["openfoam_T0_s"] for s in su if s["cfpd_second_run_s"])
        tg["startup_second_run_faster"] = all(s["cfpd_second_run_s"] < s["cfpd_first_run_s"]
                                              for s in su)
        tg["startup_pairs"] = [{k: s[k] for k in ("N", "cores", "openfoam_T0_s",
                                                  "cfpd_first_run_s", "cfpd_second_run_s")}
                               for s in su]
    kb = [v["kB_per_particle"] for k, v in mem.items() if k.startswith("cfpd")]
    if kb:
        tg["cfpd_kB_per_particle"] = kb
        tg["le_1kB_per_particle"] = max(kb) <= 1.0
    return res


def fmt_rate(x):
    return "–" if x is None else f"{x / 1e6:.2f}"


def tables(res: dict) -> str:
    L_ = []
    m = res["meta"]
    L_.append("# cfpd_foam vs OpenFOAM v1912 uncoupledKinematicParcelFoam: results\n")
    L_.append(f"{m.get('date')} · host {m.get('cpu')} ({m.get('nproc')} cores) · mesh "
              f"{m.get('cells')} {m.get('cell_kind', 'tets')} · {m.get('mode')} mode, "
              f"{m.get('reps')} reps (medians) · "
              f"cfpd_foam {m.get('cfpd', {}).get('git_head', '')[:10]} "
              f"(+ working tree, source sha1 {m.get('cfpd', {}).get('source_sha1', '')[:10]})"
              f" · total {m.get('bench_wall_s', 0):.0f} s\n")
    L_.append("## 1. Drag + gravity, rebounding walls, 200 steps (both solvers)\n")
    L_.append("tracking = median(T200) − median(T1), i.e. steps 2..200, on the headline clock: "
              "the process wall time for OpenFOAM (as the peer benchmark), cfpd_foam's own "
              "tracking_s timer for cfpd_foam (it brackets the stepping loop; the process "
              "start-up of cfpd varies by ±0.3 s, more than its whole tracking time at "
              "N = 1e4). M p-steps/s = N·199 / tracking; per rep in brackets. cross-check = "
              "the other clock: OpenFOAM's ExecutionTime (CPU of the master rank, steps "
              "2..200) / cfpd's process wall time (T200 − T1). CPU-s = user+sys of T200 − T1 "
              "(GNU time, all threads/ranks). ratio = cfpd / OpenFOAM at equal cores. busy = "
              "runs of the row during which other jobs used > "
              f"{MAX_OTHER} cores, after up to {RETRIES} retries (the VM is shared).\n")
    L_.append("| solver | cores | N | Δt [s] | T1 [s] | T200 [s] | tracking [s] | "
              "**M p-steps/s** (per rep) | cross-check M/s | M p-steps/CPU-s | **ratio** | "
              "busy | crossings/p-step | peak RSS [MiB] | fates |")
    L_.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for h in res["headline"]:
        per = ", ".join(f"{x / 1e6:.2f}" for x in h["particle_steps_per_s_per_rep"])
        f = h["fates"]
        if h["solver"] == "openfoam":
            fate = (f"added {f['parcels_added']}, at end {f['parcels_at_end']}, "
                    f"lost {h['lost']}; escape/stick: "
                    + ", ".join(f"{k} {v['escape']}/{v['stick']}" if isinstance(v, dict)
                                else f"{k} {v}" for k, v in f["fate"].items())
                    + (f"; per rank {list(f['cloud_at_end'].values())}"
                       if f.get("cloud_at_end") and len(f["cloud_at_end"]) > 1 else ""))
            name = "OpenFOAM"
        else:
            fate = (f"injected {f['injected']}, active {f['active']}, deposited "
                    f"{f['deposited']}, escaped {f['escaped']}, lost {h['lost']}; rebounds "
                    f"{f['engine']['wall_rebounds']}, rejected steps "
                    f"{f['engine']['rejected_steps']}")
            name = "cfpd_foam"
        ratio = f"**{h['ratio_vs_openfoam']:.1f}×**" if h.get("ratio_vs_openfoam") else "–"
        fc = h.get("face_crossings_per_particle_step")
        L_.append(
            f"| {name} | {h['cores']} | {h['N']:,} | {h['dt']:g} | {h['T1_s']:.2f} | "
            f"{h['Tfull_s']:.2f} | {h['tracking_s']:.3f} | "
            f"**{fmt_rate(h['particle_steps_per_s'])}** ({per}) | "
            f"{fmt_rate(h.get('particle_steps_per_s_crosscheck'))} | "
            f"{fmt_rate(h.get('particle_steps_per_cpu_s'))} | {ratio} | "
            f"{h['contended_runs']}/{h['runs']} | "
            + (f"{fc:.3f}" if fc is not None else "–")
            + f" | {h['peak_rss_MiB']:.0f} | {fate} |")
    L_.append("\n## 2. Start-up [s] (wall time of the process before the first step)\n")
    L_.append("OpenFOAM T0: endTime 0 (libraries, mesh, fields, thermo, cloud incl. the "
              "manualInjection cell search). cfpd_foam cannot run 0 steps (endTime must be ≥ "
              "deltaT), so its start-up is the 1-step run minus one step. first run = no "
              ".cfpd_cache (numba kernels cached); second run = .cfpd_cache warm; cold = "
              "empty numba cache as well (first run after install, 1 step).\n")
    L_.append("| N | cores | OpenFOAM T0 | OpenFOAM T1 | cfpd first run | cfpd second run | "
              "cfpd cold (compile) | cfpd 2nd-run breakdown (read_case / inject / python+rest) |")
    L_.append("|---|---|---|---|---|---|---|---|")
    for s in res["startup"]:
        t = s.get("cfpd_timings_1step") or {}
        rest = (s["cfpd_second_run_s"] - t.get("read_case_s", 0) - t.get("inject_s", 0)) \
            if s.get("cfpd_second_run_s") is not None else None
        cold = s.get("cfpd_cold_compile_T1_s")
        L_.append(f"| {s['N']:,} | {s['cores']} | {_f(s['openfoam_T0_s'])} | "
                  f"{_f(s['openfoam_T1_s'])} | {_f(s['cfpd_first_run_s'])} | "
                  f"{_f(s['cfpd_second_run_s'])} | {_f(cold)} | "
                  f"{_f(t.get('read_case_s'))} / {_f(t.get('inject_s'))} / {_f(rest)} |")
    L_.append("\n## 3. Memory (peak RSS, GNU time)\n")
    for k, v in res["memory"].items():
        L_.append(f"- {k}: " + ", ".join(f"N={n}: {r:.0f} MiB" for n, r in sorted(
            ((int(n), r) for n, r in v["rss_MiB"].items()))) +
            f" → **{v['kB_per_particle']:.2f} kB/particle**")
    L_.append("\n## 4. cfpd_foam only: Brownian and tracers (walls deposit, interception), "
              "Δt = 1e-3 s, 200 steps\n")
    L_.append("OpenFOAM v1912's kinematic cloud has no Brownian force (BrownianMotionForce "
              "exists only for thermo clouds), so there is no OpenFOAM column. Rate = "
              "particle-steps / cfpd's tracking_s (internal timer, 200-step run).\n")
    L_.append("| model | d [µm] | N | cores | tracking [s] | **M p-steps/s** (per rep) | "
              "crossings/p-step | peak RSS [MiB] | injected / active / deposited / escaped |")
    L_.append("|---|---|---|---|---|---|---|---|---|")
    for e in res["extra"]:
        per = ", ".join(f"{x / 1e6:.2f}" for x in e["per_rep"])
        L_.append(f"| {e['model']} | {e['d_m'] * 1e6:g} | {e['N']:,} | {e['cores']} | "
                  f"{e['tracking_s']:.3f} | **{fmt_rate(e['particle_steps_per_s'])}** ({per}) | "
                  f"{e['face_crossings_per_particle_step']:.3f} | {e['peak_rss_MiB']:.0f} | "
                  f"{e['injected']} / {e['active']} / {e['deposited']} / {e['escaped']} |")
    L_.append("\n## 5. cfpd_foam scaling (inertial, drag + gravity, rebound; 200 steps; "
              "internal timer; 1 rep)\n")
    L_.append("| sweep | N | Δt [s] | cores | tracking [s] | M p-steps/s | crossings/p-step | "
              "wall [s] | peak RSS [MiB] | active / escaped |")
    L_.append("|---|---|---|---|---|---|---|---|---|---|")
    for key, lab in (("sweep_N", "N"), ("sweep_dt", "Δt")):
        for e in res[key]:
            L_.append(f"| {lab} | {e['N']:,} | {e['dt']:g} | {e['cores']} | "
                      f"{e['tracking_s']:.3f} | {fmt_rate(e['particle_steps_per_s'])} | "
                      f"{e['face_crossings_per_particle_step']:.3f} | {e['wall_s']:.2f} | "
                      f"{e['peak_rss_MiB']:.0f} | {e['active']} / {e['escaped']} |")
    L_.append("\n## 6. Targets\n")
    tg = res["targets"]
    if "drag_gravity_ratio_min" in tg:
        L_.append(f"- drag + gravity ≥ 20× OpenFOAM at equal cores: ratio "
                  f"{tg['drag_gravity_ratio_min']:.1f}–{tg['drag_gravity_ratio_max']:.1f}× → "
                  f"**{'met' if tg['drag_gravity_ge_20x'] else 'NOT met'}**")
    if "brownian_ge_1e7" in tg:
        L_.append(f"- Brownian with walls ≥ 1e7 p-steps/s at the largest N: best "
                  f"{tg['brownian_best_particle_steps_per_s_at_maxN'] / 1e6:.2f} M/s → "
                  f"**{'met' if tg['brownian_ge_1e7'] else 'NOT met'}**")
    if "startup_first_run_le_openfoam" in tg:
        def pairs(key):
            return ", ".join(f"{p[key]:.2f} vs {p['openfoam_T0_s']:.2f} s ({p['cores']} core"
                             f"{'s' if p['cores'] > 1 else ''})" for p in tg["startup_pairs"]
                             if p["N"] == n and p.get(key))

        yes = {True: "met", False: "NOT met"}
        L_.append(f"- start-up with N = {tg['startup_N']:,} (the issue's condition) no slower "
                  "than OpenFOAM's T0, first run (no .cfpd_cache): ")
        n = tg["startup_N"]
        L_[-1] += f"{pairs('cfpd_first_run_s')} → **{yes[tg['startup_first_run_le_openfoam']]}**"
        for n in sorted({p["N"] for p in tg["startup_pairs"]} - {tg["startup_N"]}):
            L_.append(f"  - N = {n:,}, first run: {pairs('cfpd_first_run_s')}; second run: "
                      f"{pairs('cfpd_second_run_s')}")
        L_.append("- second run (cache warm) no slower than OpenFOAM at every N: **"
                  f"{yes[tg['startup_second_run_le_openfoam_every_N']]}**; faster than the "
                  f"first run: **{yes[tg['startup_second_run_faster']]}**")
    if "le_1kB_per_particle" in tg:
        L_.append(f"- ≤ 1 kB per particle beyond the mesh: "
                  f"{', '.join(f'{x:.2f}' for x in tg['cfpd_kB_per_particle'])} kB → **"
                  f"{'met' if tg['le_1kB_per_particle'] else 'NOT met'}**")
    if res["problems"]:
        L_.append("\n## Problems\n")
        L_ += [f"- {p}" for p in res["problems"]]
    return "\n".join(L_) + "\n"


def _f(x):
    return "–" if x is None else f"{x:.2f}"


# --------------------------------------------------------------------------- main
def prepare_work(a) -> None:
    w = a.work
    if w.exists() and any(w.iterdir()) and not (w / MARKER).is_file():
        die(f"{w} exists, is not empty and was not created by this script; refusing to use it")
    w.mkdir(parents=True, exist_ok=True)
    (w / MARKER).touch()
    (w / "logs").mkdir(exist_ok=True)


def main(argv=None) -> int:
    a = parse_args(argv)
    if not Path("/usr/bin/time").is_file():
        die("GNU time missing: apt-get install -y time")
    prepare_work(a)
    # BENCH_NUMBA_CACHE: one numba cache for several work dirs (e.g. --mesh tet and hex
    # runs of the same --no-snapshot tree), so that each does not compile again
    a.numba_cache = Path(os.environ.get("BENCH_NUMBA_CACHE") or a.work / "numba_cache")
    t_start = time.perf_counter()
    runs_file = a.work / "runs.jsonl"
    meta_file = a.work / "meta.json"
    if a.stages != {"report"}:
        if runs_file.exists() and not a.keep_runs:
            runs_file.rename(a.work / f"runs.{int(time.time())}.jsonl.old")
        rec = Recorder(runs_file)
        if "flow" in a.stages and not a.flow_case:
            (flow_stage_hex if a.mesh == "hex" else flow_stage)(a)
        src, tl, finfo = flow_source(a)
        all_ns = sorted(set(a.ns + a.sweep_ns + a.extra_ns + [a.sweep_dt_n]))
        log(f"cases: N in {all_ns} ({a.work / 'cases'})")
        for n in all_ns:
            make_case(a, n, openfoam=n in a.ns)
        need_cfpd = bool(a.stages & {"cold", "cfpd", "extra", "sweep"})
        snapshot_cfpd(a)
        if need_cfpd:
            check_cfpd(a)
        meta = {
            "date": _dt.datetime.now().isoformat(timespec="seconds"),
            "mode": "quick" if a.quick else "full", "reps": a.reps, "extra_reps": a.extra_reps,
            "Ns": a.ns, "dts": a.dts, "cores": a.cores, "steps": STEPS, "flow": finfo,
            "flow_source": str(src), "flow_time": tl, "cells": finfo.get("cells"),
            "cell_kind": "hexahedra" if a.mesh == "hex" else "tets",
            "physics": {"R": R, "L": L, "U_in": U_IN, "d_p": DP, "rho_p": RHOP, "rho_f": RHO_F,
                        "mu_f": MU_F, "maxCo": MAXCO, "wall": WALL, "x_inj": X_INJ,
                        "r_inj_over_R": R_INJ, "seed": SEED},
            "openfoam": subprocess.run(["dpkg-query", "-W", "-f=${Version}", "openfoam"],
                                       capture_output=True, text=True).stdout,
            "cpu": next((ln.split(":", 1)[1].strip() for ln in
                         Path("/proc/cpuinfo").read_text().splitlines()
                         if ln.startswith("model name")), "?"),
            "nproc": os.cpu_count(), "python": sys.version.split()[0],
            "cfpd": a.cfpd_info, "command": " ".join(sys.argv),
        }
        if a.keep_runs and meta_file.is_file():
            old = json.loads(meta_file.read_text())
            meta["previous_invocations"] = old.pop("previous_invocations", []) + [old]
        meta_file.write_text(json.dumps(meta, indent=1))
        if "cold" in a.stages:
            cold_stage(a, rec)
        if need_cfpd:
            log("warm-up (numba compile into the benchmark's cache, .cfpd_cache per case)")
            warmup(a, rec)
        for rep in range(1, a.reps + 1):
            for n in a.ns:
                log(f"rep {rep}/{a.reps}, N = {n}")
                if "openfoam" in a.stages:
                    openfoam_stage(a, rec, rep, n)
                if "cfpd" in a.stages:
                    cfpd_stage(a, rec, rep, n)
        if "extra" in a.stages:
            extra_stage(a, rec)
        if "sweep" in a.stages:
            sweep_stage(a, rec)
        meta["bench_wall_s"] = time.perf_counter() - t_start
        meta_file.write_text(json.dumps(meta, indent=1))
    meta = json.loads(meta_file.read_text())
    runs = load_runs(runs_file) if runs_file.is_file() else []
    res = report(a, runs, meta)
    res["runs"] = runs
    md = tables(res)
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps(res, indent=1))
    a.json.with_suffix(".md").write_text(md)
    print(md)
    log(f"results: {a.json} and {a.json.with_suffix('.md')}")
    if not a.no_copy:
        shutil.copy(a.json, HERE / f"{a.results}.json")
        shutil.copy(a.json.with_suffix(".md"), HERE / f"{a.results}.md")
        log(f"copied to {HERE / a.results}.json and .md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
