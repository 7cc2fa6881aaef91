"""Read a glTF 2.0 file into checked, decoded data: nodes, meshes, skins, animations.

:func:`read_document` does all the reading and checking and nothing else; evaluating the
data at a time (animation sampling, world matrices, skinning) is
:class:`vrmath.gltf.GltfScene`'s job.  The JSON is read directly (``json`` and numpy):
every field the specification defines for geometry and animation is kept, ``node.weights``
included.

Conventions at this border: glTF quaternions are stored ``[x, y, z, w]`` and are
converted to vrmath's ``[w, x, y, z]``; matrices are stored column-major and become
ordinary ``(4, 4)`` arrays acting on column vectors.  glTF is right-handed with Y up, as
the course is, so no axis change is needed.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import check_index_range
from ..skinning import compose_hierarchy
from ._binary import Document, load, read_accessor

__all__ = ["GltfPrimitive", "GltfMesh", "GltfNode", "GltfSkin", "GltfChannel", "GltfAnimation",
           "GltfDocument", "read_document", "SUPPORTED_REQUIRED"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Extensions a file may require that do not change geometry or animation (materials,
#: textures, lights), and ``KHR_mesh_quantization``, whose integer attributes are decoded.
SUPPORTED_REQUIRED = ("KHR_mesh_quantization", "KHR_texture_transform", "KHR_texture_basisu",
                      "KHR_materials_", "KHR_lights_punctual", "EXT_texture_webp",
                      "EXT_texture_avif")
_MODES = {0: "POINTS", 1: "LINES", 2: "LINE_LOOP", 3: "LINE_STRIP", 4: "TRIANGLES",
          5: "TRIANGLE_STRIP", 6: "TRIANGLE_FAN"}
_PATHS = {"translation": 3, "rotation": 4, "scale": 3, "weights": None}
_INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")


@dataclass
class GltfPrimitive:
    """One drawable part of a glTF mesh, decoded to float64/int64 arrays.

    Attributes
    ----------
    positions : ndarray (V, 3)
        Quantized positions (``KHR_mesh_quantization``) are decoded to their numeric
        value; the node transform that dequantizes them applies as for any mesh.
    faces : ndarray (T, 3) of int
        Triangles (``0..V-1`` in order if the file has no index accessor).
    normals : ndarray (V, 3) or None
    joints : ndarray (V, K) of int or None
        Indices into the skin's ``joints``: ``JOINTS_0``, ``JOINTS_1``, ... side by side
        (``K = 4 n`` for ``n`` sets).
    weights : ndarray (V, K) or None
        The matching ``WEIGHTS_n``, as stored (decoded if normalized integers).
    target_positions : ndarray (M, V, 3) or None
        Morph-target position *deltas*.
    target_normals : ndarray (M, V, 3) or None
        Morph-target normal deltas.
    """

    positions: FloatArray
    faces: IntArray
    normals: FloatArray | None = None
    joints: IntArray | None = None
    weights: FloatArray | None = None
    target_positions: FloatArray | None = None
    target_normals: FloatArray | None = None

    @property
    def n_targets(self) -> int:
        return 0 if self.target_positions is None else len(self.target_positions)


@dataclass
class GltfMesh:
    name: str
    primitives: list[GltfPrimitive]
    weights: FloatArray | None = None  #: default morph weights (M,)


@dataclass
class GltfNode:
    """A node of the scene graph; ``rotation`` is ``[w, x, y, z]`` (converted from glTF)."""

    name: str
    parent: int
    children: list[int]
    mesh: int | None
    skin: int | None
    translation: FloatArray
    rotation: FloatArray
    scale: FloatArray
    matrix: FloatArray | None = None   #: a fixed local matrix (then not animated)
    weights: FloatArray | None = None  #: morph weights overriding the mesh's


@dataclass
class GltfSkin:
    name: str
    joints: IntArray                   #: node index of each joint
    inverse_bind_matrices: FloatArray  #: (J, 4, 4)
    skeleton: int | None = None


@dataclass
class GltfChannel:
    """One animated property: ``node``'s ``path`` (translation/rotation/scale/weights).

    ``values`` are the keyframe values, ``(n, c)``; for ``CUBICSPLINE`` the in- and
    out-tangents (per second, as in the file) are ``in_tangents`` and ``out_tangents``,
    also ``(n, c)``.  Rotations (values and tangents) are ``[w, x, y, z]``.
    """

    node: int
    path: str
    interpolation: str
    times: FloatArray                  #: (n,) seconds, increasing
    values: FloatArray                 #: (n, c)
    in_tangents: FloatArray | None = None
    out_tangents: FloatArray | None = None


@dataclass
class GltfAnimation:
    name: str
    channels: list[GltfChannel]

    @property
    def duration(self) -> float:
        """Time of the last key of any channel, seconds."""
        return max((float(c.times[-1]) for c in self.channels), default=0.0)


@dataclass
class GltfDocument:
    """The checked content of a glTF 2.0 file (see :func:`read_document`).

    Attributes
    ----------
    nodes, meshes, skins, animations : lists of the dataclasses above
    roots : list of int
        The root nodes of the default scene.
    path : Path
    """

    nodes: list[GltfNode]
    meshes: list[GltfMesh]
    skins: list[GltfSkin]
    animations: list[GltfAnimation]
    roots: list[int]
    path: Path = field(default_factory=Path)


def read_document(path: Any) -> GltfDocument:
    """Read and check a glTF 2.0 file (``.gltf`` or ``.glb``).

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    GltfDocument

    Raises
    ------
    FileNotFoundError
        If the file or one of its external buffers is missing.
    ValueError
        For a file that is not glTF 2.0 (no ``asset``, another version, a GLB container
        other than version 2), for references to elements that do not exist (accessors,
        buffer views, buffers, meshes, skins, joints, nodes, samplers), for data of the
        wrong size or type, and for features vrmath does not read (required extensions
        other than :data:`SUPPORTED_REQUIRED`, primitives that are not triangles).

    Examples
    --------
    >>> from vrmath.datasets import data_root
    >>> root = data_root()
    >>> doc = read_document(root / "gltf" / "SimpleMorph.gltf")
    >>> doc.meshes[0].primitives[0].target_positions.shape, doc.meshes[0].weights
    ((2, 3, 3), array([1. , 0.5]))
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"glTF file not found: {p}")
    doc = load(p)
    _check_extensions(doc)
    meshes = [_mesh(doc, i, m) for i, m in enumerate(doc.items("meshes"))]
    nodes = [_node(doc, i, meshes) for i in range(len(doc.items("nodes")))]
    _link_children(doc, nodes)
    skins = [_skin(doc, i) for i in range(len(doc.items("skins")))]
    _check_skinned_meshes(doc, nodes, meshes, skins)
    animations = [_animation(doc, i, nodes, meshes) for i in range(len(doc.items("animations")))]
    return GltfDocument(nodes, meshes, skins, animations, _roots(doc, nodes), p)


