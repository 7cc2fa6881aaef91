"""Quaternion algebra: the one place where quaternions are multiplied, rotated and interpolated.

Conventions (the same everywhere in vrmath):

* a quaternion is a numpy array of shape ``(..., 4)``, scalar first: ``[w, x, y, z]``
  stands for ``w + x i + y j + z k``;
* the product is Hamilton's, ``i^2 = j^2 = k^2 = ijk = -1``;
* a unit quaternion ``q`` rotates a vector actively, ``v' = q v q*``, and ``q p`` means
  "first ``p``, then ``q``";
* every function broadcasts over the leading dimensions of its arguments.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernels as K
from ._validate import (
    as_float_array,
    broadcast_leading,
    check_finite,
    check_unit,
    first_nonfinite,
)

__all__ = [
    "quat_multiply",
    "quat_conjugate",
    "quat_inverse",
    "quat_norm",
    "quat_normalize",
    "quat_identity",
    "quat_from_axis_angle",
    "quat_to_axis_angle",
    "quat_rotate",
    "quat_to_matrix",
    "quat_from_matrix",
    "quat_exp",
    "quat_log",
    "slerp",
    "nlerp",
    "quat_angle_between",
    "Quaternion",
]

FloatArray = NDArray[np.float64]

#: Axis returned by :func:`quat_to_axis_angle` (and :func:`quat_log`) for a zero rotation,
#: where every axis is equally right.
ZERO_ANGLE_AXIS = np.array([1.0, 0.0, 0.0])


def _raise_status(status: int, arrays: list[np.ndarray], names: list[str],
                  units: tuple[int, ...] = ()) -> None:
    """Turn a kernel's status (:mod:`vrmath._kernels` codes) into a ValueError naming the
    culprit: the plain checks of :mod:`vrmath._validate` say which entry is wrong.

    ``units`` are the positions in ``arrays`` that must hold unit quaternions.  Only a
    failed call pays for these checks; a good one has been checked by its kernel.
    """
    if status == K.OK:
        return
    first_nonfinite(arrays, names)
    for u in units:
        check_unit(arrays[u], names[u])
    if status & K.ANTIPODAL:
        raise ValueError(
            f"{names[0]} and {names[1]} are antipodal (q1 = -q0): with shortest=False the "
            "long way from q to -q is a full turn about an undefined axis"
        )
    raise ValueError(f"the result is not finite for {', '.join(names)}")


def _quat(x: ArrayLike, name: str, *, unit: bool = False) -> FloatArray:
    q = as_float_array(x, name, shape=(..., 4))
    if unit:
        check_finite(q, name)
        check_unit(q, name)
    return q


# --------------------------------------------------------------------------------------
# algebra
# --------------------------------------------------------------------------------------
def quat_multiply(q: ArrayLike, p: ArrayLike) -> FloatArray:
    """Hamilton product ``q p``: the rotation ``p`` followed by the rotation ``q``.

    Parameters
    ----------
    q, p : array_like, shape (..., 4)
        Quaternions ``[w, x, y, z]`` (any length); leading dimensions broadcast.

    Returns
    -------
    ndarray, shape (..., 4)
        ``q p``; for unit quaternions, rotating by it is rotating by ``p`` and then ``q``.

    Examples
    --------
    >>> i, j = [0, 1, 0, 0], [0, 0, 1, 0]
    >>> quat_multiply(i, j)          # i j = k
    array([0., 0., 0., 1.])
    >>> quat_multiply(j, i)          # j i = -k
    array([ 0.,  0.,  0., -1.])
    """
    qa, pa = _quat(q, "q"), _quat(p, "p")
    lead, (qr, pr) = broadcast_leading([qa, pa], ["q", "p"], [1, 1])
    out = np.empty(qr.shape)
    _raise_status(K.multiply(qr, pr, out), [qa, pa], ["q", "p"])
    return out.reshape(lead + (4,))


def quat_conjugate(q: ArrayLike) -> FloatArray:
    """Conjugate ``q* = w - x i - y j - z k``; for a unit quaternion, the inverse rotation.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 4)

    Examples
    --------
    >>> quat_conjugate([1, 2, 3, 4])
    array([ 1., -2., -3., -4.])
    """
    qa = _quat(q, "q")
    check_finite(qa, "q")
    return qa * np.array([1.0, -1.0, -1.0, -1.0])


def quat_norm(q: ArrayLike) -> FloatArray:
    """Euclidean length ``|q| = sqrt(w^2 + x^2 + y^2 + z^2)``.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (...)

    Examples
    --------
    >>> float(quat_norm([1, 1, 1, 1]))
    2.0
    """
    qa = _quat(q, "q")
    check_finite(qa, "q")
    return np.sqrt(np.einsum("...i,...i->...", qa, qa))


def _nonzero_norm(qa: FloatArray, name: str) -> FloatArray:
    n = np.sqrt(np.einsum("...i,...i->...", qa, qa))
    if np.any(n == 0.0):
        idx = np.argwhere(np.atleast_1d(n == 0.0))[0]
        where = f"{name}[{', '.join(map(str, idx))}]" if n.ndim else name
        raise ValueError(f"{name} must be non-zero, but {where} = [0, 0, 0, 0]")
    return n


def quat_normalize(q: ArrayLike) -> FloatArray:
    """Scale quaternions to unit length, ``q / |q|``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions.

    Returns
    -------
    ndarray, shape (..., 4)

    Raises
    ------
    ValueError
        If some ``q`` is zero (it has no direction) or not finite.

    Examples
    --------
    >>> quat_normalize([0, 0, 3, 0])
    array([0., 0., 1., 0.])
    """
    qa = _quat(q, "q")
    check_finite(qa, "q")
    return qa / _nonzero_norm(qa, "q")[..., None]


def quat_inverse(q: ArrayLike) -> FloatArray:
    """Multiplicative inverse ``q^-1 = q* / |q|^2`` (equal to ``q*`` for unit ``q``).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions.

    Returns
    -------
    ndarray, shape (..., 4)

    Examples
    --------
    >>> quat_inverse([0, 2, 0, 0])
    array([ 0. , -0.5, -0. , -0. ])
    """
    qa = _quat(q, "q")
    check_finite(qa, "q")
    n = _nonzero_norm(qa, "q")
    return qa * np.array([1.0, -1.0, -1.0, -1.0]) / (n * n)[..., None]


def quat_identity(shape: int | tuple[int, ...] = ()) -> FloatArray:
    """Identity rotations ``[1, 0, 0, 0]`` of the given leading shape.

    Parameters
    ----------
    shape : int or tuple of int
        Leading shape.

    Returns
    -------
    ndarray, shape (*shape, 4)

    Examples
    --------
    >>> quat_identity(2)
    array([[1., 0., 0., 0.],
           [1., 0., 0., 0.]])
    """
    if isinstance(shape, (int, np.integer)):
        shape = (int(shape),)
    try:
        if isinstance(shape, (str, bytes)):
            raise TypeError
        shape = tuple(int(s) for s in shape)
    except (TypeError, ValueError):
        raise TypeError(f"shape must be an int or a tuple of ints, got {shape!r}") from None
    if any(s < 0 for s in shape):
        raise ValueError(f"shape must not be negative, got {shape}")
    out = np.zeros(shape + (4,))
    out[..., 0] = 1.0
    return out


# --------------------------------------------------------------------------------------
# axis-angle, exp and log
# --------------------------------------------------------------------------------------
def quat_from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> FloatArray:
    """Unit quaternion of a rotation by ``angle`` about ``axis``.

    ``q = [cos(angle/2), sin(angle/2) * axis / |axis|]``.

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Rotation axes; normalised here, so any non-zero length will do.
    angle : array_like, shape (...)
        Angles in radians (right-hand rule about ``axis``).

    Returns
    -------
    ndarray, shape (..., 4)

    Raises
    ------
    ValueError
        For a zero-length axis (no direction to turn about) or non-finite input.

    Examples
    --------
    >>> q = quat_from_axis_angle([0, 1, 0], np.pi / 2)   # a quarter turn about Y (up)
    >>> np.round(q, 6)
    array([0.707107, 0.      , 0.707107, 0.      ])
    """
    ax = as_float_array(axis, "axis", shape=(..., 3))
    an = as_float_array(angle, "angle")
    check_finite(ax, "axis")
    check_finite(an, "angle")
    n = np.linalg.norm(ax, axis=-1)
    if np.any(n < 1e-300):
        raise ValueError(
            "axis must have non-zero length: a rotation needs a direction to turn about, "
            f"got axis of length 0 (shape {ax.shape})"
        )
    half = 0.5 * an
    u = ax / n[..., None]
    lead = np.broadcast_shapes(u.shape[:-1], half.shape)
    out = np.empty(lead + (4,))
    out[..., 0] = np.cos(half)
    out[..., 1:] = np.sin(half)[..., None] * u
    return out


def quat_to_axis_angle(q: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Axis and angle of unit quaternions, angle in ``[0, pi]``.

    ``q`` and ``-q`` are the same rotation; the one with ``w >= 0`` is used so that the
    angle is at most ``pi``.  For a zero rotation the axis is arbitrary and
    :data:`ZERO_ANGLE_AXIS` ``= [1, 0, 0]`` is returned.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions.

    Returns
    -------
    axis : ndarray, shape (..., 3)
        Unit axes.
    angle : ndarray, shape (...)
        Angles in radians, in ``[0, pi]``.

    Examples
    --------
    >>> axis, angle = quat_to_axis_angle([0, 0, 0, 1])      # half a turn about Z
    >>> axis, float(angle) == np.pi
    (array([0., 0., 1.]), True)
    """
    qa = _quat(q, "q", unit=True)
    qa = np.where(qa[..., :1] < 0, -qa, qa)
    s = np.linalg.norm(qa[..., 1:], axis=-1)
    angle = 2.0 * np.arctan2(s, qa[..., 0])
    safe = np.where(s > 0, s, 1.0)[..., None]
    axis = np.where(s[..., None] > 0, qa[..., 1:] / safe, ZERO_ANGLE_AXIS)
    return axis, angle


