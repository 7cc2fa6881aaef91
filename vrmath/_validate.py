"""Argument checking shared by every public function.

Each helper names the argument, says what was expected and what arrived, so that a
student who passes a list of the wrong length reads one clear sentence instead of a
traceback from deep inside numpy.
"""
from __future__ import annotations

from typing import Any

import numpy as np

#: Largest accepted deviation of ``|q|`` from 1 where a rotation is required.  Inputs
#: within the tolerance are renormalised silently; anything further off is an error,
#: because it usually means the array is not a quaternion at all (wrong order, degrees,
#: a rotation vector ...).
UNIT_TOL = 1e-6

#: Largest accepted ``max |R R^T - I|`` (and ``|det R - 1|``) for a rotation matrix.
ORTHO_TOL = 1e-6


def as_float_array(x: Any, name: str, *, last: int | None = None,
                   last2: tuple[int, int] | None = None) -> np.ndarray:
    """Convert ``x`` to a float64 array and check its trailing dimension(s).

    Parameters
    ----------
    x : array_like
        The argument as the caller passed it.
    name : str
        The argument's name, used in error messages.
    last : int, optional
        Required size of the last axis, e.g. 4 for quaternions.
    last2 : tuple of int, optional
        Required sizes of the last two axes, e.g. ``(3, 3)`` for matrices.
    """
    if isinstance(x, (str, bytes)) or x is None:
        raise TypeError(f"{name} must be an array of real numbers, got {type(x).__name__} {x!r}")
    if np.iscomplexobj(x):
        raise TypeError(f"{name} must be real, got complex values")
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(
            f"{name} must be an array of real numbers, got {type(x).__name__}"
        ) from None
    if last is not None and (a.ndim < 1 or a.shape[-1] != last):
        raise ValueError(f"{name} must have shape (..., {last}), got shape {a.shape}")
    if last2 is not None and (a.ndim < 2 or a.shape[-2:] != last2):
        raise ValueError(
            f"{name} must have shape (..., {last2[0]}, {last2[1]}), got shape {a.shape}"
        )
    return a


def check_finite(a: np.ndarray, name: str) -> None:
    """Raise ``ValueError`` if ``a`` holds NaN or infinity, naming the first bad entry."""
    ok = np.isfinite(a)
    if not ok.all():
        idx = np.unravel_index(np.argmin(ok), a.shape)
        raise ValueError(
            f"{name} must be finite, but {name}[{', '.join(map(str, idx))}] = {a[idx]}"
        )


def broadcast_leading(arrays: list[np.ndarray], names: list[str],
                      trailing: list[int]) -> tuple[tuple[int, ...], list[np.ndarray]]:
    """Broadcast the leading dimensions of several arrays and flatten them to rows.

    ``trailing[i]`` is the number of trailing (per-element) axes of ``arrays[i]``:
    1 for quaternions and vectors, 2 for matrices, 0 for scalars such as angles.
    Returns the broadcast leading shape and arrays of shape ``(n, *trailing_shape)``:
    views, not copies (a broadcast argument keeps its zero strides, so one quaternion
    applied to a million vectors is not copied a million times; the kernels read any
    strides), unless the leading dimensions cannot be flattened without one.
    """
    leads = [a.shape[: a.ndim - k] for a, k in zip(arrays, trailing)]
    try:
        lead = np.broadcast_shapes(*leads)
    except ValueError:
        desc = ", ".join(f"{n} {a.shape}" for n, a in zip(names, arrays))
        raise ValueError(f"leading dimensions do not broadcast: {desc}") from None
    out = []
    for a, k in zip(arrays, trailing):
        tail = a.shape[a.ndim - k:]
        out.append(np.broadcast_to(a, lead + tail).reshape((-1,) + tail))
    return lead, out


def first_nonfinite(arrays: list[np.ndarray], names: list[str]) -> None:
    """Raise for the first argument in ``arrays`` that holds a NaN or infinity."""
    for a, n in zip(arrays, names):
        check_finite(a, n)


def check_unit(q: np.ndarray, name: str, tol: float = UNIT_TOL) -> None:
    """Raise ``ValueError`` if some quaternion in ``q`` (..., 4) is far from unit length."""
    n = np.sqrt(np.einsum("...i,...i->...", q, q))
    bad = np.abs(n - 1.0) > tol
    if np.any(bad):
        idx = np.unravel_index(np.argmax(bad), n.shape) if n.ndim else ()
        where = f"{name}[{', '.join(map(str, idx))}]" if idx else name
        raise ValueError(
            f"{name} must hold unit quaternions (|q| = 1 within {tol:g}) to represent a "
            f"rotation, but |{where}| = {float(n[idx]):.6g}; normalise it with "
            "quat_normalize, or check it is [w, x, y, z] and not something else"
        )


def check_seq(seq: Any) -> tuple[tuple[int, int, int], bool]:
    """Parse an Euler axis sequence such as ``"ZXY"`` (intrinsic) or ``"zxy"`` (extrinsic).

    Returns the axis indices (0 = x, 1 = y, 2 = z) and ``True`` for intrinsic.
    """
    if not isinstance(seq, str):
        raise TypeError(f"seq must be a string such as 'ZXY' or 'zxy', got {type(seq).__name__}")
    ok = len(seq) == 3 and (set(seq) <= set("xyz") or set(seq) <= set("XYZ"))
    if ok:
        axes = tuple("xyz".index(c) for c in seq.lower())
        ok = axes[0] != axes[1] and axes[1] != axes[2]
    if not ok:
        raise ValueError(
            f"seq must be three axis letters, all upper case (intrinsic, e.g. 'ZXY') or all "
            f"lower case (extrinsic, e.g. 'zxy'), with no axis twice in a row; got {seq!r}"
        )
    return axes, seq.isupper()  # type: ignore[return-value]
