"""Vertex blending (skinning): linear blend skinning and dual-quaternion skinning.

A skinned vertex follows several bones at once.  With bone ``i`` at its current world
transform ``B_i(t)`` and its bind-pose transform ``M_i`` (so ``M_i^-1`` takes the mesh
from model space into the bone's own frame), a vertex ``p`` with weights ``w_i``
(non-negative, summing to one) goes to

* **linear blend skinning (LBS)**: ``u(t) = sum_i w_i B_i(t) M_i^-1 p``, i.e. the
  weighted *matrix* ``sum_i w_i T_i`` applied to ``p``, with ``T_i = B_i(t) M_i^-1``;
* **dual-quaternion skinning (DQS)**: the unit dual quaternions ``q_i`` of the rigid
  ``T_i`` are blended, ``q = sum_i w_i q_i / |sum_i w_i q_i|``, and ``q`` moves ``p``.

A weighted sum of rotation matrices is not a rotation: under a twist of ``theta`` a
vertex weighted 50/50 between two bones is pulled towards the axis, to radius
``r cos(theta/2)`` (the *candy-wrapper* collapse; at 180 degrees the arm pinches to a
point).  A normalised sum of unit dual quaternions is always a rigid motion, so DQS keeps
the radius and the volume.  Because ``q`` and ``-q`` are the same motion but not the same
summand, DQS first flips each bone's dual quaternion into the hemisphere of the vertex's
most heavily weighted bone (the sign correction of Kavan et al., 2008).

Conventions: every ``bone_transforms`` array has shape ``(B, 4, 4)`` and holds
``T_i = B_i(t) M_i^-1`` acting on column vectors ``[x, y, z, 1]``.  Weights come either
**dense**, an array ``(V, B)``, or **sparse** as a tuple ``(indices, weights)`` of
arrays ``(V, K)`` (or a :class:`SparseWeights`): vertex ``v`` is influenced by bones ``indices[v, k]`` with weights
``weights[v, k]`` (the layout of glTF's ``JOINTS_0``/``WEIGHTS_0``).  Zero weights are
ignored, so padding entries may carry any valid bone index.

The loops are numba kernels (:func:`vrmath._kernels.kernel`).  A :class:`Skin` checks
the rest pose and weights once (a problem is explained by :func:`validate_weights`) and
then skins frame after frame; the two functions build one per call.
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._kernels import (BAD_INDEX, BAD_WEIGHT_SUM, NEGATIVE_WEIGHT, NONFINITE, OK, ZERO_BLEND,
                       affine_point, affine_rows, chunk, chunks, cofactor_apply, device, dot4,
                       dq_point, kernel, merge, prange, put3, qrot, row3, unit3)
from ._validate import (WEIGHT_SUM_TOL, as_float_array, as_index_array, as_weights,
                        check_finite, check_index_range, check_same, check_shape,
                        check_unit, check_weights)
from .dualquat import _dq, dq_from_rt
from .quaternion import quat_from_matrix, quat_to_matrix

__all__ = [
    "SparseWeights",
    "Skin",
    "linear_blend_skinning",
    "dual_quaternion_skinning",
    "validate_weights",
    "forward_kinematics",
    "compose_hierarchy",
    "SkinningMethod",
    "SKINNING_METHODS",
    "skinning_method",
    "bind_pose",
    "skinning_transforms",
    "rigid_bone_dual_quaternions",
    "WEIGHT_SUM_TOL",
    "RIGID_TOL",
]

FloatArray = NDArray[np.float64]

#: Largest accepted deviation of a bone matrix's singular values from 1 (and of the
#: departure from orthogonality) before DQS refuses it as scaled or sheared.  Looser
#: than :data:`vrmath._validate.ORTHO_TOL` because glTF stores matrices in float32.
RIGID_TOL = 1e-5

_NO_NORMALS = np.empty((0, 3))


class SparseWeights(NamedTuple):
    """Per-vertex bone influences: ``indices (V, K)`` into the bones, ``weights (V, K)``."""

    indices: NDArray[np.int64]
    weights: FloatArray


# --------------------------------------------------------------------------------------
# weights
# --------------------------------------------------------------------------------------
def validate_weights(weights: Any, n_bones: int | None = None, *, renormalize: bool = False,
                     tol: float = WEIGHT_SUM_TOL, name: str = "weights") -> Any:
    """Check skinning weights: finite, non-negative, valid bones, rows summing to one.

    Parameters
    ----------
    weights : array_like (V, B), or tuple ``(indices (V, K), weights (V, K))``
        Dense or sparse weights (see the module docstring).
    n_bones : int, optional
        Number of bones; dense weights must have this many columns and sparse indices
        must lie in ``[0, n_bones)``.
    renormalize : bool, default False
        If True, divide each row by its sum instead of rejecting sums other than one
        (rows summing to zero are still rejected: such a vertex follows no bone).
    tol : float
        Accepted ``|sum - 1|`` when not renormalising.
    name : str
        Name used in error messages.

    Returns
    -------
    ndarray (V, B) or SparseWeights
        The weights in the form they came in (float64, renormalised if asked).

    Raises
    ------
    ValueError
        For NaN, negative weights, rows not summing to one, bone indices out of range.

    Examples
    --------
    >>> validate_weights([[0.5, 0.5], [1.0, 0.0]])
    array([[0.5, 0.5],
           [1. , 0. ]])
    >>> validate_weights([[2.0, 2.0]], renormalize=True)
    array([[0.5, 0.5]])
    """
    idx, w, dense = as_weights(weights, name, n_bones=n_bones)
    w = check_weights(w, name, indices=None if dense else idx, n_bones=n_bones,
                      tol=None if renormalize else tol, renormalize=renormalize,
                      hint="; pass renormalize=True to divide by the sums")
    return w if dense else SparseWeights(np.ascontiguousarray(idx), w)


def _weights_problem(idx: np.ndarray, w: np.ndarray, dense: bool, n_bones: int,
                     name: str) -> None:
    """Explain a kernel's weight complaint with the detailed message of validate_weights."""
    validate_weights(w if dense else (idx, w), n_bones, name=name)
    raise ValueError(f"{name} are not valid skinning weights")  # pragma: no cover


