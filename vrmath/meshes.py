"""Triangle meshes: measurements and the blend-shape model.

* :func:`mesh_volume`, :func:`vertex_normals` — measurements of triangle meshes;
* :class:`FaceModel` — a neutral mesh with named blend-shape targets of its topology.

The course's own meshes (the two-bone arm, the procedural face) are in
:mod:`vrmath.course`.  Triangles are counter-clockwise seen from outside.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._kernels import kernel
from ._validate import as_float_array, as_index_array, check_finite, check_index_range

__all__ = [
    "FaceModel",
    "mesh_volume",
    "vertex_normals",
]

FloatArray = NDArray[np.float64]


def _faces(faces: ArrayLike, n_vertices: int) -> NDArray[np.int64]:
    f = as_index_array(faces, "faces", ("F", 3), why=" (three vertex indices per triangle)")
    check_index_range(f, "faces", n_vertices, row="face", item=("vertex", "vertices"))
    return f


def mesh_volume(vertices: ArrayLike, faces: ArrayLike) -> float | FloatArray:
    """Enclosed volume of a closed, outward-oriented triangle mesh (divergence theorem).

    ``V = 1/6 sum_f p_a . (p_b x p_c)`` over the triangles ``(a, b, c)``.

    Parameters
    ----------
    vertices : array_like, shape (..., V, 3)
        One mesh, or several poses of it (leading dimensions).
    faces : array_like of int, shape (F, 3)

    Returns
    -------
    float or ndarray, shape (...)

    Examples
    --------
    >>> cube_corner = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]          # a tetrahedron
    >>> round(mesh_volume(cube_corner, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]), 12)
    0.166666666667
    """
    P = as_float_array(vertices, "vertices", (..., "V", 3))
    check_finite(P, "vertices")
    f = _faces(faces, P.shape[-2])
    a, b, c = P[..., f[:, 0], :], P[..., f[:, 1], :], P[..., f[:, 2], :]
    vol = np.einsum("...i,...i->...", a, np.cross(b, c)).sum(axis=-1) / 6.0
    return float(vol) if np.ndim(vol) == 0 else vol


def vertex_normals(vertices: ArrayLike, faces: ArrayLike) -> FloatArray:
    """Area-weighted unit vertex normals of a triangle mesh.

    Each triangle ``(a, b, c)`` adds ``(p_b - p_a) x (p_c - p_a)`` (twice its area times
    its unit normal) to its three vertices; the sums are then normalised.

    Parameters
    ----------
    vertices : array_like, shape (V, 3)
    faces : array_like of int, shape (F, 3)
        Counter-clockwise seen from the side the normals should point to.

    Returns
    -------
    ndarray, shape (V, 3)
        Vertices in no triangle, or only in triangles of zero area, get a zero vector.

    Notes
    -----
    The sums run in a compiled loop (:func:`vrmath._kernels.kernel`), one pass over the
    triangles: about 1 ms for the 52,000 triangles of the ICT head, against about 22 ms
    for ``np.add.at`` and 13 ms for ``np.bincount`` (the live face scene recomputes them
    every frame).

    Examples
    --------
    >>> vertex_normals([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])[0]
    array([0., 0., 1.])
    """
    P = np.ascontiguousarray(as_float_array(vertices, "vertices", ("V", 3)))
    check_finite(P, "vertices")
    f = np.ascontiguousarray(_faces(faces, P.shape[0]))
    out = np.zeros_like(P)
    _vertex_normals_kernel(P, f, out)
    return out


@kernel
def _vertex_normals_kernel(P, faces, out):  # pragma: no cover - compiled
    """out[v] = normalised sum over the triangles at v of (p_b - p_a) x (p_c - p_a)."""
    for t in range(faces.shape[0]):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        ux, uy, uz = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
        vx, vy, vz = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        for v in (a, b, c):
            out[v, 0] += nx
            out[v, 1] += ny
            out[v, 2] += nz
    for v in range(out.shape[0]):
        length = math.sqrt(out[v, 0] * out[v, 0] + out[v, 1] * out[v, 1] + out[v, 2] * out[v, 2])
        if length > 0.0:
            out[v, 0] /= length
            out[v, 1] /= length
            out[v, 2] /= length


@dataclass
class FaceModel:
    """A neutral mesh with named blend-shape targets of the same topology.

    Attributes
    ----------
    neutral : ndarray (V, 3)
    faces : ndarray (F, 3)
    names : list of str
        Target names (ARKit-style, as in the ICT FaceKit).
    targets : ndarray (K, V, 3)
        Absolute target poses ``P_i``; ``targets - neutral`` are the deltas.
    """

    neutral: FloatArray
    faces: NDArray[np.int64]
    names: list[str]
    targets: FloatArray

    @property
    def deltas(self) -> FloatArray:
        """``P_i - N``, shape ``(K, V, 3)``."""
        return self.targets - self.neutral
