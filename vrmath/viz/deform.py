"""Scenes for the deformation lectures: skinning (LBS beside DQS) and blend shapes.

Every frame the meshes' points *and normals* are rewritten in place with the results of
vrmath's own functions (:func:`vrmath.skinning.linear_blend_skinning`,
:func:`vrmath.skinning.dual_quaternion_skinning`, :func:`vrmath.morphing.blend_shapes`,
:func:`vrmath.meshes.vertex_normals`); nothing is rebuilt.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..course import load_face
from ..datasets import data_root
from ..quaternion import quat_from_axis_angle, quat_identity, quat_multiply
from .scene import Scene, slider

__all__ = ["SkinningScene", "GltfSkinScene", "BlendShapeScene", "shared_data_root", "load_face"]

#: The data folder (:func:`vrmath.datasets.data_root`) under the name lecture 06 uses;
#: ``load_face`` (lecture 07) is :func:`vrmath.course.load_face`.
shared_data_root = data_root


def _triangles_polydata(pv: Any, points: NDArray[np.float64], faces: NDArray[np.int64]) -> Any:
    cells = np.c_[np.full(len(faces), 3), faces].ravel()
    return pv.PolyData(np.array(points, dtype=np.float64), cells)


class SkinningScene(Scene):
    """The lecture's two-bone arm: linear blend skinning beside dual-quaternion skinning.

    The skin is coloured by the forearm's weight (blue: upper arm only, red: forearm
    only, white: 50/50 at the elbow) and striped lengthwise (:attr:`STRIPES` darker
    stripes around the arm), so that a twist shows as stripes turning.  Sliders bend the elbow, twist the
    forearm about its own axis and lift the shoulder.  At a twist of 180 degrees LBS
    collapses the elbow to a "candy wrapper"; DQS keeps its radius.  Beside them (with
    ``rigid=True``) the skin without blending: each vertex follows its heaviest bone
    alone, and the elbow tears and folds.  Readouts: the elbow ring's radius and the
    mesh volume (:func:`vrmath.meshes.mesh_volume`) as shares of the rest pose.

    Parameters
    ----------
    window_size : (int, int)
    n_around, n_along : int
        Resolution of the arm (:func:`vrmath.course.two_bone_arm`).
    rigid : bool
        Show the rigid (unblended) skin as a third panel.

    Examples
    --------
    >>> s = SkinningScene(window_size=(320, 160))
    >>> s.set_values(bend=0.0, twist=180.0, lift=0.0)
    >>> s.elbow_radius("lbs") < 0.01 < 0.049 < s.elbow_radius("dqs")
    True
    >>> s.close()
    """

    #: The blended methods, each drawn through :meth:`skin` (an exercise overrides it).
    METHODS = ("lbs", "dqs")
    #: Dark stripes along the arm (with as many light ones between), to make a twist visible.
    STRIPES = 6

    def __init__(self, window_size: tuple[int, int] = (880, 400), n_around: int = 64,
                 n_along: int = 160, rigid: bool = True) -> None:
        from .. import course, meshes, skinning

        self.panels = self.METHODS + (("rigid",) if rigid else ())
        super().__init__(shape=(1, len(self.panels)), window_size=window_size)
        self._skinning, self._meshes = skinning, meshes
        self.arm = course.two_bone_arm(n_around=n_around, n_along=n_along)
        arm = self.arm
        # the rig is checked and laid out once; a frame only checks the two bone matrices
        self._skin = skinning.Skin(arm.vertices, arm.weights, normals=arm.normals)
        self._bone = np.argmax(arm.weights, axis=1)
        self.rest_volume = float(meshes.mesh_volume(arm.vertices, arm.faces))
        self.add_control("bend", slider("elbow bend about Z (deg)", 60.0, -150, 150, 1))
        self.add_control("twist", slider("forearm twist about X (deg)", 0.0, -180, 180, 1))
        self.add_control("lift", slider("shoulder lift about Z (deg)", 0.0, -90, 90, 1))
        pv = self._pv
        import matplotlib

        # weight colours, darkened on every other stripe around the arm's (x) axis
        rgb = matplotlib.colormaps["coolwarm"](arm.weights[:, 1])[:, :3]
        around = np.arctan2(arm.vertices[:, 2], arm.vertices[:, 1])
        dark = (np.floor((around + np.pi) / (2 * np.pi) * 2 * self.STRIPES) % 2 == 1)
        dark &= np.hypot(arm.vertices[:, 1], arm.vertices[:, 2]) > 0.5 * arm.radius
        rgb[dark] *= 0.62
        self.skin_rgb = np.round(255 * rgb).astype(np.uint8)
        titles = {"lbs": "linear blend skinning (LBS)", "dqs": "dual-quaternion skinning (DQS)",
                  "rigid": "rigid: each vertex on one bone"}
        for c, m in enumerate(self.panels):
            self.subplot(0, c)
            mesh = _triangles_polydata(pv, arm.vertices, arm.faces)
            mesh.point_data["Normals"] = arm.normals.copy()
            mesh.point_data["forearm weight"] = arm.weights[:, 1].copy()
            mesh.point_data["skin rgb"] = self.skin_rgb
            # (the rigid skin folds into itself at the elbow, where back faces can show)
            self.add_mesh(m, mesh, scalars="skin rgb", rgb=True, specular=0.3,
                          closed=m != "rigid")
            self.add_readout(f"title_{m}", titles[m], font_size=9)
            self.add_readout(f"info_{m}", "", position="lower_left", font_size=9)
            # aimed above the straight arm: a bent forearm rises up to 0.35 m
            self.plotter.camera_position = [(0.30, 0.50, 1.05), (0.30, 0.14, 0.0), (0, 1, 0)]
            # a narrower panel needs to see more: keep the arm's width in view
            # (the view was made for panels of 440 x 400 px)
            self.plotter.camera.zoom(min(1.0, 0.95 * (window_size[0] / len(self.panels))
                                         / window_size[1] / 1.1))
        self.plotter.link_views()
        self.apply()

    def rigid_skin(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Positions and normals with every vertex moved by its heaviest bone alone."""
        T = self.transforms()[self._bone]                   # (n, 4, 4)
        p = np.einsum("nij,nj->ni", T[:, :3, :3], self.arm.vertices) + T[:, :3, 3]
        n = np.einsum("nij,nj->ni", T[:, :3, :3], self.arm.normals)
        return p, n

    def transforms(self) -> NDArray[np.float64]:
        """Bone skinning matrices ``(2, 4, 4)`` of the current sliders."""
        bend, twist, lift = np.radians([self.widgets[k].value for k in ("bend", "twist", "lift")])
        z, x = [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]
        # twist about the forearm's own axis first, then bend the elbow
        elbow = quat_multiply(quat_from_axis_angle(z, bend), quat_from_axis_angle(x, twist))
        shoulder = quat_from_axis_angle(z, lift) if lift else quat_identity()
        return self.arm.bone_transforms(shoulder, elbow)

    def skin(self, method: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Skinned ``(positions, normals)`` by ``"lbs"`` or ``"dqs"``.

        Every frame goes through this method, so a subclass that overrides it (an
        exercise showing the student's own skinning) drives the scene.
        """
        if method not in self.METHODS:
            raise ValueError(f"method must be one of {self.METHODS}, got {method!r}")
        T = self.transforms()
        return self._skin.lbs(T) if method == "lbs" else self._skin.dqs(T)

    def elbow_radius(self, method: str) -> float:
        """Mean distance of the elbow ring's vertices from their centre (rest: the radius)."""
        p = np.asarray(self.meshes[method].points)[self.arm.elbow_ring]
        return float(np.linalg.norm(p - p.mean(axis=0), axis=1).mean())

    def volume_ratio(self, method: str) -> float:
        """Mesh volume over the rest volume."""
        p = np.asarray(self.meshes[method].points, dtype=np.float64)
        return float(self._meshes.mesh_volume(p, self.arm.faces)) / self.rest_volume

    def apply(self) -> None:
        for m in self.panels:
            p, n = self.rigid_skin() if m == "rigid" else self.skin(m)
            self.update(m, p, n)
            self.set_readout(f"info_{m}", f"elbow radius {100 * self.elbow_radius(m) / self.arm.radius:.0f}%"
                             f" of rest\nvolume {100 * self.volume_ratio(m):.1f}% of rest")


class BlendShapeScene(Scene):
    """A face with one slider per blend-shape target: ``M = N + sum_i w_i D_i``.

    The ICT FaceKit head (26,719 vertices) when the shared data is there, else the
    procedural face of :func:`vrmath.course.procedural_face`.  Weights run from -1 to 1.5:
    negative weights and weights above one extrapolate.  The checkbox shows the weighted
    difference vectors ``w_i D_i`` as line segments from the neutral face.

    Parameters
    ----------
    face : FaceModel, optional
        Default :func:`load_face`.
    max_arrows : int
        At most this many difference vectors are drawn (a fixed subsample).

    Examples
    --------
    >>> from vrmath import course
    >>> s = BlendShapeScene(course.procedural_face(16, 24), window_size=(200, 160))
    >>> s.set_values(jawOpen=1.0)
    >>> bool(np.allclose(s.meshes["face"].points, s.face.targets[0]))
    True
    >>> s.close()
    """

    def __init__(self, face: Any = None, window_size: tuple[int, int] = (640, 480),
                 max_arrows: int = 1500, source: str | None = None) -> None:
        from .. import meshes, morphing

        super().__init__(shape=(1, 1), window_size=window_size)
        if face is None:
            face, source = load_face()
        self.face, self.source = face, source or "given"
        self._morphing, self._vn = morphing, meshes.vertex_normals
        self.deltas = np.ascontiguousarray(face.targets - face.neutral)
        # A target moves a small part of the face (jawOpen about a fifth of the ICT head):
        # the sparse deltas blend a frame in 0.2-0.5 ms; the dense product took 7 ms in a scene here.
        self._sparse = morphing.blend_shape_deltas(face.neutral, face.targets, sparse=True)
        for k, name in enumerate(face.names):
            self.add_control(name, slider(f"{name}", 0.0, -1.0, 1.5, 0.05))
        import ipywidgets as w

        self.add_control("arrows", w.Checkbox(value=False, description="show difference vectors"))
        pv = self._pv
        mesh = _triangles_polydata(pv, face.neutral, face.faces)
        mesh.point_data["Normals"] = self._vn(face.neutral, face.faces)
        self.add_mesh("face", mesh, color="#e8c4a8", specular=0.2)
        # difference vectors: a fixed subsample of the vertices that any target moves
        moved = np.flatnonzero(np.abs(self.deltas).max(axis=(0, 2)) > 0)
        rng = np.random.default_rng(0)
        self.arrow_idx = np.sort(rng.choice(moved, min(max_arrows, len(moved)), replace=False))
        n = len(self.arrow_idx)
        start = face.neutral[self.arrow_idx]
        lines = pv.PolyData(np.r_[start, start].astype(np.float64),
                            lines=np.c_[np.full(n, 2), np.arange(n), n + np.arange(n)].ravel())
        self.add_mesh("arrows", lines, color="#c00000", line_width=2, normals=False)
        self.add_readout("title", f"blend shapes, {source} face: {len(face.neutral):,} vertices, "
                         f"{len(face.names)} targets", font_size=9)
        self.add_readout("info", "", position="lower_left", font_size=9)
        size = np.ptp(face.neutral, axis=0).max()
        centre = face.neutral.mean(axis=0)
        self.plotter.camera_position = [tuple(centre + [0.35 * size, 0.15 * size, 2.2 * size]),
                                        tuple(centre), (0, 1, 0)]
        self.apply()

    def weights(self) -> NDArray[np.float64]:
        """The slider weights, one per target."""
        return np.array([self.widgets[n].value for n in self.face.names], dtype=np.float64)

    def apply(self) -> None:
        w = self.weights()
        p = self._morphing.blend_shapes(self.face.neutral, self._sparse, w)
        self.update("face", p, self._vn(p, self.face.faces))
        show = bool(self.widgets["arrows"].value)
        self.actors["arrows"].SetVisibility(show)
        if show:
            start = self.face.neutral[self.arrow_idx]
            d = np.einsum("k,kvc->vc", w, self.deltas[:, self.arrow_idx])
            self.update("arrows", np.r_[start, start + d])
        active = [f"{n} {v:+.2f}" for n, v in zip(self.face.names, w) if v != 0]
        # two weights a line: many at once would run off the frame
        lines = [", ".join(active[k:k + 2]) for k in range(0, len(active), 2)]
        self.set_readout("info", "weights: " + (",\n".join(lines) if active else "all zero (neutral)"))


class GltfSkinScene(Scene):
    """A skinned glTF 2.0 model played through its animation, LBS beside DQS.

    The file is read with :func:`vrmath.io.read_gltf`; every frame is
    :meth:`vrmath.io.GltfScene.pose_mesh` at the slider's time with ``method="lbs"`` and
    ``"dqs"``, normals from :func:`vrmath.meshes.vertex_normals`.

    Parameters
    ----------
    path : path-like
        A ``.gltf``/``.glb`` file with a skinned mesh and an animation (e.g. the Khronos
        ``RiggedSimple`` sample).
    """

    METHODS = ("lbs", "dqs")

    def __init__(self, path: Any, window_size: tuple[int, int] = (720, 400)) -> None:
        from .. import meshes
        from ..io import read_gltf

        super().__init__(shape=(1, 2), window_size=window_size)
        self.gltf = read_gltf(path)
        skinned = [n for n in self.gltf.mesh_nodes() if self.gltf.nodes[n].skin is not None]
        if not skinned:
            raise ValueError(f"path: {Path(path).name} has no skinned mesh")
        self.node = skinned[0]
        prim = self.gltf.meshes[self.gltf.nodes[self.node].mesh].primitives[0]
        self.faces = prim.faces
        self._vn = meshes.vertex_normals
        duration = self.gltf.animations[0].duration if self.gltf.animations else 0.0
        self.add_control("time", slider("animation time (s)", round(0.45 * duration, 2), 0.0,
                                        round(duration, 2), 0.01))
        pv = self._pv
        names = {"lbs": "LBS", "dqs": "DQS"}
        for c, m in enumerate(self.METHODS):
            self.subplot(0, c)
            p = self.gltf.pose_mesh(self.node, 0.0, method=m)
            mesh = _triangles_polydata(pv, p, self.faces)
            mesh.point_data["Normals"] = self._vn(p, self.faces)
            self.add_mesh(m, mesh, color="#88aadd", specular=0.3, show_edges=True,
                          edge_color="#445577")
            self.add_readout(f"title_{m}", f"{Path(path).stem}: {names[m]}", font_size=9)
            size = float(np.ptp(p, axis=0).max())
            centre = p.mean(axis=0)
            self.plotter.camera_position = [tuple(centre + [1.6 * size, 0.4 * size, 1.6 * size]),
                                            tuple(centre), (0, 1, 0)]
        self.plotter.link_views()
        self.apply()

    def apply(self) -> None:
        t = float(self.widgets["time"].value)
        for m in self.METHODS:
            p = self.gltf.pose_mesh(self.node, t, method=m)
            self.update(m, p, self._vn(p, self.faces))
