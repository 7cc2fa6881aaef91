"""Writing glTF test files and asking VTK about them (shared by the glTF tests).

:class:`Derived` loads a sample, embeds its buffers as data URIs so that a copy written
to a temporary folder stands alone, and appends new accessors from numpy arrays (dense,
sparse, any component type).  The encoders here are written from the specification
independently of ``vrmath.gltf._binary``'s decoders, so that a test round trip checks one
against the other.  :func:`vtk_reader_positions` and :class:`VtkImporter` are the two
VTK evaluators (see ``test_io_gltf.py``).
"""
from __future__ import annotations

import base64
import copy
import json
import os
import struct
from pathlib import Path

import numpy as np

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkOSOpenGLRenderWindow")

import vtk  # noqa: E402  (a dependency through pyvista)
from vtk.util.numpy_support import vtk_to_numpy  # noqa: E402

CTYPE = {np.dtype(np.int8): 5120, np.dtype(np.uint8): 5121, np.dtype(np.int16): 5122,
         np.dtype(np.uint16): 5123, np.dtype(np.uint32): 5125, np.dtype(np.float32): 5126}
TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
DTYPE = {v: k for k, v in CTYPE.items()}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def split_glb(raw: bytes) -> tuple[dict, bytes | None]:
    """JSON and binary chunk of a GLB file (container version 2)."""
    magic, version, length = struct.unpack_from("<4sII", raw)
    assert magic == b"glTF" and version == 2 and length == len(raw)
    n, _ = struct.unpack_from("<II", raw, 12)
    doc = json.loads(raw[20:20 + n])
    blob = None
    if 20 + n < len(raw):
        m, _ = struct.unpack_from("<II", raw, 20 + n)
        blob = raw[28 + n: 28 + n + m]
    return doc, blob


def glb_bytes(doc: dict, blob: bytes | None, version: int = 2) -> bytes:
    """A GLB container: header, JSON chunk (space padded), BIN chunk (zero padded)."""
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    chunks = struct.pack("<II", len(js), 0x4E4F534A) + js
    if blob is not None:
        blob = blob + b"\0" * (-len(blob) % 4)
        chunks += struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<4sII", b"glTF", version, 12 + len(chunks)) + chunks


def data_uri(b: bytes) -> str:
    return "data:application/octet-stream;base64," + base64.b64encode(b).decode()


