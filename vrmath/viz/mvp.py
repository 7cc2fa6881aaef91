"""The model-view-projection scene: a head in a small world, and what the head sees.

The right-hand view is not a second VTK camera: every vertex is taken through
``M_proj M_view M_model`` with vrmath's own matrices, divided by ``w`` and drawn in
normalised device coordinates, so the picture *is* the formula.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..euler import euler_to_quat
from ..transforms import perspective, rotation_matrix_4x4, scaling, translation, view_matrix
from .models import airplane
from .rotations import _RigidScene
from .scene import slider

__all__ = ["MVPScene", "WORLD_OBJECTS", "clip_to_ndc"]

#: The little world: (name, colour, position, yaw in radians, uniform scale).
WORLD_OBJECTS = (
    ("red box", "#d62728", (-1.6, 0.5, -4.0), 0.3, 1.0),
    ("green box", "#2ca02c", (1.5, 0.5, -5.0), -0.5, 1.0),
    ("blue box", "#1f77b4", (0.0, 1.0, -8.0), 0.8, 2.0),
    ("airplane", None, (0.2, 2.2, -5.5), 2.4, 1.2),
)


def clip_to_ndc(clip: NDArray[np.float64]) -> NDArray[np.float64]:
    """Perspective division ``(x, y, z) / w`` of clip-space points ``(..., 4)``.

    Examples
    --------
    >>> clip_to_ndc(np.array([2.0, -4.0, 1.0, 2.0]))
    array([ 1. , -2. ,  0.5])
    """
    return clip[..., :3] / clip[..., 3:4]


class MVPScene(_RigidScene):
    """A head (camera) in a small Y-up world, and the world through its eyes.

    Left: the world from outside, with the head's viewing frustum posed by
    yaw, pitch and roll (intrinsic ``"YXZ"``) at the eye position.  Right: every vertex
    of the world mapped by ``M_proj M_view M_model`` (:func:`vrmath.perspective`,
    :func:`vrmath.view_matrix`, :func:`vrmath.translation` ...) to normalised device
    coordinates; the square is the screen, ``[-1, 1]^2``.

    Examples
    --------
    >>> s = MVPScene(window_size=(320, 160))
    >>> s.set_values(yaw=0.0, pitch=0.0, roll=0.0, x=0.0)
    >>> bool(abs(s.ndc("blue box").mean(axis=0)[0]) < 0.05)   # straight ahead: centre
    True
    >>> s.close()
    """

    def __init__(self, window_size: tuple[int, int] = (880, 440)) -> None:
        super().__init__(shape=(1, 2), window_size=window_size)
        pv = self._pv
        self.add_control("yaw", slider("head yaw about Y (deg)", 10.0, -60, 60, 1))
        self.add_control("pitch", slider("head pitch about X (deg)", 0.0, -40, 40, 1))
        self.add_control("roll", slider("head roll about Z (deg)", 0.0, -90, 90, 1))
        self.add_control("x", slider("eye x (m)", 0.0, -1.5, 1.5, 0.05))
        self.add_control("fov", slider("vertical field of view (deg)", 60.0, 20, 110, 1))
        self.eye_height = 1.6
        self.aspect = (window_size[0] / 2) / window_size[1]

        # Model matrices of the objects, built once: M_model = T R S.
        self.models: dict[str, NDArray[np.float64]] = {}
        self.local: dict[str, NDArray[np.float64]] = {}
        self.subplot(0, 0)
        floor = pv.Plane(center=(0, 0, -4), direction=(0, 1, 0), i_size=10, j_size=12,
                         i_resolution=10, j_resolution=12)
        self.add_mesh("floor", floor, color="#eeeeee", show_edges=True, edge_color="#bbbbbb",
                      normals=False)
        for name, color, pos, yaw, size in WORLD_OBJECTS:
            if name == "airplane":
                mesh = airplane(1.0)
                kw: dict[str, Any] = {"scalars": "rgb", "rgb": True}
            else:
                mesh = pv.Box((-0.5, 0.5, -0.5, 0.5, -0.5, 0.5)).triangulate()
                mesh = mesh.compute_normals(split_vertices=True, feature_angle=30)
                kw = {"color": color}
            q = euler_to_quat([yaw, 0.0, 0.0], "YXZ")
            M = translation(pos) @ rotation_matrix_4x4(q) @ scaling(float(size))
            self.models[name] = M
            self.local[name] = np.asarray(mesh.points, dtype=np.float64)
            world = mesh.copy()
            world.points = self._apply(M, self.local[name])
            self.add_mesh(name, world, **kw)
            # the projected copy for the right-hand view
            self.subplot(0, 1)
            flat = mesh.copy()
            self.add_mesh(f"ndc {name}", flat, lighting=False, normals=False, **kw)
            self.subplot(0, 0)
        frustum = pv.Pyramid([(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1), (0, 0, 0)])
        frustum = frustum.extract_surface(algorithm="dataset_surface").triangulate()
        self._frustum_unit = np.asarray(frustum.points, dtype=np.float64)
        self.add_mesh("frustum", frustum, color="#ffbb33", opacity=0.35, normals=False,
                      show_edges=True)
        self.add_readout("title", "the world, and the head's viewing frustum", font_size=9)
        self.plotter.camera_position = [(9.0, 7.5, 6.5), (0.0, 0.6, -4.0), (0, 1, 0)]

        self.subplot(0, 1)
        square = pv.Rectangle([(-1, -1, -1.01), (1, -1, -1.01), (1, 1, -1.01)])
        self.add_mesh("screen", square, color="#fafafa", normals=False, lighting=False)
        self.add_mesh("screen edge", square.extract_feature_edges(boundary_edges=True),
                      color="black", line_width=2, normals=False)
        self.add_readout("title2", "what the head sees: NDC = clip / w",
                         font_size=9)
        self.add_readout("info", "", position="lower_left", font_size=9)
        self.plotter.enable_parallel_projection()
        self.plotter.camera_position = [(0, 0, 5), (0, 0, 0), (0, 1, 0)]
        self.plotter.camera.parallel_scale = 1.25
        self.apply()

    @staticmethod
    def _apply(M: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
        h = np.c_[p, np.ones(len(p))] @ M.T
        return h[:, :3] / h[:, 3:4]

    def matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(eye, M_view, M_proj)`` of the current slider values."""
        yaw, pitch, roll = np.radians([self.widgets[k].value for k in ("yaw", "pitch", "roll")])
        eye = np.array([self.widgets["x"].value, self.eye_height, 0.0])
        V = view_matrix(eye, yaw, pitch, roll)
        P = perspective(np.radians(self.widgets["fov"].value), self.aspect, 0.1, 50.0)
        return eye, V, P

    def ndc(self, name: str) -> NDArray[np.float64]:
        """Normalised device coordinates ``(n, 3)`` of an object's vertices."""
        _, V, P = self.matrices()
        clip = np.c_[self.local[name], np.ones(len(self.local[name]))] @ (P @ V @ self.models[name]).T
        return clip_to_ndc(clip)

    def apply(self) -> None:
        eye, V, P = self.matrices()
        yaw, pitch, roll = np.radians([self.widgets[k].value for k in ("yaw", "pitch", "roll")])
        q = euler_to_quat([yaw, pitch, roll], "YXZ")
        # The frustum drawn out to 2 m: half-extents from the field of view and aspect.
        h = np.tan(0.5 * np.radians(self.widgets["fov"].value))
        unit = self._frustum_unit * np.array([h * self.aspect, h, 1.0]) * 2.0
        self.update("frustum", self._apply(translation(eye) @ rotation_matrix_4x4(q), unit))
        inside = 0
        for name in self.models:
            p = self.ndc(name)
            inside += int(np.all(np.abs(p[:, :2]) <= 1.0))
            # Depth: NDC z runs from -1 (near) to +1 (far); nearer must be drawn on top.
            self.update(f"ndc {name}", np.c_[p[:, 0], p[:, 1], -p[:, 2]])
        self.set_readout("info", f"{inside} of {len(self.models)} objects wholly on screen")
