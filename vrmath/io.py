"""Reading meshes: Wavefront OBJ, glTF 2.0 (skins, morph targets, animations), the ICT face.

* :func:`read_obj` — positions, faces (triangulated) and per-vertex normals of an OBJ.
* :func:`read_gltf` — a glTF 2.0 file (``.gltf`` with embedded or external buffers, or
  ``.glb``) as a :class:`GltfScene`: the node hierarchy, meshes (positions, normals,
  triangles, ``JOINTS_0``/``WEIGHTS_0``, morph targets), skins (joints and inverse bind
  matrices) and animations.  :meth:`GltfScene.pose_mesh` evaluates an animation at a
  time and deforms a mesh with :mod:`vrmath.morphing` and :mod:`vrmath.skinning`.
  The JSON is parsed by ``pygltflib``; the buffers are decoded here with numpy.
* :func:`read_ict_face` — the ICT FaceKit neutral head and expression targets (OBJ).

glTF conventions meet vrmath's at this border: glTF quaternions are stored
``[x, y, z, w]`` and are converted to vrmath's ``[w, x, y, z]``; matrices are stored
column-major and returned as ordinary ``(4, 4)`` arrays acting on column vectors.  glTF
is right-handed with Y up, as the course is, so no axis change is needed.

Animation sampling follows the glTF 2.0 specification: times before the first key hold
the first value, after the last key the last value; ``LINEAR`` interpolates linearly
(translations, scales, morph weights) or by :func:`vrmath.slerp` (rotations), ``STEP``
holds the previous key.  ``CUBICSPLINE`` is not supported and raises an error.
"""
from __future__ import annotations

import base64
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .meshes import FaceModel
from .morphing import blend_shapes
from .quaternion import quat_normalize, quat_to_matrix, slerp
from .skinning import dual_quaternion_skinning, linear_blend_skinning, validate_weights

