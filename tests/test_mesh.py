"""TetMesh on hand-made meshes: a cube split into 5 and into 6 tets, and a refined box."""

import numpy as np
import pytest

from cfpd_foam.mesh import (
    KEEP_TOL,
    WALK_BOUNDARY,
    WALK_INSIDE,
    bary,
    locate,
    nearest_wall,
    nearest_wall_kept,
    tetmesh_from_tets,
    walk,
    wall_candidates,
    wall_distance,
    wall_face_bounds,
    wall_gap_bound,
)
from cfpd_foam.meshgen import CUBE5, KUHN6, box_mesh, box_patch_of_face

CUBE = np.array([[x, y, z] for z in (0.0, 1.0) for y in (0.0, 1.0) for x in (0.0, 1.0)])


def cube(split):
    return tetmesh_from_tets(CUBE, split, box_patch_of_face((0, 0, 0), (1, 1, 1)),
                             ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"], ["wall"] * 6)


def brute_locate(mesh, p):
    out = []
    for c in range(mesh.n_tets):
        if min(bary(mesh.geo, c, *p)) >= -1e-12:
            out.append(c)
    return out


@pytest.fixture(params=["cube5", "cube6", "box"])
def mesh(request):
    if request.param == "cube5":
        return cube(CUBE5)
    if request.param == "cube6":
        return cube(KUHN6)
    return box_mesh((5, 4, 3))


def test_connectivity_and_volume(mesh):
    assert mesh.volume.sum() == pytest.approx(1.0, rel=1e-12)
    assert np.all(mesh.volume > 0)
    # every internal neighbour relation is symmetric
    for c in range(mesh.n_tets):
        for k in range(4):
            nb = mesh.neighbours[c, k]
            if nb >= 0:
                assert c in mesh.neighbours[nb]
    # boundary area = 6 faces of the unit cube
    bx = mesh.bface_xyz.reshape(-1, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(bx[:, 1] - bx[:, 0], bx[:, 2] - bx[:, 0]), axis=1)
    assert area.sum() == pytest.approx(6.0, rel=1e-12)
    assert set(np.unique(mesh.bface_patch)) == set(range(6))
    # inward normals point into the unit cube
    fc = bx.mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", mesh.bface_normal, 0.5 - fc) > 0)


def test_barycentric_reconstructs_point(mesh):
    rng = np.random.default_rng(1)
    p = rng.random((200, 3))
    cells = locate(mesh, p)
    assert np.all(cells >= 0)
    for c, x in zip(cells, p, strict=True):
        xi = np.array(bary(mesh.geo, c, *x))
        assert xi.sum() == pytest.approx(1.0, abs=1e-12)
        assert xi.min() >= -1e-12
        verts = mesh.points[mesh.tets[c]]
        np.testing.assert_allclose(xi @ verts, x, atol=1e-12)
        assert c in brute_locate(mesh, x)


def test_locate_outside_is_minus_one(mesh):
    p = np.array([[1.5, 0.5, 0.5], [-1e-6, 0.5, 0.5], [0.5, 0.5, 2.0]])
    assert np.all(locate(mesh, p) == -1)


def _walk(mesh, p0, p1):
    c0 = locate(mesh, p0[None])[0]
    return walk(mesh.geo, mesh.neighbours, c0, *p0, *p1, 10000)


def test_random_walks_end_in_the_right_tet(mesh):
    rng = np.random.default_rng(2)
    for _ in range(300):
        p0, p1 = rng.random(3), rng.random(3)
        st, c, _, _, _ = _walk(mesh, p0, p1)
        assert st == WALK_INSIDE
        assert c in brute_locate(mesh, p1)


@pytest.mark.parametrize("p0,p1", [
    ((0.1, 0.1, 0.1), (0.9, 0.9, 0.9)),      # along the cube diagonal: the edge of all Kuhn tets
    ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)),      # vertex to vertex
    ((0.5, 0.5, 0.5), (0.5, 0.5, 0.5)),      # zero-length
    ((0.2, 0.2, 0.5), (0.8, 0.8, 0.5)),      # within the plane x = y (faces of the split)
    ((0.5, 0.0, 0.5), (0.5, 1.0, 0.5)),      # on the boundary plane... touching faces
    ((0.3, 0.3, 0.3), (0.5, 0.5, 0.5)),      # ends on the shared central edge/vertex
    ((0.25, 0.5, 0.0), (0.75, 0.5, 1.0)),    # starts and ends on boundary faces
])
def test_degenerate_walks_terminate(mesh, p0, p1):
    p0, p1 = np.array(p0), np.array(p1)
    st, c, _, _, _ = _walk(mesh, p0, p1)
    assert st == WALK_INSIDE
    assert c in brute_locate(mesh, p1)


