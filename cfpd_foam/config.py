"""Run settings, read from the case's ``constant/trackProperties`` OpenFOAM dictionary.

The settings of a tracking run live in the case, like OpenFOAM's own
``constant/kinematicCloudProperties``.  Every entry is optional and has a
documented default (see ``SCHEMA``, printed by ``python -m cfpd_foam.config``;
``python -m cfpd_foam.config --example`` prints a commented dictionary).  A
missing file means all defaults.  Unknown entries are errors (they are usually
typos).  Command-line overrides (dotted keys such as ``injection.type``) are
applied on top of the file.

``load_config(case_dir, overrides)`` returns a validated, frozen ``TrackConfig``.
User mistakes raise ``ConfigError``, whose message names the file, the entry,
what was expected and what to do.

Units are SI throughout: m, s, kg, K, Pa s.
"""

from __future__ import annotations

import copy
import difflib
import math
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

TRACK_PROPERTIES = "constant/trackProperties"

# Patch interaction kinds (values of the int8 array from ``patch_interactions``).
DEPOSIT = 0
REBOUND = 1
ESCAPE = 2
PATCH_KINDS = {"deposit": DEPOSIT, "rebound": REBOUND, "escape": ESCAPE}
PATCH_KIND_NAMES = {v: k for k, v in PATCH_KINDS.items()}

MODELS = ("tracer", "inertial", "brownian")
INTEGRATORS = ("auto", "exact", "overdamped")
INJECTION_TYPES = ("patch", "box", "file")
INJECTION_VELOCITIES = ("fluid", "zero")
DISTRIBUTIONS = ("fixed", "logNormal", "uniform", "normal")
POSITION_FILE_SUFFIXES = (".csv", ".txt", ".npy")

# OpenFOAM patch types whose default interaction is a specular rebound (e = et = 1).
_SYMMETRY_TYPES = ("symmetry", "symmetryPlane", "wedge")

_WATER_RHO = 1000.0  # [kg/m^3], used when the case does not give the fluid density


class ConfigError(Exception):
    """A mistake in the user's settings; the message says where, what, and what to do."""


# --------------------------------------------------------------------------------------
# The configuration tree
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Distribution:
    """A particle property: a fixed value or a (truncated) distribution, SI units.

    ``distribution`` is ``fixed`` (``value``), ``logNormal`` (``median``, ``sigma`` = the
    standard deviation of ln x, i.e. ln of the geometric standard deviation), ``uniform``
    (``min``, ``max``) or ``normal`` (``mean``, ``std``).  ``min``/``max`` truncate the
    distribution (samples are drawn from the truncated distribution, not clipped).
    """

    distribution: str = "fixed"
    value: float | None = None
    median: float | None = None
    sigma: float | None = None
    mean: float | None = None
    std: float | None = None
    min: float | None = None
    max: float | None = None


@dataclass(frozen=True)
class InjectionConfig:
    """Where and when particles start (``injection { ... }``)."""

    type: str = "patch"
    patch: str = "inlet"
    min: tuple[float, float, float] | None = None
    max: tuple[float, float, float] | None = None
    file: str = "positions.csv"
    time: float = 0.0
    velocity: str = "fluid"
    path: Path | None = field(default=None, compare=False)  # resolved ``file`` (type file)


@dataclass(frozen=True)
class ParticleConfig:
    """Particle diameter [m] and density [kg/m^3] (``particle { ... }``)."""

    diameter: Distribution = Distribution(value=1e-6)
    density: Distribution = Distribution(value=1000.0)


@dataclass(frozen=True)
class FluidConfig:
    """Carrier fluid: density ``rho`` [kg/m^3], dynamic viscosity ``mu`` [Pa s]."""

    rho: float
    mu: float
    source: str = field(default="", compare=False)

    @property
    def nu(self) -> float:
        """Kinematic viscosity mu / rho [m^2/s]."""
        return self.mu / self.rho


@dataclass(frozen=True)
class PatchInteraction:
    """What a particle does on a patch: ``deposit``, ``rebound`` (restitution ``e`` normal,
    ``et`` tangential) or ``escape``."""

    type: str
    e: float = 1.0
    et: float = 1.0


@dataclass(frozen=True)
class PatchRule:
    """One ``patches`` entry: a patch name (or a regular expression if it was quoted)."""

    pattern: str
    regex: bool
    interaction: PatchInteraction
    where: str = field(default="", compare=False)


@dataclass(frozen=True)
class OutputConfig:
    """What to write (``output { ... }``)."""

    tracks: bool = True
    positions: bool = True
    hdf5: bool = True
    max_track_particles: int = 10000


@dataclass(frozen=True)
class TrackConfig:
    """All settings of one tracking run (SI units).  Built by ``load_config``."""

    model: str
    integrator: str
    n_particles: int
    seed: int
    delta_t: float
    end_time: float
    write_interval: float
    max_steps: int
    time: float | None  # flow time to read [s]; None = latestTime
    name: str | None
    temperature: float
    gravity: tuple[float, float, float]
    faxen: bool
    rotation: bool
    brownian_torque: bool
    injection: InjectionConfig
    particle: ParticleConfig
    fluid: FluidConfig
    patches: tuple[PatchRule, ...]
    output: OutputConfig
    case: Path = field(default=Path("."), compare=False)
    source: str = field(default="", compare=False)
    notes: tuple[str, ...] = field(default=(), compare=False)

    @property
    def n_steps(self) -> int:
        """Number of time steps from the injection to ``end_time``:
        ceil((end_time - injection.time) / delta_t)."""
        return _n_steps(self.end_time - self.injection.time, self.delta_t)

    @property
    def write_every(self) -> int:
        """Output every this many steps (round(write_interval / delta_t), at least 1)."""
        return max(1, int(round(self.write_interval / self.delta_t)))


# --------------------------------------------------------------------------------------
# Value parsers: each takes the value foamlib returned and gives a Python value, or raises
# _Bad(expected) which the caller turns into a ConfigError naming file and entry.
# --------------------------------------------------------------------------------------


