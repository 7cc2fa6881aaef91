"""Evaluate a glTF 2.0 scene at a time: animation sampling, node matrices, morphing, skinning.

The data comes checked from :func:`vrmath.gltf.reader.read_document`; nothing here reads a
file.  Sampling follows the glTF 2.0 specification (section 3.11 and its appendix on
interpolation): before the first key the first value holds, after the last key the last;
``STEP`` holds the previous key; ``LINEAR`` interpolates linearly (translations, scales,
morph weights) or by :func:`vrmath.slerp` (rotations); ``CUBICSPLINE`` is the cubic
Hermite spline through the keys with the file's in- and out-tangents scaled by the key
interval, and a rotation so interpolated is normalised afterwards.
"""
from __future__ import annotations

from dataclasses import fields
from typing import Any, Callable

import numpy as np

from ..morphing import blend_shapes
from ..quaternion import quat_normalize, quat_to_matrix, slerp
from .._validate import as_real, as_weights, check_weights
from ..skinning import compose_hierarchy, skinning_method
from .reader import (FloatArray, GltfAnimation, GltfChannel, GltfDocument, GltfPrimitive,
                     GltfSkin, read_document)

__all__ = ["GltfScene", "read_gltf", "sample", "hermite", "WEIGHT_SUM_TOL"]

#: Accepted ``|sum - 1|`` of a vertex's joint weights.  The specification requires sums of
#: one (as close as float32 allows); a file further off is reported, not repaired.
WEIGHT_SUM_TOL = 1e-3


def _check_time(time: Any) -> float | None:
    """``time`` as a float (seconds), or None; a clear error for anything else."""
    return None if time is None else as_real(time, "time", what=" of seconds or None")


def hermite(v0: FloatArray, b0: FloatArray, v1: FloatArray, a1: FloatArray, dt: float,
            s: float) -> FloatArray:
    """glTF's cubic Hermite segment from key ``v0`` (out-tangent ``b0``) to ``v1``
    (in-tangent ``a1``), at ``s`` in [0, 1] of a key interval of ``dt`` seconds.

    Parameters
    ----------
    v0, b0, v1, a1 : ndarray (c,)
        Key values and tangents (per second, as stored in the file).
    dt : float
        ``t_{k+1} - t_k``, which scales the tangents.
    s : float
        ``(t - t_k) / dt``.

    Returns
    -------
    ndarray (c,)
        ``(2s^3 - 3s^2 + 1) v0 + dt (s^3 - 2s^2 + s) b0 + (-2s^3 + 3s^2) v1
        + dt (s^3 - s^2) a1``.

    Examples
    --------
    With zero tangents the midpoint is the mean of the keys:

    >>> hermite(np.array([0.0]), np.array([0.0]), np.array([2.0]), np.array([0.0]), 1.0, 0.5)
    array([1.])
    """
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * v0 + dt * (s3 - 2 * s2 + s) * b0
            + (-2 * s3 + 3 * s2) * v1 + dt * (s3 - s2) * a1)


def sample(ch: GltfChannel, time: float) -> FloatArray:
    """The channel's value at ``time`` seconds (glTF 2.0 sampling rules).

    Parameters
    ----------
    ch : GltfChannel
    time : float

    Returns
    -------
    ndarray (c,)
        Translation, rotation ``[w, x, y, z]``, scale or morph weights.

    Examples
    --------
    >>> ch = GltfChannel(0, "translation", "STEP", np.array([0.0, 1.0]),
    ...                  np.array([[0.0, 0, 0], [1.0, 0, 0]]))
    >>> sample(ch, 0.9), sample(ch, 1.5)
    (array([0., 0., 0.]), array([1., 0., 0.]))
    """
    t = ch.times
    if time <= t[0] or len(t) == 1:
        return ch.values[0]
    if time >= t[-1]:
        return ch.values[-1]
    k = int(np.searchsorted(t, time, side="right")) - 1
    if ch.interpolation == "STEP":
        return ch.values[k]
    dt = t[k + 1] - t[k]
    s = (time - t[k]) / dt
    a, b = ch.values[k], ch.values[k + 1]
    if ch.interpolation == "CUBICSPLINE":
        v = hermite(a, ch.out_tangents[k], b, ch.in_tangents[k + 1], dt, s)
        return quat_normalize(v) if ch.path == "rotation" else v
    if ch.path == "rotation":
        return slerp(quat_normalize(a), quat_normalize(b), s)
    return (1.0 - s) * a + s * b