def test_boundary_crossing_point_and_patch(mesh):
    rng = np.random.default_rng(3)
    for _ in range(200):
        p0 = 0.1 + 0.8 * rng.random(3)
        d = rng.normal(size=3)
        p1 = p0 + 2.0 * d / np.linalg.norm(d)
        st, c, bf, t, _ = _walk(mesh, p0, p1)
        assert st == WALK_BOUNDARY
        x = p0 + t * (p1 - p0)
        # analytic first exit of the unit cube
        with np.errstate(divide="ignore"):
            tt = np.where(p1 > p0, (1 - p0) / (p1 - p0), -p0 / (p1 - p0))
        tt = np.where(np.isfinite(tt), tt, np.inf)
        t_exact = tt.min()
        assert t == pytest.approx(t_exact, abs=1e-12)
        d_exit = int(np.argmin(tt))
        side = 2 * d_exit + (1 if p1[d_exit] > p0[d_exit] else 0)
        assert mesh.bface_patch[bf] == side
        assert mesh.bface_tet[bf] == c
        np.testing.assert_allclose(x[d_exit], 1.0 if side % 2 else 0.0, atol=1e-12)


def test_wall_distance_nearest_point_normal(mesh):
    mask = np.ones(6, dtype=bool)
    ptr, idx = wall_candidates(mesh, mask, a_max=0.3)
    rng = np.random.default_rng(4)
    p = 0.02 + 0.96 * rng.random((300, 3))
    cells = locate(mesh, p)
    d, f, q, n = wall_distance(mesh, ptr, idx, cells, p)
    exact = np.minimum(p, 1 - p).min(axis=1)
    near = exact <= 0.3
    # every point within a_max of a wall sees it through its tet's candidate list,
    # including faces owned by other tets
    np.testing.assert_allclose(d[near], exact[near], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(p[near] - q[near], axis=1), d[near], atol=1e-12)
    k = np.argmin(np.minimum(p, 1 - p), axis=1)
    sgn = np.where(p[np.arange(len(p)), k] < 0.5, 1.0, -1.0)
    expected_n = np.zeros_like(p)
    expected_n[np.arange(len(p)), k] = sgn
    np.testing.assert_allclose(n[near], expected_n[near], atol=1e-12)
    # a point in a corner, equidistant from three walls: the nearest point is on one of them
    pc = np.array([[0.05, 0.05, 0.05]])
    dc, _, qc, _ = wall_distance(mesh, ptr, idx, locate(mesh, pc), pc)
    assert dc[0] == pytest.approx(0.05, abs=1e-12)
    assert np.linalg.norm(qc[0] - pc[0]) == pytest.approx(0.05, abs=1e-12)
    assert np.min(qc[0]) == pytest.approx(0.0, abs=1e-12)


def test_wall_gap_bound_is_a_lower_bound_and_tight_near_a_wall():
    """The cheap bound (plane / bounding-sphere distance) never exceeds the exact distance
    to the nearest listed face (4000 random points), and equals it for points over the
    middle of a face, where the plane distance is exact."""
    m = box_mesh((5, 4, 6), (0, 0, 0), (1.0, 0.8, 1.2))
    ptr, idx = wall_candidates(m, np.ones(6, dtype=bool), a_max=0.25)
    wb = wall_face_bounds(m)
    rng = np.random.default_rng(5)
    p = rng.random((4000, 3)) * [1.0, 0.8, 1.2]
    cells = locate(m, p)
    d, f, _, _ = wall_distance(m, ptr, idx, cells, p)
    lb = np.array([wall_gap_bound(ptr, idx, m.bface_normal, wb, c, *x)
                   for c, x in zip(cells, p, strict=True)])
    listed = f >= 0
    assert listed.sum() > 1000
    assert np.all(lb[listed] <= d[listed] + 1e-15)
    assert np.all(np.isinf(lb[~listed]))
    # over a face's centroid the plane distance is the exact distance
    fc = wb[:, :3] + 0.03 * m.bface_normal
    cf = locate(m, fc)
    dfc, _, _, _ = wall_distance(m, ptr, idx, cf, fc)
    lbc = np.array([wall_gap_bound(ptr, idx, m.bface_normal, wb, c, *x)
                    for c, x in zip(cf, fc, strict=True)])
    np.testing.assert_allclose(lbc, dfc, atol=1e-12)


