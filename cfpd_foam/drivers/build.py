"""Assemble the stepping kernels for a set of force terms, compile once, cache on disk.

The kernels (``kernels.py``) call one function for the local force and torque terms,
``local_forces``.  For a run's terms this module writes a module that defines
``local_forces`` as the sum of the terms' kernels (direct calls, inlined by numba) and
then carries the text of ``kernels.py`` itself, and imports it.  The file is named by a
hash of its text and of the package's sources, so numba's on-disk cache of its compiled
functions is valid exactly as long as none of the code it was built from changed: a new
run with the same terms loads the compiled kernels instead of compiling them.  Only the
kernels of the terms a run uses are compiled (cf. Parcels' kernel merge and HOOMD's
templated evaluators); numeric parameters are arguments (``par``), so a parameter sweep
never recompiles.

The generated files live in ``$CFPD_KERNEL_DIR``, default ``$XDG_CACHE_HOME/cfpd_foam/
kernels`` (``~/.cache/...``); the newest 32 are kept.
"""

from __future__ import annotations

import hashlib
import importlib.util
import logging
import os
import sys
import tempfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import ModuleType

import numpy as np

from ..integrators.ou import SCHEME_EXACT, SCHEME_OVERDAMPED, SCHEME_VERLET
from ..physics.parts import ForceTerm, force_terms

log = logging.getLogger(__name__)

_ASSEMBLY_MARK = "# ASSEMBLY"
_KEEP = 32


@dataclass(frozen=True)
class KernelSpec:
    """The structure a kernel build depends on: the force terms (registry names, in
    order), the number of packed parameters of each, whether the run moves tracers (RK4)
    rather than finite particles, whether rotation is integrated, whether the drag
    is corrected per step (Schiller-Naumann, ``physics.resistance.schiller_naumann``),
    which schemes of finite particles occur (exact OU, overdamped, velocity Verlet) and
    whether any particle draws translational / rotational noise, and whether the
    overdamped update is the wall-hindered self mobility (``wall_hindrance``: a
    non-interacting hydrodynamic run on the fused driver, ``kernels.
    wall_hindered_update``; off by default, so no other build compiles it).  Only the
    paths a spec allows are compiled; the defaults allow every scheme and the noise (a
    build for any run of those terms)."""

    terms: tuple[str, ...]
    sizes: tuple[int, ...]
    tracer: bool = False
    rotation: bool = True
    drag_sn: bool = False
    exact: bool = True
    overdamped: bool = True
    verlet: bool = True
    noise: bool = True
    noise_r: bool = True
    wall_hindrance: bool = False

    @property
    def needs_grad(self) -> bool:
        """Whether any term reads grad U (interpolated only then)."""
        reg = force_terms()
        return any("gradU" in reg[t].needs for t in self.terms)