class _Bad(Exception):
    def __init__(self, expected: str, sub: str | None = None, got: Any = None, has_got=False):
        super().__init__(expected)
        self.expected = expected
        self.sub = sub  # sub-entry name (e.g. "sigma" inside particle.diameter)
        self.got = got
        self.has_got = has_got


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


def _real(x: Any, what: str = "a number") -> float:
    if not _is_number(x) or not math.isfinite(float(x)):
        hint = ""
        if isinstance(x, tuple):
            hint = " (is the ';' at the end of this entry missing?)"
        raise _Bad(what + hint)
    return float(x)


def _number(lo: float | None = None, strict: bool = True, hi: float | None = None, unit=""):
    def describe() -> str:
        u = f" [{unit}]" if unit else ""
        if lo is None and hi is None:
            return f"a number{u}"
        if lo == 0 and strict and hi is None:
            return f"a positive number{u}"
        if lo is not None and hi is not None:
            return f"a number in [{lo:g}, {hi:g}]{u}"
        return f"a number {'>' if strict else '>='} {lo:g}{u}"

    def parse(x: Any) -> float:
        v = _real(x, describe())
        if lo is not None and (v <= lo if strict else v < lo):
            raise _Bad(describe())
        if hi is not None and v > hi:
            raise _Bad(describe())
        return v

    return parse


def _integer(lo: int):
    def parse(x: Any) -> int:
        what = f"an integer >= {lo}"
        if not _is_number(x) or float(x) != int(x) or int(x) < lo:
            raise _Bad(what)
        return int(x)

    return parse


def _word(choices: Sequence[str]):
    def parse(x: Any) -> str:
        if not isinstance(x, str) or x.strip('"') not in choices:
            raise _Bad("one of " + " | ".join(choices))
        return x.strip('"')

    return parse


def _boolean(x: Any) -> bool:
    if not isinstance(x, (bool, np.bool_)):
        raise _Bad("true or false (also on/off, yes/no)")
    return bool(x)


def _string(x: Any) -> str:
    if not isinstance(x, str) or not x.strip('"'):
        raise _Bad('a word or a "quoted string"')
    return x[1:-1] if len(x) >= 2 and x[0] == x[-1] == '"' else x


def _run_name(x: Any) -> str | None:
    if x == "none":
        return None
    s = _string(x)
    if "/" in s or "\\" in s or s in (".", "..") or s.strip() != s:
        raise _Bad("a folder name without '/' or surrounding spaces")
    return s


def _vector(unit: str = ""):
    def parse(x: Any) -> tuple[float, float, float]:
        what = f"a vector (x y z){f' [{unit}]' if unit else ''}"
        if isinstance(x, np.ndarray):
            x = x.tolist()
        if not isinstance(x, (list, tuple)) or len(x) != 3 or not all(map(_is_number, x)):
            raise _Bad(what)
        v = tuple(float(c) for c in x)
        if not all(map(math.isfinite, v)):
            raise _Bad(what)
        return v  # type: ignore[return-value]

    return parse


def _optional_vector(unit: str = ""):
    vec = _vector(unit)

    def parse(x: Any) -> tuple[float, float, float] | None:
        return None if x == "none" else vec(x)

    return parse


def _flow_time(x: Any) -> float | None:
    if x == "latestTime":
        return None
    if _is_number(x) and math.isfinite(float(x)) and float(x) >= 0:
        return float(x)
    raise _Bad("latestTime or a time >= 0 [s] (the name of a time folder of the case)")


_DIST_ENTRIES = {
    "fixed": ({"value"}, set()),
    "logNormal": ({"median", "sigma"}, {"min", "max"}),
    "uniform": ({"min", "max"}, set()),
    "normal": ({"mean", "std"}, {"min", "max"}),
}


def _distribution(unit: str):
    pos = _number(0.0, True, unit=unit)
    nonneg = _number(0.0, False, unit=unit)

    def parse(x: Any) -> Distribution:
        if _is_number(x):
            return Distribution("fixed", value=pos(x))
        if not isinstance(x, Mapping):
            raise _Bad(
                f"a positive number [{unit}] or a sub-dictionary "
                "{ distribution logNormal|uniform|normal; ... }"
            )
        kind = x.get("distribution")
        if kind is None:
            raise _Bad("an entry 'distribution' (" + " | ".join(DISTRIBUTIONS) + ")",
                       sub="distribution", got=None, has_got=False)
        try:
            kind = _word(DISTRIBUTIONS)(kind)
        except _Bad as e:
            raise _Bad(e.expected, sub="distribution", got=kind, has_got=True) from None
        required, optional = _DIST_ENTRIES[kind]
        allowed = required | optional | {"distribution"}
        for k in x:
            if k not in allowed:
                raise _Bad(
                    f"no entry '{k}' in a {kind} distribution, which takes "
                    f"{', '.join(sorted(allowed))}; remove it", sub=k, got=x[k], has_got=True
                )
        for k in sorted(required):
            if k not in x:
                raise _Bad(f"an entry '{k}' (required by distribution {kind})", sub=k)
        parsers = {"sigma": _number(0.0, True), "std": pos, "min": nonneg, "max": nonneg}
        vals: dict[str, float] = {}
        for k in required | optional:
            if k in x:
                try:
                    vals[k] = parsers.get(k, pos)(x[k])
                except _Bad as e:
                    raise _Bad(e.expected, sub=k, got=x[k], has_got=True) from None
        d = Distribution(kind, **vals)
        lo = d.min if d.min is not None else 0.0
        hi = d.max if d.max is not None else math.inf
        if kind == "uniform" and not 0 < lo < hi:
            raise _Bad("0 < min < max", sub="max", got=d.max, has_got=True)
        if not lo < hi:
            raise _Bad(f"max > min = {lo:g}", sub="max", got=d.max, has_got=True)
        if kind in ("logNormal", "normal") and _truncated_mass(d) < 1e-9:
            raise _Bad(
                f"[min, max] = [{lo:g}, {hi:g}] to hold a fair part of the distribution "
                "(it holds almost none of it)", sub="min", got=d.min, has_got=True
            )
        return d

    return parse