def _check_extensions(doc: Document) -> None:
    bad = [e for e in doc.json.get("extensionsRequired", [])
           if not any(e.startswith(s) for s in SUPPORTED_REQUIRED)]
    if bad:
        doc.fail(f"requires the extensions {bad}, which vrmath's glTF reader does not support "
                 f"(it supports {list(SUPPORTED_REQUIRED)})")


def _floats(doc: Document, index: Any, where: str, ncomp: int | None = None) -> FloatArray:
    """Accessor ``index`` as float64 ``(count, ncomp)``, checking the component count."""
    a = read_accessor(doc, index, where)
    if ncomp is not None and a.shape[1] != ncomp:
        doc.fail(f"{where} (accessor {index}) must have {ncomp} components per element, "
                 f"has {a.shape[1]}")
    return a.astype(np.float64)


def _ints(doc: Document, index: Any, where: str, ncomp: int) -> IntArray:
    """An unsigned-integer, not normalized accessor (indices, joints) as int64."""
    a = read_accessor(doc, index, where)
    if a.dtype.kind != "u" or a.shape[1] != ncomp:
        doc.fail(f"{where} (accessor {index}) must hold unsigned integers, {ncomp} per "
                 f"element, not normalized; got {a.dtype} x {a.shape[1]}")
    return a.astype(np.int64)


