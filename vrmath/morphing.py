"""Morphing: linear vertex interpolation between poses, and blend shapes (morph targets).

* **Vertex morph** between two poses of the same mesh, ``p(s) = (1 - s) p0 + s p1`` with
  ``s = (t - t0) / (t1 - t0)``; normals are interpolated the same way and re-normalised
  (a linear mix of unit vectors is shorter than one).
* **Blend shapes**: a neutral mesh ``N`` and targets ``P_i`` of the same topology give

      M = N + sum_i w_i (P_i - N).

  The weights are free: negative weights and weights above one extrapolate, and any
  number of targets superpose.  ``D_i = P_i - N`` are the *deltas*; a target that moves
  only a few vertices (a blink) is best stored as sparse deltas
  (:func:`blend_shape_deltas` with ``sparse=True``).
* **Face tracking** runs the blend backwards: :func:`fit_blend_weights` finds the
  weights in ``[0, 1]`` whose blend best matches tracked points of the face (bounded
  least squares).

Arrays: positions ``(V, 3)``; targets ``(K, V, 3)``; weights ``(K,)`` for one frame or
``(F, K)`` for ``F`` frames at once (the result is then ``(F, V, 3)``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._kernels import kernel
from ._validate import (as_float_array, as_index_array, as_real, check_finite, check_index_range,
                        check_same, check_shape, check_weights)

__all__ = [
    "morph",
    "morph_normals",
    "morph_parameter",
    "blend_shapes",
    "blend_shape_deltas",
    "SparseDeltas",
    "target_support",
    "fit_blend_weights",
]

FloatArray = NDArray[np.float64]


def _positions(x: ArrayLike, name: str) -> FloatArray:
    a = as_float_array(x, name, ("V", 3))
    check_finite(a, name)
    return a


def _same_topology(a: FloatArray, b: FloatArray, na: str, nb: str) -> None:
    check_same(a, b, na, nb, axis=-2, what="topology (the same number of vertices)",
               unit="vertices")


def morph_parameter(t: ArrayLike, t0: float, t1: float) -> FloatArray:
    """``s = (t - t0) / (t1 - t0)``: 0 at the first key pose, 1 at the second.

    Parameters
    ----------
    t : array_like
        Times.
    t0, t1 : float
        Times of the two key poses (different).

    Returns
    -------
    ndarray
        Morph parameters for :func:`morph`; outside ``[0, 1]`` they extrapolate.

    Examples
    --------
    >>> float(morph_parameter(1.5, 1.0, 3.0))
    0.25
    """
    ta = as_float_array(t, "t")
    check_finite(ta, "t")
    if as_real(t0, "t0") == as_real(t1, "t1"):
        raise ValueError(f"t0 and t1 must be finite and differ, got t0={t0!r}, t1={t1!r}")
    return (ta - t0) / (t1 - t0)


def morph(p0: ArrayLike, p1: ArrayLike, s: ArrayLike) -> FloatArray:
    """Linear vertex morph ``(1 - s) p0 + s p1`` between two poses of one mesh.

    Parameters
    ----------
    p0, p1 : array_like, shape (V, 3)
        The two key poses (same vertex order).
    s : array_like, shape (...)
        Morph parameters, ``s = (t - t0) / (t1 - t0)`` (see :func:`morph_parameter`);
        values outside ``[0, 1]`` extrapolate.

    Returns
    -------
    ndarray, shape (..., V, 3)

    Examples
    --------
    >>> morph([[0.0, 0, 0]], [[2.0, 0, 0]], [0.5, 1.5])
    array([[[1., 0., 0.]],
    <BLANKLINE>
           [[3., 0., 0.]]])
    """
    a, b = _positions(p0, "p0"), _positions(p1, "p1")
    _same_topology(a, b, "p0", "p1")
    sa = as_float_array(s, "s")
    check_finite(sa, "s")
    sa = sa[..., None, None]
    return (1.0 - sa) * a + sa * b


def morph_normals(n0: ArrayLike, n1: ArrayLike, s: ArrayLike) -> FloatArray:
    """Interpolate unit normals linearly and re-normalise them.

    Parameters
    ----------
    n0, n1 : array_like, shape (V, 3)
        Unit normals of the two key poses.
    s : array_like, shape (...)
        Morph parameters, as for :func:`morph`.

    Returns
    -------
    ndarray, shape (..., V, 3)
        Unit normals.

    Raises
    ------
    ValueError
        If a mixed normal has zero length (opposite normals at ``s = 0.5``): it has no
        direction.

    Examples
    --------
    >>> morph_normals([[1.0, 0, 0]], [[0.0, 1, 0]], 0.5).round(6)
    array([[0.707107, 0.707107, 0.      ]])
    """
    m = morph(n0, n1, s)
    length = np.linalg.norm(m, axis=-1, keepdims=True)
    if np.any(length < 1e-12):
        idx = np.argwhere(length[..., 0] < 1e-12)[0]
        raise ValueError(
            f"morph_normals: the interpolated normal at index {tuple(int(i) for i in idx)} has "
            "zero length (n0 and n1 point in opposite directions there), so it has no direction"
        )
    return m / length


# --------------------------------------------------------------------------------------
# blend shapes
# --------------------------------------------------------------------------------------
@dataclass
class SparseDeltas:
    """Blend-shape deltas that store only the vertices each target moves (CSR layout).

    Target ``k`` moves the vertices ``vertex[indptr[k]:indptr[k+1]]`` by
    ``delta[indptr[k]:indptr[k+1]]``.

    Attributes
    ----------
    indptr : ndarray (K + 1,) of int
    vertex : ndarray (nnz,) of int
    delta : ndarray (nnz, 3)
    n_vertices : int
    """

    indptr: NDArray[np.int64]
    vertex: NDArray[np.int64]
    delta: FloatArray
    n_vertices: int

    @property
    def n_targets(self) -> int:
        return len(self.indptr) - 1

    def support(self, k: int) -> NDArray[np.int64]:
        """Indices of the vertices moved by target ``k``."""
        return self.vertex[self.indptr[k]: self.indptr[k + 1]]

    def to_dense(self) -> FloatArray:
        """The deltas as an array ``(K, V, 3)``."""
        out = np.zeros((self.n_targets, self.n_vertices, 3))
        for k in range(self.n_targets):
            out[k, self.support(k)] = self.delta[self.indptr[k]: self.indptr[k + 1]]
        return out


def _targets(neutral: FloatArray, targets: ArrayLike, name: str = "targets") -> FloatArray:
    T = as_float_array(targets, name, ("K", "V", 3))
    _same_topology(neutral, T, "neutral", name)
    return T


def blend_shape_deltas(neutral: ArrayLike, targets: ArrayLike, *, sparse: bool = False,
                       tol: float = 0.0) -> FloatArray | SparseDeltas:
    """Deltas ``D_i = P_i - N`` of absolute targets, dense or sparse.

    Parameters
    ----------
    neutral : array_like, shape (V, 3)
    targets : array_like, shape (K, V, 3)
        Absolute target poses.
    sparse : bool, default False
        Return :class:`SparseDeltas` holding only the vertices that move.
    tol : float, default 0
        With ``sparse``, a vertex counts as moved if ``|D_i| > tol``.

    Returns
    -------
    ndarray (K, V, 3) or SparseDeltas

    Examples
    --------
    >>> d = blend_shape_deltas([[0.0, 0, 0], [1, 0, 0]], [[[0.0, 0, 0], [1, 1, 0]]], sparse=True)
    >>> d.support(0), d.delta
    (array([1]), array([[0., 1., 0.]]))
    """
    N = _positions(neutral, "neutral")
    T = _targets(N, targets)
    check_finite(T, "targets")
    D = T - N
    if not sparse:
        return D
    moved = np.linalg.norm(D, axis=-1) > tol
    counts = moved.sum(axis=1)
    indptr = np.r_[0, np.cumsum(counts)].astype(np.int64)
    k_idx, v_idx = np.nonzero(moved)
    return SparseDeltas(indptr, v_idx.astype(np.int64), np.ascontiguousarray(D[k_idx, v_idx]),
                        N.shape[0])


def target_support(neutral: ArrayLike, targets: ArrayLike, tol: float = 0.0) -> list[NDArray[np.int64]]:
    """For each target, the indices of the vertices it moves (``|P_i - N| > tol``).

    Parameters
    ----------
    neutral : array_like, shape (V, 3)
    targets : array_like, shape (K, V, 3)
        Absolute target poses.
    tol : float, default 0
        Smallest displacement that counts as moving (in the mesh's units).

    Returns
    -------
    list of K ndarrays of int
        Sorted vertex indices, one array per target.

    Examples
    --------
    >>> target_support([[0.0, 0, 0], [1, 0, 0]], [[[0.0, 0, 0], [1, 1, 0]], [[1.0, 0, 0], [1, 0, 0]]])
    [array([1]), array([0])]
    """
    d = blend_shape_deltas(neutral, targets, sparse=True, tol=tol)
    return [d.support(k) for k in range(d.n_targets)]


@kernel
def _sparse_blend_kernel(neutral, indptr, vertex, delta, W, out):  # pragma: no cover
    """out[f] = N + sum_k W[f, k] D_k, visiting only the stored vertices of each D_k."""
    for f in range(W.shape[0]):
        out[f, :, :] = neutral
        for k in range(W.shape[1]):
            w = W[f, k]
            if w == 0.0:
                continue
            for j in range(indptr[k], indptr[k + 1]):
                v = vertex[j]
                out[f, v, 0] += w * delta[j, 0]
                out[f, v, 1] += w * delta[j, 1]
                out[f, v, 2] += w * delta[j, 2]


#: Blend-shape weights: one frame or F frames.
_WEIGHTS = [("K",), ("F", "K")]


def blend_shapes(neutral: ArrayLike, targets: Any, weights: ArrayLike, *,
                 deltas: bool = False) -> FloatArray:
    """Blend shapes ``M = N + sum_i w_i (P_i - N)`` for one or many frames.

    Parameters
    ----------
    neutral : array_like, shape (V, 3)
        The neutral mesh ``N``.
    targets : array_like (K, V, 3), or SparseDeltas
        Absolute target poses ``P_i`` (default); with ``deltas=True`` the deltas
        ``D_i = P_i - N`` instead; or the :class:`SparseDeltas` of
        :func:`blend_shape_deltas`.
    weights : array_like, shape (K,) or (F, K)
        One weight per target, for one frame or for ``F`` frames.  Any real values:
        negative and above one extrapolate.
    deltas : bool, default False
        Whether a dense ``targets`` array holds deltas rather than absolute poses.

    Returns
    -------
    ndarray, shape (V, 3) or (F, V, 3)

    Raises
    ------
    ValueError
        For mismatched topology (targets with another number of vertices), a number of
        weights that differs from the number of targets, or non-finite input.

    Notes
    -----
    For absolute targets the sum is evaluated as ``(1 - sum_i w_i) N + sum_i w_i P_i``,
    the same linear function without forming the deltas each frame; with it zero weights
    give ``N`` and a single weight of one gives ``P_i`` exactly.

    Examples
    --------
    >>> N = [[0.0, 0, 0]]; P = [[[1.0, 0, 0]], [[0, 2.0, 0]]]
    >>> blend_shapes(N, P, [0.5, -1.0])                        # half of one, minus the other
    array([[ 0.5, -2. ,  0. ]])
    >>> blend_shapes(N, P, [[0, 0], [1, 1]]).shape              # two frames at once
    (2, 1, 3)
    """
    N = _positions(neutral, "neutral")
    w = as_float_array(weights, "weights", _WEIGHTS)
    check_weights(w, "weights", nonnegative=False, tol=None)     # free: any finite value
    if isinstance(targets, SparseDeltas):
        K = targets.n_targets
        check_shape(N, "neutral", (targets.n_vertices, 3),
                    why=f" (the sparse deltas were made for {targets.n_vertices} vertices)")
    else:
        T = _targets(N, targets)
        K = T.shape[0]
    check_shape(w, "weights", _WEIGHTS, sizes={"K": K},
                why=f" with one entry per target ({K} targets)")
    W = np.ascontiguousarray(np.atleast_2d(w))
    if isinstance(targets, SparseDeltas):
        out = np.empty((W.shape[0],) + N.shape)
        _sparse_blend_kernel(np.ascontiguousarray(N), targets.indptr, targets.vertex,
                             targets.delta, W, out)
    elif deltas:
        out = (W @ T.reshape(K, -1)).reshape((W.shape[0],) + N.shape) + N
    else:
        out = (W @ T.reshape(K, -1)).reshape((W.shape[0],) + N.shape)
        out += (1.0 - W.sum(axis=1))[:, None, None] * N
    if not np.isfinite(out).all():
        check_finite(T if not isinstance(targets, SparseDeltas) else targets.delta, "targets")
        raise ValueError("blend_shapes: the result is not finite")  # pragma: no cover
    return out[0] if w.ndim == 1 else out


# --------------------------------------------------------------------------------------
# fitting weights to tracked points (face tracking)
# --------------------------------------------------------------------------------------
def _marker_indices(markers: ArrayLike, n_vertices: int) -> NDArray[np.int64]:
    m = as_index_array(markers, "markers", ("M",), at_least={"M": 1}, why=" vertex indices")
    check_index_range(m, "markers", n_vertices, row="marker", item=("vertex", "vertices"))
    return m


def fit_blend_weights(neutral: ArrayLike, targets: ArrayLike, markers: ArrayLike,
                      tracked: ArrayLike, *,
                      bounds: tuple[float, float] = (0.0, 1.0)) -> FloatArray:
    """Blend-shape weights that best explain tracked marker positions (face tracking).

    A tracker sees a few points of the face (markers at known vertices).  The weights
    solve the bounded linear least-squares problem

        minimise  sum_m | N[v_m] + sum_k w_k D_k[v_m] - x_m |^2
        subject to lo <= w_k <= hi,

    with ``D_k = P_k - N``: the blend of :func:`blend_shapes` is linear in ``w``, so the
    markers' residual is ``A w - b`` with the ``K`` columns of ``A`` the targets' deltas
    at the markers (``3 M`` numbers each) and ``b`` the markers' offsets from the neutral.

    Parameters
    ----------
    neutral : array_like, shape (V, 3)
    targets : array_like, shape (K, V, 3)
        Absolute target poses ``P_k``.
    markers : array_like of int, shape (M,)
        The vertex index of each tracked point (0-based).
    tracked : array_like, shape (M, 3) or (F, M, 3)
        The tracked positions of the markers, in the mesh's units and frame; ``F``
        frames are fitted one by one.
    bounds : (float, float), default (0, 1)
        ``(lo, hi)`` with ``lo < hi``, the same for every weight; ``-inf``/``inf`` for
        none.  Trackers keep weights in ``[0, 1]``: outside it a target extrapolates
        into poses no face makes.

    Returns
    -------
    ndarray, shape (K,) or (F, K)

    Raises
    ------
    ValueError
        For mismatched shapes, marker indices that are no vertices, bounds with
        ``lo >= hi`` or NaN, or non-finite input.

    Notes
    -----
    The problem is convex, so its smallest residual is unique; the weights are unique
    when the columns of ``A`` are linearly independent (every target moves some marker,
    and no combination of targets moves the markers the way another does).  Otherwise
    the weights of the unseen directions are not determined and one minimiser is
    returned.  The solver is bounded-variable least squares
    (``scipy.optimize.lsq_linear(method="bvls")``, an active-set method of Stark and
    Parker), exact up to rounding.

    Clipping the unconstrained solution into the bounds is *not* the same: when one
    weight is held at a bound, the others must be fitted again to explain what it
    cannot, which clipping never does (targets overlap: a smile and an open jaw both
    move the mouth corners).

    Examples
    --------
    >>> N = [[0.0, 0, 0]]; P = [[[1.0, 0, 0]], [[1.0, 1, 0]]]
    >>> fit_blend_weights(N, P, [0], [[0.5, -0.5, 0]]).round(6)   # clipped lstsq: [1, 0]
    array([0.5, 0. ])
    >>> fit_blend_weights(N, P, [0], [[0.9, 0.3, 0]]).round(6)
    array([0.6, 0.3])
    """
    from scipy.optimize import lsq_linear   # scipy.optimize costs 0.1 s to import

    N = _positions(neutral, "neutral")
    T = _targets(N, targets)
    check_finite(T, "targets")
    m = _marker_indices(markers, N.shape[0])
    x = as_float_array(tracked, "tracked", [(m.size, 3), ("F", m.size, 3)],
                       why=": one position per marker")
    check_finite(x, "tracked")
    lo, hi = (float(b) for b in bounds)
    if not lo < hi:
        raise ValueError(f"bounds must be (lo, hi) with lo < hi, got {bounds!r}")
    K = T.shape[0]
    A = (T[:, m] - N[m]).reshape(K, -1).T               # (3 M, K)
    B = (x - N[m]).reshape(-1, 3 * m.size)               # (F, 3 M)
    out = np.empty((B.shape[0], K))
    for f, b in enumerate(B):
        if K == 0:
            break
        if np.isinf(lo) and np.isinf(hi):
            out[f] = np.linalg.lstsq(A, b, rcond=None)[0]
        else:
            # (bvls may step over a bound by a rounding error: -1e-16 is no weight)
            out[f] = np.clip(lsq_linear(A, b, bounds=(lo, hi), method="bvls").x, lo, hi)
    return out[0] if x.ndim == 2 else out