# --------------------------------------------------------------------------------------
# The schema: one table that documents every entry and drives the parser
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Entry:
    """One dictionary entry: dotted ``key``, ``default`` as written in the dictionary
    (``None``: derived, see ``help``), ``unit``, ``help``; ``attr`` is the Python field."""

    key: str
    default: str | None
    unit: str
    help: str
    parse: Callable[[Any], Any] = field(repr=False, compare=False)
    attr: str = ""


def _e(key, default, unit, help, parse, attr=None) -> Entry:
    leaf = key.rsplit(".", 1)[-1]
    snake = attr or re.sub(r"(?<!^)([A-Z])", r"_\1", leaf).lower()
    return Entry(key, default, unit, help, parse, snake)


SCHEMA: tuple[Entry, ...] = (
    _e("name", "none", "", "run folder name under postProcessing/cfpd/; none = run_001, "
       "run_002, ... (next free)", _run_name),
    _e("model", "inertial", "", "tracer: massless, follows U | inertial: finite sphere, "
       "Stokes (Faxen) drag, gravity/buoyancy | brownian: inertial + Brownian force and "
       "torque (DHD)", _word(MODELS)),
    _e("integrator", "auto", "", "auto (from deltaT / tau_p) | exact (Ornstein-Uhlenbeck "
       "update, any deltaT) | overdamped (deltaT >> tau_p)", _word(INTEGRATORS)),
    _e("nParticles", "1000", "", "number of particles (injection type file: one per row, "
       "this entry is ignored)", _integer(1), "n_particles"),
    _e("seed", "1", "", "random seed; the same seed gives bit-identical tracks", _integer(0)),
    _e("deltaT", "1e-3", "s", "particle time step", _number(0.0, unit="s"), "delta_t"),
    _e("endTime", "1", "s", "time at which the run stops (particles move from injection.time "
       "to endTime; the run stops earlier once every particle has deposited or escaped)",
       _number(0.0, unit="s"), "end_time"),
    _e("writeInterval", None, "s", "time between outputs; default max((endTime - "
       "injection.time)/100, deltaT)",
       _number(0.0, unit="s")),
    _e("maxSteps", "1000000", "", "safety limit: (endTime - injection.time) / deltaT may not "
       "exceed it",
       _integer(1)),
    _e("time", "latestTime", "s", "flow time (time folder) to read U and grad(U) from: "
       "latestTime or a number", _flow_time),
    _e("temperature", "293.15", "K", "fluid temperature (Brownian motion)",
       _number(0.0, unit="K")),
    _e("gravity", None, "m/s^2", "gravitational acceleration (x y z); default: 'value' of "
       "constant/g, else (0 0 0)", _vector("m/s^2")),
    _e("faxen", "true", "", "Faxen corrections (a^2/6 lap U) of drag", _boolean),
    _e("rotation", "true", "", "integrate the angular velocity (torque from the fluid "
       "vorticity)", _boolean),
    _e("brownianTorque", "true", "", "model brownian: also the rotational Brownian torque",
       _boolean),
    _e("injection.type", "patch", "", "patch: flux-weighted on a patch | box: uniform in a "
       "box | file: positions from a file", _word(INJECTION_TYPES)),
    _e("injection.patch", "inlet", "", "type patch: the patch to inject on", _string),
    _e("injection.min", "none", "m", "type box: lower corner (x y z) (required)",
       _optional_vector("m")),
    _e("injection.max", "none", "m", "type box: upper corner (x y z) (required)",
       _optional_vector("m")),
    _e("injection.file", '"positions.csv"', "", "type file: CSV (x,y,z per line, optional "
       "header) or .npy (N,3) [m], relative to the case", _string),
    _e("injection.time", "0", "s", "injection time", _number(0.0, strict=False, unit="s")),
    _e("injection.velocity", "fluid", "", "initial velocity: fluid (U at the position) | "
       "zero", _word(INJECTION_VELOCITIES)),
    _e("particle.diameter", "1e-6", "m", "a number, or { distribution logNormal; median; "
       "sigma; [min; max;] } | { distribution uniform; min; max; } | { distribution normal; "
       "mean; std; [min; max;] }; sigma = std of ln(d)", _distribution("m")),
    _e("particle.density", "1000", "kg/m^3", "a number or a distribution as for diameter",
       _distribution("kg/m^3")),
    _e("fluid.rho", None, "kg/m^3", "fluid density; default: rho (or rhoInf) of "
       "constant/transportProperties, else 1000", _number(0.0, unit="kg/m^3")),
    _e("fluid.mu", None, "Pa s", "dynamic viscosity; default: rho * nu of "
       "constant/transportProperties", _number(0.0, unit="Pa s")),
    _e("patches.<patch>.type", None, "", "per patch (a name, or a \"regex\" in quotes): "
       "deposit | rebound | escape; default by patch type: wall -> deposit, symmetry/"
       "symmetryPlane/wedge -> rebound, others -> escape", _word(tuple(PATCH_KINDS))),
    _e("patches.<patch>.e", "1", "", "normal restitution coefficient, in [0, 1] (rebound)",
       _number(0.0, False, 1.0)),
    _e("patches.<patch>.et", "1", "", "tangential restitution coefficient, in [-1, 1] "
       "(rebound)", _number(-1.0, False, 1.0)),
    _e("output.tracks", "true", "", "write tracks.vtp (one polyline per particle)", _boolean),
    _e("output.positions", "true", "", "write positions/*.vtp + positions.pvd (animation)",
       _boolean),
    _e("output.hdf5", "true", "", "write tracks.h5 (tracks, final state for restart)",
       _boolean),
    _e("output.maxTrackParticles", "10000", "", "record tracks of at most this many "
       "particles (evenly spaced ids)", _integer(0), "max_track_particles"),
)

_ENTRIES = {e.key: e for e in SCHEMA}
_SECTIONS = ("injection", "particle", "fluid", "output")
_PATCH_ENTRIES = {k.rsplit(".", 1)[-1]: e for k, e in _ENTRIES.items() if
                  k.startswith("patches.")}
_TOP = tuple(k for k in _ENTRIES if "." not in k)


