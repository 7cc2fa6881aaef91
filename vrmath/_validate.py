"""Argument checking shared by every public function: the one place of the rank and
shape, finiteness, real-scalar, index-range and weights rules (``tests/test_layers.py``
fails on a copy elsewhere).

Each helper names the argument, says what was expected and what arrived, so that a
student who passes a list of the wrong length reads one clear sentence instead of a
traceback from deep inside numpy.
"""
from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

#: Largest accepted deviation of ``|q|`` from 1 where a rotation is required.  Inputs
#: within the tolerance are renormalised silently; anything further off is an error,
#: because it usually means the array is not a quaternion at all (wrong order, degrees,
#: a rotation vector ...).
UNIT_TOL = 1e-6

#: Largest accepted ``max |R R^T - I|`` (and ``|det R - 1|``) for a rotation matrix.
ORTHO_TOL = 1e-6

#: Largest accepted ``|sum_i w_i - 1|`` for one vertex's skinning weights.
WEIGHT_SUM_TOL = 1e-6

#: A shape specification: a tuple of axis sizes, each an int (that size exactly), a
#: string (a named size such as ``"V"`` or ``"B"``: any size, the same wherever the name
#: recurs, and equal to ``sizes[name]`` if the caller gives it) or, first only,
#: ``...`` (any number of leading axes).  ``(..., 4)`` is a stack of quaternions,
#: ``("V", 3)`` one point per vertex, ``("B", 4, 4)`` bone matrices, ``()`` a scalar.
Shape = tuple


def _spec_text(spec: Shape, values: dict[str, int] | None = None) -> str:
    """``(..., 3)``, ``(V, B)``; with ``values``, named sizes replaced by numbers."""
    parts = ["..." if s is Ellipsis else str(values.get(s, s) if values and isinstance(s, str)
                                              else s) for s in spec]
    return "(" + ", ".join(parts) + ("," if len(parts) == 1 else "") + ")"


def _match(shape: tuple[int, ...], spec: Shape, sizes: dict[str, int]) -> dict[str, int] | None:
    """The named sizes of ``shape`` if it fits ``spec`` (and ``sizes``), else None."""
    if spec and spec[0] is Ellipsis:
        spec = spec[1:]
        if len(shape) < len(spec):
            return None
        shape = shape[len(shape) - len(spec):]
    elif len(shape) != len(spec):
        return None
    bound = dict(sizes)
    for s, d in zip(spec, shape):
        if isinstance(s, str):
            if bound.setdefault(s, d) != d:
                return None
        elif s != d:
            return None
    return bound


def _describe(spec: Shape, sizes: dict[str, int], got: tuple[int, ...]) -> str:
    """``(V, B)``, or ``(V, B) = (10, 3)`` when the caller fixed a named size (the other
    named sizes then read from ``got`` where it has the right rank)."""
    text = _spec_text(spec)
    if not any(isinstance(s, str) and s in sizes for s in spec):
        return text
    values = dict(sizes)
    tail = spec[1:] if spec and spec[0] is Ellipsis else spec
    if len(got) == len(tail) or (spec and spec[0] is Ellipsis and len(got) >= len(tail)):
        for s, d in zip(tail, got[len(got) - len(tail):]):
            if isinstance(s, str):
                values.setdefault(s, d)
    return f"{text} = {_spec_text(spec, values)}"