__all__ = [
    "ObjMesh",
    "read_obj",
    "read_ict_face",
    "load_face",
    "ICT_TARGETS",
    "GltfPrimitive",
    "GltfMesh",
    "GltfNode",
    "GltfSkin",
    "GltfChannel",
    "GltfAnimation",
    "GltfScene",
    "read_gltf",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


# --------------------------------------------------------------------------------------
# OBJ
# --------------------------------------------------------------------------------------
@dataclass
class ObjMesh:
    """A mesh read from an OBJ file.

    Attributes
    ----------
    vertices : ndarray (V, 3)
    faces : ndarray (T, 3) of int
        Triangles (polygons are split into fans around their first corner).
    cells : ndarray of int
        The original polygons in VTK/pyvista layout ``[n, i_0, ..., i_{n-1}, n, ...]``.
    normals : ndarray (V, 3) or None
        Per-vertex unit normals from the file's ``vn`` records (averaged where a vertex
        has several), or None if the file has none.
    """

    vertices: FloatArray
    faces: IntArray
    cells: IntArray
    normals: FloatArray | None


def _index(tok: str, n: int, what: str, path: Any) -> int:
    i = int(tok)
    if i < 0:
        i += n          # OBJ: negative indices count back from the last record
    else:
        i -= 1          # OBJ indices start at 1
    if not 0 <= i < n:
        raise ValueError(f"{path}: face refers to {what} {tok}, but there are {n} of them")
    return i


def read_obj(path: str | os.PathLike) -> ObjMesh:
    """Read positions, polygons and normals of a Wavefront OBJ file.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    ObjMesh

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If it holds no vertices, or a face refers to a vertex or normal that is not there.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "quad.obj"
    >>> _ = f.write_text("v 0 0 0\\nv 1 0 0\\nv 1 1 0\\nv 0 1 0\\nf 1 2 3 4\\n")
    >>> m = read_obj(f)
    >>> m.vertices.shape, m.faces.tolist(), m.cells.tolist()
    ((4, 3), [[0, 1, 2], [0, 2, 3]], [4, 0, 1, 2, 3])
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"OBJ file not found: {p}")
    v_lines, vn_lines, f_lines = [], [], []
    with open(p, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if line.startswith("v "):
                v_lines.append(line[2:])
            elif line.startswith("vn "):
                vn_lines.append(line[3:])
            elif line.startswith("f "):
                f_lines.append(line[2:].split())
    if not v_lines:
        raise ValueError(f"{p}: no vertices ('v x y z' lines) found; is this an OBJ file?")
    # only x y z: some exporters append vertex colours or a w
    verts = np.array([s.split()[:3] for s in v_lines], dtype=float).reshape(-1, 3)
    nv = len(verts)
    vn = np.array(" ".join(vn_lines).split(), dtype=float).reshape(-1, 3) if vn_lines else None
    tris, cells = [], []
    normal_sum = np.zeros((nv, 3)) if vn is not None else None
    for toks in f_lines:
        corners = [t.split("/") for t in toks]
        if len(corners) < 3:
            raise ValueError(f"{p}: a face needs at least 3 corners, got 'f {' '.join(toks)}'")
        vi = [_index(c[0], nv, "vertex", p) for c in corners]
        cells.append(len(vi))
        cells.extend(vi)
        for j in range(1, len(vi) - 1):
            tris.append((vi[0], vi[j], vi[j + 1]))
        if vn is not None:
            for c, i in zip(corners, vi):
                if len(c) >= 3 and c[2]:
                    normal_sum[i] += vn[_index(c[2], len(vn), "normal", p)]
    normals = None
    if normal_sum is not None:
        length = np.linalg.norm(normal_sum, axis=1, keepdims=True)
        normals = np.divide(normal_sum, length, out=np.zeros_like(normal_sum), where=length > 0)
    return ObjMesh(verts, np.array(tris, dtype=np.int64).reshape(-1, 3),
                   np.array(cells, dtype=np.int64), normals)


#: The expression targets of the ICT FaceKit subset in ``../shared/data/face``.
ICT_TARGETS = ("browInnerUp_L", "browInnerUp_R", "cheekPuff_L", "eyeBlink_L", "eyeBlink_R",
               "jawOpen", "mouthFunnel", "mouthPucker", "mouthSmile_L", "mouthSmile_R")


def read_ict_face(folder: str | os.PathLike,
                  names: tuple[str, ...] | list[str] = ICT_TARGETS) -> FaceModel:
    """Read the ICT FaceKit neutral head and expression targets as a :class:`FaceModel`.

    Parameters
    ----------
    folder : path-like
        Folder with ``generic_neutral_mesh.obj`` and ``<name>.obj`` for each target.
    names : sequence of str
        Targets to read, default :data:`ICT_TARGETS`.

    Returns
    -------
    FaceModel
        ``neutral (V, 3)``, triangulated ``faces``, ``names``, absolute ``targets (K, V, 3)``.

    Raises
    ------
    FileNotFoundError
        If the folder or a file is missing.
    ValueError
        If a target's topology differs from the neutral's.

    Examples
    --------
    >>> import os, pathlib, vrmath
    >>> root = pathlib.Path(os.environ.get("VRMATH_DATA") or
    ...                     pathlib.Path(vrmath.__file__).parents[2] / "shared" / "data")
    >>> face = read_ict_face(root / "face", ["jawOpen"])
    >>> face.neutral.shape, face.targets.shape
    ((26719, 3), (1, 26719, 3))
    """
    d = Path(folder)
    if not d.is_dir():
        raise FileNotFoundError(f"ICT face folder not found: {d}")
    neutral = read_obj(d / "generic_neutral_mesh.obj")
    targets = []
    for n in names:
        t = read_obj(d / f"{n}.obj")
        if t.vertices.shape != neutral.vertices.shape or not np.array_equal(t.faces, neutral.faces):
            raise ValueError(
                f"target {n!r} does not have the neutral's topology: {len(t.vertices)} vertices "
                f"and {len(t.faces)} triangles against {len(neutral.vertices)} and "
                f"{len(neutral.faces)}"
            )
        targets.append(t.vertices)
    return FaceModel(neutral.vertices, neutral.faces, list(names), np.stack(targets))


def load_face(folder: str | os.PathLike | None = None) -> tuple[FaceModel, str]:
    """The ICT FaceKit head if its files are there, else the procedural face.

    Lectures call this so that they run with or without the shared data.

    Parameters
    ----------
    folder : path-like, optional
        Folder of the ICT OBJ files; default ``$VRMATH_DATA/face`` or
        ``../shared/data/face`` beside the repository.

    Returns
    -------
    face : FaceModel
    source : str
        ``"ict"`` or ``"procedural"``, to label the scene.

    Examples
    --------
    >>> face, source = load_face("/no/such/folder")
    >>> source, face.names[:2]
    ('procedural', ['jawOpen', 'mouthSmile_L'])
    """
    from .meshes import procedural_face

    if folder is None:
        root = os.environ.get("VRMATH_DATA") or Path(__file__).resolve().parents[2] / "shared" / "data"
        folder = Path(root) / "face"
    d = Path(folder)
    if (d / "generic_neutral_mesh.obj").is_file() and all((d / f"{n}.obj").is_file()
                                                          for n in ICT_TARGETS):
        return read_ict_face(d), "ict"
    return procedural_face(), "procedural"


# --------------------------------------------------------------------------------------
# glTF 2.0
# --------------------------------------------------------------------------------------
_COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
              5125: np.uint32, 5126: np.float32}
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_MODES = {0: "POINTS", 1: "LINES", 2: "LINE_LOOP", 3: "LINE_STRIP", 4: "TRIANGLES",
          5: "TRIANGLE_STRIP", 6: "TRIANGLE_FAN"}


@dataclass
class GltfPrimitive:
    """One drawable part of a glTF mesh, decoded to float64/int64 arrays.

    Attributes
    ----------
    positions : ndarray (V, 3)
    faces : ndarray (T, 3) of int
        Triangles (``0..V-1`` in order if the file has no index accessor).
    normals : ndarray (V, 3) or None
    joints : ndarray (V, K) of int or None
        Indices into the skin's ``joints`` (``JOINTS_0``, ``JOINTS_1``, ... side by side).
    weights : ndarray (V, K) or None
        The matching ``WEIGHTS_n``.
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
    """One animated property: ``node``'s ``path`` (translation/rotation/scale/weights)."""

    node: int
    path: str
    interpolation: str
    times: FloatArray                  #: (n,) seconds, increasing
    values: FloatArray                 #: (n, c); rotations are [w, x, y, z]


@dataclass
class GltfAnimation:
    name: str
    channels: list[GltfChannel]

    @property
    def duration(self) -> float:
        """Time of the last key of any channel, seconds."""
        return max((float(c.times[-1]) for c in self.channels), default=0.0)


def _sample(ch: GltfChannel, time: float) -> FloatArray:
    """The channel's value at ``time`` (glTF 2.0 sampling rules)."""
    t = ch.times
    if time <= t[0] or len(t) == 1:
        return ch.values[0]
    if time >= t[-1]:
        return ch.values[-1]
    k = int(np.searchsorted(t, time, side="right")) - 1
    if ch.interpolation == "STEP":
        return ch.values[k]
    s = (time - t[k]) / (t[k + 1] - t[k])
    a, b = ch.values[k], ch.values[k + 1]
    if ch.path == "rotation":
        return slerp(quat_normalize(a), quat_normalize(b), s)
    return (1.0 - s) * a + s * b


@dataclass
class GltfScene:
    """A glTF 2.0 file decoded for skinning and morphing (see :func:`read_gltf`).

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

    # ---- evaluation at a time --------------------------------------------------------
    def _animation(self, animation: int) -> GltfAnimation | None:
        if not self.animations:
            return None
        if not 0 <= animation < len(self.animations):
            raise ValueError(
                f"animation must be in 0..{len(self.animations) - 1} for {self.path.name}, "
                f"got {animation}"
            )
        return self.animations[animation]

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
            Morph weights of the nodes whose weights are animated or set.
        """
        t = np.array([n.translation for n in self.nodes]).reshape(-1, 3)
        r = np.array([n.rotation for n in self.nodes]).reshape(-1, 4)
        s = np.array([n.scale for n in self.nodes]).reshape(-1, 3)
        w = {i: n.weights for i, n in enumerate(self.nodes) if n.weights is not None}
        anim = self._animation(animation) if time is not None else None
        if anim is not None:
            if not np.isfinite(time):
                raise ValueError(f"time must be finite, got {time!r}")
            for ch in anim.channels:
                value = _sample(ch, float(time))
                if ch.path == "translation":
                    t[ch.node] = value
                elif ch.path == "rotation":
                    r[ch.node] = value
                elif ch.path == "scale":
                    s[ch.node] = value
                else:
                    w[ch.node] = value
        return t, r, s, w

    def local_matrices(self, time: float | None = None, animation: int = 0) -> FloatArray:
        """Local matrices ``T R S`` (or the node's fixed matrix) of all nodes, ``(n, 4, 4)``."""
        t, r, s, _ = self.node_states(time, animation)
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
        L = self.local_matrices(time, animation)
        G = np.empty_like(L)
        done = np.zeros(len(L), dtype=bool)

        def visit(i: int) -> None:
            p = self.nodes[i].parent
            if p >= 0 and not done[p]:
                visit(p)
            G[i] = L[i] if p < 0 else G[p] @ L[i]
            done[i] = True

        for i in range(len(L)):
            if not done[i]:
                visit(i)
        return G

    def skin_of(self, node: int) -> GltfSkin:
        """The skin of a mesh node; a clear error if it has none."""
        self._check_node(node)
        k = self.nodes[node].skin
        if k is None:
            raise ValueError(
                f"node {node} ({self.nodes[node].name!r}) of {self.path.name} has no skin: it "
                "is not a skinned mesh"
            )
        return self.skins[k]

    def joint_matrices(self, node: int, time: float | None = None,
                       animation: int = 0) -> FloatArray:
        """Skinning matrices ``G_joint(t) IBM_joint`` of the node's skin, ``(J, 4, 4)``.

        These take bind-pose mesh coordinates to world coordinates (the glTF rule: the
        skinned mesh node's own transform is not applied).
        """
        skin = self.skin_of(node)
        G = self.global_matrices(time, animation)
        return G[skin.joints] @ skin.inverse_bind_matrices

    def morph_weights(self, node: int, time: float | None = None,
                      animation: int = 0) -> FloatArray | None:
        """Morph weights of a mesh node at ``time`` (node's, else the mesh's defaults)."""
        self._check_node(node)
        _, _, _, w = self.node_states(time, animation)
        if node in w:
            return np.asarray(w[node], dtype=float)
        m = self.nodes[node].mesh
        return None if m is None else self.meshes[m].weights

    def mesh_nodes(self) -> list[int]:
        """Indices of the nodes that carry a mesh."""
        return [i for i, n in enumerate(self.nodes) if n.mesh is not None]

    def _check_node(self, node: int) -> None:
        if not (isinstance(node, (int, np.integer)) and 0 <= node < len(self.nodes)):
            raise ValueError(f"node must be an index in 0..{len(self.nodes) - 1}, got {node!r}")

    def pose_mesh(self, node: int, time: float | None = None, *, animation: int = 0,
                  primitive: int = 0, method: str = "lbs") -> FloatArray:
        """World positions of a mesh node's primitive at ``time``: morph, then skin.

        Morph targets are blended with :func:`vrmath.morphing.blend_shapes` (deltas and
        the node's weights at ``time``); a skinned mesh is then deformed with
        :func:`vrmath.skinning.linear_blend_skinning` (``method="lbs"``, what glTF
        viewers do) or :func:`vrmath.skinning.dual_quaternion_skinning` (``"dqs"``) and
        :meth:`joint_matrices`; an unskinned mesh is moved by its node's world matrix.

        Returns
        -------
        ndarray, shape (V, 3)
        """
        self._check_node(node)
        m = self.nodes[node].mesh
        if m is None:
            raise ValueError(f"node {node} ({self.nodes[node].name!r}) has no mesh")
        prims = self.meshes[m].primitives
        if not 0 <= primitive < len(prims):
            raise ValueError(f"primitive must be in 0..{len(prims) - 1}, got {primitive}")
        prim = prims[primitive]
        if method not in ("lbs", "dqs"):
            raise ValueError(f"method must be 'lbs' or 'dqs', got {method!r}")
        p = prim.positions
        if prim.target_positions is not None:
            w = self.morph_weights(node, time, animation)
            if w is None:
                w = np.zeros(len(prim.target_positions))
            if len(w) != len(prim.target_positions):
                raise ValueError(
                    f"{self.path.name}: mesh {m} has {len(prim.target_positions)} morph "
                    f"targets but {len(w)} weights"
                )
            p = blend_shapes(p, prim.target_positions, w, deltas=True)
        if self.nodes[node].skin is None:
            G = self.global_matrices(time, animation)[node]
            return p @ G[:3, :3].T + G[:3, 3]
        if prim.joints is None or prim.weights is None:
            raise ValueError(
                f"{self.path.name}: node {node} has a skin but its mesh has no "
                "JOINTS_0/WEIGHTS_0 attributes"
            )
        T = self.joint_matrices(node, time, animation)
        skin = dual_quaternion_skinning if method == "dqs" else linear_blend_skinning
        # float32 weights in files sum to 1 only within rounding: accept 1e-3 (a file
        # whose weights are really off is still an error) and renormalise
        validate_weights((prim.joints, prim.weights), len(T), tol=1e-3,
                         name=f"{self.path.name}: JOINTS_0/WEIGHTS_0 of mesh {m}")
        wsum = prim.weights.sum(axis=1, keepdims=True)
        return skin(p, (prim.joints, prim.weights / wsum), T)


class _Buffers:
    """Decodes glTF accessors into numpy arrays."""

    def __init__(self, gltf: Any, path: Path):
        self.gltf, self.path = gltf, path
        self.data: list[bytes] = []
        for i, b in enumerate(gltf.buffers):
            if b.uri is None:
                blob = gltf.binary_blob()
                if blob is None:
                    raise ValueError(f"{path.name}: buffer {i} has no uri and there is no GLB blob")
                self.data.append(bytes(blob))
            elif b.uri.startswith("data:"):
                # any media type (application/octet-stream, application/gltf-buffer)
                head, _, payload = b.uri.partition(",")
                if not head.endswith(";base64"):
                    raise ValueError(f"{path.name}: buffer {i} is a data URI without base64")
                self.data.append(base64.b64decode(payload))
            else:
                f = path.parent / b.uri
                if not f.is_file():
                    raise FileNotFoundError(f"{path.name}: buffer file {b.uri!r} not found at {f}")
                self.data.append(f.read_bytes())

    def read(self, index: int | None, what: str) -> np.ndarray:
        if index is None:
            raise ValueError(f"{self.path.name}: {what} has no accessor")
        acc = self.gltf.accessors[index]
        if acc.sparse is not None:
            raise ValueError(
                f"{self.path.name}: accessor {index} ({what}) is a sparse accessor, which "
                "vrmath's glTF reader does not support"
            )
        if acc.componentType not in _COMPONENT or acc.type not in _NCOMP:
            raise ValueError(
                f"{self.path.name}: accessor {index} ({what}) has unsupported component type "
                f"{acc.componentType} / type {acc.type}"
            )
        dtype = np.dtype(_COMPONENT[acc.componentType]).newbyteorder("<")
        nc = _NCOMP[acc.type]
        if acc.bufferView is None:
            out = np.zeros((acc.count, nc), dtype=dtype)
        else:
            view = self.gltf.bufferViews[acc.bufferView]
            raw = self.data[view.buffer]
            start = (view.byteOffset or 0) + (acc.byteOffset or 0)
            elem = dtype.itemsize * nc
            stride = view.byteStride or elem
            if acc.type in ("MAT2", "MAT3") and dtype.itemsize < 4:
                raise ValueError(f"{self.path.name}: padded small-integer matrices are not supported")
            need = start + stride * (acc.count - 1) + elem if acc.count else start
            if need > len(raw):
                raise ValueError(
                    f"{self.path.name}: accessor {index} ({what}) reads past the end of buffer "
                    f"{view.buffer} ({need} > {len(raw)} bytes)"
                )
            rows = np.lib.stride_tricks.as_strided(
                np.frombuffer(raw, dtype=np.uint8, count=need - start, offset=start),
                shape=(acc.count, elem), strides=(stride, 1))
            out = np.ascontiguousarray(rows).view(dtype).reshape(acc.count, nc)
        if acc.normalized:
            info = np.iinfo(dtype)
            out = np.maximum(out.astype(np.float64) / info.max, -1.0)
        return out


def read_gltf(path: str | os.PathLike) -> GltfScene:
    """Read a glTF 2.0 file (``.gltf`` or ``.glb``) into a :class:`GltfScene`.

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
        For features vrmath does not support (required extensions, sparse accessors,
        cubic-spline animation, primitives that are not triangles), and for inconsistent
        files (a skin without inverse bind matrices of the right count, joints without
        weights, morph targets of the wrong size).

    Examples
    --------
    The Khronos SimpleSkin sample (in the shared test data): two joints bending a strip.

    >>> import os, pathlib, vrmath
    >>> root = pathlib.Path(os.environ.get("VRMATH_DATA") or
    ...                     pathlib.Path(vrmath.__file__).parents[2] / "shared" / "data")
    >>> scene = read_gltf(root / "gltf" / "SimpleSkin.gltf")
    >>> len(scene.skins[0].joints), scene.animations[0].duration
    (2, 5.5)
    >>> scene.pose_mesh(0, time=0.0)[-1].round(6)                 # the top right corner
    array([0.5, 2. , 0. ])
    """
    import pygltflib

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"glTF file not found: {p}")
    try:
        g = pygltflib.GLTF2().load(str(p))
    except Exception as exc:  # pygltflib raises various errors for bad JSON
        raise ValueError(f"{p.name} is not a readable glTF 2.0 file: {exc}") from exc
    if g is None:
        raise ValueError(f"{p.name} is not a readable glTF 2.0 file")
    version = getattr(g.asset, "version", None) if g.asset is not None else None
    if version is not None and not str(version).startswith("2"):
        raise ValueError(f"{p.name}: glTF version {version} is not supported (only 2.0)")
    if g.extensionsRequired:
        raise ValueError(
            f"{p.name} requires the extensions {list(g.extensionsRequired)}, which vrmath's "
            "glTF reader does not support"
        )
    buf = _Buffers(g, p)

    meshes = []
    for mi, m in enumerate(g.meshes or []):
        prims = []
        for pi, pr in enumerate(m.primitives):
            where = f"mesh {mi} primitive {pi}"
            mode = 4 if pr.mode is None else pr.mode
            if mode != 4:
                raise ValueError(
                    f"{p.name}: {where} has mode {mode} ({_MODES.get(mode, '?')}); vrmath reads "
                    "triangle meshes (mode 4, TRIANGLES) only"
                )
            a = pr.attributes
            pos = buf.read(a.POSITION, f"{where} POSITION").astype(np.float64)
            nv = len(pos)
            faces = (buf.read(pr.indices, f"{where} indices").astype(np.int64).reshape(-1, 3)
                     if pr.indices is not None else np.arange(nv, dtype=np.int64).reshape(-1, 3))
            if faces.size and faces.max() >= nv:
                raise ValueError(f"{p.name}: {where} has indices up to {faces.max()} for {nv} vertices")
            normals = (buf.read(a.NORMAL, f"{where} NORMAL").astype(np.float64)
                       if a.NORMAL is not None else None)
            joints, weights = [], []
            k = 0
            while getattr(a, f"JOINTS_{k}", None) is not None or getattr(a, f"WEIGHTS_{k}", None) is not None:
                ji, wi = getattr(a, f"JOINTS_{k}", None), getattr(a, f"WEIGHTS_{k}", None)
                if ji is None or wi is None:
                    raise ValueError(f"{p.name}: {where} has JOINTS_{k} or WEIGHTS_{k} without the other")
                joints.append(buf.read(ji, f"{where} JOINTS_{k}").astype(np.int64))
                weights.append(buf.read(wi, f"{where} WEIGHTS_{k}").astype(np.float64))
                k += 1
            tp, tn = None, None
            if pr.targets:
                tp = np.stack([
                    buf.read(t["POSITION"], f"{where} target {j} POSITION").astype(np.float64)
                    if t.get("POSITION") is not None else np.zeros((nv, 3))
                    for j, t in enumerate(pr.targets)])
                if any(t.get("NORMAL") is not None for t in pr.targets):
                    tn = np.stack([
                        buf.read(t["NORMAL"], f"{where} target {j} NORMAL").astype(np.float64)
                        if t.get("NORMAL") is not None else np.zeros((nv, 3))
                        for j, t in enumerate(pr.targets)])
                if tp.shape[1] != nv:
                    raise ValueError(f"{p.name}: {where} morph targets have {tp.shape[1]} vertices, "
                                     f"the mesh has {nv}")
            prims.append(GltfPrimitive(
                pos, faces, normals,
                np.concatenate(joints, axis=1) if joints else None,
                np.concatenate(weights, axis=1) if weights else None, tp, tn))
        meshes.append(GltfMesh(m.name or f"mesh{mi}", prims,
                               np.asarray(m.weights, dtype=float) if m.weights else None))

    nodes = []
    for ni, n in enumerate(g.nodes or []):
        rot = np.asarray(n.rotation if n.rotation is not None else [0, 0, 0, 1], dtype=float)
        nodes.append(GltfNode(
            n.name or f"node{ni}", -1, list(n.children or []), n.mesh, n.skin,
            np.asarray(n.translation if n.translation is not None else [0, 0, 0], dtype=float),
            rot[[3, 0, 1, 2]],
            np.asarray(n.scale if n.scale is not None else [1, 1, 1], dtype=float),
            np.asarray(n.matrix, dtype=float).reshape(4, 4).T if n.matrix is not None else None,
            np.asarray(n.weights, dtype=float) if getattr(n, "weights", None) else None))
    for ni, n in enumerate(nodes):
        for c in n.children:
            if not 0 <= c < len(nodes) or nodes[c].parent >= 0:
                raise ValueError(f"{p.name}: node {ni} lists an invalid or shared child {c}")
            nodes[c].parent = ni

    skins = []
    for si, s in enumerate(g.skins or []):
        joints = np.asarray(s.joints, dtype=np.int64)
        if s.inverseBindMatrices is None:
            ibm = np.tile(np.eye(4), (len(joints), 1, 1))
        else:
            ibm = buf.read(s.inverseBindMatrices, f"skin {si} inverseBindMatrices")
            ibm = ibm.astype(np.float64).reshape(-1, 4, 4).transpose(0, 2, 1)
        if len(ibm) != len(joints):
            raise ValueError(
                f"{p.name}: skin {si} has {len(joints)} joints but {len(ibm)} inverse bind matrices"
            )
        skins.append(GltfSkin(s.name or f"skin{si}", joints, ibm, s.skeleton))
    for ni, n in enumerate(nodes):
        if n.skin is not None and not 0 <= n.skin < len(skins):
            raise ValueError(f"{p.name}: node {ni} refers to skin {n.skin}, but the file has "
                             f"{len(skins)} skins")
        if n.mesh is not None:
            prim = meshes[n.mesh].primitives[0]
            if n.skin is None and prim.joints is not None:
                raise ValueError(
                    f"{p.name}: node {ni} has a mesh with JOINTS_0/WEIGHTS_0 but no skin: the "
                    "joints are indices into a skin that is missing"
                )
            if n.skin is not None and prim.joints is not None \
                    and prim.joints.max(initial=0) >= len(skins[n.skin].joints):
                raise ValueError(
                    f"{p.name}: mesh {n.mesh} refers to joint {prim.joints.max()}, but skin "
                    f"{n.skin} has {len(skins[n.skin].joints)} joints"
                )

    animations = []
    for ai, a in enumerate(g.animations or []):
        channels = []
        for ci, c in enumerate(a.channels):
            smp = a.samplers[c.sampler]
            interp = smp.interpolation or "LINEAR"
            if interp not in ("LINEAR", "STEP"):
                raise ValueError(
                    f"{p.name}: animation {ai} channel {ci} uses {interp} interpolation; vrmath "
                    "supports LINEAR and STEP"
                )
            if c.target.node is None:
                continue  # channels without a node target nothing the spec defines
            times = buf.read(smp.input, f"animation {ai} sampler input").astype(np.float64).ravel()
            vals = buf.read(smp.output, f"animation {ai} sampler output").astype(np.float64)
            path = c.target.path
            if path not in ("translation", "rotation", "scale", "weights"):
                raise ValueError(f"{p.name}: animation {ai} channel {ci} targets {path!r}")
            vals = vals.reshape(len(times), -1)
            if path == "rotation":
                vals = vals[:, [3, 0, 1, 2]]
            if np.any(np.diff(times) <= 0):
                raise ValueError(f"{p.name}: animation {ai} channel {ci} has key times that do not increase")
            channels.append(GltfChannel(int(c.target.node), path, interp, times, vals))
        animations.append(GltfAnimation(a.name or f"animation{ai}", channels))

    sc = g.scene if g.scene is not None else 0
    roots = list(g.scenes[sc].nodes) if g.scenes else [i for i, n in enumerate(nodes) if n.parent < 0]
    return GltfScene(nodes, meshes, skins, animations, roots, p)
