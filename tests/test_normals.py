"""vrmath.meshes.vertex_normals: the compiled loop against independent formulations.

Oracles: the earlier ``np.add.at`` formula, a plain per-vertex Python sum, closed forms
(a plane, an octahedron), rotation equivariance and scale invariance; hypothesis adds
degenerate triangles (repeated corners, collinear corners, zero area), unused vertices
and duplicated faces.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation

from vrmath import course
from vrmath.meshes import _vertex_normals_kernel, vertex_normals


def add_at_normals(P, f):
    """The formula vrmath used before the compiled loop (``np.add.at``)."""
    P = np.asarray(P, dtype=np.float64)
    f = np.asarray(f, dtype=np.int64)
    fn = np.cross(P[f[:, 1]] - P[f[:, 0]], P[f[:, 2]] - P[f[:, 0]])
    n = np.zeros_like(P)
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0), length[:, 0]


def loop_normals(P, f):
    """Per vertex, in plain Python: the sum of the cross products of its triangles."""
    P = np.asarray(P, dtype=np.float64)
    out = np.zeros_like(P)
    for v in range(len(P)):
        s = np.zeros(3)
        for a, b, c in f:
            if v in (a, b, c):
                s += np.cross(P[b] - P[a], P[c] - P[a]) * [a, b, c].count(v)
        n = np.linalg.norm(s)
        out[v] = s / n if n > 0 else 0.0
    return out


def assert_same_normals(got, P, f):
    """Equal to the add.at formula wherever its sum is well above rounding."""
    want, length = add_at_normals(P, f)
    scale = max(float(np.abs(np.asarray(P)).max()), 1e-300) ** 2
    clear = length > 1e-9 * scale
    np.testing.assert_allclose(got[clear], want[clear], atol=1e-9)
    # where the sum is (nearly) zero the direction is rounding noise: zero or unit only
    norms = np.linalg.norm(got[~clear], axis=1)
    assert np.all((norms == 0) | (np.abs(norms - 1) < 1e-12))
    assert np.all(got[length == 0] == 0)


def test_face_matches_the_add_at_formula_and_the_rounding_is_tiny(shared_data):
    from vrmath.course import load_face

    face, source = load_face()
    assert source == "ICT FaceKit" and face.neutral.shape == (26719, 3)
    for w in (0.0, 0.7, -1.0, 1.5):
        P = face.neutral + w * (face.targets[5] - face.neutral)     # jawOpen
        got = vertex_normals(P, face.faces)
        want, _ = add_at_normals(P, face.faces)
        assert np.abs(got - want).max() < 1e-12


def test_procedural_meshes_match_the_add_at_formula():
    face = course.procedural_face()
    np.testing.assert_allclose(vertex_normals(face.neutral, face.faces),
                               add_at_normals(face.neutral, face.faces)[0], atol=1e-13)
    arm = course.two_bone_arm(n_around=12, n_along=10)
    np.testing.assert_allclose(vertex_normals(arm.vertices, arm.faces),
                               add_at_normals(arm.vertices, arm.faces)[0], atol=1e-13)


def test_octahedron_normals_point_out_along_the_vertices():
    P = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    f = []
    for x in (0, 1):
        for y in (2, 3):
            for z in (4, 5):
                tri = [x, y, z]
                # counter-clockwise seen from outside: (p_y - p_x) x (p_z - p_x) . p_x > 0
                if np.dot(np.cross(P[y] - P[x], P[z] - P[x]), P[x]) < 0:
                    tri = [x, z, y]
                f.append(tri)
    np.testing.assert_allclose(vertex_normals(P, f), P, atol=1e-15)


def test_a_jittered_plane_has_the_plane_normal_everywhere():
    rng = np.random.default_rng(3)
    n_side = 9
    u, v = np.meshgrid(np.arange(n_side), np.arange(n_side), indexing="ij")
    uv = np.c_[u.ravel(), v.ravel()] + rng.uniform(-0.3, 0.3, (n_side * n_side, 2))
    R = Rotation.from_rotvec([0.3, -1.1, 0.4]).as_matrix()
    P = np.c_[uv, np.zeros(len(uv))] @ R.T
    idx = np.arange(n_side * n_side).reshape(n_side, n_side)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    f = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    np.testing.assert_allclose(vertex_normals(P, f), np.tile(R[:, 2], (len(P), 1)), atol=1e-12)


def test_unused_vertices_and_zero_area_triangles_get_zero():
    P = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [5, 5, 5]]        # collinear corners, a lone vertex
    got = vertex_normals(P, [[0, 1, 2], [1, 1, 0]])
    assert np.array_equal(got, np.zeros((4, 3)))
    assert vertex_normals(np.zeros((3, 3)), np.zeros((0, 3), np.int64)).shape == (3, 3)


def test_bad_input_is_refused_by_name():
    with pytest.raises(ValueError, match="vertices"):
        vertex_normals([[0, 0, 0], [1, 0, np.nan], [0, 1, 0]], [[0, 1, 2]])
    with pytest.raises(ValueError, match=r"faces: vertex index out of range: face 0 refers to "
                                         r"vertex 3, but there are 3 vertices \(valid indices 0..2\)"):
        vertex_normals(np.eye(3), [[0, 1, 3]])
    with pytest.raises(TypeError, match="faces must be integers, got dtype float64"):
        vertex_normals(np.eye(3), [[0.0, 1.0, 2.0]])
    with pytest.raises(ValueError, match="vertices must have shape"):
        vertex_normals(np.zeros((2, 3, 3)), [[0, 1, 2]])


@st.composite
def meshes_with_degenerate_triangles(draw):
    nv = draw(st.integers(3, 12))
    coord = st.one_of(st.floats(-10, 10, allow_nan=False, width=64), st.sampled_from([0.0, 1.0, 1e-9]))
    P = draw(hnp.arrays(np.float64, (nv, 3), elements=coord))
    kind = draw(st.sampled_from(["random", "collinear", "duplicate points"]))
    if kind == "collinear":                       # some vertices on one line: zero-area triangles
        k = draw(st.integers(3, nv))
        t = draw(hnp.arrays(np.float64, k, elements=st.floats(-3, 3, width=64)))
        P[:k] = P[0] + t[:, None] * np.array([1.0, 2.0, -0.5])
    elif kind == "duplicate points":
        P[1] = P[0]
    nf = draw(st.integers(1, 16))
    f = draw(hnp.arrays(np.int64, (nf, 3), elements=st.integers(0, nv - 1)))   # repeats allowed
    if draw(st.booleans()):
        f = np.r_[f, f[:1]]                       # a duplicated face
    return P, f


@settings(max_examples=300)
@given(mesh=meshes_with_degenerate_triangles())
def test_random_meshes_match_the_add_at_formula(mesh):
    P, f = mesh
    got = vertex_normals(P, f)
    assert got.shape == P.shape and np.isfinite(got).all()
    assert_same_normals(got, P, f)


@settings(max_examples=60)
@given(mesh=meshes_with_degenerate_triangles(),
       rotvec=hnp.arrays(np.float64, 3, elements=st.floats(-3, 3, width=64)),
       scale=st.sampled_from([1e-3, 0.5, 7.0, 1e3]))
def test_normals_turn_with_the_mesh_and_ignore_its_size(mesh, rotvec, scale):
    P, f = mesh
    R = Rotation.from_rotvec(rotvec).as_matrix()
    n = vertex_normals(P, f)
    _, length = add_at_normals(P, f)
    clear = length > 1e-6 * max(float(np.abs(P).max()), 1.0) ** 2
    np.testing.assert_allclose(vertex_normals(scale * P @ R.T, f)[clear], n[clear] @ R.T, atol=1e-7)


@settings(max_examples=40)
@given(mesh=meshes_with_degenerate_triangles())
def test_the_compiled_loop_equals_python_sums_and_its_own_python_source(mesh):
    P, f = mesh
    got = vertex_normals(P, f)
    _, length = add_at_normals(P, f)
    clear = length > 1e-9 * max(float(np.abs(P).max()), 1.0) ** 2
    np.testing.assert_allclose(got[clear], loop_normals(P, f)[clear], atol=1e-9)
    py = np.zeros_like(P)
    _vertex_normals_kernel.py_func(P, f, py)            # what NUMBA_DISABLE_JIT=1 runs
    np.testing.assert_allclose(py, got, atol=1e-12)
