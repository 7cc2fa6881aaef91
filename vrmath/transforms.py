"""4x4 homogeneous matrices of the model-view-projection pipeline (OpenGL conventions).

A vertex ``p`` (homogeneous, column vector) reaches clip space as
``p_clip = M_proj M_view M_model p``.  The world is right-handed with Y up; the camera
looks down its own ``-Z`` axis with ``+Y`` up; clip-space ``z`` runs from ``-1`` (near)
to ``+1`` (far).  All matrices act on column vectors and broadcast over leading
dimensions (a batch of matrices has shape ``(..., 4, 4)``).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import as_float_array, check_finite, check_shape
from .quaternion import check_rotation_matrix, quat_to_matrix

__all__ = [
    "translation",
    "scaling",
    "rotation_matrix_4x4",
    "view_matrix",
    "look_at",
    "perspective",
    "orthographic",
]

FloatArray = NDArray[np.float64]


def _vec3(x: ArrayLike, name: str) -> FloatArray:
    a = as_float_array(x, name, shape=(..., 3))
    check_finite(a, name)
    return a


def _scalar(x: ArrayLike, name: str) -> FloatArray:
    a = as_float_array(x, name)
    check_finite(a, name)
    return a


def translation(t: ArrayLike) -> FloatArray:
    """Translation matrices ``T(t)`` that move points by ``t``.

    Parameters
    ----------
    t : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Examples
    --------
    >>> translation([1, 2, 3]) @ [0, 0, 0, 1]
    array([1., 2., 3., 1.])
    """
    ta = _vec3(t, "t")
    out = np.broadcast_to(np.eye(4), ta.shape[:-1] + (4, 4)).copy()
    out[..., :3, 3] = ta
    return out


def scaling(s: ArrayLike) -> FloatArray:
    """Scaling matrices, uniform (``s`` of shape ``(...)``) or per axis (``(..., 3)``).

    A scalar or a 0-d array is uniform; to scale a batch uniformly pass
    ``s[..., None] * [1, 1, 1]``.

    Parameters
    ----------
    s : array_like, shape () or (..., 3)

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Examples
    --------
    >>> scaling(2.0) @ [1, 1, 1, 1]
    array([2., 2., 2., 1.])
    """
    sa = _scalar(s, "s")
    check_shape(sa, "s", [(), (..., 3)])
    if sa.ndim == 0:
        sa = np.full(3, float(sa))
    out = np.zeros(sa.shape[:-1] + (4, 4))
    out[..., 0, 0], out[..., 1, 1], out[..., 2, 2] = sa[..., 0], sa[..., 1], sa[..., 2]
    out[..., 3, 3] = 1.0
    return out


def rotation_matrix_4x4(q_or_R: ArrayLike) -> FloatArray:
    """4x4 rotation matrices from unit quaternions ``(..., 4)`` or 3x3 matrices ``(..., 3, 3)``.

    An array whose last two axes are ``(3, 3)`` is read as rotation matrices; otherwise
    the last axis must have length 4 and holds quaternions ``[w, x, y, z]``.

    Parameters
    ----------
    q_or_R : array_like, shape (..., 4) or (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Examples
    --------
    >>> np.round(rotation_matrix_4x4([0, 0, 1, 0]) @ [1, 0, 0, 1], 12)   # half turn about Y
    array([-1.,  0.,  0.,  1.])
    """
    a = as_float_array(q_or_R, "q_or_R", [(..., 4), (..., 3, 3)],
                       why=" (quaternions or rotation matrices)")
    matrices = a.shape[-2:] == (3, 3)
    R = check_rotation_matrix(a, "q_or_R") if matrices else quat_to_matrix(a)
    out = np.zeros(R.shape[:-2] + (4, 4))
    out[..., :3, :3] = R
    out[..., 3, 3] = 1.0
    return out


def _axis_rotation(axis: int, angle: FloatArray) -> FloatArray:
    """4x4 rotation about a coordinate axis (0 = x, 1 = y, 2 = z) by ``angle``."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.broadcast_to(np.eye(4), angle.shape + (4, 4)).copy()
    a, b = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., a, a], out[..., a, b] = c, -s
    out[..., b, a], out[..., b, b] = s, c
    return out


def view_matrix(eye: ArrayLike, yaw: ArrayLike, pitch: ArrayLike, roll: ArrayLike) -> FloatArray:
    """The lecture's view matrix ``M_view = R T(-eye)``, ``R = Rz(-roll) Rx(-pitch) Ry(-yaw)``.

    The head (camera) sits at ``eye`` with orientation ``Ry(yaw) Rx(pitch) Rz(roll)``
    (yaw about world Y = up, then pitch about the head's X, then roll about its Z); the
    view matrix undoes that pose, taking world coordinates to eye coordinates.

    Parameters
    ----------
    eye : array_like, shape (..., 3)
        Camera position in world coordinates.
    yaw, pitch, roll : array_like, shape (...)
        Radians.

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Examples
    --------
    >>> M = view_matrix([0, 1.6, 0], np.pi / 2, 0, 0)   # eye 1.6 m up, looking along -X
    >>> np.round(M @ [-2, 1.6, 0, 1], 12) + 0.0         # a point 2 m ahead: on the -Z axis
    array([ 0.,  0., -2.,  1.])
    """
    e = _vec3(eye, "eye")
    y, p, r = _scalar(yaw, "yaw"), _scalar(pitch, "pitch"), _scalar(roll, "roll")
    R = _axis_rotation(2, -r) @ _axis_rotation(0, -p) @ _axis_rotation(1, -y)
    return R @ translation(-e)