class GltfScene(GltfDocument):
    """A glTF 2.0 file decoded for skinning and morphing (see :func:`read_gltf`).

    The fields are those of :class:`~vrmath.gltf.reader.GltfDocument` (``nodes``,
    ``meshes``, ``skins``, ``animations``, ``roots``, ``path``); the methods evaluate
    them at a time (seconds; ``None`` for the rest pose stored in the nodes).
    """

    @classmethod
    def from_document(cls, doc: GltfDocument) -> "GltfScene":
        return cls(**{f.name: getattr(doc, f.name) for f in fields(doc)})

    # ---- arguments --------------------------------------------------------------------
    def _animation(self, animation: int) -> GltfAnimation | None:
        if not self.animations:
            return None
        if (isinstance(animation, bool) or not isinstance(animation, (int, np.integer))
                or not 0 <= animation < len(self.animations)):
            raise ValueError(f"animation must be in 0..{len(self.animations) - 1} for "
                             f"{self.path.name}, got {animation!r}")
        return self.animations[animation]

    def _check_node(self, node: int) -> None:
        if not (isinstance(node, (int, np.integer)) and not isinstance(node, bool)
                and 0 <= node < len(self.nodes)):
            raise ValueError(f"node must be an index in 0..{len(self.nodes) - 1}, got {node!r}")

    # ---- the node hierarchy at a time -------------------------------------------------
    def node_states(self, time: float | None = None, animation: int = 0):
        """Local translation, rotation (wxyz), scale and morph weights of every node.

        Parameters
        ----------
        time : float, optional
            Seconds; None for the rest state stored in the nodes.
        animation : int
            Which animation to apply.

        Returns
        -------
        t : ndarray (n_nodes, 3)
        r : ndarray (n_nodes, 4)
        s : ndarray (n_nodes, 3)
        weights : dict of node index -> ndarray (M,)
            Morph weights of the nodes whose weights are animated or set in the node.
        """
        time = _check_time(time)
        t = np.array([n.translation for n in self.nodes]).reshape(-1, 3)
        r = np.array([n.rotation for n in self.nodes]).reshape(-1, 4)
        s = np.array([n.scale for n in self.nodes]).reshape(-1, 3)
        w = {i: n.weights for i, n in enumerate(self.nodes) if n.weights is not None}
        anim = self._animation(animation) if time is not None else None
        for ch in anim.channels if anim is not None else []:
            value = sample(ch, time)
            target = {"translation": t, "rotation": r, "scale": s}.get(ch.path, w)
            target[ch.node] = value
        return t, r, s, w

    def local_matrices(self, time: float | None = None, animation: int = 0) -> FloatArray:
        """Local matrices ``T R S`` (or the node's fixed matrix) of all nodes, ``(n, 4, 4)``."""
        t, r, s, _ = self.node_states(time, animation)
        return self._local(t, r, s)

    def _local(self, t: FloatArray, r: FloatArray, s: FloatArray) -> FloatArray:
        L = np.zeros((len(self.nodes), 4, 4))
        L[:, :3, :3] = quat_to_matrix(quat_normalize(r)) * s[:, None, :]
        L[:, :3, 3] = t
        L[:, 3, 3] = 1.0
        for i, n in enumerate(self.nodes):
            if n.matrix is not None:
                L[i] = n.matrix
        return L

    def global_matrices(self, time: float | None = None, animation: int = 0) -> FloatArray:
        """Node-to-world matrices of all nodes, ``(n, 4, 4)``, parents composed in."""
        return self._world(self.local_matrices(time, animation))

    def _world(self, local: FloatArray) -> FloatArray:
        return compose_hierarchy([n.parent for n in self.nodes], local)

    def skin_of(self, node: int) -> GltfSkin:
        """The skin of a mesh node; a clear error if it has none."""
        self._check_node(node)
        k = self.nodes[node].skin
        if k is None:
            raise ValueError(f"node {node} ({self.nodes[node].name!r}) of {self.path.name} has "
                             "no skin: it is not a skinned mesh")
        return self.skins[k]

    def joint_matrices(self, node: int, time: float | None = None,
                       animation: int = 0) -> FloatArray:
        """Skinning matrices ``G_joint(t) IBM_joint`` of the node's skin, ``(J, 4, 4)``.

        These take bind-pose mesh coordinates to world coordinates (the glTF rule: the
        skinned mesh node's own transform is not applied).
        """
        skin = self.skin_of(node)
        return self.global_matrices(time, animation)[skin.joints] @ skin.inverse_bind_matrices

    def morph_weights(self, node: int, time: float | None = None,
                      animation: int = 0) -> FloatArray | None:
        """Morph weights of a mesh node at ``time``: animated, else the node's
        ``weights``, else the mesh's; None if none of them is given (the specification
        then takes zeros)."""
        self._check_node(node)
        return self._weights(node, self.node_states(time, animation)[3])

    def _weights(self, node: int, states: dict) -> FloatArray | None:
        if node in states:
            return np.asarray(states[node], dtype=float)
        m = self.nodes[node].mesh
        return None if m is None else self.meshes[m].weights

    def mesh_nodes(self) -> list[int]:
        """Indices of the nodes that carry a mesh."""
        return [i for i, n in enumerate(self.nodes) if n.mesh is not None]

    # ---- deformed meshes --------------------------------------------------------------
    def pose_mesh(self, node: int, time: float | None = None, *, animation: int = 0,
                  primitive: int = 0, method: str = "lbs") -> FloatArray:
        """World positions of a mesh node's primitive at ``time``: morph, then skin.

        Morph targets are blended with :func:`vrmath.morphing.blend_shapes` (deltas and
        :meth:`morph_weights`); a skinned mesh is then deformed with
        the method registered as ``method`` in :data:`vrmath.skinning.SKINNING_METHODS`
        (``"lbs"``, linear blend skinning, is the specification's and what glTF viewers
        do; ``"dqs"`` dual quaternions) and :meth:`joint_matrices`; an unskinned mesh is
        moved by its node's world matrix.

        Joint weights are used as stored, as the specification does: its skin matrix
        ``S = sum_k w_k J_k`` (no renormalisation) acts on the homogeneous point
        ``(p, 1)`` and gives ``(x, s)`` with ``s = sum_k w_k``, the point ``x / s`` (a
        GPU's perspective division takes it there).  That is exactly the LBS of
        ``w / s``, which is what is computed; VTK's glTF reader and importer agree.
        Sums off by more than :data:`WEIGHT_SUM_TOL` break the specification's rule
        that they sum to one (within float32 rounding) and are an error.  DQS
        normalises its blend, so there too only ``w / s`` matters.

        Parameters
        ----------
        node : int
            A node with a mesh (see :meth:`mesh_nodes`).
        time : float, optional
            Seconds; None for the rest pose.
        animation, primitive : int
        method : str
            A key of :data:`vrmath.skinning.SKINNING_METHODS` (``"lbs"``, ``"dqs"``).

        Returns
        -------
        ndarray, shape (V, 3)
        """
        self._check_node(node)
        skinning = skinning_method(method)
        m = self.nodes[node].mesh
        if m is None:
            raise ValueError(f"node {node} ({self.nodes[node].name!r}) has no mesh")
        prims = self.meshes[m].primitives
        if not isinstance(primitive, (int, np.integer)) or not 0 <= primitive < len(prims):
            raise ValueError(f"primitive must be in 0..{len(prims) - 1}, got {primitive!r}")
        prim = prims[primitive]
        t, r, s, weights = self.node_states(time, animation)     # sampled once per pose
        G = self._world(self._local(t, r, s))
        p = _morphed(prim, self._weights(node, weights))
        if self.nodes[node].skin is None:
            return p @ G[node, :3, :3].T + G[node, :3, 3]
        if prim.joints is None:
            raise ValueError(f"{self.path.name}: node {node} has a skin but its mesh has no "
                             "JOINTS_0/WEIGHTS_0 attributes")
        skin = self.skins[self.nodes[node].skin]
        return _skinned(prim, p, G[skin.joints] @ skin.inverse_bind_matrices, skinning.function,
                        f"{self.path.name}: JOINTS_n/WEIGHTS_n of mesh {m}")


