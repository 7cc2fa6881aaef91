"""Euler angles in all 12 axis sequences, and gimbal lock.

A sequence is a string of three axis letters, the same strings scipy uses:

* upper case (``"ZXY"``) is **intrinsic**: rotate about the body's Z, then about the
  *new* X, then about the newest Y; ``R = Rz(a0) Rx(a1) Ry(a2)``;
* lower case (``"zxy"``) is **extrinsic**: rotate about the world's z, then the world's
  x, then the world's y; ``R = Ry(a2) Rx(a1) Rz(a0)``.

``angles[..., k]`` is the angle about the ``k``-th letter, in radians.  The head pose of
the lecture (world Y up, yaw about Y, pitch about X, roll about Z) is the intrinsic
sequence ``"YXZ"`` with angles ``(yaw, pitch, roll)``.

Ranges on the way back: first and third angle in ``[-pi, pi]``; the middle angle in
``[-pi/2, pi/2]`` for Tait-Bryan sequences (three different axes, e.g. ``"ZXY"``) and in
``[0, pi]`` for proper Euler sequences (first axis repeated, e.g. ``"ZXZ"``).

Gimbal lock: when the middle angle reaches ``+-pi/2`` (Tait-Bryan) or ``0``/``pi``
(proper), the first and third axes line up and only their sum (or difference) is
determined.  :func:`quat_to_euler` and :func:`matrix_to_euler` then set the **third**
angle to zero, give the **first** angle the whole rotation about the locked axis, and
issue a :class:`GimbalLockWarning`.  The warning fires when
:func:`gimbal_lock_margin` is at most ``lock_tol`` (default :data:`LOCK_TOL`).
"""
from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernels as K
from ._validate import as_float_array, check_finite, check_seq
from .quaternion import _raise_status, quat_from_matrix, quat_to_matrix

__all__ = [
    "GimbalLockWarning",
    "LOCK_TOL",
    "euler_to_quat",
    "quat_to_euler",
    "euler_to_matrix",
    "matrix_to_euler",
    "gimbal_lock_margin",
]

#: Default tolerance (radians) on :func:`gimbal_lock_margin` below which a conversion to
#: Euler angles is treated as gimbal-locked.
LOCK_TOL = 1e-7


class GimbalLockWarning(UserWarning):
    """The rotation is at (or within ``lock_tol`` of) gimbal lock.

    Only the sum or difference of the first and third angles is determined; the
    third angle was set to zero and the first carries the rotation.
    """


def _angles(angles: ArrayLike) -> NDArray[np.float64]:
    a = as_float_array(angles, "angles", shape=(..., 3))
    check_finite(a, "angles")
    return a


def euler_to_quat(angles: ArrayLike, seq: str) -> NDArray[np.float64]:
    """Unit quaternions of Euler angles.

    Parameters
    ----------
    angles : array_like, shape (..., 3)
        Angles in radians about the three axes of ``seq``, in that order.
    seq : str
        Axis sequence, e.g. ``"ZXY"`` (intrinsic) or ``"zxy"`` (extrinsic).

    Returns
    -------
    ndarray, shape (..., 4)
        ``[w, x, y, z]``; intrinsic ``q = q_a0 q_a1 q_a2``, extrinsic ``q = q_a2 q_a1 q_a0``.

    Examples
    --------
    >>> yaw = np.pi / 2                                   # head turned left, world Y up
    >>> np.round(euler_to_quat([yaw, 0.0, 0.0], "YXZ"), 6)
    array([0.707107, 0.      , 0.707107, 0.      ])
    """
    (i, j, k), intrinsic = check_seq(seq)
    a = as_float_array(angles, "angles", shape=(..., 3))
    rows = np.ascontiguousarray(a.reshape(-1, 3))
    out = np.empty((rows.shape[0], 4))
    # the kernel checks the angles as it reads them (no separate pass over memory)
    _raise_status(K.euler_to_quat(rows, i, j, k, intrinsic, out), [a], ["angles"])
    return out.reshape(a.shape[:-1] + (4,))


def euler_to_matrix(angles: ArrayLike, seq: str) -> NDArray[np.float64]:
    """3x3 rotation matrices of Euler angles (see :func:`euler_to_quat`).

    Parameters
    ----------
    angles : array_like, shape (..., 3)
    seq : str

    Returns
    -------
    ndarray, shape (..., 3, 3)

    Examples
    --------
    >>> np.round(euler_to_matrix([np.pi / 2, 0, 0], "ZXY"), 12)
    array([[ 0., -1.,  0.],
           [ 1.,  0.,  0.],
           [ 0.,  0.,  1.]])
    """
    return quat_to_matrix(euler_to_quat(angles, seq))


