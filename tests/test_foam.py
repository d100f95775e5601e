"""The OpenFOAM case reader, tet topology and vertex values (cfpd_foam/foam/)."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from cfpd_foam.flow import flow_tables
from cfpd_foam.foam import FoamCaseError, load_case, read_case
from cfpd_foam.foam.case import list_times, select_time
from cfpd_foam.foam.vertex_values import vertex_gradients, vertex_values
from cfpd_foam.mesh import tetmesh_from_tets
from cfpd_foam.meshgen import BOX_PATCHES, box_mesh, box_patch_of_face, box_tets


def copy_case(src: Path, dst: Path) -> Path:
    """Copy a solved case (system, constant, 0 and the latest time) without caches."""
    dst.mkdir()
    for d in ("system", "constant", "0", list_times(src)[-1]):
        shutil.copytree(src / d, dst / d, ignore=shutil.ignore_patterns(".cfpd_cache"))
    return dst


# ---------------------------------------------------------------- vertex values
def test_vertex_values_exact_for_linear_fields_and_dirichlet_priority():
    mesh = box_mesh((6, 5, 4), patch_types=("patch", "patch", "wall", "wall", "wall", "wall"))
    rng = np.random.default_rng(0)
    A = rng.normal(size=(3, 3))
    b = rng.normal(size=3)
    cell_vals = mesh.centroids @ A.T + b
    fc = mesh.bface_xyz.reshape(-1, 3, 3).mean(axis=1)
    face_vals = fc @ A.T + b
    none = np.zeros(len(fc), dtype=bool)
    out = vertex_values(mesh.points, mesh.tets, cell_vals, mesh.bfaces, face_vals, none,
                        np.ones(len(fc), int))
    exact = mesh.points @ A.T + b
    # weighted least squares reproduces a linear field (up to the tiny Tikhonov bias)
    np.testing.assert_allclose(out, exact, atol=1e-4 * np.abs(exact).max())
    interior = np.all((mesh.points > 1e-9) & (mesh.points < 1 - 1e-9), axis=1)
    np.testing.assert_allclose(out[interior], exact[interior], atol=1e-9)
    # Dirichlet: walls (priority 2) impose zero, the inlet (priority 1) a uniform value
    wall = np.isin(mesh.bface_patch, [2, 3, 4, 5])
    inlet = mesh.bface_patch == 0
    vals = face_vals.copy()
    vals[wall] = 0.0
    vals[inlet] = [1.0, 0.0, 0.0]
    pri = np.where(wall, 2, 1)
    out = vertex_values(mesh.points, mesh.tets, cell_vals, mesh.bfaces, vals, wall | inlet, pri)
    wv = np.unique(mesh.bfaces[wall])
    assert np.all(out[wv] == 0.0)        # exactly zero, including the inlet rim
    iv = np.setdiff1d(np.unique(mesh.bfaces[inlet]), wv)
    np.testing.assert_array_equal(out[iv], np.tile([1.0, 0.0, 0.0], (iv.size, 1)))


def _jittered_box(n=(6, 5, 4), seed=0):
    """A unit box of tets whose interior points are moved by up to 15 % of a cell (an
    irregular mesh: no symmetry helps), x faces 'patch', the others 'wall'."""
    rng = np.random.default_rng(seed)
    pts, tets = box_tets(n)
    inner = np.all((pts > 1e-9) & (pts < 1 - 1e-9), axis=1)
    pts = pts.copy()
    pts[inner] += rng.uniform(-0.15, 0.15, (inner.sum(), 3)) / np.array(n)
    return tetmesh_from_tets(pts, tets, box_patch_of_face((0, 0, 0), (1, 1, 1)),
                             list(BOX_PATCHES), ["patch", "patch"] + ["wall"] * 4)


@pytest.mark.parametrize("curvature", [0.0, 1.0])
def test_vertex_gradients_exact_for_linear_and_quadratic_fields(curvature):
    """The quadratic fit reproduces linear fields to round-off and quadratic fields up to
    its Tikhonov bias (measured 7e-14 and 2e-8 relative), at interior and boundary
    vertices, with or without Dirichlet faces; lap U of the flow tables is then exact."""
    mesh = _jittered_box()
    rng = np.random.default_rng(1)
    A = rng.normal(size=(3, 3))
    b = rng.normal(size=3)
    H = rng.normal(size=(3, 3, 3))
    H = curvature * (H + H.transpose(0, 2, 1)) / 2

    def field(x):
        return x @ A.T + b + 0.5 * np.einsum("nj,ijk,nk->ni", x, H, x)

    exact = A[None] + np.einsum("ijk,nk->nij", H, mesh.points)
    fc = mesh.bface_xyz.reshape(-1, 3, 3).mean(axis=1)
    wall = np.isin(mesh.bface_patch, [2, 3, 4, 5])
    tol = 1e-11 if curvature == 0 else 1e-6
    for dirichlet in (np.zeros_like(wall), wall):
        G = vertex_gradients(mesh.points, mesh.tets, field(mesh.points),
                             field(mesh.centroids), mesh.bfaces, field(fc), dirichlet)
        assert G.shape == (len(mesh.points), 3, 3)
        np.testing.assert_allclose(G, exact, atol=tol * np.abs(exact).max())
        lap = flow_tables(mesh, field(mesh.points), G)["lapU"]
        np.testing.assert_allclose(lap, np.broadcast_to(np.einsum("ijj->i", H), lap.shape),
                                   atol=100 * tol * max(np.abs(H).max(), 1.0))


@pytest.mark.parametrize("n", [(1, 1, 1), (2, 1, 1)])
def test_vertex_gradients_on_tiny_meshes(n):
    """Stencils with fewer samples than the 10 coefficients (one cube of 6 tets, where
    each 2-ring is the whole mesh): the Tikhonov term on H keeps the fit regular and a
    linear field is still reproduced, imposed values or not, to the round-off of such
    ill-conditioned normal equations (measured 6e-8)."""
    mesh = box_mesh(n)
    A = np.array([[1.0, -2.0, 0.5], [0.0, 3.0, 1.0], [2.0, 0.0, -1.0]])
    field = lambda x: x @ A.T + 1.0  # noqa: E731
    fc = mesh.bface_xyz.reshape(-1, 3, 3).mean(axis=1)
    for dirichlet in (np.zeros(len(fc), dtype=bool), mesh.bface_patch == 0):
        G = vertex_gradients(mesh.points, mesh.tets, field(mesh.points),
                             field(mesh.centroids), mesh.bfaces, field(fc), dirichlet)
        np.testing.assert_allclose(G, np.broadcast_to(A, G.shape), atol=1e-6)


# ---------------------------------------------------------------- real case
@pytest.mark.slow
def test_read_pipe(pipe_case):
    fc = read_case(pipe_case)
    assert fc.n_cells > 10000
    names = [p.name for p in fc.patches]
    assert set(names) == {"inlet", "outlet", "walls"}
    types = {p.name: p.type for p in fc.patches}
    assert types["walls"] == "wall"
    assert fc.U.cells.shape == (fc.n_cells, 3)
    assert fc.gradU.cells.shape == (fc.n_cells, 3, 3)
    # velocity gradient convention: dUx/dr dominates, i.e. G[0, 1] and G[0, 2], not G[1, 0]
    G = fc.gradU.cells
    assert np.abs(G[:, 0, 1]).mean() > 10 * np.abs(G[:, 1, 0]).mean()


@pytest.mark.slow
def test_load_case_builds_consistent_tetmesh(pipe_case):
    lc = load_case(pipe_case, use_cache=False)
    m = lc.mesh
    assert np.all(m.volume > 0)
    # the patches' face areas: inlet and outlet discs of radius ~R
    x = m.bface_xyz.reshape(-1, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), axis=1)
    a_in = area[m.bface_patch == m.patch_index("inlet")].sum()
    assert a_in == pytest.approx(np.pi * 0.5e-3**2, rel=0.01)
    # internal faces are shared by exactly two tets and symmetric
    nb = m.neighbours
    c, k = np.nonzero(nb >= 0)
    assert np.all(np.any(nb[nb[c, k]] == c[:, None], axis=1))
    # the boundary faces listed once each
    assert (nb < 0).sum() == m.bfaces.shape[0]
    # a cached load gives identical arrays
    lc2 = load_case(pipe_case)
    lc3 = load_case(pipe_case)
    assert lc3.from_cache
    np.testing.assert_array_equal(lc2.mesh.geo, lc3.mesh.geo)
    np.testing.assert_array_equal(lc2.U_vert, lc3.U_vert)


@pytest.mark.slow
def test_channel_ascii_compressed(channel_case):
    t = select_time(channel_case)
    assert (channel_case / t / "U.gz").exists() or (channel_case / t / "U").exists()
    lc = load_case(channel_case, use_cache=False)
    walls = lc.mesh.patch_index("walls")
    wv = np.unique(lc.mesh.bfaces[lc.mesh.bface_patch == walls])
    assert np.all(lc.U_vert[wv] == 0.0)


# ---------------------------------------------------------------- errors
def test_not_a_case(tmp_path):
    with pytest.raises(FoamCaseError, match="not an OpenFOAM case"):
        read_case(tmp_path)
    with pytest.raises(FoamCaseError, match="no such directory"):
        read_case(tmp_path / "nope")


@pytest.mark.slow
def test_errors_on_a_real_case(pipe_case, tmp_path):
    case = copy_case(pipe_case, tmp_path / "c")
    t = list_times(case)[-1]
    with pytest.raises(FoamCaseError, match=r"time 123 not found.*times"):
        read_case(case, time=123)
    for f in case.glob(f"{t}/grad(U)*"):
        f.unlink()
    with pytest.raises(FoamCaseError, match=r"grad\(U\).*postProcess -func 'grad\(U\)'"):
        read_case(case)
    for f in case.glob(f"{t}/U*"):
        f.unlink()
    # only the initial conditions hold U
    with pytest.raises(FoamCaseError, match="only the initial conditions"):
        read_case(case)
    for f in case.glob("0/U*"):
        f.unlink()
    with pytest.raises(FoamCaseError, match="no time directory holds a U field"):
        read_case(case)


@pytest.mark.slow
def test_decomposed_not_reconstructed(pipe_case, tmp_path):
    case = copy_case(pipe_case, tmp_path / "c")
    (case / "processor0" / "constant").mkdir(parents=True)
    shutil.move(case / "constant" / "polyMesh", case / "processor0" / "constant" / "polyMesh")
    with pytest.raises(FoamCaseError, match="reconstructPar"):
        read_case(case)


def _hex_case(root: Path) -> Path:
    """A one-hex polyMesh with U and grad(U), written by hand."""
    pm = root / "constant" / "polyMesh"
    pm.mkdir(parents=True)
    (root / "system").mkdir()
    (root / "1").mkdir()
    hdr = "FoamFile {{ version 2.0; format ascii; class {cls}; object {obj}; }}\n"
    (root / "system" / "controlDict").write_text(hdr.format(cls="dictionary", obj="controlDict")
                                                 + "application icoFoam;\n")
    pts = "8 ( (0 0 0) (1 0 0) (1 1 0) (0 1 0) (0 0 1) (1 0 1) (1 1 1) (0 1 1) )\n"
    (pm / "points").write_text(hdr.format(cls="vectorField", obj="points") + pts)
    faces = "6 ( 4(0 3 2 1) 4(4 5 6 7) 4(0 1 5 4) 4(2 3 7 6) 4(0 4 7 3) 4(1 2 6 5) )\n"
    (pm / "faces").write_text(hdr.format(cls="faceList", obj="faces") + faces)
    (pm / "owner").write_text(hdr.format(cls="labelList", obj="owner") + "6 (0 0 0 0 0 0)\n")
    (pm / "neighbour").write_text(hdr.format(cls="labelList", obj="neighbour") + "0 ()\n")
    (pm / "boundary").write_text(hdr.format(cls="polyBoundaryMesh", obj="boundary")
                                 + "1 ( walls { type wall; nFaces 6; startFace 0; } )\n")
    (root / "1" / "U").write_text(
        hdr.format(cls="volVectorField", obj="U")
        + "dimensions [0 1 -1 0 0 0 0]; internalField uniform (0 0 0);\n"
        + "boundaryField { walls { type noSlip; } }\n")
    (root / "1" / "grad(U)").write_text(
        hdr.format(cls="volTensorField", obj="grad(U)")
        + "dimensions [0 0 -1 0 0 0 0]; internalField uniform (0 0 0 0 0 0 0 0 0);\n"
        + "boundaryField { walls { type calculated; value uniform (0 0 0 0 0 0 0 0 0); } }\n")
    return root


def test_hexahedron_is_decomposed(tmp_path):
    """One hexahedron (a polyMesh written by hand): read, split into 12 tets about its
    centre, which is vertex 8 and carries the cell value; the walls' vertices U = 0."""
    case = _hex_case(tmp_path / "hex")
    fc = read_case(case)
    assert not fc.is_tet and fc.cell_kinds == "1 hexahedra"
    lc = load_case(case, use_cache=False)
    m = lc.mesh
    assert m.n_tets == 12 and m.points.shape[0] == 9
    np.testing.assert_allclose(m.points[8], [0.5, 0.5, 0.5], atol=1e-15)
    assert m.volume.sum() == pytest.approx(1.0, rel=1e-12)
    assert np.all(lc.U_vert == 0.0) and lc.dimension == "3-D"


