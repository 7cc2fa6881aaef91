"""Quaternion algebra against scipy, closed forms and the identities on the slides."""
from __future__ import annotations

import itertools
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation, Slerp

import vrmath as vm
from strategies import any_angle, unit_quat, unit_quats

ONE, I, J, K = np.eye(4)


def sp(q):
    """scipy Rotation of scalar-first quaternions (the oracle's own conversion)."""
    q = np.asarray(q, float)
    return Rotation.from_quat(np.roll(q, -1, axis=-1))


def same_rotation(q, p, atol=1e-12):
    """q and p are the same rotation: equal up to sign."""
    d = np.abs(np.einsum("...i,...i->...", q, p))
    assert_allclose(d, 1.0, atol=atol)


# ---------------------------------------------------------------------------------------
# identities from the slides
# ---------------------------------------------------------------------------------------
def test_units_square_to_minus_one():
    for u in (I, J, K):
        assert_allclose(vm.quat_multiply(u, u), -ONE)
    assert_allclose(vm.quat_multiply(vm.quat_multiply(I, J), K), -ONE)


def test_units_anticommute():
    for a, b, c in [(I, J, K), (J, K, I), (K, I, J)]:
        assert_allclose(vm.quat_multiply(a, b), c)
        assert_allclose(vm.quat_multiply(b, a), -c)


def _table_product(q, p):
    """Product by bilinearity from the multiplication table of 1, i, j, k (a closed form
    independent of the formula in the kernel)."""
    table = {}
    units = [ONE, I, J, K]
    # 1 is neutral; i^2=j^2=k^2=-1; ij=k, jk=i, ki=j and the reversed ones negated
    for a in range(4):
        table[0, a] = units[a]
        table[a, 0] = units[a]
    for a in range(1, 4):
        table[a, a] = -ONE
    for a, b, c in [(1, 2, 3), (2, 3, 1), (3, 1, 2)]:
        table[a, b] = units[c]
        table[b, a] = -units[c]
    return sum(q[a] * p[b] * table[a, b] for a in range(4) for b in range(4))


@given(hnp.arrays(np.float64, 4, elements=st.floats(-10, 10, width=64)),
       hnp.arrays(np.float64, 4, elements=st.floats(-10, 10, width=64)))
def test_multiply_matches_multiplication_table(q, p):
    assert_allclose(vm.quat_multiply(q, p), _table_product(q, p), atol=1e-12, rtol=1e-12)


@given(unit_quat(), unit_quat())
def test_multiply_composes_like_scipy(q, p):
    # q p = "p first, then q" = scipy's sp(q) * sp(p)
    same_rotation(vm.quat_multiply(q, p), (sp(q) * sp(p)).as_quat(scalar_first=True))


@given(unit_quat(), unit_quat(), hnp.arrays(np.float64, 3, elements=st.floats(-5, 5, width=64)))
def test_successive_rotations(q1, q2, v):
    # q2 (q1 v q1*) q2* = (q2 q1) v (q2 q1)*
    step = vm.quat_rotate(q2, vm.quat_rotate(q1, v))
    assert_allclose(step, vm.quat_rotate(vm.quat_multiply(q2, q1), v), atol=1e-12)


@given(unit_quat())
def test_conjugate_is_inverse_for_unit(q):
    assert_allclose(vm.quat_conjugate(q), vm.quat_inverse(q), atol=1e-15)
    assert_allclose(vm.quat_multiply(q, vm.quat_conjugate(q)), ONE, atol=1e-15)


@given(hnp.arrays(np.float64, 4, elements=st.floats(-10, 10, width=64)))
def test_inverse_general(q):
    assume(np.linalg.norm(q) > 1e-3)
    assert_allclose(vm.quat_multiply(q, vm.quat_inverse(q)), ONE, atol=1e-12)
    assert_allclose(vm.quat_multiply(vm.quat_inverse(q), q), ONE, atol=1e-12)