def test_wall_face_bounds_plane_ids():
    """Column 5 of wall_face_bounds: the faces of each side of a box share one plane id,
    and the six sides have six (the faces of one patch, here one plane)."""
    m = box_mesh((5, 4, 6), (0, 0, 0), (1.0, 0.8, 1.2))
    plane = wall_face_bounds(m)[:, 5]
    assert np.unique(plane).size == 6
    for pid in np.unique(plane):
        assert np.unique(m.bface_patch[plane == pid]).size == 1


@pytest.mark.parametrize("which", ["box", "cube5"])
def test_nearest_wall_kept_is_the_full_search(which):
    """nearest_wall_kept along 300 random walks of 200 steps (sigma 0.01 per axis), the
    caller shrinking the margin by twice each step as the kernel does: the distance
    equals the full search's bit for bit at every step, the face is the same or one of
    its plane at the same distance, and most calls reuse the kept face (the cheap path is
    the one tested).  Box: 1 x 0.8 x 1.2 in 720 tets, half the walks starting near the
    floor, crossing tets and faces' regions; cube5: the cube in 5 tets, where the central
    tet lists every face and a walk inside it moves its projection from one floor
    triangle to the next (the kept face's "inside" test)."""
    if which == "box":
        hi = np.array([1.0, 0.8, 1.2])
        m = box_mesh((5, 4, 6), (0, 0, 0), tuple(hi))
    else:
        hi = np.ones(3)
        m = cube(CUBE5)
    ptr, idx = wall_candidates(m, np.ones(6, dtype=bool), a_max=0.25)
    wb = wall_face_bounds(m)
    rng = np.random.default_rng(11)
    p = 0.02 + rng.random((300, 3)) * (hi - 0.04)
    p[:150, 2] = 0.01 + 0.1 * rng.random(150)   # half near the floor, under its faces
    cells = locate(m, p)
    kept = [(-1, -1, 0.0)] * p.shape[0]
    reused = calls = 0
    for _ in range(200):
        for i in range(p.shape[0]):
            d, f, k_new = nearest_wall_kept(ptr, idx, m.bface_xyz, wb, cells[i], *p[i],
                                            kept[i])
            d_ref, f_ref, _, _, _ = nearest_wall(ptr, idx, m.bface_xyz, cells[i], *p[i])
            assert d == d_ref
            assert f == f_ref or (wb[f, 5] == wb[f_ref, 5])
            reused += k_new == kept[i]
            calls += 1
            kept[i] = k_new
        step = rng.normal(0.0, 0.01, p.shape)
        p_new = np.clip(p + step, 1e-3, hi - 1e-3)
        moved = np.linalg.norm(p_new - p, axis=1)
        p = p_new
        cells = locate(m, p)
        kept = [(f, c, mg - 2.0 * mv * (1.0 + KEEP_TOL))
                for (f, c, mg), mv in zip(kept, moved, strict=True)]
    assert reused > 0.5 * calls


def test_candidates_include_faces_of_other_tets():
    mesh = box_mesh((6, 6, 6))
    ptr, idx = wall_candidates(mesh, np.ones(6, dtype=bool), a_max=0.2)
    own = np.zeros(mesh.n_tets, dtype=bool)
    own[mesh.bface_tet] = True
    counts = np.diff(ptr)
    # tets that own no boundary face but are within 0.2 of a wall still have candidates
    inner_near = (~own) & (np.min(np.minimum(mesh.centroids, 1 - mesh.centroids), axis=1) < 0.15)
    assert inner_near.any() and np.all(counts[inner_near] > 0)
    # tets far from every wall have none
    far = np.min(np.minimum(mesh.centroids, 1 - mesh.centroids), axis=1) > 0.2 + 1 / 6 * 1.8
    assert np.all(counts[far] == 0)
