"""The model-view-projection scene: a head in a small world, and what the head sees.

The right-hand view is not a second VTK camera: every vertex is taken through
``M_proj M_view M_model`` (vrmath's matrices, or matrices given from outside), the
triangles are clipped against the view volume in homogeneous clip space as a GPU clips
them (:func:`clip_triangles`), divided by ``w`` and drawn in normalised device
coordinates, so the picture *is* the formula.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_float_array, as_index_array, check_finite, check_index_range
from ..euler import euler_to_quat
from ..transforms import perspective, rotation_matrix_4x4, scaling, translation, view_matrix
from .models import airplane, axis_triad
from .rotations import _RigidScene
from .scene import slider

__all__ = ["MVPScene", "WORLD_OBJECTS", "clip_to_ndc", "clip_triangles", "model_matrix"]

#: The little world: (name, colour, position, yaw in radians, uniform scale).
WORLD_OBJECTS = (
    ("red box", "#d62728", (-1.6, 0.5, -4.0), 0.3, 1.0),
    ("green box", "#2ca02c", (1.5, 0.5, -5.0), -0.5, 1.0),
    ("blue box", "#1f77b4", (0.0, 1.0, -8.0), 0.8, 2.0),
    ("airplane", None, (0.2, 2.2, -5.5), 2.4, 1.2),
)

#: The six planes of the view volume as rows ``p`` with ``p . (x, y, z, w) >= 0`` inside:
#: ``-w <= x <= w``, ``-w <= y <= w``, ``-w <= z <= w`` (OpenGL clip space).
CLIP_PLANES = np.array([[1, 0, 0, 1], [-1, 0, 0, 1], [0, 1, 0, 1], [0, -1, 0, 1],
                        [0, 0, 1, 1], [0, 0, -1, 1]], dtype=np.float64)


def clip_to_ndc(clip: NDArray[np.float64]) -> NDArray[np.float64]:
    """Perspective division ``(x, y, z) / w`` of clip-space points ``(..., 4)``.

    Examples
    --------
    >>> clip_to_ndc(np.array([2.0, -4.0, 1.0, 2.0]))
    array([ 1. , -2. ,  0.5])
    """
    return clip[..., :3] / clip[..., 3:4]


def _clip_polygon(poly: NDArray[np.float64]) -> NDArray[np.float64]:
    """Sutherland-Hodgman: a convex polygon ``(k, 4)`` of clip-space points, clipped."""
    for plane in CLIP_PLANES:
        if len(poly) == 0:
            break
        d = poly @ plane
        out = []
        for i in range(len(poly)):
            j = (i + 1) % len(poly)
            if d[i] >= 0:
                out.append(poly[i])
            if (d[i] >= 0) != (d[j] >= 0):
                # the crossing is linear in clip space (not after the division by w)
                s = d[i] / (d[i] - d[j])
                out.append(poly[i] + s * (poly[j] - poly[i]))
        poly = np.array(out).reshape(-1, 4)
    return poly


def clip_triangles(clip: ArrayLike, triangles: ArrayLike
                   ) -> tuple[NDArray[np.float64], list[NDArray[np.int64]], NDArray[np.int64]]:
    """Clip triangles to the view volume in homogeneous clip space, as a GPU does.

    A triangle wholly inside ``-w <= x, y, z <= w`` is kept, one wholly outside one of
    those six planes is dropped, and one that crosses planes is cut along them
    (Sutherland-Hodgman).  The cut is made before the division by ``w``: in clip space
    the edges are still straight lines, and a vertex behind the eye (``w < 0``), which
    the division would throw to the wrong side of the screen, is cut away first.

    Parameters
    ----------
    clip : array_like, shape (n, 4)
        Clip-space vertices ``M_proj M_view M_model p``.
    triangles : array_like of int, shape (m, 3)
        Vertex indices of the triangles.

    Returns
    -------
    points : ndarray, shape (k, 4)
        Clip-space vertices of the clipped polygons (all with ``w > 0``: divide them
        with :func:`clip_to_ndc`).
    polygons : list of ndarray of int
        Each polygon's indices into ``points`` (3 to 9 of them, convex, in order).
    parent : ndarray of int, shape (len(polygons),)
        The triangle each polygon came from (for its colour).

    Examples
    --------
    A triangle half off the right edge of the screen keeps its left half:

    >>> tri = np.array([[0.0, 0, 0, 1], [2, 0, 0, 1], [0, 1, 0, 1]])
    >>> pts, polys, parent = clip_triangles(tri, [[0, 1, 2]])
    >>> clip_to_ndc(pts[polys[0]])[:, :2].round(3).tolist()
    [[0.0, 0.0], [1.0, 0.0], [1.0, 0.5], [0.0, 1.0]]
    """
    c = as_float_array(clip, "clip", shape=(..., 4))
    tri = as_index_array(triangles, "triangles", ("m", 3), why=" (vertex indices into clip)")
    check_index_range(tri, "triangles", len(c), row="triangle", item=("vertex", "vertices"))
    d = (c @ CLIP_PLANES.T)[tri]                       # (m, 3 vertices, 6 planes)
    inside = (d >= 0).all(axis=(1, 2))
    # w > 0 as well: a degenerate triangle at the eye (0, 0, 0, 0) passes the planes
    inside &= (c[tri, 3] > 0).all(axis=1)
    outside = (d < 0).all(axis=1).any(axis=1)
    points = [c]
    polygons: list[NDArray[np.int64]] = list(tri[inside].astype(np.int64))
    parent = list(np.flatnonzero(inside))
    n = len(c)
    for k in np.flatnonzero(~inside & ~outside):
        poly = _clip_polygon(c[tri[k]])
        poly = poly[poly[:, 3] > 0]
        if len(poly) >= 3:
            points.append(poly)
            polygons.append(np.arange(n, n + len(poly)))
            parent.append(k)
            n += len(poly)
    return np.concatenate(points), polygons, np.array(parent, dtype=np.int64)


def model_matrix(position: ArrayLike, yaw: float, scale: float) -> NDArray[np.float64]:
    """The scene's model matrix of an object: ``M_model = T(position) Ry(yaw) S(scale)``.

    Examples
    --------
    >>> M = model_matrix([1.0, 0.0, 0.0], np.pi / 2, 2.0)
    >>> np.round(M @ [0, 0, -1, 1], 12) + 0.0        # -Z turned to -X, doubled, moved
    array([-1.,  0.,  0.,  1.])
    """
    q = euler_to_quat([float(yaw), 0.0, 0.0], "YXZ")
    return translation(position) @ rotation_matrix_4x4(q) @ scaling(float(scale))


def _matrix(value: Any, what: str) -> NDArray[np.float64]:
    """A 4x4 matrix given to (or returned to) the scene, checked."""
    M = as_float_array(value, what, (4, 4)).copy()    # a copy: the scene keeps it
    check_finite(M, what)
    return M


def _given(value: Any, what: str) -> Any:
    """None, a callable, or a 4x4 matrix (checked now)."""
    if value is None or callable(value):
        return value
    return _matrix(value, what)


class MVPScene(_RigidScene):
    """A head (camera) in a small Y-up world, and the world through its eyes.

    Left: the world from outside with its x/y/z axes (red, green, blue arrows at the
    origin), the eye (black ball) with the head's own axes (posed by the sliders), and
    the head's view volume drawn from the matrices themselves: the corners of the NDC
    cube taken back through ``(M_proj M_view)^-1`` (the far face is cut at
    ``frustum_depth`` metres so it stays in the picture).  Right: every triangle of the world taken by
    ``M_proj M_view M_model`` to clip space, clipped there against the view volume
    (:func:`clip_triangles`, as a GPU clips) and divided by ``w``: normalised device
    coordinates.  The square is the screen, ``[-1, 1]^2``; nothing is drawn outside it.

    The head is posed by yaw, pitch and roll (intrinsic ``"YXZ"``, the sliders) at the
    eye ``(x, eye_height, 0)``.  By default the matrices are vrmath's
    (:func:`model_matrix`, :func:`vrmath.view_matrix`, :func:`vrmath.perspective`);
    each can be given from outside instead, so that an exercise drives the scene with
    the student's own matrices.

    Parameters
    ----------
    window_size : (int, int)
    model : callable or dict, optional
        ``model(position, yaw, scale) -> (4, 4)`` for every object (position in metres,
        yaw in radians about Y, uniform scale; see :data:`WORLD_OBJECTS`), or a dict
        from object names (``"red box"``, ``"green box"``, ``"blue box"``,
        ``"airplane"``) to fixed ``(4, 4)`` model matrices or to such callables; objects
        not in the dict keep :func:`model_matrix`.
    view : callable or array_like (4, 4), optional
        ``view(eye, yaw, pitch, roll) -> (4, 4)``, called with the slider pose (eye: a
        ``(3,)`` array in metres; angles in radians), with the signature of
        :func:`vrmath.view_matrix`; or a fixed matrix (the head sliders then do not
        move the camera).
    projection : callable or array_like (4, 4), optional
        ``projection(fovy, aspect, near, far) -> (4, 4)`` (radians; the signature of
        :func:`vrmath.perspective`), called with the field-of-view slider, the right
        viewport's aspect and ``near``/``far``; or a fixed matrix, e.g.
        :func:`vrmath.orthographic` or one eye's asymmetric frustum.
    near, far : float
        Clipping distances passed to a projection callable (metres).
    frustum_depth : float
        How far (metres, along the view) the drawn view volume reaches.

    Attributes
    ----------
    models : dict of str to ndarray (4, 4)
        The current model matrix of each object.
    local : dict of str to ndarray (n, 3)
        Each object's vertices in its own (model) coordinates.

    Examples
    --------
    >>> s = MVPScene(window_size=(320, 160))
    >>> s.set_values(yaw=0.0, pitch=0.0, roll=0.0, x=0.0)
    >>> bool(abs(s.ndc("blue box").mean(axis=0)[0]) < 0.05)   # straight ahead: centre
    True
    >>> s.close()

    With someone else's matrices (here vrmath's own, passed in as a student would):

    >>> import vrmath
    >>> s = MVPScene(window_size=(320, 160), view=vrmath.view_matrix,
    ...              projection=vrmath.orthographic(-4, 4, -4, 4, 0.1, 50))
    >>> _, V, P = s.matrices()
    >>> bool(np.allclose(P, vrmath.orthographic(-4, 4, -4, 4, 0.1, 50)))
    True
    >>> s.close()
    """

    def __init__(self, window_size: tuple[int, int] = (880, 440), *, model: Any = None,
                 view: Any = None, projection: Any = None, near: float = 0.1,
                 far: float = 50.0, frustum_depth: float = 2.0) -> None:
        super().__init__(shape=(1, 2), window_size=window_size)
        pv = self._pv
        self.add_control("yaw", slider("head yaw about Y (deg)", 10.0, -60, 60, 1))
        self.add_control("pitch", slider("head pitch about X (deg)", 0.0, -40, 40, 1))
        self.add_control("roll", slider("head roll about Z (deg)", 0.0, -90, 90, 1))
        self.add_control("x", slider("eye x (m)", 0.0, -1.5, 1.5, 0.05))
        self.add_control("fov", slider("vertical field of view (deg)", 60.0, 20, 110, 1))
        self.eye_height = 1.6
        self.aspect = (window_size[0] / 2) / window_size[1]
        self.near, self.far, self.frustum_depth = float(near), float(far), float(frustum_depth)
        self._model_fn: dict[str, Any] = {}
        self._default_models: dict[str, NDArray[np.float64]] = {}
        self._view: Any = None
        self._projection: Any = None
        self._set_matrices(model, view, projection)

        self.models: dict[str, NDArray[np.float64]] = {}
        self.local: dict[str, NDArray[np.float64]] = {}
        self._local_h: dict[str, NDArray[np.float64]] = {}
        self._tris: dict[str, NDArray[np.int64]] = {}
        self._rgb: dict[str, NDArray[np.uint8] | None] = {}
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
            self.local[name] = np.asarray(mesh.points, dtype=np.float64)
            self._tris[name] = mesh.faces.reshape(-1, 4)[:, 1:].astype(np.int64)
            self._rgb[name] = (np.asarray(mesh.cell_data["rgb"]).copy()
                               if "rgb" in mesh.cell_data else None)
            self.add_mesh(name, mesh.copy(), **kw)
            # the projected, clipped copy for the right-hand view: rebuilt every frame
            self.subplot(0, 1)
            flat = pv.PolyData(mesh.points.copy(), faces=mesh.faces.copy())
            if self._rgb[name] is not None:
                flat.cell_data["rgb"] = self._rgb[name]
            self.add_mesh(f"ndc {name}", flat, lighting=False, normals=False, **kw)
            self.subplot(0, 0)
        # The view volume: 8 corners, the near face first; triangles, outward.
        quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
        frustum = pv.PolyData(np.zeros((8, 3)), faces=np.hstack([[4, *q] for q in quads]))
        self.add_mesh("frustum", frustum, color="#ffbb33", opacity=0.35, normals=False,
                      show_edges=True, edge_color="#aa6600")
        self.add_body("eye", pv.Sphere(radius=0.09).triangulate(), color="#111111")
        # the frames of the pipeline: world axes at the origin, the head's own at the eye
        # (x right, y up, z back: it looks down its -z)
        self.add_mesh("world axes", axis_triad(1.0), scalars="rgb", rgb=True)
        self.add_body("head axes", axis_triad(0.6), scalars="rgb", rgb=True)
        self._eye_label = pv.PolyData(np.zeros((1, 3)))
        self.plotter.add_point_labels(self._eye_label, ["eye"], font_size=12, point_size=1,
                                      shape=None, text_color="black", show_points=False,
                                      always_visible=True)
        self.add_readout("title", "the world, the eye and its view volume", font_size=9)
        # from behind and above the head: the eye, its view volume and the world in view
        self.plotter.camera_position = [(6.5, 6.0, 6.0), (-0.2, 0.8, -3.4), (0, 1, 0)]

        self.subplot(0, 1)
        square = pv.Rectangle([(-1, -1, -1.01), (1, -1, -1.01), (1, 1, -1.01)])
        self.add_mesh("screen", square, color="#fafafa", normals=False, lighting=False)
        self.add_mesh("screen edge", square.extract_feature_edges(boundary_edges=True),
                      color="black", line_width=2, normals=False)
        self.add_readout("title2", "what the head sees: clipped, NDC = clip / w",
                         font_size=9)
        self.add_readout("info", "", position="lower_left", font_size=9)
        self.plotter.enable_parallel_projection()
        self.plotter.camera_position = [(0, 0, 5), (0, 0, 0), (0, 1, 0)]
        self.plotter.camera.parallel_scale = 1.25
        self.apply()

    # ---- the matrices ----------------------------------------------------------------
    def _set_matrices(self, model: Any, view: Any, projection: Any) -> None:
        if model is not None:
            if isinstance(model, Mapping):
                names = {o[0] for o in WORLD_OBJECTS}
                unknown = sorted(set(model) - names)
                if unknown:
                    raise ValueError(f"model: unknown objects {unknown}; the scene has "
                                     f"{sorted(names)}")
                self._model_fn.update({k: _given(v, f"model[{k!r}]") for k, v in model.items()})
            elif callable(model):
                self._model_fn = {o[0]: model for o in WORLD_OBJECTS}
            else:
                raise TypeError(f"model must be a callable model(position, yaw, scale) or a "
                                f"dict of object name to 4x4 matrix, got {type(model).__name__}")
        if view is not None:
            self._view = _given(view, "view")
        if projection is not None:
            self._projection = _given(projection, "projection")

    def set_matrices(self, *, model: Any = None, view: Any = None,
                     projection: Any = None) -> None:
        """Give the scene other matrices (as in the constructor) and redraw.

        Arguments left out keep what the scene had.
        """
        self._set_matrices(model, view, projection)
        self.refresh()

    def _model(self, name: str) -> NDArray[np.float64]:
        _, _, pos, yaw, size = next(o for o in WORLD_OBJECTS if o[0] == name)
        given = self._model_fn.get(name)
        if given is None:
            if name not in self._default_models:      # it never changes: build it once
                self._default_models[name] = model_matrix(pos, yaw, size)
            return self._default_models[name]
        if callable(given):
            return _matrix(given(np.array(pos, dtype=np.float64), float(yaw), float(size)),
                           f"model({name!r} ...)")
        return given

    def eye(self) -> NDArray[np.float64]:
        """The eye position ``(3,)`` of the sliders, metres in the world."""
        return np.array([self.widgets["x"].value, self.eye_height, 0.0])

    def matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(eye, M_view, M_proj)`` of the current slider values."""
        yaw, pitch, roll = np.radians([self.widgets[k].value for k in ("yaw", "pitch", "roll")])
        eye = self.eye()
        if self._view is None:
            V = view_matrix(eye, yaw, pitch, roll)
        elif callable(self._view):
            V = _matrix(self._view(eye.copy(), float(yaw), float(pitch), float(roll)),
                        "view(eye, yaw, pitch, roll)")
        else:
            V = self._view
        fov = float(np.radians(self.widgets["fov"].value))
        if self._projection is None:
            P = perspective(fov, self.aspect, self.near, self.far)
        elif callable(self._projection):
            P = _matrix(self._projection(fov, self.aspect, self.near, self.far),
                        "projection(fovy, aspect, near, far)")
        else:
            P = self._projection
        return eye, V, P

    def clip(self, name: str) -> NDArray[np.float64]:
        """Clip-space coordinates ``(n, 4)`` of an object's vertices."""
        _, V, P = self.matrices()
        return self._clip(name, P @ V @ self._model(name))

    def _clip(self, name: str, pvm: NDArray[np.float64]) -> NDArray[np.float64]:
        if name not in self._local_h:
            p = self.local[name]
            self._local_h[name] = np.c_[p, np.ones(len(p))]    # homogeneous, once
        return self._local_h[name] @ pvm.T

    def ndc(self, name: str) -> NDArray[np.float64]:
        """Normalised device coordinates ``(n, 3)`` of an object's vertices (unclipped)."""
        return clip_to_ndc(self.clip(name))

    def view_volume(self, depth: float | None = None) -> NDArray[np.float64]:
        """World corners ``(8, 3)`` of the view volume, near face first.

        The NDC cube's corners through ``(M_proj M_view)^-1``; the far face is brought
        to ``depth`` metres in front of the eye (default ``frustum_depth``) along the
        volume's edges, when the far plane is further than that.
        """
        _, V, P = self.matrices()
        return self._view_volume(V, P, depth)

    def _view_volume(self, V: NDArray[np.float64], P: NDArray[np.float64],
                     depth: float | None = None) -> NDArray[np.float64]:
        try:
            inv = np.linalg.inv(P @ V)
        except np.linalg.LinAlgError:
            raise ValueError("M_proj M_view is singular: the view volume has no corners") from None
        corners = np.array([[x, y, z, 1.0] for z in (-1, 1) for x, y in
                            ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        w = corners @ inv.T
        world = w[:, :3] / w[:, 3:4]
        near, far = world[:4], world[4:]
        dist = lambda p: -(np.c_[p, np.ones(len(p))] @ V.T)[:, 2]   # depth in eye space
        d = self.frustum_depth if depth is None else float(depth)
        dn, df = dist(near), dist(far)
        s = np.clip((d - dn) / np.where(np.abs(df - dn) > 1e-12, df - dn, 1.0), 0.0, 1.0)
        return np.r_[near, near + s[:, None] * (far - near)]

    def clipped(self, name: str) -> tuple[NDArray[np.float64], list[NDArray[np.int64]],
                                          NDArray[np.int64]]:
        """:func:`clip_triangles` of one object: what reaches the screen."""
        return clip_triangles(self.clip(name), self._tris[name])

    def apply(self) -> None:
        # the matrices once per frame (a student's functions are called once, too)
        eye, V, P = self.matrices()
        PV = P @ V
        for name in self.local:
            self.models[name] = M = self._model(name)
            self.update(name, self._apply(M, self.local[name]))
        self.update("frustum", self._view_volume(V, P))
        self.pose("eye", [1.0, 0.0, 0.0, 0.0], eye)
        head = euler_to_quat(np.radians([self.widgets[k].value for k in ("yaw", "pitch", "roll")]),
                             "YXZ")
        self.pose("head axes", head, eye)
        self._eye_label.points[:] = eye + [0.0, 0.25, 0.0]
        self._eye_label.Modified()
        inside = 0
        for name in self.local:
            clip = self._clip(name, PV @ self.models[name])
            inside += int(np.all(np.abs(clip[:, :3]) <= clip[:, 3:4]))
            pts, polys, parent = clip_triangles(clip, self._tris[name])
            if not polys:
                # nothing on screen: one triangle of zero area (VTK keeps no empty arrays)
                pts, polys, parent = np.array([[0.0, 0.0, 0.0, 1.0]]), [np.zeros(3, int)], [0]
            ndc = clip_to_ndc(pts)
            mesh = self.meshes[f"ndc {name}"]
            # Depth: NDC z runs from -1 (near) to +1 (far); nearer must be drawn on top.
            mesh.points = np.c_[ndc[:, 0], ndc[:, 1], -ndc[:, 2]]
            # VTK's cell array [n0, i, j, k, n1, ...], built without a Python loop
            sizes = np.fromiter((len(p) for p in polys), np.int64, len(polys))
            starts = np.r_[0, np.cumsum(sizes)[:-1]]
            mesh.faces = np.insert(np.concatenate(polys).astype(np.int64), starts, sizes)
            if self._rgb[name] is not None:
                mesh.cell_data["rgb"] = self._rgb[name][parent]
        self.set_readout("info", f"{inside} of {len(self.local)} objects wholly on screen")

    @staticmethod
    def _apply(M: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
        h = np.c_[p, np.ones(len(p))] @ M.T
        return h[:, :3] / h[:, 3:4]