def format_schema(markdown: bool = False) -> str:
    """The table of all ``constant/trackProperties`` entries (key, default, unit, meaning),
    as plain text for ``--help`` or as a Markdown table for the README."""
    rows = [(e.key, e.default if e.default is not None else "(derived)", e.unit, e.help)
            for e in SCHEMA]
    if markdown:
        out = ["| entry | default | unit | meaning |", "|---|---|---|---|"]
        out += [f"| `{k}` | `{d}` | {u} | {h.replace('|', '&#124;')} |" for k, d, u, h in rows]
        return "\n".join(out)
    wk = max(len(r[0]) for r in rows)
    wd = max(len(r[1]) for r in rows)
    wu = max(len(r[2]) for r in rows)
    head = f"{'entry':<{wk}}  {'default':<{wd}}  {'unit':<{wu}}  meaning"
    lines = ["constant/trackProperties entries (all optional):", head, "-" * len(head)]
    lines += [f"{k:<{wk}}  {d:<{wd}}  {u:<{wu}}  {h}" for k, d, u, h in rows]
    return "\n".join(lines)


EXAMPLE_TRACK_PROPERTIES = r"""/*---------------------------*- C++ -*-------------------------*\
  cfpd_foam: particle tracking in a frozen flow.  Every entry is optional;
  the values below are the defaults.  SI units.  `python -m cfpd_foam.config`
  lists all entries.
\*--------------------------------------------------------------*/
FoamFile
{
    version     2.0;
    format      ascii;
    class       dictionary;
    location    "constant";
    object      trackProperties;
}
// * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * //

name            none;       // run folder postProcessing/cfpd/<name>; none: run_001, ...

model           inertial;   // tracer | inertial | brownian
integrator      auto;       // auto | exact | overdamped

nParticles      1000;       // ignored for injection type file (one particle per row)
seed            1;          // same seed -> bit-identical tracks

deltaT          1e-3;       // [s] particle time step
endTime         1;          // [s] stops earlier once every particle has a fate
// writeInterval 1e-2;      // [s] default max((endTime - injection.time)/100, deltaT)
maxSteps        1000000;    // safety: (endTime - injection.time)/deltaT may not exceed it

time            latestTime; // flow time folder to read: latestTime or e.g. 100

temperature     293.15;     // [K]
// gravity      (0 0 -9.81);  // [m/s^2] default: value of constant/g, else (0 0 0)
faxen           true;       // Faxen correction of the drag
rotation        true;       // integrate angular velocities
brownianTorque  true;       // model brownian: rotational Brownian motion too

injection
{
    type        patch;      // patch (flux-weighted) | box (uniform) | file
    patch       inlet;      // type patch
    min         none;       // type box: (xmin ymin zmin) [m]
    max         none;       // type box: (xmax ymax zmax) [m]
    file        "positions.csv";  // type file: CSV x,y,z or .npy (N,3) [m], in the case
    time        0;          // [s] injection time
    velocity    fluid;      // fluid | zero
}

particle
{
    diameter    1e-6;       // [m]
    // diameter { distribution logNormal; median 1e-6; sigma 0.3; min 1e-7; max 1e-5; }
    // diameter { distribution uniform; min 1e-7; max 1e-5; }
    // diameter { distribution normal; mean 1e-6; std 1e-7; min 5e-7; max 2e-6; }
    density     1000;       // [kg/m^3] a number or a distribution like diameter
}

fluid
{
    // rho      1000;       // [kg/m^3] default: constant/transportProperties rho, else 1000
    // mu       1e-3;       // [Pa s]   default: rho * nu of constant/transportProperties
}

patches                     // default: wall -> deposit, symmetry -> rebound, else escape
{
    // wall      { type deposit; }
    // "side.*"  { type rebound; e 0.9; et 1; }    // quoted: a regular expression
    // outlet    { type escape; }
}

output
{
    tracks      true;       // tracks.vtp
    positions   true;       // positions/*.vtp + positions.pvd
    hdf5        true;       // tracks.h5
    maxTrackParticles 10000;
}

// ************************************************************************* //
"""


# --------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------


def _rel(path: Path, case: Path) -> str:
    try:
        return str(path.resolve().relative_to(case.resolve()))
    except ValueError:
        return str(path)


def read_dictionary(path: str | Path) -> dict[str, Any]:
    """Parse an OpenFOAM dictionary file with foamlib into nested Python dicts (no header).

    Raises ConfigError (naming the file) if it cannot be parsed.
    """
    from foamlib import FoamFile

    path = Path(path)
    try:
        d = FoamFile(path).as_dict()
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found.") from None
    except (ValueError, TypeError) as e:
        raise ConfigError(
            f"{path}: cannot parse this OpenFOAM dictionary:\n{e}\n"
            "Check the syntax near that place (every entry ends with ';', braces balance)."
        ) from None
    if None in d:
        raise ConfigError(f"{path}: expected a dictionary of 'keyword value;' entries.")
    return dict(d)


def _parse_override_value(value: Any) -> Any:
    if not isinstance(value, str):
        return value
    from foamlib import FoamFile

    try:
        return FoamFile.loads(f"v {value};")["v"]
    except Exception:  # not OpenFOAM syntax: keep the plain string
        return value


def _split_key(key: str) -> list[str]:
    if key.startswith("patches."):
        rest = key[len("patches."):]
        if "." in rest:
            name, leaf = rest.rsplit(".", 1)
            return ["patches", name, leaf]
        return ["patches", rest]
    return key.split(".")


