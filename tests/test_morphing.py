"""Vertex morphs and blend shapes: closed forms, hypothesis properties, the ICT FaceKit head."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from vrmath.io import ICT_TARGETS, read_ict_face
from vrmath.course import procedural_face
from vrmath.morphing import (
    SparseDeltas,
    blend_shape_deltas,
    blend_shapes,
    morph,
    morph_normals,
    morph_parameter,
    target_support,
)

coord = st.floats(-100, 100, allow_nan=False)
weight = st.floats(-3, 3, allow_nan=False) | st.sampled_from([0.0, 1.0, -1.0])


@st.composite
def shape_sets(draw):
    k = draw(st.integers(1, 5))
    v = draw(st.integers(1, 20))
    N = draw(hnp.arrays(np.float64, (v, 3), elements=coord))
    D = draw(hnp.arrays(np.float64, (k, v, 3), elements=st.floats(-5, 5) | st.just(0.0)))
    W = draw(hnp.arrays(np.float64, (draw(st.integers(1, 4)), k), elements=weight))
    return N, N + D, W


def oracle(N, P, w):
    """M = N + sum_i w_i (P_i - N), one target at a time."""
    M = N.copy()
    for wi, Pi in zip(w, P):
        M = M + wi * (Pi - N)
    return M


@given(shape_sets())
def test_blend_shapes_match_the_formula_in_every_form(s):
    N, P, W = s
    scale = 1 + np.abs(P).max() * (1 + np.abs(W).sum())
    sparse = blend_shape_deltas(N, P, sparse=True)
    dense = blend_shape_deltas(N, P)
    for f, w in enumerate(W):
        expected = oracle(N, P, w)
        for got in (blend_shapes(N, P, w), blend_shapes(N, dense, w, deltas=True),
                    blend_shapes(N, sparse, w)):
            np.testing.assert_allclose(got, expected, atol=1e-12 * scale)
        # many frames at once = frame by frame
        np.testing.assert_allclose(blend_shapes(N, P, W)[f], blend_shapes(N, P, w), atol=1e-12 * scale)
        np.testing.assert_allclose(blend_shapes(N, sparse, W)[f], expected, atol=1e-12 * scale)


@given(shape_sets(), weight, weight)
def test_blend_shapes_are_linear_and_superpose(s, a, b):
    N, P, W = s
    w1, w2 = W[0], W[-1]
    scale = 1 + np.abs(P).max() * (1 + 3 * (abs(a) + abs(b)) * (1 + np.abs(W).sum()))
    lhs = blend_shapes(N, P, a * w1 + b * w2) - N
    rhs = a * (blend_shapes(N, P, w1) - N) + b * (blend_shapes(N, P, w2) - N)
    np.testing.assert_allclose(lhs, rhs, atol=1e-11 * scale)


@given(shape_sets())
def test_zero_and_unit_weights_are_exact(s):
    N, P, _ = s
    K = len(P)
    assert np.array_equal(blend_shapes(N, P, np.zeros(K)), N)
    assert np.array_equal(blend_shapes(N, blend_shape_deltas(N, P, sparse=True), np.zeros(K)), N)
    for k in range(K):
        e = np.eye(K)[k]
        assert np.array_equal(blend_shapes(N, P, e), P[k])
        np.testing.assert_allclose(blend_shapes(N, P - N, e, deltas=True), P[k], atol=1e-13 * (1 + np.abs(P).max()))


def test_negative_weights_extrapolate():
    face = procedural_face(12, 16)
    N, P = face.neutral, face.targets
    np.testing.assert_allclose(blend_shapes(N, P, -np.eye(len(P))[0]), 2 * N - P[0], atol=1e-15)
    np.testing.assert_allclose(blend_shapes(N, P, 2 * np.eye(len(P))[0]), 2 * P[0] - N, atol=1e-15)


# --------------------------------------------------------------------------------------
# the ICT FaceKit head
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ict(shared_data):
    return read_ict_face(shared_data / "face")


def test_ict_face_is_what_the_data_says(ict):
    assert ict.neutral.shape == (26719, 3)          # the number in the data's README
    assert ict.targets.shape == (10, 26719, 3) and tuple(ict.names) == ICT_TARGETS


def test_ict_zero_and_unit_weights(ict):
    N, P = ict.neutral, ict.targets
    assert np.array_equal(blend_shapes(N, P, np.zeros(10)), N)
    sparse = blend_shape_deltas(N, P, sparse=True)
    for k in range(10):
        assert np.array_equal(blend_shapes(N, P, np.eye(10)[k]), P[k])
        np.testing.assert_allclose(blend_shapes(N, sparse, np.eye(10)[k]), P[k], atol=1e-12)


def test_ict_linear_and_superposable(ict):
    N, P = ict.neutral, ict.targets
    rng = np.random.default_rng(7)
    W = rng.uniform(-1, 2, size=(6, 10))
    frames = blend_shapes(N, P, W)
    for f in range(6):
        np.testing.assert_allclose(frames[f], oracle(N, P, W[f]), atol=1e-11)
    # superposition: smile left + smile right = both at once
    L, R = ICT_TARGETS.index("mouthSmile_L"), ICT_TARGETS.index("mouthSmile_R")
    both = blend_shapes(N, P, np.eye(10)[L] + np.eye(10)[R])
    np.testing.assert_allclose(both - N, (P[L] - N) + (P[R] - N), atol=1e-12)
    np.testing.assert_allclose(blend_shapes(N, P, 0.3 * W[0]) - N, 0.3 * (frames[0] - N), atol=1e-11)


def test_ict_support_of_each_target(ict):
    N, P = ict.neutral, ict.targets
    tol = 1e-2   # the file's units (cm): vertices moved by more than 0.1 mm
    support = target_support(N, P, tol=tol)
    mag = np.linalg.norm(P - N, axis=-1)
    for k, s in enumerate(support):
        outside = np.ones(len(N), bool); outside[s] = False
        assert 0 < len(s) < len(N)
        assert mag[k, outside].max(initial=0) <= tol < mag[k, s].min()
    # left targets move the face's left (+x) side, right ones the mirror image
    for name in ("browInnerUp", "eyeBlink", "mouthSmile"):
        cl = N[support[ICT_TARGETS.index(name + "_L")]].mean(0)
        cr = N[support[ICT_TARGETS.index(name + "_R")]].mean(0)
        assert cl[0] > 1 and cr[0] < -1
        np.testing.assert_allclose([cl[0], cl[1]], [-cr[0], cr[1]], rtol=0.05)
    jaw = N[support[ICT_TARGETS.index("jawOpen")]].mean(0)
    brow = N[support[ICT_TARGETS.index("browInnerUp_L")]].mean(0)
    assert jaw[1] < brow[1]
    # the sparse form stores exactly the support
    sp = blend_shape_deltas(N, P, sparse=True, tol=tol)
    for k in range(10):
        np.testing.assert_array_equal(sp.support(k), support[k])


# --------------------------------------------------------------------------------------
# vertex morph
# --------------------------------------------------------------------------------------
@given(hnp.arrays(np.float64, (5, 3), elements=coord), hnp.arrays(np.float64, (5, 3), elements=coord),
       st.floats(-2, 3))
def test_morph_is_the_lerp(p0, p1, s):
    np.testing.assert_allclose(morph(p0, p1, s), p0 + s * (p1 - p0), atol=1e-12 * (1 + np.abs(p0).max() + np.abs(p1).max()) * 4)
    np.testing.assert_array_equal(morph(p0, p1, 0.0), p0)
    np.testing.assert_array_equal(morph(p0, p1, 1.0), p1)


def test_morph_normals_stay_unit_and_follow_the_arc():
    th = np.linspace(0, np.pi * 0.9, 7)
    n0 = np.tile([1.0, 0, 0], (7, 1))
    n1 = np.stack([np.cos(th), np.sin(th), 0 * th], 1)
    m = morph_normals(n0, n1, 0.5)
    np.testing.assert_allclose(np.linalg.norm(m, axis=1), 1.0)
    # the normalised mix of two unit vectors at s = 1/2 is their bisector
    np.testing.assert_allclose(m, np.stack([np.cos(th / 2), np.sin(th / 2), 0 * th], 1), atol=1e-15)
    assert morph_normals(n0, n1, [0.0, 0.5, 1.0]).shape == (3, 7, 3)
    np.testing.assert_allclose(morph_parameter([1.0, 2.0, 5.0], 1.0, 3.0), [0, 0.5, 2])


def test_morphing_errors():
    N = np.zeros((4, 3))
    with pytest.raises(ValueError, match="same topology.*neutral has 4 vertices and targets has 5"):
        blend_shapes(N, np.zeros((2, 5, 3)), [1, 0])
    with pytest.raises(ValueError, match="one entry per target \\(2 targets\\)"):
        blend_shapes(N, np.zeros((2, 4, 3)), [1, 0, 0])
    with pytest.raises(ValueError, match="weights must be finite"):
        blend_shapes(N, np.zeros((2, 4, 3)), [np.nan, 0])
    with pytest.raises(ValueError, match="targets must be finite"):
        bad = np.zeros((2, 4, 3)); bad[1, 2, 0] = np.inf
        blend_shapes(N, bad, [0.0, 1.0])
    with pytest.raises(ValueError, match=r"targets must have shape \(K, V, 3\)"):
        blend_shapes(N, np.zeros((4, 3)), [1.0])
    with pytest.raises(ValueError, match="sparse deltas were made for 4"):
        blend_shapes(np.zeros((3, 3)), blend_shape_deltas(N, np.ones((1, 4, 3)), sparse=True), [1.0])
    with pytest.raises(ValueError, match=r"shape \(K,\) or \(F, K\)"):
        blend_shapes(N, np.zeros((2, 4, 3)), np.zeros((1, 1, 2)))
    with pytest.raises(ValueError, match="same topology"):
        morph(N, np.zeros((3, 3)), 0.5)
    with pytest.raises(ValueError, match="opposite directions"):
        morph_normals([[1.0, 0, 0]], [[-1.0, 0, 0]], 0.5)
    with pytest.raises(ValueError, match="t0 and t1 must be finite and differ"):
        morph_parameter(1.0, 2.0, 2.0)
    assert isinstance(blend_shape_deltas(N, np.ones((1, 4, 3)), sparse=True), SparseDeltas)
