"""The filters on real recordings: the four shared BROAD trials (6-axis, no magnetometer).

Scored as BROAD prescribes: inclination RMSE over the movement phase, on rows with a
finite optical reference.  The thresholds are set so that the lecture's filter passes and
each classic mistake fails; the mistakes run here too (``lecture_filter(bug=...)``), so
the thresholds are shown to be able to fail.  The robust filter must meet the issue's
targets against the peers measured in the same run (vqf, imufusion); ahrs's Madgwick is
too slow for the test suite and is compared in ``benchmarks/bench_fusion.py``.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from vrmath import datasets, quat_conjugate, quat_exp, quat_multiply
from vrmath import fusion as F

# the peers, run exactly as the benchmark runs them
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_fusion import TRIALS, imufusion_ahrs, vqf_6d  # noqa: E402

#: Inclination RMSE bounds (degrees) for the lecture's filter at its default alpha, per
#: trial.  The plain filter is expected to do badly on fast translations (the issue
#: measured 31-44 degrees); the bound there only separates "bad" from "broken".
PLAIN_BOUND = {TRIALS[0]: 1.0, TRIALS[1]: 3.5, TRIALS[2]: 50.0, TRIALS[3]: 6.0}
ROBUST_BOUND = 2.0  # degrees, every trial


@pytest.fixture(scope="module")
def trials(shared_data):
    return {name: datasets.load_broad_trial(shared_data / "broad" / f"{name}.hdf5")
            for name in TRIALS}


def score(q, rec):
    return math.degrees(F.rmse(F.inclination_error(q, rec.orientation), rec.movement))


# --------------------------------------------------------------------------------------
# an independent, plain-Python lecture filter with switchable classic mistakes
# --------------------------------------------------------------------------------------
def _qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def lecture_filter(gyro, accel, dt, alpha, q0, bug=None):
    """The lecture's filter written out once more, slowly, with one optional mistake.

    ``sign``: tilt axis up x a_w (rotates away from up); ``frame``: accelerometer to
    the world with q* a q; ``gyro_frame``: body rate applied on the left (world frame);
    ``alpha``: correcting by alpha instead of 1 - alpha; ``normalisation``: the tilt
    axis not normalised and the result not renormalised.
    """
    q = tuple(float(c) for c in q0)
    k = alpha if bug == "alpha" else 1.0 - alpha
    out = np.empty((len(gyro), 4))
    for t, ((wx, wy, wz), (ax, ay, az)) in enumerate(zip(gyro.tolist(), accel.tolist())):
        wn = math.sqrt(wx * wx + wy * wy + wz * wz)
        s = math.sin(0.5 * wn * dt) / wn if wn > 0 else 0.5 * dt
        d = (math.cos(0.5 * wn * dt), s * wx, s * wy, s * wz)
        g = _qmul(d, q) if bug == "gyro_frame" else _qmul(q, d)
        gc = (g[0], -g[1], -g[2], -g[3])
        r = _qmul(_qmul(gc, (0.0, ax, ay, az)), g) if bug == "frame" else \
            _qmul(_qmul(g, (0.0, ax, ay, az)), gc)
        nx, nz = -r[3], r[1]                      # a_w x up, up = +Y
        if bug == "sign":
            nx, nz = -nx, -nz
        nn = math.hypot(nx, nz)
        half = 0.5 * k * math.atan2(nn, r[2])
        if bug == "normalisation":
            c = (math.cos(half), math.sin(half) * nx, 0.0, math.sin(half) * nz)
        elif nn > 0:
            c = (math.cos(half), math.sin(half) * nx / nn, 0.0, math.sin(half) * nz / nn)
        else:
            c = (1.0, 0.0, 0.0, 0.0)
        q = _qmul(c, g)
        if bug != "normalisation":
            m = math.sqrt(sum(x * x for x in q))
            q = tuple(x / m for x in q)
        out[t] = q
    return out


def test_vrmath_filter_equals_the_plain_python_lecture_filter(trials):
    rec = trials[TRIALS[0]]
    n = 20000
    # the default start: the pose whose first gyro step lands on the first sample's tilt
    start = quat_multiply(F.accel_tilt(rec.accel[0]), quat_conjugate(quat_exp(rec.gyro[0] * rec.dt)))
    q_ref = lecture_filter(rec.gyro[:n], rec.accel[:n], rec.dt, 0.995, start)
    q = F.complementary_filter(rec.gyro[:n], rec.accel[:n], rec.dt, alpha=0.995)
    np.testing.assert_allclose(q, q_ref, atol=1e-10)


@pytest.mark.parametrize("name", TRIALS)
def test_lecture_filter_meets_its_bounds(trials, name):
    rec = trials[name]
    assert score(F.complementary_filter(rec.gyro, rec.accel, rec.dt), rec) < PLAIN_BOUND[name]


@pytest.mark.parametrize("bug", ["sign", "frame", "gyro_frame", "alpha", "normalisation"])
def test_broken_lecture_filters_fail_the_bounds(trials, bug):
    failed_on = None
    for name in TRIALS:  # stop at the first trial that exposes the mistake
        rec = trials[name]
        with np.errstate(all="ignore"):
            q = lecture_filter(rec.gyro, rec.accel, rec.dt, 0.995, F.accel_tilt(rec.accel[0]), bug)
            q /= np.linalg.norm(q, axis=1, keepdims=True)
        if not np.isfinite(q).all() or score(q, rec) >= PLAIN_BOUND[name]:
            failed_on = name
            break
    assert failed_on is not None, f"the {bug!r} mistake passed every BROAD bound"


def test_robust_filter_has_a_broken_twin_too(trials, shared_data):
    # the robust filter's own pieces matter: no averaging (tau_acc tiny) is the plain
    # filter's failure on fast translations, and a reference left in ENU is 90 deg off
    rec = trials[TRIALS[2]]
    q = F.robust_complementary_filter(rec.gyro, rec.accel, rec.dt, tau_acc=0.05)
    assert score(q, rec) > ROBUST_BOUND
    q = F.robust_complementary_filter(rec.gyro, rec.accel, rec.dt)
    with h5py.File(shared_data / "broad" / f"{TRIALS[2]}.hdf5") as f:
        raw_enu = f["opt_quat"][()]                   # the reference not converted to Y-up
    assert math.degrees(F.rmse(F.inclination_error(q, raw_enu), rec.movement)) > 45


# --------------------------------------------------------------------------------------
# the robust filter against the targets and the peers of the same run
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", TRIALS)
def test_robust_filter_meets_the_targets(trials, name):
    rec = trials[name]
    mine = score(F.robust_complementary_filter(rec.gyro, rec.accel, rec.dt), rec)
    vqf6d = score(vqf_6d(rec), rec)
    imuf = score(imufusion_ahrs(rec), rec)
    plain = score(F.complementary_filter(rec.gyro, rec.accel, rec.dt), rec)
    assert mine < ROBUST_BOUND
    assert mine < 1.5 * vqf6d, f"robust {mine:.3f} deg vs VQF 6D {vqf6d:.3f} deg"
    assert mine < imuf, f"robust {mine:.3f} deg vs imufusion {imuf:.3f} deg"
    assert mine < plain