def kernel_dir() -> Path:
    """Where generated kernel modules (and numba's caches of them) are written."""
    env = os.environ.get("CFPD_KERNEL_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "cfpd_foam" / "kernels"


def assembly_source(spec: KernelSpec) -> str:
    """Python source defining the spec's switches (NEEDS_GRAD, TRACER_RUN, ROTATION,
    DRAG_SN, SCH_EXACT, SCH_OVERDAMPED, SCH_VERLET, NOISE, NOISE_R, WALL_HINDRANCE),
    ``local_forces`` (the
    sum of the kernels of the terms evaluated every step) and ``constant_forces`` (of the
    constant terms) for ``spec``; each kernel gets its part of ``par`` as a tuple."""
    reg = force_terms()
    lines = ["import numba as nb", ""]
    for k, name in enumerate(spec.terms):
        fn = getattr(reg[name].kernel, "py_func", reg[name].kernel)
        lines.append(f"from {fn.__module__} import {fn.__name__} as _term{k}")
    lines += ["", f"NEEDS_GRAD = {spec.needs_grad}", f"TRACER_RUN = {spec.tracer}",
              f"ROTATION = {spec.rotation and not spec.tracer}",
              f"DRAG_SN = {spec.drag_sn and not spec.tracer}",
              f"SCH_EXACT = {spec.exact}", f"SCH_OVERDAMPED = {spec.overdamped}",
              f"SCH_VERLET = {spec.verlet}", f"NOISE = {spec.noise}",
              f"NOISE_R = {spec.noise_r and spec.rotation}",
              f"WALL_HINDRANCE = {spec.wall_hindrance}", ""]
    offsets = np.concatenate([[0], np.cumsum(spec.sizes, dtype=int)]).astype(int)
    for fname, const in (("local_forces", False), ("constant_forces", True)):
        ks = [k for k, name in enumerate(spec.terms) if reg[name].constant == const]
        which = ", ".join(spec.terms[k] for k in ks) or "none"
        lines += ["", '@nb.njit(cache=True, inline="always")',
                  f"def {fname}(par, a, m, rho_p, rho_f, mu, vx, vy, vz, wx, wy, wz, ux, uy, "
                  "uz, G):",
                  f'    """Sum of the {"constant " if const else ""}force and torque terms '
                  f'{which} [N, N m]."""',
                  "    fx = fy = fz = tx = ty = tz = 0.0"]
        for k in ks:
            # the parameters as a tuple of floats: a slice of par would be an array view
            # made (and reference-counted) at every step
            tup = "(" + "".join(f"par[{j}], " for j in range(offsets[k], offsets[k + 1])) + ")"
            lines += [f"    f = _term{k}({tup}, a, m, rho_p, rho_f, mu, vx, vy, vz,"
                      " wx, wy, wz, ux, uy, uz, G)",
                      "    fx += f[0]", "    fy += f[1]", "    fz += f[2]",
                      "    tx += f[3]", "    ty += f[4]", "    tz += f[5]"]
        lines += ["    return fx, fy, fz, tx, ty, tz", ""]
    return "\n".join(lines)


# the modules the kernels are compiled from (kernels.py and what it imports, the terms):
# a change in any of them makes new kernel files; other modules may change freely
# (the modules of a run's force terms are added per run: ``_term_digest``; the pair
# terms and the many-body hydrodynamics run outside the kernels and are not here)
_KERNEL_SOURCES = ("flow.py", "mesh.py", "particles.py", "collide.py", "rng.py",
                   "integrators/*.py", "physics/*.py", "physics/forces/*.py",
                   "physics/resistance/*.py", "physics/hydro/wall.py", "drivers/kernels.py",
                   "drivers/move.py",
                   "drivers/prefetch.py")


@lru_cache(maxsize=1)
def _package_digest() -> str:
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    files = sorted({p for pat in _KERNEL_SOURCES for p in root.glob(pat)})
    for p in files:
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def _term_digest(spec: KernelSpec) -> str:
    """A hash of the source files of the modules that define ``spec``'s term kernels."""
    reg = force_terms()
    h = hashlib.sha256()
    for name in spec.terms:
        fn = getattr(reg[name].kernel, "py_func", reg[name].kernel)
        src = getattr(sys.modules.get(fn.__module__), "__file__", None)
        if src:
            h.update(Path(src).read_bytes())
    return h.hexdigest()


def module_source(spec: KernelSpec) -> str:
    """The full text of the generated kernel module for ``spec``."""
    kernels = (Path(__file__).parent / "kernels.py").read_text()
    a = kernels.index(_ASSEMBLY_MARK + " BEGIN")
    b = kernels.index("\n", kernels.index(_ASSEMBLY_MARK + " END")) + 1
    body = _inline_walk(kernels[:a] + kernels[b:])
    head = (f'"""Generated by cfpd_foam.drivers.build for force terms {list(spec.terms)};'
            ' do not edit."""\n')
    # (the future import is not needed there, and could not follow the assembly)
    body = body.replace("from __future__ import annotations\n", "", 1)
    return head + "\n" + assembly_source(spec) + "\n" + body + "\n"


_STEP_DEF = '@nb.njit(cache=True, inline="always")\ndef integrate_and_move('


def _inline_walk(body: str) -> str:
    """``body`` (the text of kernels.py) with a second copy of ``integrate_and_move``,
    ``integrate_and_move_inlined``, that inlines the walk and the wall-skin search
    (``move.walk_move_inline``, ``move.wall_skin_inline``), called by the fused driver's
    chunk loop and the lockstep driver's step loop (``_advance_chunk``, ``_step_chunk``).
    One source, two compilations: the steps that cross faces run 1.6x faster in the
    fused driver; in the lockstep driver every step ran ~25 % faster (10^4 inertial
    particles, 0.056 crossings per step: 226 / 256 -> 162 / 196 ns per particle-step,
    medians of 4 runs in two alternated rounds), the out-of-line call's arguments
    costing the whole step.  ``integrate_and_move`` itself stays for direct callers."""
    a = body.index(_STEP_DEF)
    b = body.index("\n@nb.njit", a + len(_STEP_DEF)) + 1
    step = body[a:b]
    inlined = (step.replace("def integrate_and_move(", "def integrate_and_move_inlined(")
               .replace("= walk_move(", "= walk_move_inline(")
               .replace("= wall_skin(", "= wall_skin_inline("))
    if inlined.count("_inline(") != 2:
        raise RuntimeError("drivers/kernels.py: integrate_and_move no longer calls walk_move "
                           "and wall_skin as drivers.build expects")
    body = body[:b] + "\n" + inlined + body[b:]
    for loop in ("def _advance_chunk(", "def _step_chunk("):
        c = body.index(loop)
        d = body.index("\n@nb.njit", c)
        chunk = body[c:d]
        if chunk.count("= integrate_and_move(") != 1:
            raise RuntimeError(f"drivers/kernels.py: {loop[4:-1]} no longer calls "
                               "integrate_and_move once as drivers.build expects")
        body = (body[:c] + chunk.replace("= integrate_and_move(", "= integrate_and_move_inlined(")
                + body[d:])
    return body


_loaded: dict[KernelSpec, ModuleType] = {}


def kernels_for(spec: KernelSpec) -> ModuleType:
    """The kernel module for ``spec`` (generated, imported and memoised; compiled lazily
    by numba on first call, or loaded from its cache)."""
    mod = _loaded.get(spec)
    if mod is not None:
        return mod
    src = module_source(spec)
    key = hashlib.sha256((src + _package_digest() + _term_digest(spec)).encode()
                         ).hexdigest()[:20]
    try:
        path = _write_module(kernel_dir(), key, src)
    except OSError as exc:
        fallback = Path(tempfile.gettempdir()) / f"cfpd_foam_kernels_{os.getuid()}"
        log.warning("cannot write the kernel cache %s (%s); using %s instead (set "
                    "CFPD_KERNEL_DIR to a writable folder)", kernel_dir(), exc, fallback)
        path = _write_module(fallback, key, src)
    name = f"cfpd_kernels_{key}"
    spec_ = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec_)
    sys.modules[name] = mod
    spec_.loader.exec_module(mod)
    _loaded[spec] = mod
    return mod