def _normalize(v: FloatArray, name: str) -> FloatArray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise ValueError(name)
    return v / n


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0)) -> FloatArray:
    """View matrix of a camera at ``eye`` looking at ``target`` (``gluLookAt``).

    The camera's ``-Z`` points from ``eye`` to ``target``, its ``+Y`` lies in the plane of
    that direction and ``up``, its ``+X`` points to the right.

    Parameters
    ----------
    eye, target : array_like, shape (..., 3)
        World positions; they must differ.
    up : array_like, shape (..., 3), default (0, 1, 0)
        World up hint; must not be parallel to ``target - eye``.

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Examples
    --------
    >>> np.round(look_at([0, 0, 5], [0, 0, 0]) @ [0, 0, 0, 1], 12)
    array([ 0.,  0., -5.,  1.])
    """
    e, t, u = _vec3(eye, "eye"), _vec3(target, "target"), _vec3(up, "up")
    f = _normalize(t - e, "target must differ from eye: the viewing direction is undefined")
    s = np.cross(f, u)
    if np.any(np.linalg.norm(s, axis=-1) < 1e-9 * np.maximum(np.linalg.norm(u, axis=-1), 1e-300)):
        raise ValueError("up must not be parallel to target - eye (and must be non-zero)")
    s = _normalize(s, "up must not be parallel to target - eye")
    v = np.cross(s, f)
    lead = np.broadcast_shapes(e.shape[:-1], f.shape[:-1])
    M = np.broadcast_to(np.eye(4), lead + (4, 4)).copy()
    M[..., 0, :3], M[..., 1, :3], M[..., 2, :3] = s, v, -f
    M[..., 0, 3] = -np.einsum("...i,...i->...", s, e)
    M[..., 1, 3] = -np.einsum("...i,...i->...", v, e)
    M[..., 2, 3] = np.einsum("...i,...i->...", f, e)
    return M


def perspective(fovy: ArrayLike, aspect: ArrayLike, near: ArrayLike, far: ArrayLike) -> FloatArray:
    """Perspective projection (``gluPerspective``), clip ``z`` in ``[-1, 1]``.

    Parameters
    ----------
    fovy : array_like, shape (...)
        Vertical field of view in radians, in ``(0, pi)``.
    aspect : array_like, shape (...)
        Width over height, positive.
    near, far : array_like, shape (...)
        Distances to the clipping planes, ``0 < near < far``.

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Examples
    --------
    >>> P = perspective(np.pi / 2, 1.0, 1.0, 10.0)
    >>> c = P @ [0, 0, -1, 1]; c[2] / c[3]                  # the near plane maps to -1
    np.float64(-1.0)
    """
    fy, a = _scalar(fovy, "fovy"), _scalar(aspect, "aspect")
    n, f = _scalar(near, "near"), _scalar(far, "far")
    if np.any((fy <= 0) | (fy >= np.pi)):
        raise ValueError(f"fovy must be in (0, pi) radians, got {fy}; did you pass degrees?")
    if np.any(a <= 0):
        raise ValueError(f"aspect must be positive, got {a}")
    if np.any(n <= 0) or np.any(f <= n):
        raise ValueError(f"need 0 < near < far, got near={n}, far={f}")
    fy, a, n, f = np.broadcast_arrays(fy, a, n, f)
    c = 1.0 / np.tan(0.5 * fy)
    M = np.zeros(fy.shape + (4, 4))
    M[..., 0, 0] = c / a
    M[..., 1, 1] = c
    M[..., 2, 2] = (f + n) / (n - f)
    M[..., 2, 3] = 2.0 * f * n / (n - f)
    M[..., 3, 2] = -1.0
    return M


def orthographic(left: ArrayLike, right: ArrayLike, bottom: ArrayLike, top: ArrayLike,
                 near: ArrayLike, far: ArrayLike) -> FloatArray:
    """Orthographic projection (``glOrtho``) of the box ``[left, right] x [bottom, top]``.

    ``near`` and ``far`` are distances along the viewing direction ``-Z`` and map to
    clip ``z = -1`` and ``+1``.

    Parameters
    ----------
    left, right, bottom, top, near, far : array_like, shape (...)
        With ``left != right``, ``bottom != top``, ``near != far``.

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Examples
    --------
    >>> orthographic(-1, 1, -1, 1, 1, 3) @ [1, 1, -3, 1]
    array([1., 1., 1., 1.])
    """
    l, r = _scalar(left, "left"), _scalar(right, "right")
    b, t = _scalar(bottom, "bottom"), _scalar(top, "top")
    n, f = _scalar(near, "near"), _scalar(far, "far")
    for lo, hi, what in ((l, r, "left and right"), (b, t, "bottom and top"), (n, f, "near and far")):
        if np.any(lo == hi):
            raise ValueError(f"{what} must differ (the box has zero size)")
    l, r, b, t, n, f = np.broadcast_arrays(l, r, b, t, n, f)
    M = np.zeros(l.shape + (4, 4))
    M[..., 0, 0] = 2.0 / (r - l)
    M[..., 1, 1] = 2.0 / (t - b)
    M[..., 2, 2] = -2.0 / (f - n)
    M[..., 0, 3] = -(r + l) / (r - l)
    M[..., 1, 3] = -(t + b) / (t - b)
    M[..., 2, 3] = -(f + n) / (f - n)
    M[..., 3, 3] = 1.0
    return M