# --------------------------------------------------------------------------------------
# bone transforms
# --------------------------------------------------------------------------------------
def _bones(bone_transforms: ArrayLike, name: str = "bone_transforms") -> FloatArray:
    T = as_float_array(bone_transforms, name, ("B", 4, 4))
    check_finite(T, name)
    bottom = np.abs(T[:, 3, :] - [0.0, 0.0, 0.0, 1.0]).max(axis=1, initial=0.0)
    if np.any(bottom > 1e-9):
        b = int(np.argmax(bottom))
        raise ValueError(
            f"{name}[{b}] must be an affine transform with bottom row [0, 0, 0, 1], got "
            f"{T[b, 3].tolist()}"
        )
    return np.ascontiguousarray(T)


def rigid_bone_dual_quaternions(bone_transforms: ArrayLike, *, tol: float = RIGID_TOL,
                                name: str = "bone_transforms") -> FloatArray:
    """Unit dual quaternions ``(B, 8)`` of rigid bone matrices; scale or shear is an error.

    The rotation part must have all singular values within ``tol`` of 1 and determinant
    +1; it is then orthonormalised (nearest rotation, from the SVD) so that float32
    rounding in file data does not reach the quaternion.

    Parameters
    ----------
    bone_transforms : array_like, shape (B, 4, 4)
    tol : float
        Accepted deviation of the singular values from 1.

    Returns
    -------
    ndarray, shape (B, 8)

    Raises
    ------
    ValueError
        If a bone scales, shears or mirrors: a dual quaternion is a rotation and a
        translation, nothing else.

    Examples
    --------
    >>> rigid_bone_dual_quaternions(np.eye(4)[None])
    array([[1., 0., 0., 0., 0., 0., 0., 0.]])
    """
    T = _bones(bone_transforms, name)
    A = T[:, :3, :3]
    U, s, Vt = np.linalg.svd(A)
    det = np.linalg.det(A) if len(A) else np.ones(0)
    bad = (np.abs(s - 1.0).max(axis=1, initial=0.0) > tol) | (det < 0)
    if np.any(bad):
        b = int(np.argmax(bad))
        raise ValueError(
            f"{name}[{b}] is not rigid: its 3x3 part has singular values "
            f"{np.round(s[b], 6).tolist()} and determinant {det[b]:.6g} (a rigid bone has "
            f"1, 1, 1 and +1 within {tol:g}); dual quaternions represent rotations and "
            "translations only, so bones with scale, shear or mirroring need "
            "linear_blend_skinning"
        )
    R = U @ Vt
    return dq_from_rt(quat_from_matrix(R), T[:, :3, 3])


def forward_kinematics(parents: ArrayLike, rotations: ArrayLike,
                       translations: ArrayLike) -> FloatArray:
    """World transforms of a bone hierarchy from local rotations and translations.

    Bone ``i`` sits in its parent's frame at offset ``translations[i]`` and is turned by
    ``rotations[i]`` about that point: ``L_i = T(t_i) R(q_i)`` and
    ``G_i = G_parent(i) L_i`` (``G = L`` for a root, whose parent is ``-1``).

    Parameters
    ----------
    parents : array_like of int, shape (B,)
        Parent index of every bone, ``-1`` for roots; any order without cycles.
    rotations : array_like, shape (..., B, 4)
        Local unit quaternions; leading dimensions (e.g. frames) broadcast with those of
        ``translations``.
    translations : array_like, shape (..., B, 3)
        Local offsets from the parent's origin, in the parent's frame.

    Returns
    -------
    ndarray, shape (..., B, 4, 4)
        Bone-to-world (model) matrices ``G_i``.

    Examples
    --------
    >>> q = [[1, 0, 0, 0], [np.sqrt(0.5), 0, 0, np.sqrt(0.5)]]   # elbow bent 90 deg about Z
    >>> G = forward_kinematics([-1, 0], q, [[0, 0, 0], [1, 0, 0]])
    >>> (G[1] @ [1, 0, 0, 1]).round(12)                         # forearm tip, one unit on
    array([1., 1., 0., 1.])
    """
    par = _parents(parents)
    nb = len(par)
    q = as_float_array(rotations, "rotations", (..., nb, 4), why=f" for {nb} bones")
    t = as_float_array(translations, "translations", (..., nb, 3), why=f" for {nb} bones")
    check_finite(q, "rotations")
    check_finite(t, "translations")
    check_unit(q, "rotations")
    lead = np.broadcast_shapes(q.shape[:-2], t.shape[:-2])
    L = np.zeros(lead + (nb, 4, 4))
    L[..., :3, :3] = quat_to_matrix(q)
    L[..., :3, 3] = t
    L[..., 3, 3] = 1.0
    return compose_hierarchy(par, L)