@given(hnp.arrays(np.float64, (3, 4), elements=st.floats(-10, 10, width=64)))
def test_norm_and_normalize(q):
    assume((np.linalg.norm(q, axis=-1) > 1e-6).all())
    assert_allclose(vm.quat_norm(q), np.linalg.norm(q, axis=-1))
    assert_allclose(vm.quat_norm(vm.quat_normalize(q)), 1.0, atol=1e-15)


def test_identity():
    assert vm.quat_identity().shape == (4,)
    assert vm.quat_identity((2, 3)).shape == (2, 3, 4)
    assert_allclose(vm.quat_identity((2,)), [ONE, ONE])
    assert vm.quat_identity(0).shape == (0, 4)


# ---------------------------------------------------------------------------------------
# rotating vectors and matrices
# ---------------------------------------------------------------------------------------
@given(unit_quats(5), hnp.arrays(np.float64, (5, 3), elements=st.floats(-100, 100, width=64)))
def test_rotate_matches_scipy(q, v):
    assert_allclose(vm.quat_rotate(q, v), sp(q).apply(v), atol=1e-10)


@given(unit_quat(), hnp.arrays(np.float64, 3, elements=st.floats(-5, 5, width=64)))
def test_rotate_is_q_v_qconj(q, v):
    pure = np.concatenate([[0.0], v])
    sandwich = vm.quat_multiply(vm.quat_multiply(q, pure), vm.quat_conjugate(q))
    assert_allclose(sandwich[0], 0.0, atol=1e-12)
    assert_allclose(vm.quat_rotate(q, v), sandwich[1:], atol=1e-12)


@given(unit_quats(4))
def test_to_matrix_matches_scipy(q):
    R = vm.quat_to_matrix(q)
    assert_allclose(R, sp(q).as_matrix(), atol=1e-14)
    assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


@given(unit_quats(4))
def test_from_matrix_matches_scipy_and_has_w_nonnegative(q):
    R = sp(q).as_matrix()
    got = vm.quat_from_matrix(R)
    assert (got[:, 0] >= 0).all()
    same_rotation(got, q, atol=1e-12)
    assert_allclose(vm.quat_to_matrix(got), R, atol=1e-13)


@pytest.mark.parametrize("axis", np.eye(3).tolist() + [[1, 1, 0], [1, -1, 1]])
@pytest.mark.parametrize("angle", [0.0, 1e-12, np.pi - 1e-9, np.pi, 2.5, -np.pi / 2])
def test_from_matrix_every_trace(axis, angle):
    # traces from 3 down to -1: each branch of Shepperd's method is hit
    R = Rotation.from_rotvec(np.asarray(axis, float) / np.linalg.norm(axis) * angle).as_matrix()
    q = vm.quat_from_matrix(R)
    assert q[0] >= 0
    assert_allclose(vm.quat_norm(q), 1.0, atol=1e-15)
    assert_allclose(vm.quat_to_matrix(q), R, atol=1e-13)


def test_from_matrix_tolerates_rounding_noise():
    rng = np.random.default_rng(3)
    R = Rotation.random(100, random_state=4).as_matrix() + rng.normal(scale=1e-9, size=(100, 3, 3))
    q = vm.quat_from_matrix(R)
    assert np.isfinite(q).all()
    assert_allclose(vm.quat_norm(q), 1.0, atol=1e-15)


# ---------------------------------------------------------------------------------------
# axis-angle, exp, log
# ---------------------------------------------------------------------------------------
@given(hnp.arrays(np.float64, 3, elements=st.floats(-1, 1, width=64)), any_angle)
def test_from_axis_angle_matches_scipy(axis, angle):
    assume(np.linalg.norm(axis) > 1e-6)
    q = vm.quat_from_axis_angle(axis, angle)
    u = axis / np.linalg.norm(axis)
    same_rotation(q, Rotation.from_rotvec(u * angle).as_quat(scalar_first=True))
    assert_allclose(q[0], np.cos(angle / 2), atol=1e-15)   # the half angle, as on the slide


