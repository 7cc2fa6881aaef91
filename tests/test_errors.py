"""Bad input: every case raises a ValueError/TypeError that names the argument and says
what was expected and what arrived."""
from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import vrmath as vm

Q = vm.quat_from_axis_angle([0, 1, 0], 0.3)
NAN_Q = np.array([np.nan, 0, 0, 0])
INF_Q = np.array([np.inf, 0, 0, 0])


def raises(exc, call, *words):
    with pytest.raises(exc) as info:
        call()
    msg = str(info.value)
    for w in words:
        assert re.search(w, msg), f"{w!r} not in message {msg!r}"
    return msg


# ---------------------------------------------------------------------------------------
# wrong shapes
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("call,name,shape", [
    (lambda: vm.quat_multiply([1, 0, 0], Q), "q", r"\(3,\)"),
    (lambda: vm.quat_multiply(Q, np.zeros((2, 5))), "p", r"\(2, 5\)"),
    (lambda: vm.quat_rotate(Q, [1, 0]), "v", r"\(2,\)"),
    (lambda: vm.quat_rotate([1, 0, 0], [1, 0, 0]), "q", r"\(3,\)"),
    (lambda: vm.quat_to_matrix(np.zeros((3, 3))), "q", r"\(3, 3\)"),
    (lambda: vm.quat_from_matrix(np.eye(4)), "R", r"\(4, 4\)"),
    (lambda: vm.quat_from_axis_angle([1, 0], 0.1), "axis", r"\(2,\)"),
    (lambda: vm.slerp(Q, [1, 0, 0], 0.5), "q1", r"\(3,\)"),
    (lambda: vm.euler_to_quat([0.1, 0.2], "ZXY"), "angles", r"\(2,\)"),
    (lambda: vm.quat_exp([0.1, 0.2]), "rotvec", r"\(2,\)"),
    (lambda: vm.translation([1, 2]), "t", r"\(2,\)"),
    (lambda: vm.rotation_matrix_4x4(np.zeros(5)), "q_or_R", r"\(5,\)"),
])
def test_wrong_shape_names_argument_and_shapes(call, name, shape):
    raises(ValueError, call, rf"\b{name}\b", "shape", shape)


def test_leading_dimensions_that_do_not_broadcast():
    raises(ValueError, lambda: vm.quat_multiply(np.tile(Q, (2, 1)), np.tile(Q, (3, 1))),
           "broadcast", r"q \(2, 4\)", r"p \(3, 4\)")
    raises(ValueError, lambda: vm.slerp(np.tile(Q, (3, 1)), Q, np.zeros(2)), "broadcast",
           r"t \(2,\)")


# ---------------------------------------------------------------------------------------
# non-finite values
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [NAN_Q, INF_Q])
@pytest.mark.parametrize("call,name", [
    (lambda b: vm.quat_multiply(Q, b), "p"),
    (lambda b: vm.quat_multiply(b, Q), "q"),
    (lambda b: vm.quat_rotate(b, [1, 0, 0]), "q"),
    (lambda b: vm.quat_to_matrix(b), "q"),
    (lambda b: vm.quat_normalize(b), "q"),
    (lambda b: vm.quat_conjugate(b), "q"),
    (lambda b: vm.quat_inverse(b), "q"),
    (lambda b: vm.quat_norm(b), "q"),
    (lambda b: vm.quat_to_axis_angle(b), "q"),
    (lambda b: vm.quat_log(b), "q"),
    (lambda b: vm.slerp(Q, b, 0.5), "q1"),
    (lambda b: vm.nlerp(b, Q, 0.5), "q0"),
    (lambda b: vm.quat_to_euler(b, "ZXY"), "q"),
    (lambda b: vm.quat_angle_between(Q, b), "q1"),
    (lambda b: vm.to_scipy(b), "q"),
])
def test_non_finite_quaternions(call, name, bad):
    raises(ValueError, lambda: call(bad), rf"\b{name}\b", "finite")


@pytest.mark.parametrize("call,name", [
    (lambda: vm.quat_rotate(Q, [np.nan, 0, 0]), "v"),
    (lambda: vm.slerp(Q, Q, np.nan), "t"),
    (lambda: vm.slerp(Q, Q, np.inf), "t"),
    (lambda: vm.euler_to_quat([0, np.nan, 0], "ZXY"), "angles"),
    (lambda: vm.quat_from_axis_angle([0, 1, 0], np.nan), "angle"),
    (lambda: vm.quat_from_axis_angle([np.inf, 1, 0], 0.2), "axis"),
    (lambda: vm.quat_exp([np.nan, 0, 0]), "rotvec"),
    (lambda: vm.quat_from_matrix(np.full((3, 3), np.nan)), "R"),
    (lambda: vm.translation([0, np.inf, 0]), "t"),
    (lambda: vm.view_matrix([0, 0, 0], np.nan, 0, 0), "yaw"),
    (lambda: vm.perspective(1.0, 1.0, np.nan, 10), "near"),
    (lambda: vm.gimbal_lock_margin([0, np.nan, 0], "ZXY"), "angles"),
])
def test_non_finite_other_arguments(call, name):
    raises(ValueError, call, rf"\b{name}\b", "finite")


