"""Tests of cfpd_foam.patches: the action on each patch, the patch fluxes behind the
default, the rules of constant/trackProperties, and reflect at an inlet end to end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cfpd_foam import config as C
from cfpd_foam.config import ConfigError, load_config
from cfpd_foam.meshgen import box_mesh
from cfpd_foam.particles import (
    DEPOSIT,
    ESCAPE,
    PATCH_ACTION_NAMES,
    PATCH_ACTIONS,
    REBOUND,
    REFLECT,
)
from cfpd_foam.patches import (
    ZERO_FLUX_TOL,
    contact_mask,
    default_interaction,
    face_inflow,
    inflow_patches,
    patch_fluxes,
    patch_interactions,
)

HEADER = "FoamFile { version 2.0; format ascii; class dictionary; object %s; }\n"

NAMES = ["inlet", "outlet", "wall", "sideA", "sideB", "sym"]
TYPES = ["patch", "patch", "wall", "wall", "wall", "symmetryPlane"]
FLUX = [-1e-9, 1e-9, 0.0, 0.0, 0.0, 0.0]   # [m^3/s] out of the domain: inlet in, outlet out


@pytest.fixture
def case(tmp_path: Path) -> Path:
    c = tmp_path / "case"
    (c / "constant").mkdir(parents=True)
    (c / "constant" / "transportProperties").write_text(HEADER % "transportProperties"
                                                        + "nu 1e-06;\n")
    return c


def rules(case: Path, body: str = ""):
    if body:
        (case / C.TRACK_PROPERTIES).write_text(HEADER % "trackProperties" + body)
    return load_config(case).patches


def test_action_codes():
    assert (DEPOSIT, REBOUND, ESCAPE, REFLECT) == (0, 1, 2, 3)
    assert PATCH_ACTIONS == {"deposit": 0, "rebound": 1, "escape": 2, "reflect": 3}
    assert all(PATCH_ACTION_NAMES[v] == k for k, v in PATCH_ACTIONS.items())


@pytest.mark.parametrize("ptype, inflow, action", [
    ("wall", False, "deposit"), ("wall", True, "deposit"),
    ("symmetry", False, "rebound"), ("symmetryPlane", True, "rebound"),
    ("wedge", False, "rebound"),
    ("patch", False, "escape"), ("patch", True, "reflect"),
    ("inlet", True, "reflect"), ("somethingElse", False, "escape"),
])
def test_default_interaction(ptype, inflow, action):
    p = default_interaction(ptype, inflow)
    assert p.type == action and (p.e, p.et) == (1.0, 1.0)


def test_defaults_by_type_and_flux(case):
    action, e_n, e_t = patch_interactions(rules(case), NAMES, TYPES, FLUX)
    assert action.dtype == np.int8
    assert action.tolist() == [REFLECT, ESCAPE, DEPOSIT, DEPOSIT, DEPOSIT, REBOUND]
    assert e_n.tolist() == [1.0] * 6 and e_t.tolist() == [1.0] * 6
    # without fluxes (all zero) every open patch escapes
    action, _, _ = patch_interactions(rules(case), NAMES, TYPES, np.zeros(6))
    assert action.tolist() == [ESCAPE, ESCAPE, DEPOSIT, DEPOSIT, DEPOSIT, REBOUND]


def test_about_zero_flux_escapes():
    """A patch whose net inflow is below ZERO_FLUX_TOL of the throughput escapes."""
    q = np.array([-1.0, 1.0 + 0.5 * ZERO_FLUX_TOL, -0.5 * ZERO_FLUX_TOL, 0.0])
    assert inflow_patches(q).tolist() == [True, False, False, False]
    assert inflow_patches(np.zeros(3)).tolist() == [False] * 3
    types = ["patch"] * 4
    action, _, _ = patch_interactions((), list("abcd"), types, q)
    assert action.tolist() == [REFLECT, ESCAPE, ESCAPE, ESCAPE]


def test_rules_by_name_and_regex(case):
    r = rules(case, """patches
{
    "side.*"  { type rebound; e 0.5; et 0.2; }
    sideB     { type escape; }                 // an exact name beats a regex
    "sideA|x" { type rebound; e 0.1; }         // a later regex beats an earlier one
    inlet     { type rebound; }                // a rule beats the inflow default
    outlet    { type reflect; e 0.3; }         // reflect is a mirror: e = et = 1
}
""")
    action, e_n, e_t = patch_interactions(r, NAMES, TYPES, FLUX)
    assert action.tolist() == [REBOUND, REFLECT, DEPOSIT, REBOUND, ESCAPE, REBOUND]
    assert e_n[3] == 0.1 and e_t[3] == 1.0
    assert e_n[1] == 1.0 and e_t[1] == 1.0


def test_rule_matching_no_patch(case):
    r = rules(case, "patches { walls { type rebound; } }\n")  # no mesh yet: no error here
    with pytest.raises(ConfigError) as e:
        patch_interactions(r, NAMES, TYPES, FLUX)
    msg = str(e.value)
    assert str(case / C.TRACK_PROPERTIES) in msg and "'patches.walls'" in msg
    assert "did you mean 'wall'" in msg and "inlet (patch)" in msg
    assert "Rename or remove the entry" in msg
    r = rules(case, 'patches { "top.*" { type rebound; } }\n')
    with pytest.raises(ConfigError, match='patches."top.\\*"'):
        patch_interactions(r, NAMES, TYPES, FLUX)


def test_lengths_must_agree():
    with pytest.raises(ValueError, match="same length"):
        patch_interactions((), NAMES, TYPES, FLUX[:2])


def test_contact_mask():
    action = np.array([DEPOSIT, REBOUND, ESCAPE, REFLECT], np.int8)
    assert contact_mask(action).tolist() == [True, True, False, False]


def test_patch_fluxes_of_a_box():
    """u = 16 y (1 - y) z (1 - z) along x through the unit box: the flux through xmin and
    xmax is the integral of the piecewise-linear vertex field over the end faces (equal,
    since the vertices of both ends have the same y, z); none through the sides."""
    mesh = box_mesh((4, 8, 8), patch_types=("patch", "patch", "wall", "wall", "wall", "wall"))
    y, z = mesh.points[:, 1], mesh.points[:, 2]
    U = np.zeros_like(mesh.points)
    U[:, 0] = 16 * y * (1 - y) * z * (1 - z)
    q = patch_fluxes(mesh, U)
    assert q.shape == (6,)
    assert mesh.patch_names[:2] == ["xmin", "xmax"]
    # the exact integral of 16 y(1-y) z(1-z) is 16/36; the linear interpolant on the 8 x 8
    # end faces is a little below it
    assert -q[0] == pytest.approx(16 / 36, rel=0.05) and q[1] == pytest.approx(-q[0], rel=1e-12)
    assert np.all(q[2:] == 0.0)
    # the same face fluxes as the flux-weighted injection
    inlet = np.flatnonzero(mesh.bface_patch == 0)
    assert face_inflow(mesh, U, inlet).sum() == pytest.approx(-q[0], rel=1e-12)
    action, _, _ = patch_interactions((), mesh.patch_names, mesh.patch_types, q)
    assert [PATCH_ACTION_NAMES[a] for a in action] == ["reflect", "escape"] + ["deposit"] * 4


@pytest.mark.slow
def test_bundled_pipe_inlet_reflects_outlet_escapes(pipe_loaded):
    """The bundled pipe (uniform inlet U = 1 mm/s, R = 0.5 mm): the flux enters through the
    inlet and leaves through the outlet, none through the walls.  Through the outlet
    (parabolic profile) it is U A within 5 % (A the faceted disc); through the inlet 80 to
    100 % of U A, since the vertices on its rim belong to the wall (U = 0) and the uniform
    profile drops to zero across the outer ring of faces of the vertex interpolant."""
    mesh = pipe_loaded.mesh
    q = dict(zip(mesh.patch_names, patch_fluxes(mesh, pipe_loaded.U_vert), strict=True))
    inlet = np.flatnonzero(mesh.bface_patch == mesh.patch_index("inlet"))
    x = mesh.bface_xyz[inlet].reshape(-1, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), axis=1).sum()
    assert area == pytest.approx(np.pi * 0.5e-3**2, rel=0.02)
    assert q["inlet"] < 0 < q["outlet"]
    assert q["outlet"] == pytest.approx(1e-3 * area, rel=0.05)
    assert 0.8 * 1e-3 * area < -q["inlet"] < 1e-3 * area
    assert q["walls"] == 0.0
    action, _, _ = patch_interactions((), mesh.patch_names, mesh.patch_types,
                                      list(q.values()))
    names = dict(zip(mesh.patch_names, (PATCH_ACTION_NAMES[a] for a in action), strict=True))
    assert names == {"inlet": "reflect", "outlet": "escape", "walls": "deposit"}


@pytest.mark.slow
def test_brownian_particles_are_reflected_at_the_inlet(pipe_case, pipe_loaded):
    """Brownian spheres (a = 0.1 um) started on the pipe's inlet in a fluid of low viscosity
    (mu = 1e-6 Pa s with the frozen flow: D = kT / 6 pi mu a = 2e-9 m^2/s, a diffusion
    length per step sqrt(2 D dt) = 2 um, twice the advection U dt): with the default
    (reflect) none escapes through the inlet and every one stays inside x >= 0; with the
    inlet set to escape, a good part of them do escape there."""
    from cfpd_foam.particles import ACTIVE, ESCAPED
    from cfpd_foam.simulate import prepare, run

    over = {"model": "brownian", "nParticles": 300, "deltaT": 1e-3, "endTime": 0.05,
            "particle.diameter": 2e-7, "fluid.mu": 1e-6, "fluid.rho": 1000, "seed": 3}
    inlet = pipe_loaded.mesh.patch_index("inlet")
    job = prepare(load_config(pipe_case, over), pipe_loaded)
    assert job.setup.patch_action[inlet] == REFLECT
    run(job)
    p = job.particles
    assert not np.any((p.fate == ESCAPED) & (p.patch == inlet))
    assert np.all(p.r[p.fate == ACTIVE, 0] >= -1e-12)
    job = prepare(load_config(pipe_case, {**over, "patches.inlet.type": "escape"}),
                  pipe_loaded)
    run(job)
    p = job.particles
    assert np.sum((p.fate == ESCAPED) & (p.patch == inlet)) > 30
