"""vrmath.fusion on synthetic data: closed forms, properties, and bad input.

Oracles: scipy's Rotation (rotation vectors, matrices), closed forms (constant-rate
rotation, the geometric decay of a tilt error, atan2 of the accelerometer), and the
flatland filter as a 1-D special case of the 3-D one.  The real recordings are in
``test_fusion_broad.py``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import vrmath
from vrmath import fusion as F

G = F.GRAVITY
UP = np.array([0.0, 1.0, 0.0])

finite = st.floats(-5.0, 5.0, allow_nan=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)
unit_quat = st.integers(0, 2**32 - 1).map(
    lambda s: vrmath.from_scipy(Rotation.random(random_state=s)))
FILTERS = [F.complementary_filter, F.robust_complementary_filter]


def pitch_of(q):
    """Pitch of rotations about x only: q = [cos(t/2), sin(t/2), 0, 0]."""
    return 2.0 * np.arctan2(q[..., 1], q[..., 0])


def rest_accel(q_true):
    """What an accelerometer at rest with orientation q_true measures: g q* up q."""
    return vrmath.quat_rotate(vrmath.quat_conjugate(q_true), G * UP)


# --------------------------------------------------------------------------------------
# gyro integration
# --------------------------------------------------------------------------------------
@given(w=vec3, dt=st.floats(1e-4, 0.05), n=st.integers(1, 400), q0=unit_quat)
@settings(max_examples=60)
def test_constant_rate_integrates_exactly(w, dt, n, q0):
    q = F.integrate_gyro(np.tile(w, (n, 1)), dt, q0=q0)
    # oracle: one rotation by the rotation vector w n dt in the body frame (on the right)
    expect = Rotation.from_quat(q0[[1, 2, 3, 0]]) * Rotation.from_rotvec(w * n * dt)
    got = vrmath.to_scipy(q[-1])
    assert (got.inv() * expect).magnitude() < 1e-9 * max(1.0, n * dt * np.linalg.norm(w))


def test_integrate_gyro_steps_and_variable_dt():
    rng = np.random.default_rng(1)
    w = rng.normal(0, 2, (50, 3))
    dt = rng.uniform(0.001, 0.02, 50)
    q = F.integrate_gyro(w, dt)
    r = Rotation.identity()
    for t in range(50):  # oracle: scipy, one body-frame step at a time
        r = r * Rotation.from_rotvec(w[t] * dt[t])
        assert (vrmath.to_scipy(q[t]).inv() * r).magnitude() < 1e-12
    # body rates act on the right: a rate about body x after a yaw stays about body x
    yaw = vrmath.quat_from_axis_angle(UP, np.pi / 2)
    q = F.integrate_gyro([[1.0, 0.0, 0.0]], 0.5, q0=yaw)
    np.testing.assert_allclose(q[0], vrmath.quat_multiply(yaw, vrmath.quat_exp([0.5, 0, 0])))


def test_flatland_integration_is_3d_restricted_to_x():
    rng = np.random.default_rng(2)
    om = rng.normal(0, 3, 300)
    th = F.flatland_integrate_gyro(om, 0.01, theta0=0.2)
    q = F.integrate_gyro(np.column_stack([om, 0 * om, 0 * om]), 0.01,
                         q0=vrmath.quat_from_axis_angle([1, 0, 0], 0.2))
    np.testing.assert_allclose(np.remainder(pitch_of(q) - th + np.pi, 2 * np.pi) - np.pi, 0,
                               atol=1e-10)
    np.testing.assert_allclose(th, 0.2 + np.cumsum(om) * 0.01)


# --------------------------------------------------------------------------------------
# accelerometer only
# --------------------------------------------------------------------------------------
@given(q_true=unit_quat)
def test_accel_tilt_recovers_the_inclination_of_any_pose(q_true):
    q = F.accel_tilt(rest_accel(q_true))
    assert F.inclination_error(q, q_true) < 1e-7
    # the shortest swing: no turn about the vertical, so the y component is zero
    assert abs(q[2]) < 1e-12


@given(theta=st.floats(-3.1, 3.1), roll=st.floats(-1.5, 1.5))
def test_accel_tilt_matches_the_analytic_angle(theta, roll):
    # pitch theta, then roll about body z: up seen from the body is analytic
    a = G * np.array([np.cos(theta) * np.sin(roll), np.cos(theta) * np.cos(roll), -np.sin(theta)])
    q = F.accel_tilt(a)
    tilt = 2 * np.arctan2(np.linalg.norm(q[1:]), q[0])
    assert abs(tilt - np.arccos(np.clip(np.cos(theta) * np.cos(roll), -1, 1))) < 1e-7
    np.testing.assert_allclose(vrmath.quat_rotate(q, a), G * UP, atol=1e-9)
    if abs(roll) < 1e-12:
        assert abs(F.flatland_accel_angle([a[1:]])[0] - theta) < 1e-12


def test_accel_tilt_edge_cases():
    np.testing.assert_allclose(F.accel_tilt([0, -3.0, 0]), [0, 1, 0, 0], atol=1e-15)  # upside down
    np.testing.assert_allclose(F.accel_tilt([[0, 2.0, 0]] * 2), [[1, 0, 0, 0]] * 2)
    assert F.accel_tilt(np.zeros((2, 5, 3)) + [1.0, 1.0, 0.0]).shape == (2, 5, 4)
    with pytest.raises(ValueError, match="accel must be non-zero"):
        F.accel_tilt([0.0, 0.0, 0.0])


def test_flatland_accel_angle_analytic():
    th = np.linspace(-3.0, 3.0, 13)
    a = G * np.column_stack([np.cos(th), -np.sin(th)])
    np.testing.assert_allclose(F.flatland_accel_angle(a), th, atol=1e-12)


# --------------------------------------------------------------------------------------
# the complementary filter
# --------------------------------------------------------------------------------------
@given(tilt=st.floats(0.05, 3.0), az=st.floats(0, 2 * np.pi), alpha=st.floats(0.5, 0.999))
@settings(max_examples=60)
def test_static_tilt_converges_at_the_rate_alpha_predicts(tilt, az, alpha):
    axis = np.array([np.cos(az), 0.0, np.sin(az)])      # a horizontal axis
    q_true = vrmath.quat_from_axis_angle(axis, tilt)
    n = 200
    q = F.complementary_filter(np.zeros((n, 3)), np.tile(rest_accel(q_true), (n, 1)), 0.01,
                               alpha=alpha, q0=[1, 0, 0, 0])
    err = F.inclination_error(q, q_true)
    expect = tilt * alpha ** np.arange(1, n + 1)         # phi_t = alpha^t phi_0
    np.testing.assert_allclose(err, expect, rtol=1e-6, atol=1e-9)
    # and it moves along the shortest way: q_t = q((1 - alpha^t) tilt, axis)
    np.testing.assert_allclose(q[-1], vrmath.quat_from_axis_angle(axis, tilt - expect[-1]),
                               atol=1e-9)


def test_alpha_extremes_are_gyro_only_and_accel_only():
    rng = np.random.default_rng(3)
    w = rng.normal(0, 1, (100, 3))
    a = rng.normal(0, 1, (100, 3)) + [0, G, 0]
    q0 = F.accel_tilt(a[0])
    np.testing.assert_allclose(F.complementary_filter(w, a, 0.01, alpha=1.0, q0=q0),
                               F.integrate_gyro(w, 0.01, q0=q0), atol=1e-12)
    q = F.complementary_filter(w, a, 0.01, alpha=0.0)
    assert np.all(F.inclination_error(q, F.accel_tilt(a)) < 1e-7)


@given(seed=st.integers(0, 10**6), alpha=st.floats(0.0, 1.0), n=st.integers(1, 60))
@settings(max_examples=80)
def test_flatland_filter_equals_3d_filter_about_x(seed, alpha, n):
    rng = np.random.default_rng(seed)
    om = rng.normal(0, 2, n)
    th_acc = rng.uniform(-1.2, 1.2, n)
    mag = rng.uniform(0.7, 1.3, n) * G
    a2 = np.column_stack([mag * np.cos(th_acc), -mag * np.sin(th_acc)])
    dt = rng.uniform(0.001, 0.02, n)
    flat = F.flatland_complementary_filter(om, a2, dt, alpha=alpha)
    q = F.complementary_filter(np.column_stack([om, 0 * om, 0 * om]),
                               np.column_stack([0 * om, a2]), dt, alpha=alpha)
    np.testing.assert_allclose(np.abs(q[:, [2, 3]]), 0, atol=1e-12)   # stays about x
    d = np.remainder(pitch_of(q) - flat + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(d, 0, atol=1e-9)


def test_flatland_filter_closed_form():
    # no rate, a level start, accel at 0.4 rad: theta_t = 0.4 (1 - alpha^t)
    a = G * np.tile([np.cos(0.4), -np.sin(0.4)], (30, 1))
    th = F.flatland_complementary_filter(np.zeros(30), a, 0.01, alpha=0.8, theta0=0.0)
    np.testing.assert_allclose(th, 0.4 * (1 - 0.8 ** np.arange(1, 31)), atol=1e-14)


@pytest.mark.parametrize("fn", FILTERS + [lambda g, a, dt: F.integrate_gyro(g, dt)],
                         ids=["complementary", "robust", "integrate_gyro"])
def test_outputs_stay_unit_over_a_million_steps(fn):
    rng = np.random.default_rng(4)
    n = 1_000_000
    w = rng.normal(0, 3.0, (n, 3))
    a = rng.normal(0, 3.0, (n, 3)) + [0, G, 0]
    q = fn(w, a, 1 / 285.7)
    assert np.isfinite(q).all()
    assert np.abs(np.linalg.norm(q, axis=1) - 1).max() < 1e-12


def _wobble(n=3000, rate=200.0, seed=5):
    """A head nodding and turning: a smooth rotation with a known truth."""
    t = np.arange(n) / rate
    rotvec = np.column_stack([0.5 * np.sin(1.3 * t), 1.5 * np.sin(0.4 * t), 0.3 * np.sin(2.1 * t)])
    q = vrmath.from_scipy(Rotation.from_euler("YXZ", rotvec[:, [1, 0, 2]]))
    return F.simulate_imu(q, rate, gyro_noise=0.01, accel_noise=0.05, seed=seed)


@pytest.mark.parametrize("fn", FILTERS, ids=["complementary", "robust"])
@given(heading=st.floats(-np.pi, np.pi))
@settings(max_examples=15)
def test_filters_are_invariant_to_the_heading_of_the_start_pose(fn, heading):
    rec = _wobble(800)
    h = vrmath.quat_from_axis_angle(UP, heading)
    q_a = fn(rec.gyro, rec.accel, rec.dt, q0=rec.orientation[0])
    q_b = fn(rec.gyro, rec.accel, rec.dt, q0=vrmath.quat_multiply(h, rec.orientation[0]))
    np.testing.assert_allclose(F.inclination_error(q_a, rec.orientation),
                               F.inclination_error(q_b, vrmath.quat_multiply(h, rec.orientation)),
                               atol=1e-9)
    # the whole estimate just turns with the start: q_b = h q_a (up to sign)
    np.testing.assert_allclose(vrmath.quat_angle_between(q_b, vrmath.quat_multiply(h, q_a)), 0,
                               atol=1e-7)


def test_filters_track_a_synthetic_head():
    rec = _wobble()
    for fn, bound in ((F.complementary_filter, 1.0), (F.robust_complementary_filter, 1.0)):
        q = fn(rec.gyro, rec.accel, rec.dt)
        assert np.degrees(F.rmse(F.inclination_error(q, rec.orientation))) < bound
    # gyro alone drifts with noise, accel alone is noisy: both filters are much better
    # than the accelerometer alone on this recording
    acc_only = np.degrees(F.rmse(F.inclination_error(F.accel_tilt(rec.accel), rec.orientation)))
    q = F.complementary_filter(rec.gyro, rec.accel, rec.dt)
    assert np.degrees(F.rmse(F.inclination_error(q, rec.orientation))) < 0.5 * acc_only


# --------------------------------------------------------------------------------------
# the robust filter: bias and linear acceleration
# --------------------------------------------------------------------------------------
def test_robust_filter_finds_the_gyro_bias_at_rest_and_keeps_the_tilt():
    rate, n = 100.0, 6000
    q_true = np.tile(vrmath.quat_from_axis_angle([1, 0, 1], 0.4), (n, 1))
    bias = np.array([0.02, -0.01, 0.015])
    rec = F.simulate_imu(q_true, rate, gyro_bias=bias, gyro_noise=0.002, accel_noise=0.02)
    q, b = F.robust_complementary_filter(rec.gyro, rec.accel, rec.dt, return_bias=True)
    np.testing.assert_allclose(b[-1], bias, atol=5e-4)
    # before rest_time has passed only the slow in-motion estimate acts; without it, none
    assert np.abs(b[:100]).max() < 0.1 * np.abs(bias).max()
    _, b_rest = F.robust_complementary_filter(rec.gyro, rec.accel, rec.dt, tau_motion=np.inf,
                                              return_bias=True)
    assert np.all(b_rest[:140] == 0) and np.all(b_rest[160:] != 0)
    np.testing.assert_allclose(b_rest[-1], bias, atol=5e-4)
    assert np.degrees(F.inclination_error(q[-1], q_true[-1])) < 0.05
    # the plain filter keeps a steady tilt error of about bias * tau instead
    qc = F.complementary_filter(rec.gyro, rec.accel, rec.dt, alpha=0.99)
    tau = rec.dt * 0.99 / 0.01
    lag = F.inclination_error(qc[-1000:], q_true[-1000:]).mean()
    assert 0.5 * np.linalg.norm(bias[[0, 2]]) * tau < lag


def test_robust_filter_survives_linear_acceleration():
    # a tilted head moving back and forth by 10 cm at 2 Hz: +-16 m/s^2 sideways
    rate, n = 200.0, 4000
    t = np.arange(n) / rate
    q_true = np.tile(vrmath.quat_from_axis_angle([0, 0, 1], 0.3), (n, 1))
    # starting from rest (amplitude ramped up over 2 s), as a head does
    ramp = np.clip(t / 2, 0, 1) ** 2 * (3 - 2 * np.clip(t / 2, 0, 1))
    pos = np.column_stack([0.1 * ramp * np.sin(2 * np.pi * 2 * t), 0 * t, 0 * t])
    rec = F.simulate_imu(q_true, rate, positions=pos, accel_noise=0.05)
    late = t > 5
    plain = F.complementary_filter(rec.gyro, rec.accel, rec.dt)
    robust = F.robust_complementary_filter(rec.gyro, rec.accel, rec.dt)
    e_plain = np.degrees(F.rmse(F.inclination_error(plain, q_true), late))
    e_robust = np.degrees(F.rmse(F.inclination_error(robust, q_true), late))
    assert e_plain > 2.0 and e_plain > 10 * e_robust
    assert e_robust < 0.2


def test_robust_filter_parameters_are_in_seconds():
    # the same motion sampled at 100 Hz and 400 Hz: the same estimate, near enough
    out = []
    for rate in (100.0, 400.0):
        n = int(20 * rate)
        t = np.arange(n) / rate
        q_true = vrmath.quat_from_axis_angle([1, 0, 0], 0.5 * np.sin(0.5 * t))
        rec = F.simulate_imu(q_true, rate)
        q = F.robust_complementary_filter(rec.gyro, rec.accel, rec.dt)
        out.append(np.degrees(F.inclination_error(q, q_true))[:: int(rate / 100)])
    assert max(out[0].max(), out[1].max()) < 0.2
    np.testing.assert_allclose(out[0], out[1], atol=0.02)


# --------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------
@given(q_est=unit_quat, q_ref=unit_quat)
def test_inclination_error_against_scipy(q_est, q_ref):
    # oracle: angle between the second rows of the rotation matrices (up in body coords)
    ue = vrmath.to_scipy(q_est).as_matrix()[1]
    ur = vrmath.to_scipy(q_ref).as_matrix()[1]
    expect = math.atan2(np.linalg.norm(np.cross(ue, ur)), ue @ ur)
    assert abs(F.inclination_error(q_est, q_ref) - expect) < 1e-9


@given(q_est=unit_quat, q_ref=unit_quat, psi=st.floats(-np.pi, np.pi))
def test_errors_split_into_heading_and_inclination(q_est, q_ref, psi):
    h = vrmath.quat_from_axis_angle(UP, psi)
    turned = vrmath.quat_multiply(h, q_est)
    # inclination needs no alignment: a turn of the world about the vertical is invisible
    assert abs(F.inclination_error(turned, q_ref) - F.inclination_error(q_est, q_ref)) < 1e-9
    # heading and total errors are blind to a constant heading offset once aligned
    assert abs(F.orientation_error(turned, q_ref) - F.orientation_error(q_est, q_ref)) < 1e-7
    # the two parts: e = q(psi_e, up) q_swing, |inclination| = swing angle
    e = vrmath.quat_multiply(q_ref, vrmath.quat_conjugate(q_est))
    twist = vrmath.quat_from_axis_angle(UP, -F.heading_error(q_est, q_ref, align=False))
    swing = vrmath.quat_multiply(vrmath.quat_conjugate(twist), e)
    assert abs(swing[2]) < 1e-9                              # no part about the vertical left
    assert abs(vrmath.quat_angle_between(swing, [1, 0, 0, 0])
               - F.inclination_error(q_est, q_ref)) < 1e-7


def test_heading_error_and_offset():
    q_ref = vrmath.from_scipy(Rotation.random(50, random_state=7))
    psi = np.linspace(-0.2, 0.2, 50)
    offset = 3.0                                 # near pi: the circular mean matters
    q_est = vrmath.quat_multiply(vrmath.quat_from_axis_angle(UP, offset + psi), q_ref)
    assert abs(F.heading_offset(q_est, q_ref) + offset) < 1e-9      # q_ref = q(off) q_est
    np.testing.assert_allclose(F.heading_error(q_est, q_ref), psi, atol=1e-9)
    np.testing.assert_allclose(F.heading_error(q_est, q_ref, align=False),
                               np.remainder(offset + psi + np.pi, 2 * np.pi) - np.pi, atol=1e-9)
    np.testing.assert_allclose(F.orientation_error(q_est, q_ref), np.abs(psi), atol=1e-7)
    np.testing.assert_allclose(F.inclination_error(q_est, q_ref), 0, atol=1e-7)
    # only the masked rows estimate the offset
    mask = psi > 0.1
    shifted = F.heading_error(q_est, q_ref, mask=mask)
    np.testing.assert_allclose(shifted, psi - psi[mask].mean(), atol=1e-3)
    aligned = F.align_heading(q_est, q_ref)
    np.testing.assert_allclose(F.orientation_error(aligned, q_ref, align=False), np.abs(psi),
                               atol=1e-7)


def test_errors_carry_nan_rows_and_check_units():
    q_ref = np.array([[1.0, 0, 0, 0], [np.nan] * 4, [0.0, 1, 0, 0]])
    q_est = np.array([[1.0, 0, 0, 0]] * 3)
    for fn in (F.inclination_error, F.heading_error, F.orientation_error):
        e = fn(q_est, q_ref)
        assert np.isnan(e[1]) and np.isfinite(e[[0, 2]]).all()
    with pytest.raises(ValueError, match="q_est must hold unit quaternions"):
        F.inclination_error([[2.0, 0, 0, 0]], [[1.0, 0, 0, 0]])
    with pytest.raises(ValueError, match="q_ref must be finite"):
        F.inclination_error([1.0, 0, 0, 0], [np.inf, 0, 0, 0])
    with pytest.raises(ValueError, match="same shape"):
        F.inclination_error(np.ones((3, 4)) / 2, np.ones((2, 4)) / 2)
    with pytest.raises(ValueError, match="no valid rows"):
        F.heading_offset([[1.0, 0, 0, 0]], [[np.nan] * 4])


def test_rmse():
    assert F.rmse([3.0, 4.0]) == pytest.approx(math.sqrt(12.5))
    assert F.rmse([3.0, np.nan, 4.0]) == pytest.approx(math.sqrt(12.5))     # NaN skipped
    assert F.rmse([3.0, 1e9, 4.0], mask=np.array([True, False, True])) == pytest.approx(
        math.sqrt(12.5))
    with pytest.raises(ValueError, match="no rows"):
        F.rmse([np.nan, 1.0], mask=np.array([True, False]))
    with pytest.raises(TypeError, match="mask must be an array of bool"):
        F.rmse([1.0, 2.0], mask=[1, 0])
    with pytest.raises(ValueError, match=r"mask must have shape \(2,\)"):
        F.rmse([1.0, 2.0], mask=np.array([True]))
    with pytest.raises(ValueError, match=r"err must have shape \(N,\)"):
        F.rmse(np.ones((2, 2)))


# --------------------------------------------------------------------------------------
# simulation
# --------------------------------------------------------------------------------------
def test_simulate_imu_is_consistent_with_integration_and_gravity():
    rec = _wobble(500)
    clean = F.simulate_imu(rec.orientation, rec.sampling_rate)
    q = F.integrate_gyro(clean.gyro[1:], clean.dt, q0=clean.orientation[0])
    np.testing.assert_allclose(vrmath.quat_angle_between(q, clean.orientation[1:]), 0, atol=1e-9)
    np.testing.assert_allclose(clean.accel, rest_accel(clean.orientation), atol=1e-12)
    # noise and bias: seeded, with the asked-for statistics
    noisy = F.simulate_imu(rec.orientation, rec.sampling_rate, gyro_bias=[0.1, 0, 0],
                           gyro_noise=0.05, accel_noise=0.2, seed=3)
    again = F.simulate_imu(rec.orientation, rec.sampling_rate, gyro_bias=[0.1, 0, 0],
                           gyro_noise=0.05, accel_noise=0.2, seed=3)
    np.testing.assert_array_equal(noisy.gyro, again.gyro)
    d = noisy.gyro - clean.gyro
    np.testing.assert_allclose(d.mean(0), [0.1, 0, 0], atol=0.01)
    assert 0.045 < (d - d.mean(0)).std() < 0.055 and 0.18 < (noisy.accel - clean.accel).std() < 0.22
    assert noisy.movement.all() and noisy.dt == pytest.approx(1 / rec.sampling_rate)


def test_simulate_imu_linear_acceleration():
    n, rate = 50, 10.0
    t = np.arange(n) / rate
    pos = np.column_stack([0.5 * 2.0 * t**2, 0 * t, 0 * t])  # 2 m/s^2 along world x
    yaw = np.tile(vrmath.quat_from_axis_angle(UP, np.pi / 2), (n, 1))
    rec = F.simulate_imu(yaw, rate, positions=pos)
    # world x is body +z after a quarter turn about up (body z -> world x)
    np.testing.assert_allclose(rec.accel[2:-2], np.tile([0, G, 2.0], (n - 4, 1)), atol=1e-9)


def test_simulate_imu_bad_input():
    q = np.tile([1.0, 0, 0, 0], (5, 1))
    with pytest.raises(ValueError, match="N >= 2"):
        F.simulate_imu(q[:1], 100.0)
    with pytest.raises(ValueError, match="sampling_rate must be a finite number > 0"):
        F.simulate_imu(q, 0.0)
    with pytest.raises(ValueError, match=r"positions must have shape \(5, 3\)"):
        F.simulate_imu(q, 100.0, positions=np.zeros((4, 3)))
    with pytest.raises(ValueError, match="orientations must hold unit quaternions"):
        F.simulate_imu(2 * q, 100.0)


# --------------------------------------------------------------------------------------
# bad input: clear errors, never a silent NaN
# --------------------------------------------------------------------------------------
ALL_6AXIS = [F.complementary_filter, F.robust_complementary_filter]


@pytest.mark.parametrize("fn", ALL_6AXIS, ids=["complementary", "robust"])
def test_bad_imu_input(fn):
    w = np.zeros((10, 3))
    a = np.tile([0.0, G, 0.0], (10, 1))
    bad = a.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"accel must be finite, but accel\[3, 1\] = nan"):
        fn(w, bad, 0.01)
    bad = w.copy()
    bad[7, 0] = np.inf
    with pytest.raises(ValueError, match=r"gyro must be finite, but gyro\[7, 0\] = inf"):
        fn(bad, a, 0.01)
    with pytest.raises(ValueError, match=r"same number of samples, got gyro \(9, 3\)"):
        fn(w[:9], a, 0.01)
    with pytest.raises(ValueError, match="units of g.*multiply accel by 9.80665"):
        fn(w, a / G, 0.01)
    with pytest.raises(ValueError, match="accel must be in m/s\\^2"):
        fn(w, a * 1000, 0.01)
    for dt in (0.0, -0.01):
        with pytest.raises(ValueError, match="dt must be > 0 seconds"):
            fn(w, a, dt)
    steps = np.full(10, 0.01)
    steps[4] = 0.0
    with pytest.raises(ValueError, match=r"dt\[4\] = 0.0"):
        fn(w, a, steps)
    with pytest.raises(ValueError, match="dt must be finite"):
        fn(w, a, np.nan)
    with pytest.raises(ValueError, match=r"dt must be a scalar or have shape \(10,\)"):
        fn(w, a, np.full(9, 0.01))
    with pytest.raises(ValueError, match=r"gyro must have shape \(N, 3\) with N >= 1 samples, "
                                         r"got shape \(10, 4\)"):
        fn(np.zeros((10, 4)), a, 0.01)
    with pytest.raises(ValueError, match=r"gyro must have shape \(N, 3\)"):
        fn(np.zeros((0, 3)), a[:0], 0.01)
    with pytest.raises(ValueError, match="q0 must hold unit quaternions"):
        fn(w, a, 0.01, q0=[2.0, 0, 0, 0])
    with pytest.raises(TypeError, match="gyro must be an array of real numbers"):
        fn("gyro", a, 0.01)


def test_bad_parameters():
    w, a = np.zeros((4, 3)), np.tile([0.0, G, 0.0], (4, 1))
    with pytest.raises(ValueError, match=r"alpha must be in \[0, 1\]"):
        F.complementary_filter(w, a, 0.01, alpha=1.5)
    with pytest.raises(TypeError, match="alpha must be a number"):
        F.complementary_filter(w, a, 0.01, alpha="0.9")
    with pytest.raises(ValueError, match="tau_acc must be a finite number > 0"):
        F.robust_complementary_filter(w, a, 0.01, tau_acc=0.0)
    with pytest.raises(ValueError, match="rest_gyro must be a finite number > 0"):
        F.robust_complementary_filter(w, a, 0.01, rest_gyro=-1.0)
    with pytest.raises(ValueError, match=r"gyro_bias must have shape"):
        F.robust_complementary_filter(w, a, 0.01, gyro_bias=[0.0, 0.0, 0.0, 0.0])
    F.robust_complementary_filter(w, a, 0.01, tau_motion=np.inf)       # inf: switched off
    with pytest.raises(ValueError, match="dt must be > 0"):
        F.integrate_gyro(w, -1.0)
    with pytest.raises(ValueError, match=r"q0 must have shape \(4,\)"):
        F.integrate_gyro(w, 0.01, q0=np.ones((2, 4)) / 2)


def test_bad_flatland_input():
    with pytest.raises(ValueError, match=r"omega must have shape \(N,\)"):
        F.flatland_integrate_gyro(np.zeros((3, 3)), 0.01)
    with pytest.raises(ValueError, match="omega must be finite"):
        F.flatland_integrate_gyro([0.0, np.nan], 0.01)
    with pytest.raises(ValueError, match="dt must be > 0"):
        F.flatland_integrate_gyro([0.0, 1.0], 0.0)
    with pytest.raises(ValueError, match=r"accel must have shape \(N, 2\) with N >= 1 samples, "
                                         r"columns \[a_y, a_z\], got shape \(3, 3\)"):
        F.flatland_accel_angle(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="units of g"):
        F.flatland_accel_angle([[1.0, 0.0]])
    with pytest.raises(ValueError, match="same number of samples"):
        F.flatland_complementary_filter([0.0, 0.0], [[G, 0.0]], 0.01)
    with pytest.raises(ValueError, match=r"alpha must be in \[0, 1\]"):
        F.flatland_complementary_filter([0.0], [[G, 0.0]], 0.01, alpha=-0.1)


def test_kernels_run_the_same_as_plain_python():
    # the compiled loops are the Python on the page: same numbers with numba or without
    rec = _wobble(300)
    d = np.full(300, rec.dt)
    q0 = F.accel_tilt(rec.accel[0])
    out_jit, out_py = np.empty((300, 4)), np.empty((300, 4))
    for lo2, hi2 in [(0.0, np.inf), ((0.99 * F.GRAVITY) ** 2, (1.01 * F.GRAVITY) ** 2)]:
        # no gate, and a gate that skips the correction at some of the samples
        F._complementary_kernel(rec.gyro, rec.accel, d, 0.98, q0, lo2, hi2, out_jit)
        F._complementary_kernel.py_func(rec.gyro, rec.accel, d, 0.98, q0, lo2, hi2, out_py)
        np.testing.assert_allclose(out_jit, out_py, atol=1e-13)
    F._integrate_kernel(rec.gyro, d, q0, out_jit)
    F._integrate_kernel.py_func(rec.gyro, d, q0, out_py)
    np.testing.assert_allclose(out_jit, out_py, atol=1e-13)
    q_jit, b_jit = F.robust_complementary_filter(rec.gyro, rec.accel, rec.dt, return_bias=True)
    D = F.ROBUST_DEFAULTS
    params = np.array([D["tau_acc"], D["tau_motion"], D["tau_bias"], D["rest_gyro"],
                       D["rest_acc"], D["rest_time"], 0.5, 0.0, 0.0, 0.0])
    b_py = np.empty((300, 3))
    qi = vrmath.quat_conjugate(vrmath.quat_exp(rec.gyro[0] * rec.dt))
    F._robust_kernel.py_func(rec.gyro, rec.accel, d, q0, qi, params, out_py, b_py)
    np.testing.assert_allclose(q_jit, out_py, atol=1e-13)
    np.testing.assert_allclose(b_jit, b_py, atol=1e-15)
