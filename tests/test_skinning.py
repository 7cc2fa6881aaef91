"""vrmath.skinning against independent oracles: einsum LBS, scipy rotations, closed forms."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation

from vrmath.course import candy_wrapper_table, two_bone_arm
from vrmath.meshes import mesh_volume
from vrmath.skinning import (
    Skin,
    SparseWeights,
    bind_pose,
    dual_quaternion_skinning,
    forward_kinematics,
    linear_blend_skinning,
    rigid_bone_dual_quaternions,
    skinning_transforms,
    validate_weights,
)


# --------------------------------------------------------------------------------------
# random rigs
# --------------------------------------------------------------------------------------
@st.composite
def unit_quats(draw, n):
    """n unit quaternions, some of them half turns (w = 0) or negated."""
    comp = st.just(0.0) | st.floats(1e-3, 1) | st.floats(-1, -1e-3)
    raw = draw(hnp.arrays(np.float64, (n, 4), elements=comp))
    raw[np.linalg.norm(raw, axis=1) < 1e-3] = [0.6, 0.0, 0.8, 0.0]
    q = raw / np.linalg.norm(raw, axis=1, keepdims=True)
    flags = draw(hnp.arrays(np.int8, n, elements=st.integers(0, 3)))
    half = flags == 1
    q[half, 0] = 0.0
    q[half] /= np.linalg.norm(q[half], axis=1, keepdims=True).clip(1e-300)
    q[~(np.linalg.norm(q, axis=1) > 0.5)] = [0.0, 1.0, 0.0, 0.0]
    q[flags == 2] *= -1
    return q


def rigid_matrices(q, t):
    T = np.zeros((len(q), 4, 4))
    T[:, :3, :3] = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    T[:, :3, 3] = t
    T[:, 3, 3] = 1
    return T


@st.composite
def rigs(draw, max_bones=6, max_vertices=12):
    nb = draw(st.integers(1, max_bones))
    nv = draw(st.integers(1, max_vertices))
    k = draw(st.integers(1, 4))
    q = draw(unit_quats(nb))
    t = draw(hnp.arrays(np.float64, (nb, 3), elements=st.floats(-3, 3)))
    P = draw(hnp.arrays(np.float64, (nv, 3), elements=st.floats(-2, 2)))
    idx = draw(hnp.arrays(np.int64, (nv, k), elements=st.integers(0, nb - 1)))
    raw = draw(hnp.arrays(np.float64, (nv, k), elements=st.sampled_from([0.0, 0.1, 0.5, 1.0, 3.0])
                          | st.floats(0, 1)))
    raw[raw.sum(axis=1) == 0, 0] = 1.0
    w = raw / raw.sum(axis=1, keepdims=True)
    return dict(q=q, t=t, T=rigid_matrices(q, t), P=P, idx=idx, w=w, nb=nb)


def dense_of(idx, w, nb):
    D = np.zeros((len(idx), nb))
    np.add.at(D, (np.arange(len(idx))[:, None].repeat(idx.shape[1], 1), idx), w)
    return D


def lbs_oracle(P, D, T):
    """u = sum_i w_i (T_i p), written independently with einsum on homogeneous points."""
    ph = np.c_[P, np.ones(len(P))]
    return np.einsum("vb,bij,vj->vi", D, T, ph)[:, :3]


def random_normals(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# --------------------------------------------------------------------------------------
# LBS
# --------------------------------------------------------------------------------------
@given(rigs())
def test_lbs_matches_oracle_dense_and_sparse(r):
    D = dense_of(r["idx"], r["w"], r["nb"])
    expected = lbs_oracle(r["P"], D, r["T"])
    np.testing.assert_allclose(linear_blend_skinning(r["P"], D, r["T"]), expected, atol=1e-12)
    np.testing.assert_allclose(linear_blend_skinning(r["P"], (r["idx"], r["w"]), r["T"]),
                               expected, atol=1e-12)


@given(rigs(), st.integers(0, 2**32 - 1))
@settings(max_examples=60)
def test_skin_reused_over_frames_matches_oracle(r, seed):
    """A Skin built once skins several frames; meshes span several kernel blocks, and both
    kernels run: bone by bone (at most 4 bones, no normals) and vertex by vertex."""
    rng = np.random.default_rng(seed)
    reps = int(rng.integers(1, 80))                  # up to ~960 vertices: several blocks
    P = np.tile(r["P"], (reps, 1)) + rng.normal(size=(reps * len(r["P"]), 3))
    idx, w = np.tile(r["idx"], (reps, 1)), np.tile(r["w"], (reps, 1))
    D = dense_of(idx, w, r["nb"])
    N = random_normals(rng, len(P))
    skins = [Skin(P, D), Skin(P, (idx, w)), Skin(P, D, normals=N)]
    for _ in range(3):
        q = rng.normal(size=(r["nb"], 4))
        T = rigid_matrices(q / np.linalg.norm(q, axis=1, keepdims=True), rng.normal(size=(r["nb"], 3)))
        T[:, :3, :3] *= rng.uniform(0.5, 2.0, size=(r["nb"], 1, 1))     # LBS takes scale too
        expected = lbs_oracle(P, D, T)
        for skin in skins[:2]:
            np.testing.assert_allclose(skin.lbs(T), expected, atol=1e-12)
        pos, nrm = skins[2].lbs(T)
        np.testing.assert_allclose(pos, expected, atol=1e-12)
        np.testing.assert_allclose(pos, linear_blend_skinning(P, D, T), atol=0)
        np.testing.assert_allclose(nrm, linear_blend_skinning(P, D, T, normals=N)[1], atol=0)
        rigid = rigid_matrices(q / np.linalg.norm(q, axis=1, keepdims=True), T[:, :3, 3])
        # the same weights in the same form: with a bone listed twice the dominant bone of
        # the sparse form can differ from that of the dense sums, and so can DQS
        np.testing.assert_allclose(skins[1].dqs(rigid), dual_quaternion_skinning(P, (idx, w), rigid),
                                   atol=1e-12)
        np.testing.assert_allclose(skins[0].dqs(rigid), dual_quaternion_skinning(P, D, rigid), atol=1e-12)


def test_skin_checks_every_frame():
    P = np.zeros((3, 3))
    skin = Skin(P, [[0.5, 0.5]] * 3)
    T = np.tile(np.eye(4), (2, 1, 1))
    np.testing.assert_array_equal(skin.lbs(T.tolist()), P)      # nested lists are fine
    bad = T.copy(); bad[1, 2, 3] = np.nan
    with pytest.raises(ValueError, match=r"bone_transforms must be finite.*\[1, 2, 3\]"):
        skin.lbs(bad)
    bad = T.copy(); bad[0, 3, 1] = 1e-3
    with pytest.raises(ValueError, match="bottom row"):
        skin.dqs(bad)
    with pytest.raises(ValueError, match=r"shape \(V, B\) = \(3, 3\).*got shape \(3, 2\)"):
        skin.lbs(np.tile(np.eye(4), (3, 1, 1)))
    sparse = Skin(P, ([[0, 4]] * 3, [[0.5, 0.5]] * 3))
    assert sparse.n_bones == 5
    with pytest.raises(ValueError, match="vertex 0 refers to bone 4, but there are 2 bones"):
        sparse.lbs(T)
    np.testing.assert_array_equal(sparse.lbs(np.tile(np.eye(4), (7, 1, 1))), P)  # extra bones


def test_lbs_normals_use_inverse_transpose():
    rng = np.random.default_rng(3)
    A = [rng.normal(size=(3, 3)) + 2 * np.eye(3) for _ in range(3)]   # scaled, sheared
    T = np.zeros((3, 4, 4)); T[:, :3, :3] = A; T[:, :3, 3] = rng.normal(size=(3, 3)); T[:, 3, 3] = 1
    P = rng.normal(size=(50, 3))
    N = random_normals(rng, 50)
    W = rng.random((50, 3)); W /= W.sum(1, keepdims=True)
    pos, nrm = linear_blend_skinning(P, W, T, normals=N)
    for v in range(50):
        M = np.einsum("b,bij->ij", W[v], T[:, :3, :3])
        n = np.linalg.inv(M).T @ N[v] * np.sign(np.linalg.det(M))
        np.testing.assert_allclose(nrm[v], n / np.linalg.norm(n), atol=1e-10)
    np.testing.assert_allclose(pos, lbs_oracle(P, W, T), atol=1e-12)


# --------------------------------------------------------------------------------------
# DQS
# --------------------------------------------------------------------------------------
@given(rigs())
def test_dqs_equals_lbs_for_pure_translations(r):
    T = r["T"].copy()
    T[:, :3, :3] = np.eye(3)
    np.testing.assert_allclose(dual_quaternion_skinning(r["P"], (r["idx"], r["w"]), T),
                               linear_blend_skinning(r["P"], (r["idx"], r["w"]), T), atol=1e-12)


@given(rigs(max_bones=1))
def test_dqs_equals_lbs_for_a_single_bone(r):
    rng = np.random.default_rng(0)
    N = random_normals(rng, len(r["P"]))
    w = np.ones((len(r["P"]), 1))
    p_d, n_d = dual_quaternion_skinning(r["P"], w, r["T"], normals=N)
    p_l, n_l = linear_blend_skinning(r["P"], w, r["T"], normals=N)
    np.testing.assert_allclose(p_d, p_l, atol=1e-11)
    np.testing.assert_allclose(n_d, n_l, atol=1e-11)
    R = Rotation.from_quat(r["q"][:, [1, 2, 3, 0]])
    np.testing.assert_allclose(p_d, R.apply(r["P"]) + r["t"][0], atol=1e-11)


@given(rigs(), st.data())
def test_dqs_is_invariant_to_bone_quaternion_signs(r, data):
    Q = rigid_bone_dual_quaternions(r["T"])
    flips = data.draw(hnp.arrays(np.bool_, r["nb"]))
    Qf = np.where(flips[:, None], -Q, Q)
    a = dual_quaternion_skinning(r["P"], (r["idx"], r["w"]), Q)
    b = dual_quaternion_skinning(r["P"], (r["idx"], r["w"]), Qf)
    c = dual_quaternion_skinning(r["P"], (r["idx"], r["w"]), r["T"])
    np.testing.assert_allclose(b, a, atol=1e-12)
    np.testing.assert_allclose(c, a, atol=1e-12)


@given(rigs())
def test_dqs_moves_each_vertex_rigidly(r):
    """Every DQS vertex moves by a rigid motion: the skinned normal is a rotation of the rest
    normal, and for one vertex the result matches the normalised blend done by hand with scipy."""
    D = dense_of(r["idx"], r["w"], r["nb"])
    N = random_normals(np.random.default_rng(1), len(r["P"]))
    pos, nrm = dual_quaternion_skinning(r["P"], D, r["T"], normals=N)
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-12)
    # by hand for vertex 0: hemisphere of the dominant bone, weighted sum, normalise
    q = rigid_bone_dual_quaternions(r["T"])[:, :4]        # the real parts (w >= 0)
    Q = np.c_[q, np.zeros((len(q), 4))]
    for b in range(len(q)):  # dual part 1/2 t q, written out with scipy-free algebra
        tq = np.r_[0.0, r["t"][b]]
        w0, x0, y0, z0 = tq
        w1, x1, y1, z1 = q[b]
        Q[b, 4:] = 0.5 * np.array([w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
                                   w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
                                   w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
                                   w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1])
    d = int(np.argmax(D[0]))
    first = lambda v: v[np.flatnonzero(v)[0]]               # noqa: E731
    dots = Q[:, :4] @ Q[d, :4]
    # exactly orthogonal real parts: compare the signs of the first non-zero entries
    dots = [dt if dt != 0 else first(Q[b, :4]) * first(Q[d, :4]) for b, dt in enumerate(dots)]
    s = np.where(np.array(dots) < 0, -1.0, 1.0)
    c = (D[0] * s) @ Q
    real = c[:4] / np.linalg.norm(c[:4])
    dual = c[4:] / np.linalg.norm(c[:4])
    R = Rotation.from_quat(real[[1, 2, 3, 0]])
    # t = 2 vec(dual real*) written as the standard closed form
    t = 2 * (real[0] * dual[1:] - dual[0] * real[1:] + np.cross(real[1:], dual[1:]))
    np.testing.assert_allclose(pos[0], R.apply(r["P"][0]) + t, atol=1e-10)
    np.testing.assert_allclose(nrm[0], R.apply(N[0]), atol=1e-10)


@pytest.mark.parametrize("a, b", [(0.3, 1.2), (-2.5, 2.9), (3.1, -3.1), (0.0, np.pi)])
@pytest.mark.parametrize("w", [0.0, 0.25, 0.5, 0.9])
def test_dqs_two_coaxial_bones_closed_form(a, b, w):
    """Two bones turning about one axis: DQS turns the vertex by the angle of the normalised
    quaternion blend, 2 atan2(w s_a + (1-w) s_b, w c_a + (1-w) c_b), after the sign fix."""
    axis = np.array([1.0, 2.0, 2.0]) / 3
    pivot = np.array([0.5, -1.0, 0.25])
    T = np.zeros((2, 4, 4))
    for i, ang in enumerate((a, b)):
        R = Rotation.from_rotvec(ang * axis).as_matrix()
        T[i, :3, :3] = R
        T[i, :3, 3] = pivot - R @ pivot
        T[i, 3, 3] = 1
    ha, hb = a / 2, b / 2
    dom_a = w >= 0.5
    # quaternions with w >= 0 (as from the matrices), then the hemisphere of the dominant
    qa = np.sign(np.cos(ha)) or 1.0
    qb = np.sign(np.cos(hb)) or 1.0
    ca, sa = qa * np.cos(ha), qa * np.sin(ha)
    cb, sb = qb * np.cos(hb), qb * np.sin(hb)
    if ca * cb + sa * sb < 0:
        if dom_a:
            cb, sb = -cb, -sb
        else:
            ca, sa = -ca, -sa
    ang = 2 * np.arctan2(w * sa + (1 - w) * sb, w * ca + (1 - w) * cb)
    p = np.array([[0.3, 0.7, -1.1]])
    R = Rotation.from_rotvec(ang * axis)
    expected = R.apply(p[0] - pivot) + pivot
    got = dual_quaternion_skinning(p, [[w, 1 - w]], T)
    np.testing.assert_allclose(got[0], expected, atol=1e-12)


def test_dqs_sign_correction_matters():
    """Bones at +170 and -170 degrees: their w >= 0 quaternions are nearly opposite, and
    a blend without the sign correction would collapse the vertex onto the axis."""
    T = np.zeros((2, 4, 4))
    for i, ang in enumerate(np.radians([170.0, -170.0])):
        T[i, :3, :3] = Rotation.from_rotvec([ang, 0, 0]).as_matrix()
        T[i, 3, 3] = 1
    got = dual_quaternion_skinning([[0.0, 1.0, 0.0]], [[0.5, 0.5]], T)
    np.testing.assert_allclose(np.linalg.norm(got[0, 1:]), 1.0, atol=1e-12)
    np.testing.assert_allclose(got[0], [0.0, -1.0, 0.0], atol=1e-12)   # 180 degrees


# --------------------------------------------------------------------------------------
# candy wrapper, as numbers
# --------------------------------------------------------------------------------------
TWISTS = np.radians([0.0, 30.0, 90.0, 135.0, 170.0, 179.0])


@pytest.fixture(scope="module")
def arm():
    return two_bone_arm()


def test_arm_is_a_closed_capped_cylinder(arm):
    V0 = mesh_volume(arm.vertices, arm.faces)
    n = arm.n_around
    prism = 0.5 * n * arm.radius ** 2 * np.sin(2 * np.pi / n) * (arm.upper_length + arm.fore_length)
    np.testing.assert_allclose(V0, prism, rtol=1e-12)       # the polygonal prism, exactly
    edges = np.sort(np.concatenate([arm.faces[:, [0, 1]], arm.faces[:, [1, 2]],
                                    arm.faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)                               # watertight
    np.testing.assert_allclose(arm.weights.sum(1), 1.0)
    np.testing.assert_array_equal(arm.weights[arm.elbow_ring], 0.5)
    assert np.all(np.diff(arm.weights[: -2 : n, 1]) >= 0)   # rising along the arm


@pytest.mark.parametrize("theta", TWISTS)
def test_lbs_candy_wrapper_closed_form(arm, theta):
    T = arm.bone_transforms(elbow=[np.cos(theta / 2), np.sin(theta / 2), 0, 0])
    p = linear_blend_skinning(arm.vertices, arm.weights, T)
    radius = np.linalg.norm(p[arm.elbow_ring, 1:], axis=1)
    np.testing.assert_allclose(radius, arm.radius * np.cos(theta / 2), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("theta", TWISTS)
def test_dqs_keeps_radius_and_volume(arm, theta):
    T = arm.bone_transforms(elbow=[np.cos(theta / 2), np.sin(theta / 2), 0, 0])
    p = dual_quaternion_skinning(arm.vertices, arm.weights, T)
    side = slice(0, len(arm.ring_x) * arm.n_around)
    np.testing.assert_allclose(np.linalg.norm(p[side, 1:], axis=1), arm.radius, rtol=1e-12)
    ratio = mesh_volume(p, arm.faces) / mesh_volume(arm.vertices, arm.faces)
    assert abs(ratio - 1) < 1e-3


def test_candy_wrapper_table(arm):
    small = two_bone_arm(n_around=32, n_along=96)
    tab = candy_wrapper_table(TWISTS, small)
    np.testing.assert_allclose(tab["theta_deg"], np.degrees(TWISTS))
    np.testing.assert_allclose(tab["lbs_radius"], np.cos(TWISTS / 2), atol=1e-12)
    np.testing.assert_allclose(tab["dqs_radius"], 1.0, atol=1e-12)
    assert tab["lbs_volume"][-1] < 0.9 and np.all(np.diff(tab["lbs_volume"]) < 0)
    full = candy_wrapper_table(TWISTS[[0, -1]], arm)
    assert abs(full["dqs_volume"][-1] - 1) < 1e-3


# --------------------------------------------------------------------------------------
# forward kinematics and bind pose
# --------------------------------------------------------------------------------------
@given(st.integers(1, 6), st.data())
@settings(max_examples=50)
def test_forward_kinematics_matches_chain_composition(n, data):
    parents = np.array([-1] + [data.draw(st.integers(0, i - 1)) for i in range(1, n)])
    perm = np.array(data.draw(st.permutations(range(n))))    # any order, not only parents first
    inv = np.argsort(perm)
    q = data.draw(unit_quats(n))
    t = data.draw(hnp.arrays(np.float64, (n, 3), elements=st.floats(-2, 2)))
    G = forward_kinematics(np.where(parents[perm] < 0, -1, inv[parents[perm]]), q[perm], t[perm])
    # oracle: walk up to the root with scipy rotations
    for i in range(n):
        R = Rotation.identity()
        o = np.zeros(3)
        chain = []
        j = i
        while j >= 0:
            chain.append(j)
            j = parents[j]
        for j in reversed(chain):
            o = o + R.apply(t[j])
            R = R * Rotation.from_quat(q[j, [1, 2, 3, 0]])
        np.testing.assert_allclose(G[inv[i], :3, 3], o, atol=1e-12)
        np.testing.assert_allclose(G[inv[i], :3, :3], R.as_matrix(), atol=1e-12)


def test_bind_pose_and_frames():
    par = [-1, 0, 1]
    t = [[0, 1, 0], [0, 0.5, 0], [0, 0.5, 0]]
    M, Minv = bind_pose(par, np.tile([1.0, 0, 0, 0], (3, 1)), t)
    np.testing.assert_allclose(M[2, :3, 3], [0, 2, 0])
    np.testing.assert_allclose(np.einsum("bij,bjk->bik", M, Minv), np.tile(np.eye(4), (3, 1, 1)),
                               atol=1e-15)
    # the rest pose skins to itself; several frames at once broadcast
    q = np.tile([1.0, 0, 0, 0], (5, 3, 1))
    T = skinning_transforms(forward_kinematics(par, q, t), Minv)
    assert T.shape == (5, 3, 4, 4)
    np.testing.assert_allclose(T, np.tile(np.eye(4), (5, 3, 1, 1)), atol=1e-15)


# --------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------
def test_weight_errors():
    T = np.tile(np.eye(4), (2, 1, 1))
    P = np.zeros((2, 3))
    with pytest.raises(ValueError, match=r"shape \(V, B\) = \(2, 2\)"):
        linear_blend_skinning(P, np.full((2, 3), 1 / 3), T)
    with pytest.raises(ValueError, match="one row per vertex"):
        linear_blend_skinning(P, np.full((3, 2), 0.5), T)
    with pytest.raises(ValueError, match="non-negative.*vertex 1 has weight -0.5 for bone 1"):
        dual_quaternion_skinning(P, [[0.5, 0.5], [1.5, -0.5]], T)
    with pytest.raises(ValueError, match="vertex 0 sums to 0.9.*renormalize=True"):
        linear_blend_skinning(P, [[0.5, 0.4], [0.5, 0.5]], T)
    with pytest.raises(ValueError, match="bone index out of range: vertex 1 refers to bone 7"):
        linear_blend_skinning(P, ([[0, 1], [7, 0]], [[0.5, 0.5], [0.5, 0.5]]), T)
    with pytest.raises(ValueError, match="bone index out of range"):
        dual_quaternion_skinning(P, ([[0, 1], [0, -1]], [[0.5, 0.5], [0.5, 0.5]]), T)
    with pytest.raises(ValueError, match="finite"):
        linear_blend_skinning(P, [[np.nan, 0.5], [0.5, 0.5]], T)
    with pytest.raises(TypeError, match="integers"):
        linear_blend_skinning(P, ([[0, 0.5], [0, 1]], [[0.5, 0.5], [0.5, 0.5]]), T)
    with pytest.raises(ValueError, match="same shape"):
        linear_blend_skinning(P, ([[0, 1], [0, 1]], [[0.5, 0.5]]), T)
    w = validate_weights(([[0, 1], [1, 0]], [[2.0, 2.0], [1.0, 0.0]]), 2, renormalize=True)
    assert isinstance(w, SparseWeights)
    np.testing.assert_allclose(w.weights, [[0.5, 0.5], [1.0, 0.0]])
    with pytest.raises(ValueError, match="all weights zero"):
        validate_weights([[0.0, 0.0]], renormalize=True)


def test_pose_errors():
    P = np.zeros((1, 3))
    T = np.tile(np.eye(4), (2, 1, 1))
    bad = T.copy(); bad[1, 0, 3] = np.nan
    with pytest.raises(ValueError, match=r"bone_transforms must be finite, but bone_transforms\[1, 0, 3\]"):
        linear_blend_skinning(P, [[0.5, 0.5]], bad)
    with pytest.raises(ValueError, match="finite"):
        dual_quaternion_skinning([[np.nan, 0, 0]], [[0.5, 0.5]], T)
    scaled = T.copy(); scaled[1, :3, :3] *= 1.5
    with pytest.raises(ValueError, match=r"bone_transforms\[1\] is not rigid.*singular values \[1.5, 1.5, 1.5\]"):
        dual_quaternion_skinning(P, [[0.5, 0.5]], scaled)
    sheared = T.copy(); sheared[0, 0, 1] = 0.2
    with pytest.raises(ValueError, match=r"bone_transforms\[0\] is not rigid"):
        dual_quaternion_skinning(P, [[0.5, 0.5]], sheared)
    mirrored = T.copy(); mirrored[0, 0, 0] = -1
    with pytest.raises(ValueError, match="mirroring"):
        dual_quaternion_skinning(P, [[0.5, 0.5]], mirrored)
    linear_blend_skinning(P, [[0.5, 0.5]], scaled)            # LBS accepts scale
    proj = T.copy(); proj[0, 3, 0] = 0.1
    with pytest.raises(ValueError, match="bottom row"):
        linear_blend_skinning(P, [[0.5, 0.5]], proj)
    with pytest.raises(ValueError, match=r"shape \(B, 4, 4\)"):
        linear_blend_skinning(P, [[1.0]], np.eye(4))
    with pytest.raises(ValueError, match="normals must have the same shape"):
        linear_blend_skinning(P, [[0.5, 0.5]], T, normals=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="cycle"):
        forward_kinematics([1, 0], np.tile([1.0, 0, 0, 0], (2, 1)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="parents"):
        forward_kinematics([-1, 5], np.tile([1.0, 0, 0, 0], (2, 1)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="unit quaternions"):
        forward_kinematics([-1], [[2.0, 0, 0, 0]], [[0, 0, 0]])
    with pytest.raises(ValueError, match=r"rotations must have shape \(\.\.\., 2, 4\)"):
        forward_kinematics([-1, 0], [[1.0, 0, 0, 0]], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="n_around"):
        two_bone_arm(n_around=2)
    with pytest.raises(ValueError, match=r"radius must be a finite number > 0 \(a length\), got -1"):
        two_bone_arm(radius=-1)
