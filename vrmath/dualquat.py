"""Unit dual quaternions: rigid motions (rotation + translation) as 8 numbers.

A dual quaternion ``q = q_r + eps q_d`` (with ``eps^2 = 0``) is stored as an array of
shape ``(..., 8)``: the **real part** ``q_r = [w, x, y, z]`` in entries ``0:4`` and the
**dual part** ``q_d = [w, x, y, z]`` in entries ``4:8``.  Both parts follow the vrmath
quaternion conventions (scalar first, Hamilton product).

The rigid motion "rotate by the unit quaternion ``r``, then translate by ``t``" is

    q_r = r,        q_d = 1/2 (0, t) r,

and the inverse read-out is ``(0, t) = 2 q_d q_r*``.  A dual quaternion is **unit** when
``|q_r| = 1`` and ``q_r . q_d = 0`` (the two parts are orthogonal as 4-vectors).  As with
ordinary quaternions, ``q`` and ``-q`` are the same rigid motion.

The product ``(a_r + eps a_d)(b_r + eps b_d) = a_r b_r + eps (a_r b_d + a_d b_r)``
composes motions in the same order as quaternions and matrices: ``dq_multiply(a, b)``
is "first ``b``, then ``a``".  Every product below is :func:`vrmath.quat_multiply`.

Dual quaternions are the core of dual-quaternion skinning (Kavan, Collins, Zara and
O'Sullivan, "Geometric skinning with approximate dual quaternion blending", ACM TOG
27(4), 2008): a weighted sum of unit dual quaternions, normalised, is again a rigid
motion, which is why it does not collapse like a weighted sum of matrices.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernels as K
from ._validate import as_float_array, broadcast_leading, check_finite, check_unit
from .quaternion import (
    check_rotation_matrix,
    quat_conjugate,
    quat_from_matrix,
    quat_identity,
    quat_multiply,
    quat_to_matrix,
)

__all__ = [
    "dq_from_rt",
    "dq_to_rt",
    "dq_multiply",
    "dq_conjugate",
    "dq_normalize",
    "dq_transform_points",
    "dq_from_matrix",
    "dq_to_matrix",
    "dq_identity",
]

FloatArray = NDArray[np.float64]


def _dq(x: ArrayLike, name: str, *, unit: bool = False) -> FloatArray:
    a = as_float_array(x, name, shape=(..., 8))
    check_finite(a, name)
    if unit:
        check_unit(a[..., :4], f"{name}[..., :4] (the real part)")
        dot = np.einsum("...i,...i->...", a[..., :4], a[..., 4:])
        scale = np.maximum(1.0, np.linalg.norm(a[..., 4:], axis=-1))
        bad = np.abs(dot) > 1e-6 * scale
        if np.any(bad):
            idx = np.unravel_index(np.argmax(bad), bad.shape) if bad.ndim else ()
            raise ValueError(
                f"{name} must hold unit dual quaternions (real part orthogonal to dual "
                f"part), but at index {idx} real . dual = {float(dot[idx]):.3g}; "
                "normalise it with dq_normalize"
            )
    return a


def _pure(t: FloatArray) -> FloatArray:
    """The pure quaternion ``(0, t)`` of 3-vectors ``t``."""
    return np.concatenate([np.zeros(t.shape[:-1] + (1,)), t], axis=-1)


def dq_identity(shape: int | tuple[int, ...] = ()) -> FloatArray:
    """Identity motions ``[1, 0, 0, 0, 0, 0, 0, 0]`` of the given leading shape.

    Parameters
    ----------
    shape : int or tuple of int
        Leading shape.

    Returns
    -------
    ndarray, shape (*shape, 8)

    Examples
    --------
    >>> dq_identity()
    array([1., 0., 0., 0., 0., 0., 0., 0.])
    """
    q = quat_identity(shape)  # validates shape
    return np.concatenate([q, np.zeros_like(q)], axis=-1)


def dq_from_rt(q: ArrayLike, t: ArrayLike) -> FloatArray:
    """Unit dual quaternion of "rotate by ``q``, then translate by ``t``".

    ``real = q``, ``dual = 1/2 (0, t) q``; the point map is ``p -> q p q* + t``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions ``[w, x, y, z]``.
    t : array_like, shape (..., 3)
        Translations; leading dimensions broadcast with those of ``q``.

    Returns
    -------
    ndarray, shape (..., 8)
        ``[real wxyz, dual wxyz]``.

    Examples
    --------
    >>> dq_from_rt([1, 0, 0, 0], [2, 4, 6])           # a pure translation
    array([1., 0., 0., 0., 0., 1., 2., 3.])
    """
    qa = as_float_array(q, "q", shape=(..., 4))
    ta = as_float_array(t, "t", shape=(..., 3))
    check_finite(qa, "q")
    check_finite(ta, "t")
    check_unit(qa, "q")
    lead = np.broadcast_shapes(qa.shape[:-1], ta.shape[:-1])
    qa = np.broadcast_to(qa, lead + (4,))
    dual = 0.5 * quat_multiply(_pure(np.broadcast_to(ta, lead + (3,))), qa)
    return np.concatenate([qa, dual], axis=-1)


def dq_to_rt(dq: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Rotation and translation of unit dual quaternions: ``(0, t) = 2 q_d q_r*``.

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        Unit dual quaternions (see :func:`dq_normalize` for ones that are not).

    Returns
    -------
    q : ndarray, shape (..., 4)
        The rotation (the real part, as given: its sign is not changed).
    t : ndarray, shape (..., 3)
        The translation.

    Examples
    --------
    >>> q, t = dq_to_rt(dq_from_rt([0, 0, 1, 0], [1, 2, 3]))
    >>> q, t.round(12)
    (array([0., 0., 1., 0.]), array([1., 2., 3.]))
    """
    a = _dq(dq, "dq", unit=True)
    real = a[..., :4]
    t = 2.0 * quat_multiply(a[..., 4:], quat_conjugate(real))[..., 1:]
    return real.copy(), t


