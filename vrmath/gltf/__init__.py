"""glTF 2.0: skinned and morphing meshes with their animations, read and evaluated.

* :mod:`vrmath.gltf.reader` — file -> checked data (:func:`read_document`,
  :class:`GltfDocument`): the node hierarchy, meshes (positions, normals, triangles, every
  ``JOINTS_n``/``WEIGHTS_n`` set, morph targets), skins and animations, decoded from the
  JSON and its buffers (sparse accessors, normalized integers, ``KHR_mesh_quantization``).
* :mod:`vrmath.gltf.scene` — that data at a time (:class:`GltfScene`): animation
  sampling (``LINEAR``, ``STEP``, ``CUBICSPLINE``), node matrices, and
  :meth:`GltfScene.pose_mesh`, which morphs with :mod:`vrmath.morphing` and skins with
  :mod:`vrmath.skinning`.

:func:`read_gltf` does both steps; it is also ``vrmath.io.read_gltf``.
"""
from __future__ import annotations

from .reader import (GltfAnimation, GltfChannel, GltfDocument, GltfMesh, GltfNode,
                     GltfPrimitive, GltfSkin, read_document)
from .scene import GltfScene, read_gltf

__all__ = ["GltfPrimitive", "GltfMesh", "GltfNode", "GltfSkin", "GltfChannel", "GltfAnimation",
           "GltfDocument", "GltfScene", "read_document", "read_gltf"]
