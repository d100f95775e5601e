"""What a particle does on each boundary patch: the one place that decides.

Each patch of the mesh gets one action (``particles.DEPOSIT``, ``REBOUND``, ``ESCAPE``,
``REFLECT``) and the restitution coefficients of a rebound.  A ``patches`` entry of
``constant/trackProperties`` (``config.PatchRule``) naming the patch wins; otherwise the
last quoted (regex) entry matching the whole name; otherwise the default for the patch:

- ``wall``: deposit (the surface of the particle touches it and sticks);
- ``symmetry``, ``symmetryPlane``: rebound, e = et = 1 (a mirror);
- ``cyclic``, ``cyclicAMI``, and the two ``wedge`` patches of an axisymmetric case:
  cyclic (always: the particle crosses to the partner patch, turned about the wedge
  axis for a wedge, ``cfpd_foam.cyclic``; a ``patches`` entry naming one is refused); a
  wedge patch that is not one of exactly two rebounds as a mirror;
- any other (open) patch: escape if the net volumetric flux through it leaves the domain
  or is about zero (an outlet), reflect if it enters (an inlet): a particle whose centre
  crosses an inlet, e.g. a Brownian one diffusing upstream, is mirrored back into the
  domain, since the fluid upstream would carry it back in.

The fluxes come from the vertex velocities on the patch faces (``patch_fluxes``, the same
face flux as the flux-weighted injection, ``face_inflow``).
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Sequence

import numpy as np

from .config import PatchInteraction, PatchRule
from .cyclic import coupled_mask
from .particles import CYCLIC, DEPOSIT, PATCH_ACTIONS, REBOUND, REFLECT
from .settings_types import ConfigError

# OpenFOAM patch types whose default action is a specular rebound (e = et = 1).
SYMMETRY_TYPES = ("symmetry", "symmetryPlane", "wedge")

# a net patch flux below this fraction of the domain's throughput counts as zero
ZERO_FLUX_TOL = 1e-3


def face_inflow(mesh, U_vert: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) volume flux into the domain through boundary faces ``faces`` [m^3/s].

    With U linear over each triangle, the flux is area * (mean vertex U) . n_in
    (``mesh.bface_normal`` points into the fluid); negative where the flow leaves.
    """
    faces = np.asarray(faces, dtype=np.int64)
    x = mesh.bface_xyz[faces].reshape(-1, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), axis=1)
    un = np.einsum("fkj,fj->fk", U_vert[mesh.bfaces[faces]], mesh.bface_normal[faces])
    return area * un.mean(axis=1)


def patch_fluxes(mesh, U_vert: np.ndarray) -> np.ndarray:
    """(P,) net volumetric flux out of the domain through each patch [m^3/s] (outward
    positive: an outlet > 0, an inlet < 0, a no-slip wall 0), from the vertex velocities
    ``U_vert`` (V, 3) [m/s] of a TetMesh ``mesh``."""
    q_in = face_inflow(mesh, U_vert, np.arange(mesh.bface_patch.shape[0]))
    return -np.bincount(mesh.bface_patch, weights=q_in, minlength=len(mesh.patch_names))


def inflow_patches(patch_flux: Sequence[float]) -> np.ndarray:
    """(P,) bool: the net flux enters the domain through the patch, by more than
    ``ZERO_FLUX_TOL`` of the throughput (half the sum of |flux| over the patches)."""
    q = np.asarray(patch_flux, dtype=np.float64)
    throughput = 0.5 * float(np.abs(q).sum())
    return q < -ZERO_FLUX_TOL * throughput if throughput > 0 else np.zeros(q.shape, bool)


def default_interaction(patch_type: str, inflow: bool = False) -> PatchInteraction:
    """Default action for an OpenFOAM patch type: wall -> deposit; symmetry,
    symmetryPlane, wedge -> rebound (e = et = 1); any other (patch, ...) -> reflect if the
    flow enters the domain through it (``inflow``, see ``inflow_patches``), else escape."""
    if patch_type == "wall":
        return PatchInteraction("deposit")
    if patch_type in SYMMETRY_TYPES:
        return PatchInteraction("rebound", 1.0, 1.0)
    return PatchInteraction("reflect" if inflow else "escape")


def patch_interactions(rules: Sequence[PatchRule], patch_names: Sequence[str],
                       patch_types: Sequence[str], patch_flux: Sequence[float]
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-patch action arrays for the mesh's patches.

    A rule naming a patch exactly wins; otherwise the last quoted (regex) rule that
    matches the whole name; otherwise ``default_interaction`` of the patch type and flux.

    Args:
        rules: the ``patches`` entries (``TrackConfig.patches``).
        patch_names: (P,) boundary patch names of the mesh, in patch-index order.
        patch_types: (P,) their OpenFOAM types (wall, patch, symmetry, ...).
        patch_flux: (P,) net flux out of the domain through each patch [m^3/s]
            (``patch_fluxes``); zeros if unknown (open patches then escape).
    Returns:
        action (P,) int8 of particles.DEPOSIT / REBOUND / ESCAPE / REFLECT / CYCLIC, e_n (P,) and
        e_t (P,) float64 restitution coefficients (1 for reflect: a mirror).
    Raises:
        ConfigError if a rule matches no patch of the mesh.
    """
    names = list(patch_names)
    types = list(patch_types)
    if len(names) != len(types) or len(names) != len(patch_flux):
        raise ValueError("patch_names, patch_types and patch_flux must have the same length")
    listing = ", ".join(f"{n} ({t})" for n, t in zip(names, types, strict=True))
    cyclic = coupled_mask(types)
    chosen: list[PatchInteraction | None] = [None] * len(names)
    exact = [False] * len(names)
    for rule in rules:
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
            if cyclic[i]:
                if not rule.regex:
                    raise ConfigError(
                        f"{rule.where}: entry 'patches.{rule.pattern}': patch "
                        f"'{names[i]}' is {types[i]}: a particle crossing it always enters "
                        "through its partner patch. Remove the entry.")
                continue
            if not rule.regex:
                chosen[i], exact[i] = rule.interaction, True
            elif not exact[i]:
                chosen[i] = rule.interaction
    # the flux through a cyclic pair stays in the domain: not part of the throughput
    inflow = inflow_patches(np.where(cyclic, 0.0, np.asarray(patch_flux, np.float64)))
    inter = [c if c is not None else default_interaction(t, bool(f)) for c, t, f in
             zip(chosen, types, inflow, strict=True)]
    action = np.array([PATCH_ACTIONS[p.type] for p in inter], dtype=np.int8)
    e_n = np.array([p.e for p in inter], dtype=np.float64)
    e_t = np.array([p.et for p in inter], dtype=np.float64)
    action[cyclic] = CYCLIC
    e_n[action == REFLECT] = 1.0
    e_t[action == REFLECT] = 1.0
    return action, e_n, e_t


def contact_mask(action: np.ndarray) -> np.ndarray:
    """(P,) bool: patches that a particle's surface can touch (deposit, rebound), i.e. the
    patches of the wall lists; escape and reflect act on the centre only."""
    action = np.asarray(action)
    return (action == DEPOSIT) | (action == REBOUND)