def compose_hierarchy(parents: ArrayLike, local: ArrayLike) -> FloatArray:
    """World matrices of a hierarchy from local ones: ``G_i = G_parent(i) L_i``.

    The one walk over a bone (or scene-node) tree in vrmath: :func:`forward_kinematics`
    and the glTF scene evaluation both call it.  Parents are composed before their
    children whatever the order of the nodes.

    Parameters
    ----------
    parents : array_like of int, shape (B,)
        Parent index of every node, ``-1`` for roots; any order, no cycles.
    local : array_like, shape (..., B, 4, 4)
        Node-to-parent matrices ``L_i``; leading dimensions (e.g. frames) are kept.

    Returns
    -------
    ndarray, shape (..., B, 4, 4)
        Node-to-world matrices ``G_i`` (``G_i = L_i`` for a root).

    Raises
    ------
    ValueError
        For a parent index out of range, a node that is its own parent, or a cycle.

    Examples
    --------
    >>> L = np.stack([np.eye(4)] * 3); L[:, 0, 3] = 1.0        # each node 1 along x
    >>> compose_hierarchy([2, 0, -1], L)[:, 0, 3]              # node 2 is the root
    array([2., 3., 1.])
    """
    par = _parents(parents)
    La = as_float_array(local, "local", (..., len(par), 4, 4), why=f" for {len(par)} parents")
    G = np.empty_like(La)
    for i in _topological_order(par):
        G[..., i, :, :] = La[..., i, :, :] if par[i] < 0 else G[..., par[i], :, :] @ La[..., i, :, :]
    return G


def _parents(parents: ArrayLike) -> NDArray[np.int64]:
    p = as_index_array(parents, "parents", ("B",), why=" (a parent bone index per bone)")
    bad = (p < -1) | (p >= len(p)) | (p == np.arange(len(p)))
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(
            f"parents[{i}] = {p[i]} is not a valid parent: use -1 for a root or the index of "
            f"another bone in 0..{len(p) - 1}"
        )
    return p


def _topological_order(par: NDArray[np.int64]) -> list[int]:
    order: list[int] = []
    state = np.zeros(len(par), dtype=np.int8)  # 0 new, 1 on the current path, 2 done
    for start in range(len(par)):
        path = []
        i = start
        while i >= 0 and state[i] == 0:
            state[i] = 1
            path.append(i)
            i = int(par[i])
        if i >= 0 and state[i] == 1:
            raise ValueError(f"parents has a cycle through bone {i}: a hierarchy must be a tree")
        for j in reversed(path):
            state[j] = 2
            order.append(j)
    return order