@given(unit_quat())
def test_to_axis_angle_round_trip(q):
    axis, angle = vm.quat_to_axis_angle(q)
    assert 0.0 <= angle <= np.pi
    assert_allclose(np.linalg.norm(axis), 1.0, atol=1e-12)
    same_rotation(vm.quat_from_axis_angle(axis, angle), q, atol=1e-12)
    assert_allclose(angle, sp(q).magnitude(), atol=1e-12)


def test_to_axis_angle_zero_rotation_documented_axis():
    axis, angle = vm.quat_to_axis_angle([1.0, 0, 0, 0])
    assert angle == 0.0
    assert_allclose(axis, vm.quaternion.ZERO_ANGLE_AXIS)
    axis, angle = vm.quat_to_axis_angle([-1.0, 0, 0, 0])
    assert angle == 0.0


def test_to_axis_angle_tiny_and_half_turn():
    q = vm.quat_from_axis_angle([0, 1, 0], 1e-12)
    axis, angle = vm.quat_to_axis_angle(q)
    assert_allclose(angle, 1e-12, rtol=1e-9)
    assert_allclose(axis, [0, 1, 0])
    axis, angle = vm.quat_to_axis_angle(vm.quat_from_axis_angle([0, 0, 1], -np.pi))
    assert_allclose(angle, np.pi)
    assert_allclose(np.abs(axis), [0, 0, 1])


@given(hnp.arrays(np.float64, (6, 3), elements=st.floats(-3, 3, width=64)))
def test_exp_matches_scipy_rotvec(v):
    same_rotation(vm.quat_exp(v), Rotation.from_rotvec(v).as_quat(scalar_first=True), atol=1e-12)


@given(unit_quats(6))
def test_log_matches_scipy_rotvec(q):
    got = vm.quat_log(q)
    ref = sp(q).as_rotvec()
    # at exactly pi, v and -v are both right
    for g, r in zip(got, ref):
        if np.linalg.norm(r) > np.pi - 1e-6:
            assert_allclose(np.abs(g), np.abs(r), atol=1e-6)
        else:
            assert_allclose(g, r, atol=1e-10)


def test_exp_log_tiny_rotation():
    v = np.array([1e-12, -2e-12, 0.5e-12])
    q = vm.quat_exp(v)
    assert_allclose(q[1:], v / 2, rtol=1e-12)
    assert_allclose(vm.quat_log(q), v, rtol=1e-9)


# ---------------------------------------------------------------------------------------
# slerp, nlerp, angle between
# ---------------------------------------------------------------------------------------
@given(unit_quat(), unit_quat(), st.lists(st.floats(0, 1), min_size=1, max_size=8))
def test_slerp_matches_scipy(q0, q1, ts):
    assume(abs(np.dot(q0, q1)) < 1 - 1e-9)  # scipy's Slerp itself is inexact there
    assume(abs(np.dot(q0, q1)) > 1e-6)  # half-turn apart: two equally short arcs
    t = np.array(ts)
    got = vm.slerp(q0, q1, t)
    ref = Slerp([0, 1], sp([q0, q1]))(t).as_quat(scalar_first=True)
    same_rotation(got, ref, atol=1e-9)


@given(unit_quat(), unit_quat())
def test_slerp_endpoints_and_unit(q0, q1):
    path = vm.slerp(q0, q1, np.array([0.0, 0.3, 1.0]))
    assert_allclose(path[0], q0, atol=1e-12)
    same_rotation(path[2], q1)
    assert_allclose(vm.quat_norm(path), 1.0, atol=1e-14)


@given(unit_quat(), unit_quat(), st.floats(0, 1))
def test_slerp_constant_angular_speed(q0, q1, t):
    total = vm.quat_angle_between(q0, q1)
    assume(total < np.pi - 1e-6)  # at pi the shortest arc is not unique
    q = vm.slerp(q0, q1, t)
    assert_allclose(vm.quat_angle_between(q0, q), t * total, atol=1e-7)
    assert_allclose(vm.quat_angle_between(q, q1), (1 - t) * total, atol=1e-7)


@given(unit_quat(), st.floats(0, 1))
def test_slerp_antipodal_shortest_is_constant(q, t):
    # q and -q are the same orientation: the shortest path does not move
    same_rotation(vm.slerp(q, -q, t), q)


