"""The fluid and gravity of a case: ``constant/transportProperties`` and ``constant/g``.

``read_transport`` gives the density and the dynamic viscosity (``nu`` and, if given,
``rho``/``rhoInf``; ``constant/physicalProperties`` of newer OpenFOAM versions too),
``read_gravity`` the gravitational acceleration.  Mistakes raise
``settings_types.ConfigError`` naming the file, the entry and what to do, since the user
fixes them like the settings (or overrides them in ``constant/trackProperties``).
SI units.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..settings_types import Bad, ConfigError, is_number, read_dictionary, rel, show, vector

WATER_RHO = 1000.0  # [kg/m^3], used when the case does not give the fluid density


def read_gravity(case: Path) -> tuple[tuple[float, float, float], str]:
    """(g [m/s^2], a one-line note of the source) from ``constant/g``; (0 0 0) without it.

    Raises:
        ConfigError if its ``value`` is not a vector.
    """
    path = case / "constant" / "g"
    if not path.is_file():
        return (0.0, 0.0, 0.0), "gravity (0 0 0): no constant/g and no gravity entry"
    d = read_dictionary(path)
    try:
        g = vector("m/s^2")(d.get("value"))
    except Bad as b:
        raise ConfigError(
            f"{path}: entry 'value': expected {b.expected}, got {show(d.get('value'))}. "
            "Fix constant/g (e.g. `value (0 0 -9.81);`), or set `gravity (0 0 -9.81);` in "
            "constant/trackProperties."
        ) from None
    return g, f"gravity ({' '.join(f'{c:g}' for c in g)}) from constant/g"


def _scalar_of(x: Any) -> Any:
    from foamlib import Dimensioned

    return x.value if isinstance(x, Dimensioned) else x


def transport_file(case: Path) -> Path | None:
    """``constant/transportProperties``, else ``constant/physicalProperties``, else None."""
    for name in ("transportProperties", "physicalProperties"):
        p = case / "constant" / name
        if p.is_file():
            return p
    return None


def read_nu_rho(case: Path) -> tuple[float, float | None, Path]:
    """(nu [m^2/s], rho [kg/m^3] or None, file) from the case's transport properties.

    Raises:
        ConfigError if the file is missing, the model is not Newtonian, or nu or rho is
        missing or wrong.
    """
    from foamlib import Dimensioned, DimensionSet

    path = transport_file(case)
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
    if not is_number(nu) or not float(nu) > 0 or not math.isfinite(float(nu)):
        raise ConfigError(
            f"{path}: entry 'nu': expected a positive number [m^2/s], got {show(nu)}. "
            "Write it as `nu 1e-06;` or `nu [0 2 -1 0 0 0 0] 1e-06;`."
        )
    rho = None
    for key in ("rho", "rhoInf"):
        if key in d:
            r = _scalar_of(d[key])
            if not is_number(r) or not float(r) > 0 or not math.isfinite(float(r)):
                raise ConfigError(
                    f"{path}: entry '{key}': expected a positive density [kg/m^3], got "
                    f"{show(r)}. Fix it, or set `fluid {{ rho 1000; }}` in "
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
    nu, rho, path = read_nu_rho(case)
    where = rel(path, case)
    if rho is None:
        return (WATER_RHO, WATER_RHO * nu,
                f"nu = {nu:g} m^2/s from {where}; rho not given there, assumed "
                f"{WATER_RHO:g} kg/m^3 (set fluid {{ rho ...; }} to change)")
    return rho, rho * nu, f"nu = {nu:g} m^2/s and rho = {rho:g} kg/m^3 from {where}"