def test_broken_face_is_a_clear_error(tmp_path):
    case = _hex_case(tmp_path / "hex")
    f = case / "constant" / "polyMesh" / "faces"
    f.write_text(f.read_text().replace("4(0 3 2 1)", "2(0 3)"))
    with pytest.raises(FoamCaseError, match=r"polyMesh/faces: face 0 has 2 points"):
        read_case(case)


# ---------------------------------------------------- damaged files: counts, NaN, gzip
def _tet_case(root: Path, u_rows: str = "(1 0 0)", u_count: int = 1, gz: bool = False
              ) -> Path:
    """A one-tetrahedron ASCII case written by hand (U and grad(U) at time 1)."""
    pm = root / "constant" / "polyMesh"
    pm.mkdir(parents=True)
    (root / "system").mkdir()
    (root / "1").mkdir()
    hdr = "FoamFile {{ version 2.0; format ascii; class {cls}; object {obj}; }}\n"
    (root / "system" / "controlDict").write_text(hdr.format(cls="dictionary", obj="controlDict"))
    files = {
        pm / "points": hdr.format(cls="vectorField", obj="points")
        + "4 ( (0 0 0) (1 0 0) (0 1 0) (0 0 1) )\n",
        pm / "faces": hdr.format(cls="faceList", obj="faces")
        + "4 ( 3(0 2 1) 3(0 1 3) 3(0 3 2) 3(1 2 3) )\n",
        pm / "owner": hdr.format(cls="labelList", obj="owner") + "4 (0 0 0 0)\n",
        pm / "neighbour": hdr.format(cls="labelList", obj="neighbour") + "0 ()\n",
        pm / "boundary": hdr.format(cls="polyBoundaryMesh", obj="boundary")
        + "1 ( walls { type wall; nFaces 4; startFace 0; } )\n",
        root / "1" / "U": hdr.format(cls="volVectorField", obj="U")
        + f"dimensions [0 1 -1 0 0 0 0];\ninternalField nonuniform List<vector> {u_count}\n"
        + f"(\n{u_rows}\n)\n;\nboundaryField {{ walls {{ type fixedValue; value nonuniform "
        + "List<vector> 4 ((0 0 0) (0 0 0) (0 0 0) (0 0 0)); } }\n",
        root / "1" / "grad(U)": hdr.format(cls="volTensorField", obj="grad(U)")
        + "dimensions [0 0 -1 0 0 0 0];\ninternalField uniform (0 0 0 0 0 0 0 0 0);\n"
        + "boundaryField { walls { type calculated; value uniform (0 0 0 0 0 0 0 0 0); } }\n",
    }
    for p, text in files.items():
        if gz:
            import gzip

            p.with_name(p.name + ".gz").write_bytes(gzip.compress(text.encode()))
        else:
            p.write_text(text)
    return root


