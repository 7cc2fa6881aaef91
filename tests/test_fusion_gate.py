"""The pieces ps4 practises beyond the lecture's filter, checked against oracles:
``alpha_from_tau`` (closed form, and the decay it promises), ``estimate_gyro_bias``
(a plain mean written out), and the accelerometer gate of ``complementary_filter``
(a sample-by-sample scipy filter), plus what the gate and the bias correction do on
BROAD's fast-translation trial.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from vrmath import datasets, from_scipy, quat_angle_between, to_scipy
from vrmath import fusion as F

G = F.GRAVITY


# --- alpha_from_tau ----------------------------------------------------------------------

@given(st.floats(0.0, 1e3), st.floats(1e-5, 1.0))
def test_alpha_from_tau_inverts_the_time_constant(tau, dt):
    alpha = F.alpha_from_tau(tau, dt)
    assert isinstance(alpha, float) and 0.0 <= alpha < 1.0
    assert math.isclose(alpha * (tau + dt), tau, rel_tol=1e-12, abs_tol=1e-300)


def test_alpha_from_tau_decays_like_exp_minus_t_over_tau():
    """The promise behind tau: alpha^(t / dt) ~ exp(-t / tau) when dt << tau."""
    dt, tau = 1e-4, 0.5
    alpha = F.alpha_from_tau(tau, dt)
    for t in (0.1, 0.5, 2.0):
        assert math.isclose(alpha ** (t / dt), math.exp(-t / tau), rel_tol=1e-3)


def test_alpha_from_tau_broadcasts_and_refuses_bad_input():
    got = F.alpha_from_tau([[1.0], [2.0]], [0.01, 0.02, 0.04])
    assert got.shape == (2, 3) and np.isclose(got[1, 2], 2.0 / 2.04)
    assert F.alpha_from_tau(0.0, 0.01) == 0.0
    for tau, dt, match in [(-1.0, 0.01, "tau"), (1.0, 0.0, "dt"), ([1.0, -2.0], 0.01, "tau"),
                           ([1.0, 2.0], [0.1, 0.2, 0.3], "broadcast")]:
        with pytest.raises(ValueError, match=match):
            F.alpha_from_tau(tau, dt)


# --- estimate_gyro_bias --------------------------------------------------------------------

def _mean_of_first(gyro, n):
    total = [0.0, 0.0, 0.0]
    for row in gyro[:n]:
        total = [s + float(v) for s, v in zip(total, row)]
    return np.array(total) / n


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 400), st.integers(0, 300), st.sampled_from([0.01, 7 / 2000, 0.005]),
       st.integers(0, 10_000))
def test_estimate_gyro_bias_is_the_mean_of_the_rest(n_rest, n_moving, dt, seed):
    r = np.random.default_rng(seed)
    gyro = np.r_[r.normal(0.0, 0.01, (n_rest, 3)) + r.normal(0, 0.01, 3),
                 r.normal(0.0, 2.0, (n_moving, 3))]
    got = F.estimate_gyro_bias(gyro, dt, n_rest * dt)
    assert np.allclose(got, _mean_of_first(gyro, n_rest), rtol=0, atol=1e-13)


def test_estimate_gyro_bias_refuses_what_it_cannot_measure():
    gyro = np.zeros((100, 3))
    for args, match in [((np.zeros((5, 2)), 0.01, 0.02), "shape"), ((gyro, 0.0, 0.5), "dt"),
                        ((gyro, 0.01, 0.0), "rest_seconds"), ((gyro, 0.01, 0.001), "samples"),
                        ((gyro, 0.01, 2.0), "samples")]:
        with pytest.raises(ValueError, match=match):
            F.estimate_gyro_bias(*args)


# --- the gate ------------------------------------------------------------------------------

def gated_oracle(gyro, accel, dt, alpha, q0, gate):
    """The gated filter one sample at a time with scipy rotations (scalar-last inside)."""
    rot, out = to_scipy(q0), []
    for w, a in zip(gyro, accel):
        rot = rot * Rotation.from_rotvec(w * dt)
        if gate is None or abs(np.linalg.norm(a) - G) <= gate * G:
            aw = rot.apply(a)
            n = np.cross(aw, [0.0, 1.0, 0.0])
            phi = math.atan2(np.linalg.norm(n), aw[1])
            rot = Rotation.from_rotvec((1 - alpha) * phi * n / np.linalg.norm(n)) * rot
        out.append(from_scipy(rot))
    return np.array(out)


@settings(max_examples=20, deadline=None)
@given(st.sampled_from([None, 0.0, 0.02, 0.1, 0.3, 2.0]), st.floats(0.0, 1.0), st.integers(0, 10_000))
def test_gate_matches_the_scipy_oracle(gate, alpha, seed):
    r = np.random.default_rng(seed)
    gyro = r.normal(0.0, 1.5, (150, 3))
    accel = (r.normal(0.0, 1.0, (150, 3)) + [0.0, G, 0.0]) * r.uniform(0.5, 1.5, (150, 1))
    q0 = from_scipy(Rotation.random(random_state=seed))
    got = F.complementary_filter(gyro, accel, 0.01, alpha, q0=q0, gate=gate)
    assert np.all(quat_angle_between(got, gated_oracle(gyro, accel, 0.01, alpha, q0, gate)) < 1e-9)


def test_gate_is_a_fraction_of_g_on_both_sides():
    """|a| = 1.05 g passes gate 0.1; 1.5 g and 0.5 g do not (the gyro step alone); a tilted
    device at rest (|a| = g) is corrected; q0=None still starts from the tilt."""
    up = np.array([0.0, math.cos(0.5), -math.sin(0.5)])
    level = [1.0, 0.0, 0.0, 0.0]
    truth = F.accel_tilt(up)
    for scale in (1.0, 1.05):
        q = F.complementary_filter(np.zeros((10, 3)), np.tile(scale * G * up, (10, 1)), 0.01,
                                   0.9, q0=level, gate=0.1)
        assert np.allclose(F.inclination_error(q, truth), 0.5 * 0.9 ** np.arange(1, 11))
    rates = np.tile([0.8, 0.0, 0.0], (10, 1))
    pushed = np.tile(G * up, (10, 1)) * np.tile([[1.5], [0.5]], (5, 1))
    q = F.complementary_filter(rates, pushed, 0.01, 0.9, q0=level, gate=0.1)
    assert np.all(quat_angle_between(q, F.integrate_gyro(rates, 0.01, level)) < 1e-12)
    q = F.complementary_filter(np.ones((3, 3)), np.tile(1.5 * G * up, (3, 1)), 0.01, gate=0.1)
    assert quat_angle_between(q[0], truth) < 1e-12
    with pytest.raises(ValueError, match="gate"):
        F.complementary_filter(rates, pushed, 0.01, gate=-0.1)
    with pytest.raises(TypeError, match="gate"):
        F.complementary_filter(rates, pushed, 0.01, gate="0.1")


# --- on BROAD's fast translations ----------------------------------------------------------

def _window(rec, n=6000, rest=3.0):
    start = int(np.argmax(rec.movement)) - int(round(rest * rec.sampling_rate))
    return slice(start, start + n)


@pytest.fixture(scope="module")
def translation(shared_data):
    rec = datasets.load_broad_trial(shared_data / "broad" / "16_undisturbed_fast_translation_B.hdf5")
    w = _window(rec)
    return rec.gyro[w], rec.accel[w], rec.dt, rec.orientation[w], rec.movement[w]


def _deg(q, truth, moving):
    return math.degrees(F.rmse(F.inclination_error(q, truth), moving))


def test_calibrated_gated_filter_beats_the_plain_one_on_fast_translations(translation):
    """ps4 section 8's figures: plain 42 deg (tau 0.7 s), the reference 1.70 deg (tau 6 s,
    gate 0.02, bias from the first 2 s); the plain filter never gets below the gyro alone
    (4.6 deg), so not to 3 of 4 points; at tau 12 s each remedy alone is not enough."""
    gyro, accel, dt, truth, moving = translation
    bias = F.estimate_gyro_bias(gyro, dt, 2.0)
    assert not moving[: int(3.0 / dt) - 1].any()          # the window starts at rest
    rest = np.linalg.norm(gyro[: int(2.0 / dt)] - bias, axis=1)
    assert rest.max() < 0.035                             # still: below 2 deg/s throughout
    plain = _deg(F.complementary_filter(gyro, accel, dt, F.alpha_from_tau(0.7, dt)), truth, moving)
    ref = _deg(F.complementary_filter(gyro - bias, accel, dt, F.alpha_from_tau(6.0, dt), gate=0.02),
               truth, moving)
    assert round(plain) == 42 and round(ref, 2) == 1.70
    def plain_at(tau, b=0.0, gate=None):
        return _deg(F.complementary_filter(gyro - b, accel, dt, F.alpha_from_tau(tau, dt), gate=gate),
                    truth, moving)
    gyro_only = _deg(F.integrate_gyro(gyro, dt, F.accel_tilt(accel[0])), truth, moving)
    plains = [plain_at(t) for t in (0.35, 0.7, 1.4, 3.0, 6.0, 12.0, 24.0, 100.0, 1e4)]
    assert round(plains[5], 1) == 9.6 and min(plains) > gyro_only > 2.5 * 1.70   # never below
    assert round(plain_at(12.0, gate=0.02), 1) == 4.8 and round(plain_at(12.0, bias), 1) == 7.0
    assert plain_at(12.0, gate=0.02) > 2.5 * 1.70 and plain_at(12.0, bias) > 2.5 * 1.70
    gyro_calibrated = _deg(F.integrate_gyro(gyro - bias, dt, F.accel_tilt(accel[0])), truth, moving)
    assert round(gyro_only, 1) == 4.6 and round(gyro_calibrated, 1) == 1.2
    far = np.abs(np.linalg.norm(accel, axis=1) - G)[moving]
    assert np.median(far) > 5.0                           # "half of the samples: > 5 m/s^2 off g"


def test_over_the_whole_trial_the_gate_does_not_rescue_the_gyro(shared_data):
    """ps4's answer after section 8 and lecture 05: over the whole of trial 16 (from 3 s
    before the movement) the bias-corrected gyro reaches 4.2 deg, the gated filter 5.1 deg
    (tau 12 s, gate 0.02), the robust filter 0.77 deg and the plain one about 39 deg."""
    rec = datasets.load_broad_trial(shared_data / "broad" / "16_undisturbed_fast_translation_B.hdf5")
    start = int(np.argmax(rec.movement)) - int(round(3.0 * rec.sampling_rate))
    gyro, accel, dt = rec.gyro[start:], rec.accel[start:], rec.dt
    truth, moving = rec.orientation[start:], rec.movement[start:]
    assert round(moving.sum() * dt) == 112
    bias = F.estimate_gyro_bias(gyro, dt, 2.0)
    gyro_only = _deg(F.integrate_gyro(gyro - bias, dt, F.accel_tilt(accel[0])), truth, moving)
    gated = _deg(F.complementary_filter(gyro - bias, accel, dt, F.alpha_from_tau(12.0, dt),
                                        gate=0.02), truth, moving)
    robust = _deg(F.robust_complementary_filter(gyro, accel, dt), truth, moving)
    plain = _deg(F.complementary_filter(gyro, accel, dt, F.alpha_from_tau(0.7, dt)), truth, moving)
    assert (round(gyro_only, 1), round(gated, 1), round(robust, 2), round(plain)) == (4.2, 5.1, 0.77, 39)


def test_05_the_robust_filter_on_the_ps4_window(translation):
    """Lecture 05's step-by-step slide: on ps4's 21 s window of trial 16 the robust
    filter reaches 1.1 deg, against 42 (plain) and 1.7 (bias and gate)."""
    gyro, accel, dt, truth, moving = translation
    assert round(_deg(F.robust_complementary_filter(gyro, accel, dt), truth, moving), 1) == 1.1
    D = F.ROBUST_DEFAULTS                                  # the constants the lecture names
    assert (D["tau_acc"], D["tau_motion"], D["tau_bias"], D["rest_gyro"], D["rest_acc"],
            D["rest_time"]) == (5.0, 50.0, 2.0, 0.035, 0.5, 1.5)
