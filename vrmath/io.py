"""Reading meshes: Wavefront OBJ, the ICT face, and (from :mod:`vrmath.gltf`) glTF 2.0.

(The lectures' "ICT head if it is there, else the procedural face" is
:func:`vrmath.course.load_face`.)

* :func:`read_obj` — positions, faces (triangulated) and per-vertex normals of an OBJ.
* :func:`read_ict_face` — the ICT FaceKit neutral head and expression targets (OBJ).
* :func:`read_gltf` — a glTF 2.0 file as a :class:`~vrmath.gltf.GltfScene` (skins, morph
  targets, animations, evaluated at a time by ``pose_mesh``); it lives in
  :mod:`vrmath.gltf` (reader and evaluation) and is offered here beside the other readers.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .gltf import (GltfAnimation, GltfChannel, GltfMesh, GltfNode, GltfPrimitive, GltfScene,
                   GltfSkin, read_gltf)
from .meshes import FaceModel

__all__ = [
    "ObjMesh",
    "read_obj",
    "read_ict_face",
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
    vn = np.array(" ".join(vn_lines).split(), dtype=float).reshape(-1, 3) if vn_lines else None
    tris, cells, normals = _obj_faces(f_lines, len(verts), vn, p)
    return ObjMesh(verts, tris, cells, normals)


def _obj_faces(f_lines: list[list[str]], nv: int, vn: FloatArray | None, p: Path):
    """Triangles (fans), VTK cells and averaged per-vertex normals of OBJ ``f`` records."""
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
    return np.array(tris, dtype=np.int64).reshape(-1, 3), np.array(cells, dtype=np.int64), normals


#: The expression targets of the ICT FaceKit subset in the data folder's ``face``
#: (:func:`vrmath.datasets.data_root`).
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
    >>> from vrmath.datasets import data_root
    >>> face = read_ict_face(data_root() / "face", ["jawOpen"])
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
