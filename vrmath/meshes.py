"""Procedural meshes for the lectures, and small mesh measurements.

* :func:`two_bone_arm` — the skinned arm (a capped cylinder along ``+X`` with an
  upper arm and a forearm; defined in :mod:`vrmath.skinning`, re-exported here);
* :func:`procedural_face` — a small face-like head with a few blend-shape targets, for
  the morphing lecture when the ICT FaceKit data (``../shared/data/face``) is absent;
* :func:`mesh_volume`, :func:`vertex_normals` — measurements of triangle meshes.

Coordinates follow the course: right-handed, **Y up**; the face looks along ``+Z``
(towards a default camera).  Triangles are counter-clockwise seen from outside.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._kernels import kernel
from ._validate import as_float_array, check_finite
from .skinning import TwoBoneArm, two_bone_arm

__all__ = [
    "TwoBoneArm",
    "two_bone_arm",
    "FaceModel",
    "procedural_face",
    "mesh_volume",
    "vertex_normals",
]

FloatArray = NDArray[np.float64]


def _faces(faces: ArrayLike, n_vertices: int) -> NDArray[np.int64]:
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or (f.size and f.dtype.kind not in "iu"):
        raise ValueError(f"faces must be an integer array of shape (F, 3), got {f.shape} {f.dtype}")
    if f.size and (f.min() < 0 or f.max() >= n_vertices):
        raise ValueError(
            f"faces refer to vertices {f.min()}..{f.max()}, but there are {n_vertices} vertices"
        )
    return f.astype(np.int64, copy=False)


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
    P = as_float_array(vertices, "vertices", last=3)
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
    P = np.ascontiguousarray(as_float_array(vertices, "vertices", last=3))
    if P.ndim != 2:
        raise ValueError(f"vertices must have shape (V, 3), got {P.shape}")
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


def _bump(P: FloatArray, centre: ArrayLike, radius: float) -> FloatArray:
    """A smooth bump, 1 at ``centre`` and exactly 0 beyond ``radius`` (compact support)."""
    d = np.linalg.norm(P - np.asarray(centre, dtype=float), axis=1) / radius
    u = np.clip(1.0 - d * d, 0.0, None)
    return u * u * u


def procedural_face(n_lat: int = 48, n_lon: int = 64) -> FaceModel:
    """A face-like head (a flattened ellipsoid, 0.1 m tall) with six blend-shape targets.

    Targets, each moving only the vertices near one feature (compact support):
    ``jawOpen`` (the lower face swings down and back), ``mouthSmile_L``/``_R`` (a mouth
    corner moves up and out), ``eyeBlink_L``/``_R`` (the upper eyelid region moves down),
    ``browInnerUp`` (the inner brows rise).  "Left" is the face's own left, i.e. ``+X``
    (the face looks along ``+Z``).

    Parameters
    ----------
    n_lat, n_lon : int
        Rings from chin to crown (at least 4) and vertices per ring (at least 6).

    Returns
    -------
    FaceModel

    Examples
    --------
    >>> face = procedural_face(16, 24)
    >>> face.neutral.shape, face.targets.shape, face.names[0]
    ((362, 3), (6, 362, 3), 'jawOpen')
    """
    if int(n_lat) != n_lat or n_lat < 4 or int(n_lon) != n_lon or n_lon < 6:
        raise ValueError(f"need integers n_lat >= 4 and n_lon >= 6, got {n_lat!r}, {n_lon!r}")
    n_lat, n_lon = int(n_lat), int(n_lon)
    semi = np.array([0.075, 0.1, 0.09]) / 2          # half width, height, depth
    polar = np.linspace(0.0, np.pi, n_lat + 1)[1:-1]          # from the crown down
    azim = 2.0 * np.pi * np.arange(n_lon) / n_lon
    sp, cp = np.sin(polar)[:, None], np.cos(polar)[:, None]
    ring = np.stack([sp * np.sin(azim), cp * np.ones_like(azim), sp * np.cos(azim)], -1)
    P = np.concatenate([[[0.0, 1.0, 0.0]], ring.reshape(-1, 3), [[0.0, -1.0, 0.0]]]) * semi
    top, bottom = 0, len(P) - 1
    a = np.arange(n_lon)
    b = (a + 1) % n_lon
    faces = [np.stack([np.full(n_lon, top), 1 + a, 1 + b], 1)]
    for r in range(len(polar) - 1):
        i0, i1 = 1 + r * n_lon, 1 + (r + 1) * n_lon
        faces.append(np.stack([i0 + a, i1 + a, i1 + b], 1))
        faces.append(np.stack([i0 + a, i1 + b, i0 + b], 1))
    last = 1 + (len(polar) - 1) * n_lon
    faces.append(np.stack([np.full(n_lon, bottom), last + b, last + a], 1))
    faces = np.concatenate(faces).astype(np.int64)

    front = semi[2]
    names, targets = [], []

    def add(name: str, delta: FloatArray) -> None:
        names.append(name)
        targets.append(P + delta)

    # jaw: a rotation of the lower front about a hinge near the ears, faded by a bump
    w = _bump(P, [0.0, -0.035, 0.5 * front], 0.05) * (P[:, 1] < -0.005)
    ang = 0.35
    hinge = np.array([0.0, -0.005, -0.01])
    rel = P - hinge
    c, s = np.cos(ang), np.sin(ang)
    rot = np.stack([rel[:, 0], c * rel[:, 1] - s * rel[:, 2], s * rel[:, 1] + c * rel[:, 2]], 1)
    add("jawOpen", w[:, None] * (rot - rel))
    for side, sx in (("L", 1.0), ("R", -1.0)):
        w = _bump(P, [sx * 0.018, -0.025, 0.85 * front], 0.015)
        add(f"mouthSmile_{side}", w[:, None] * np.array([sx * 0.004, 0.006, -0.002]))
    for side, sx in (("L", 1.0), ("R", -1.0)):
        w = _bump(P, [sx * 0.017, 0.012, 0.9 * front], 0.01)
        add(f"eyeBlink_{side}", w[:, None] * np.array([0.0, -0.006, 0.001]))
    w = _bump(P, [0.008, 0.028, 0.9 * front], 0.012) + _bump(P, [-0.008, 0.028, 0.9 * front], 0.012)
    add("browInnerUp", w[:, None] * np.array([0.0, 0.006, 0.0]))
    return FaceModel(P, faces, names, np.stack(targets))
