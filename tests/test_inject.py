"""Injection: flux weighting, boxes, files, and the report of rejected positions."""

from __future__ import annotations

import numpy as np
import pytest

from cfpd_foam.config import TRACK_PROPERTIES, ConfigError, load_config
from cfpd_foam.inject import (
    InjectionError,
    check_injection_patch,
    inject_box,
    inject_patch,
    inject_positions,
    patch_faces_flux,
    read_positions,
)
from cfpd_foam.mesh import wall_candidates
from cfpd_foam.meshgen import box_mesh


def parabolic_box():
    mesh = box_mesh((4, 8, 8), patch_types=("patch", "patch", "wall", "wall", "wall", "wall"))
    y, z = mesh.points[:, 1], mesh.points[:, 2]
    U = np.zeros_like(mesh.points)
    U[:, 0] = 16 * y * (1 - y) * z * (1 - z)
    return mesh, U


def test_patch_injection_is_flux_weighted():
    """Positions on the inlet have density proportional to U.n: the sample mean of u equals
    int u^2 dA / int u dA of the (piecewise-linear) inlet field.  20000 samples: the std of
    the mean is std(u)/sqrt(N) ~ 0.002 of the peak; tolerance 5 sigma."""
    mesh, U = parabolic_box()
    rng = np.random.default_rng(0)
    res = inject_patch(mesh, U, "xmin", 20000, lambda k: np.zeros(k), rng)
    assert res.r.shape == (20000, 3) and np.all(res.cell >= 0)
    assert np.allclose(res.r[:, 0], 0.0, atol=1e-6)
    # sampled u at the positions (linear in each inlet triangle)
    from cfpd_foam.flow import build_flow, sample

    flow = build_flow(mesh, U, np.zeros((len(U), 3, 3)), 1000.0, 1e-3)
    u, _ = sample(mesh, flow, res.cell, res.r)
    # reference by quadrature over the inlet triangles (degree-2 exact rule on each face)
    faces, flux = patch_faces_flux(mesh, U, 0)
    un = U[mesh.bfaces[faces], 0]                      # (F, 3) vertex values
    area = flux / np.maximum(un.mean(axis=1), 1e-300)
    area[un.mean(axis=1) == 0] = 0
    # int over a triangle of (linear)^2 = A/6 (sum u_i^2 + sum_{i<j} u_i u_j)
    i2 = area / 6 * (np.sum(un**2, axis=1) + un[:, 0] * un[:, 1] + un[:, 0] * un[:, 2]
                     + un[:, 1] * un[:, 2])
    ref = i2.sum() / flux.sum()
    sd = u[:, 0].std() / np.sqrt(len(u))
    assert u[:, 0].mean() == pytest.approx(ref, abs=5 * sd)
    # and clearly not the area-weighted mean
    assert abs(u[:, 0].mean() - flux.sum() / area.sum()) > 20 * sd


def test_patch_without_inflow_is_refused():
    mesh, U = parabolic_box()
    with pytest.raises(InjectionError, match="no inflow"):
        inject_patch(mesh, U, "xmax", 10, lambda k: np.zeros(k), np.random.default_rng(0))
    with pytest.raises(InjectionError, match="no patch 'nope'"):
        inject_patch(mesh, U, "nope", 10, lambda k: np.zeros(k), np.random.default_rng(0))


def test_box_injection_redraws_and_reports():
    mesh, _ = parabolic_box()
    ptr, idx = wall_candidates(mesh, np.array([False, False, True, True, True, True]), 0.05)
    res = inject_box(mesh, (-0.5, 0.2, 0.2), (0.5, 0.8, 0.8), 1000,
                     lambda k: np.full(k, 0.05), np.random.default_rng(1), wall_ptr=ptr,
                     wall_idx=idx)
    assert res.r.shape[0] == 1000 and np.all(res.r[:, 0] >= 0)
    # half the box lies outside the mesh: about 1000 draws were redrawn (binomial, 5 sigma)
    assert abs(res.redrawn_outside - 1000) < 5 * np.sqrt(2000 * 0.25) + 50
    assert res.report()["redrawn_outside_mesh"] == res.redrawn_outside


def test_file_positions_rejected_are_reported(tmp_path):
    mesh, _ = parabolic_box()
    pts = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [0.5, 0.5, 0.01], [0.2, 0.3, 0.4]])
    f = tmp_path / "p.csv"
    np.savetxt(f, pts, delimiter=",", header="x,y,z", comments="")
    got = read_positions(f)
    np.testing.assert_array_equal(got, pts)
    ptr, idx = wall_candidates(mesh, np.array([False, False, True, True, True, True]), 0.05)
    res = inject_positions(mesh, got, np.full(4, 0.05), wall_ptr=ptr, wall_idx=idx)
    assert res.r.shape[0] == 2 and list(res.index) == [0, 3]
    assert res.rejected_outside == 1 and res.rejected_near_wall == 1
    assert res.rejected_reason == ["outside mesh", "closer than radius to wall"]
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2\n3,4\n")
    with pytest.raises(InjectionError, match="expected N rows of 3"):
        read_positions(bad)


def test_check_injection_patch(tmp_path):
    (tmp_path / "constant").mkdir()
    (tmp_path / "constant" / "transportProperties").write_text("nu 1e-6;\n")
    names = ["inlet", "outlet", "wall"]
    check_injection_patch(load_config(tmp_path), names)
    check_injection_patch(load_config(tmp_path, {"injection.type": "box",
                                                 "injection.min": "(0 0 0)",
                                                 "injection.max": "(1 1 1)",
                                                 "injection.patch": "inlte"}), names)
    with pytest.raises(ConfigError) as e:
        check_injection_patch(load_config(tmp_path, {"injection.patch": "inlte"}), names)
    msg = str(e.value)
    assert msg.startswith(f"{tmp_path / TRACK_PROPERTIES} (absent): entry 'injection.patch'")
    assert "(inlet, outlet, wall), got 'inlte' (did you mean 'inlet'?)" in msg
    assert "`injection { patch <name>; }`" in msg


@pytest.mark.slow
def test_wrong_injection_patch_is_a_settings_error(pipe_case, pipe_loaded):
    """``prepare`` checks the injection patch first: a misspelt name gets the message of
    ``check_injection_patch`` (settings file, entry, the mesh's patches, the closest one),
    not the InjectionError of ``inject_patch``."""
    from cfpd_foam.simulate import prepare

    cfg = load_config(pipe_case, {"injection.patch": "inlte"})
    with pytest.raises(ConfigError) as e:
        prepare(cfg, pipe_loaded)
    msg = str(e.value)
    assert msg.startswith(f"{pipe_case / TRACK_PROPERTIES}: entry 'injection.patch'")
    assert "did you mean 'inlet'" in msg and "walls" in msg


def test_unreadable_npy_says_what_is_expected(tmp_path):
    bad = tmp_path / "p.npy"
    bad.write_bytes(b"garbage")
    with pytest.raises(InjectionError, match=r"p.npy: cannot read positions .*Expected a .npy "
                       r"file of an \(N, 3\) float array"):
        read_positions(bad)
    np.save(bad, np.array([object()], dtype=object))
    with pytest.raises(InjectionError, match="not a numeric .npy array"):
        read_positions(bad)