def _count(doc: Document, a: np.ndarray, n: int, where: str) -> np.ndarray:
    if len(a) != n:
        doc.fail(f"{where} has {len(a)} elements for {n} vertices")
    return a


# ---- meshes ---------------------------------------------------------------------------
def _mesh(doc: Document, mi: int, m: Any) -> GltfMesh:
    if not isinstance(m, dict) or not m.get("primitives"):
        doc.fail(f"mesh {mi} has no primitives")
    prims = [_primitive(doc, pr, f"mesh {mi} primitive {pi}")
             for pi, pr in enumerate(m["primitives"])]
    n_targets = {p.n_targets for p in prims}
    if len(n_targets) > 1:
        doc.fail(f"the primitives of mesh {mi} have different numbers of morph targets "
                 f"{sorted(n_targets)}")
    weights = m.get("weights")
    if weights is not None:
        weights = _vector(doc, weights, prims[0].n_targets, f"mesh {mi} weights", _PER_TARGET)
    return GltfMesh(m.get("name") or f"mesh{mi}", prims, weights)


def _primitive(doc: Document, pr: dict, where: str) -> GltfPrimitive:
    mode = pr.get("mode", 4)
    if mode != 4:
        doc.fail(f"{where} has mode {mode} ({_MODES.get(mode, '?')}); vrmath reads triangle "
                 "meshes (mode 4, TRIANGLES) only")
    attrs = pr.get("attributes") or {}
    if "POSITION" not in attrs:
        doc.fail(f"{where} has no POSITION attribute")
    pos = _floats(doc, attrs["POSITION"], f"{where} POSITION", 3)
    nv = len(pos)
    normals = (_count(doc, _floats(doc, attrs["NORMAL"], f"{where} NORMAL", 3), nv,
                      f"{where} NORMAL") if "NORMAL" in attrs else None)
    joints, weights = _joint_sets(doc, attrs, nv, where)
    tp, tn = _targets(doc, pr.get("targets") or [], nv, where)
    return GltfPrimitive(pos, _faces(doc, pr.get("indices"), nv, where), normals, joints,
                         weights, tp, tn)


def _faces(doc: Document, index: Any, nv: int, where: str) -> IntArray:
    if index is None:
        idx = np.arange(nv, dtype=np.int64)
    else:
        idx = _ints(doc, index, f"{where} indices", 1).ravel()
    if len(idx) % 3:
        doc.fail(f"{where} has {len(idx)} indices, not a multiple of 3 (triangles)")
    if idx.size and idx.max() >= nv:
        doc.fail(f"{where} has indices up to {idx.max()} for {nv} vertices")
    return idx.reshape(-1, 3)


def _joint_sets(doc: Document, attrs: dict, nv: int, where: str):
    """``JOINTS_0..n`` and ``WEIGHTS_0..n`` side by side, ``(V, 4 n)`` each, or Nones."""
    joints, weights = [], []
    k = 0
    while f"JOINTS_{k}" in attrs or f"WEIGHTS_{k}" in attrs:
        if f"JOINTS_{k}" not in attrs or f"WEIGHTS_{k}" not in attrs:
            doc.fail(f"{where} has JOINTS_{k} or WEIGHTS_{k} without the other")
        j = _ints(doc, attrs[f"JOINTS_{k}"], f"{where} JOINTS_{k}", 4)
        w = _floats(doc, attrs[f"WEIGHTS_{k}"], f"{where} WEIGHTS_{k}", 4)
        joints.append(_count(doc, j, nv, f"{where} JOINTS_{k}"))
        weights.append(_count(doc, w, nv, f"{where} WEIGHTS_{k}"))
        k += 1
    if not joints:
        return None, None
    return np.concatenate(joints, axis=1), np.concatenate(weights, axis=1)


def _targets(doc: Document, targets: list, nv: int, where: str):
    """Morph-target position and normal deltas ``(M, V, 3)`` (absent ones are zero)."""
    if not targets:
        return None, None

    def deltas(key: str) -> FloatArray:
        return np.stack([
            _count(doc, _floats(doc, t[key], f"{where} target {j} {key}", 3), nv,
                   f"{where} target {j} {key}") if key in t else np.zeros((nv, 3))
            for j, t in enumerate(targets)])

    tn = deltas("NORMAL") if any("NORMAL" in t for t in targets) else None
    return deltas("POSITION"), tn