class Derived:
    """A sample's JSON with every buffer embedded, to modify and write elsewhere."""

    def __init__(self, path: Path):
        path = Path(path)
        raw = path.read_bytes()
        if raw[:4] == b"glTF":
            self.doc, blob = split_glb(raw)
        else:
            self.doc, blob = json.loads(raw), None
        for b in self.doc.get("buffers", []):
            if "uri" not in b:
                data = blob
            elif b["uri"].startswith("data:"):
                data = base64.b64decode(b["uri"].partition(",")[2])
            else:
                data = (path.parent / b["uri"]).read_bytes()
            b["uri"] = data_uri(data)

    @classmethod
    def empty(cls) -> "Derived":
        """A document with no content but the required ``asset``, to add accessors to."""
        d = cls.__new__(cls)
        d.doc = {"asset": {"version": "2.0"}, "buffers": [], "bufferViews": [], "accessors": []}
        return d

    def copy(self) -> "Derived":
        return copy.deepcopy(self)

    def raw(self, accessor: int) -> np.ndarray:
        """The stored (not normalized) elements of a dense accessor, ``(count, width)``."""
        a = self.doc["accessors"][accessor]
        v = self.doc["bufferViews"][a["bufferView"]]
        data = base64.b64decode(self.doc["buffers"][v["buffer"]]["uri"].partition(",")[2])
        dt = np.dtype(DTYPE[a["componentType"]]).newbyteorder("<")
        w = WIDTH[a["type"]]
        stride = v.get("byteStride") or dt.itemsize * w
        start = v.get("byteOffset", 0) + a.get("byteOffset", 0)
        rows = [np.frombuffer(data, dt, w, start + i * stride) for i in range(a["count"])]
        return np.array(rows)

    def view(self, data: bytes) -> int:
        """Append ``data`` as a new buffer with one buffer view; returns the view index."""
        self.doc["buffers"].append({"uri": data_uri(data), "byteLength": len(data)})
        self.doc["bufferViews"].append({"buffer": len(self.doc["buffers"]) - 1,
                                        "byteLength": len(data)})
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, a: np.ndarray, normalized: bool = False, **extra) -> int:
        """Append a dense accessor for ``a`` (count, width) in its own dtype."""
        a = np.asarray(a)
        a = a.reshape(len(a), -1)
        acc = {"bufferView": self.view(a.astype(a.dtype.newbyteorder("<")).tobytes()),
               "componentType": CTYPE[a.dtype], "count": len(a), "type": TYPE[a.shape[1]], **extra}
        if normalized:
            acc["normalized"] = True
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def sparse_accessor(self, dense: np.ndarray, base: np.ndarray | None = None) -> int:
        """Append a sparse accessor equal to ``dense``: rows that differ from ``base``
        (zeros if None, then no buffer view) are listed as substitutions."""
        dense = np.asarray(dense, dtype=np.float32)
        dense = dense.reshape(len(dense), -1)
        ref = np.zeros_like(dense) if base is None else np.asarray(base, np.float32).reshape(dense.shape)
        rows = np.flatnonzero(np.any(dense != ref, axis=1)).astype(np.uint32)
        acc = {"componentType": 5126, "count": len(dense), "type": TYPE[dense.shape[1]],
               "sparse": {"count": len(rows),
                          "indices": {"bufferView": self.view(rows.astype("<u4").tobytes()),
                                      "byteOffset": 0, "componentType": 5125},
                          "values": {"bufferView": self.view(dense[rows].astype("<f4").tobytes()),
                                     "byteOffset": 0}}}
        if base is not None:
            acc["bufferView"] = self.view(ref.astype("<f4").tobytes())
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def write(self, path: Path) -> Path:
        path = Path(path)
        if path.suffix == ".glb":
            path.write_bytes(glb_bytes(self.doc, None))
        else:
            path.write_text(json.dumps(self.doc))
        return path


def vtk_reader_positions(path, t) -> list[np.ndarray]:
    """Positions of every mesh as ``vtkGLTFReader`` deforms them on the CPU at time ``t``."""
    r = vtk.vtkGLTFReader()
    r.SetFileName(str(path))
    r.SetApplyDeformationsToGeometry(True)
    r.UpdateInformation()
    for a in range(r.GetNumberOfAnimations()):
        r.EnableAnimation(a)
    r.UpdateTimeStep(t)
    it = r.GetOutput().NewIterator()
    it.InitTraversal()
    out = []
    while not it.IsDoneWithTraversal():
        out.append(vtk_to_numpy(it.GetCurrentDataObject().GetPoints().GetData()).astype(float))
        it.GoToNextItem()
    return out