def _write_module(d: Path, key: str, src: str) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"cfpd_kernels_{key}.py"
    if not path.exists():
        fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(src)
        os.replace(tmp, path)   # atomic: concurrent runs see the whole file or none
        _prune(d)
    else:
        os.utime(path)
    return path


def _prune(d: Path) -> None:
    files = sorted(d.glob("cfpd_kernels_*.py"), key=lambda p: p.stat().st_mtime, reverse=True)
    for p in files[_KEEP:]:
        try:
            p.unlink()
        except OSError:
            pass


def spec_for(terms: dict[str, object], tracer: bool = False, rotation: bool = True,
             drag_sn: bool = False, schemes: tuple[int, ...] | None = None,
             noise: bool = True, noise_r: bool = True,
             wall_hindrance: bool = False) -> KernelSpec:
    """The KernelSpec of a run's packed terms {name: (P,) parameter array}, for tracers
    or finite particles, with or without rotation and the per-step drag correction;
    schemes: the ``integrators.SCHEME_*`` codes that occur (None: any), noise / noise_r:
    whether any particle draws translational / rotational noise; wall_hindrance: the
    overdamped update is the wall-hindered self step (``KernelSpec``)."""
    if tracer:
        schemes, noise, noise_r = (), False, False
    has = (lambda k: True) if schemes is None else (lambda k: k in schemes)
    return KernelSpec(tuple(terms), tuple(int(len(v)) for v in terms.values()), bool(tracer),
                      bool(rotation) and not tracer, bool(drag_sn) and not tracer,
                      has(SCHEME_EXACT), has(SCHEME_OVERDAMPED), has(SCHEME_VERLET),
                      bool(noise), bool(noise_r) and bool(rotation),
                      bool(wall_hindrance) and not tracer)


def term_class(name: str) -> type[ForceTerm]:
    """The registered ForceTerm ``name`` (KeyError lists the valid names)."""
    reg = force_terms()
    if name not in reg:
        raise KeyError(f"unknown force term {name!r}; valid names are {', '.join(sorted(reg))}")
    return reg[name]