@given(st.integers(0, 99), st.integers(0, 3))
def test_nan_anywhere_in_a_batch_is_found(row, col):
    q = np.tile(Q, (100, 1))
    q[row, col] = np.nan
    msg = raises(ValueError, lambda: vm.quat_multiply(q, q), "finite")
    assert f"q[{row}, {col}]" in msg


# ---------------------------------------------------------------------------------------
# rotations that are not rotations
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("call,name", [
    (lambda q: vm.quat_rotate(q, [1, 0, 0]), "q"),
    (lambda q: vm.quat_to_matrix(q), "q"),
    (lambda q: vm.quat_to_axis_angle(q), "q"),
    (lambda q: vm.quat_log(q), "q"),
    (lambda q: vm.slerp(Q, q, 0.5), "q1"),
    (lambda q: vm.slerp(q, Q, 0.5), "q0"),
    (lambda q: vm.nlerp(Q, q, 0.5), "q1"),
    (lambda q: vm.quat_to_euler(q, "xyz"), "q"),
    (lambda q: vm.quat_angle_between(q, Q), "q0"),
    (lambda q: vm.rotation_matrix_4x4(q), "q"),
])
@pytest.mark.parametrize("bad", [[2.0, 0, 0, 0], [0.0, 0, 0, 0], [90.0, 0, 45, 0]])
def test_far_from_unit_quaternions(call, name, bad):
    raises(ValueError, lambda: call(np.array(bad)), rf"\b{name}\b", "unit", r"\|")


def test_nearly_unit_is_accepted_and_renormalised():
    q = Q * (1 + 5e-7)
    v = vm.quat_rotate(q, [1, 0, 0])
    assert abs(np.linalg.norm(v) - 1) < 1e-15


@pytest.mark.parametrize("R,what", [
    (np.diag([1.0, 1.0, -1.0]), "det"),                     # a reflection
    (2 * np.eye(3), "R R"),                                  # a scaling
    (np.array([[1.0, 0.1, 0], [0, 1, 0], [0, 0, 1]]), "R R"),  # a shear
])
def test_non_rotation_matrices(R, what):
    raises(ValueError, lambda: vm.quat_from_matrix(R), r"\bR\b", "rotation", what)
    raises(ValueError, lambda: vm.matrix_to_euler(R, "xyz"), r"\bR\b", "rotation")
    raises(ValueError, lambda: vm.rotation_matrix_4x4(R), "q_or_R", "rotation")


def test_zero_length_axis():
    raises(ValueError, lambda: vm.quat_from_axis_angle([0, 0, 0], 1.0), "axis", "length")


def test_zero_quaternion_normalize_and_inverse():
    raises(ValueError, lambda: vm.quat_normalize([0, 0, 0, 0]), r"\bq\b", "non-zero")
    raises(ValueError, lambda: vm.quat_inverse(np.zeros((2, 4))), r"\bq\b", "non-zero")


# ---------------------------------------------------------------------------------------
# sequences, types, ranges
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("seq", ["ZXz", "zzx", "XYZZ", "ab", "", "xyw", "ZZX"])
def test_unknown_sequence(seq):
    raises(ValueError, lambda: vm.euler_to_quat([0, 0, 0], seq), "seq", re.escape(repr(seq)))
    raises(ValueError, lambda: vm.quat_to_euler(Q, seq), "seq")
    raises(ValueError, lambda: vm.gimbal_lock_margin([0, 0, 0], seq), "seq")


def test_sequence_must_be_a_string():
    raises(TypeError, lambda: vm.euler_to_quat([0, 0, 0], 123), "seq", "string")


@pytest.mark.parametrize("bad", ["abcd", None, [1, "x", 3, 4], {"w": 1}])
def test_non_numeric_input(bad):
    raises(TypeError, lambda: vm.quat_multiply(bad, Q), r"\bq\b", "real numbers")


def test_complex_input():
    raises(TypeError, lambda: vm.quat_rotate(Q, [1j, 0, 0]), r"\bv\b", "real")


def test_projection_ranges():
    raises(ValueError, lambda: vm.perspective(60, 1.0, 0.1, 10), "fovy", "degrees")
    raises(ValueError, lambda: vm.perspective(1.0, -1.0, 0.1, 10), "aspect")
    raises(ValueError, lambda: vm.perspective(1.0, 1.0, 1.0, 0.5), "near", "far")
    raises(ValueError, lambda: vm.perspective(1.0, 1.0, 0.0, 0.5), "near")
    raises(ValueError, lambda: vm.orthographic(1, 1, 0, 1, 0, 1), "left and right")


def test_look_at_degenerate():
    raises(ValueError, lambda: vm.look_at([1, 2, 3], [1, 2, 3]), "target", "eye")
    raises(ValueError, lambda: vm.look_at([0, 0, 0], [0, 5, 0], [0, 1, 0]), "up", "parallel")


def test_lock_tol_range():
    raises(ValueError, lambda: vm.quat_to_euler(Q, "ZXY", lock_tol=-1), "lock_tol")


def test_identity_shape():
    raises(ValueError, lambda: vm.quat_identity((-1,)), "shape")
    raises(TypeError, lambda: vm.quat_identity("a"), "shape")


def test_from_scipy_type():
    raises(TypeError, lambda: vm.from_scipy(np.eye(3)), "rotation", "Rotation")
