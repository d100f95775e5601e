"""Drivers: step particles through the frozen flow with the run's physics parts.

``setup_run`` gathers what the kernels need for a run (schemes, the per-particle step
coefficients from the resistance part, the packed force terms, the patch table, the wall
lists, the per-particle skin and counters); ``advance`` moves the particles by a number
of steps with the *fused* driver (each particle's steps back to back: the fast path for
non-interacting particles) or the *lockstep* driver (all particles one step at a time,
the seam for interactions).  Both run the same compiled phases (``kernels``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

from ..cyclic import CyclicTable, identity_table
from ..integrators.ou import SCHEME_EXACT, SCHEME_OVERDAMPED, SCHEME_TRACER, SCHEME_VERLET
from ..integrators.verlet import verlet_half_kick
from ..mesh import wall_candidates, wall_face_bounds
from ..particles import ACTIVE, CYCLIC, SOLID_SPHERE_J, ParticleSet
from ..patches import contact_mask, patch_interactions
from ..physics.parts import RunContext, force_terms
from .build import KernelSpec, kernels_for, spec_for
from .hydro_inertial import hydro_inertial_forces
from .interactions import (
    CollisionSetup,
    HydroSetup,
    PairSetup,
    WallForceSetup,
    collide_step,
    hydro_forces,
    pair_forces,
    wall_forces,
)
from .kernels import (
    C_NOISE,
    C_NOISE_R,
    C_RE1,
    N_COEF,
    N_STATS,
    STAT_NAMES,
    order_by_cell,
    step_coefficients,
)

DRIVERS = ("fused", "lockstep")

__all__ = ["DRIVERS", "CollisionSetup", "HydroSetup", "PairSetup", "RunSetup", "N_STATS",
           "WallForceSetup", "STAT_NAMES", "advance", "advance_particles", "coefficient_kT",
           "pack_terms", "setup_run"]


@dataclass
class RunSetup:
    """Per-run inputs of the kernels (SI units; N particles, P patches).

    dt [s], kT [J], rho_f [kg/m^3], mu [Pa s], J = I / (m a^2); faxen, rotation switches;
    scheme (N,) int8; coef (N, N_COEF) step coefficients; terms {name: (k,) packed
    parameters}, par their concatenation; patch_action / patch_en / patch_et (P,);
    wall_ptr / wall_idx wall lists for radius wall_reach [m], wall_bounds (B, 6);
    gap (N,) the wall skin [m]; stats (N, N_STATS) counters; driver 'fused' | 'lockstep';
    drag_factor (N,) the constant drag corrections (1 / Cc); schiller_naumann: the
    per-step finite-Re drag correction.
    plane_axis: -1 (3-D), or the axis (0, 1, 2) normal to a 2-D case's plane, along which
    every step's displacement and velocity are zeroed.
    pairs: the pair force terms, walls: the sphere-wall force terms (DLVO),
    collisions: particle-particle collisions, hydro: the
    many-body hydrodynamics (None: off; each needs the lockstep driver; hydro needs all
    particles overdamped, or all exact: inertia resolved, ``hydro_inertial``; kT is then
    its Brownian energy, the kernels' own noise being off); verlet_forces: (N, 6) the
    pair and wall forces [N, N m] at the particles' current state, in index order, kept
    between calls of a velocity-Verlet run (its next first kick; NaN until a step has
    computed them, allocated here for a Verlet run, so that the setups of shortened
    steps, ``dataclasses.replace`` copies, share it);
    cyclic: the cyclic pairs (``cyclic.cyclic_table``; None: the mesh has none);
    wall_kept: (N, 6) the fused wall-hindrance step's nearest wall face of each particle,
    kept between calls (allocated here for such a run; a cache, not state: a particle
    moved since is searched again);
    interaction_stats: their counters
    (pair_collisions, max_overlap relative to a_i + a_j, collisions_uncorrected,
    max_candidate_pairs; with soft contacts max_contact_overlap relative to a_i + a_j
    and max_wall_overlap relative to a).
    """

    dt: float
    kT: float
    rho_f: float
    mu: float
    J: float
    faxen: bool
    rotation: bool
    scheme: np.ndarray
    coef: np.ndarray
    terms: dict[str, np.ndarray]
    par: np.ndarray
    patch_action: np.ndarray
    patch_en: np.ndarray
    patch_et: np.ndarray
    wall_ptr: np.ndarray
    wall_idx: np.ndarray
    wall_reach: float
    wall_bounds: np.ndarray
    gap: np.ndarray
    stats: np.ndarray
    driver: str = "fused"
    drag_factor: np.ndarray | None = None
    schiller_naumann: bool = False
    plane_axis: int = -1
    pairs: PairSetup | None = None
    collisions: CollisionSetup | None = None
    hydro: HydroSetup | None = None
    walls: WallForceSetup | None = None
    verlet_forces: np.ndarray | None = None
    cyclic: CyclicTable | None = None
    wall_kept: np.ndarray | None = None
    interaction_stats: dict = field(default_factory=lambda: {
        "pair_collisions": 0, "max_overlap": 0.0, "collisions_uncorrected": 0,
        "max_candidate_pairs": 0})
    spec: KernelSpec = field(init=False)

    @property
    def interacting(self) -> bool:
        """Whether any interaction part (pair forces, collisions) is on."""
        return bool((self.pairs is not None and self.pairs.names)
                    or (self.walls is not None and self.walls.names)
                    or self.collisions is not None or self.hydro is not None)

    @property
    def hydro_self(self) -> bool:
        """Whether the hydrodynamics is the wall-hindered self mobility alone (no
        interactions, overdamped, no pair forces, wall forces or collisions): a step of
        each particle on its own, which the fused driver runs in its step kernel
        (``kernels.wall_hindered_update``) and the lockstep driver by ``hydro_forces``."""
        h = self.hydro
        return bool(h is not None and not h.options.interactions and h.options.wall_hindrance
                    and np.all(self.scheme == SCHEME_OVERDAMPED)
                    and not (self.pairs is not None and self.pairs.names)
                    and not (self.walls is not None and self.walls.names)
                    and self.collisions is None)

    def __post_init__(self) -> None:
        tracer = self.scheme == SCHEME_TRACER
        if tracer.any() and not tracer.all():
            raise ValueError("a run moves either tracers (scheme tracer) or finite particles, "
                             "not both")
        self.spec = spec_for(self.terms, bool(tracer.any()), self.rotation,
                             self.schiller_naumann,
                             tuple(int(k) for k in np.unique(self.scheme)),
                             bool(self.coef[:, C_NOISE].any()),
                             bool(self.coef[:, C_NOISE_R].any()),
                             self.driver == "fused" and self.hydro_self)
        if self.spec.wall_hindrance and (self.wall_kept is None
                                         or self.wall_kept.shape[0] != self.scheme.shape[0]):
            # each particle's nearest wall face, kept from one ``advance`` call to the next
            # (``kernels._kept_load``: used only while the particle has not been moved)
            self.wall_kept = np.full((self.scheme.shape[0], 6), -1.0)
        if self.interacting and self.driver != "lockstep" and not self.hydro_self:
            raise ValueError("pair forces and collisions need the lockstep driver")
        if self.interacting and tracer.any():
            raise ValueError("tracers do not interact: pair forces and collisions need "
                             "finite particles (model inertial or brownian)")
        verlet = self.scheme == SCHEME_VERLET
        if verlet.any() and (not verlet.all() or self.driver != "lockstep"):
            raise ValueError("velocity Verlet (no fluid coupling) runs all particles with "
                             "the lockstep driver")
        if verlet.any() and self.verlet_forces is None:
            self.verlet_forces = np.full((self.scheme.shape[0], 6), np.nan)
        if self.hydro is not None:
            if not (np.all(self.scheme == SCHEME_OVERDAMPED)
                    or np.all(self.scheme == SCHEME_EXACT)):
                raise ValueError("hydrodynamic interactions step all particles with one "
                                 "scheme: overdamped (dt >> tau_p) or exact (inertia "
                                 "resolved, the full-R Ornstein-Uhlenbeck step)")
            if self.schiller_naumann:
                raise ValueError("hydrodynamic interactions use Stokes drag: the per-step "
                                 "Schiller-Naumann correction cannot be applied with them")
            if any(not force_terms()[t].constant for t in self.terms):
                raise ValueError("with hydrodynamic interactions only constant force terms "
                                 "(gravity) and pair forces are applied; switch the others "
                                 "off")
            if self.hydro.kT > 0 and self.coef[:, C_NOISE].any():
                raise ValueError("a hydrodynamic run's coefficients must have no noise "
                                 "(setup_run does this)")

    def engine_state_names(self) -> tuple[str, ...]:
        """The names of the arrays that the engine carries from one step to the next
        besides the particles, the skin and the counters (``engine_state``): the
        frictional soft contacts' tangential histories and the Verlet forces."""
        names: tuple[str, ...] = ()
        if self.pairs is not None and _frictional_contact(self.pairs):
            names += ENGINE_STATE_PAIRS
        if self.walls is not None and _frictional_contact(self.walls):
            names += ENGINE_STATE_WALLS
        if self.verlet_forces is not None:
            names += ("verlet_forces",)
        return names

    def engine_state(self) -> dict[str, np.ndarray]:
        """The engine's state between steps (for a checkpoint), by name:

        - ``pair_key`` (H,) int64 sorted pair keys (``friction.pair_key`` of the ids) and
          ``pair_xi`` (H, 3) [m] the tangential displacements of the sphere-sphere
          contacts (from the lower id to the higher);
        - ``wall_id`` (W,) int64 sorted particle ids, ``wall_nrm`` (W, 3) the wall
          normals and ``wall_xi`` (W, 3) [m] the displacements of the sphere-wall
          contacts;
        - ``verlet_forces`` (N, 6) [N, N m] in particle index order (NaN before the
          first step).

        Only the arrays of ``engine_state_names``; copies."""
        out: dict[str, np.ndarray] = {}
        names = self.engine_state_names()
        if ENGINE_STATE_PAIRS[0] in names:
            st = self.pairs.state
            out["pair_key"] = np.array(st.get("key", np.zeros(0, np.int64)), np.int64)
            out["pair_xi"] = np.array(st.get("xi", np.zeros((0, 3))), np.float64)
        if ENGINE_STATE_WALLS[0] in names:
            st = self.walls.state
            out["wall_id"] = np.array(st.get("id", np.zeros(0, np.int64)), np.int64)
            out["wall_nrm"] = np.array(st.get("nrm", np.zeros((0, 3))), np.float64)
            out["wall_xi"] = np.array(st.get("xi", np.zeros((0, 3))), np.float64)
        if "verlet_forces" in names:
            out["verlet_forces"] = self.verlet_forces.copy()
        return out

    def set_engine_state(self, state: dict[str, np.ndarray]) -> None:
        """Put back the state of ``engine_state`` (a checkpoint's).  Raises ValueError
        naming the array if one of ``engine_state_names`` is missing or has the wrong
        shape."""
        names = self.engine_state_names()
        for name in names:
            if name not in state:
                raise ValueError(f"the engine state has no '{name}' (this run needs "
                                 f"{', '.join(names)})")
        n = self.scheme.shape[0]
        shapes = {"pair_xi": ("pair_key", 3), "wall_nrm": ("wall_id", 3),
                  "wall_xi": ("wall_id", 3)}
        for name in names:
            arr = state[name]
            if name in shapes:
                ok = arr.ndim == 2 and arr.shape == (state[shapes[name][0]].shape[0], 3)
            elif name == "verlet_forces":
                ok = arr.shape == (n, 6)
            else:
                ok = arr.ndim == 1
            if not ok:
                raise ValueError(f"the engine state's '{name}' has the shape {arr.shape}, "
                                 f"which does not fit this run's {n} particles")
        if ENGINE_STATE_PAIRS[0] in names:
            self.pairs.state["key"] = np.ascontiguousarray(state["pair_key"], np.int64)
            self.pairs.state["xi"] = np.ascontiguousarray(state["pair_xi"], np.float64)
        if ENGINE_STATE_WALLS[0] in names:
            self.walls.state["id"] = np.ascontiguousarray(state["wall_id"], np.int64)
            self.walls.state["nrm"] = np.ascontiguousarray(state["wall_nrm"], np.float64)
            self.walls.state["xi"] = np.ascontiguousarray(state["wall_xi"], np.float64)
        if "verlet_forces" in names:
            self.verlet_forces[...] = state["verlet_forces"]

    def counters(self) -> dict[str, int | float]:
        """Totals of the engine counters, by name (``kernels.STAT_NAMES``), and the
        interaction counters when an interaction part is on."""
        tot = self.stats.sum(axis=0)
        out: dict[str, int | float] = {name: int(tot[k]) for k, name in enumerate(STAT_NAMES)}
        if self.interacting:
            out.update(self.interaction_stats)
        return out


ENGINE_STATE_PAIRS = ("pair_key", "pair_xi")
ENGINE_STATE_WALLS = ("wall_id", "wall_nrm", "wall_xi")


def _frictional_contact(part: PairSetup | WallForceSetup) -> bool:
    """Whether the pair or wall terms have the soft contact with friction (mu > 0), which
    keeps a tangential history between steps."""
    return any(name == "springDashpot" and par[2] > 0.0
               for name, par in zip(part.names, part.pars, strict=True))


def pack_terms(enabled: dict[str, dict], ctx: RunContext) -> dict[str, np.ndarray]:
    """Packed parameters {name: (k,) float64} of the enabled force terms, in the order
    given; ``enabled`` maps a registered term name to its parsed parameter values."""
    reg = force_terms()
    out = {}
    for name, values in enabled.items():
        par = np.ascontiguousarray(reg[name].pack(values, ctx), dtype=np.float64).ravel()
        out[name] = par
    return out


def setup_run(mesh, particles: ParticleSet, *, dt: float, mu: float, rho_f: float,
              kT: float = 0.0, scheme: np.ndarray | None = None,
              terms: dict[str, np.ndarray] | None = None,
              patch_action: np.ndarray | None = None, patch_en: np.ndarray | None = None,
              patch_et: np.ndarray | None = None, wall_ptr: np.ndarray | None = None,
              wall_idx: np.ndarray | None = None, wall_reach: float | None = None,
              wall_bounds: np.ndarray | None = None, faxen: bool = True,
              rotation: bool = True, brownian_torque: bool = True,
              J: float = SOLID_SPHERE_J, driver: str = "fused",
              drag_factor: np.ndarray | None = None, schiller_naumann: bool = False,
              plane_axis: int = -1, pairs: PairSetup | None = None,
              collisions: CollisionSetup | None = None,
              hydro: HydroSetup | None = None,
              walls: WallForceSetup | None = None,
              cyclic: CyclicTable | None = None) -> RunSetup:
    """Everything ``advance`` needs for a run besides mesh, flow and particles.

    Args:
        mesh: TetMesh; particles: ParticleSet (its radii, masses, inertia are read).
        dt: time step [s]; mu: viscosity [Pa s]; rho_f: fluid density [kg/m^3];
        kT: thermal energy [J] (0: no Brownian force or torque).
        scheme: (N,) int8 ``integrators.SCHEME_*``; exact OU if None.
        terms: packed force terms (``pack_terms``); none if None.
        patch_action / patch_en / patch_et: (P,) patch table (default: the policy of
            ``patches.patch_interactions`` by patch type without rules, every open patch
            taken as an outflow; a run resolves it with the flow's fluxes).
        wall_ptr, wall_idx: ``mesh.wall_candidates`` for the deposit and rebound patches,
            built for radius wall_reach [m] (built here if None, for the largest radius).
        faxen, rotation, brownian_torque: switches; J = I / (m a^2).
        driver: 'fused' (non-interacting particles) or 'lockstep'.
        drag_factor: (N,) constant factor of each particle's translational resistance
            (the constant ``drag`` parts, e.g. 1 / Cc of Cunningham); 1 if None.
        schiller_naumann: correct the drag per step by f(Re_p) (Schiller-Naumann).
        plane_axis: -1, or the axis normal to the plane of a 2-D case (0, 1, 2): the
            particles' motion along it is zeroed (``foam.plane_axis``).
        pairs, walls, collisions, hydro: the interaction parts (``drivers.interactions``;
            lockstep).  With hydro, the Brownian motion is its own (hydro.kT): the
            kernels' coefficients are built without noise.
        cyclic: the mesh's cyclic pairs (``cyclic.cyclic_table``), needed when a patch
            has the action ``particles.CYCLIC``.
    """
    if driver not in DRIVERS:
        raise ValueError(f"driver must be one of {DRIVERS}; got {driver!r}")
    n = particles.n
    scheme = (np.full(n, SCHEME_EXACT, np.int8) if scheme is None
              else np.ascontiguousarray(scheme, np.int8))
    npatch = len(mesh.patch_names)
    if patch_action is None:
        patch_action, en, et = patch_interactions((), mesh.patch_names, mesh.patch_types,
                                                  np.zeros(npatch))
        patch_en = en if patch_en is None else patch_en
        patch_et = et if patch_et is None else patch_et
    patch_action = np.ascontiguousarray(patch_action, np.int8)
    patch_en = np.ones(npatch) if patch_en is None else np.asarray(patch_en, np.float64)
    patch_et = np.ones(npatch) if patch_et is None else np.asarray(patch_et, np.float64)
    if wall_reach is None:
        wall_reach = float(particles.a.max()) if n else 0.0
    if wall_ptr is None:
        wall_ptr, wall_idx = wall_candidates(mesh, contact_mask(patch_action), wall_reach)
    if wall_bounds is None:
        wall_bounds = wall_face_bounds(mesh)
    terms = {} if terms is None else dict(terms)
    par = (np.concatenate(list(terms.values())) if terms else np.zeros(0)).astype(np.float64)
    coef = np.empty((n, N_COEF))
    drag_factor = (np.ones(n) if drag_factor is None
                   else np.ascontiguousarray(np.broadcast_to(drag_factor, (n,)), np.float64))
    step_coefficients(scheme, particles.a, particles.m, particles.inertia, drag_factor,
                      float(mu), coefficient_kT(kT, hydro), float(dt),
                      bool(rotation), bool(brownian_torque), coef)
    return RunSetup(dt=float(dt), kT=float(kT), rho_f=float(rho_f), mu=float(mu), J=float(J),
                    faxen=bool(faxen), rotation=bool(rotation), scheme=scheme, coef=coef,
                    terms=terms, par=par, patch_action=patch_action, patch_en=patch_en,
                    patch_et=patch_et, wall_ptr=wall_ptr, wall_idx=wall_idx,
                    wall_reach=float(wall_reach), wall_bounds=wall_bounds,
                    gap=np.full(n, -1.0), stats=np.zeros((n, N_STATS), np.int64),
                    driver=driver, drag_factor=drag_factor,
                    schiller_naumann=bool(schiller_naumann), plane_axis=int(plane_axis),
                    pairs=pairs, collisions=collisions, hydro=hydro, walls=walls,
                    cyclic=cyclic)


def coefficient_kT(kT: float, hydro: HydroSetup | None) -> float:
    """The thermal energy [J] the kernels' step coefficients are built with: kT, or 0 with
    hydrodynamics, whose Brownian motion is its own (``HydroSetup.kT``)."""
    return 0.0 if hydro is not None else float(kT)


def advance(mesh, flow, particles: ParticleSet, setup: RunSetup, n_steps: int,
            t0: float = 0.0) -> None:
    """Advance the ACTIVE particles by n_steps steps of setup.dt from t0 [s], in place
    (particles, setup.gap, setup.stats)."""
    k = kernels_for(setup.spec)
    p, s = particles, setup
    n = p.n
    order = order_by_cell(p.cell, mesh.n_tets)
    # the lockstep driver's parallel loop: ~16 chunks per thread, so that the scheduler
    # balances a worker that starts late or particles that leave early; two static halves
    # made 2-thread runs at N = 1e4 vary by +-20 % (the fused driver's chunks are its own,
    # ``kernels.FUSED_CHUNKS_PER_THREAD``)
    chunk = max(64, -(-n // (16 * nb.get_num_threads())))
    M = (mesh.geo, mesh.neighbours, mesh.tets, mesh.bface_patch, mesh.bface_normal,
         mesh.bface_xyz, s.wall_bounds, s.wall_ptr, s.wall_idx)
    F = (flow.uvt, flow.ovt, flow.lapU, flow.G_vert)
    if s.cyclic is None:
        if np.any(s.patch_action == CYCLIC):
            raise ValueError("a patch has the action cyclic but the run has no cyclic table "
                             "(setup_run(cyclic=cyclic.cyclic_table(...)))")
        s.cyclic = identity_table(mesh)
    B = (s.patch_action, s.patch_en, s.patch_et, *s.cyclic.arrays())
    # R[8]: kT [J] of the wall-hindered self step in the kernel (``KernelSpec.wall_hindrance``)
    R = (s.rho_f, s.mu, s.dt, s.faxen, s.rotation, s.J, s.wall_reach, s.plane_axis,
         s.hydro.kT if s.spec.wall_hindrance else 0.0)
    fconst = np.empty((n, 6))
    k.constant_force_table(s.par, p.a, p.m, p.rho, s.rho_f, s.mu, fconst)
    args = (M, F, B, R, s.par, fconst, s.coef, p.r, p.v, p.omega, p.q, p.cell, p.fate, p.patch,
            p.t_fate, p.rng, s.gap, p.a, p.m, p.rho, s.scheme, int(n_steps), float(t0), order,
            s.stats)
    with nb.parallel_chunksize(chunk):
        if s.driver == "fused":
            k.advance_fused(*args, s.wall_kept)
        else:
            _advance_lockstep_sorted(k, args, order, mesh, flow, p.id, s, p.inertia)


# the per-particle arguments of the kernels (positions in their argument tuple), which the
# lockstep driver gathers into tet order: updated in place, or only read
_LOCKSTEP_INOUT = (7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 24)   # r v omega q cell fate ... stats
_LOCKSTEP_IN = (5, 6, 17, 18, 19, 20)                          # fconst coef a m rho scheme


def _advance_lockstep_sorted(k, args, order: np.ndarray, mesh, flow, ids: np.ndarray,
                             setup: RunSetup, inertia: np.ndarray) -> None:
    """Step all particles together, on copies of the particle arrays gathered into tet
    order, then scatter the results back.  Each step: the pair forces from the state at
    its start (and the hydrodynamic step, which turns them and the particles' own forces
    into displacements), the step of every particle (``kernels.lockstep_step``), the collisions
    during it.  A lockstep step visits every particle once per step; with the particles'
    ~20 state arrays in index order and their tets in tet order each visit missed the
    cache about once per array (~1 us per particle-step at N = 2e4); gathered,
    consecutive particles are neighbours in memory and in the mesh.  The arithmetic per
    particle is unchanged, so the results are bit-identical."""
    n = order.shape[0]
    a = list(args)
    for j in _LOCKSTEP_INOUT + _LOCKSTEP_IN:
        a[j] = np.ascontiguousarray(args[j][order])
    M, F, B, R, par, fconst, coef, r, v, omega, q, cell, fate, patch, t_fate, rng, gap, \
        am, m, rho, scheme, n_steps, t0, _order, stats = a
    dt = R[2]
    interaction = np.zeros((n, 6))
    pairs, col, st = setup.pairs, setup.collisions, setup.interaction_stats
    hydro = setup.hydro
    # inertia resolved: the full-R exact OU step (``hydro_inertial``), else overdamped
    hydro_step = (hydro_inertial_forces if hydro is not None
                  and np.all(scheme == SCHEME_EXACT) else None)
    inertia_o = np.ascontiguousarray(inertia[order])
    ids_o = np.ascontiguousarray(ids[order])
    work = np.empty((n, 3))
    step0 = int(round(t0 / dt))
    walls = setup.walls if setup.walls is not None and setup.walls.names else None
    verlet = bool(np.any(scheme == SCHEME_VERLET))
    active_pairs = pairs is not None and bool(pairs.names)
    # whether any interaction force is added; if not, the kernel is given no rows
    interacts = active_pairs or walls is not None or verlet or hydro is not None
    none = np.zeros((0, 6))
    species, coef_t, fconst_t = species_table(coef, fconst)

    def forces(step: int) -> None:
        # the pair and wall forces of the current state into interaction[:, :3]
        if active_pairs:
            npairs = pair_forces(pairs, r, v, am, m, fate, ids_o, step, interaction, work,
                                 st, omega=omega, dt=dt, J=setup.J)
            st["max_candidate_pairs"] = max(st["max_candidate_pairs"], npairs)
        elif walls is not None or verlet:
            interaction[:] = 0.0
        if walls is not None:
            nw = wall_forces(walls, mesh, setup.wall_ptr, setup.wall_idx, r, v, am, m, fate,
                             cell, interaction, st, omega=omega, ids=ids_o, dt=dt, J=setup.J)
            st["max_near_wall"] = max(st.get("max_near_wall", 0), nw)

    # velocity Verlet: the forces at the end of a step start the next one (also across
    # calls: those of the last step of the previous call, kept in index order; NaN until
    # a step computed them)
    ready = verlet and not np.isnan(setup.verlet_forces).any()
    if ready:
        interaction[:] = setup.verlet_forces[order]
    between = interacts or col is not None   # something is computed between the steps
    if not between and n_steps > 0:
        # nothing is: the kernel loops over the steps (bit-identical)
        k.lockstep_step(M, F, B, R, par, fconst_t, coef_t, species, none, r, v, omega, q,
                        cell, fate, patch, t_fate, rng, gap, am, m, rho, scheme, t0, stats,
                        n_steps)
    for s in range(n_steps if between else 0):
        if not ready:
            forces(step0 + s)
        if hydro is not None:
            fp = (interaction[:, :3].copy() if active_pairs or walls is not None
                  else np.zeros((n, 3)))
            if hydro_step is not None:
                diag = hydro_step(hydro, mesh, flow, setup.wall_ptr, setup.wall_idx, r, v,
                                  omega, am, m, inertia_o, fate, cell, rng, fconst, coef, fp,
                                  setup.faxen, setup.spec.rotation, setup.mu, dt,
                                  interaction)
            else:
                diag = hydro_forces(hydro, mesh, flow, setup.wall_ptr, setup.wall_idx, r, am,
                                    fate, cell, rng, fconst, coef, fp, setup.faxen,
                                    setup.spec.rotation, setup.mu, dt, interaction)
            if diag:
                st["hydro_overlaps_max"] = max(st.get("hydro_overlaps_max", 0),
                                               diag["n_overlaps"])
                st["hydro_min_gap"] = min(st.get("hydro_min_gap", float("inf")),
                                          diag["min_gap"])
                st["hydro_method"] = diag["method"]
                st["hydro_lanczos_iterations_max"] = max(
                    st.get("hydro_lanczos_iterations_max", 0), diag["lanczos_iterations"])
                st["hydro_lubricated_pairs_max"] = max(
                    st.get("hydro_lubricated_pairs_max", 0), diag["n_lubricated"])
                # pairs closer than the lubrication floor (evaluated at it), summed over steps
                st["hydro_lubrication_clamped"] = (st.get("hydro_lubrication_clamped", 0)
                                                   + diag["n_lubrication_clamped"])
        if col is not None:
            r0 = r.copy()
        k.lockstep_step(M, F, B, R, par, fconst_t, coef_t, species,
                        interaction if interacts else none,
                        r, v, omega, q, cell, fate, patch, t_fate, rng, gap, am, m, rho,
                        scheme, t0 + s * dt, stats)
        if col is not None:
            nc, worst, kept = collide_step(col, mesh, r0, r, v, omega, am, m, fate, cell, dt)
            st["pair_collisions"] += nc
            st["max_overlap"] = max(st["max_overlap"], worst)
            st["collisions_uncorrected"] += kept
        if verlet:
            # second half kick with the forces at the step's end (kept for the next step)
            forces(step0 + s + 1)
            act = fate == ACTIVE
            verlet_half_kick(v, fconst[:, :3] + interaction[:, :3], m, dt, act)
            if setup.spec.rotation:
                omega[act] += coef[act, C_RE1][:, None] * (fconst[act, 3:]
                                                           + interaction[act, 3:])
            ready = True
    if verlet and ready:   # a call of zero steps before the first leaves them unset
        setup.verlet_forces[order] = interaction
    for j in _LOCKSTEP_INOUT:
        args[j][order] = a[j]


def species_table(coef: np.ndarray, fconst: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The particles' rows of step coefficients coef (N, N_COEF) and constant force terms
    fconst (N, 6) as a table of the distinct rows ("species": particles of one size and
    material share a row, bit for bit).

    Returns (species (N,) int64, coef table (S, N_COEF), fconst table (S, 6)) with
    coef[i] == coef_table[species[i]] and fconst[i] == fconst_table[species[i]] bit for
    bit; species are numbered in order of first appearance, so that with S = N (all
    particles different) species is the identity and the tables are the arrays
    themselves, read in the same order.
    """
    n = coef.shape[0]
    rows = np.ascontiguousarray(np.hstack([coef, fconst]))
    bits = rows.view(np.uint64)
    if n == 0 or np.all(bits == bits[0]):
        return (np.zeros(n, np.int64), np.ascontiguousarray(coef[:1]),
                np.ascontiguousarray(fconst[:1]))
    keys = bits.view(np.dtype((np.void, bits.shape[1] * 8))).ravel()
    _, first, inv = np.unique(keys, return_index=True, return_inverse=True)
    if first.size == n:
        return (np.arange(n, dtype=np.int64), np.ascontiguousarray(coef),
                np.ascontiguousarray(fconst))
    rank = np.argsort(first)            # species in order of first appearance
    new = np.empty_like(rank)
    new[rank] = np.arange(rank.size)
    sel = first[rank]
    return (new[inv.ravel()].astype(np.int64), np.ascontiguousarray(coef[sel]),
            np.ascontiguousarray(fconst[sel]))


def advance_particles(mesh, flow, particles: ParticleSet, *, dt: float, n_steps: int,
                      t0: float = 0.0, gravity=None, driver: str = "fused",
                      setup: RunSetup | None = None, **kw) -> RunSetup:
    """Set up (unless ``setup`` is given) and advance in one call; returns the setup, whose
    ``stats`` hold the counters.  ``gravity`` (3,) [m/s^2] switches on the gravity term;
    other keywords go to ``setup_run`` (kT, scheme, terms, patch_action, faxen, ...)."""
    if setup is None:
        terms = dict(kw.pop("terms", None) or {})
        if gravity is not None:
            ctx = RunContext(rho_f=flow.rho, mu=flow.mu, gravity=tuple(gravity),
                             temperature=0.0)
            terms = {**pack_terms({"gravity": {}}, ctx), **terms}
        setup = setup_run(mesh, particles, dt=dt, mu=flow.mu, rho_f=flow.rho, terms=terms,
                          driver=driver, **kw)
    advance(mesh, flow, particles, setup, n_steps, t0)
    return setup