def _sinc(x: FloatArray) -> FloatArray:
    """``sin(x) / x`` with its limit 1 at 0 (numpy's sinc has a factor pi inside)."""
    return np.sinc(x / np.pi)


def quat_exp(rotvec: ArrayLike) -> FloatArray:
    """Unit quaternion of a rotation vector (axis times angle in radians).

    ``quat_exp(theta * u) = [cos(theta/2), sin(theta/2) u]``: the exponential of the pure
    quaternion ``theta u / 2``.  Exact for tiny angles (no division by ``theta``).

    Parameters
    ----------
    rotvec : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 4)

    Examples
    --------
    >>> np.round(quat_exp([0, 0, np.pi]), 12)
    array([0., 0., 0., 1.])
    """
    v = as_float_array(rotvec, "rotvec", shape=(..., 3))
    check_finite(v, "rotvec")
    theta = np.linalg.norm(v, axis=-1)
    out = np.empty(v.shape[:-1] + (4,))
    out[..., 0] = np.cos(0.5 * theta)
    out[..., 1:] = (0.5 * _sinc(0.5 * theta))[..., None] * v
    return out


def quat_log(q: ArrayLike) -> FloatArray:
    """Rotation vector (axis times angle, angle in ``[0, pi]``) of unit quaternions.

    The inverse of :func:`quat_exp`; ``q`` and ``-q`` give the same rotation vector.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions.

    Returns
    -------
    ndarray, shape (..., 3)

    Examples
    --------
    >>> np.round(quat_log(quat_exp([0.1, -0.2, 0.3])), 12)
    array([ 0.1, -0.2,  0.3])
    """
    qa = _quat(q, "q", unit=True)
    qa = np.where(qa[..., :1] < 0, -qa, qa)
    s = np.linalg.norm(qa[..., 1:], axis=-1)
    half = np.arctan2(s, qa[..., 0])
    # v = 2 half * u = (2 half / sin(half)) * (s u) with s = sin(half) |q|
    scale = 2.0 / (_sinc(half) * np.linalg.norm(qa, axis=-1))
    return scale[..., None] * qa[..., 1:]


