"""Euler angles in all 24 sequences against scipy, and gimbal lock."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

import vrmath as vm
from strategies import SEQS, euler_angles, unit_quat, unit_quats


def same_rotation(q, p, atol=1e-12):
    assert_allclose(np.abs(np.einsum("...i,...i->...", q, p)), 1.0, atol=atol)


def assert_angles_close(a, b, atol):
    """Equal as angles: +pi and -pi are the same angle."""
    d = (np.asarray(a) - np.asarray(b) + np.pi) % (2 * np.pi) - np.pi
    assert_allclose(d, 0.0, atol=atol)


def sp(q):
    return Rotation.from_quat(np.roll(np.asarray(q, float), -1, axis=-1))


def test_there_are_24_sequences():
    assert len(set(SEQS)) == 24


@pytest.mark.parametrize("seq", SEQS)
@given(data=st.data())
@settings(max_examples=40)
def test_euler_to_quat_and_matrix_match_scipy(seq, data):
    a = np.stack([data.draw(euler_angles(seq)) for _ in range(3)])
    ref = Rotation.from_euler(seq, a)
    same_rotation(vm.euler_to_quat(a, seq), ref.as_quat(scalar_first=True))
    assert_allclose(vm.euler_to_matrix(a, seq), ref.as_matrix(), atol=1e-13)


@pytest.mark.parametrize("seq", SEQS)
@given(q=unit_quats(3))
@settings(max_examples=40)
def test_quat_to_euler_matches_scipy_away_from_lock(seq, q):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = sp(q).as_euler(seq)
        got = vm.quat_to_euler(q, seq)
        from_matrix = vm.matrix_to_euler(sp(q).as_matrix(), seq)
    margin = vm.gimbal_lock_margin(ref, seq)
    far = margin > 1e-5
    # angles agree where they are unique (outer angles are ill-conditioned near lock)
    assert_angles_close(got[far], ref[far], atol=1e-8)
    # the rotation is always right, locked or not
    same_rotation(vm.euler_to_quat(got, seq), q, atol=1e-10)
    assert_angles_close(from_matrix[far], ref[far], atol=1e-8)


@pytest.mark.parametrize("seq", SEQS)
@given(data=st.data())
@settings(max_examples=30)
def test_round_trip_near_gimbal_lock(seq, data):
    """Middle angle exactly at lock or within 1e-9 of it: the rotation survives, the
    documented rule holds at lock, and the warning is issued."""
    a = data.draw(euler_angles(seq, near_lock=True))
    q = vm.euler_to_quat(a, seq)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        back = vm.quat_to_euler(q, seq)
    same_rotation(vm.euler_to_quat(back, seq), q, atol=1e-9)
    assert_allclose(vm.euler_to_matrix(back, seq), Rotation.from_euler(seq, a).as_matrix(),
                    atol=1e-8)
    locked = [w for w in caught if issubclass(w.category, vm.GimbalLockWarning)]
    assert len(locked) == 1
    assert seq in str(locked[0].message)
    assert back[2] == 0.0          # the rule: third angle zero, first carries the rotation
    assert vm.gimbal_lock_margin(back, seq) <= vm.LOCK_TOL


@pytest.mark.parametrize("seq", ["ZXY", "zxy", "ZXZ", "yzy"])
def test_no_warning_away_from_lock(seq):
    proper = seq[0].lower() == seq[2].lower()
    a = np.array([0.3, 1.0 if proper else 0.4, -0.7])
    with warnings.catch_warnings():
        warnings.simplefilter("error", vm.GimbalLockWarning)
        assert_allclose(vm.quat_to_euler(vm.euler_to_quat(a, seq), seq), a, atol=1e-12)


@pytest.mark.parametrize("seq", SEQS)
def test_ranges(seq):
    rng = np.random.default_rng(7)
    q = vm.quat_normalize(rng.normal(size=(500, 4)))
    a = vm.quat_to_euler(q, seq)
    assert (np.abs(a[:, [0, 2]]) <= np.pi).all()
    if seq[0].lower() == seq[2].lower():
        assert ((a[:, 1] >= 0) & (a[:, 1] <= np.pi)).all()
    else:
        assert (np.abs(a[:, 1]) <= np.pi / 2).all()


def test_lecture_head_pose_is_intrinsic_yxz():
    # yaw about world up (Y), then pitch about the turned head's X, then roll about its Z
    yaw, pitch, roll = 0.4, -0.2, 0.1
    q = vm.euler_to_quat([yaw, pitch, roll], "YXZ")
    expected = vm.quat_multiply(vm.quat_multiply(vm.quat_from_axis_angle([0, 1, 0], yaw),
                                                 vm.quat_from_axis_angle([1, 0, 0], pitch)),
                                vm.quat_from_axis_angle([0, 0, 1], roll))
    assert_allclose(q, expected, atol=1e-15)
    # intrinsic YXZ is extrinsic zxy read backwards
    same_rotation(vm.euler_to_quat([roll, pitch, yaw], "zxy"), q)


@given(st.sampled_from(SEQS), st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10))
def test_gimbal_lock_margin_closed_form(seq, a0, mid, a2):
    m = vm.gimbal_lock_margin([a0, mid, a2], seq)
    assert 0.0 <= m <= np.pi / 2 + 1e-15
    proper = seq[0].lower() == seq[2].lower()
    locks = np.array([0.0, np.pi]) if proper else np.array([np.pi / 2, -np.pi / 2])
    wrapped = (mid - locks + np.pi) % (2 * np.pi) - np.pi
    assert_allclose(m, np.abs(wrapped).min(), atol=1e-9)


def test_gimbal_lock_margin_is_what_loses_a_degree_of_freedom():
    # at margin 0 changing the first or the third angle turns about the same axis:
    # Rz(a) Rx(pi/2) Ry(c) = Rz(a + c) Rx(pi/2)
    seq = "ZXY"
    base = np.array([0.3, np.pi / 2, 0.0])
    dq_first = vm.euler_to_quat(base + [1e-3, 0, 0], seq)
    dq_third = vm.euler_to_quat(base + [0, 0, 1e-3], seq)
    same_rotation(dq_first, dq_third, atol=1e-12)
    assert vm.gimbal_lock_margin(base, seq) < 1e-15   # cos(fl(pi/2)) = 6e-17


@given(unit_quat())
def test_matrix_to_euler_agrees_with_quat_to_euler(q):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", vm.GimbalLockWarning)
        a = vm.quat_to_euler(q, "xyz")
        b = vm.matrix_to_euler(vm.quat_to_matrix(q), "xyz")
    same_rotation(vm.euler_to_quat(a, "xyz"), vm.euler_to_quat(b, "xyz"), atol=1e-9)


def test_matrix_to_euler_warns_at_lock():
    R = vm.euler_to_matrix([0.2, np.pi / 2, 0.5], "XYZ")
    with pytest.warns(vm.GimbalLockWarning):
        vm.matrix_to_euler(R, "XYZ")
