"""Set up and run a tracking job: particles, force terms, schemes, the stepping loop.

``prepare`` turns a TrackConfig and a loaded case into the particles and the drivers' run
setup (``drivers.setup_run``); ``run`` advances it to the end time, calling ``on_output``
at every write time.  Python only loops over output intervals; each interval is one
driver call.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from . import config as cfgmod
from .distributions import sample_property
from .drivers import (
    CollisionSetup,
    HydroSetup,
    PairSetup,
    RunSetup,
    WallForceSetup,
    advance,
    coefficient_kT,
    pack_terms,
    setup_run,
)
from .drivers.kernels import step_coefficients
from .flow import FrozenFlow, sample
from .foam import LoadedCase
from .inject import (
    InjectionResult,
    check_injection_patch,
    inject_box,
    inject_patch,
    inject_positions,
    read_positions,
)
from .integrators import SCHEME_EXACT, SCHEME_OVERDAMPED, SCHEME_TRACER, choose_scheme
from .mesh import WallListError, centroid_tree, wall_face_bounds
from .particles import (
    ACTIVE,
    PATCH_ACTION_NAMES,
    REBOUND,
    REFLECT,
    SOLID_SPHERE_J,
    ParticleSet,
    make_particles,
)
from .patches import contact_mask, patch_fluxes, patch_interactions
from .physics.pairs.base import pair_terms, wall_terms
from .physics.parts import RunContext, drag_corrections
from .physics.resistance import relaxation_time, stokes_drag

log = logging.getLogger(__name__)

K_BOLTZMANN = 1.380649e-23  # [J/K]


@dataclass
class Job:
    """Everything a run needs (see ``prepare``)."""

    cfg: cfgmod.TrackConfig
    case: LoadedCase
    flow: FrozenFlow
    particles: ParticleSet
    injection: InjectionResult
    setup: RunSetup
    diagnostics: dict
    k: int = 0  # output intervals done
    short_setups: dict = field(default_factory=dict)  # dt -> RunSetup (see _short_setup)


def _radius_sampler(cfg: cfgmod.TrackConfig, rng: np.random.Generator):
    if cfg.model == "tracer":
        return lambda k: np.zeros(k)
    return lambda k: 0.5 * sample_property(cfg.particle.diameter, k, rng)


def _wall_lists(case: LoadedCase, wall_mask: np.ndarray, reach: float
                ) -> tuple[np.ndarray, np.ndarray]:
    try:
        return case.wall_lists(wall_mask, reach)
    except WallListError as exc:
        raise cfgmod.ConfigError(
            f"{case.path}/constant/trackProperties (or --set): entry 'particle.diameter': "
            f"{exc}. Expected a diameter well below the smallest channel width; check the "
            "units (metres)."
        ) from None


def prepare(cfg: cfgmod.TrackConfig, case: LoadedCase) -> Job:
    """Inject the particles; resolve the patch actions, schemes, force terms and wall
    lists into the drivers' run setup.

    Args:
        cfg: validated settings (``config.load_config``).
        case: the loaded case (``foam.load_case``).

    If it fails (e.g. particles too large to inject), the wall lists it added to the
    case's cache are deleted again: they can be large, and such a run is not repeated.
    """
    from .foam.derived_cache import discard_written, mark_written

    mark = mark_written()
    try:
        return _prepare(cfg, case)
    except BaseException:
        freed = discard_written(mark)
        if freed:
            log.info("removed %.3g MB of wall lists of the failed set-up from the cache",
                     freed / 1e6)
        raise


def _prepare(cfg: cfgmod.TrackConfig, case: LoadedCase) -> Job:
    mesh = case.mesh
    check_injection_patch(cfg, mesh.patch_names)
    flow = case.flow(cfg.fluid.rho, cfg.fluid.mu)
    kind, en, et = patch_interactions(cfg.patches, mesh.patch_names, mesh.patch_types,
                                      patch_fluxes(mesh, case.U_vert))
    wall_mask = contact_mask(kind)
    if cfg.injection.type == "patch" and cfg.model != "tracer":
        ip = mesh.patch_names.index(cfg.injection.patch)
        if wall_mask[ip]:
            raise cfgmod.ConfigError(
                f"{cfg.source}: entry 'injection.patch' ({cfg.injection.patch}): particles "
                f"are injected on this patch, but it acts as a wall "
                f"({PATCH_ACTION_NAMES[int(kind[ip])]}, patches.<patch>.type or its type "
                f"'{mesh.patch_types[ip]}'), so every particle would start touching it. Inject "
                "on an open patch (an inlet), or make this one escape or reflect."
            )
    rng = np.random.default_rng(cfg.seed)
    # radius bound for the wall lists: sample the diameter distribution generously
    if cfg.model == "tracer":
        a_max = 0.0
    else:
        probe = sample_property(cfg.particle.diameter, 4096, np.random.default_rng(0))
        d = cfg.particle.diameter
        if getattr(d, "distribution", "fixed") == "fixed":
            dmax = probe.max()
        else:
            dmax = d.max if getattr(d, "max", None) else probe.max() * 2.0
        a_max = 0.5 * float(dmax)
    # lists reach a bit beyond the largest radius, so that the engine's wall-gap skin lets a
    # particle move ~h/4 between nearest-wall searches
    h_mean = float(np.cbrt(mesh.volume.mean()))
    wall_reach = a_max + 0.25 * h_mean if a_max > 0 else 0.0
    wall_ptr, wall_idx = _wall_lists(case, wall_mask, wall_reach)
    # the soft wall contact replaces the rebound of the rebound patches: the kernels treat
    # them as reflect (their centre mirrored, a safeguard) and the wall force term keeps
    # the lists of every wall
    soft_walls = any(name == "springDashpot" for name, _ in cfg.wall_forces)
    kind_k, en_k, et_k = soft_contact_patches(kind, en, et) if soft_walls else (kind, en, et)
    tree = centroid_tree(mesh)
    a_of = _radius_sampler(cfg, rng)
    inj = cfg.injection
    kw = dict(wall_ptr=wall_ptr, wall_idx=wall_idx, tree=tree)
    if inj.type == "patch":
        res = inject_patch(mesh, case.U_vert, inj.patch, cfg.n_particles, a_of, rng, **kw)
    elif inj.type == "box":
        res = inject_box(mesh, inj.min, inj.max, cfg.n_particles, a_of, rng, **kw)
    else:
        pts = read_positions(inj.path)
        res = inject_positions(mesh, pts, a_of(len(pts)), **kw)
    ax = case.plane_axis
    if ax >= 0 and res.r.shape[0]:
        _to_mid_plane(mesh, res, ax, tree)
    a = np.maximum(res.a, 0.0)
    if a.size and a.max() > a_max:
        # a rare draw beyond the bound: rebuild the lists for the actual largest radius
        a_max = float(a.max())
        wall_reach = a_max + 0.25 * h_mean
        wall_ptr, wall_idx = _wall_lists(case, wall_mask, wall_reach)
    kernel_ptr, kernel_idx = ((_wall_lists(case, contact_mask(kind_k), wall_reach)) if soft_walls
                              else (wall_ptr, wall_idx))
    rho_p = sample_property(cfg.particle.density, len(a), rng)
    particles = make_particles(res.r, a, rho_p, res.cell, t_inject=inj.time, seed=cfg.seed)
    # ids follow the request order (file line number), so they are stable
    particles.id[:] = res.index
    U, G = sample(mesh, flow, particles.cell, particles.r)
    if inj.velocity == "fluid" or cfg.model == "tracer":
        particles.v[:] = U
    if cfg.rotation and cfg.model != "tracer":
        from .flow import vorticity_half
        particles.omega[:] = vorticity_half(G)
    n = particles.n
    terms = run_terms(cfg)
    drag_factor, per_step_drag = run_drag(cfg, particles)
    if cfg.model == "tracer":
        scheme = np.full(n, SCHEME_TRACER, dtype=np.int8)
        tau = np.zeros(n)
    else:
        tau = relaxation_time(particles.m, cfg.fluid.mu, particles.a) / drag_factor
        scheme = choose_scheme(cfg.delta_t, tau, cfg.integrator).astype(np.int8)
    kT = K_BOLTZMANN * cfg.temperature if cfg.model == "brownian" else 0.0
    if kT > 0 and n:
        # Brownian particles whose inertia is resolved start in equilibrium with the fluid:
        # Maxwell-Boltzmann velocities about the injection velocity (and spins about Omega).
        # In the overdamped scheme the velocity is the drift and carries no thermal part.
        ex = scheme == SCHEME_EXACT
        k = int(ex.sum())
        particles.v[ex] += rng.normal(size=(k, 3)) * np.sqrt(kT / particles.m[ex])[:, None]
        if cfg.rotation and cfg.brownian_torque:
            particles.omega[ex] += (rng.normal(size=(k, 3))
                                    * np.sqrt(kT / particles.inertia[ex])[:, None])
    setup = setup_run(mesh, particles, dt=cfg.delta_t, mu=cfg.fluid.mu, rho_f=cfg.fluid.rho,
                      kT=kT, scheme=scheme, terms=terms, patch_action=kind_k.astype(np.int8),
                      patch_en=en_k.astype(np.float64), patch_et=et_k.astype(np.float64),
                      wall_ptr=kernel_ptr, wall_idx=kernel_idx, wall_reach=wall_reach,
                      wall_bounds=wall_face_bounds(mesh), faxen=cfg.faxen,
                      rotation=cfg.rotation and cfg.model != "tracer",
                      brownian_torque=cfg.brownian_torque, J=SOLID_SPHERE_J,
                      driver=run_driver(cfg, scheme), drag_factor=drag_factor,
                      schiller_naumann="schillerNaumann" in per_step_drag, plane_axis=ax,
                      pairs=run_pairs(cfg, float(a.max()) if a.size else 0.0),
                      collisions=(CollisionSetup(cfg.restitution, cfg.tangential_restitution,
                                                 SOLID_SPHERE_J) if cfg.collisions else None),
                      hydro=run_hydro(cfg, scheme, kT, terms),
                      walls=run_wall_forces(cfg, float(a.max()) if a.size else 0.0,
                                            (wall_ptr, wall_idx) if soft_walls else None),
                      cyclic=case.cyclic_table())
    check_contact_time_step(cfg, particles.m)
    check_contact_friction(cfg)
    check_stiff_force_time_step(cfg, particles.a, kT)
    slip = terminal_slip(cfg, particles) / drag_factor
    diag = diagnostics(cfg, particles, U, tau, slip, case)
    return Job(cfg, case, flow, particles, res, setup, diag)


def _to_mid_plane(mesh, res: InjectionResult, ax: int, tree) -> None:
    """2-D case: move the injected positions onto the mid-plane of the mesh along axis ax
    (where the cell centres lie; OpenFOAM's tracker constrains particles to it likewise)
    and locate them again, in place."""
    from .mesh import locate

    lo, hi = mesh.points[:, ax].min(), mesh.points[:, ax].max()
    res.r[:, ax] = 0.5 * (lo + hi)
    cells = locate(mesh, res.r, tree)
    if np.any(cells < 0):
        raise ValueError("2-D case: an injected position is outside the mesh on its mid-plane")
    res.cell[:] = cells


def run_terms(cfg: cfgmod.TrackConfig) -> dict[str, np.ndarray]:
    """The packed force terms of the run (none for tracers), in the settings' order."""
    if cfg.model == "tracer":
        return {}
    ctx = RunContext(rho_f=cfg.fluid.rho, mu=cfg.fluid.mu, gravity=tuple(cfg.gravity),
                     temperature=cfg.temperature)
    return pack_terms(dict(cfg.forces), ctx)


def run_driver(cfg: cfgmod.TrackConfig, scheme: np.ndarray | None = None) -> str:
    """The driver of the run: the setting, or for 'auto' lockstep when an interaction
    part (pair forces, collisions, hydrodynamics) is on and fused otherwise.  The
    wall-hindered self mobility alone (hydrodynamics without interactions, with wall
    hindrance, every particle overdamped by its scheme (N,); unknown if None) is a step
    of each particle on its own: fused (``drivers.RunSetup.hydro_self``)."""
    if cfg.driver != "auto":
        return cfg.driver
    others = (cfg.pair_forces or cfg.wall_forces or cfg.collisions
              or cfg.integrator == "verlet")
    hydro_self = (cfg.hydrodynamics and not cfg.hydro_interactions
                  and cfg.hydro_wall_hindrance and scheme is not None
                  and bool(np.all(scheme == SCHEME_OVERDAMPED)))
    return ("lockstep" if others or (cfg.hydrodynamics and not hydro_self) else "fused")


def _pack_interaction_terms(cfg: cfgmod.TrackConfig, reg: dict, enabled, a_max: float
                            ) -> tuple[tuple[str, ...], tuple[np.ndarray, ...], float]:
    """Names, packed parameters and largest reach [m] (for radii <= a_max [m]) of the
    enabled pair or wall terms ((name, values) pairs) of registry reg; a combination of
    parameters a term refuses is a ConfigError naming the settings file."""
    ctx = RunContext(rho_f=cfg.fluid.rho, mu=cfg.fluid.mu, gravity=tuple(cfg.gravity),
                     temperature=cfg.temperature)
    names = tuple(name for name, _ in enabled)
    try:
        pars = tuple(np.ascontiguousarray(reg[name].pack(values, ctx, cfg.delta_t),
                                          np.float64) for name, values in enabled)
    except ValueError as exc:
        raise cfgmod.ConfigError(f"{cfg.source}: {exc}") from None
    reach = max(float(reg[name].reach(values, a_max)) for name, values in enabled)
    return names, pars, reach


def run_wall_forces(cfg: cfgmod.TrackConfig, a_max: float,
                    lists: tuple[np.ndarray, np.ndarray] | None = None
                    ) -> WallForceSetup | None:
    """The packed sphere-wall force terms of the run (None without any), their largest
    reach [m], and the wall lists (wall_ptr, wall_idx) they act on (None: the run's)."""
    if not cfg.wall_forces or cfg.model == "tracer":
        return None
    names, pars, reach = _pack_interaction_terms(cfg, wall_terms(), cfg.wall_forces, a_max)
    ptr, idx = lists if lists is not None else (None, None)
    return WallForceSetup(names, pars, reach, ptr, idx)


def soft_contact_patches(kind: np.ndarray, en: np.ndarray, et: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The patch table (action, e_n, e_t) (P,) for the kernels when the soft wall contact
    (``wallForces.springDashpot``) is on: its rebound patches become reflect (e = 1), so
    that the contact force alone makes the rebound; a centre that would cross the face
    (an overlap of a whole radius) is still mirrored back."""
    kind = np.array(kind, copy=True)
    en = np.array(en, dtype=np.float64, copy=True)
    et = np.array(et, dtype=np.float64, copy=True)
    reb = kind == REBOUND
    kind[reb] = REFLECT
    en[reb] = 1.0
    et[reb] = 1.0
    return kind, en, et


def check_contact_time_step(cfg: cfgmod.TrackConfig, m: np.ndarray) -> None:
    """A ConfigError naming the entries unless deltaT resolves the soft contacts
    (``springdashpot.check_time_step``) of the lightest particles, masses m (N,) [kg]:
    reduced mass m1 m2 / (m1 + m2) of the two lightest for a pair, m_min for a wall."""
    from .physics.pairs.springdashpot import check_time_step

    if m.size == 0:
        return
    ms = np.sort(m)[:2]
    # (tracers have m = 0: no pair mass then, and no 0/0)
    m_pair = (ms[0] * ms[-1] / (ms[0] + ms[-1]) if ms.size > 1 and ms[0] + ms[-1] > 0
              else None)
    for section, enabled, m_eff in (("pairForces", cfg.pair_forces, m_pair),
                                    ("wallForces", cfg.wall_forces, ms[0])):
        for name, values in enabled:
            if name != "springDashpot" or m_eff is None:
                continue
            try:
                check_time_step(cfg.delta_t, float(values["stiffness"]),
                                float(values["restitution"]), float(m_eff),
                                f"{cfg.source}: entries 'deltaT' and "
                                f"'{section}.{name}.stiffness'")
            except ValueError as exc:
                raise cfgmod.ConfigError(str(exc)) from None


# a step's displacement may be at most this fraction of the Debye length
STIFF_STEP_FRACTION = 0.2


def check_stiff_force_time_step(cfg: cfgmod.TrackConfig, a: np.ndarray, kT: float) -> None:
    """A ConfigError naming the entries unless deltaT resolves the DLVO terms' double
    layer: the Brownian step sqrt(2 D dt) and the drift F dt / beta at the term's largest
    repulsion (between minGap and maxGap) must both be <= STIFF_STEP_FRACTION x the Debye
    length, for the smallest particle (radii a (N,) [m], thermal energy kT [J]).  A term
    without a double layer (both potentials 0: van der Waals only) is not checked.

    Why a cap and not sub-steps: the overdamped (Ermak-McCammon) and the exact OU updates
    hold the force over the step, which is right when the force changes little over the
    step's displacement; the double layer changes by e over a Debye length, and a
    particle must not jump across a barrier of that width in one step.  Sub-stepping the
    wall force alone would not help: the Brownian displacement that carries a particle
    into the barrier is drawn once per step."""
    if a.size == 0 or cfg.model == "tracer":
        return

    amin = float(a.min())
    if amin <= 0.0:
        return
    beta = 6.0 * np.pi * cfg.fluid.mu * amin
    dt = cfg.delta_t
    ctx = RunContext(rho_f=cfg.fluid.rho, mu=cfg.fluid.mu, gravity=tuple(cfg.gravity),
                     temperature=cfg.temperature)
    for section, enabled, reg in (("pairForces", cfg.pair_forces, pair_terms()),
                                  ("wallForces", cfg.wall_forces, wall_terms())):
        for name, values in enabled:
            psi2 = values.get("psiWall", values.get("psiOther", 0.0))
            if name != "dlvo" or (float(values["psiParticle"]) == 0.0
                                  and float(psi2) == 0.0):
                continue        # no double layer (van der Waals only: it only attracts)
            lam = float(values["debyeLength"])
            lim = STIFF_STEP_FRACTION * lam
            where = f"{cfg.source}: entries 'deltaT' and '{section}.{name}.debyeLength'"
            diff = float(np.sqrt(2.0 * kT / beta * dt))
            if diff > lim:
                dt_max = lim**2 * beta / (2.0 * kT)
                raise cfgmod.ConfigError(
                    f"{where}: the Brownian step sqrt(2 D deltaT) = {diff:.3g} m of the "
                    f"smallest particle (a = {amin:.3g} m) must be <= {STIFF_STEP_FRACTION:g} "
                    f"x the Debye length ({lam:g} m) to resolve the double layer; set "
                    f"deltaT <= {dt_max:.3g} s.")
            par = reg[name].pack(values, ctx, dt)
            hs = np.geomspace(float(values["minGap"]), float(values["maxGap"]), 400)
            if section == "wallForces":
                f = [reg[name].kernel(par, amin, h, 0.0, 0.0) for h in hs]
            else:   # two smallest spheres, the force along the line of centres
                f = [reg[name].kernel(par, amin, amin, 0.0, 0.0, 2 * amin + h, 2 * amin + h,
                                      0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[2] for h in hs]
            fmax = max(0.0, float(np.max(f)))
            drift = fmax * dt / beta
            if drift > lim:
                raise cfgmod.ConfigError(
                    f"{where}: the drift F deltaT / beta = {drift:.3g} m at the largest "
                    f"repulsion ({fmax:.3g} N on a = {amin:.3g} m) must be <= "
                    f"{STIFF_STEP_FRACTION:g} x the Debye length ({lam:g} m); set deltaT <= "
                    f"{lim * beta / fmax:.3g} s.")


def check_contact_friction(cfg: cfgmod.TrackConfig) -> None:
    """A ConfigError naming the entries when a soft contact has friction (``friction`` >
    0: torques on the spheres) but the run does not turn the particles (``rotation``)."""
    for section, enabled in (("pairForces", cfg.pair_forces), ("wallForces", cfg.wall_forces)):
        for name, values in enabled:
            if name == "springDashpot" and float(values.get("friction", 0.0)) > 0.0 \
                    and not cfg.rotation:
                raise cfgmod.ConfigError(
                    f"{cfg.source}: entries '{section}.{name}.friction' and 'rotation': "
                    "contact friction turns the spheres (its torque), but rotation is off. "
                    "Set 'rotation true', or 'friction 0'.")


# the largest number of particles accepted with many-body hydrodynamics (an O(N^2) step)
HYDRO_MAX_PARTICLES = 5000
# ... and with lubrication (a dense O(N^3) step: inverse mobility, Cholesky of R)
HYDRO_MAX_LUBRICATION = 1000
# ... and with inertia resolved and a dense step (lubrication, FTS or sqrtMethod cholesky:
# an eigen-decomposition of the 6N x 6N resistance; FT alone goes matrix-free above it)
HYDRO_MAX_INERTIAL = 300


def run_hydro(cfg: cfgmod.TrackConfig, scheme: np.ndarray, kT: float,
              terms: dict) -> HydroSetup | None:
    """The hydrodynamics of the run (None when off); refuses, with the entries to change,
    a run whose particles are neither all overdamped nor all inertial (exact scheme), or
    that has non-constant force terms."""
    if not cfg.hydrodynamics:
        return None
    from .physics.hydro.options import HydroOptions
    from .physics.parts import force_terms

    where = f"{cfg.source}: entry 'hydrodynamics.enabled'"
    n_od = int((scheme == SCHEME_OVERDAMPED).sum())
    if scheme.size and 0 < n_od < scheme.size:
        raise cfgmod.ConfigError(
            f"{where}: hydrodynamic interactions step all particles with one scheme, but at "
            f"this deltaT {n_od} of {scheme.size} particles are overdamped (deltaT > 1e3 "
            "tau_p) and the others resolve their inertia. Set 'integrator overdamped' or "
            "'integrator exact' (the full-R Ornstein-Uhlenbeck step, any deltaT).")
    inertial = bool(scheme.size) and n_od == 0
    if "schillerNaumann" in dict(cfg.drag):
        raise cfgmod.ConfigError(
            f"{where} and 'drag.schillerNaumann': hydrodynamic interactions use Stokes "
            "drag; switch one of them off.")
    dense_inertial = (cfg.hydro_lubrication or cfg.hydro_level == "FTS"
                      or cfg.hydro_sqrt_method == "cholesky")
    if (inertial and cfg.hydro_interactions and dense_inertial
            and scheme.size > HYDRO_MAX_INERTIAL):
        raise cfgmod.ConfigError(
            f"{where}: {scheme.size} particles resolve their inertia with hydrodynamic "
            "interactions and lubrication, level FTS or sqrtMethod cholesky: their step "
            "diagonalises the dense 6N x 6N grand resistance (O(N^3)), so at most "
            f"{HYDRO_MAX_INERTIAL} are accepted (the matrix-free step is level FT without "
            "lubrication). Reduce nParticles, or set 'integrator overdamped' (deltaT >> "
            "tau_p), or 'hydrodynamics.interactions false'.")
    other = [t for t in terms if not force_terms()[t].constant]
    if other:
        raise cfgmod.ConfigError(
            f"{where}: with hydrodynamics only constant force terms (gravity) and "
            f"pairForces apply; switch off {', '.join('forces.' + t for t in other)}.")
    if cfg.hydro_interactions and scheme.size > HYDRO_MAX_PARTICLES:
        raise cfgmod.ConfigError(
            f"{where}: {scheme.size} particles with hydrodynamic interactions: the grand "
            "mobility costs O(N^2) per step (about 0.5-1.5 s per step at N = 1000 on 2 "
            "cores), so this run would not finish; at most "
            f"{HYDRO_MAX_PARTICLES} are accepted. "
            "Reduce nParticles, or set 'hydrodynamics.interactions false' (wall hindrance "
            "only).")
    if cfg.hydro_lubrication and cfg.hydro_interactions and scheme.size > HYDRO_MAX_LUBRICATION:
        raise cfgmod.ConfigError(
            f"{cfg.source}: entry 'hydrodynamics.lubrication': {scheme.size} particles with "
            "lubrication: its step inverts the dense 6N x 6N grand mobility (O(N^3)), so at "
            f"most {HYDRO_MAX_LUBRICATION} are accepted. Reduce nParticles or set "
            "'hydrodynamics.lubrication off'.")
    fts_max = HydroOptions().fts_max_n
    if cfg.hydro_level == "FTS" and cfg.hydro_interactions and scheme.size > fts_max:
        raise cfgmod.ConfigError(
            f"{cfg.source}: entry 'hydrodynamics.level': {scheme.size} particles at the FTS "
            "level: its step factors the dense 11N x 11N grand mobility (O(N^3)), so at "
            f"most {fts_max} are accepted. Reduce nParticles or set "
            "'hydrodynamics.level FT'.")
    if cfg.hydro_lubrication and not cfg.hydro_interactions:
        raise cfgmod.ConfigError(
            f"{cfg.source}: entry 'hydrodynamics.lubrication': lubrication acts between "
            "pairs of particles; it needs 'hydrodynamics.interactions true' (or set it off).")
    opts = HydroOptions(level=cfg.hydro_level, interactions=cfg.hydro_interactions,
                        wall_hindrance=cfg.hydro_wall_hindrance,
                        sqrt_method=cfg.hydro_sqrt_method, lanczos_tol=cfg.hydro_lanczos_tol,
                        lubrication=cfg.hydro_lubrication,
                        lubrication_cutoff=cfg.hydro_lubrication_cutoff)
    return HydroSetup(opts, float(kT))


def run_pairs(cfg: cfgmod.TrackConfig, a_max: float) -> PairSetup | None:
    """The packed pair force terms of the run (None without any), their largest reach
    [m] for particles of radius <= a_max [m], keyed by the run's seed."""
    if not cfg.pair_forces or cfg.model == "tracer":
        return None
    return PairSetup(*_pack_interaction_terms(cfg, pair_terms(), cfg.pair_forces, a_max),
                     int(cfg.seed))


def run_drag(cfg: cfgmod.TrackConfig, particles: ParticleSet) -> tuple[np.ndarray, set]:
    """(N,) product of the constant drag corrections of the enabled ``drag`` parts (1 /
    Cc) and the names of the enabled per-step ones (Schiller-Naumann)."""
    factor = np.ones(particles.n)
    per_step: set[str] = set()
    if cfg.model == "tracer":
        return factor, per_step
    reg = drag_corrections()
    ctx = RunContext(rho_f=cfg.fluid.rho, mu=cfg.fluid.mu, gravity=tuple(cfg.gravity),
                     temperature=cfg.temperature)
    for name, values in cfg.drag:
        part = reg[name]
        if part.per_step:
            per_step.add(name)
        else:
            factor = factor * part.factor(values, ctx, particles.a)
    return factor, per_step


def terminal_slip(cfg: cfgmod.TrackConfig, particles: ParticleSet) -> np.ndarray:
    """(N,) speed [m/s] at which the Stokes drag balances weight minus buoyancy (zero
    without the gravity term)."""
    if cfg.model == "tracer" or "gravity" not in dict(cfg.forces):
        return np.zeros(particles.n)
    g = float(np.linalg.norm(cfg.gravity))
    w = particles.m * np.abs(1.0 - cfg.fluid.rho / particles.rho) * g
    return w / stokes_drag(cfg.fluid.mu, particles.a)


def diagnostics(cfg, particles: ParticleSet, U: np.ndarray, tau: np.ndarray,
                slip_term: np.ndarray, case: LoadedCase) -> dict:
    """tau_p, particle Reynolds and Stokes numbers at injection (warns when Re_p > 1).

    Re_p = 2 a |u_slip| rho_f / mu with u_slip the larger of the injection slip and the
    terminal settling slip ``slip_term`` [m/s]; St = tau_p U_ref / L_ref with U_ref the
    largest vertex speed and L_ref the smallest extent of the mesh bounding box.
    """
    if particles.n == 0 or cfg.model == "tracer":
        return {"model": cfg.model}
    mu, rho = cfg.fluid.mu, cfg.fluid.rho
    drag_factor, per_step = run_drag(cfg, particles)
    beta = stokes_drag(mu, particles.a) * drag_factor
    slip_inj = np.linalg.norm(particles.v - U, axis=1)
    slip = np.maximum(slip_term, slip_inj)
    re_p = 2 * particles.a * slip * rho / mu
    ext = case.mesh.points.max(axis=0) - case.mesh.points.min(axis=0)
    l_ref = float(ext.min())
    u_ref = float(np.linalg.norm(case.U_vert, axis=1).max())
    st = tau * u_ref / l_ref
    d = {
        "model": cfg.model,
        "tau_p_s": {"min": float(tau.min()), "median": float(np.median(tau)),
                    "max": float(tau.max())},
        "dt_over_tau_p": {"min": float(cfg.delta_t / tau.max()),
                          "max": float(cfg.delta_t / tau.min())},
        "terminal_slip_m_s": {"median": float(np.median(slip_term)),
                              "max": float(slip_term.max())},
        "Re_p": {"median": float(np.median(re_p)), "max": float(re_p.max())},
        "Stokes": {"median": float(np.median(st)), "max": float(st.max()),
                   "U_ref_m_s": u_ref, "L_ref_m": l_ref},
        "diffusivity_m2_s": float(np.median(K_BOLTZMANN * cfg.temperature / beta))
        if cfg.model == "brownian" else 0.0,
    }
    d["drag"] = [name for name, _ in cfg.drag]
    if re_p.max() > 1.0 and "schillerNaumann" not in per_step:
        n_hi = int(np.sum(re_p > 1.0))
        msg = (f"particle Reynolds number up to {re_p.max():.3g} (> 1 for {n_hi} particles): "
               "beyond the Stokes-drag limit: switch on drag.schillerNaumann")
        log.warning(msg)
        d["warnings"] = [msg]
    return d


def run(job: Job, on_output: Callable[[int, float, ParticleSet], None] | None = None,
        progress: Callable[[float], None] | None = None, threads: int | None = None,
        start: int = 0, should_stop: Callable[[], bool] | None = None) -> float:
    """Advance the job to cfg.end_time (or until no particle is active), one driver call
    per output interval of ``cfg.schedule`` (two when the interval ends with a shortened
    step).

    Args:
        on_output: called as on_output(k, t, particles) at every output time
            t = schedule.times[k] (k = 0 included when ``start`` is 0).
        progress: called with the fraction of steps done after each interval.
        threads: numba threads (None: numba's default).
        start: outputs already done (continue from output ``start``, a restart).
        should_stop: called after each interval's output; True stops the run there.
    Sets ``job.k`` to the outputs done.

    Returns:
        The time reached [s].
    """
    _set_threads(threads)
    p = job.particles
    sch = job.cfg.schedule
    done = sch.steps_done
    job.k = start
    if on_output and start == 0:
        on_output(0, float(sch.times[0]), p)
    t = float(sch.times[start])
    for k in range(start, sch.n_intervals):
        if not np.any(p.fate == ACTIVE):
            break
        advance_interval(job, k)
        t = float(sch.times[k + 1])
        job.k = k + 1
        if on_output:
            on_output(k + 1, t, p)
        if progress:
            progress(done[k + 1] / done[-1])
        if should_stop is not None and should_stop():
            break
    return t


def advance_interval(job: Job, k: int) -> None:
    """Advance the particles over output interval ``k`` of the job's schedule: its whole
    steps in one driver call, then its shortened last step (if any) with that step's own
    coefficients."""
    sch = job.cfg.schedule
    t0 = float(sch.times[k])
    n = int(sch.n_steps[k])
    if not sch.shortened(k):
        _advance(job, n, t0)
        return
    if n > 1:
        _advance(job, n - 1, t0)
    dt_last = float(sch.last_dt[k])
    short = _short_setup(job, dt_last)
    advance(job.case.mesh, job.flow, job.particles, short, 1, t0 + (n - 1) * sch.dt)


def _short_setup(job: Job, dt: float) -> RunSetup:
    """The run setup for a step of ``dt`` [s]: the same arrays (skin, counters shared),
    with dt and the step coefficients for it (memoised per dt)."""
    memo = job.short_setups
    if dt not in memo:
        s = job.setup
        p = job.particles
        coef = np.empty_like(s.coef)
        drag = np.ones(p.n) if s.drag_factor is None else s.drag_factor
        step_coefficients(s.scheme, p.a, p.m, p.inertia, drag, s.mu,
                          coefficient_kT(s.kT, s.hydro), float(dt), s.rotation,
                          bool(job.cfg.brownian_torque), coef)
        memo.clear()
        memo[dt] = dataclasses.replace(s, dt=float(dt), coef=coef)
    return memo[dt]


def start_kernels(job: Job, threads: int | None = None) -> None:
    """Load the compiled stepping kernel and start its thread pool (a zero-step call that
    changes no particle), so that the first interval's timing is the stepping alone."""
    _set_threads(threads)
    _advance(job, 0, job.cfg.injection.time)


def check_threads(threads: int | None) -> int | None:
    """The thread count to use: None (numba's default, all cores) or an int in
    [1, numba.config.NUMBA_NUM_THREADS]; more than that is capped with a warning (numba
    cannot start more threads than it was configured with), less than 1 is a ConfigError.
    """
    if threads is None:
        return None
    import numba

    most = int(numba.config.NUMBA_NUM_THREADS)
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise cfgmod.ConfigError(
            f"--threads {threads}: expected a number of threads from 1 to {most} (the "
            "cores numba found on this machine). Omit --threads to use all of them."
        )
    if threads > most:
        log.warning("--threads %d: this machine gives numba %d threads; using %d (set "
                    "NUMBA_NUM_THREADS to allow more)", threads, most, most)
        return most
    return int(threads)


def _set_threads(threads: int | None) -> None:
    threads = check_threads(threads)
    if threads:
        import numba

        numba.set_num_threads(threads)


def _advance(job: Job, n_steps: int, t0: float) -> None:
    advance(job.case.mesh, job.flow, job.particles, job.setup, n_steps, t0)