def test_tiny_tet_case_reads(tmp_path):
    fc = read_case(_tet_case(tmp_path / "t"))
    assert fc.n_cells == 1 and fc.U.cells.tolist() == [[1.0, 0.0, 0.0]]
    assert read_case(_tet_case(tmp_path / "g", gz=True)).n_cells == 1


@pytest.mark.parametrize("gz", [False, True])
@pytest.mark.parametrize("rows, count, words", [
    ("(1 0 0)", 3, "announces 3 rows but the list holds 1"),
    ("(1 0 0) (1 0 0)", 1, "announces 1 rows but the list holds 2"),
])
def test_ascii_count_mismatch_names_file_and_counts(tmp_path, gz, rows, count, words):
    case = _tet_case(tmp_path / "t", u_rows=rows, u_count=count, gz=gz)
    with pytest.raises(FoamCaseError, match=words) as e:
        read_case(case)
    assert f"1/U{'.gz' if gz else ''}: entry 'internalField'" in str(e.value)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_ascii_values_name_file_and_cells(tmp_path, value):
    case = _tet_case(tmp_path / "t", u_rows=f"(1 {value} 0)")
    with pytest.raises(FoamCaseError, match=r"1/U: entry 'internalField' holds non-finite "
                       r"values \(nan or inf\) in 1 of 1 cells \(first, counting from 0: 0\)"):
        read_case(case)