def bind_pose(parents: ArrayLike, rotations: ArrayLike,
              translations: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Bind (rest) pose of a skeleton: world matrices ``M_i`` and their inverses.

    Parameters
    ----------
    parents, rotations, translations
        The rest pose, as for :func:`forward_kinematics` (without leading dimensions).

    Returns
    -------
    bind : ndarray, shape (B, 4, 4)
        ``M_i``, bone-to-model in the pose the mesh was modelled in.
    inverse_bind : ndarray, shape (B, 4, 4)
        ``M_i^-1``, what glTF calls the inverse bind matrices.

    Examples
    --------
    >>> M, Minv = bind_pose([-1, 0], [[1, 0, 0, 0]] * 2, [[0, 0, 0], [1, 0, 0]])
    >>> Minv[1][:3, 3]
    array([-1.,  0.,  0.])
    """
    M = forward_kinematics(parents, rotations, translations)
    return M, np.linalg.inv(M)


def skinning_transforms(pose: ArrayLike, inverse_bind: ArrayLike) -> FloatArray:
    """``T_i = B_i M_i^-1``: the per-bone matrices that skinning applies to rest vertices.

    Parameters
    ----------
    pose : array_like, shape (..., B, 4, 4)
        Current bone-to-model matrices ``B_i`` (from :func:`forward_kinematics`).
    inverse_bind : array_like, shape (B, 4, 4)

    Returns
    -------
    ndarray, shape (..., B, 4, 4)

    Examples
    --------
    >>> skinning_transforms(np.eye(4)[None], np.eye(4)[None]).shape
    (1, 4, 4)
    """
    P = as_float_array(pose, "pose", shape=(..., 4, 4))
    Mi = as_float_array(inverse_bind, "inverse_bind", shape=(..., 4, 4))
    check_finite(P, "pose")
    check_finite(Mi, "inverse_bind")
    return P @ Mi


# --------------------------------------------------------------------------------------
# kernels
# --------------------------------------------------------------------------------------
@kernel
def _bones_ok(T):  # pragma: no cover - compiled
    """True if every bone matrix is finite with bottom row [0, 0, 0, 1] (to 1e-9)."""
    for b in range(T.shape[0]):
        for i in range(4):
            for j in range(4):
                if not abs(T[b, i, j]) < np.inf:
                    return False
            if abs(T[b, 3, i] - (1.0 if i == 3 else 0.0)) > 1e-9:
                return False
    return True


#: vertices per block of the blocked kernels: their scratch stays in L1 cache
_BLOCK = 256


@kernel(contract=True, parallel=True)
def _lbs_by_bone_kernel(PT, WT, T, out):  # pragma: no cover - compiled
    """u = sum_b w_b (T_b p) bone by bone over blocks of vertices, for few bones.

    The rest pose and weights come transposed, ``PT (3, V)`` and ``WT (B, V)``, so the
    inner loop over a block's vertices reads and writes contiguous columns: no branches,
    the bone's matrix in registers, and the compiler vectorises it.  The block is then
    interleaved into ``out (V, 3)``.
    """
    n_vertices = PT.shape[1]
    nb = (n_vertices + _BLOCK - 1) // _BLOCK
    nc = chunks(n_vertices)
    for c in prange(nc):
        first, last = chunk(c, nc, nb)
        ax, ay, az = np.empty(_BLOCK), np.empty(_BLOCK), np.empty(_BLOCK)
        for blk in range(first, last):
            s = blk * _BLOCK
            n = min(_BLOCK, n_vertices - s)
            xs, ys, zs = PT[0, s:s + n], PT[1, s:s + n], PT[2, s:s + n]
            for b in range(WT.shape[0]):
                M = affine_rows(T, b)
                ws = WT[b, s:s + n]
                if b == 0:
                    for i in range(n):
                        w = ws[i]
                        u = affine_point(M, xs[i], ys[i], zs[i])
                        ax[i], ay[i], az[i] = w * u[0], w * u[1], w * u[2]
                else:
                    for i in range(n):
                        w = ws[i]
                        u = affine_point(M, xs[i], ys[i], zs[i])
                        ax[i] += w * u[0]
                        ay[i] += w * u[1]
                        az[i] += w * u[2]
            for i in range(n):
                put3(out, s + i, (ax[i], ay[i], az[i]))
    return OK


@device
def _sum_status(total, tol):
    if abs(total - 1.0) <= tol:
        return OK
    return NONFINITE if total != total else BAD_WEIGHT_SUM


@device
def _influence(idx, W, v, k, n_bones):
    """Influence ``k`` of vertex ``v``, checked: ``(w, b, status)``.

    The one check of a vertex's influences, for LBS and DQS alike.  A negative weight
    sets the status; a bone outside ``[0, n_bones)`` (``n_bones >= 1``) too, unless its
    weight is zero (glTF's padding may carry any index), and is replaced by ``(0, 0)``
    so that no bone is read out of range.  Zero weights are returned as they are: adding
    ``0 T_b`` costs less than a branch the processor cannot predict.
    """
    w = W[v, k]
    b = idx[v, k]
    # comparisons combined as numbers, not by `and`/`or`/`not`: the compiler then selects
    # instead of branching (which slots are padding is not predictable), 1.15-1.2x faster
    # at 4 influences; `(w != 0) > inside` is "w != 0 and not inside"
    inside = (b >= 0) & (b < n_bones)
    s = (NEGATIVE_WEIGHT if w < 0.0 else OK) | (BAD_INDEX if (w != 0.0) > inside else OK)
    return (w if inside else 0.0), (b if inside else 0), s


#: The zero 3x4 matrix (12-tuple, rows) that LBS blends into.
_ZERO12 = (0.0,) * 12


@device
def _add_matrix(m, w, T, b):
    """``m + w [R t]_b``: LBS blends the bone matrices (3x4, rows) by weight."""
    M = affine_rows(T, b)
    return (m[0] + w * M[0], m[1] + w * M[1], m[2] + w * M[2], m[3] + w * M[3],
            m[4] + w * M[4], m[5] + w * M[5], m[6] + w * M[6], m[7] + w * M[7],
            m[8] + w * M[8], m[9] + w * M[9], m[10] + w * M[10], m[11] + w * M[11])


@kernel(contract=True, parallel=True)
def _lbs_kernel(P, N, idx, W, T, tol, with_normals, out_p, out_n):  # pragma: no cover
    """u = (sum_k w_k [R t]_k) p vertex by vertex; normals by the cofactor matrix of the
    blend.

    Blending the 12 matrix entries first and applying the blend once costs 48 + 12
    multiply-adds for 4 influences (against 4 x 15 applying each bone), reads each
    bone's rows as 12 contiguous numbers, and gives the normals' matrix for free.  The
    weights are checked on the way (the status says what is wrong).
    """
    n_bones = T.shape[0]
    n = P.shape[0]
    if n_bones == 0:  # no weights can sum to one
        return OK if n == 0 else BAD_WEIGHT_SUM
    nc = chunks(n)
    status = np.zeros(nc, np.int64)
    for c in prange(nc):
        start, stop = chunk(c, nc, n)
        for v in range(start, stop):
            m = _ZERO12
            total = 0.0
            bad = OK
            for k in range(idx.shape[1]):
                w, b, s = _influence(idx, W, v, k, n_bones)
                bad |= s
                total += w
                m = _add_matrix(m, w, T, b)
            bad |= _sum_status(total, tol)
            if bad != OK:
                status[c] = bad
                break
            x, y, z = row3(P, v)
            put3(out_p, v, affine_point(m, x, y, z))
            if with_normals:
                put3(out_n, v, unit3(cofactor_apply(m, row3(N, v))))
    return merge(status)


#: With at most this many bones LBS goes bone by bone (:func:`_lbs_by_bone_kernel`);
#: with more, vertex by vertex over each vertex's few influences.
_BY_BONE = 4


@device
def _dq_part(Q, b, part):
    """Real (``part`` 0) or dual (1) part of the dual quaternion ``Q[b]`` (rows
    ``[real wxyz, dual wxyz]``)."""
    o = 4 * part
    return Q[b, o], Q[b, o + 1], Q[b, o + 2], Q[b, o + 3]


@device
def _hemisphere_dot(qb, qd):
    """``qb . qd``, or for rotations exactly half a turn apart (dot 0, no hemisphere is
    nearer) the product of their first non-zero entries: it still flips with the sign of
    either quaternion, so the blend does not depend on those signs."""
    dot = dot4(qb, qd)
    if dot == 0.0:
        fb = 0
        while fb < 3 and qb[fb] == 0.0:
            fb += 1
        fd = 0
        while fd < 3 and qd[fd] == 0.0:
            fd += 1
        dot = qb[fb] * qd[fd]
    return dot


@kernel(contract=True, parallel=True)
def _dq_blend_kernel(P, N, idx, W, Q, tol, with_normals, out_p, out_n):  # pragma: no cover
    """DQS: q = sum_k s_k w_k q_k, s_k = sign(q_k . q_dominant), made unit, applied to p.

    Over blocks of vertices in two passes: the first gathers each vertex's bones and
    sums them (branchy: weights are checked on the way) into scratch columns, the second
    normalises the blends and moves the points, a loop over local columns without
    gathers or branches that the compiler vectorises.
    """
    n_bones = Q.shape[0]
    n_vertices = P.shape[0]
    nb = (n_vertices + _BLOCK - 1) // _BLOCK
    nc = chunks(n_vertices)
    status = np.zeros(nc, np.int64)
    for c in prange(nc):
        first, last = chunk(c, nc, nb)
        S = np.empty((11, _BLOCK))   # per vertex: the blend (8) and the rest position (3)
        O = np.empty((3, _BLOCK))    # the moved positions
        for blk in range(first, last):
            s0 = blk * _BLOCK
            n = min(_BLOCK, n_vertices - s0)
            bad = OK
            for i in range(n):
                v = s0 + i
                # the dominant bone of this vertex sets the hemisphere for all the others
                dominant, heaviest = 0, -1.0
                for k in range(idx.shape[1]):
                    if W[v, k] > heaviest:
                        heaviest = W[v, k]
                        dominant = k
                d = idx[v, dominant]
                if d < 0 or d >= n_bones:
                    bad = BAD_INDEX
                    break
                qd = _dq_part(Q, d, 0)
                r = (0.0, 0.0, 0.0, 0.0)
                e = (0.0, 0.0, 0.0, 0.0)
                total = 0.0
                for k in range(idx.shape[1]):
                    w, b, s = _influence(idx, W, v, k, n_bones)
                    bad |= s
                    if w == 0.0:
                        continue
                    total += w
                    qr, qe = _dq_part(Q, b, 0), _dq_part(Q, b, 1)
                    if _hemisphere_dot(qr, qd) < 0.0:
                        w = -w
                    r = (r[0] + w * qr[0], r[1] + w * qr[1], r[2] + w * qr[2], r[3] + w * qr[3])
                    e = (e[0] + w * qe[0], e[1] + w * qe[1], e[2] + w * qe[2], e[3] + w * qe[3])
                bad |= _sum_status(total, tol)
                if bad == OK and dot4(r, r) < 1e-24:
                    bad = ZERO_BLEND  # pragma: no cover - the sign correction prevents it
                if bad != OK:
                    break
                for j in range(4):
                    S[j, i] = r[j]
                    S[4 + j, i] = e[j]
                for j in range(3):
                    S[8 + j, i] = P[v, j]
            if bad != OK:
                status[c] = bad
                break
            for i in range(n):
                # unit dual quaternion: |real| = 1 and dual orthogonal to real; then the
                # point map (local columns in and out: the compiler vectorises this loop)
                r = (S[0, i], S[1, i], S[2, i], S[3, i])
                inv = 1.0 / math.sqrt(dot4(r, r))
                r = (r[0] * inv, r[1] * inv, r[2] * inv, r[3] * inv)
                e = (S[4, i] * inv, S[5, i] * inv, S[6, i] * inv, S[7, i] * inv)
                along = dot4(r, e)
                e = (e[0] - along * r[0], e[1] - along * r[1], e[2] - along * r[2],
                     e[3] - along * r[3])
                u = dq_point(r, e, (S[8, i], S[9, i], S[10, i]))
                O[0, i] = u[0]
                O[1, i] = u[1]
                O[2, i] = u[2]
            for i in range(n):
                put3(out_p, s0 + i, (O[0, i], O[1, i], O[2, i]))
            if with_normals:
                for i in range(n):
                    r = (S[0, i], S[1, i], S[2, i], S[3, i])
                    inv = 1.0 / math.sqrt(dot4(r, r))
                    r = (r[0] * inv, r[1] * inv, r[2] * inv, r[3] * inv)
                    put3(out_n, s0 + i, qrot(r, row3(N, s0 + i), 1.0))
    return merge(status)


# --------------------------------------------------------------------------------------
# skinning
# --------------------------------------------------------------------------------------
def _rest(vertices: ArrayLike, normals: ArrayLike | None) -> tuple[FloatArray, FloatArray | None]:
    P = as_float_array(vertices, "vertices", ("V", 3))
    check_finite(P, "vertices")
    N = None
    if normals is not None:
        N = as_float_array(normals, "normals")
        check_same(N, P, "normals", "vertices")
        check_finite(N, "normals")
        N = np.ascontiguousarray(N)
    return np.ascontiguousarray(P), N


def _raise_weights(status: int, idx, w, dense, n_bones) -> None:
    if status & (NEGATIVE_WEIGHT | BAD_WEIGHT_SUM | BAD_INDEX | NONFINITE):
        _weights_problem(idx, w, dense, n_bones, "weights")


def _lbs(P, N, idx, w, dense, T):
    """Positions (and normals if ``N``) by :func:`_lbs_kernel`, weights checked on the way."""
    out_p = np.empty_like(P)
    out_n = np.empty_like(P) if N is not None else _NO_NORMALS
    status = _lbs_kernel(P, N if N is not None else out_n, idx, w, T, WEIGHT_SUM_TOL,
                         N is not None, out_p, out_n)
    if status != OK:
        _raise_weights(status, idx, w, dense, T.shape[0])
        raise ValueError("linear_blend_skinning produced non-finite positions")
    return (out_p, out_n) if N is not None else out_p


def _bone_dqs(bone_transforms: ArrayLike, rigid_tol: float, check) -> FloatArray:
    """Unit dual quaternions (B, 8) of the bones, given as matrices or dual quaternions;
    ``check(T)`` validates the matrices (or identities standing in for their count)."""
    bt = as_float_array(bone_transforms, "bone_transforms")
    if bt.ndim == 2 and bt.shape[-1] == 8:
        Q = _dq(bt, "bone_transforms", unit=True)
        check(np.broadcast_to(np.eye(4), (len(Q), 4, 4)))
    else:
        Q = rigid_bone_dual_quaternions(check(bt), tol=rigid_tol)
    return np.ascontiguousarray(Q)


def _dqs(P, N, idx, w, dense, Q):
    """Positions (and normals if ``N``) by :func:`_dq_blend_kernel`, in one pass."""
    out_p = np.empty_like(P)
    out_n = np.empty_like(P) if N is not None else _NO_NORMALS
    status = _dq_blend_kernel(P, N if N is not None else out_n, idx, w, Q, WEIGHT_SUM_TOL,
                              N is not None, out_p, out_n)
    if status & ZERO_BLEND:  # pragma: no cover - the sign correction prevents it
        raise ValueError("the blended dual quaternion of a vertex is zero")
    if status != OK:
        _raise_weights(status, idx, w, dense, Q.shape[0])
        raise ValueError("dual_quaternion_skinning produced non-finite positions")
    return (out_p, out_n) if N is not None else out_p


class Skin:
    """A mesh bound to its bones, checked and laid out once, then skinned frame by frame.

    The rest pose, the weights and the normals do not change while a model animates;
    only the bone transforms do.  A ``Skin`` validates them once (the checks of
    :func:`validate_weights`), keeps each vertex's non-zero influences only and, for
    rigs of at most four bones, a transposed copy that the LBS kernel streams through.
    Each :meth:`lbs` or :meth:`dqs` call then checks only the bone transforms.  This is
    what a slider or an animation loop should hold on to; :func:`linear_blend_skinning`
    and :func:`dual_quaternion_skinning` build one per call.

    Parameters
    ----------
    vertices : array_like, shape (V, 3)
        Rest-pose (bind-pose) positions in model coordinates.
    weights : array_like (V, B), or tuple ``(indices (V, K), weights (V, K))``
        Non-negative weights summing to 1 per vertex (see the module docstring).
    normals : array_like, shape (V, 3), optional
        Rest-pose unit normals; if given, :meth:`lbs` and :meth:`dqs` return skinned
        normals too.

    Attributes
    ----------
    n_vertices : int
    n_bones : int
        Bones the weights refer to: the columns of dense weights, or the highest index
        used plus one for sparse weights (a frame may pass more bones than that).

    Raises
    ------
    ValueError
        For weights of the wrong shape, negative, not summing to 1, negative bone
        indices, or non-finite input.

    Examples
    --------
    >>> skin = Skin([[1.0, 0, 0]], [[0.5, 0.5]])
    >>> T = np.stack([np.eye(4), np.eye(4)]); T[1, :3, 3] = [0, 2, 0]   # bone 1 lifted 2
    >>> skin.lbs(T)
    array([[1., 1., 0.]])
    """

    def __init__(self, vertices: ArrayLike, weights: Any, *, normals: ArrayLike | None = None):
        self._P, self._N = _rest(vertices, normals)
        idx, w, dense = as_weights(weights, n_vertices=self._P.shape[0])
        validate_weights(w if dense else (idx, w), w.shape[1] if dense else None)
        used = w != 0
        self.n_vertices = self._P.shape[0]
        self.n_bones = int(w.shape[1] if dense else idx[used].max(initial=-1) + 1)
        self._dense = dense
        # each vertex's non-zero influences first (a stable sort keeps their order, so
        # the dominant bone of DQS is the same), trailing all-zero columns dropped
        order = np.argsort(~used, axis=1, kind="stable")[:, :max(int(used.sum(axis=1).max(initial=0)), 1)]
        self._idx = np.ascontiguousarray(np.take_along_axis(idx, order, axis=1))
        self._w = np.ascontiguousarray(np.take_along_axis(w, order, axis=1))
        by_bone = self.n_bones <= _BY_BONE and self._N is None
        self._WT = np.zeros((self.n_bones if by_bone else 0, self.n_vertices))
        if by_bone:
            rows = np.broadcast_to(np.arange(self.n_vertices)[:, None], idx.shape)
            np.add.at(self._WT, (idx[used], rows[used]), w[used])
        self._PT = np.ascontiguousarray(self._P.T) if by_bone else None

    def _bones(self, bone_transforms: ArrayLike) -> FloatArray:
        """The frame's bone matrices, checked against this skin (cheap for float arrays)."""
        T = bone_transforms
        if not (isinstance(T, np.ndarray) and T.dtype == np.float64 and T.ndim == 3
                and T.shape[1:] == (4, 4) and _bones_ok(T)):
            T = _bones(bone_transforms)      # explains what is wrong, or converts
        n = T.shape[0]
        if (n != self.n_bones) if self._dense else (n < self.n_bones):
            if self._dense:  # the skin keeps the non-zero columns only: its dense shape
                check_shape(np.broadcast_to(0.0, (self.n_vertices, self.n_bones)), "weights",
                            ("V", "B"), sizes={"B": n},
                            why=f" with one column per bone ({n} bone transforms)")
            check_index_range(self._idx, "weights", n, used=self._w != 0, row="vertex",
                              item=("bone", "bones"))
        return T

    def lbs(self, bone_transforms: ArrayLike):
        """Linear blend skinning of this mesh for one frame.

        Parameters
        ----------
        bone_transforms : array_like, shape (B, 4, 4)
            ``T_i = B_i(t) M_i^-1`` (any affine matrices).

        Returns
        -------
        positions : ndarray, shape (V, 3)
        normals : ndarray, shape (V, 3)
            Only if the skin has normals.
        """
        T = self._bones(bone_transforms)
        if self._PT is None:
            return _lbs(self._P, self._N, self._idx, self._w, False, T)
        out_p = np.empty((self.n_vertices, 3))
        _lbs_by_bone_kernel(self._PT, self._WT, T, out_p)
        return out_p

    def deform(self, bone_transforms: ArrayLike, method: str = "lbs"):
        """One frame by the registered skinning ``method`` (see :data:`SKINNING_METHODS`).

        Returns
        -------
        positions : ndarray, shape (V, 3)
        normals : ndarray, shape (V, 3)
            Only if the skin has normals.
        """
        return getattr(self, skinning_method(method).skin_method)(bone_transforms)

    def dqs(self, bone_transforms: ArrayLike, *, rigid_tol: float = RIGID_TOL):
        """Dual-quaternion skinning of this mesh for one frame.

        Parameters
        ----------
        bone_transforms : array_like, shape (B, 4, 4) or (B, 8)
            Rigid ``T_i``, or their unit dual quaternions (either sign).
        rigid_tol : float
            Tolerance for the rigidity check of the bones (see :data:`RIGID_TOL`).

        Returns
        -------
        positions : ndarray, shape (V, 3)
        normals : ndarray, shape (V, 3)
            Only if the skin has normals.
        """
        Q = _bone_dqs(bone_transforms, rigid_tol, self._bones)
        return _dqs(self._P, self._N, self._idx, self._w, False, Q)


def linear_blend_skinning(vertices: ArrayLike, weights: Any, bone_transforms: ArrayLike, *,
                          normals: ArrayLike | None = None):
    """Linear blend skinning: ``u = (sum_i w_i T_i) p`` for every vertex.

    For many frames of one mesh, build a :class:`Skin` once and call its ``lbs``.

    Parameters
    ----------
    vertices : array_like, shape (V, 3)
        Rest-pose (bind-pose) positions in model coordinates.
    weights : array_like (V, B), or tuple ``(indices (V, K), weights (V, K))``
        Non-negative weights summing to 1 per vertex (see :func:`validate_weights`).
    bone_transforms : array_like, shape (B, 4, 4)
        ``T_i = B_i(t) M_i^-1``, current bone matrix times inverse bind matrix (any affine
        matrices; scale and shear are fine for LBS).
    normals : array_like, shape (V, 3), optional
        Rest-pose unit normals.  If given, skinned normals are returned as well: they are
        transformed by the cofactor matrix of the blended 3x3 matrix (``det(A) A^-T``,
        correct under non-uniform scale) and re-normalised.

    Returns
    -------
    positions : ndarray, shape (V, 3)
    normals : ndarray, shape (V, 3)
        Only if ``normals`` was given.

    Raises
    ------
    ValueError
        For weights of the wrong shape, negative, not summing to 1, bone indices out of
        range, non-finite input, or bone matrices that are not affine.

    Examples
    --------
    >>> T = np.stack([np.eye(4), np.eye(4)]); T[1, :3, 3] = [0, 2, 0]   # bone 1 lifted 2
    >>> linear_blend_skinning([[1.0, 0, 0]], [[0.5, 0.5]], T)          # halfway up
    array([[1., 1., 0.]])
    >>> linear_blend_skinning([[1.0, 0, 0]], ([[1, 0]], [[1.0, 0.0]]), T)  # sparse form
    array([[1., 2., 0.]])
    """
    P, N = _rest(vertices, normals)
    T = _bones(bone_transforms)
    idx, w, dense = as_weights(weights, n_vertices=P.shape[0], n_bones=T.shape[0])
    return _lbs(P, N, idx, w, dense, T)


def dual_quaternion_skinning(vertices: ArrayLike, weights: Any, bone_transforms: ArrayLike, *,
                             normals: ArrayLike | None = None, rigid_tol: float = RIGID_TOL):
    """Dual-quaternion skinning (Kavan et al. 2008): blend rigid motions, not matrices.

    For many frames of one mesh, build a :class:`Skin` once and call its ``dqs``.

    For every vertex: take the unit dual quaternions ``q_i`` of its bones' rigid
    ``T_i``, flip those with ``q_i . q_d < 0`` where ``d`` is the vertex's dominant
    (most heavily weighted) bone, form ``sum_i w_i q_i``, normalise it
    (:func:`vrmath.dualquat.dq_normalize`) and move the vertex with it
    (:func:`vrmath.dualquat.dq_transform_points`).  Normals are rotated by the real part.

    Parameters
    ----------
    vertices : array_like, shape (V, 3)
    weights : array_like (V, B), or tuple ``(indices (V, K), weights (V, K))``
    bone_transforms : array_like, shape (B, 4, 4) or (B, 8)
        Rigid ``T_i = B_i(t) M_i^-1`` (rotation + translation), or directly their unit
        dual quaternions ``[real wxyz, dual wxyz]`` (either sign: the result is the same).
    normals : array_like, shape (V, 3), optional
        If given, skinned normals are returned as well.
    rigid_tol : float
        Tolerance for the rigidity check of the bones (see :data:`RIGID_TOL`).

    Returns
    -------
    positions : ndarray, shape (V, 3)
    normals : ndarray, shape (V, 3)
        Only if ``normals`` was given.

    Raises
    ------
    ValueError
        As :func:`linear_blend_skinning`, and for bones with scale, shear or mirroring.

    Examples
    --------
    A 50/50 vertex between a still bone and one twisted half a turn about X stays on
    its circle (LBS would pull it onto the axis):

    >>> T = np.stack([np.eye(4), np.diag([1.0, -1.0, -1.0, 1.0])])
    >>> dual_quaternion_skinning([[0.0, 1.0, 0.0]], [[0.5, 0.5]], T).round(12) + 0.0
    array([[0., 0., 1.]])
    >>> linear_blend_skinning([[0.0, 1.0, 0.0]], [[0.5, 0.5]], T) + 0.0
    array([[0., 0., 0.]])
    """
    P, N = _rest(vertices, normals)
    Q = _bone_dqs(bone_transforms, rigid_tol, _bones)
    idx, w, dense = as_weights(weights, n_vertices=P.shape[0], n_bones=len(Q))
    return _dqs(P, N, idx, w, dense, Q)


class SkinningMethod(NamedTuple):
    """One skinning method, registered once in :data:`SKINNING_METHODS`.

    Attributes
    ----------
    name : str
        Short name, as passed around (``"lbs"``).
    title : str
        For plots and tables.
    function : callable
        ``function(vertices, weights, bone_transforms, *, normals=None)``.
    skin_method : str
        The :class:`Skin` method that does the same frame by frame.
    """

    name: str
    title: str
    function: Any
    skin_method: str


#: Every skinning method by name; a new method is one more entry (and its functions).
SKINNING_METHODS: dict[str, SkinningMethod] = {
    "lbs": SkinningMethod("lbs", "linear blend skinning (LBS)", linear_blend_skinning, "lbs"),
    "dqs": SkinningMethod("dqs", "dual-quaternion skinning (DQS)", dual_quaternion_skinning,
                          "dqs"),
}


def skinning_method(method: str) -> SkinningMethod:
    """The registered :class:`SkinningMethod` called ``method``; a clear error otherwise.

    Returns
    -------
    SkinningMethod

    Examples
    --------
    >>> skinning_method("dqs").title
    'dual-quaternion skinning (DQS)'
    """
    m = SKINNING_METHODS.get(method) if isinstance(method, str) else None
    if m is None:
        names = " or ".join(repr(k) for k in SKINNING_METHODS)
        raise ValueError(f"method must be {names}, got {method!r}")
    return m