def apply_overrides(raw: Mapping[str, Any], overrides: Mapping[str, Any] | None
                    ) -> tuple[dict[str, Any], dict[str, Any]]:
    """Apply dotted-key overrides (``{"injection.type": "box", "deltaT": "1e-4"}``) to a
    parsed dictionary.  String values are read with OpenFOAM syntax (``"(0 0 -9.81)"`` is a
    vector).  Returns (new nested dict, {dotted key: value as given}).
    """
    out = copy.deepcopy(dict(raw))
    given: dict[str, Any] = {}
    for key, value in (overrides or {}).items():
        parts = _split_key(str(key))
        if not all(parts):
            raise ConfigError(f"command-line override '{key}': not a valid dotted key "
                              "(e.g. deltaT or injection.type).")
        node = out
        for i, p in enumerate(parts[:-1]):
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = {}
            elif not isinstance(nxt, dict):
                raise ConfigError(
                    f"command-line override '{key}': entry '{'.'.join(parts[: i + 1])}' is a "
                    f"value ({nxt!r}), not a sub-dictionary; override '{'.'.join(parts[: i + 1])}'"
                    " as a whole instead."
                )
            node = nxt
        node[parts[-1]] = _parse_override_value(value)
        given[str(key)] = value
    return out, given


class _Ctx:
    """Where each value came from, for error messages."""

    def __init__(self, file: Path, case: Path, exists: bool, overrides: Mapping[str, Any]):
        self.file = file
        self.case = case
        self.exists = exists
        self.overrides = overrides

    def where(self, key: str) -> str:
        for k, v in self.overrides.items():
            if key == k or key.startswith(k + ".") or k.startswith(key + "."):
                return f"command-line override {k}={v!r}"
        if self.exists:
            return str(self.file)
        return f"{self.file} (file absent: defaults)"

    def fix(self, key: str) -> str:
        src = self.where(key)
        return "Fix the override." if src.startswith("command-line") else (
            f"Fix it in {_rel(self.file, self.case)}.")


def _example(key: str) -> str:
    e = _ENTRIES.get(key)
    if e is None or e.default is None or e.default == "none":
        return ""
    parts = key.split(".")
    inner = f"{parts[-1]} {e.default};"
    for p in reversed(parts[:-1]):
        inner = f"{p} {{ {inner} }}"
    return f" Example: `{inner}`"


def _fail(ctx: _Ctx, key: str, expected: str, got: Any, has_got: bool = True) -> ConfigError:
    got_s = f", got {_show(got)}" if has_got else ""
    return ConfigError(f"{ctx.where(key)}: entry '{key}': expected {expected}{got_s}. "
                       f"{ctx.fix(key)}{_example(key)}")


def _show(x: Any) -> str:
    if isinstance(x, list):
        return "(" + " ".join(map(str, x)) + ")"
    if isinstance(x, tuple):
        return " ".join(map(str, x))
    if isinstance(x, dict):
        return "{ " + " ".join(f"{k} {_show(v)};" for k, v in x.items()) + " }"
    return repr(x) if isinstance(x, str) else str(x)


def _unknown(ctx: _Ctx, key: str, valid: Sequence[str]) -> ConfigError:
    leaf = key.rsplit(".", 1)[-1]
    close = difflib.get_close_matches(leaf, [v.rsplit(".", 1)[-1] for v in valid], n=1)
    mean = f" (did you mean '{close[0]}'?)" if close else ""
    hint = ""
    if leaf.startswith("#"):
        hint = " #include and other directives are not supported here."
    return ConfigError(
        f"{ctx.where(key)}: unknown entry '{key}'{mean}.{hint} Valid entries here: "
        f"{', '.join(valid)}. Remove or rename it ({ctx.fix(key)[:-1].lower()}); "
        "`python -m cfpd_foam.config` lists every entry with its default."
    )


def _parse_entry(ctx: _Ctx, key: str, value: Any, entry: Entry | None = None) -> Any:
    entry = entry or _ENTRIES[key]
    try:
        return entry.parse(value)
    except _Bad as b:
        if b.sub is not None:
            raise _fail(ctx, f"{key}.{b.sub}", b.expected, b.got, b.has_got) from None
        raise _fail(ctx, key, b.expected, value) from None


def _parse_patches(ctx: _Ctx, raw: Any) -> tuple[PatchRule, ...]:
    if not isinstance(raw, Mapping):
        raise _fail(ctx, "patches", "a sub-dictionary { <patch> { type deposit; } ... }", raw)
    rules = []
    for name, spec in raw.items():
        regex = len(name) >= 2 and name[0] == name[-1] == '"'
        pattern = name[1:-1] if regex else name
        key = f"patches.{pattern}"
        if not isinstance(spec, Mapping):
            raise _fail(ctx, key, "a sub-dictionary { type deposit|rebound|escape; e 1; et 1; }",
                        spec)
        if regex:
            try:
                re.compile(pattern)
            except re.error as e:
                raise _fail(ctx, key, f"a valid regular expression ({e})", name) from None
        vals: dict[str, Any] = {}
        for sub, v in spec.items():
            if sub not in _PATCH_ENTRIES:
                raise _unknown(ctx, f"{key}.{sub}", list(_PATCH_ENTRIES))
            e = _PATCH_ENTRIES[sub]
            try:
                vals[sub] = e.parse(v)
            except _Bad as b:
                raise _fail(ctx, f"{key}.{sub}", b.expected, v) from None
        if "type" not in vals:
            raise _fail(ctx, f"{key}.type", "deposit | rebound | escape (required)", None,
                        has_got=False)
        rules.append(PatchRule(pattern, regex, PatchInteraction(**vals), ctx.where(key)))
    return tuple(rules)


def _n_steps(end_time: float, delta_t: float) -> int:
    return max(1, int(math.ceil(end_time / delta_t * (1 - 1e-12))))


def _read_gravity(case: Path) -> tuple[tuple[float, float, float], str]:
    path = case / "constant" / "g"
    if not path.is_file():
        return (0.0, 0.0, 0.0), "gravity (0 0 0): no constant/g and no gravity entry"
    d = read_dictionary(path)
    try:
        g = _vector("m/s^2")(d.get("value"))
    except _Bad as b:
        raise ConfigError(
            f"{path}: entry 'value': expected {b.expected}, got {_show(d.get('value'))}. "
            "Fix constant/g (e.g. `value (0 0 -9.81);`), or set `gravity (0 0 -9.81);` in "
            "constant/trackProperties."
        ) from None
    return g, f"gravity ({' '.join(f'{c:g}' for c in g)}) from constant/g"