def test_damaged_gzip_and_empty_files(tmp_path):
    case = _tet_case(tmp_path / "t", gz=True)
    u = case / "1" / "U.gz"
    u.write_bytes(u.read_bytes()[:-20])
    with pytest.raises(FoamCaseError, match=r"U.gz: damaged gzip file"):
        read_case(case)
    case = _tet_case(tmp_path / "e")
    (case / "constant" / "polyMesh" / "owner").write_text("")
    with pytest.raises(FoamCaseError, match=r"polyMesh/owner: the file is empty"):
        read_case(case)


def _binary_list(path: Path) -> tuple[bytes, int, int]:
    """(content, offset of the first row, count) of the first binary list of a file."""
    data = path.read_bytes()
    m = re.search(rb"(?:internalField\s+nonuniform\s+List<\w+>\s+|\n)(\d+)\s*\(",
                  data[data.index(b"FoamFile"):])
    off = data.index(b"FoamFile") + m.end()
    return data, off, int(m.group(1))


@pytest.mark.parametrize("name, row", [("0.5/U", 24), ("0.5/grad(U)", 72),
                                       ("constant/polyMesh/points", 24)])
def test_binary_non_finite_values_name_file_and_first_cells(pipe_case, tmp_path, name, row):
    case = copy_case(pipe_case, tmp_path / "c")
    path = case / name
    data, off, n = _binary_list(path)
    bad = bytearray(data)
    for k in (7, 11):          # rows 7 and 11: one value each
        bad[off + k * row:off + k * row + 8] = np.array([np.nan]).tobytes()
    path.write_bytes(bytes(bad))
    with pytest.raises(FoamCaseError, match=r"non-finite values \(nan or inf\) in 2 of "
                       rf"{n} \w+ \(first, counting from 0: 7, 11\)") as e:
        read_case(case)
    assert str(path) in str(e.value)