def check_shape(a: np.ndarray, name: str, shape: Shape | list[Shape], *,
                sizes: dict[str, int] | None = None, at_least: dict[str, int] | None = None,
                why: str = "") -> dict[str, int]:
    """Check the shape of ``a`` against one specification or a list of alternatives.

    Parameters
    ----------
    a : ndarray
    name : str
        The argument's name, used in the message.
    shape : tuple or list of tuples
        See :data:`Shape`; a list means any of them, ``()`` reads "a scalar".
    sizes : dict, optional
        Required values of named sizes, e.g. ``{"B": 3}``.
    at_least : dict, optional
        Smallest accepted values of named sizes, e.g. ``{"N": 1}``.
    why : str
        Appended to the expectation, e.g. ``" with one column per bone"``.

    Returns
    -------
    dict
        The named sizes as found in ``a``.

    Raises
    ------
    ValueError
        ``"<name> must have shape <spec>[ = <numbers>][ with N >= k]<why>, got shape
        <shape>"``.
    """
    if type(shape) is tuple and not sizes and not at_least:
        # the common case first, a few tuple comparisons (a spec without names)
        got = a.shape
        if shape and shape[0] is Ellipsis:
            if len(got) >= len(shape) - 1 and got[len(got) - len(shape) + 1:] == shape[1:]:
                return {}
        elif got == shape:
            return {}
    if type(shape) is tuple and not at_least:   # one spec with names: no list, no bounds
        bound = _match(a.shape, shape, sizes or {})
        if bound is not None:
            return bound
    specs = shape if isinstance(shape, list) else [shape]
    sizes = sizes or {}
    at_least = at_least or {}
    for spec in specs:
        bound = _match(a.shape, spec, sizes)
        if bound is not None and all(bound.get(k, v) >= v for k, v in at_least.items()):
            return bound
    wants = []
    if () in specs:
        wants.append("be a scalar")
    shapes = [_describe(s, sizes, a.shape) for s in specs if s != ()]
    if shapes:
        wants.append("have shape " + " or ".join(shapes))
    cond = "".join(f" with {k} >= {v}" for k, v in at_least.items())
    raise ValueError(f"{name} must {' or '.join(wants)}{cond}{why}, got shape {a.shape}")


def as_float_array(x: Any, name: str, shape: Shape | list[Shape] | None = None, *,
                   sizes: dict[str, int] | None = None, at_least: dict[str, int] | None = None,
                   why: str = "") -> np.ndarray:
    """Convert ``x`` to a float64 array and, if ``shape`` is given, check its shape.

    Parameters
    ----------
    x : array_like
        The argument as the caller passed it.
    name : str
        The argument's name, used in error messages.
    shape, sizes, at_least, why
        As for :func:`check_shape`, e.g. ``shape=(..., 4)`` for quaternions,
        ``shape=("V", 3)`` for the vertices of one mesh.
    """
    if isinstance(x, (str, bytes)) or x is None:
        raise TypeError(f"{name} must be an array of real numbers, got {type(x).__name__} {x!r}")
    try:   # iscomplexobj converts too: ragged nested lists fail here as well
        complex_ = np.iscomplexobj(x)
        a = np.asarray(x, dtype=np.float64) if not complex_ else None
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of real numbers (a rectangular one), got "
                        f"{type(x).__name__}") from None
    if complex_:
        raise TypeError(f"{name} must be real, got complex values")
    if shape is not None and not (   # the common case inline: (..., 4) and the like
            type(shape) is tuple and shape and shape[0] is Ellipsis and sizes is None
            and at_least is None and a.ndim >= len(shape) - 1
            and a.shape[a.ndim - len(shape) + 1:] == shape[1:]):
        check_shape(a, name, shape, sizes=sizes, at_least=at_least, why=why)
    return a


def as_real(x: Any, name: str, *, what: str = "", positive: bool = False,
            allow_inf: bool = False) -> float:
    """One real number (``what`` says of what, e.g. ``" of seconds"``), finite unless
    ``allow_inf``, and > 0 if ``positive``; a bool is not a number here."""
    if isinstance(x, (bool, np.bool_)) or not (isinstance(x, numbers.Real) or (
            isinstance(x, np.ndarray) and x.ndim == 0 and x.dtype.kind in "iuf")):
        raise TypeError(f"{name} must be a real number{what}, got {type(x).__name__} {x!r}")
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real number{what}, got {type(x).__name__} {x!r}") \
            from None
    finite = math.isfinite(v) or (allow_inf and v == math.inf)
    if positive and not (v > 0.0 and finite):
        raise ValueError(f"{name} must be a {'' if allow_inf else 'finite '}number > 0{what}, "
                         f"got {x!r}")
    if not finite:
        raise ValueError(f"{name} must be finite{what}, got {x!r}")
    return v


