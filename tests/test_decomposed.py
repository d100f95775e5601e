"""Decomposed cases: the pipe solved on 2 MPI ranks (Allrun -np 2 -reconstruct), read from
its processor*/ directories and from the reconstructed case.

The reader copies the processors' values into the global numbering (no arithmetic), so
the mesh and U are bit-identical to reconstructPar's; grad(U) of the reconstructed case is
computed again in serial by Allrun (reconstructPar loses its patch values), so it and the
vertex fields agree to round-off: the tolerance is 1e-12 of the field's maximum (measured:
2e-16 for U, 2e-15 for grad U).
"""

from __future__ import annotations

import json
import logging
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import CASES, solve

from cfpd_foam.foam import FoamCaseError, load_case, read_case
from cfpd_foam.foam.decomposed import decomposed_case, open_decomposed

T_END = "0.15"       # the coarse pipe has converged (residuals < 1e-5) by t ~ 0.1 s
H = "2e-4"           # ~5000 tets: a short parallel solve
ROUND_OFF = 1e-12


def _sources(name: str, root: Path) -> Path:
    """A copy of the bundled case's sources (no mesh, results or caches) and foam_cases/bin."""
    shutil.copytree(CASES / "bin", root / "bin")
    shutil.copytree(CASES / name, root / name, ignore=shutil.ignore_patterns(
        "processor*", "polyMesh", "[1-9]*", "0.*", "log.*", "*.msh", "postProcessing",
        ".cfpd_cache", "*_positions.csv", "decomposeParDict"))
    return root / name


@pytest.fixture(scope="module")
def par_pipe(tmp_path_factory) -> Path:
    """The coarse pipe solved with -np 2 and reconstructed (both forms in one case)."""
    case = _sources("pipe", tmp_path_factory.mktemp("par"))
    return solve(case, "-np", "2", "-reconstruct", "-h", H, "-T", T_END)


def _copy(case: Path, dst: Path, top_level: bool = True) -> Path:
    """A copy of a solved case; without the case's own mesh and times if not top_level."""
    skip = ["log.*", ".cfpd_cache", "postProcessing"]
    shutil.copytree(case, dst, ignore=shutil.ignore_patterns(*skip))
    if not top_level:
        shutil.rmtree(dst / "constant" / "polyMesh")
        shutil.rmtree(dst / T_END)
    return dst


@pytest.mark.slow
def test_allrun_parallel_writes_both_forms(par_pipe):
    summary = dict(line.split("=", 1) for line in
                   (par_pipe / "log.summary").read_text().splitlines())
    assert summary["np"] == "2" and summary["reconstructed"] == "yes"
    for k in (0, 1):
        assert (par_pipe / f"processor{k}" / T_END / "grad(U)").is_file()
    assert (par_pipe / T_END / "grad(U)").is_file()
    # the parallel log of the solver has both ranks
    assert "nProcs : 2" in (par_pipe / "log.icoFoam").read_text()