@given(unit_quat(), st.sampled_from([0.0, 1e-15, 1e-12, 1e-9]), st.floats(0, 1))
def test_slerp_nearly_identical_is_finite(q, eps, t):
    q1 = vm.quat_normalize(q + eps * np.array([0.3, -0.1, 0.5, 0.2]))
    out = vm.slerp(q, q1, t)
    assert np.isfinite(out).all()
    same_rotation(out, vm.nlerp(q, q1, t), atol=1e-12)


def test_slerp_long_way():
    q0 = vm.quat_identity()
    q1 = -vm.quat_from_axis_angle([0, 1, 0], np.pi / 2)   # dot < 0
    mid_short = vm.slerp(q0, q1, 0.5)
    mid_long = vm.slerp(q0, q1, 0.5, shortest=False)
    assert_allclose(vm.quat_angle_between(q0, mid_short), np.pi / 4, atol=1e-12)
    assert_allclose(vm.quat_angle_between(q0, mid_long), np.pi - np.pi / 4, atol=1e-12)
    with pytest.raises(ValueError, match="antipodal"):
        vm.slerp(q0, -q0, 0.5, shortest=False)


def test_slerp_broadcasts_t_to_a_path():
    q0, q1 = vm.quat_identity(), vm.quat_from_axis_angle([0, 0, 1], 1.0)
    assert vm.slerp(q0, q1, np.linspace(0, 1, 11)).shape == (11, 4)
    qs = np.stack([q0, q1, q0])
    assert vm.slerp(qs, q1, 0.5).shape == (3, 4)
    assert vm.slerp(qs[None], q1, np.linspace(0, 1, 5)[:, None]).shape == (5, 3, 4)


@given(unit_quat(), unit_quat(), st.floats(0, 1))
def test_nlerp_on_the_same_great_arc(q0, q1, t):
    assume(abs(np.dot(q0, q1)) < 1 - 1e-6)
    q = vm.nlerp(q0, q1, t)
    b = q1 if np.dot(q0, q1) >= 0 else -q1
    # q lies in the plane of q0 and b: its residual after projection is zero
    basis, _ = np.linalg.qr(np.stack([q0, b]).T)
    assert_allclose(q - basis @ (basis.T @ q), 0.0, atol=1e-10)
    assert_allclose(vm.quat_norm(q), 1.0, atol=1e-15)


@given(unit_quats(3), unit_quats(3))
def test_angle_between_matches_scipy(q0, q1):
    ref = (sp(q0).inv() * sp(q1)).magnitude()
    assert_allclose(vm.quat_angle_between(q0, q1), ref, atol=1e-7)
    assert_allclose(vm.quat_angle_between(q0, -q1), ref, atol=1e-7)   # sign-blind


def test_angle_between_tiny():
    q = vm.quat_from_axis_angle([1, 2, 3], 1e-12)
    assert_allclose(vm.quat_angle_between(vm.quat_identity(), q), 1e-12, rtol=1e-6)


# ---------------------------------------------------------------------------------------
# batches and interop
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("shape", [(0,), (2, 3), (1,), ()])
def test_batches_keep_their_shape(shape):
    rng = np.random.default_rng(0)
    q = vm.quat_normalize(rng.normal(size=shape + (4,))) if shape != (0,) else np.zeros((0, 4))
    v = rng.normal(size=shape + (3,))
    assert vm.quat_multiply(q, q).shape == shape + (4,)
    assert vm.quat_rotate(q, v).shape == shape + (3,)
    assert vm.quat_to_matrix(q).shape == shape + (3, 3)
    assert vm.quat_from_matrix(vm.quat_to_matrix(q)).shape == shape + (4,)
    assert vm.slerp(q, q, 0.5).shape == shape + (4,)
    assert vm.nlerp(q, q, 0.5).shape == shape + (4,)
    assert vm.quat_log(q).shape == shape + (3,)
    assert vm.quat_exp(v).shape == shape + (4,)
    assert vm.quat_angle_between(q, q).shape == shape
    axis, angle = vm.quat_to_axis_angle(q)
    assert axis.shape == shape + (3,) and angle.shape == shape
    assert vm.quat_to_euler(q, "ZXY").shape == shape + (3,)