def as_index_array(x: Any, name: str, shape: Shape | list[Shape] | None, *,
                   sizes: dict[str, int] | None = None, at_least: dict[str, int] | None = None,
                   integral_floats: bool = False, why: str = "") -> np.ndarray:
    """An integer array (int64) of the given shape: indices into something.

    Floats are refused unless ``integral_floats`` (then whole numbers are accepted, as
    file readers produce them); an empty array of any dtype is accepted.
    """
    a = np.asarray(x)
    if a.dtype.kind not in "iu" and a.size:
        if not (integral_floats and a.dtype.kind == "f" and np.all(np.isfinite(a))
                and np.all(a == np.round(a))):
            raise TypeError(f"{name} must be integers, got dtype {a.dtype}")
    if shape is not None:
        check_shape(a, name, shape, sizes=sizes, at_least=at_least, why=why)
    return a.astype(np.int64, copy=False)


def check_index_range(idx: np.ndarray, name: str, n: int | None, *,
                      used: np.ndarray | None = None, row: str = "row",
                      item: tuple[str, str] = ("item", "items")) -> None:
    """Every index in ``idx`` (where ``used``) lies in ``[0, n)`` (``n`` None: only >= 0).

    ``row`` names what a row of ``idx`` is (a vertex, a face), ``item`` what the indices
    point at (singular, plural), so that the message reads "``name``: bone index out of
    range: vertex 3 refers to bone 7, but there are 2 bones (valid indices 0..1)".
    """
    bad = (idx < 0) if n is None else ((idx < 0) | (idx >= n))
    if used is not None:
        bad &= used
    if not bad.any():
        return
    at = np.argwhere(bad)[0]
    where = f"{row} {at[0]}" if idx.ndim else row
    known = (f", but there are {n} {item[1]} (valid indices 0..{n - 1})" if n is not None
             else f" ({item[0]} indices start at 0)")
    raise ValueError(f"{name}: {item[0]} index out of range: {where} refers to {item[0]} "
                     f"{idx[tuple(at)]}{known}")


def check_same(a: np.ndarray, b: np.ndarray, na: str, nb: str, *, axis: int | None = None,
               what: str = "shape", unit: str = "") -> None:
    """``a`` and ``b`` agree in shape (``axis`` None) or in the size of one axis, which
    counts ``unit`` (e.g. ``"vertices"``) for the message."""
    has = a.ndim > abs(axis) - (axis < 0) and b.ndim > abs(axis) - (axis < 0) \
        if axis is not None else True
    if (a.shape == b.shape) if axis is None else (has and a.shape[axis] == b.shape[axis]):
        return
    if axis is not None and has and unit:
        raise ValueError(f"{na} and {nb} must have the same {what}, but {na} has "
                         f"{a.shape[axis]} {unit} and {nb} has {b.shape[axis]}")
    if axis is None:
        raise ValueError(f"{na} must have the same shape as {nb} {b.shape}, got {a.shape}")
    raise ValueError(f"{na} and {nb} must have the same {what}, got {na} {a.shape} and "
                     f"{nb} {b.shape}")