class VtkImporter:
    """``vtkGLTFImporter``: the scene importer, whose deformation runs in a vertex shader.

    ``UpdateAtTimeValue(t)`` applies the animations and sets, on the actor, the user
    matrix (the mesh node's world matrix), the uniform ``jointMatrices`` (inverse(mesh
    node world) x joint world x inverse bind matrix per joint) and ``morphWeights``; the
    polydata keeps the bind-pose points and ``JOINTS_0``/``WEIGHTS_0``/``targetN_position``.
    :meth:`positions` applies the shader's formula ``M (sum_k w_k J[j_k]) (p + sum_m a_m d_m)``.
    """

    def __init__(self, path):
        self.imp = vtk.vtkGLTFImporter()
        self.imp.SetFileName(str(path))
        self.ren = vtk.vtkRenderer()
        self.win = vtk.vtkRenderWindow()
        self.win.SetOffScreenRendering(1)
        self.win.AddRenderer(self.ren)
        self.imp.SetRenderWindow(self.win)
        self.imp.Update()
        for a in range(self.imp.GetNumberOfAnimations()):
            self.imp.EnableAnimation(a)
        self.actor = self.ren.GetActors().GetLastActor()

    def positions(self, t):
        self.imp.UpdateAtTimeValue(t)
        pd = self.actor.GetMapper().GetInput()
        arr = lambda n: vtk_to_numpy(pd.GetPointData().GetArray(n)).astype(float)  # noqa: E731
        p = vtk_to_numpy(pd.GetPoints().GetData()).astype(float)
        u = self.actor.GetShaderProperty().GetVertexCustomUniforms()
        names = [u.GetNthUniformName(i) for i in range(u.GetNumberOfUniforms())]
        if "morphWeights" in names:
            mw = []
            u.GetUniform1fv("morphWeights", mw)
            for m, a in enumerate(mw):
                p = p + a * arr(f"target{m}_position")
        if "jointMatrices" in names:
            flat = []
            u.GetUniformMatrix4x4v("jointMatrices", flat)
            J = np.asarray(flat).reshape(-1, 4, 4).transpose(0, 2, 1)  # stored column-major
            j = arr("JOINTS_0").astype(int)
            w = arr("WEIGHTS_0")
            S = np.einsum("vk,vkij->vij", w, J[j])
            p = np.einsum("vij,vj->vi", S, np.c_[p, np.ones(len(p))])[:, :3]
        m = self.actor.GetUserMatrix()
        M = np.array([[m.GetElement(i, k) for k in range(4)] for i in range(4)])
        return p @ M[:3, :3].T + M[:3, 3]


# ---- files derived from the samples ---------------------------------------------------
def with_interpolation(src: Path, interpolation: str, seed: int = 0) -> Derived:
    """Every sampler of ``src`` switched to ``interpolation``; for CUBICSPLINE each key
    gets random in- and out-tangents (scale 0.5) around the sample's key values."""
    d = Derived(src)
    rng = np.random.default_rng(seed)
    for a in d.doc.get("animations", []):
        for smp in a["samplers"]:
            smp["interpolation"] = interpolation
            if interpolation != "CUBICSPLINE":
                continue
            n = d.doc["accessors"][smp["input"]]["count"]
            acc = d.doc["accessors"][smp["output"]]
            v = d.raw(smp["output"]).astype(np.float32).reshape(n, -1)
            tan = (0.5 * rng.normal(size=(n, 2, v.shape[1]))).astype(np.float32)
            keys = np.stack([tan[:, 0], v, tan[:, 1]], axis=1)   # in-tangent, value, out
            smp["output"] = d.accessor(keys.reshape(-1, WIDTH[acc["type"]]))
    return d


def with_sparse_positions(src: Path, zero_base: bool) -> Derived:
    """POSITION (and morph-target POSITION) accessors of ``src`` as sparse accessors that
    decode to the same arrays: over zeros (``zero_base``, no buffer view) or over a copy
    with every third row set to 7 (a buffer view the substitutions repair)."""
    d = Derived(src)
    for m in d.doc["meshes"]:
        for prim in m["primitives"]:
            for attrs in [prim["attributes"], *prim.get("targets", [])]:
                dense = d.raw(attrs["POSITION"])
                base = None
                if not zero_base:
                    base = dense.copy()
                    base[::3] = 7
                attrs["POSITION"] = d.sparse_accessor(dense, base)
    return d