def _scalar_of(x: Any) -> Any:
    from foamlib import Dimensioned

    return x.value if isinstance(x, Dimensioned) else x


def _transport_file(case: Path) -> Path | None:
    for name in ("transportProperties", "physicalProperties"):
        p = case / "constant" / name
        if p.is_file():
            return p
    return None


def _read_nu_rho(case: Path) -> tuple[float, float | None, Path]:
    """(nu [m^2/s], rho [kg/m^3] or None, file) from the case's transport properties."""
    from foamlib import Dimensioned, DimensionSet

    path = _transport_file(case)
    if path is None:
        raise ConfigError(
            f"{case / 'constant' / 'transportProperties'}: file not found, so the fluid "
            "viscosity is unknown. Add it to the case (`nu 1e-06;` [m^2/s]), or set "
            "`fluid { rho 1000; mu 1e-3; }` in constant/trackProperties."
        )
    d = read_dictionary(path)
    model = d.get("transportModel", d.get("viscosityModel"))
    if model is not None and model not in ("Newtonian", "constant"):
        raise ConfigError(
            f"{path}: entry 'transportModel': expected Newtonian, got {model!r}; only a "
            "constant viscosity is supported. Set `fluid { mu ...; }` in "
            "constant/trackProperties to choose one."
        )
    if "nu" not in d:
        raise ConfigError(
            f"{path}: entry 'nu' (kinematic viscosity [m^2/s]) not found. Add `nu 1e-06;` "
            "there, or set `fluid { mu 1e-3; }` in constant/trackProperties."
        )
    nu_raw = d["nu"]
    if isinstance(nu_raw, Dimensioned) and nu_raw.dimensions not in (
        DimensionSet(length=2, time=-1), DimensionSet()
    ):
        raise ConfigError(
            f"{path}: entry 'nu': expected dimensions [0 2 -1 0 0 0 0] (m^2/s), got "
            f"{nu_raw.dimensions}. Fix the dimensions (a kinematic viscosity)."
        )
    nu = _scalar_of(nu_raw)
    if not _is_number(nu) or not float(nu) > 0 or not math.isfinite(float(nu)):
        raise ConfigError(
            f"{path}: entry 'nu': expected a positive number [m^2/s], got {_show(nu)}. "
            "Write it as `nu 1e-06;` or `nu [0 2 -1 0 0 0 0] 1e-06;`."
        )
    rho = None
    for key in ("rho", "rhoInf"):
        if key in d:
            r = _scalar_of(d[key])
            if not _is_number(r) or not float(r) > 0 or not math.isfinite(float(r)):
                raise ConfigError(
                    f"{path}: entry '{key}': expected a positive density [kg/m^3], got "
                    f"{_show(r)}. Fix it, or set `fluid {{ rho 1000; }}` in "
                    "constant/trackProperties."
                )
            rho = float(r)
            break
    return float(nu), rho, path


def read_transport(case_dir: str | Path) -> tuple[float, float, str]:
    """Fluid properties from the case's ``constant/transportProperties``.

    Reads ``nu`` [m^2/s] (``nu 1e-06;`` or ``nu [0 2 -1 0 0 0 0] 1e-06;``) and ``rho`` or
    ``rhoInf`` [kg/m^3] if present (else 1000, water, with a note).  Falls back to
    ``constant/physicalProperties`` (newer OpenFOAM).

    Returns:
        (rho [kg/m^3], mu = rho * nu [Pa s], a one-line description of the source).
    Raises:
        ConfigError if the file is missing or malformed.
    """
    case = Path(case_dir)
    nu, rho, path = _read_nu_rho(case)
    rel = _rel(path, case)
    if rho is None:
        return (_WATER_RHO, _WATER_RHO * nu,
                f"nu = {nu:g} m^2/s from {rel}; rho not given there, assumed "
                f"{_WATER_RHO:g} kg/m^3 (set fluid {{ rho ...; }} to change)")
    return rho, rho * nu, f"nu = {nu:g} m^2/s and rho = {rho:g} kg/m^3 from {rel}"


def _fluid(ctx: _Ctx, rho: float | None, mu: float | None) -> FluidConfig:
    here = _rel(ctx.file, ctx.case)
    if rho is not None and mu is not None:
        return FluidConfig(rho, mu, f"rho = {rho:g} kg/m^3, mu = {mu:g} Pa s from {here}")
    if mu is None:
        nu, rho_t, path = _read_nu_rho(ctx.case)
        if rho is not None:
            return FluidConfig(rho, rho * nu, f"rho = {rho:g} kg/m^3 from {here}, nu = "
                               f"{nu:g} m^2/s from {_rel(path, ctx.case)}")
        r, m, src = read_transport(ctx.case)
        return FluidConfig(r, m, src)
    # mu given, rho not
    path = _transport_file(ctx.case)
    rho_t = _read_nu_rho(ctx.case)[1] if path is not None else None
    if rho_t is None:
        return FluidConfig(_WATER_RHO, mu, f"mu = {mu:g} Pa s from {here}; rho assumed "
                           f"{_WATER_RHO:g} kg/m^3 (set fluid {{ rho ...; }} to change)")
    return FluidConfig(rho_t, mu, f"mu = {mu:g} Pa s from {here}, rho = {rho_t:g} kg/m^3 "
                       f"from {_rel(path, ctx.case)}")  # type: ignore[arg-type]