# --------------------------------------------------------------------------------------
# weights: the one place for their rules (skinning, glTF skins, blend shapes)
# --------------------------------------------------------------------------------------
def as_weights(weights: Any, name: str = "weights", *, n_vertices: int | None = None,
               n_bones: int | None = None) -> tuple[np.ndarray, np.ndarray, bool]:
    """Skinning weights as ``(indices (V, K) int64, weights (V, K) float64, dense?)``,
    their shapes checked (their values are :func:`check_weights`'s business).

    ``weights`` is dense, an array ``(V, B)`` (the indices are then ``0..B-1`` in every
    row, a broadcast view), or sparse, a tuple ``(indices, weights)`` of two ``(V, K)``
    arrays.  A tuple is always the sparse pair; a list or an array is a dense matrix (a
    nested list of two rows would otherwise be ambiguous).
    """
    if isinstance(weights, tuple):
        if len(weights) != 2:
            raise ValueError(
                f"{name}: sparse weights must be a pair (indices, weights), got a tuple of "
                f"{len(weights)} items"
            )
        idx_raw, w_raw = weights
        idx = as_index_array(idx_raw, f"{name}: bone indices", None, integral_floats=True)
        w = as_float_array(w_raw, f"{name} (the weights of the (indices, weights) pair)")
        if not (idx.ndim == 2 and w.shape == idx.shape):     # the pair's rule: both (V, K)
            raise ValueError(
                f"{name}: sparse weights must be a tuple (indices, weights) of arrays of the "
                f"same shape (V, K), got indices {idx.shape} and weights {w.shape}"
            )
        dense = False
    else:
        w = as_float_array(weights, name, ("V", "B"), why=" (dense weights) or a tuple "
                           "(indices, weights) of shape (V, K)")
        if n_bones is not None:
            check_shape(w, name, ("V", "B"), sizes={"B": n_bones},
                        why=f" with one column per bone ({n_bones} bone transforms)")
        idx = np.broadcast_to(np.arange(w.shape[1], dtype=np.int64), w.shape)
        dense = True
    if n_vertices is not None and w.shape[0] != n_vertices:
        raise ValueError(
            f"{name} must have one row per vertex ({n_vertices} vertices), got {w.shape[0]} "
            f"rows (shape {w.shape})"
        )
    return idx, np.ascontiguousarray(w), dense


def check_weights(w: np.ndarray, name: str = "weights", *, indices: np.ndarray | None = None,
                  n_bones: int | None = None, nonnegative: bool = True,
                  tol: float | None = WEIGHT_SUM_TOL, renormalize: bool = False,
                  hint: str = "") -> np.ndarray:
    """The rules of weights, each as the caller needs it; returns ``w`` (renormalised if
    asked, a new array then).

    Always: finite.  ``nonnegative``: no weight below zero (skinning: a negative weight
    pushes a vertex away from its bone; blend-shape weights are free).  ``indices``
    (sparse rows): every index of a non-zero weight in ``[0, n_bones)``.  ``tol``: each
    row (a vertex's weights) sums to 1 within ``tol`` (None: no rule on the sums).
    ``renormalize``: then divide each row by its sum, which must be > 0 (a vertex with
    all weights zero follows no bone).  ``hint`` ends the message about a bad sum (what
    the caller can do about it).
    """
    check_finite(w, name)
    if nonnegative:
        neg = w < 0
        if neg.any():
            v, k = np.argwhere(neg)[0]
            bone = indices[v, k] if indices is not None else k
            raise ValueError(
                f"{name} must be non-negative, but vertex {v} has weight {w[v, k]:.6g} "
                f"for bone {bone}"
            )
    if indices is not None:
        check_index_range(indices, name, n_bones, used=w != 0, row="vertex",
                          item=("bone", "bones"))
    if tol is None and not renormalize:
        return w
    s = w.sum(axis=1)
    if tol is not None:
        off = np.abs(s - 1.0)
        if np.any(off > tol):
            v = int(np.argmax(off))
            raise ValueError(
                f"{name}: the weights of each vertex must sum to 1 (within {tol:g}), but vertex "
                f"{v} sums to {s[v]:.9g}{hint}"
            )
    if renormalize:
        if np.any(s <= 0):
            v = int(np.argmin(s > 0))
            raise ValueError(
                f"{name}: vertex {v} has all weights zero, so it follows no bone and cannot "
                "be renormalised"
            )
        w = w / s[:, None]
    return w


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
