"""Vertex morphs and blend shapes: closed forms, hypothesis properties, the ICT FaceKit head."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from vrmath.io import ICT_TARGETS, read_ict_face
from vrmath.course import procedural_face
from vrmath.morphing import (
    SparseDeltas,
    blend_shape_deltas,
    blend_shapes,
    fit_blend_weights,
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


unit3 = hnp.arrays(np.float64, 3, elements=st.floats(-1, 1)).filter(
    lambda v: np.linalg.norm(v) > 1e-3).map(lambda v: v / np.linalg.norm(v))


@given(unit3, unit3, st.floats(-1, 2) | st.sampled_from([0.0, 0.5, 1.0]))
def test_morph_normals_are_the_normalised_lerp(n0, n1, s):
    mix = (1 - s) * n0 + s * n1
    if np.linalg.norm(mix) < 1e-9:        # (nearly) opposite normals halfway: no direction
        return
    got = morph_normals(n0[None], n1[None], s)[0]
    assert np.linalg.norm(got) == pytest.approx(1, abs=1e-12)
    # parallel to the mix, same sense: cross product zero, dot product |mix|
    np.testing.assert_allclose(np.cross(got, mix), 0, atol=1e-12)
    assert got @ mix == pytest.approx(np.linalg.norm(mix), rel=1e-9)


@given(unit3, st.floats(-1, 2) | st.sampled_from([0.5, 0.5 + 1e-9, 0.5 - 1e-9]))
def test_opposite_normals_raise_only_halfway(n0, s):
    """(1 - s) n0 - s n0 = (1 - 2 s) n0: zero only at s = 1/2, else +-n0 however short."""
    if s == 0.5:
        with pytest.raises(ValueError, match="opposite directions"):
            morph_normals(n0[None], -n0[None], s)
    elif abs(1 - 2 * s) > 1e-11:
        got = morph_normals(n0[None], -n0[None], s)[0]
        np.testing.assert_allclose(got, np.sign(0.5 - s) * n0, atol=1e-9)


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


# --------------------------------------------------------------------------------------
# fitting weights to tracked points (bounded least squares)
# --------------------------------------------------------------------------------------
def bounded_lstsq_oracle(A, b, lo, hi):
    """The smallest ``|A w - b|^2`` over ``lo <= w <= hi``, by trying every active set.

    At the optimum each weight sits at ``lo``, at ``hi`` or is free; for the right
    choice, the free weights solve the unconstrained problem with the others fixed (a
    convex problem: every feasible stationary point of a face is optimal).  3^K tries.
    """
    K = A.shape[1]
    best = np.inf
    for state in itertools.product((0, 1, 2), repeat=K):
        state = np.array(state, dtype=int)
        w = np.where(state == 0, lo, hi).astype(float)
        free = state == 2
        if free.any():
            w[free] = np.linalg.lstsq(A[:, free], b - A[:, ~free] @ w[~free], rcond=None)[0]
            if (w[free] < lo - 1e-12).any() or (w[free] > hi + 1e-12).any():
                continue
        best = min(best, float(np.sum((A @ w - b) ** 2)))
    return best


@st.composite
def fit_problems(draw):
    """A small mesh, targets (some duplicated or moving no marker: rank deficient), markers
    and tracked points, from true weights in [0, 1] (including 0 and 1) plus noise."""
    k = draw(st.integers(1, 4))
    v = draw(st.integers(1, 6))
    N = draw(hnp.arrays(np.float64, (v, 3), elements=st.floats(-10, 10)))
    D = draw(hnp.arrays(np.float64, (k, v, 3), elements=st.floats(-2, 2) | st.just(0.0)))
    if k > 1 and draw(st.booleans()):
        D[1] = D[0] * draw(st.sampled_from([1.0, -1.0, 0.5, 0.0]))  # dependent targets
    markers = np.array(draw(st.lists(st.integers(0, v - 1), min_size=1, max_size=v, unique=True)))
    w = draw(hnp.arrays(np.float64, k, elements=st.floats(0, 1) | st.sampled_from([0.0, 1.0])))
    noise = draw(hnp.arrays(np.float64, (len(markers), 3), elements=st.floats(-1, 1)))
    noise *= draw(st.sampled_from([0.0, 1e-3, 1.0]))
    x = N[markers] + np.einsum("k,kmc->mc", w, D[:, markers]) + noise
    return N, N + D, markers, x, w


def _residual(N, P, markers, x, w):
    return float(np.sum((blend_shapes(N, P, w)[markers] - x) ** 2))


@settings(max_examples=150, deadline=None)
@given(fit_problems())
def test_fit_reaches_the_smallest_bounded_residual(problem):
    N, P, markers, x, w_true = problem
    w = fit_blend_weights(N, P, markers, x)
    assert w.shape == (len(P),) and np.all((0 <= w) & (w <= 1))
    A = (P[:, markers] - N[markers]).reshape(len(P), -1).T
    best = bounded_lstsq_oracle(A, (x - N[markers]).ravel(), 0.0, 1.0)
    scale = 1 + np.abs(P).max() ** 2
    assert _residual(N, P, markers, x, w) <= best + 1e-9 * scale
    # the true weights are feasible, so the fit explains the markers at least as well
    assert _residual(N, P, markers, x, w) <= _residual(N, P, markers, x, w_true) + 1e-9 * scale


@settings(max_examples=60, deadline=None)
@given(fit_problems(), st.sampled_from([(-1.0, 2.0), (-np.inf, np.inf), (0.25, 0.5)]))
def test_fit_with_other_bounds(problem, bounds):
    N, P, markers, x, _ = problem
    lo, hi = bounds
    w = fit_blend_weights(N, P, markers, x, bounds=bounds)
    assert np.all((lo <= w) & (w <= hi))
    A = (P[:, markers] - N[markers]).reshape(len(P), -1).T
    b = (x - N[markers]).ravel()
    best = (float(np.sum((A @ np.linalg.lstsq(A, b, rcond=None)[0] - b) ** 2)) if np.isinf(lo)
            else bounded_lstsq_oracle(A, b, lo, hi))
    assert _residual(N, P, markers, x, w) <= best + 1e-9 * (1 + np.abs(P).max() ** 2)


def test_fit_is_not_the_clipped_least_squares_solution():
    # one marker, two overlapping targets: lstsq says [1, -0.5]; clipped [1, 0] leaves
    # twice the residual of the bounded optimum [0.5, 0]
    N, P = np.zeros((1, 3)), np.array([[[1.0, 0, 0]], [[1.0, 1, 0]]])
    x = np.array([[0.5, -0.5, 0]])
    A = (P - N)[:, 0].T
    np.testing.assert_allclose(np.linalg.lstsq(A, x[0], rcond=None)[0], [1, -0.5], atol=1e-12)
    w = fit_blend_weights(N, P, [0], x)
    np.testing.assert_allclose(w, [0.5, 0.0], atol=1e-12)
    assert _residual(N, P, [0], x, [1.0, 0.0]) == pytest.approx(2 * _residual(N, P, [0], x, w))


def test_fit_frames_one_by_one_and_leaves_arguments_alone():
    face = procedural_face(16, 24)
    N, P = face.neutral, face.targets
    rng = np.random.default_rng(11)
    markers = np.flatnonzero(np.linalg.norm(P - N, axis=-1).max(0) > 1e-4)[::3]
    W = rng.uniform(0, 1, (4, len(P)))
    X = blend_shapes(N, P, W)[:, markers] + rng.normal(0, 1e-4, (4, len(markers), 3))
    copies = [a.copy() for a in (N, P, markers, X)]
    got = fit_blend_weights(N, P, markers, X)
    assert got.shape == (4, len(P))
    for f in range(4):
        np.testing.assert_allclose(got[f], fit_blend_weights(N, P, markers, X[f]), atol=1e-12)
    assert all(np.array_equal(a, c) for a, c in zip((N, P, markers, X), copies))
    np.testing.assert_allclose(fit_blend_weights(N.tolist(), P.tolist(), markers.tolist(), X[0].tolist()),
                               got[0], atol=1e-12)


def test_fit_recovers_the_ict_faces_weights(ict):
    """Noiseless markers give back the weights exactly; markers jittered by 0.1 mm (the
    file's unit is cm) give them within 0.02.  Markers: every 40th vertex any target moves
    by more than 0.1 mm (a few hundred of 26,719, as a marker set or a depth camera's
    landmarks would be)."""
    N, P = ict.neutral, ict.targets
    moves = np.linalg.norm(P - N, axis=-1).max(0) > 1e-2
    markers = np.flatnonzero(moves)[::40]
    rng = np.random.default_rng(3)
    w_true = rng.uniform(0, 1, 10)
    w_true[[1, 4]] = [0.0, 1.0]                  # on the bounds too
    x = blend_shapes(N, P, w_true)[markers]
    np.testing.assert_allclose(fit_blend_weights(N, P, markers, x), w_true, atol=1e-9)
    noisy = x + rng.normal(0, 1e-2, x.shape)
    err = np.abs(fit_blend_weights(N, P, markers, noisy) - w_true).max()
    assert err < 0.02, err


def test_fit_blend_weights_errors():
    N, P = np.zeros((4, 3)), np.ones((2, 4, 3))
    x = np.zeros((2, 3))
    with pytest.raises(ValueError, match=r"markers: vertex index out of range: marker 0 refers "
                                         r"to vertex -1, but there are 4 vertices \(valid indices "
                                         r"0\.\.3\)"):
        fit_blend_weights(N, P, [-1, 2], x)
    with pytest.raises(ValueError, match="marker 1 refers to vertex 4, but there are 4 vertices"):
        fit_blend_weights(N, P, [0, 4], x)
    with pytest.raises(TypeError, match="markers must be integers, got dtype float64"):
        fit_blend_weights(N, P, [0.0, 1.0], x)
    with pytest.raises(ValueError, match=r"markers must have shape \(M,\) with M >= 1 vertex "
                                         r"indices, got shape \(0,\)"):
        fit_blend_weights(N, P, np.array([], dtype=int), np.zeros((0, 3)))
    with pytest.raises(ValueError, match=r"tracked must have shape \(2, 3\) or \(F, 2, 3\)"):
        fit_blend_weights(N, P, [0, 1], np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"tracked must be finite, but tracked\[1, 2\] = nan"):
        fit_blend_weights(N, P, [0, 1], [[0, 0, 0], [0, 0, np.nan]])
    with pytest.raises(ValueError, match="targets must be finite"):
        bad = P.copy(); bad[0, 0, 0] = np.nan
        fit_blend_weights(N, bad, [0, 1], x)
    with pytest.raises(ValueError, match="same topology"):
        fit_blend_weights(N, np.ones((2, 5, 3)), [0, 1], x)
    for bounds in ((1.0, 0.0), (0.5, 0.5), (np.nan, 1.0)):
        with pytest.raises(ValueError, match="lo < hi"):
            fit_blend_weights(N, P, [0, 1], x, bounds=bounds)