def quat_to_euler(q: ArrayLike, seq: str, *, lock_tol: float = LOCK_TOL) -> NDArray[np.float64]:
    """Euler angles of unit quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions ``[w, x, y, z]``.
    seq : str
        Axis sequence (see the module docstring).
    lock_tol : float, default :data:`LOCK_TOL`
        Gimbal-lock tolerance in radians on the middle angle.

    Returns
    -------
    ndarray, shape (..., 3)
        Angles in radians, ranges as in the module docstring.

    Warns
    -----
    GimbalLockWarning
        For rotations within ``lock_tol`` of gimbal lock; the third angle is then 0.

    Examples
    --------
    >>> q = euler_to_quat([0.3, -0.2, 0.1], "ZXY")
    >>> np.round(quat_to_euler(q, "ZXY"), 12)
    array([ 0.3, -0.2,  0.1])
    """
    (i, j, k), intrinsic = check_seq(seq)
    qa = as_float_array(q, "q", shape=(..., 4))
    tol = float(lock_tol)
    if not (0.0 <= tol < 0.5):
        raise ValueError(f"lock_tol must be in [0, 0.5) radians, got {lock_tol!r}")
    rows = np.ascontiguousarray(qa.reshape(-1, 4))
    out = np.empty((rows.shape[0], 3))
    locked = np.zeros(rows.shape[0], dtype=np.bool_)
    _raise_status(K.quat_to_euler(rows, i, j, k, intrinsic, tol, out, locked), [qa], ["q"],
                  units=(0,))
    n = int(locked.sum())
    if n:
        warnings.warn(
            f"gimbal lock in {n} of {locked.size} rotation(s) for sequence {seq!r}: the "
            "first and third axes coincide, so the third angle was set to 0 and the first "
            "angle carries the whole rotation about that axis",
            GimbalLockWarning,
            stacklevel=2,
        )
    return out.reshape(qa.shape[:-1] + (3,))


def matrix_to_euler(R: ArrayLike, seq: str, *, lock_tol: float = LOCK_TOL) -> NDArray[np.float64]:
    """Euler angles of rotation matrices (see :func:`quat_to_euler`).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
    seq : str
    lock_tol : float, default :data:`LOCK_TOL`

    Returns
    -------
    ndarray, shape (..., 3)

    Examples
    --------
    >>> np.round(matrix_to_euler(euler_to_matrix([0.1, 0.2, 0.3], "xyz"), "xyz"), 12)
    array([0.1, 0.2, 0.3])
    """
    check_seq(seq)
    q = quat_from_matrix(R)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", GimbalLockWarning)
        out = quat_to_euler(q, seq, lock_tol=lock_tol)
    for w in caught:
        warnings.warn(w.message, w.category, stacklevel=2)
    return out


def gimbal_lock_margin(angles: ArrayLike, seq: str) -> NDArray[np.float64]:
    """How far Euler angles are from gimbal lock, in radians.

    The distance of the middle angle from its nearest singular value: ``+-pi/2`` for
    Tait-Bryan sequences, ``0`` or ``pi`` for proper Euler sequences.  ``0`` means
    locked; the largest possible margin is ``pi/2``.  Any middle angle is accepted
    (it is reduced modulo ``2 pi`` implicitly).

    Parameters
    ----------
    angles : array_like, shape (..., 3)
        Euler angles in radians.
    seq : str
        Axis sequence.

    Returns
    -------
    ndarray, shape (...)
        Margins in ``[0, pi/2]``.

    Examples
    --------
    >>> float(gimbal_lock_margin([0.4, np.pi / 2, -1.0], "ZXY"))
    0.0
    >>> round(float(gimbal_lock_margin([0.0, 0.5, 0.0], "ZXZ")), 12)
    0.5
    """
    (i, j, k), _ = check_seq(seq)
    a = _angles(angles)
    s, c = np.abs(np.sin(a[..., 1])), np.abs(np.cos(a[..., 1]))
    if i == k:  # proper Euler: locked at 0 and pi
        return np.arctan2(s, c)
    return np.arctan2(c, s)
