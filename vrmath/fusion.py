"""IMU sensor fusion: orientation of a head-mounted device from a gyro and an accelerometer.

The lecture's story, one function per step:

1. **Flatland** (one rotation axis, angles instead of quaternions):
   :func:`flatland_integrate_gyro`, :func:`flatland_accel_angle`,
   :func:`flatland_complementary_filter`.
2. **Gyro only** in 3-D: :func:`integrate_gyro`, ``q_t = q_{t-1} q(|w| dt, w / |w|)``.
   Smooth and fast, but every bias and noise sample is integrated for ever: it drifts.
3. **Accelerometer only**: :func:`accel_tilt`.  At rest the accelerometer measures the
   *specific force*, ``+g`` pointing **up**, so it tells which way is up in the body
   frame (pitch and roll).  It is noisy, is fooled by every linear acceleration, and says
   nothing about the heading (yaw).
4. **Complementary filter**: :func:`complementary_filter` takes the gyro for the fast
   part and nudges the result towards the accelerometer's up by a fraction ``1 - alpha``
   each sample.
5. **Beyond the lecture**: :func:`robust_complementary_filter` survives fast
   translations, taps and gyro bias, which the plain filter does not (see the BROAD
   benchmark in ``benchmarks/bench_fusion.py``).

How good an estimate is: :func:`inclination_error`, :func:`heading_error`,
:func:`orientation_error` and :func:`rmse`.  A 6-axis filter cannot know which way the
reference's world faces, so its heading is off by an unknown constant: the heading and
total errors first remove it (:func:`heading_offset`, the circular mean over the valid
rows of the heading part of ``q_ref q_est*``; :func:`align_heading` applies it).  The
inclination error needs no alignment, since a turn of the world about the vertical
does not change where up is.  Synthetic recordings with a known truth:
:func:`simulate_imu`.

Conventions (as everywhere in vrmath): quaternions ``[w, x, y, z]``, Hamilton product,
an orientation maps **body (sensor) coordinates to world coordinates**, the world is
right-handed with **+Y up**; gyro rates are body-frame rad/s, accelerations m/s^2.

The per-sample loops are kernels (:func:`vrmath._kernels.kernel`, compiled by numba on
first use) written with the formulas of :mod:`vrmath._kernels` (the gyro step, the
product, the rotation of a vector, the tilt correction), one line per step below; the
public functions check their input with numpy and then call them.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._kernels import (conj, gyro_step, kernel, low_pass, normalize4, put3, put4, qmul, qrot,
                       row3, tilt_correction)
from ._validate import as_float_array, as_real, check_finite, check_same, check_shape, check_unit
from .frames import WORLD_UP
from .quaternion import (
    quat_conjugate,
    quat_exp,
    quat_from_axis_angle,
    quat_log,
    quat_multiply,
    quat_normalize,
    quat_rotate,
)

__all__ = [
    "GRAVITY",
    "ROBUST_DEFAULTS",
    "ImuRecording",
    "integrate_gyro",
    "accel_tilt",
    "complementary_filter",
    "alpha_from_tau",
    "estimate_gyro_bias",
    "robust_complementary_filter",
    "flatland_integrate_gyro",
    "flatland_accel_angle",
    "flatland_complementary_filter",
    "inclination_error",
    "heading_error",
    "orientation_error",
    "heading_offset",
    "align_heading",
    "rmse",
    "simulate_imu",
]

FloatArray = NDArray[np.float64]

#: Standard gravity in m/s^2, the magnitude an accelerometer at rest measures.
GRAVITY = 9.80665


class ImuRecording(NamedTuple):
    """A 6-axis IMU recording with its reference orientation.

    Returned by :func:`simulate_imu` and :func:`vrmath.datasets.load_broad_trial`, and
    unpackable like a tuple: ``gyro, accel, rate, q_ref, movement = rec``.

    Attributes
    ----------
    gyro : ndarray, shape (N, 3)
        Body-frame angular rates, rad/s.
    accel : ndarray, shape (N, 3)
        Body-frame specific force, m/s^2 (``+g`` up at rest).
    sampling_rate : float
        Samples per second (Hz); ``dt = 1 / sampling_rate``.
    orientation : ndarray, shape (N, 4)
        Reference orientation body -> Y-up world; NaN rows where it is unknown.
    movement : ndarray of bool, shape (N,)
        Rows to score (for BROAD: the movement phase).
    """

    gyro: FloatArray
    accel: FloatArray
    sampling_rate: float
    orientation: FloatArray
    movement: NDArray[np.bool_]

    @property
    def dt(self) -> float:
        """Sample period in seconds."""
        return 1.0 / self.sampling_rate


# --------------------------------------------------------------------------------------
# input checks
# --------------------------------------------------------------------------------------
def _samples(x: ArrayLike, name: str) -> FloatArray:
    a = as_float_array(x, name, ("N", 3), at_least={"N": 1}, why=" samples")
    check_finite(a, name)
    return np.ascontiguousarray(a)


def _dt(dt: ArrayLike, n: int) -> FloatArray:
    d = as_float_array(dt, "dt", [(), (n,)], why=" (one period per sample)")
    if d.ndim == 0:
        d = np.full(n, float(d))
    check_finite(d, "dt")
    if np.any(d <= 0.0):
        i = int(np.argmax(d <= 0.0))
        raise ValueError(
            f"dt must be > 0 seconds (the time between samples), but dt[{i}] = {d[i]}"
            if d.size > 1 and np.ptp(d) > 0 else
            f"dt must be > 0 seconds (the time between samples), got {d[i]}"
        )
    return np.ascontiguousarray(d)


def _check_accel_units(a: FloatArray, gravity: float) -> None:
    """Catch accelerations in g (or in mg) before they silently ruin the estimate.

    A typical recording spends most of its time near ``|a| = g``; the median over (a
    subsample of) the rows is a cheap and robust summary of that.
    """
    step = max(1, a.shape[0] // 4096)
    m = float(np.median(np.sqrt(np.einsum("ij,ij->i", a[::step], a[::step]))))
    if 0.3 * gravity <= m <= 3.0 * gravity:
        return
    if 0.3 <= m <= 3.0:
        raise ValueError(
            f"accel looks like it is in units of g (median |accel| = {m:.3g}); the filters "
            f"expect m/s^2, where an IMU at rest measures |accel| = {gravity:g}: multiply "
            f"accel by {GRAVITY}"
        )
    raise ValueError(
        f"accel must be in m/s^2 with |accel| near g = {gravity:g} most of the time, but the "
        f"median |accel| is {m:.4g}; check the units (mg? g?) and that this is the "
        "accelerometer"
    )


def _imu(gyro: ArrayLike, accel: ArrayLike, dt: ArrayLike, gravity: float = GRAVITY):
    g = _samples(gyro, "gyro")
    a = _samples(accel, "accel")
    check_same(g, a, "gyro", "accel", axis=0, what="number of samples")
    _check_accel_units(a, gravity)
    return g, a, _dt(dt, g.shape[0])


def _alpha(alpha: float) -> float:
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float, np.floating, np.integer)):
        raise TypeError(f"alpha must be a number in [0, 1], got {type(alpha).__name__}")
    if not 0.0 <= float(alpha) <= 1.0:
        raise ValueError(
            f"alpha must be in [0, 1] (the weight of the gyro; 1 - alpha is the accelerometer's "
            f"share per sample), got {alpha}"
        )
    return float(alpha)


def _positive(x: float, name: str, what: str, allow_inf: bool = False) -> float:
    return as_real(x, name, what=f" ({what})", positive=True, allow_inf=allow_inf)


def _q0(q0: ArrayLike | None, accel: FloatArray | None) -> FloatArray:
    if q0 is None:
        if accel is None:
            return np.array([1.0, 0.0, 0.0, 0.0])
        return accel_tilt(accel[0])
    q = as_float_array(q0, "q0", (4,))
    check_finite(q, "q0")
    check_unit(q, "q0")
    return q / np.linalg.norm(q)


# --------------------------------------------------------------------------------------
# kernels: the formulas of vrmath._kernels, one sample after the other
# --------------------------------------------------------------------------------------
@kernel
def _integrate_kernel(gyro, dt, q0, out):  # pragma: no cover - compiled
    """``q_n = q_{n-1} q(|w_n| dt_n, w_n / |w_n|)``, renormalised every step."""
    q = (q0[0], q0[1], q0[2], q0[3])
    for n in range(gyro.shape[0]):
        # q <- q d: the body-frame rate acts on the right
        q = normalize4(qmul(q, gyro_step(row3(gyro, n), dt[n])))
        put4(out, n, q)


@kernel
def _complementary_kernel(gyro, accel, dt, alpha, q0, lo2, hi2, out):  # pragma: no cover
    """The lecture's quaternion complementary filter, one sample at a time; samples with
    ``|a|^2`` outside ``[lo2, hi2]`` (the gate) get the gyro step only."""
    q = (q0[0], q0[1], q0[2], q0[3])
    for n in range(gyro.shape[0]):
        # 1. gyro step: q_gyro = q_prev q(|w| dt, w / |w|)
        q = qmul(q, gyro_step(row3(gyro, n), dt[n]))
        a = row3(accel, n)
        a2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
        if not lo2 <= a2 <= hi2:
            # |a| far from g: the head accelerates, the force is no measure of up
            q = normalize4(q)
            put4(out, n, q)
            continue
        # 2. the accelerometer in the world frame: a_w = q_gyro a q_gyro*
        a_world = qrot(q, a, 1.0)
        # 3-4. turn the fraction 1 - alpha of the way from a_w to up: q = q_c q_gyro
        c, _ = tilt_correction(a_world, 1.0 - alpha)
        q = normalize4(qmul(c, q))
        put4(out, n, q)


@kernel
def _robust_kernel(gyro, accel, dt, q0, qi0, params, out, bias_out):  # pragma: no cover
    """The robust filter: see :func:`robust_complementary_filter` for the design."""
    tau_acc, tau_motion, tau_bias = params[0], params[1], params[2]
    rest_gyro, rest_acc, rest_time, tau_rest = params[3], params[4], params[5], params[6]
    bias = (params[7], params[8], params[9])
    # q = q_e q_i: q_i body -> "inertial" (bias-corrected gyro only, never corrected),
    # q_e inertial -> world (tilt corrections only)
    qi = (qi0[0], qi0[1], qi0[2], qi0[3])
    qe = (q0[0], q0[1], q0[2], q0[3])
    # low-passed specific force in the inertial frame, two stages (start: first sample)
    low = mid = row3(accel, 0)
    # rest detector: low-passed raw gyro and accel, and how long both have been steady
    rest_g, rest_a = row3(gyro, 0), row3(accel, 0)
    steady = 0.0
    for n in range(gyro.shape[0]):
        h = dt[n]
        w, a = row3(gyro, n), row3(accel, n)
        # --- rest detection and gyro bias -------------------------------------------
        kr = 1.0 - math.exp(-h / tau_rest)
        rest_g, rest_a = low_pass(rest_g, w, kr), low_pass(rest_a, a, kr)
        dg = (w[0] - rest_g[0], w[1] - rest_g[1], w[2] - rest_g[2])
        da = (a[0] - rest_a[0], a[1] - rest_a[1], a[2] - rest_a[2])
        quiet = (dg[0] * dg[0] + dg[1] * dg[1] + dg[2] * dg[2] < rest_gyro * rest_gyro
                 and da[0] * da[0] + da[1] * da[1] + da[2] * da[2] < rest_acc * rest_acc
                 and rest_g[0] * rest_g[0] + rest_g[1] * rest_g[1] + rest_g[2] * rest_g[2]
                 < 4.0 * rest_gyro * rest_gyro)
        steady = steady + h if quiet else 0.0
        if steady >= rest_time:
            # at rest the true rate is zero: what the gyro reads is its bias
            bias = low_pass(bias, rest_g, 1.0 - math.exp(-h / tau_bias))
        # --- gyro step on q_i ---------------------------------------------------------
        w = (w[0] - bias[0], w[1] - bias[1], w[2] - bias[2])
        qi = normalize4(qmul(qi, gyro_step(w, h)))
        # --- accelerometer in the inertial frame, averaged ------------------------------
        # two first-order stages of tau_acc / 2 in a row: linear acceleration at
        # frequency f is damped like 1 / (2 pi f tau)^2 instead of 1 / (2 pi f tau)
        ka = 1.0 - math.exp(-2.0 * h / tau_acc)
        mid = low_pass(mid, qrot(qi, a, 1.0), ka)
        low = low_pass(low, mid, ka)
        # --- tilt correction of q_e: turn the low-passed force onto world up, in full ---
        c, err = tilt_correction(qrot(qe, low, 1.0), 1.0)
        qe = normalize4(qmul(c, qe))
        # --- bias in motion: a steady correction means q_i drifts, i.e. a bias is left.
        # The correction's rotation vector (world) in body coordinates, q* v q with
        # q = q_e q_i, fed back slowly (an integral term, as in Mahony's filter)
        if tau_motion < 1e300:
            e = qrot(conj(qmul(qe, qi)), err, 1.0)
            bias = (bias[0] - e[0] / tau_motion, bias[1] - e[1] / tau_motion,
                    bias[2] - e[2] / tau_motion)
        # --- output q = q_e q_i ---------------------------------------------------------
        put4(out, n, qmul(qe, qi))
        put3(bias_out, n, bias)


# --------------------------------------------------------------------------------------
# flatland: one axis, angles
# --------------------------------------------------------------------------------------
def _flat(x: ArrayLike, name: str) -> FloatArray:
    a = as_float_array(x, name, ("N",), at_least={"N": 1}, why=" samples")
    check_finite(a, name)
    return a


def _flat_accel(accel: ArrayLike) -> FloatArray:
    a = as_float_array(accel, "accel", ("N", 2), at_least={"N": 1},
                       why=" samples, columns [a_y, a_z]")
    check_finite(a, "accel")
    _check_accel_units(np.column_stack([np.zeros(len(a)), a]), GRAVITY)
    return a


def flatland_integrate_gyro(omega: ArrayLike, dt: ArrayLike, theta0: float = 0.0) -> FloatArray:
    """Flatland gyro integration: ``theta_t = theta_{t-1} + omega_t dt``.

    Flatland is the course's y-z plane: the device only pitches, about the x axis, and
    ``theta`` is its pitch (positive: the nose, body ``-Z``, goes up).  The gyro measures
    the pitch rate ``omega``.  Integration is exact for a constant rate but adds up
    every error of the rate: a bias ``b`` becomes a drift ``b t``.

    Parameters
    ----------
    omega : array_like, shape (N,)
        Pitch rate, rad/s.
    dt : float or array_like, shape (N,)
        Sample period(s), seconds, > 0.
    theta0 : float
        Pitch before the first sample, radians.

    Returns
    -------
    ndarray, shape (N,)
        Pitch after each sample, radians (not wrapped).

    Examples
    --------
    >>> flatland_integrate_gyro([0.1, 0.1, 0.1], 0.5)
    array([0.05, 0.1 , 0.15])
    """
    w = _flat(omega, "omega")
    d = _dt(dt, w.shape[0])
    return float(theta0) + np.cumsum(w * d)


def flatland_accel_angle(accel: ArrayLike) -> FloatArray:
    """Flatland accelerometer-only pitch: ``theta = atan2(-a_z, a_y)``.

    A device pitched by ``theta`` about x and at rest measures the specific force
    ``g [cos theta, -sin theta]`` in its body ``(y, z)`` axes: world up seen from the
    tilted body.  Exact at rest; any linear acceleration tilts the answer.

    Parameters
    ----------
    accel : array_like, shape (N, 2)
        Body-frame specific force, columns ``[a_y, a_z]``, m/s^2.

    Returns
    -------
    ndarray, shape (N,)
        Pitch in ``(-pi, pi]``, radians.

    Examples
    --------
    >>> g = 9.81
    >>> flatland_accel_angle([[g, 0.0], [0.0, -g]]).round(6)    # level; nose straight up
    array([0.      , 1.570796])
    """
    a = _flat_accel(accel)
    return np.arctan2(-a[:, 1], a[:, 0])


def flatland_complementary_filter(omega: ArrayLike, accel: ArrayLike, dt: ArrayLike,
                                  alpha: float = 0.995,
                                  theta0: float | None = None) -> FloatArray:
    """Flatland complementary filter: ``theta_t = alpha (theta_{t-1} + omega dt) + (1 - alpha) theta_acc``.

    The gyro is trusted for fast changes, the accelerometer for the long-term mean:
    with a per-sample weight ``alpha`` close to 1, an error decays by the factor
    ``alpha`` each sample, i.e. with the time constant ``tau = dt alpha / (1 - alpha)``
    (0.7 s for ``alpha = 0.995`` at 285.7 Hz).  ``alpha = 1`` is
    :func:`flatland_integrate_gyro`, ``alpha = 0`` is :func:`flatland_accel_angle`.
    The 3-D :func:`complementary_filter` restricted to rotations about x is exactly
    this filter.

    Parameters
    ----------
    omega : array_like, shape (N,)
        Pitch rate, rad/s.
    accel : array_like, shape (N, 2)
        Specific force ``[a_y, a_z]`` in the body frame, m/s^2.
    dt : float or array_like, shape (N,)
        Sample period(s), seconds.
    alpha : float in [0, 1]
        The gyro's weight per sample.
    theta0 : float, optional
        Pitch before the first sample.  Default: the one that makes the first output
        the accelerometer's angle of the first sample.

    Returns
    -------
    ndarray, shape (N,)
        Pitch after each sample, radians.

    Examples
    --------
    >>> g = 9.81
    >>> th = flatland_complementary_filter([0.0] * 3, [[0.0, -g]] * 3, 0.01, alpha=0.5,
    ...                                    theta0=0.0)
    >>> (th / (np.pi / 2)).round(3)          # the error halves every sample
    array([0.5  , 0.75 , 0.875])
    """
    w = _flat(omega, "omega")
    a = _flat_accel(accel)
    check_same(w, a, "omega", "accel", axis=0, what="number of samples")
    d = _dt(dt, w.shape[0])
    al = _alpha(alpha)
    th_acc = np.arctan2(-a[:, 1], a[:, 0])
    # default start: the first output is the accelerometer's angle (as in the 3-D filter)
    th = th_acc[0] - w[0] * d[0] if theta0 is None else float(theta0)
    out = np.empty(w.shape[0])
    for t in range(w.shape[0]):  # a short loop for teaching; the 3-D filter is the fast one
        th_gyro = th + w[t] * d[t]
        # the angle difference wrapped to (-pi, pi]: the correction goes the short way round
        err = math.remainder(th_acc[t] - th_gyro, 2.0 * math.pi)
        th = th_gyro + (1.0 - al) * err
        out[t] = th
    return out


# --------------------------------------------------------------------------------------
# 3-D: gyro only, accelerometer only, complementary
# --------------------------------------------------------------------------------------
def integrate_gyro(gyro: ArrayLike, dt: ArrayLike, q0: ArrayLike | None = None) -> FloatArray:
    """Orientation from body angular rates alone: ``q_t = q_{t-1} q(|w_t| dt, w_t / |w_t|)``.

    Over one sample the rate ``w_t`` (body frame) is taken as constant, so the body
    turns by the angle ``|w_t| dt`` about the body axis ``w_t / |w_t|``; that step
    rotation acts on the right of the orientation because it is expressed in the body
    frame.  Exact for a constant rate within a step; each result is renormalised so that
    rounding cannot accumulate into a non-unit quaternion.

    Parameters
    ----------
    gyro : array_like, shape (N, 3)
        Body-frame angular rates, rad/s.
    dt : float or array_like, shape (N,)
        Sample period(s), seconds, > 0.
    q0 : array_like, shape (4,), optional
        Orientation (body -> world) before the first sample; default identity.

    Returns
    -------
    ndarray, shape (N, 4)
        Orientation after each sample, body -> world.

    Examples
    --------
    >>> q = integrate_gyro(np.tile([0.0, np.pi / 2, 0.0], (100, 1)), 0.01)
    >>> q[-1].round(6)                              # 1 s at 90 deg/s about Y
    array([0.707107, 0.      , 0.707107, 0.      ])
    """
    g = _samples(gyro, "gyro")
    d = _dt(dt, g.shape[0])
    out = np.empty((g.shape[0], 4))
    _integrate_kernel(g, d, _q0(q0, None), out)
    return out


def accel_tilt(accel: ArrayLike) -> FloatArray:
    """Orientation from the accelerometer alone: the tilt (pitch and roll), no heading.

    At rest the accelerometer measures world up in body coordinates, ``a = g q* up q``.
    Many orientations agree with one ``a``: any of them turned about the world vertical
    (a different heading) measures the same.  This function returns the one reached from
    the identity by the shortest rotation, ``q = q(angle(a, up), a x up)`` (the "swing"
    that tips ``a`` onto up, with no turn about the vertical). The heading is therefore
    *not measured* but arbitrary; only the inclination can be trusted, and only while the
    device does not accelerate.

    Parameters
    ----------
    accel : array_like, shape (..., 3)
        Body-frame specific force, non-zero (any units: only the direction is used).

    Returns
    -------
    ndarray, shape (..., 4)
        Orientations body -> world (Y up).  Upside down (``a`` along ``-up``) the axis is
        undefined and a half turn about body x is returned.

    Examples
    --------
    >>> q = accel_tilt([0.0, 9.81, 0.0])                 # level: no rotation
    >>> q.round(6)
    array([1., 0., 0., 0.])
    >>> a = [0.0, 9.81 * np.cos(0.3), -9.81 * np.sin(0.3)]   # pitched up by 0.3 rad
    >>> np.round(quat_rotate(accel_tilt(a), a) / 9.81, 6)  # measured up -> world up
    array([0., 1., 0.])
    """
    a = as_float_array(accel, "accel", shape=(..., 3))
    check_finite(a, "accel")
    norm = np.linalg.norm(a, axis=-1)
    if np.any(norm == 0.0):
        raise ValueError(
            "accel must be non-zero: a zero specific force (free fall) has no up direction, "
            f"got a zero row in accel of shape {a.shape}"
        )
    u = a / norm[..., None]
    n = np.cross(u, WORLD_UP)
    s = np.linalg.norm(n, axis=-1)
    phi = np.arctan2(s, u[..., 1])
    flip = s < 1e-15
    axis = np.where(flip[..., None], [1.0, 0.0, 0.0], n)
    return quat_from_axis_angle(axis, np.where(flip, np.where(u[..., 1] > 0, 0.0, np.pi), phi))


def complementary_filter(gyro: ArrayLike, accel: ArrayLike, dt: ArrayLike, alpha: float = 0.995,
                         q0: ArrayLike | None = None, gate: float | None = None) -> FloatArray:
    """The lecture's quaternion complementary filter (6-axis: gyro + accelerometer).

    For every sample ``t``:

    1. gyro step: ``q_gyro = q_{t-1} q(|w| dt, w / |w|)`` (as :func:`integrate_gyro`);
    2. the measured specific force in world coordinates: ``a_w = q_gyro a q_gyro*``
       (at rest and with a perfect ``q_gyro`` it would point straight up, ``+Y``);
    3. the tilt error: axis ``n = (a_w x up) / |a_w x up|``, a horizontal axis, and angle
       ``phi = angle(a_w, up)``; turning ``a_w`` by ``+phi`` about ``n`` lays it onto up;
    4. correct by the fraction ``1 - alpha`` of that: ``q_t = q((1 - alpha) phi, n) q_gyro``.

    The correction acts on the left (world frame) and about a horizontal axis, so it
    never touches the heading, which the accelerometer cannot see.  ``alpha`` is the
    gyro's weight per sample: a tilt error decays like ``alpha^t``, i.e. with the time
    constant ``tau = dt alpha / (1 - alpha)``; ``alpha = 1`` is gyro only, ``alpha = 0``
    accelerometer only.  Because ``alpha`` is per sample, the same value means a
    different time constant at a different sample rate (the robust filter takes
    ``tau`` instead).

    Where it breaks: any linear acceleration (walking, a fast translation of the head,
    a tap on the headset) tilts ``a_w`` and is taken for a tilt; a gyro bias leaves a
    steady tilt error of about ``bias * tau``.  Two remedies the exercise ps4 practises:
    subtract a bias measured at rest (:func:`estimate_gyro_bias`), and ``gate``: skip
    steps 2-4 (the gyro step alone) at samples where ``| |a| - g | > gate g``, since a
    specific force of another length than ``g`` means the head accelerates.  See also
    :func:`robust_complementary_filter`.

    Parameters
    ----------
    gyro : array_like, shape (N, 3)
        Body-frame angular rates, rad/s.
    accel : array_like, shape (N, 3)
        Body-frame specific force, m/s^2 (``+g`` up at rest; in g it is refused).
    dt : float or array_like, shape (N,)
        Sample period(s), seconds, > 0.
    alpha : float in [0, 1]
        Weight of the gyro per sample.
    q0 : array_like, shape (4,), optional
        Orientation before the first sample.  Default: the one that makes the first
        output :func:`accel_tilt` of the first accelerometer sample (heading zero),
        whatever the gate.
    gate : float >= 0, optional
        The accelerometer gate, a fraction of ``g`` (:data:`GRAVITY`): samples with
        ``| |a| - g | > gate g`` are not corrected.  Default: every sample is.

    Returns
    -------
    ndarray, shape (N, 4)
        Orientation (body -> Y-up world) after each sample.

    Raises
    ------
    ValueError
        For NaN or infinite samples, different numbers of gyro and accel samples,
        ``dt <= 0``, ``alpha`` outside ``[0, 1]``, a negative ``gate``, or accelerations
        that look like they are in g rather than m/s^2.

    Examples
    --------
    A device at rest, pitched up by 0.5 rad, starting from level: the tilt error
    shrinks by ``alpha`` each sample.

    >>> a = np.tile([0.0, 9.81 * np.cos(0.5), -9.81 * np.sin(0.5)], (10, 1))
    >>> q = complementary_filter(np.zeros((10, 3)), a, 0.01, alpha=0.9, q0=[1, 0, 0, 0])
    >>> round(float(inclination_error(q[-1], accel_tilt(a[0]))), 6), round(0.5 * 0.9**10, 6)
    (0.174339, 0.174339)
    """
    g, a, d = _imu(gyro, accel, dt)
    al = _alpha(alpha)
    lo2, hi2 = 0.0, math.inf
    if gate is not None:
        if isinstance(gate, bool) or not isinstance(gate, (int, float, np.floating, np.integer)):
            raise TypeError(f"gate must be None or a number >= 0 (a fraction of g), got "
                            f"{type(gate).__name__}")
        if not gate >= 0.0:
            raise ValueError(f"gate must be >= 0 (a fraction of g: 0.1 lets |a| from 0.9 g to "
                             f"1.1 g through), got {gate}")
        lo2 = (GRAVITY * max(0.0, 1.0 - gate)) ** 2
        hi2 = (GRAVITY * (1.0 + gate)) ** 2
    out = np.empty((g.shape[0], 4))
    start = _q0(q0, a) if q0 is not None else _start(g, a, d)
    _complementary_kernel(g, a, d, al, start, lo2, hi2, out)
    if q0 is None:
        out[0] = accel_tilt(a[0])     # the first output is the tilt, gated or not
    return out


def alpha_from_tau(tau: ArrayLike, dt: ArrayLike) -> FloatArray | float:
    """The complementary filter's ``alpha`` for the time constant ``tau``: ``tau / (tau + dt)``.

    ``alpha`` is the gyro's weight per sample, so a tilt error shrinks by ``alpha`` each
    sample: after ``t`` seconds by ``alpha^(t / dt) ~ exp(-t / tau)``.  The inverse is
    ``tau = alpha dt / (1 - alpha)``.  ``tau = 0`` is the accelerometer alone.

    Parameters
    ----------
    tau : float or array_like
        Time constant(s), seconds, >= 0.
    dt : float or array_like
        Sample period(s), seconds, > 0; broadcasts with ``tau``.

    Returns
    -------
    float or ndarray
        ``alpha`` in ``[0, 1)``, a float for scalar inputs.

    Examples
    --------
    >>> alpha_from_tau(0.49, 0.01)              # the lecture's alpha at 100 Hz
    0.98
    >>> round(alpha_from_tau(0.7, 1 / 285.714), 4)
    0.995
    """
    t = as_float_array(tau, "tau")
    d = as_float_array(dt, "dt")
    check_finite(t, "tau")
    check_finite(d, "dt")
    if np.any(t < 0.0):
        raise ValueError(f"tau must be >= 0 seconds (a time constant), got {t[t < 0.0].flat[0]}")
    if np.any(d <= 0.0):
        raise ValueError(f"dt must be > 0 seconds (the time between samples), got {d[d <= 0.0].flat[0]}")
    try:
        alpha = t / (t + d)
    except ValueError:
        raise ValueError(f"tau and dt must broadcast, got shapes {t.shape} and {d.shape}") from None
    return float(alpha) if alpha.ndim == 0 else alpha


def estimate_gyro_bias(gyro: ArrayLike, dt: float, rest_seconds: float) -> FloatArray:
    """The gyro's bias: its mean over the rest at the start of a recording.

    At rest the true angular rate is zero, so what the gyro reads there is its bias
    (plus noise, which the mean averages away).  The rest segment is the first
    ``n = round(rest_seconds / dt)`` samples; subtract the result from every sample
    (``gyro - bias``) before filtering.

    Parameters
    ----------
    gyro : array_like, shape (N, 3)
        Body-frame angular rates, rad/s, at rest for the first ``rest_seconds``.
    dt : float
        Sample period, seconds, > 0.
    rest_seconds : float
        Length of the rest segment, seconds: at least one sample, at most ``N``.

    Returns
    -------
    ndarray, shape (3,)
        The bias, rad/s.

    Examples
    --------
    >>> gyro = np.r_[np.tile([0.01, 0.0, -0.02], (200, 1)), np.ones((100, 3))]
    >>> estimate_gyro_bias(gyro, 0.01, 2.0)     # 2 s at rest, then motion
    array([ 0.01,  0.  , -0.02])
    """
    g = _samples(gyro, "gyro")
    d = _positive(dt, "dt", "seconds, the time between samples")
    rest = _positive(rest_seconds, "rest_seconds", "seconds")
    n = round(rest / d)
    if not 1 <= n <= g.shape[0]:
        raise ValueError(
            f"rest_seconds = {rest_seconds} s is {n} samples at dt = {dt} s, but the rest "
            f"segment must hold from 1 to {g.shape[0]} samples (the recording's length)")
    return g[:n].mean(axis=0)


def _start(g: FloatArray, a: FloatArray, d: FloatArray) -> FloatArray:
    """The pose before the first sample that makes the first output the accelerometer's tilt.

    ``q_prev = accel_tilt(a_0) q(|w_0| dt_0, w_0)*``: after the first gyro step the
    estimate is exactly :func:`accel_tilt` of the first sample (no correction needed).
    """
    return quat_multiply(accel_tilt(a[0]), quat_conjugate(quat_exp(g[0] * d[0])))


#: Parameters of :func:`robust_complementary_filter`, fixed once for every recording
#: (how ``tau_acc`` and ``tau_motion`` were chosen: see the filter's docstring).
ROBUST_DEFAULTS = dict(tau_acc=5.0, tau_motion=50.0, tau_bias=2.0, rest_gyro=0.035,
                       rest_acc=0.5, rest_time=1.5)


def robust_complementary_filter(gyro: ArrayLike, accel: ArrayLike, dt: ArrayLike, *,
                                tau_acc: float = ROBUST_DEFAULTS["tau_acc"],
                                tau_motion: float = ROBUST_DEFAULTS["tau_motion"],
                                tau_bias: float = ROBUST_DEFAULTS["tau_bias"],
                                rest_gyro: float = ROBUST_DEFAULTS["rest_gyro"],
                                rest_acc: float = ROBUST_DEFAULTS["rest_acc"],
                                rest_time: float = ROBUST_DEFAULTS["rest_time"],
                                gravity: float = GRAVITY,
                                gyro_bias: ArrayLike | None = None,
                                q0: ArrayLike | None = None,
                                return_bias: bool = False):
    """A complementary filter that survives linear acceleration, taps and gyro bias.

    Same inputs and output as :func:`complementary_filter`.  Its parameters are
    physical (seconds, rad/s, m/s^2), so they mean the same at any sample rate, and
    they are fixed once (:data:`ROBUST_DEFAULTS`) for every recording.  How they were
    chosen: the rest thresholds are the usual ones (2 deg/s, 0.5 m/s^2, 1.5 s), not
    tuned.  ``tau_acc`` and ``tau_motion`` are the point of a small grid (``tau_acc``
    2-8 s, ``tau_motion`` 25 s to off and at least ``10 tau_acc``;
    ``benchmarks/bench_fusion.py``'s ``GRID``) with the smallest worst ratio of the
    inclination RMSE to VQF's over the shared BROAD trials.  That this is not tuning to
    those trials is checked by leaving each trial out in turn: the rule applied to the
    other three picks the same ``(5 s, 50 s)`` every time, within 1.25x of VQF on the
    trial left out (``make bench`` prints it).  The reference is never used inside the
    filter.

    Why the plain filter fails on real recordings, and what this one does instead:

    * **Linear acceleration.**  A fast head translation adds tens of m/s^2 to ``a``
      for a fraction of a second; the plain filter, whose time constant is a fraction
      of a second, takes that for a tilt (tens of degrees on BROAD's fast
      translations).  But a head that moves back and forth has a *mean* acceleration of
      zero over a few seconds, while gravity stays.  So this filter averages the
      specific force over about ``tau_acc`` seconds, in a frame that does not turn with
      the body: the **inertial frame** of the gyro-only orientation ``q_i``
      (bias-corrected, never corrected by the accelerometer).  There gravity stands
      still, so a long average costs no lag when the head turns.  The average is two
      first-order low-pass stages of ``tau_acc / 2`` in a row, so that an acceleration
      at frequency ``f`` is damped like ``1 / (pi f tau_acc)^2`` rather than
      ``1 / (2 pi f tau_acc)``: on BROAD's fast translations that is the difference
      between 2 and 0.6 degrees.  (Low-pass filtering in an almost-inertial frame is
      the idea of VQF, Laidig and Seel, Information Fusion 91, 2023.)
    * **Tilt correction.**  The output is ``q = q_e q_i``.  ``q_e`` maps the inertial
      frame to the world and is corrected each sample as in the lecture's filter,
      about the horizontal axis ``n = a_w x up`` by the angle between up and the
      averaged force ``a_w = q_e abar q_e*``, in full (the average already did the
      smoothing).  The heading is never touched.
    * **Why not gate the accelerometer** by ``| |a| - g |``?  It was tried and measured:
      during a translation the samples far from ``g`` are not noise but half of the
      motion, and leaving them out of the average leaves a mean that is no longer
      zero.  On BROAD's fast translations gating made the error 20 to 60 times larger,
      and on the tapping trial it helped by a few hundredths of a degree.  The average
      itself absorbs taps: a tap pushes and pulls within milliseconds.
    * **Gyro bias at rest.**  A bias ``b`` makes ``q_i`` drift by ``b`` rad/s and the
      average then lags by about ``b tau_acc``.  While the device is at rest (for
      ``rest_time`` seconds the gyro stays within ``rest_gyro`` of its 0.5 s average,
      the accelerometer within ``rest_acc`` of its own, and the gyro's average itself
      is below ``2 rest_gyro``) the true rate is zero, so the gyro's average *is* the
      bias: the estimate follows it with the time constant ``tau_bias``.
    * **Gyro bias in motion.**  A bias left over makes the tilt corrections steady
      rather than zero-mean.  Each correction (a rotation vector, in body coordinates)
      is fed back into the bias estimate divided by ``tau_motion``: the integral term
      of a PI controller, as in Mahony's filter.  ``tau_motion`` is kept an order of
      magnitude above ``tau_acc`` so that the loop stays well damped.
      ``tau_motion=inf`` switches it off.

    Parameters
    ----------
    gyro : array_like, shape (N, 3)
        Body-frame angular rates, rad/s.
    accel : array_like, shape (N, 3)
        Body-frame specific force, m/s^2.
    dt : float or array_like, shape (N,)
        Sample period(s), seconds, > 0.
    tau_acc : float
        Averaging time of the specific force in the inertial frame, seconds.
    tau_motion : float
        Time constant of the bias estimate in motion, seconds (``inf``: off).
    tau_bias : float
        Time constant of the bias estimate at rest, seconds.
    rest_gyro : float
        Rest threshold on the gyro's deviation from its short average, rad/s.
    rest_acc : float
        Rest threshold on the accelerometer's deviation from its short average, m/s^2.
    rest_time : float
        How long both must hold before the device counts as at rest, seconds.
    gravity : float
        ``g`` in m/s^2 (used to check the units of ``accel``).
    gyro_bias : array_like, shape (3,), optional
        Initial bias estimate (rad/s); default zero.
    q0 : array_like, shape (4,), optional
        Orientation before the first sample.  Its tilt is replaced by the
        accelerometer's at the first sample; its heading is kept.  Default: the first
        output is :func:`accel_tilt` of the first sample (heading zero).
    return_bias : bool
        Also return the bias estimate after each sample.

    Returns
    -------
    q : ndarray, shape (N, 4)
        Orientation (body -> Y-up world) after each sample.
    bias : ndarray, shape (N, 3)
        Only with ``return_bias``: the gyro bias estimate, rad/s.

    Examples
    --------
    A device at rest whose gyro reads a bias of 0.01 rad/s about x: the bias is found,
    and the tilt stays right.

    >>> n = 3000
    >>> gyro = np.tile([0.01, 0.0, 0.0], (n, 1))
    >>> accel = np.tile([0.0, 9.80665, 0.0], (n, 1))
    >>> q, b = robust_complementary_filter(gyro, accel, 0.01, return_bias=True)
    >>> b[-1].round(4)
    array([0.01, 0.  , 0.  ])
    >>> bool(inclination_error(q[-1], [1, 0, 0, 0]) < 1e-3)
    True
    """
    g, a, d = _imu(gyro, accel, dt, _positive(gravity, "gravity", "m/s^2"))
    bias0 = np.zeros(3) if gyro_bias is None else as_float_array(gyro_bias, "gyro_bias", (3,))
    check_finite(bias0, "gyro_bias")
    params = np.array([
        _positive(tau_acc, "tau_acc", "seconds"),
        _positive(tau_motion, "tau_motion", "seconds", allow_inf=True),
        _positive(tau_bias, "tau_bias", "seconds"),
        _positive(rest_gyro, "rest_gyro", "rad/s"),
        _positive(rest_acc, "rest_acc", "m/s^2"),
        _positive(rest_time, "rest_time", "seconds"),
        0.5,  # time constant of the rest detector's short averages, seconds
        *bias0,
    ])
    if q0 is None:
        # as in complementary_filter: the first output is the first sample's tilt
        qe = accel_tilt(a[0])
        qi = quat_conjugate(quat_exp((g[0] - bias0) * d[0]))
    else:
        qe = _q0(q0, None)
        qi = np.array([1.0, 0.0, 0.0, 0.0])
    out = np.empty((g.shape[0], 4))
    bias = np.empty((g.shape[0], 3))
    _robust_kernel(g, a, d, qe, qi, params, out, bias)
    return (out, bias) if return_bias else out


# --------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------
def _pair(q_est: ArrayLike, q_ref: ArrayLike):
    """Broadcast two quaternion arrays; rows with a NaN in either are "not known"."""
    a = as_float_array(q_est, "q_est", shape=(..., 4))
    b = as_float_array(q_ref, "q_ref", shape=(..., 4))
    try:
        a, b = np.broadcast_arrays(a, b)
    except ValueError:
        raise ValueError(
            f"q_est and q_ref must have the same shape (or broadcast), got {a.shape} and {b.shape}"
        ) from None
    valid = ~(np.isnan(a).any(axis=-1) | np.isnan(b).any(axis=-1))
    for x, name in ((a, "q_est"), (b, "q_ref")):
        if np.isinf(x).any():
            check_finite(np.where(np.isnan(x), 0.0, x), name)
        check_unit(x[valid], name)
    one = np.array([1.0, 0.0, 0.0, 0.0])
    a = np.where(valid[..., None], a, one)
    b = np.where(valid[..., None], b, one)
    return quat_normalize(a), quat_normalize(b), valid


def inclination_error(q_est: ArrayLike, q_ref: ArrayLike) -> FloatArray:
    """Inclination error: the angle between the estimated and the true up, in the body frame.

    ``angle(q_est* up q_est, q_ref* up q_ref)``, i.e. how far off the estimated pitch and
    roll are taken together, whatever the heading.  It needs no alignment of the two
    worlds: turning either world about the vertical does not change it.

    Parameters
    ----------
    q_est, q_ref : array_like, shape (..., 4)
        Orientations body -> Y-up world; leading dimensions broadcast.  Rows holding a
        NaN (a reference the motion capture lost) give NaN.

    Returns
    -------
    ndarray, shape (...)
        Radians in ``[0, pi]``.

    Examples
    --------
    >>> q_ref = quat_from_axis_angle([1, 0, 0], 0.2)
    >>> q_est = quat_multiply(quat_from_axis_angle([0, 1, 0], 1.0), q_ref)  # heading off
    >>> round(float(inclination_error(q_est, q_ref)), 12)
    0.0
    >>> round(float(inclination_error([1, 0, 0, 0], q_ref)), 12)
    0.2
    """
    a, b, valid = _pair(q_est, q_ref)
    ua = quat_rotate(quat_conjugate(a), WORLD_UP)
    ub = quat_rotate(quat_conjugate(b), WORLD_UP)
    ang = np.arctan2(np.linalg.norm(np.cross(ua, ub), axis=-1), np.einsum("...i,...i->...", ua, ub))
    return np.where(valid, ang, np.nan)


def _heading_angles(a: FloatArray, b: FloatArray) -> FloatArray:
    # world-frame error e = q_ref q_est*; its twist about world Y is the heading part
    e = quat_multiply(b, quat_conjugate(a))
    return 2.0 * np.arctan2(e[..., 2], e[..., 0])


def heading_offset(q_est: ArrayLike, q_ref: ArrayLike, mask: ArrayLike | None = None) -> float:
    """The constant heading offset between the estimate's world and the reference's.

    Without a magnetometer no filter can know which way the reference world's
    horizontal axes point, so its heading differs from the reference by an arbitrary
    constant.  This is that constant, estimated as the **circular mean** over the valid
    rows (no NaN, and ``mask`` true) of the angle ``psi_t`` of the world-frame error
    ``e_t = q_ref q_est*`` about the vertical: ``atan2(mean sin psi, mean cos psi)``.
    The circular mean is used so that offsets near ``+-pi`` do not average to 0.

    Returns
    -------
    float
        Radians in ``(-pi, pi]``; :func:`align_heading` applies it.

    Examples
    --------
    >>> q_ref = quat_from_axis_angle([1, 0, 0], [0.1, 0.2, 0.3])
    >>> q_est = quat_multiply(quat_from_axis_angle([0, 1, 0], -3.0), q_ref)
    >>> round(heading_offset(q_est, q_ref), 12)
    3.0
    """
    a, b, valid = _pair(q_est, q_ref)
    if mask is not None:
        valid = valid & _mask(mask, valid.shape)
    if not valid.any():
        raise ValueError("no valid rows (every row is NaN or masked out) to estimate the offset")
    psi = _heading_angles(a[valid], b[valid])
    return float(np.arctan2(np.sin(psi).mean(), np.cos(psi).mean()))


def align_heading(q_est: ArrayLike, q_ref: ArrayLike, mask: ArrayLike | None = None) -> FloatArray:
    """``q_est`` turned about the world vertical by :func:`heading_offset`: ``q(psi0, up) q_est``.

    Examples
    --------
    >>> q_ref = quat_from_axis_angle([1, 0, 0], [0.1, 0.2])
    >>> q_est = quat_multiply(quat_from_axis_angle([0, 1, 0], 0.7), q_ref)
    >>> np.allclose(align_heading(q_est, q_ref), q_ref)
    True
    """
    psi0 = heading_offset(q_est, q_ref, mask)
    a = as_float_array(q_est, "q_est", shape=(..., 4))
    return quat_multiply(quat_from_axis_angle(WORLD_UP, psi0), a)


def _aligned(q_est, q_ref, align, mask):
    if align:
        return align_heading(q_est, q_ref, mask)
    return q_est


def heading_error(q_est: ArrayLike, q_ref: ArrayLike, *, align: bool = True,
                  mask: ArrayLike | None = None) -> FloatArray:
    """Signed heading error (estimated minus true heading) about the world vertical.

    The world-frame error ``e = q_ref q_est*`` is split into a turn about world up
    (the heading, "twist") and a turn about a horizontal axis (the inclination,
    "swing"): ``e = q(psi, up) q_swing``, with ``psi = 2 atan2(e_y, e_w)``.  With
    ``align`` (default) the constant offset between the two worlds is removed first
    (:func:`heading_offset` over the rows of ``mask``), because a 6-axis filter cannot
    know it.

    Parameters
    ----------
    q_est, q_ref : array_like, shape (..., 4)
        Orientations body -> Y-up world; NaN rows give NaN.
    align : bool
        Remove the mean heading offset first.
    mask : array_like of bool, shape (...), optional
        Rows used to estimate the offset (default: every valid row).

    Returns
    -------
    ndarray, shape (...)
        Radians in ``(-pi, pi]``.

    Examples
    --------
    >>> q_ref = quat_from_axis_angle([0, 1, 0], [0.0, 0.0, 0.0, 0.0])
    >>> q_est = quat_from_axis_angle([0, 1, 0], [1.0, 1.1, 0.9, 1.0])
    >>> heading_error(q_est, q_ref).round(6)          # the offset of 1 rad is removed
    array([ 0. ,  0.1, -0.1,  0. ])
    >>> heading_error(q_est, q_ref, align=False).round(6)
    array([1. , 1.1, 0.9, 1. ])
    """
    est = _aligned(q_est, q_ref, align, mask)
    a, b, valid = _pair(est, q_ref)
    psi = _heading_angles(a, b)
    psi = np.remainder(psi + np.pi, 2.0 * np.pi) - np.pi
    return np.where(valid, 0.0 - psi, np.nan) + 0.0  # + 0.0: no -0.0 in displays


def orientation_error(q_est: ArrayLike, q_ref: ArrayLike, *, align: bool = True,
                      mask: ArrayLike | None = None) -> FloatArray:
    """Total orientation error: the angle of the rotation from estimate to reference.

    With ``align`` (default) the constant heading offset is removed first, as in
    :func:`heading_error`; without it, a 6-axis filter's arbitrary heading counts in
    full.

    Returns
    -------
    ndarray, shape (...)
        Radians in ``[0, pi]``; NaN rows give NaN.

    Examples
    --------
    >>> q_ref = quat_from_axis_angle([1, 0, 0], [0.0, 0.0])
    >>> q_est = quat_from_axis_angle([0, 1, 0], [0.5, 0.5])
    >>> orientation_error(q_est, q_ref, align=False).round(6)
    array([0.5, 0.5])
    >>> orientation_error(q_est, q_ref).round(6)
    array([0., 0.])
    """
    est = _aligned(q_est, q_ref, align, mask)
    a, b, valid = _pair(est, q_ref)
    e = quat_multiply(b, quat_conjugate(a))
    ang = 2.0 * np.arctan2(np.linalg.norm(e[..., 1:], axis=-1), np.abs(e[..., 0]))
    return np.where(valid, ang, np.nan)


def _mask(mask: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.bool_]:
    m = np.asarray(mask)
    if m.dtype != np.bool_:
        raise TypeError(f"mask must be an array of bool, got dtype {m.dtype}")
    check_shape(m, "mask", shape)
    return m


def rmse(err: ArrayLike, mask: ArrayLike | None = None) -> float:
    """Root mean square of errors over the rows that are finite and (optionally) masked in.

    NaN rows (a reference that was lost) are skipped, not counted as zero.

    Parameters
    ----------
    err : array_like, shape (N,)
        Errors, for example from :func:`inclination_error`.
    mask : array_like of bool, shape (N,), optional
        Rows to include (for BROAD: the movement phase).

    Returns
    -------
    float

    Examples
    --------
    >>> round(rmse([3.0, np.nan, 4.0, 100.0], mask=np.array([True, True, True, False])), 6)
    3.535534
    """
    e = as_float_array(err, "err", ("N",))
    valid = np.isfinite(e)
    if mask is not None:
        valid &= _mask(mask, e.shape)
    if not valid.any():
        raise ValueError("rmse of no rows: every row of err is NaN or masked out")
    return float(np.sqrt(np.mean(e[valid] ** 2)))


# --------------------------------------------------------------------------------------
# synthetic recordings
# --------------------------------------------------------------------------------------
def simulate_imu(orientations: ArrayLike, sampling_rate: float, *,
                 positions: ArrayLike | None = None,
                 gyro_bias: ArrayLike = 0.0, gyro_noise: float = 0.0,
                 accel_noise: float = 0.0, gravity: float = GRAVITY,
                 seed: int | None = 0) -> ImuRecording:
    """A synthetic 6-axis IMU recording of a known motion.

    Gyro: the body rate that turns ``q_{t-1}`` into ``q_t`` at a constant rate within
    the sample, ``w_t = 2 log(q_{t-1}* q_t) / dt`` (so :func:`integrate_gyro` of the
    noise-free ``gyro[1:]`` from ``q_0`` reproduces ``q_1 ... q_{N-1}`` exactly);
    ``w_0 = w_1``.  Accelerometer: the specific force in the body frame,
    ``a_t = q_t* (p''_t + g up) q_t``, with ``p''`` the second derivative of the
    positions (central differences; zero without positions).  Then a constant gyro
    bias and white Gaussian noise (standard deviation per sample and axis) are added.

    Parameters
    ----------
    orientations : array_like, shape (N, 4)
        True orientations body -> Y-up world, N >= 2.
    sampling_rate : float
        Hz.
    positions : array_like, shape (N, 3), optional
        World positions in metres, for linear acceleration.
    gyro_bias : float or array_like, shape (3,)
        rad/s, added to every gyro sample.
    gyro_noise, accel_noise : float
        Noise standard deviations per sample, rad/s and m/s^2.
    gravity : float
        m/s^2.
    seed : int or None
        Seed of the noise generator (``numpy.random.default_rng``).

    Returns
    -------
    ImuRecording
        ``movement`` is all true.

    Examples
    --------
    >>> q = quat_from_axis_angle([0, 1, 0], np.linspace(0, 1, 11))   # 1 rad in 1 s
    >>> rec = simulate_imu(q, 10.0)
    >>> rec.gyro[3].round(6), rec.accel[3].round(5)
    (array([0., 1., 0.]), array([0.     , 9.80665, 0.     ]))
    """
    q = as_float_array(orientations, "orientations", ("N", 4), at_least={"N": 2})
    check_finite(q, "orientations")
    check_unit(q, "orientations")
    q = quat_normalize(q)
    rate = _positive(sampling_rate, "sampling_rate", "Hz")
    dt = 1.0 / rate
    n = q.shape[0]
    step = quat_multiply(quat_conjugate(q[:-1]), q[1:])
    w = np.empty((n, 3))
    w[1:] = quat_log(step) / dt
    w[0] = w[1]
    lin = np.zeros((n, 3))
    if positions is not None:
        p = as_float_array(positions, "positions", (n, 3), why=" like orientations")
        check_finite(p, "positions")
        if n >= 3:
            lin = np.gradient(np.gradient(p, dt, axis=0), dt, axis=0)
    force_world = lin + _positive(gravity, "gravity", "m/s^2") * WORLD_UP
    accel = quat_rotate(quat_conjugate(q), force_world)
    b = as_float_array(gyro_bias, "gyro_bias", [(), (3,)])
    check_finite(b, "gyro_bias")
    rng = np.random.default_rng(seed)
    gyro = w + b
    if gyro_noise:
        gyro = gyro + rng.normal(0.0, float(gyro_noise), (n, 3))
    if accel_noise:
        accel = accel + rng.normal(0.0, float(accel_noise), (n, 3))
    return ImuRecording(gyro, accel, rate, q, np.ones(n, dtype=bool))
