"""Frames and conversions: the one place where data crosses into the course's conventions.

The course's world is right-handed with **Y up** (as in OpenGL and WebXR): ``+X`` to the
right, ``+Y`` up, ``+Z`` towards the viewer (a default camera looks down ``-Z``).
Orientation quaternions map body (sensor) coordinates to world coordinates.

Two borders are crossed here and nowhere else:

* **ENU datasets** (east, north, up; z up), such as the optical reference of the BROAD
  IMU recordings.  The course world is ``x = east, y = up, z = south``:
  ``v_yup = C v_enu`` with ``C = Rx(-pi/2)``.  An orientation ``q_enu`` (body -> ENU)
  becomes ``q_yup = q_C q_enu`` (body -> Y-up world); the body frame is untouched.
* **scipy**, which stores quaternions scalar last ``[x, y, z, w]``:
  :func:`to_scipy` and :func:`from_scipy`.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import as_float_array, check_finite, check_unit
from .quaternion import quat_multiply, quat_rotate  # noqa: F401  (quat_rotate: doctests)

if TYPE_CHECKING:  # scipy is imported lazily: it costs 0.2 s at import time
    from scipy.spatial.transform import Rotation

__all__ = [
    "ENU_TO_YUP_QUAT",
    "ENU_TO_YUP_MATRIX",
    "WORLD_UP",
    "enu_to_yup_vectors",
    "enu_to_yup_orientation",
    "yup_to_enu_vectors",
    "to_scipy",
    "from_scipy",
]

#: World up in the course frame.
WORLD_UP = np.array([0.0, 1.0, 0.0])

#: ``C = Rx(-pi/2)``: ENU coordinates to the course's Y-up coordinates.
ENU_TO_YUP_MATRIX = np.array([[1.0, 0.0, 0.0],
                              [0.0, 0.0, 1.0],
                              [0.0, -1.0, 0.0]])

#: The same rotation as a unit quaternion ``[w, x, y, z]``.
ENU_TO_YUP_QUAT = np.array([np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0])


def enu_to_yup_vectors(v: ArrayLike) -> NDArray[np.float64]:
    """World vectors from ENU (z up) to the course's Y-up frame.

    Parameters
    ----------
    v : array_like, shape (..., 3)
        ``[east, north, up]``.

    Returns
    -------
    ndarray, shape (..., 3)
        ``[east, up, -north]``.

    Examples
    --------
    >>> enu_to_yup_vectors([0.0, 0.0, 9.81])              # gravity's reaction points up
    array([0.  , 9.81, 0.  ])
    """
    a = as_float_array(v, "v", shape=(..., 3))
    return a @ ENU_TO_YUP_MATRIX.T


def yup_to_enu_vectors(v: ArrayLike) -> NDArray[np.float64]:
    """Inverse of :func:`enu_to_yup_vectors`.

    Parameters
    ----------
    v : array_like, shape (..., 3)
        Course (Y-up) world vectors.

    Returns
    -------
    ndarray, shape (..., 3)
        ``[east, north, up]``.

    Examples
    --------
    >>> yup_to_enu_vectors([1.0, 2.0, 3.0])
    array([ 1., -3.,  2.])
    """
    a = as_float_array(v, "v", shape=(..., 3))
    return a @ ENU_TO_YUP_MATRIX


def enu_to_yup_orientation(q: ArrayLike) -> NDArray[np.float64]:
    """Orientations body -> ENU world to body -> Y-up world: ``q_C q``.

    NaN rows (for example where a motion-capture system lost its markers) stay NaN
    rows; every other row must be a unit quaternion.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 4)

    Examples
    --------
    >>> q = enu_to_yup_orientation([1.0, 0.0, 0.0, 0.0])
    >>> np.round(quat_rotate(q, [0.0, 0.0, 1.0]), 12)    # body z (ENU up) is now world +Y
    array([0., 1., 0.])
    """
    a = as_float_array(q, "q", shape=(..., 4))
    nan_rows = np.isnan(a).any(axis=-1)
    filled = np.where(nan_rows[..., None], [1.0, 0.0, 0.0, 0.0], a)
    check_finite(filled, "q")
    check_unit(filled, "q")
    out = quat_multiply(ENU_TO_YUP_QUAT, filled)
    out[nan_rows] = np.nan
    return out


def to_scipy(q: ArrayLike) -> "Rotation":
    """A :class:`scipy.spatial.transform.Rotation` from unit quaternions ``[w, x, y, z]``.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)

    Returns
    -------
    scipy.spatial.transform.Rotation
        Single for shape ``(4,)``, a stack of ``N`` for ``(N, 4)``.

    Examples
    --------
    >>> to_scipy([0, 0, 1, 0]).as_quat()                 # scipy is scalar last
    array([0., 1., 0., 0.])
    """
    from scipy.spatial.transform import Rotation

    a = as_float_array(q, "q", [(4,), ("N", 4)], why=" for scipy")
    check_finite(a, "q")
    check_unit(a, "q")
    return Rotation.from_quat(a[..., [1, 2, 3, 0]])


def from_scipy(rotation: "Rotation") -> NDArray[np.float64]:
    """Unit quaternions ``[w, x, y, z]`` of a scipy ``Rotation`` (single or stack).

    Parameters
    ----------
    rotation : scipy.spatial.transform.Rotation

    Returns
    -------
    ndarray, shape (4,) or (N, 4)

    Examples
    --------
    >>> from scipy.spatial.transform import Rotation
    >>> np.round(from_scipy(Rotation.from_rotvec([0, np.pi, 0])), 12)
    array([0., 0., 1., 0.])
    """
    from scipy.spatial.transform import Rotation

    if not isinstance(rotation, Rotation):
        raise TypeError(
            f"rotation must be a scipy.spatial.transform.Rotation, got {type(rotation).__name__}"
        )
    return rotation.as_quat()[..., [3, 0, 1, 2]]