def dq_multiply(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Dual-quaternion product ``a b``: the motion ``b`` followed by the motion ``a``.

    ``(a_r + eps a_d)(b_r + eps b_d) = a_r b_r + eps (a_r b_d + a_d b_r)``.

    Parameters
    ----------
    a, b : array_like, shape (..., 8)
        Dual quaternions (any, not only unit ones); leading dimensions broadcast.

    Returns
    -------
    ndarray, shape (..., 8)

    Examples
    --------
    >>> turn = dq_from_rt([0, 0, 1, 0], [0, 0, 0])        # half a turn about Y
    >>> move = dq_from_rt([1, 0, 0, 0], [1, 0, 0])        # one unit along X
    >>> dq_transform_points(dq_multiply(move, turn), [1, 0, 0]).round(12)  # turn, then move
    array([0., 0., 0.])
    """
    aa, ba = _dq(a, "a"), _dq(b, "b")
    real = quat_multiply(aa[..., :4], ba[..., :4])
    dual = quat_multiply(aa[..., :4], ba[..., 4:]) + quat_multiply(aa[..., 4:], ba[..., :4])
    return np.concatenate([real, dual], axis=-1)


def dq_conjugate(dq: ArrayLike) -> FloatArray:
    """Quaternion conjugate of both parts, ``(q_r*, q_d*)``: the inverse of a unit motion.

    (Of the three conjugations of a dual quaternion this is the one with
    ``q q^* = 1`` for unit ``q``, so it undoes the motion.)

    Parameters
    ----------
    dq : array_like, shape (..., 8)

    Returns
    -------
    ndarray, shape (..., 8)

    Examples
    --------
    >>> m = dq_from_rt([0, 0, 0, 1], [1, 2, 3])
    >>> dq_multiply(m, dq_conjugate(m)).round(12) + 0.0       # the identity motion
    array([1., 0., 0., 0., 0., 0., 0., 0.])
    """
    a = _dq(dq, "dq")
    return np.concatenate([quat_conjugate(a[..., :4]), quat_conjugate(a[..., 4:])], axis=-1)


def dq_normalize(dq: ArrayLike) -> FloatArray:
    """Project dual quaternions onto the unit ones (the last step of DQ blending).

    Divides by the length of the real part and removes the part of the dual part that
    is parallel to the real part: with ``n = |q_r|``,

        real = q_r / n,     dual = q_d / n - real (real . q_d) / n,

    so that ``|real| = 1`` and ``real . dual = 0``.  The result is the rigid motion with
    the blended rotation ``q_r / n`` and translation ``2 (q_d / n) (q_r / n)*``.

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        Dual quaternions with non-zero real part.

    Returns
    -------
    ndarray, shape (..., 8)

    Raises
    ------
    ValueError
        If a real part is zero (e.g. two opposite rotations blended 50/50): there is
        no rotation to normalise to.

    Examples
    --------
    >>> dq_normalize([2, 0, 0, 0, 0, 2, 0, 0])                  # twice a translation
    array([1., 0., 0., 0., 0., 1., 0., 0.])
    """
    a = _dq(dq, "dq")
    n = np.linalg.norm(a[..., :4], axis=-1)
    if np.any(n < 1e-12):
        idx = np.unravel_index(np.argmin(n), n.shape) if n.ndim else ()
        raise ValueError(
            f"dq must have a non-zero real part to be normalised, but |dq[{idx}][:4]| = "
            f"{float(n[idx]):.3g} (blending opposite rotations with equal weights gives this)"
        )
    real = a[..., :4] / n[..., None]
    dual = a[..., 4:] / n[..., None]
    dual = dual - real * np.einsum("...i,...i->...", real, dual)[..., None]
    return np.concatenate([real, dual], axis=-1)


def dq_transform_points(dq: ArrayLike, points: ArrayLike) -> FloatArray:
    """Apply unit dual quaternions to points: ``p' = q_r p q_r* + t``.

    Equivalent to the sandwich ``q (1 + eps p) q-bar`` (with the combined conjugate),
    computed in one pass by the kernel layer (:func:`vrmath._kernels.dq_point`).

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        Unit dual quaternions.
    points : array_like, shape (..., 3)
        Points; leading dimensions broadcast with those of ``dq``.

    Returns
    -------
    ndarray, shape (..., 3)

    Examples
    --------
    >>> m = dq_from_rt([np.sqrt(0.5), 0, 0, np.sqrt(0.5)], [0, 0, 1])  # 90 deg about Z, up Z
    >>> dq_transform_points(m, [1, 0, 0]).round(12)
    array([0., 1., 1.])
    """
    a = _dq(dq, "dq", unit=True)
    p = as_float_array(points, "points", shape=(..., 3))
    check_finite(p, "points")
    return _move(a[..., :4], a[..., 4:], p)


def _move(real: FloatArray, dual: FloatArray, p: FloatArray) -> FloatArray:
    """``real p real* + t`` with ``(0, t) = 2 dual real*``, for parts already known to form
    unit dual quaternions (:func:`vrmath._kernels.dq_point`, one pass)."""
    lead, (r, d, pr) = broadcast_leading([real, dual, p], ["dq", "dq", "points"], [1, 1, 1])
    out = np.empty(pr.shape)
    K.dq_transform(r, d, pr, out)
    return out.reshape(lead + (3,))


def dq_from_matrix(M: ArrayLike, *, name: str = "M") -> FloatArray:
    """Unit dual quaternions of rigid 4x4 matrices ``[[R, t], [0, 0, 0, 1]]``.

    Parameters
    ----------
    M : array_like, shape (..., 4, 4)
        Rigid transforms: ``R`` a rotation (no scale, no shear) and bottom row
        ``[0, 0, 0, 1]``.
    name : str
        Name used in error messages.

    Returns
    -------
    ndarray, shape (..., 8)
        The real part has ``w >= 0`` (see :func:`vrmath.quat_from_matrix`).

    Examples
    --------
    >>> dq_from_matrix(np.eye(4))
    array([1., 0., 0., 0., 0., 0., 0., 0.])
    """
    Ma = as_float_array(M, name, shape=(..., 4, 4))
    check_finite(Ma, name)
    check_rotation_matrix(Ma[..., :3, :3], f"{name}[..., :3, :3]")
    return dq_from_rt(quat_from_matrix(Ma[..., :3, :3]), Ma[..., :3, 3])


def dq_to_matrix(dq: ArrayLike) -> FloatArray:
    """4x4 rigid matrices of unit dual quaternions.

    Parameters
    ----------
    dq : array_like, shape (..., 8)

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Examples
    --------
    >>> dq_to_matrix(dq_from_rt([1, 0, 0, 0], [1, 2, 3]))[:3, 3]
    array([1., 2., 3.])
    """
    q, t = dq_to_rt(dq)
    out = np.zeros(q.shape[:-1] + (4, 4))
    out[..., :3, :3] = quat_to_matrix(q)
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out

