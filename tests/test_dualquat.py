"""vrmath.dualquat against scipy rotations and 4x4 matrices (independent oracles)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation

from vrmath import from_scipy
from vrmath.dualquat import (
    dq_conjugate,
    dq_from_matrix,
    dq_from_rt,
    dq_identity,
    dq_multiply,
    dq_normalize,
    dq_to_matrix,
    dq_to_rt,
    dq_transform_points,
)

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
vec3 = hnp.arrays(np.float64, 3, elements=finite)


@st.composite
def unit_quats(draw):
    """Unit quaternions including the nasty ones: identity, half turns, tiny angles, -q."""
    kind = draw(st.sampled_from(["random", "identity", "half_turn", "tiny", "negated"]))
    v = draw(hnp.arrays(np.float64, 4, elements=st.floats(-1, 1)))
    if np.linalg.norm(v) < 1e-3:
        v = np.array([0.3, 0.5, -0.2, 0.7])
    q = v / np.linalg.norm(v)
    if kind == "identity":
        q = np.array([1.0, 0, 0, 0])
    elif kind == "half_turn":
        ax = v[1:] if np.linalg.norm(v[1:]) > 1e-3 else np.array([0, 1.0, 0])
        q = np.r_[0.0, ax / np.linalg.norm(ax)]
    elif kind == "tiny":
        ax = v[1:] if np.linalg.norm(v[1:]) > 1e-3 else np.array([0, 1.0, 0])
        q = np.r_[np.cos(1e-9), np.sin(1e-9) * ax / np.linalg.norm(ax)]
    elif kind == "negated":
        q = -q
    return q


def scipy_motion(q, t):
    """The same rigid motion as a scipy Rotation and a translation."""
    return Rotation.from_quat(np.r_[q[1:], q[0]]), np.asarray(t)


@given(unit_quats(), vec3, vec3)
def test_transform_points_matches_scipy(q, t, p):
    R, tt = scipy_motion(q, t)
    np.testing.assert_allclose(dq_transform_points(dq_from_rt(q, t), p), R.apply(p) + tt,
                               atol=1e-12 * (1 + np.abs(p).max() + np.abs(t).max()))


@given(unit_quats(), vec3)
def test_rt_round_trip(q, t):
    q2, t2 = dq_to_rt(dq_from_rt(q, t))
    np.testing.assert_allclose(q2, q, atol=1e-15)
    np.testing.assert_allclose(t2, t, atol=1e-12 * (1 + np.abs(t).max()))


@given(unit_quats(), vec3, unit_quats(), vec3, vec3)
def test_multiply_composes_like_matrices(qa, ta, qb, tb, p):
    a, b = dq_from_rt(qa, ta), dq_from_rt(qb, tb)
    Ma = np.eye(4); Ma[:3, :3] = scipy_motion(qa, ta)[0].as_matrix(); Ma[:3, 3] = ta
    Mb = np.eye(4); Mb[:3, :3] = scipy_motion(qb, tb)[0].as_matrix(); Mb[:3, 3] = tb
    expected = (Ma @ Mb @ np.r_[p, 1.0])[:3]
    scale = 1 + np.abs(p).max() + np.abs(ta).max() + np.abs(tb).max()
    np.testing.assert_allclose(dq_transform_points(dq_multiply(a, b), p), expected,
                               atol=1e-11 * scale)
    np.testing.assert_allclose(dq_to_matrix(dq_multiply(a, b)), Ma @ Mb, atol=1e-11 * scale)


@given(unit_quats(), vec3, vec3)
def test_conjugate_is_inverse_and_sign_is_irrelevant(q, t, p):
    m = dq_from_rt(q, t)
    scale = 1 + np.abs(p).max() + np.abs(t).max()
    np.testing.assert_allclose(dq_multiply(m, dq_conjugate(m)), dq_identity(), atol=1e-11 * scale)
    np.testing.assert_allclose(dq_transform_points(dq_conjugate(m), dq_transform_points(m, p)),
                               p, atol=1e-11 * scale)
    np.testing.assert_allclose(dq_transform_points(-m, p), dq_transform_points(m, p),
                               atol=1e-12 * scale)


@given(unit_quats(), vec3, st.floats(0.01, 100), hnp.arrays(np.float64, 4, elements=finite), vec3)
def test_normalize_recovers_the_motion(q, t, s, junk, p):
    m = dq_from_rt(q, t)
    # scaling and adding a dual component parallel to the real part do not change the
    # rigid motion that dq_normalize projects to
    bad = s * m + np.r_[np.zeros(4), 0.25 * float(junk[0]) * q]
    n = dq_normalize(bad)
    np.testing.assert_allclose(np.linalg.norm(n[:4]), 1.0, atol=1e-14)
    assert abs(n[:4] @ n[4:]) < 1e-12 * (1 + np.abs(n[4:]).max())
    np.testing.assert_allclose(dq_transform_points(n, p), dq_transform_points(m, p),
                               atol=1e-10 * (1 + np.abs(p).max() + np.abs(t).max()))


def test_broadcasting_and_matrix_round_trip():
    rng = np.random.default_rng(1)
    R = Rotation.random(5, random_state=rng)
    t = rng.normal(size=(5, 3))
    dq = dq_from_rt(from_scipy(R), t)
    assert dq.shape == (5, 8)
    p = rng.normal(size=(7, 1, 3))
    out = dq_transform_points(dq, p)
    assert out.shape == (7, 5, 3)
    np.testing.assert_allclose(out[3, 2], R[2].apply(p[3, 0]) + t[2], atol=1e-12)
    M = dq_to_matrix(dq)
    np.testing.assert_allclose(M[:, :3, :3], R.as_matrix(), atol=1e-14)
    back = dq_from_matrix(M)
    np.testing.assert_allclose(dq_transform_points(back, p), out, atol=1e-12)


def test_errors_name_the_problem():
    with pytest.raises(ValueError, match=r"dq must have shape \(\.\.\., 8\)"):
        dq_to_rt(np.zeros(7))
    with pytest.raises(ValueError, match="unit quaternions"):
        dq_from_rt([1, 1, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        dq_from_rt([1, 0, 0, 0], [np.nan, 0, 0])
    with pytest.raises(ValueError, match="orthogonal"):
        dq_transform_points([1, 0, 0, 0, 0.5, 0, 0, 0], [1, 2, 3])
    with pytest.raises(ValueError, match="non-zero real part"):
        dq_normalize(np.zeros(8))
    with pytest.raises(ValueError, match="rotation matrices"):
        dq_from_matrix(np.diag([2.0, 1, 1, 1]))