@pytest.mark.parametrize("name", ["0.5/U", "0.5/grad(U)", "constant/polyMesh/points",
                                  "constant/polyMesh/faces", "constant/polyMesh/owner",
                                  "constant/polyMesh/neighbour"])
@pytest.mark.parametrize("damage", ["truncated", "rows removed"])
def test_binary_short_lists_name_the_file(pipe_case, tmp_path, name, damage):
    """A binary file cut short (a copy interrupted) or with rows missing (fewer than its
    header count) is an error naming the file and the counts, at once."""
    case = copy_case(pipe_case, tmp_path / "c")
    path = case / name
    data, off, n = _binary_list(path)
    if damage == "truncated":
        path.write_bytes(data[:off + (len(data) - off) // 2])
        words = r"the file ends after \d+ \(it is \d+ bytes short: truncated\)"
    else:
        path.write_bytes(data[:off] + data[off + 96:])
        # (the last list of a file: the file then ends early)
        words = r"(does not end after the \d+ rows its header announces|file ends after)"
    with pytest.raises(FoamCaseError, match=re.escape(path.name) + rf": entry .*: .*{words}"):
        read_case(case)


@pytest.mark.slow
def test_channel_u_with_fewer_rows_does_not_hang(channel_case, tmp_path):
    """The issue's case: the channel's U.gz with 50 rows removed (header count kept) made
    foamlib spin at 100 % CPU for ever; now an error naming the file and both counts,
    found before the slow parse."""
    import gzip
    import time

    from cfpd_foam.foam.case import _foam_file

    t = list_times(channel_case)[-1]
    lines = gzip.decompress((channel_case / t / "U.gz").read_bytes()).split(b"\n")
    start = lines.index(b"(") + 1
    u = tmp_path / t / "U.gz"
    u.parent.mkdir()
    u.write_bytes(gzip.compress(b"\n".join(lines[:start] + lines[start + 50:])))
    t0 = time.perf_counter()
    with pytest.raises(FoamCaseError, match=r"U.gz: entry 'internalField': the header "
                       r"announces 47839 rows but the list holds 47789"):
        _foam_file(tmp_path / t / "U")
    assert time.perf_counter() - t0 < 10.0


@pytest.mark.parametrize("name, old, new", [
    ("points", "4 (", "5 ("), ("faces", "4 (", "3 ("), ("owner", "4 (", "6 ("),
    ("neighbour", "0 ()", "2 ()"), ("points", "(0 0 1) )", "(0 0 1)"),
])
def test_ascii_mesh_count_mismatch(tmp_path, name, old, new):
    case = _tet_case(tmp_path / "t")
    p = case / "constant" / "polyMesh" / name
    p.write_text(p.read_text().replace(old, new))
    with pytest.raises(FoamCaseError, match=rf"polyMesh/{name}: entry '{name}': the "
                       r"(header announces \d+ rows but the list holds \d+|file ends inside)"):
        read_case(case)


def test_case_path_that_is_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(FoamCaseError, match="is a file, not a folder"):
        read_case(tmp_path / "f")