def test_broadcasting_leading_dimensions():
    rng = np.random.default_rng(1)
    q = vm.quat_normalize(rng.normal(size=(2, 1, 4)))
    p = vm.quat_normalize(rng.normal(size=(3, 4)))
    out = vm.quat_multiply(q, p)
    assert out.shape == (2, 3, 4)
    for a, b in itertools.product(range(2), range(3)):
        assert_allclose(out[a, b], vm.quat_multiply(q[a, 0], p[b]))


@given(unit_quats(3))
def test_scipy_round_trip(q):
    assert_allclose(vm.from_scipy(vm.to_scipy(q)), q, atol=1e-15)
    assert_allclose(vm.to_scipy(q).as_matrix(), vm.quat_to_matrix(q), atol=1e-14)


def test_quaternion_class_wraps_the_functions():
    q = vm.Quaternion.from_axis_angle([0, 1, 0], 0.7)
    p = vm.Quaternion([0.5, 0.5, 0.5, 0.5])
    assert_allclose((q * p).wxyz, vm.quat_multiply(q.wxyz, p.wxyz))
    assert_allclose(q.conj().wxyz, vm.quat_conjugate(q.wxyz))
    assert_allclose(q.rotate([1, 0, 0]), vm.quat_rotate(q.wxyz, [1, 0, 0]))
    assert_allclose(np.asarray(q), q.wxyz)
    assert_allclose((2 * q).wxyz, 2 * q.wxyz)


# ---------------------------------------------------------------------------------------
# the kernel layer: compiled (one thread and parallel) and plain Python agree
# ---------------------------------------------------------------------------------------
def _kernel_cases():
    """(name, kernel, arguments, indices of the output arguments) on inputs large enough
    for the parallel variant to split them into several chunks."""
    from vrmath import _kernels as Kn
    from vrmath import skinning as S

    rng = np.random.default_rng(7)
    n = 3 * 4096 + 1234   # several chunks (chunks() makes one per 4096 rows)
    q = vm.quat_normalize(rng.normal(size=(n, 4)))
    p = vm.quat_normalize(rng.normal(size=(n, 4)))
    v = rng.normal(size=(n, 3))
    t = rng.uniform(-0.5, 1.5, n)
    R = np.ascontiguousarray(vm.quat_to_matrix(p))
    nv, nb, k = n, 6, 4
    idx = rng.integers(0, nb, (nv, k))
    w = rng.random((nv, k))
    w /= w.sum(1, keepdims=True)
    T = np.tile(np.eye(4), (nb, 1, 1))
    T[:, :3, :3] = vm.quat_to_matrix(vm.quat_normalize(rng.normal(size=(nb, 4))))
    T[:, :3, 3] = rng.normal(size=(nb, 3))
    Q = S.rigid_bone_dual_quaternions(T)
    WT = np.zeros((2, nv))
    WT[0] = w[:, 0]
    WT[1] = 1.0 - w[:, 0]
    dual = 0.5 * vm.quat_multiply(np.c_[np.zeros(n), v], q)
    e3 = lambda: np.empty((n, 3))  # noqa: E731
    e4 = lambda: np.empty((n, 4))  # noqa: E731
    return [
        ("multiply", Kn.multiply, (q, p, e4()), (2,)),
        ("rotate", Kn.rotate, (q, v, e3()), (2,)),
        ("to_matrix", Kn.to_matrix, (q, np.empty((n, 3, 3))), (1,)),
        ("from_matrix", Kn.from_matrix, (R, e4()), (1,)),
        ("slerp", Kn.slerp, (q, p, t, True, e4()), (4,)),
        ("euler_to_quat", Kn.euler_to_quat, (v, 2, 0, 1, True, e4()), (5,)),
        ("quat_to_euler", Kn.quat_to_euler, (q, 1, 0, 1, False, 1e-6, e3(),
                                             np.zeros(n, bool)), (6, 7)),
        ("dq_transform", Kn.dq_transform, (q, dual, v, e3()), (3,)),
        ("lbs by bone", S._lbs_by_bone_kernel, (np.ascontiguousarray(v.T), WT, T[:2], e3()), (3,)),
        ("lbs", S._lbs_kernel, (v, v, idx, w, T, 1e-6, True, e3(), e3()), (7, 8)),
        ("dqs", S._dq_blend_kernel, (v, v, idx, w, Q, 1e-6, True, e3(), e3()), (7, 8)),
    ]


