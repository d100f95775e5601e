"""The single-collector filtration cell (foam_cases/collector, Happel's sphere-in-cell).

Fast: Happel's exact flow (``cfpd_foam.validation.happel``) satisfies its own boundary
conditions and continuity, and its porosity parameter and drag tend to the isolated
sphere's as f -> 1; the Wilson interval.

End to end (slow) at the CI mesh (-res ci, 2.5 tets across the gap b - a, ~23k tets):

* mesh and flow: the Allrun's checks (checkMesh OK, residualControl met) plus the drag on
  the collector against Happel's within 12 % (measured -7.0 % at ci, +5.2 % at the coarse
  default) and the vertex velocity against Happel's field (RMS error over the shell);
* deposition (``efficiency_run``, the code of scripts/collector_efficiency.py): every
  particle ends deposited on the collector or escaped through the outlet (none left,
  none lost), eta in [0, 1], eta falls with size in the diffusion regime (0.03 um above
  1 um) and rises with size in the gravity regime (10 um above 1 um); at 10 um what
  settling adds to interception is v_s/U (Yao et al.'s eta_G) within its statistics, and
  the CI mesh's spurious interception (the velocity is linear in the wall tets) stays
  below its measured bound.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cfpd_foam.report.stats import wilson_interval
from cfpd_foam.validation.happel import (
    happel_As,
    happel_drag_factor,
    happel_outer_radius,
    happel_velocity,
    tufenkji_elimelech,
)

A, U, F = 2.5e-4, 1e-5, 0.4


def _shell_points(n, seed=1):
    rng = np.random.default_rng(seed)
    b = happel_outer_radius(A, F)
    r = np.cbrt(rng.uniform(A**3, b**3, n))
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1)[:, None] * r[:, None]


def test_happel_flow_is_the_cell_solution():
    b = happel_outer_radius(A, F)
    d = _shell_points(200) / np.linalg.norm(_shell_points(200), axis=1)[:, None]
    assert np.abs(happel_velocity(A * d, U, A, F)).max() < 1e-12 * U     # no slip
    ub = happel_velocity(b * d, U, A, F)
    np.testing.assert_allclose(np.sum(ub * d, axis=1), -U * d[:, 2], atol=1e-12 * U)
    x = _shell_points(50)
    h = 1e-4 * A
    div = sum((happel_velocity(x + h * e, U, A, F)[:, k]
               - happel_velocity(x - h * e, U, A, F)[:, k]) / (2 * h)
              for k, e in enumerate(np.eye(3)))
    # central differences at h = 1e-4 a: truncation ~1e-6 of the gradients (~A_s U / a)
    assert np.abs(div).max() * A / U < 1e-5
    # the isolated sphere as f -> 1, and the textbook value of A_s at f = 0.4
    assert happel_As(1 - 1e-9) == pytest.approx(1.0, abs=1e-2)
    assert happel_drag_factor(1 - 1e-9) == pytest.approx(1.0, abs=1e-2)
    assert happel_As(0.4) == pytest.approx(37.98, rel=1e-3)
    b1 = happel_outer_radius(A, 1 - 1e-9)                  # 1000 a
    far = happel_velocity(np.array([[0.0, 0.0, 0.999 * b1]]), U, A, 1 - 1e-9)
    assert far[0, 2] == pytest.approx(-U, rel=1e-2)


def test_tufenkji_elimelech_is_the_sum_of_its_terms():
    te = tufenkji_elimelech(0.002, 1e4, 2.5, 1e-3, 0.01, 0.4)
    assert te["eta_0"] == pytest.approx(te["eta_D"] + te["eta_I"] + te["eta_G"])
    assert te["eta_D"] == pytest.approx(2.4 * 37.98 ** (1 / 3) * 0.002**-0.081 * 1e4**-0.715
                                        * 2.5**0.052, rel=1e-3)


def test_wilson_interval():
    lo, hi = wilson_interval(0, 100)
    assert lo == 0 and 0.03 < hi < 0.04          # the rule of three, roughly
    lo, hi = wilson_interval(50, 100)
    assert lo == pytest.approx(1 - hi) and hi - lo == pytest.approx(0.19, abs=0.01)


@pytest.mark.slow
def test_collector_case_mesh_and_flow(collector_ci_case):
    from regression_figures import happel_error

    from cfpd_foam.foam import load_case
    from cfpd_foam.validation.collector import cell_geometry

    s = dict(line.split("=", 1) for line in
             (collector_ci_case / "log.summary").read_text().splitlines() if "=" in line)
    assert s["res"] == "ci" and float(s["porosity"]) == F
    assert float(s["Re_c"]) < 0.01
    assert float(s["drag_over_happel"]) == pytest.approx(1.0, abs=0.12)
    lc = load_case(collector_ci_case)
    assert set(lc.mesh.patch_names) == {"inlet", "outlet", "collector"}
    geo = cell_geometry(collector_ci_case, lc)
    b = happel_outer_radius(A, F)
    # the vertex field's inflow and the projected inlet: pi b^2 U and pi b^2 of the faceted
    # sphere (its facets lie inside the sphere)
    assert geo.q_in == pytest.approx(math.pi * b * b * U, rel=0.01)
    assert geo.a_in == pytest.approx(math.pi * b * b, rel=0.01)
    err = happel_error(collector_ci_case, lc, np.random.default_rng(1), 4000,
                       lc.flow(998.2, 1.0016e-3))
    print("RMS |U - U_Happel| / max", err)
    assert err < 0.05


@pytest.mark.slow
def test_collector_efficiency_fates_and_trends(collector_ci_case):
    from cfpd_foam.foam import load_case
    from cfpd_foam.validation.collector import efficiency_run

    lc = load_case(collector_ci_case)
    runs = {}
    for key, d_um, n, brownian_gravity in (("0.03", 0.03, 600, True), ("1", 1.0, 600, True),
                                           ("10", 10.0, 2000, True),
                                           ("10 interception", 10.0, 2000, False)):
        r = efficiency_run(collector_ci_case, lc, d_um * 1e-6, n, seed=2,
                           brownian=brownian_gravity, gravity=brownian_gravity)
        c = r["counts"]
        print(key, r["eta"], r["eta_lo95"], r["eta_hi95"], r["eta_classical"], c)
        assert c["active"] == 0
        assert set(c) <= {"injected", "active", "deposited_collector", "escaped_outlet"}
        assert c.get("deposited_collector", 0) + c.get("escaped_outlet", 0) == c["injected"] == n
        assert r["rejected_steps"] == 0
        assert 0.0 <= r["eta_lo95"] <= r["eta"] <= r["eta_hi95"] <= 1.0
        runs[key] = r
    # diffusion regime: smaller particles deposit more; gravity regime: larger ones do;
    # the 95 % intervals do not overlap (measured 0.27, 0.093, 0.39)
    assert runs["0.03"]["eta_lo95"] > runs["1"]["eta_hi95"]
    assert runs["10"]["eta_lo95"] > runs["1"]["eta_hi95"]
    # interception alone (no Brownian force, no gravity) on the CI mesh: well above
    # Happel's 1.5 A_s N_R^2 = 0.023, because the velocity is linear in the wall tets (the
    # wall-normal part O(y h) instead of O(y^2)): measured 0.10 here, 0.058 at coarse
    ri = runs["10 interception"]
    assert ri["eta_I"] < ri["eta"] < 0.15
    # settling: what gravity adds at 10 um is eta_G = v_s / U (Yao et al.; exact for a
    # uniform settling velocity).  Measured 0.2861 against 0.2819.  Tolerance: 3 binomial
    # standard errors of the difference of the two runs (taken as independent: same seed,
    # so the true spread is smaller), ~0.05, plus 0.02 for the interaction of settling and
    # interception that the sum leaves out
    r = runs["10"]
    se = math.hypot(*(math.sqrt(x["deposited"] * (1 - x["deposited"] / x["n"])) / x["n"]
                      * x["flux_scale"] for x in (r, ri)))
    assert r["eta"] - ri["eta"] == pytest.approx(r["eta_G"], abs=3 * se + 0.02)


@pytest.mark.slow
def test_mesh_levels_table(collector_ci_case, tmp_path):
    """scripts/collector_efficiency.py --levels (the README's convergence table): the CI
    cell as one level (30 particles at one size and an interception-only run), then --merge
    of that level's JSON twice; each level's checkMesh figures and eta."""
    import importlib.util
    import json

    from conftest import ROOT

    from cfpd_foam.foam import load_case
    from cfpd_foam.validation.meshlevels import checkmesh_quality

    q = checkmesh_quality(collector_ci_case)
    lc = load_case(collector_ci_case)
    assert q.cells == lc.mesh.n_tets and q.points == lc.mesh.points.shape[0]
    # measured at -res ci: 56.7 deg, 0.85, 7.9
    assert 0 < q.mean_non_orth_deg < q.max_non_orth_deg < 80 and 0 < q.max_skewness < 4
    assert 1 < q.max_aspect_ratio < 20
    spec = importlib.util.spec_from_file_location(
        "collector_efficiency", ROOT / "scripts" / "collector_efficiency.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--levels", str(collector_ci_case), "--n", "30", "--d", "0.03",
                     "--interception", "10", "--out", str(tmp_path / "one")]) == 0
    one = str(tmp_path / "one_levels.json")
    assert mod.main(["--merge", one, one, "--out", str(tmp_path / "coll")]) == 0
    meta = json.loads((tmp_path / "coll_levels.json").read_text())
    assert [lv["quality"]["cells"] for lv in meta["levels"]] == [q.cells] * 2
    e = [(lv["runs"][0]["eta"], lv["interception"][0]["eta"]) for lv in meta["levels"]]
    assert e[0] == e[1] and all(0 < x <= 1 for x in e[0])
    table = (tmp_path / "coll_levels.md").read_text().splitlines()
    assert len(table) == 2 + 2 + 1 + 2 + 2 and "interception only" in table[-1]