@pytest.mark.slow
def test_decomposed_reads_like_reconstructed(par_pipe):
    dec = open_decomposed(par_pipe)
    assert dec.time == T_END and [d.name for d in dec.processors] == ["processor0", "processor1"]
    a, b = dec.read(), read_case(par_pipe)
    for k in ("points", "faces", "owner", "neighbour"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.patches == b.patches and a.n_cells == b.n_cells
    assert np.array_equal(a.U.cells, b.U.cells) and a.U.patch_bc == b.U.patch_bc
    gmax = np.abs(b.gradU.cells).max()
    assert np.abs(a.gradU.cells - b.gradU.cells).max() <= ROUND_OFF * gmax
    for name, v in a.gradU.patch_values.items():
        assert np.abs(v - b.gradU.patch_values[name]).max() <= ROUND_OFF * gmax

    # the tracker's view: same tets and boundary faces (up to ordering), same vertex fields
    ld = load_case(par_pipe, use_cache=False, decomposed=True)
    lr = load_case(par_pipe, use_cache=False, decomposed=False)
    assert ld.time == lr.time == T_END
    md, mr = ld.mesh, lr.mesh
    assert md.patch_names == mr.patch_names and md.patch_types == mr.patch_types

    def tet_set(m):
        return {tuple(r) for r in np.round(np.sort(m.points[m.tets], axis=1).reshape(
            len(m.tets), -1), 15)}

    assert tet_set(md) == tet_set(mr)
    for pi in range(len(mr.patch_names)):
        fd = np.sort(md.bfaces[md.bface_patch == pi], axis=1)
        fr = np.sort(mr.bfaces[mr.bface_patch == pi], axis=1)
        assert {tuple(r) for r in md.points[fd].reshape(len(fd), -1)} == \
            {tuple(r) for r in mr.points[fr].reshape(len(fr), -1)}
    # vertex values: compare at the same points (the meshes share the point list)
    assert np.array_equal(md.points, mr.points)
    assert np.abs(ld.U_vert - lr.U_vert).max() <= ROUND_OFF * np.abs(lr.U_vert).max()
    assert np.abs(ld.G_vert - lr.G_vert).max() <= ROUND_OFF * np.abs(lr.G_vert).max()


@pytest.mark.slow
def test_tracking_decomposed_equals_reconstructed(par_pipe, tmp_path):
    """The same seeded run on the decomposed-only copy (no mesh or times of its own: read
    from processor*/ automatically) and on the reconstructed copy: the same fates."""
    from cfpd_foam.io.h5md import read_state
    from cfpd_foam.track import run_case

    dec_only = _copy(par_pipe, tmp_path / "dec", top_level=False)
    rec_only = _copy(par_pipe, tmp_path / "rec")
    for d in rec_only.glob("processor*"):
        shutil.rmtree(d)
    assert decomposed_case(dec_only) is not None and decomposed_case(rec_only) is None
    over = {"model": "tracer", "nParticles": "200", "endTime": "8", "deltaT": "0.01",
            "writeInterval": "1", "seed": "7", "output.positions": "false",
            "output.tracks": "false", "output.hdf5": "true", "name": "par"}
    runs = [run_case(c, over) for c in (dec_only, rec_only)]
    (rd, sd), (rr, sr) = runs
    assert sd["injected"] == sr["injected"] == 200
    for k in ("active", "deposited", "escaped"):
        assert sd[k] == sr[k], k
    # near the axis (u up to 2 mm/s) they cross the 10 mm pipe in 8 s, near the wall not
    assert 0 < sd["escaped"]["total"] < 200 and sd["active"] > 0
    pd, pr = read_state(rd / "trajectories.h5"), read_state(rr / "trajectories.h5")
    assert np.array_equal(pd.fate, pr.fate)
    # tracer paths through fields equal to round-off stay within 1 nm (the pipe is 1 mm wide)
    assert np.abs(pd.r - pr.r).max() < 1e-9
    assert json.loads((rd / "summary.json").read_text())["injected"] == 200


@pytest.mark.slow
def test_incomplete_decompositions_are_clear_errors(par_pipe, tmp_path, caplog):
    # a processor directory missing (numberOfSubdomains 2 in system/decomposeParDict)
    c = _copy(par_pipe, tmp_path / "a", top_level=False)
    shutil.rmtree(c / "processor1")
    with pytest.raises(FoamCaseError, match=r"incomplete: processor1 missing"):
        load_case(c, use_cache=False)
    # ... and without the dictionary: the cells that no processor holds
    (c / "system" / "decomposeParDict").unlink()
    with pytest.raises(FoamCaseError, match=r"cells are in no processor"):
        load_case(c, use_cache=False)
    # an addressing file missing
    c = _copy(par_pipe, tmp_path / "b", top_level=False)
    (c / "processor0" / "constant" / "polyMesh" / "cellProcAddressing").unlink()
    with pytest.raises(FoamCaseError, match=r"processor0/constant/polyMesh/cellProcAddressing"
                                            r": missing"):
        load_case(c, use_cache=False)
    # the processors end at different times: the latest common one is read, with a warning
    c = _copy(par_pipe, tmp_path / "c", top_level=False)
    shutil.copytree(c / "processor0" / T_END, c / "processor0" / "0.2")
    with caplog.at_level(logging.WARNING, logger="cfpd_foam.foam.decomposed"):
        assert open_decomposed(c).time == T_END
    assert "processor0 0.2, processor1 " + T_END in caplog.text
    with pytest.raises(FoamCaseError, match=r"time 0.2 with U is not in processor1"):
        open_decomposed(c, 0.2)
    # no solved time in all of them
    shutil.rmtree(c / "processor1" / T_END)
    with pytest.raises(FoamCaseError, match=r"no solved time .* in every processor"):
        load_case(c, use_cache=False)
    # a case that is not decomposed, asked to be read as one
    src = _sources("pipe", tmp_path / "e")
    with pytest.raises(FoamCaseError, match="not decomposed"):
        open_decomposed(src)
    # a collated decomposition (processors2/) is named, with what to do
    (src / "processors2").mkdir()
    with pytest.raises(FoamCaseError, match="processors2 is a collated decomposition"):
        load_case(src)


def test_allrun_parallel_options_are_checked(tmp_path):
    case = _sources("pipe", tmp_path)
    for args, msg in ((["-np", "0"], "-np must be a positive integer"),
                      (["-np", "x"], "-np must be a positive integer"),
                      (["-reconstruct"], "-reconstruct needs -np N")):
        res = subprocess.run(["bash", str(case / "Allrun"), *args], cwd=case,
                             capture_output=True, text=True)
        assert res.returncode == 1 and msg in res.stderr, (args, res.stderr)