# ---- nodes ----------------------------------------------------------------------------
def _node(doc: Document, ni: int, meshes: list[GltfMesh]) -> GltfNode:
    n = doc.get("nodes", ni, f"node {ni}")
    where = f"node {ni}"
    mesh = doc.ref("meshes", n["mesh"], f"{where} mesh") if "mesh" in n else None
    skin = doc.ref("skins", n["skin"], f"{where} skin") if "skin" in n else None
    if skin is not None and mesh is None:
        doc.fail(f"{where} has a skin but no mesh")
    trs = [_vector(doc, n.get(k, d), len(d), f"{where} {k}")
           for k, d in (("translation", [0, 0, 0]), ("rotation", [0, 0, 0, 1]), ("scale", [1, 1, 1]))]
    matrix = None
    if "matrix" in n:
        matrix = _vector(doc, n["matrix"], 16, f"{where} matrix").reshape(4, 4).T  # column-major
    weights = None
    if "weights" in n:
        nt = meshes[mesh].primitives[0].n_targets if mesh is not None else 0
        weights = _vector(doc, n["weights"], nt, f"{where} weights", _PER_TARGET)
    return GltfNode(n.get("name") or f"node{ni}", -1, list(n.get("children", [])), mesh, skin,
                    trs[0], trs[1][[3, 0, 1, 2]], trs[2], matrix, weights)


_PER_TARGET = " (one per morph target)"


def _vector(doc: Document, v: Any, n: int, where: str, why: str = "") -> FloatArray:
    """A JSON array of ``n`` finite numbers (a node's TRS or matrix, morph weights)."""
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (n,) or not np.all(np.isfinite(a)):
        doc.fail(f"{where} must be {n} finite numbers{why}, got {v!r}")
    return a


def _link_children(doc: Document, nodes: list[GltfNode]) -> None:
    """Set each node's parent from the children lists; the graph must be a forest."""
    for ni, n in enumerate(nodes):
        for c in n.children:
            doc.ref("nodes", c, f"node {ni} children")
            if nodes[c].parent >= 0:
                doc.fail(f"node {c} is a child of both node {nodes[c].parent} and node {ni}; "
                         "a node has at most one parent")
            nodes[c].parent = ni
    try:    # with one parent each, only a cycle can stop it being a forest
        compose_hierarchy([n.parent for n in nodes], np.broadcast_to(np.eye(4), (len(nodes), 4, 4)))
    except ValueError as exc:
        doc.fail(f"the node hierarchy has a cycle: {exc}")


def _roots(doc: Document, nodes: list[GltfNode]) -> list[int]:
    scenes = doc.items("scenes")
    if not scenes:
        return [i for i, n in enumerate(nodes) if n.parent < 0]
    sc = doc.get("scenes", doc.json.get("scene", 0), "the default scene")
    return [doc.ref("nodes", r, "the default scene") for r in sc.get("nodes", [])]


# ---- skins ----------------------------------------------------------------------------
def _skin(doc: Document, si: int) -> GltfSkin:
    s = doc.get("skins", si, f"skin {si}")
    where = f"skin {si}"
    raw = s.get("joints")
    if not isinstance(raw, list) or not raw:
        doc.fail(f"{where} has no joints")
    joints = np.array([doc.ref("nodes", j, f"{where} joints") for j in raw], dtype=np.int64)
    if "inverseBindMatrices" not in s:
        ibm = np.tile(np.eye(4), (len(joints), 1, 1))
    else:
        ibm = _floats(doc, s["inverseBindMatrices"], f"{where} inverseBindMatrices", 16)
        if len(ibm) < len(joints):
            doc.fail(f"{where} has {len(joints)} joints but {len(ibm)} inverse bind matrices")
        ibm = ibm[: len(joints)].reshape(-1, 4, 4).transpose(0, 2, 1)   # column-major
    skeleton = doc.ref("nodes", s["skeleton"], f"{where} skeleton") if "skeleton" in s else None
    return GltfSkin(s.get("name") or f"skin{si}", joints, ibm, skeleton)