def _morphed(prim: GltfPrimitive, weights: FloatArray | None) -> FloatArray:
    """The primitive's positions with its morph targets blended in (none without weights)."""
    if prim.target_positions is None or weights is None:
        return prim.positions
    return blend_shapes(prim.positions, prim.target_positions, weights, deltas=True)


def _skinned(prim: GltfPrimitive, p: FloatArray, T: FloatArray, skin: Callable,
             name: str) -> FloatArray:
    """``p`` skinned with the primitive's joints and weights by the joint matrices ``T``."""
    idx, w, _ = as_weights((prim.joints, prim.weights), name, n_bones=len(T))
    # (S (p, 1)) / s with s = sum_k w_k: the stored weights' blend (see pose_mesh)
    unit = check_weights(w, name, indices=idx, n_bones=len(T), tol=WEIGHT_SUM_TOL,
                         renormalize=True)
    return skin(p, (idx, unit), T)


def read_gltf(path: Any) -> GltfScene:
    """Read a glTF 2.0 file (``.gltf`` or ``.glb``) into a :class:`GltfScene`.

    Reads meshes (positions, normals, triangles, every ``JOINTS_n``/``WEIGHTS_n`` set,
    morph targets), nodes (``weights`` included), skins and animations (``LINEAR``,
    ``STEP`` and ``CUBICSPLINE``), with sparse accessors, normalized integer data and
    ``KHR_mesh_quantization``.  See :func:`vrmath.gltf.reader.read_document` for what
    is checked.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    GltfScene

    Raises
    ------
    FileNotFoundError
        If the file or one of its external buffers is missing.
    ValueError
        For a file that is not valid glTF 2.0 or uses what vrmath does not read; the
        message names the element at fault.

    Examples
    --------
    The Khronos SimpleSkin sample (in the shared test data): two joints bending a strip.

    >>> from vrmath.datasets import data_root
    >>> root = data_root()
    >>> scene = read_gltf(root / "gltf" / "SimpleSkin.gltf")
    >>> len(scene.skins[0].joints), scene.animations[0].duration
    (2, 5.5)
    >>> scene.pose_mesh(0, time=0.0)[-1].round(6)                 # the top right corner
    array([0.5, 2. , 0. ])
    """
    return GltfScene.from_document(read_document(path))