def load_config(case_dir: str | Path, overrides: Mapping[str, Any] | None = None,
                path: str | Path | None = None) -> TrackConfig:
    """Read, complete and validate the run settings of a case.

    Args:
        case_dir: the OpenFOAM case directory.
        overrides: command-line overrides, dotted keys -> values (strings are read with
            OpenFOAM syntax, e.g. ``{"deltaT": "1e-4", "gravity": "(0 0 -9.81)"}``).
        path: the settings file; default ``<case_dir>/constant/trackProperties``.  A missing
            file means all defaults.
    Returns:
        A frozen ``TrackConfig`` (SI units).
    Raises:
        ConfigError naming the file, the entry, what was expected and what to do.
    """
    case = Path(case_dir)
    if not case.is_dir():
        raise ConfigError(f"{case}: case directory not found. Give the path of an OpenFOAM "
                          "case (the folder holding constant/ and system/).")
    file = Path(path) if path is not None else case / TRACK_PROPERTIES
    exists = file.is_file()
    raw = read_dictionary(file) if exists else {}
    raw, given = apply_overrides(raw, overrides)
    ctx = _Ctx(file, case, exists, given)
    notes: list[str] = [] if exists else [f"{_rel(file, case)} not found: using defaults"]

    vals: dict[str, Any] = {}
    patches: tuple[PatchRule, ...] = ()
    sections = [*_SECTIONS, "patches"]
    valid_top = [*_TOP, *sections]
    for key, value in raw.items():
        if key == "patches":
            patches = _parse_patches(ctx, value)
        elif key in _SECTIONS:
            valid = [k for k in _ENTRIES if k.startswith(key + ".")]
            if not isinstance(value, Mapping):
                raise _fail(ctx, key, f"a sub-dictionary {key} {{ ... }} with entries "
                            + ", ".join(v.split(".")[1] for v in valid), value)
            for sub, v in value.items():
                dotted = f"{key}.{sub}"
                if dotted not in _ENTRIES:
                    raise _unknown(ctx, dotted, valid)
                vals[dotted] = _parse_entry(ctx, dotted, v)
        elif key in _ENTRIES:
            vals[key] = _parse_entry(ctx, key, value)
        else:
            raise _unknown(ctx, str(key), valid_top)

    def get(key: str) -> Any:
        if key in vals:
            return vals[key]
        e = _ENTRIES[key]
        if e.default is None:
            return None
        from foamlib import FoamFile

        return e.parse(FoamFile.loads(f"v {e.default};")["v"])

    delta_t, end_time, t_inject = get("deltaT"), get("endTime"), get("injection.time")
    duration = end_time - t_inject
    if duration < delta_t * (1 - 1e-9):
        what = "'deltaT'" if t_inject == 0 else "'injection.time' + 'deltaT'"
        raise ConfigError(
            f"{ctx.where('endTime')}: entry 'endTime' ({end_time:g} s) must be >= {what} "
            f"({t_inject + delta_t:g} s). {ctx.fix('endTime')} Increase endTime or decrease "
            "deltaT."
        )
    max_steps = get("maxSteps")
    if _n_steps(duration, delta_t) > max_steps:
        raise ConfigError(
            f"{ctx.where('maxSteps')}: entries ('endTime' - 'injection.time') / 'deltaT' = "
            f"{duration:g} / {delta_t:g} = {_n_steps(duration, delta_t)} steps exceed "
            f"'maxSteps' ({max_steps}). Raise maxSteps if you mean it, or increase deltaT or "
            "decrease endTime."
        )
    write_interval = get("writeInterval")
    if write_interval is None:
        write_interval = max(duration / 100.0, delta_t)
    elif write_interval < delta_t * (1 - 1e-9):
        raise ConfigError(
            f"{ctx.where('writeInterval')}: entry 'writeInterval' ({write_interval:g} s) must "
            f"be >= 'deltaT' ({delta_t:g} s). {ctx.fix('writeInterval')}"
        )

    gravity = get("gravity")
    if gravity is None:
        gravity, note = _read_gravity(case)
        notes.append(note)

    fluid = _fluid(ctx, get("fluid.rho"), get("fluid.mu"))
    notes.append("fluid: " + fluid.source)

    injection = _injection(ctx, {k.split(".", 1)[1]: get(k) for k in _ENTRIES
                                 if k.startswith("injection.")})
    particle = ParticleConfig(get("particle.diameter"), get("particle.density"))
    output = OutputConfig(**{_ENTRIES[k].attr: get(k) for k in _ENTRIES
                             if k.startswith("output.")})
    top = {_ENTRIES[k].attr: get(k) for k in _TOP}
    top.update(delta_t=delta_t, end_time=end_time, write_interval=write_interval,
               max_steps=max_steps, gravity=gravity)
    return TrackConfig(
        **top, injection=injection, particle=particle, fluid=fluid, patches=patches,
        output=output, case=case, source=str(file) if exists else "defaults",
        notes=tuple(notes),
    )


def _injection(ctx: _Ctx, v: dict[str, Any]) -> InjectionConfig:
    kind = v["type"]
    path = None
    if kind == "box":
        for k in ("min", "max"):
            if v[k] is None:
                raise _fail(ctx, f"injection.{k}", "a vector (x y z) [m] when injection.type "
                            "is box", None, has_got=False)
        lo, hi = np.array(v["min"]), np.array(v["max"])
        if not np.all(lo < hi):
            raise ConfigError(
                f"{ctx.where('injection.max')}: entries 'injection.min' {_show(list(lo))} and "
                f"'injection.max' {_show(list(hi))}: expected min < max in x, y and z. "
                f"{ctx.fix('injection.max')}"
            )
    if kind == "file":
        path = Path(v["file"])
        if not path.is_absolute():
            path = ctx.case / path
        if path.suffix.lower() not in POSITION_FILE_SUFFIXES:
            raise _fail(ctx, "injection.file", "a .csv, .txt or .npy file", v["file"])
        if not path.is_file():
            raise _fail(ctx, "injection.file", f"an existing file (relative to the case "
                        f"{ctx.case}); {path} does not exist", v["file"])
    return InjectionConfig(path=path, **v)


# --------------------------------------------------------------------------------------
# Particle property distributions
# --------------------------------------------------------------------------------------


def _std_normal_bounds(d: Distribution) -> tuple[float, float, float, float]:
    """(loc, scale, a, b): x = transform(loc + scale * z), z in [a, b] standard normal."""
    if d.distribution == "logNormal":
        loc, scale = math.log(d.median), d.sigma  # type: ignore[arg-type]
        lo = math.log(d.min) if d.min else -math.inf
        hi = math.log(d.max) if d.max is not None else math.inf
    else:  # normal; truncated below at 0 (a positive property) unless min is given
        loc, scale = d.mean, d.std  # type: ignore[assignment]
        lo = d.min if d.min is not None else 0.0
        hi = d.max if d.max is not None else math.inf
    return loc, scale, (lo - loc) / scale, (hi - loc) / scale  # type: ignore[operator]