@pytest.mark.parametrize("case", _kernel_cases(), ids=lambda c: c[0])
def test_kernel_compiled_serial_parallel_and_python_agree(case):
    # the compiled loops are the Python on the page, and a chunk boundary changes nothing
    _, kern, args, outs = case
    results = []
    # compiled for real, both: a Python stand-in would differ in the last bit (no FMA)
    assert kern.py_func not in (kern.variant(False), kern.variant(True))
    for run in (kern.variant(False), kern.variant(True), kern.py_func):
        a = [x.copy() if i in outs else x for i, x in enumerate(args)]
        assert run(*a) == 0
        results.append([a[i] for i in outs])
    for got in results[1:]:
        for x, y in zip(results[0], got):
            assert_allclose(x, y, rtol=1e-12, atol=1e-12)
    # the parallel variant is the same code: bit for bit the same rows
    for x, y in zip(results[0], results[1]):
        assert np.array_equal(x, y)


def test_kernel_status_codes_say_what_is_wrong():
    from vrmath import _kernels as Kn

    q = np.array([[1.0, 0, 0, 0], [2.0, 0, 0, 0]])
    out = np.empty((2, 3))
    for run in (Kn.rotate.variant(False), Kn.rotate.py_func):
        assert run(q, np.ones((2, 3)), out) == Kn.NOT_UNIT
        assert run(np.array([[np.nan, 0, 0, 0]]), np.ones((1, 3)), out) == Kn.NONFINITE
        assert run(q[:1], np.array([[1e308, 1e308, 0]]), out) == Kn.OK
    big = np.full((1, 4), 1e200)
    for run in (Kn.multiply.variant(False), Kn.multiply.py_func):
        with np.errstate(over="ignore", invalid="ignore"):   # Python's numpy scalars warn
            assert run(big, big, np.empty((1, 4))) == Kn.NONFINITE   # overflow in the product
    with pytest.raises(ValueError, match="result is not finite"):
        vm.quat_multiply(big, big)
    # the skinning kernels use the same vocabulary
    flags = [Kn.OK, Kn.NONFINITE, Kn.NOT_UNIT, Kn.ANTIPODAL, Kn.NEGATIVE_WEIGHT,
             Kn.BAD_WEIGHT_SUM, Kn.BAD_INDEX, Kn.ZERO_BLEND]
    assert len(set(flags)) == len(flags) and all(f & (f - 1) == 0 for f in flags)