# --------------------------------------------------------------------------------------
# rotating vectors, matrices
# --------------------------------------------------------------------------------------
def quat_rotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotate 3-vectors by unit quaternions: ``v' = q v q*``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (within :data:`vrmath._validate.UNIT_TOL` of unit length).
    v : array_like, shape (..., 3)
        Vectors in the frame ``q`` rotates from (for an orientation: body coordinates).

    Returns
    -------
    ndarray, shape (..., 3)
        Rotated vectors (for an orientation: world coordinates).

    Examples
    --------
    >>> q = quat_from_axis_angle([0, 1, 0], np.pi / 2)   # a quarter turn about Y
    >>> np.round(quat_rotate(q, [1, 0, 0]), 12)          # x goes to -z
    array([ 0.,  0., -1.])
    """
    qa = _quat(q, "q")
    va = as_float_array(v, "v", shape=(..., 3))
    lead, (qr, vr) = broadcast_leading([qa, va], ["q", "v"], [1, 1])
    out = np.empty(vr.shape)
    _raise_status(K.rotate(qr, vr, out), [qa, va], ["q", "v"], units=(0,))
    return out.reshape(lead + (3,))


def quat_to_matrix(q: ArrayLike) -> FloatArray:
    """3x3 rotation matrices of unit quaternions, ``R v = q v q*``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions.

    Returns
    -------
    ndarray, shape (..., 3, 3)

    Examples
    --------
    >>> np.round(quat_to_matrix(quat_from_axis_angle([0, 0, 1], np.pi / 2)), 12)
    array([[ 0., -1.,  0.],
           [ 1.,  0.,  0.],
           [ 0.,  0.,  1.]])
    """
    qa = _quat(q, "q")
    qr = np.ascontiguousarray(qa.reshape(-1, 4))
    out = np.empty((qr.shape[0], 3, 3))
    _raise_status(K.to_matrix(qr, out), [qa], ["q"], units=(0,))
    return out.reshape(qa.shape[:-1] + (3, 3))


def check_rotation_matrix(R: ArrayLike, name: str = "R") -> FloatArray:
    """Validate rotation matrices: shape ``(..., 3, 3)``, finite, orthonormal, ``det = +1``.

    Tolerance: ``max |R R^T - I| <= 1e-6`` and ``|det R - 1| <= 1e-6``.
    """
    from ._validate import ORTHO_TOL

    Ra = as_float_array(R, name, shape=(..., 3, 3))
    check_finite(Ra, name)
    err = np.abs(Ra @ np.swapaxes(Ra, -1, -2) - np.eye(3)).max(axis=(-1, -2), initial=0.0)
    det = np.linalg.det(Ra) if Ra.size else np.ones(Ra.shape[:-2])
    bad = (err > ORTHO_TOL) | (np.abs(det - 1.0) > ORTHO_TOL)
    if np.any(bad):
        idx = np.unravel_index(np.argmax(bad), bad.shape) if bad.ndim else ()
        where = f"{name}[{', '.join(map(str, idx))}]" if idx else name
        raise ValueError(
            f"{name} must hold rotation matrices (orthonormal, det = +1, within "
            f"{ORTHO_TOL:g}), but {where} has max|R R^T - I| = {float(err[idx]):.3g} "
            f"and det = {float(det[idx]):.6g}"
        )
    return Ra


def quat_from_matrix(R: ArrayLike) -> FloatArray:
    """Unit quaternions (with ``w >= 0``) of 3x3 rotation matrices.

    Robust for every trace (Shepperd's method with Markley's normalisation), including
    half turns where ``w = 0``.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices (orthonormal with determinant +1 within 1e-6).

    Returns
    -------
    ndarray, shape (..., 4)

    Examples
    --------
    >>> quat_from_matrix(np.diag([1.0, -1.0, -1.0]))     # half a turn about X
    array([0., 1., 0., 0.])
    """
    Ra = check_rotation_matrix(R, "R")
    Rr = np.ascontiguousarray(Ra.reshape(-1, 3, 3))
    out = np.empty((Rr.shape[0], 4))
    _raise_status(K.from_matrix(Rr, out), [Ra], ["R"])
    return out.reshape(Ra.shape[:-2] + (4,))


# --------------------------------------------------------------------------------------
# interpolation and distance
# --------------------------------------------------------------------------------------
def _interp_args(q0: ArrayLike, q1: ArrayLike, t: ArrayLike):
    qa, qb = _quat(q0, "q0"), _quat(q1, "q1")
    ta = as_float_array(t, "t")
    lead, rows = broadcast_leading([qa, qb, ta], ["q0", "q1", "t"], [1, 1, 0])
    return lead, rows, [qa, qb, ta]


def slerp(q0: ArrayLike, q1: ArrayLike, t: ArrayLike, *, shortest: bool = True) -> FloatArray:
    """Spherical linear interpolation between unit quaternions.

    ``slerp(q0, q1, t) = sin((1 - t) theta) / sin(theta) q0 + sin(t theta) / sin(theta) q1``
    with ``cos(theta) = q0 . q1``: constant angular speed along a great arc.

    Parameters
    ----------
    q0, q1 : array_like, shape (..., 4)
        Unit quaternions at ``t = 0`` and ``t = 1``.
    t : array_like, shape (...)
        Interpolation parameters (values outside ``[0, 1]`` extrapolate along the arc).
        Leading dimensions of all three broadcast: a vector of ``t`` with single
        quaternions gives a path of shape ``(len(t), 4)``.
    shortest : bool, default True
        If True, ``q1`` is replaced by ``-q1`` (the same rotation) when ``q0 . q1 < 0``,
        so the path is the shorter of the two arcs (rotation angle at most ``pi``).
        If False, the arc from ``q0`` to ``q1`` as given is followed.

    Returns
    -------
    ndarray, shape (..., 4)
        Unit quaternions.

    Raises
    ------
    ValueError
        If ``shortest=False`` and ``q1 = -q0`` (within 1e-7 rad): that path is undefined.

    Examples
    --------
    >>> np.round(slerp([1, 0, 0, 0], [0, 0, 1, 0], 0.5), 6)   # half of a half turn about Y
    array([0.707107, 0.      , 0.707107, 0.      ])
    """
    lead, (a, b, tt), orig = _interp_args(q0, q1, t)
    out = np.empty(a.shape)
    _raise_status(K.slerp(a, b, tt, bool(shortest), out), orig, ["q0", "q1", "t"],
                  units=(0, 1))
    return out.reshape(lead + (4,))


def nlerp(q0: ArrayLike, q1: ArrayLike, t: ArrayLike, *, shortest: bool = True) -> FloatArray:
    """Normalised linear interpolation ``((1 - t) q0 + t q1) / |...|``.

    The same path as :func:`slerp` but traversed at varying speed (fastest in the
    middle); cheaper, and commutative when blending many rotations.

    Parameters
    ----------
    q0, q1 : array_like, shape (..., 4)
        Unit quaternions.
    t : array_like, shape (...)
        Interpolation parameters; leading dimensions of all three broadcast.
    shortest : bool, default True
        Flip ``q1`` when ``q0 . q1 < 0`` (see :func:`slerp`).

    Returns
    -------
    ndarray, shape (..., 4)

    Examples
    --------
    >>> np.round(nlerp([1, 0, 0, 0], [0, 0, 1, 0], 0.5), 6)
    array([0.707107, 0.      , 0.707107, 0.      ])
    """
    lead, (a, b, tt), orig = _interp_args(q0, q1, t)
    first_nonfinite(orig, ["q0", "q1", "t"])
    check_unit(orig[0], "q0")
    check_unit(orig[1], "q1")
    if shortest:
        b = np.where(np.einsum("ni,ni->n", a, b)[:, None] < 0, -b, b)
    m = (1.0 - tt)[:, None] * a + tt[:, None] * b
    n = np.linalg.norm(m, axis=-1)
    if np.any(n < 1e-12):
        raise ValueError(
            "nlerp is undefined here: (1 - t) q0 + t q1 = 0 (q1 = -q0 with shortest=False "
            "at t = 0.5)"
        )
    return (m / n[:, None]).reshape(lead + (4,))


def quat_angle_between(q0: ArrayLike, q1: ArrayLike) -> FloatArray:
    """Angle in ``[0, pi]`` of the rotation that takes orientation ``q0`` to ``q1``.

    Computed as ``4 atan2(|q0 - s q1|, |q0 + s q1|)`` with ``s = sign(q0 . q1)``, which
    is accurate for tiny angles too (unlike ``2 acos(|q0 . q1|)``).

    Parameters
    ----------
    q0, q1 : array_like, shape (..., 4)
        Unit quaternions; leading dimensions broadcast.

    Returns
    -------
    ndarray, shape (...)

    Examples
    --------
    >>> q = quat_from_axis_angle([1, 0, 0], 0.3)
    >>> round(float(quat_angle_between(q, -q)), 12), round(float(quat_angle_between([1, 0, 0, 0], q)), 12)
    (0.0, 0.3)
    """
    qa, qb = _quat(q0, "q0", unit=True), _quat(q1, "q1", unit=True)
    qa = qa / np.linalg.norm(qa, axis=-1, keepdims=True)
    qb = qb / np.linalg.norm(qb, axis=-1, keepdims=True)
    s = np.where(np.einsum("...i,...i->...", qa, qb) < 0, -1.0, 1.0)[..., None]
    d = np.linalg.norm(qa - s * qb, axis=-1)
    p = np.linalg.norm(qa + s * qb, axis=-1)
    return 4.0 * np.arctan2(d, p)


# --------------------------------------------------------------------------------------
# a small class for readable lecture code
# --------------------------------------------------------------------------------------
class Quaternion:
    """A thin wrapper for lecture readability: ``q * p``, ``q.conj()``, ``q.rotate(v)``.

    It holds one array of shape ``(..., 4)`` in :attr:`wxyz` and calls the array
    functions of this module; those functions remain the contract.

    Examples
    --------
    >>> i, j = Quaternion([0, 1, 0, 0]), Quaternion([0, 0, 1, 0])
    >>> i * j
    Quaternion([0., 0., 0., 1.])
    >>> Quaternion.from_axis_angle([0, 1, 0], np.pi).rotate([1, 0, 0]).round(12)
    array([-1.,  0., -0.])
    """

    __slots__ = ("wxyz",)
    __array_priority__ = 20

    def __init__(self, wxyz: ArrayLike) -> None:
        self.wxyz = as_float_array(wxyz, "wxyz", shape=(..., 4)).copy()

    @classmethod
    def from_axis_angle(cls, axis: ArrayLike, angle: ArrayLike) -> "Quaternion":
        return cls(quat_from_axis_angle(axis, angle))

    @classmethod
    def identity(cls, shape: int | tuple[int, ...] = ()) -> "Quaternion":
        return cls(quat_identity(shape))

    def __mul__(self, other: Any) -> "Quaternion":
        if isinstance(other, Quaternion):
            return Quaternion(quat_multiply(self.wxyz, other.wxyz))
        if np.isscalar(other):
            return Quaternion(self.wxyz * float(other))
        return NotImplemented

    def __rmul__(self, other: Any) -> "Quaternion":
        if np.isscalar(other):
            return Quaternion(self.wxyz * float(other))
        return NotImplemented

    def __add__(self, other: "Quaternion") -> "Quaternion":
        if not isinstance(other, Quaternion):
            return NotImplemented
        return Quaternion(self.wxyz + other.wxyz)

    def __neg__(self) -> "Quaternion":
        return Quaternion(-self.wxyz)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Quaternion) and bool(np.array_equal(self.wxyz, other.wxyz))

    __hash__ = None  # type: ignore[assignment]

    def conj(self) -> "Quaternion":
        return Quaternion(quat_conjugate(self.wxyz))

    def inverse(self) -> "Quaternion":
        return Quaternion(quat_inverse(self.wxyz))

    def norm(self) -> FloatArray:
        return quat_norm(self.wxyz)

    def normalized(self) -> "Quaternion":
        return Quaternion(quat_normalize(self.wxyz))

    def rotate(self, v: ArrayLike) -> FloatArray:
        return quat_rotate(self.wxyz, v)

    def to_matrix(self) -> FloatArray:
        return quat_to_matrix(self.wxyz)

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        return self.wxyz if dtype is None else self.wxyz.astype(dtype)

    def __repr__(self) -> str:
        return f"Quaternion({np.array2string(self.wxyz, separator=', ')})"

