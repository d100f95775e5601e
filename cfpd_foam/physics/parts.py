"""Declarations shared by every physics part: parameters, needs, registries.

A *part* is a small numba-compiled function plus a declaration of what it needs and of
its parameters.  The declaration is written once and feeds the settings schema
(``config``), ``python -m cfpd_foam.config --example``, the README table and the error
messages ("valid names are ..."); the function is folded into the stepping kernels by
``cfpd_foam.drivers.build``.  Registering is by subclassing (``__init_subclass__``), in
the spirit of OpenFOAM's run-time selection tables.

Force and torque terms (Q^p of Eq. 8) share one kernel signature, so that any set of them
can be summed into one function::

    kernel(par, a, m, rho_p, rho_f, mu, vx, vy, vz, wx, wy, wz, ux, uy, uz, G)
        -> (fx, fy, fz, tx, ty, tz)

    par      the term's packed parameters (``pack``), indexed par[0], par[1], ... (the
             kernels receive them as a tuple of P floats)
    a, m     radius [m], mass [kg]; rho_p particle density [kg/m^3]
    rho_f    fluid density [kg/m^3]; mu dynamic viscosity [Pa s]
    v, w     particle velocity [m/s] and angular velocity [rad/s]
    u        fluid velocity U at the centre [m/s] (without the Faxen term)
    G        9-tuple, G[3 i + j] = dU_i/dx_j [1/s] at the centre (zeros unless a term of
             the run declares ``"gradU"`` in ``needs``)
    returns  force [N] and torque [N m] on the particle

Terms are evaluated with the state at the start of the step and held fixed over it
(they enter the drift velocity w = U + F / beta of the exact update).  A term that
depends on the particle's constants only (``constant = True``, e.g. gravity) is evaluated
once per particle and run (zeros for v, w, u and G), like OpenFOAM's explicit source Su.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

# what a part may ask the flow sample for
NEEDS = frozenset({"U", "gradU", "lapU", "Omega"})


@dataclass(frozen=True)
class Param:
    """One parameter of a part, as it appears in ``constant/trackProperties``.

    ``name`` is the entry inside the part's sub-dictionary, ``default`` the value as
    written in the dictionary (None: required), ``unit`` SI, ``help`` one line,
    ``parse`` the validator (takes the parsed dictionary value, returns the Python value,
    raises ``settings_types.Bad`` with what was expected).
    """

    name: str
    default: str | None
    unit: str
    help: str
    parse: Callable[[Any], Any] = field(repr=False, compare=False)


@dataclass(frozen=True)
class RunContext:
    """What a part may use to pack its parameters: the fluid and the gravity vector."""

    rho_f: float        # [kg/m^3]
    mu: float           # [Pa s]
    gravity: tuple      # (3,) [m/s^2]
    temperature: float  # [K]


class ForceTerm:
    """Base of the force and torque terms; subclasses register themselves.

    Class attributes of a subclass:
        name:    registry name, the entry ``forces.<name>`` of trackProperties
        help:    one line for the schema table
        default_on: whether the term is on when the dictionary does not say
        models:  models the term applies to (others: it is off and may not be switched on)
        needs:   subset of NEEDS the kernel reads
        constant: the force depends on a, m, rho_p and the fluid only (evaluated once)
        params:  tuple of Param
        kernel:  the numba function (signature in the module docstring), inline="always"
    """

    name: ClassVar[str]
    help: ClassVar[str]
    default_on: ClassVar[bool] = False
    models: ClassVar[tuple[str, ...]] = ("inertial", "brownian")
    needs: ClassVar[frozenset[str]] = frozenset({"U"})
    constant: ClassVar[bool] = False
    params: ClassVar[tuple[Param, ...]] = ()
    kernel: ClassVar[Any]

    registry: ClassVar[dict[str, type[ForceTerm]]] = {}

    def __init_subclass__(cls, **kw: Any) -> None:
        super().__init_subclass__(**kw)
        if not isinstance(cls.__dict__.get("name"), str):
            raise TypeError(f"{cls.__qualname__}: a ForceTerm needs a 'name'")
        if cls.name in ForceTerm.registry:
            raise TypeError(f"force term {cls.name!r} registered twice")
        bad = set(cls.needs) - NEEDS
        if bad:
            raise TypeError(f"{cls.__qualname__}: unknown needs {sorted(bad)}")
        ForceTerm.registry[cls.name] = cls

    @classmethod
    def pack(cls, values: Mapping[str, Any], ctx: RunContext) -> np.ndarray:
        """The (P,) float64 parameter vector for the kernel from the parsed ``values``
        (one per Param, by name).  Default: the numeric parameters in declaration order."""
        return np.array([float(values[p.name]) for p in cls.params], dtype=np.float64)


def force_terms() -> dict[str, type[ForceTerm]]:
    """All registered force terms by name (importing the bundled ones first)."""
    from . import forces  # noqa: F401  (registers the bundled terms)

    return dict(ForceTerm.registry)


class DragCorrection:
    """Base of the corrections of the Stokes drag; subclasses register themselves.

    The drag on a sphere is beta (U_f - v) with beta = 6 pi mu a f / Cc: the Stokes value
    times corrections.  A correction is either a constant factor per particle
    (``per_step = False``, e.g. Cunningham's slip correction 1/Cc, which depends on the
    radius only: it enters the per-particle coefficient table of the exact update, so the
    update stays exact for any dt / tau_p), or a factor that depends on the slip and is
    re-evaluated at the start of every step (``per_step = True``, e.g. Schiller-Naumann's
    f(Re_p)): the drag is linearised about the slip at the start of the step, beta_eff =
    f beta, and the step's update coefficients are recomputed for beta_eff.

    Class attributes of a subclass:
        name:       registry name, the entry ``drag.<name>`` of trackProperties
        help:       one line for the schema table
        default_on: whether it is on when the dictionary does not say
        models:     models it applies to
        per_step:   see above
        params:     tuple of Param
    A constant correction implements ``factor``; a per-step one is compiled into the
    stepping kernels (``drivers.build``, switch ``DRAG_SN``).
    """

    name: ClassVar[str]
    help: ClassVar[str]
    default_on: ClassVar[bool] = False
    models: ClassVar[tuple[str, ...]] = ("inertial", "brownian")
    per_step: ClassVar[bool] = False
    params: ClassVar[tuple[Param, ...]] = ()

    registry: ClassVar[dict[str, type[DragCorrection]]] = {}

    def __init_subclass__(cls, **kw: Any) -> None:
        super().__init_subclass__(**kw)
        if not isinstance(cls.__dict__.get("name"), str):
            raise TypeError(f"{cls.__qualname__}: a DragCorrection needs a 'name'")
        if cls.name in DragCorrection.registry:
            raise TypeError(f"drag correction {cls.name!r} registered twice")
        DragCorrection.registry[cls.name] = cls

    @classmethod
    def factor(cls, values: Mapping[str, Any], ctx: RunContext, a: np.ndarray) -> np.ndarray:
        """(N,) factor multiplying the translational resistance 6 pi mu a of particles of
        radius a (N,) [m], from the parsed parameter ``values`` (constant corrections)."""
        return np.ones_like(np.asarray(a, dtype=np.float64))


def drag_corrections() -> dict[str, type[DragCorrection]]:
    """All registered drag corrections by name (importing the bundled ones first)."""
    from . import resistance  # noqa: F401  (registers the bundled corrections)

    return dict(DragCorrection.registry)