def test_numba_disable_jit_runs_every_kernel_as_python():
    # NUMBA_DISABLE_JIT=1 runs the same code as Python, with the same results
    import os
    import subprocess
    import sys

    code = (
        "import sys, numpy as np, vrmath as vm\n"
        "from vrmath import skinning as S, dualquat as D\n"
        "rng = np.random.default_rng(3)\n"
        "q = vm.quat_normalize(rng.normal(size=(50, 4))); p = vm.quat_normalize(rng.normal(size=(50, 4)))\n"
        "v = rng.normal(size=(50, 3))\n"
        "T = np.tile(np.eye(4), (3, 1, 1)); T[:, :3, :3] = vm.quat_to_matrix(q[:3]); T[:, :3, 3] = v[:3]\n"
        "W = rng.random((50, 3)); W /= W.sum(1, keepdims=True)\n"
        "res = [vm.quat_multiply(q, p), vm.quat_rotate(q, v), vm.quat_to_matrix(q),\n"
        "       vm.quat_from_matrix(vm.quat_to_matrix(q)), vm.slerp(q, p, 0.3),\n"
        "       vm.euler_to_quat(v, 'ZXY'), vm.quat_to_euler(q, 'yxz'),\n"
        "       D.dq_transform_points(D.dq_from_rt(q, v), v),\n"
        "       S.linear_blend_skinning(v, W, T), S.dual_quaternion_skinning(v, W, T),\n"
        "       S.Skin(v, W).lbs(T)]\n"
        "assert ('numba' in sys.modules) == (sys.argv[1] == 'jit'), sys.argv\n"
        "np.save(sys.argv[2], np.concatenate([r.ravel() for r in res]))\n"
    )
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        outs = []
        for mode in ("jit", "python"):
            env = dict(os.environ)
            env.pop("NUMBA_DISABLE_JIT", None)
            if mode == "python":
                env["NUMBA_DISABLE_JIT"] = "1"
            f = os.path.join(d, f"{mode}.npy")
            r = subprocess.run([sys.executable, "-c", code, mode, f], env=env,
                               capture_output=True, text=True, timeout=600)
            assert r.returncode == 0, r.stderr
            outs.append(np.load(f))
    assert_allclose(outs[0], outs[1], rtol=1e-12, atol=1e-12)


def test_a_kernel_first_called_with_the_jit_off_compiles_once_it_is_on(monkeypatch):
    # a test or profiler that sets NUMBA_DISABLE_JIT=1 for a while (test_grading_audit
    # does) must not leave the process running Python kernels after it is unset
    from vrmath import _kernels as Kn

    def twice(x, out):  # pragma: no cover - compiled
        for i in range(x.shape[0]):
            out[i] = 2.0 * x[i]
        return 0

    import numba

    k = Kn.kernel(twice)
    monkeypatch.setenv("NUMBA_DISABLE_JIT", "1")
    assert k.variant(False) is twice
    numba.core.config.reload_config()    # as numba does whenever it compiles something
    assert numba.config.DISABLE_JIT
    monkeypatch.delenv("NUMBA_DISABLE_JIT")
    run = k.variant(False)
    assert run is not twice and hasattr(run, "signatures")
    out = np.empty(3)
    assert run(np.arange(3.0), out) == 0
    assert out.tolist() == [0.0, 2.0, 4.0]


def test_parallel_is_optional(monkeypatch):
    # VRMATH_PARALLEL=0 keeps large calls on one thread, 1 always splits them, and by
    # default the load average decides; the results are the same whichever runs
    from vrmath import _kernels as Kn

    monkeypatch.setenv("VRMATH_PARALLEL", "0")
    assert not Kn._parallel_ok()
    monkeypatch.setenv("VRMATH_PARALLEL", "1")
    assert Kn._parallel_ok()
    monkeypatch.setenv("VRMATH_PARALLEL", "auto")
    monkeypatch.setattr(Kn.os, "getloadavg", lambda: (99.0, 0.0, 0.0))
    assert not Kn._parallel_ok()
    monkeypatch.setattr(Kn.os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert Kn._parallel_ok() == ((Kn.os.cpu_count() or 1) > 0.5)


def test_kernels_run_as_python_when_numba_was_imported_with_jit_off():
    """numba reads NUMBA_DISABLE_JIT once, at import: a process that imported it while the
    variable was set (a test, a profiler run) gets plain functions from ``njit`` ever
    after, and the kernels must run those as Python instead of failing."""
    code = (
        "import os\n"
        "os.environ['NUMBA_DISABLE_JIT'] = '1'\n"
        "import numba\n"
        "del os.environ['NUMBA_DISABLE_JIT']\n"
        "import vrmath\n"
        "q = vrmath.quat_from_axis_angle([0, 1, 0], 0.5)\n"
        "print(vrmath.quat_multiply(q, q).tolist())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    q = vm.quat_from_axis_angle([0, 1, 0], 1.0)
    assert_allclose(eval(out.stdout), q, atol=1e-15)