def quantized_morph_cube(src: Path, required: bool) -> tuple[Derived, float]:
    """AnimatedMorphCube with KHR_mesh_quantization: positions and target deltas as
    normalized int16, normals as normalized int8.  The mesh moves to a child node whose
    translation and scale undo the quantization, as the extension intends.  Returns the
    file and the position quantum (model units)."""
    d = Derived(src)
    prim = d.doc["meshes"][0]["primitives"][0]
    attrs = prim["attributes"]
    p = d.raw(attrs["POSITION"]).astype(float)
    deltas = [d.raw(t["POSITION"]).astype(float) for t in prim["targets"]]
    lo = p.min(axis=0)
    scale = max(np.ptp(p, axis=0).max(), 2 * max(np.abs(x).max() for x in deltas))
    attrs["POSITION"] = d.accessor(np.round((p - lo) / scale * 32767).astype(np.int16), True)
    for t, x in zip(prim["targets"], deltas):
        t["POSITION"] = d.accessor(np.round(x / scale * 32767).astype(np.int16), True)
        if "NORMAL" in t:
            t["NORMAL"] = d.accessor(np.round(d.raw(t["NORMAL"]) * 127).astype(np.int8), True)
    attrs["NORMAL"] = d.accessor(np.round(d.raw(attrs["NORMAL"]) * 127).astype(np.int8), True)
    d.doc["nodes"].append({"mesh": 0, "translation": lo.tolist(), "scale": [scale] * 3})
    del d.doc["nodes"][0]["mesh"]
    d.doc["nodes"][0]["children"] = [1]
    for c in d.doc["animations"][0]["channels"]:
        c["target"]["node"] = 1
    d.doc["extensionsUsed"] = ["KHR_mesh_quantization"]
    if required:
        d.doc["extensionsRequired"] = ["KHR_mesh_quantization"]
    return d, scale / 32767


def quantized_rig(src: Path) -> tuple[Derived, float]:
    """RiggedSimple with KHR_mesh_quantization: positions as plain (not normalized)
    uint16 with the dequantization folded into the inverse bind matrices (a skinned
    mesh ignores its node's transform), weights as normalized uint8 summing to 255.
    Returns the file and the position quantum (model units)."""
    d = Derived(src)
    attrs = d.doc["meshes"][0]["primitives"][0]["attributes"]
    skin = d.doc["skins"][0]
    p = d.raw(attrs["POSITION"]).astype(float)
    lo, q = p.min(axis=0), np.ptp(p, axis=0).max() / 65535
    attrs["POSITION"] = d.accessor(np.round((p - lo) / q).astype(np.uint16))
    deq = np.eye(4)
    deq[:3, :3] *= q
    deq[:3, 3] = lo
    ibm = d.raw(skin["inverseBindMatrices"]).astype(float).reshape(-1, 4, 4).transpose(0, 2, 1)
    skin["inverseBindMatrices"] = d.accessor(
        (ibm @ deq).transpose(0, 2, 1).reshape(-1, 16).astype(np.float32))
    w = np.round(d.raw(attrs["WEIGHTS_0"]).astype(float) * 255).astype(int)
    w[np.arange(len(w)), w.argmax(axis=1)] += 255 - w.sum(axis=1)   # sums of exactly 255
    attrs["WEIGHTS_0"] = d.accessor(w.astype(np.uint8), True)
    d.doc["extensionsUsed"] = d.doc["extensionsRequired"] = ["KHR_mesh_quantization"]
    return d, q


def with_scaled_weights(src: Path, factor: float) -> Derived:
    """``src`` with every WEIGHTS_0 multiplied by ``factor`` (sums of ``factor``)."""
    d = Derived(src)
    for m in d.doc["meshes"]:
        for prim in m["primitives"]:
            a = prim["attributes"]
            a["WEIGHTS_0"] = d.accessor((d.raw(a["WEIGHTS_0"]) * factor).astype(np.float32))
    return d


def with_two_weight_sets(src: Path) -> Derived:
    """``src`` with each vertex's four influences split over two sets: JOINTS_0/WEIGHTS_0
    keep the first two, JOINTS_1/WEIGHTS_1 hold the last two (moved to the front, the
    rest zero, so no joint has two non-zero weights).  Poses exactly as ``src``."""
    d = Derived(src)
    for m in d.doc["meshes"]:
        for prim in m["primitives"]:
            a = prim["attributes"]
            j, w = d.raw(a["JOINTS_0"]), d.raw(a["WEIGHTS_0"]).astype(np.float32)
            keep = np.array([1, 1, 0, 0], dtype=np.float32)
            a["WEIGHTS_0"] = d.accessor(w * keep)
            a["JOINTS_1"] = d.accessor(j[:, [2, 3, 0, 1]])
            a["WEIGHTS_1"] = d.accessor(w[:, [2, 3, 0, 1]] * keep)
    return d
