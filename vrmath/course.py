"""Course material: the models the lectures and exercises are built on.

The core modules hold the mathematics; this module holds what the course *does* with it:

* :class:`TwoBoneArm`, :func:`two_bone_arm` — the skinned arm of lecture 06 and ps5 (a
  capped cylinder along ``+X``, an upper arm and a forearm, smooth weights at the elbow);
* :func:`candy_wrapper_table` — radius and volume of the twisted arm, LBS against DQS;
* :func:`procedural_face` — a small face-like head with six blend-shape targets, for the
  morphing lecture and ps6 when the ICT FaceKit data is absent;
* :func:`load_face` — the ICT FaceKit head from the data folder if it is there, else the
  procedural face.

The data folder is found by :func:`vrmath.datasets.data_root` (the one place that reads
``VRMATH_DATA``).  Coordinates follow the course: right-handed, **Y up**; the face looks
along ``+Z`` (towards a default camera); triangles are counter-clockwise seen from outside.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import as_float_array, as_real, check_finite
from .datasets import data_root
from .io import ICT_TARGETS, read_ict_face
from .meshes import FaceModel, mesh_volume
from .quaternion import quat_identity
from .skinning import SKINNING_METHODS, bind_pose, forward_kinematics, skinning_transforms

__all__ = [
    "TwoBoneArm",
    "two_bone_arm",
    "candy_wrapper_table",
    "procedural_face",
    "load_face",
]

FloatArray = NDArray[np.float64]


# --------------------------------------------------------------------------------------
# the two-bone arm (lectures 06, ps5)
# --------------------------------------------------------------------------------------
@dataclass
class TwoBoneArm:
    """A capped cylinder along ``+X`` skinned to an upper arm and a forearm.

    Bone 0 (upper arm) has its origin at the shoulder ``(0, 0, 0)``; bone 1 (forearm) is
    its child with origin at the elbow ``(upper_length, 0, 0)``.  Both bones' local
    frames are aligned with the model frame in the rest pose, so a rotation about
    ``+X`` twists the forearm about its own axis and one about ``+Z`` bends the elbow.

    Attributes
    ----------
    vertices : ndarray (V, 3)
        Rest positions.
    faces : ndarray (F, 3)
        Triangles, counter-clockwise seen from outside (outward normals).
    normals : ndarray (V, 3)
        Rest unit normals.
    weights : ndarray (V, 2)
        Dense weights; the forearm's weight rises smoothly from 0 to 1 across
        ``[upper_length - blend, upper_length + blend]`` and is exactly 0.5 at the elbow.
    ring_x : ndarray (R,)
        The x coordinate of every ring of vertices (the elbow is one of them).
    """

    vertices: FloatArray
    faces: NDArray[np.int64]
    normals: FloatArray
    weights: FloatArray
    ring_x: FloatArray
    radius: float
    upper_length: float
    fore_length: float
    blend: float
    n_around: int
    parents: NDArray[np.int64] = field(default_factory=lambda: np.array([-1, 0]))

    @property
    def rest_translations(self) -> FloatArray:
        """Local bone offsets ``(2, 3)``: the shoulder at the origin, the elbow on ``+X``."""
        return np.array([[0.0, 0.0, 0.0], [self.upper_length, 0.0, 0.0]])

    @property
    def inverse_bind(self) -> FloatArray:
        """``M_i^-1`` of the rest pose, shape ``(2, 4, 4)``."""
        return bind_pose(self.parents, quat_identity(2), self.rest_translations)[1]

    @property
    def elbow_ring(self) -> NDArray[np.int64]:
        """Indices of the ring of vertices at the elbow (weights exactly 50/50)."""
        r = int(np.argmin(np.abs(self.ring_x - self.upper_length)))
        return np.arange(r * self.n_around, (r + 1) * self.n_around)

    def bone_transforms(self, shoulder: ArrayLike = (1.0, 0.0, 0.0, 0.0),
                        elbow: ArrayLike = (1.0, 0.0, 0.0, 0.0)) -> FloatArray:
        """Skinning matrices ``(..., 2, 4, 4)`` for local joint rotations.

        Parameters
        ----------
        shoulder, elbow : array_like, shape (..., 4)
            Local unit quaternions of the upper arm (about the shoulder) and of the
            forearm relative to the upper arm (about the elbow).
        """
        s = as_float_array(shoulder, "shoulder", shape=(..., 4))
        e = as_float_array(elbow, "elbow", shape=(..., 4))
        lead = np.broadcast_shapes(s.shape[:-1], e.shape[:-1])
        q = np.stack([np.broadcast_to(s, lead + (4,)), np.broadcast_to(e, lead + (4,))], -2)
        G = forward_kinematics(self.parents, q, self.rest_translations)
        return skinning_transforms(G, self.inverse_bind)


def _smoothstep(u: FloatArray) -> FloatArray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def two_bone_arm(radius: float = 0.05, upper_length: float = 0.3, fore_length: float = 0.3,
                 *, n_around: int = 64, n_along: int = 160,
                 blend: float | None = None) -> TwoBoneArm:
    """The lecture's arm: a capped cylinder with smooth weights across the elbow.

    Parameters
    ----------
    radius : float
        Cylinder radius (metres in the lecture scenes).
    upper_length, fore_length : float
        Lengths of the upper arm and the forearm along ``+X``.
    n_around : int
        Vertices per ring (at least 3).
    n_along : int
        Number of ring intervals along the whole arm (at least 2); the rings are
        placed so that one lies exactly at the elbow.
    blend : float, optional
        Half-width of the region where the weights change, default ``2 * radius``
        (capped to the shorter bone).

    Returns
    -------
    TwoBoneArm

    Examples
    --------
    >>> arm = two_bone_arm(n_around=8, n_along=4)
    >>> arm.vertices.shape, arm.weights[arm.elbow_ring].tolist()[0]
    ((42, 3), [0.5, 0.5])
    """
    for nm, val in (("radius", radius), ("upper_length", upper_length),
                    ("fore_length", fore_length)):
        as_real(val, nm, positive=True, what=" (a length)")
    if int(n_around) != n_around or n_around < 3:
        raise ValueError(f"n_around must be an integer >= 3, got {n_around!r}")
    if int(n_along) != n_along or n_along < 2:
        raise ValueError(f"n_along must be an integer >= 2, got {n_along!r}")
    n_around, n_along = int(n_around), int(n_along)
    if blend is None:
        blend = min(2.0 * radius, upper_length, fore_length)
    if not as_real(blend, "blend", positive=True) <= min(upper_length, fore_length):
        raise ValueError(
            f"blend must be in (0, min(upper_length, fore_length)] = (0, "
            f"{min(upper_length, fore_length)}], got {blend!r}"
        )
    total = upper_length + fore_length
    n_up = max(1, int(round(n_along * upper_length / total)))
    n_fore = max(1, n_along - n_up)
    ring_x = np.concatenate([np.linspace(0.0, upper_length, n_up + 1),
                             np.linspace(upper_length, total, n_fore + 1)[1:]])
    phi = 2.0 * np.pi * np.arange(n_around) / n_around
    ring = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    R = len(ring_x)
    side = np.zeros((R, n_around, 3))
    side[:, :, 0] = ring_x[:, None]
    side[:, :, 1:] = radius * ring[None]
    verts = np.concatenate([side.reshape(-1, 3), [[0.0, 0.0, 0.0], [total, 0.0, 0.0]]])
    normals = np.zeros_like(verts)
    normals[: R * n_around, 1:] = np.tile(ring, (R, 1))
    normals[-2] = [-1.0, 0.0, 0.0]
    normals[-1] = [1.0, 0.0, 0.0]
    faces = []
    a = np.arange(n_around)
    b = (a + 1) % n_around
    for r in range(R - 1):
        i0, i1 = r * n_around, (r + 1) * n_around
        # counter-clockwise seen from outside: the side's outward normal is radial
        faces.append(np.stack([i0 + a, i0 + b, i1 + b], axis=1))
        faces.append(np.stack([i0 + a, i1 + b, i1 + a], axis=1))
    c0, c1 = len(verts) - 2, len(verts) - 1
    last = (R - 1) * n_around
    faces.append(np.stack([np.full(n_around, c0), b, a], axis=1))
    faces.append(np.stack([np.full(n_around, c1), last + a, last + b], axis=1))
    faces = np.concatenate(faces).astype(np.int64)
    w1 = _smoothstep((verts[:, 0] - (upper_length - blend)) / (2.0 * blend))
    weights = np.stack([1.0 - w1, w1], axis=1)
    return TwoBoneArm(verts, faces, normals, weights, ring_x, float(radius),
                      float(upper_length), float(fore_length), float(blend), n_around)


def candy_wrapper_table(thetas: ArrayLike | None = None,
                        arm: TwoBoneArm | None = None) -> dict[str, FloatArray]:
    """Radius and volume of the twisted arm, LBS against DQS (the candy-wrapper numbers).

    The forearm of ``arm`` is twisted about its own axis by each angle ``theta``; for
    both methods the table gives the mean distance of the elbow ring from the axis
    divided by the rest radius, and the enclosed volume divided by the rest volume.
    LBS's elbow ratio is ``cos(theta / 2)``; DQS's stays 1.

    Parameters
    ----------
    thetas : array_like, shape (n,), optional
        Twist angles in radians, default 0 to 179 degrees in steps of 15 and 179.
    arm : TwoBoneArm, optional
        Default :func:`two_bone_arm` with its default resolution.

    Returns
    -------
    dict of ndarray (n,)
        ``theta`` (radians), ``theta_deg`` (degrees, for display), ``lbs_radius``,
        ``dqs_radius``, ``lbs_volume``, ``dqs_volume`` (ratios to the rest pose).

    Examples
    --------
    >>> tab = candy_wrapper_table(np.radians([0, 90]), two_bone_arm(n_around=16, n_along=8))
    >>> tab["lbs_radius"].round(6).tolist(), tab["dqs_radius"].round(6).tolist()
    ([1.0, 0.707107], [1.0, 1.0])
    """
    if thetas is None:
        thetas = np.radians(np.r_[np.arange(0.0, 179.0, 15.0), 179.0])
    th = as_float_array(thetas, "thetas", [(), ("N",)], why=" (angles, radians)")
    check_finite(th, "thetas")
    th = np.atleast_1d(th)
    arm = two_bone_arm() if arm is None else arm
    v0 = mesh_volume(arm.vertices, arm.faces)
    ring = arm.elbow_ring
    res = {f"{m}_{k}": np.empty(len(th)) for m in SKINNING_METHODS for k in ("radius", "volume")}
    half = np.stack([np.cos(th / 2), np.sin(th / 2), 0 * th, 0 * th], axis=1)
    for n, q in enumerate(half):
        T = arm.bone_transforms(elbow=q)
        for method, m in SKINNING_METHODS.items():
            p = m.function(arm.vertices, arm.weights, T)
            res[f"{method}_radius"][n] = np.linalg.norm(p[ring, 1:], axis=1).mean() / arm.radius
            res[f"{method}_volume"][n] = mesh_volume(p, arm.faces) / v0
    return {"theta": th, "theta_deg": np.degrees(th), **res}


# --------------------------------------------------------------------------------------
# the faces (lecture 07, ps6)
# --------------------------------------------------------------------------------------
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


def load_face(folder: str | os.PathLike | None = None) -> tuple[FaceModel, str]:
    """The ICT FaceKit head if its files are there, else the procedural face.

    Lectures call this so that they run with or without the real data.

    Parameters
    ----------
    folder : path-like, optional
        Folder of the ICT OBJ files (``generic_neutral_mesh.obj`` and one file per name in
        :data:`vrmath.io.ICT_TARGETS`); default ``face`` in :func:`vrmath.datasets.data_root`.

    Returns
    -------
    face : FaceModel
    source : str
        ``"ICT FaceKit"`` or ``"procedural"``, to label the scene.

    Examples
    --------
    >>> face, source = load_face("/no/such/folder")
    >>> source, face.names[:2]
    ('procedural', ['jawOpen', 'mouthSmile_L'])
    """
    if folder is None:
        root = data_root()
        folder = root / "face" if root is not None else None
    if folder is not None:
        d = Path(folder)
        if (d / "generic_neutral_mesh.obj").is_file() and all((d / f"{n}.obj").is_file()
                                                              for n in ICT_TARGETS):
            return read_ict_face(d), "ICT FaceKit"
    return procedural_face(), "procedural"
