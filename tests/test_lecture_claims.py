"""What the lectures claim, and the numbers their answers quote, checked against oracles.

Each test names the lecture whose prose it holds to account.  The oracles are scipy's
rotations, closed forms and the real data, never the lecture's own code.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

import vrmath
from strategies import unit_quat
from vrmath import course, fusion, morphing, skinning

DEG = np.pi / 180
finite_angle = st.floats(-np.pi, np.pi, allow_nan=False)


def scipy_yxz(angles_deg) -> Rotation:
    return Rotation.from_euler("YXZ", angles_deg, degrees=True)


# --- lecture 02: what gimbal lock loses --------------------------------------------------

def test_02_a_turn_about_the_lost_axis_is_reachable_only_by_large_angles():
    turned = Rotation.from_rotvec([0.0, 0.0, 10 * DEG]) * scipy_yxz([0, 90, 0])
    assert (turned.inv() * scipy_yxz([90, 80, 90])).magnitude() < 1e-12
    assert np.allclose(turned.as_euler("YXZ", degrees=True), [90, 80, 90])
    q = vrmath.euler_to_quat(np.radians([90.0, 80.0, 90.0]), "YXZ")
    assert vrmath.quat_angle_between(q, vrmath.from_scipy(turned)) < 1e-9


def test_02_at_the_lock_the_roll_axis_points_against_the_yaw_axis():
    body_z = scipy_yxz([0, 90, 0]).apply([0.0, 0.0, 1.0])
    assert np.allclose(body_z, [0.0, -1.0, 0.0])


@given(finite_angle, finite_angle)
def test_02_only_yaw_minus_roll_matters_at_the_lock(a, b):
    lhs = Rotation.from_euler("YXZ", [a, np.pi / 2, b])
    rhs = Rotation.from_euler("YXZ", [a - b, np.pi / 2, 0.0])
    assert (lhs.inv() * rhs).magnitude() < 1e-9


@given(finite_angle, st.floats(-np.pi / 2, np.pi / 2), finite_angle)
def test_02_singular_values_of_the_euler_jacobian(yaw, pitch, roll):
    """{sqrt(1 + sin pitch), 1, sqrt(1 - sin pitch)}, whatever yaw and roll: by scipy
    and central differences of the world angular velocity."""
    h = 1e-6
    angles = np.array([yaw, pitch, roll])
    cols = []
    for e in np.eye(3):
        step = Rotation.from_euler("YXZ", angles + h * e) * Rotation.from_euler("YXZ", angles - h * e).inv()
        cols.append(step.as_rotvec() / (2 * h))
    sv = np.linalg.svd(np.stack(cols, 1), compute_uv=False)
    s = abs(np.sin(pitch))                   # svd sorts: the larger of 1 +- sin first
    assert np.allclose(sv, [np.sqrt(1 + s), 1.0, np.sqrt(max(1 - s, 0.0))], atol=1e-5)


# --- lecture 03: why the sandwich rotates --------------------------------------------------

@given(unit_quat())
def test_03_the_matrix_formula_of_the_lecture(q):
    w, x, y, z = q
    by_hand = np.array([[1 - 2*(y*y + z*z), 2*(x*y - w*z), 2*(x*z + w*y)],
                        [2*(x*y + w*z), 1 - 2*(x*x + z*z), 2*(y*z - w*x)],
                        [2*(x*z - w*y), 2*(y*z + w*x), 1 - 2*(x*x + y*y)]])
    assert np.allclose(by_hand, Rotation.from_quat(q, scalar_first=True).as_matrix(), atol=1e-12)
    assert np.allclose(by_hand, vrmath.quat_to_matrix(q), atol=1e-12)


def test_03_the_answers_the_lecture_reveals():
    q = [0.5, 0.0, 0.0, np.sqrt(3) / 2]
    for sign in (1, -1):
        r = Rotation.from_quat(sign * np.array(q), scalar_first=True)
        assert np.allclose(r.apply([1.0, 0.0, 0.0]), [-0.5, np.sqrt(3) / 2, 0.0])
    rotvec = scipy_yxz([120, 50, -30]).as_rotvec()
    angle = np.linalg.norm(rotvec)
    assert round(np.degrees(angle), 1) == 139.9
    assert np.allclose(rotvec / angle, [0.001, 0.865, -0.501], atol=5e-4)


# --- lecture 04: slerp through keyframes ---------------------------------------------------

def _lecture_keys():
    q0 = scipy_yxz([-50, 10, 0])
    q1 = scipy_yxz([125, 60, 75])
    return q0, q1


def test_04_the_answer_s_angles_turned_from_q0():
    q0, q1 = _lecture_keys()
    t = np.array([0.25, 0.5, 0.75])
    slerp = Slerp([0, 1], Rotation.concatenate([q0, q1]))(t)
    a, b = q0.as_quat(), q1.as_quat()
    b = b if a @ b >= 0 else -b
    nlerp = Rotation.from_quat((1 - t)[:, None] * a + t[:, None] * b)
    e0, e1 = q0.as_euler("YXZ"), q1.as_euler("YXZ")
    euler = Rotation.from_euler("YXZ", (1 - t)[:, None] * e0 + t[:, None] * e1)
    turned = {name: np.degrees((q0.inv() * path).magnitude()).round(1).tolist()
              for name, path in (("slerp", slerp), ("nlerp", nlerp), ("Euler", euler))}
    assert turned == {"slerp": [33.8, 67.7, 101.5], "nlerp": [30.6, 67.7, 104.7],
                      "Euler": [44.0, 82.3, 113.1]}
    assert round(np.degrees((q0.inv() * q1).magnitude()), 1) == 135.3


def test_04_piecewise_slerp_has_constant_angular_velocity_that_jumps_at_the_key():
    q0, q1 = _lecture_keys()
    mid = Rotation.from_rotvec([-30 * DEG, 0, 0]) * Slerp([0, 1], Rotation.concatenate([q0, q1]))(0.5)
    T = 0.5
    w = {}
    for name, (a, b) in {"before": (q0, mid), "after": (mid, q1)}.items():
        path = Slerp([0, T], Rotation.concatenate([a, b]))(np.linspace(0, T, 51))
        steps = (path[1:] * path[:-1].inv()).as_rotvec() / (T / 50)     # world frame
        assert np.allclose(steps, steps[0], atol=1e-9)                  # one axis, one speed
        assert np.allclose(steps[0], vrmath.quat_log(vrmath.from_scipy(b * a.inv())) / T)
        w[name] = steps[0]
    assert round(np.degrees(np.linalg.norm(w["after"] - w["before"]))) == 111


# --- lectures 01 and 05: the complementary filter's time constant ---------------------------

@given(st.floats(0.5, 0.999), st.floats(1e-4, 0.02), st.floats(-0.1, 0.1))
def test_01_a_gyro_bias_settles_at_b_tau(alpha, dt, bias):
    tau = alpha * dt / (1 - alpha)
    n = int(np.ceil(40 * tau / dt)) + 10                 # e^-40: settled
    level = np.tile([fusion.GRAVITY, 0.0], (n, 1))
    th = fusion.flatland_complementary_filter(np.full(n, bias), level, dt, alpha=alpha, theta0=0.0)
    assert np.isclose(th[-1], bias * tau, rtol=1e-6, atol=1e-12)
    assert np.isclose(tau / (tau + dt), alpha)


def test_01_05_the_time_constants_quoted():
    tau = lambda alpha, dt: alpha * dt / (1 - alpha)
    assert round(tau(0.98, 0.01), 2) == 0.49
    assert round(tau(0.995, 0.01), 2) == 1.99
    assert round(tau(0.995, 1 / 285.7), 2) == 0.70
    assert round(0.49 / (0.49 + 0.001), 3) == 0.998


# --- lecture 06: candy wrapper and bulge -----------------------------------------------------

def test_06_a_half_twist_sends_the_50_50_ring_to_one_point():
    arm = course.two_bone_arm(n_around=32, n_along=40)
    ring = arm.elbow_ring
    assert np.allclose(arm.weights[ring], 0.5)
    twist = vrmath.quat_from_axis_angle([1, 0, 0], np.pi)
    P = skinning.linear_blend_skinning(arm.vertices, arm.weights, arm.bone_transforms(elbow=twist))
    # oracle: the mean of p and its half-turn about the arm's axis x is (p_x, 0, 0)
    assert np.allclose(P[ring], np.c_[arm.vertices[ring, 0], np.zeros((len(ring), 2))], atol=1e-12)
    assert np.ptp(P[ring], axis=0).max() < 1e-12          # one point, not a line


@given(st.floats(0, 1), finite_angle)
def test_06_lbs_radius_under_twist(w, theta):
    """r |(1 - w) + w e^{i theta}| for one vertex with weights (1 - w, w)."""
    p = np.array([[0.3, 0.05, 0.0]])
    T = np.stack([np.eye(4), vrmath.rotation_matrix_4x4(vrmath.quat_from_axis_angle([1, 0, 0], theta))])
    out = skinning.linear_blend_skinning(p, np.array([[1 - w, w]]), T)
    assert np.isclose(np.linalg.norm(out[0, 1:]), 0.05 * abs((1 - w) + w * np.exp(1j * theta)), atol=1e-12)


def test_06_dqs_bulges_at_a_strong_bend_and_lbs_does_not():
    arm = course.two_bone_arm()
    e = vrmath.quat_from_axis_angle([0, 0, 1], 120 * DEG)
    T = arm.bone_transforms(elbow=e)
    elbow = np.array([0.3, 0.0, 0.0])
    hand = elbow + Rotation.from_rotvec([0, 0, 120 * DEG]).apply([0.3, 0.0, 0.0])

    def farthest(P):
        d = []
        for a, b in ((np.zeros(3), elbow), (elbow, hand)):
            s = np.clip((P - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
            d.append(np.linalg.norm(P - (a + s[:, None] * (b - a)), axis=1))
        return np.minimum(*d).max() / 0.05

    assert farthest(skinning.dual_quaternion_skinning(arm.vertices, arm.weights, T)) > 1.2
    assert farthest(skinning.linear_blend_skinning(arm.vertices, arm.weights, T)) < 1.05


# --- lecture 07: what "moves" means ---------------------------------------------------------

def test_07_a_blink_moves_9_percent_of_the_ict_head_by_more_than_a_tenth_of_a_mm(shared_data):
    from vrmath.io import read_ict_face

    face = read_ict_face(shared_data / "face", ["eyeBlink_L"])
    width = np.ptp(face.neutral[:, 0])
    assert 20 < width < 30, f"ear to ear {width}: the lecture says the head is in centimetres"
    moved = np.linalg.norm(face.targets[0] - face.neutral, axis=1)
    assert round(np.mean(moved > 0), 2) == 0.57                 # any change at all
    share = np.mean(moved > 0.01)                               # 0.1 mm = 0.01 cm
    assert round(share, 2) == 0.09, share
    support = morphing.target_support(face.neutral, face.targets, tol=0.01)
    assert len(support[0]) == np.count_nonzero(moved > 0.01)


@pytest.mark.parametrize("tol", [0.0, 1e-3])
def test_07_support_counts_strictly_more_than_tol(tol):
    N = np.zeros((3, 3))
    P = N[None] + np.array([[[0, 0, 0], [tol, 0, 0], [0, 2 * tol + 1e-9, 0]]])
    assert morphing.target_support(N, P, tol=tol)[0].tolist() == [2]