def _truncated_mass(d: Distribution) -> float:
    from scipy.special import ndtr

    _, _, a, b = _std_normal_bounds(d)
    return float(ndtr(b) - ndtr(a))


def sample_property(spec: Distribution | float, n: int, rng: np.random.Generator
                    ) -> np.ndarray:
    """Draw ``n`` values of a particle property (SI units) from ``spec``.

    ``spec`` is a number (every particle gets it) or a ``Distribution``: fixed, logNormal
    (median, sigma of ln x), uniform (min, max) or normal (mean, std; truncated below at 0
    unless min is given), each optionally truncated to [min, max] by inverse-CDF sampling
    (exactly one uniform draw per particle, so results are reproducible for a seed).

    Returns (n,) float64.
    """
    from scipy.special import ndtr, ndtri

    if not isinstance(spec, Distribution):
        return np.full(n, float(spec))
    d = spec
    if d.distribution == "fixed":
        return np.full(n, float(d.value))  # type: ignore[arg-type]
    u = rng.random(n)
    if d.distribution == "uniform":
        return d.min + (d.max - d.min) * u  # type: ignore[operator]
    loc, scale, a, b = _std_normal_bounds(d)
    pa, pb = ndtr(a), ndtr(b)
    z = ndtri(pa + (pb - pa) * u)
    z = np.clip(z, a, b)
    x = loc + scale * z
    return np.exp(x) if d.distribution == "logNormal" else x


# --------------------------------------------------------------------------------------
# Patch interactions
# --------------------------------------------------------------------------------------


def default_interaction(patch_type: str) -> PatchInteraction:
    """Default interaction for an OpenFOAM patch type: wall -> deposit; symmetry,
    symmetryPlane, wedge -> rebound (e = et = 1); anything else (patch, ...) -> escape."""
    if patch_type == "wall":
        return PatchInteraction("deposit")
    if patch_type in _SYMMETRY_TYPES:
        return PatchInteraction("rebound", 1.0, 1.0)
    return PatchInteraction("escape")


def patch_interactions(cfg: TrackConfig, patch_names: Sequence[str],
                       patch_types: Sequence[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-patch interaction arrays for the mesh's patches.

    A ``patches`` entry naming a patch exactly wins; otherwise the last quoted (regex)
    entry that matches the whole name; otherwise the default for the patch type (see
    ``default_interaction``).

    Args:
        cfg: the run settings.
        patch_names: (P,) boundary patch names of the mesh, in patch-index order.
        patch_types: (P,) their OpenFOAM types (wall, patch, symmetry, ...).
    Returns:
        kind (P,) int8 of DEPOSIT / REBOUND / ESCAPE, e_n (P,) and e_t (P,) float64
        restitution coefficients.
    Raises:
        ConfigError if a ``patches`` entry matches no patch of the mesh.
    """
    names = list(patch_names)
    types = list(patch_types)
    if len(names) != len(types):
        raise ValueError("patch_names and patch_types must have the same length")
    listing = ", ".join(f"{n} ({t})" for n, t in zip(names, types, strict=True))
    chosen: list[PatchInteraction | None] = [None] * len(names)
    exact = [False] * len(names)
    for rule in cfg.patches:
        hits = [i for i, n in enumerate(names) if (re.fullmatch(rule.pattern, n) if rule.regex
                                                   else n == rule.pattern)]
        if not hits:
            what = f'"{rule.pattern}"' if rule.regex else rule.pattern
            close = difflib.get_close_matches(rule.pattern, names, n=1)
            mean = f" (did you mean '{close[0]}'?)" if close else ""
            raise ConfigError(
                f"{rule.where}: entry 'patches.{what}' matches no patch of the mesh{mean}. "
                f"The mesh has: {listing}. Rename or remove the entry."
            )
        for i in hits:
            if not rule.regex:
                chosen[i], exact[i] = rule.interaction, True
            elif not exact[i]:
                chosen[i] = rule.interaction
    inter = [c if c is not None else default_interaction(t) for c, t in
             zip(chosen, types, strict=True)]
    kind = np.array([PATCH_KINDS[p.type] for p in inter], dtype=np.int8)
    e_n = np.array([p.e for p in inter], dtype=np.float64)
    e_t = np.array([p.et for p in inter], dtype=np.float64)
    return kind, e_n, e_t


def check_injection_patch(cfg: TrackConfig, patch_names: Sequence[str]) -> None:
    """Raise ConfigError if ``injection.type`` is patch and ``injection.patch`` is not one of
    the mesh's ``patch_names``."""
    if cfg.injection.type != "patch" or cfg.injection.patch in patch_names:
        return
    close = difflib.get_close_matches(cfg.injection.patch, list(patch_names), n=1)
    mean = f" (did you mean '{close[0]}'?)" if close else ""
    where = cfg.source if cfg.source != "defaults" else f"{cfg.case / TRACK_PROPERTIES} (absent)"
    raise ConfigError(
        f"{where}: entry 'injection.patch': expected one of the mesh's patches "
        f"({', '.join(patch_names)}), got {cfg.injection.patch!r}{mean}. Set "
        "`injection { patch <name>; }` in constant/trackProperties."
    )


def config_as_dict(cfg: TrackConfig) -> dict[str, Any]:
    """The settings as a JSON-able nested dict (for HDF5 attributes and summary.json)."""

    def conv(x: Any) -> Any:
        if is_dataclass(x):
            return {f.name: conv(getattr(x, f.name)) for f in fields(x)}
        if isinstance(x, (list, tuple)):
            return [conv(i) for i in x]
        if isinstance(x, Path):
            return str(x)
        return x

    return conv(cfg)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m cfpd_foam.config [--markdown | --example]``: print the entry table."""
    args = list(sys.argv[1:] if argv is None else argv)
    if "--example" in args:
        print(EXAMPLE_TRACK_PROPERTIES, end="")
    else:
        print(format_schema(markdown="--markdown" in args))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