def _check_skinned_meshes(doc: Document, nodes: list[GltfNode], meshes: list[GltfMesh],
                          skins: list[GltfSkin]) -> None:
    for ni, n in enumerate(nodes):
        if n.mesh is None:
            continue
        for pi, prim in enumerate(meshes[n.mesh].primitives):
            if prim.joints is None:
                continue
            if n.skin is None:
                doc.fail(f"node {ni} has a mesh with JOINTS_0/WEIGHTS_0 but no skin: the "
                         "joints are indices into a skin that is missing")
            check_index_range(prim.joints, f"{doc.name}: JOINTS_n of mesh {n.mesh} primitive "
                              f"{pi} (skin {n.skin})", len(skins[n.skin].joints),
                              used=prim.weights != 0, row="vertex", item=("joint", "joints"))


# ---- animations -----------------------------------------------------------------------
def _animation(doc: Document, ai: int, nodes: list[GltfNode],
               meshes: list[GltfMesh]) -> GltfAnimation:
    a = doc.get("animations", ai, f"animation {ai}")
    channels = []
    for ci, c in enumerate(a.get("channels", [])):
        target = c.get("target") or {}
        if target.get("node") is None:
            continue  # channels without a node (extensions) target nothing vrmath evaluates
        channels.append(_channel(doc, a, c, f"animation {ai} channel {ci}", nodes, meshes))
    return GltfAnimation(a.get("name") or f"animation{ai}", channels)


def _channel(doc: Document, a: dict, c: dict, where: str, nodes: list[GltfNode],
             meshes: list[GltfMesh]) -> GltfChannel:
    node = doc.ref("nodes", c["target"]["node"], f"{where} target")
    path = c["target"].get("path")
    if path not in _PATHS:
        doc.fail(f"{where} targets {path!r}; glTF defines {list(_PATHS)}")
    if nodes[node].matrix is not None and path != "weights":
        doc.fail(f"{where} animates the {path} of node {node}, which has a matrix "
                 "(an animated node must use translation/rotation/scale)")
    interp, times, out = _sampler(doc, a, c.get("sampler"), where)
    width = _PATHS[path] or _n_targets(doc, nodes, meshes, node, where)
    per_key = 3 if interp == "CUBICSPLINE" else 1
    if out.size != len(times) * per_key * width:
        doc.fail(f"{where}: the sampler output holds {out.size} numbers, but {len(times)} key "
                 f"times of {interp} {path} need {len(times) * per_key * width} "
                 f"({per_key} x {width} per key)")
    vals = out.reshape(len(times), per_key, width)
    if path == "rotation":
        vals = vals[..., [3, 0, 1, 2]]
    if interp != "CUBICSPLINE":
        return GltfChannel(node, path, interp, times, vals[:, 0])
    # CUBICSPLINE keys are stored as (in-tangent, value, out-tangent)
    return GltfChannel(node, path, interp, times, vals[:, 1], vals[:, 0], vals[:, 2])


def _sampler(doc: Document, a: dict, si: Any, where: str):
    """Interpolation, key times ``(n,)`` and raw output of the channel's sampler."""
    samplers = a.get("samplers", [])
    if isinstance(si, bool) or not isinstance(si, int) or not 0 <= si < len(samplers):
        doc.fail(f"{where} refers to sampler {si!r}, but the animation has {len(samplers)}")
    smp = samplers[si]
    interp = smp.get("interpolation", "LINEAR")
    if interp not in _INTERPOLATIONS:
        doc.fail(f"{where} uses interpolation {interp!r}; glTF defines {list(_INTERPOLATIONS)}")
    times = _floats(doc, smp.get("input"), f"{where} sampler input", 1).ravel()
    if np.any(np.diff(times) <= 0) or not np.all(np.isfinite(times)):
        doc.fail(f"{where} has key times that do not increase strictly")
    return interp, times, _floats(doc, smp.get("output"), f"{where} sampler output")


def _n_targets(doc: Document, nodes: list[GltfNode], meshes: list[GltfMesh], node: int,
               where: str) -> int:
    m = nodes[node].mesh
    nt = meshes[m].primitives[0].n_targets if m is not None else 0
    if nt == 0:
        doc.fail(f"{where} animates the morph weights of node {node}, which has no morph targets")
    return nt
