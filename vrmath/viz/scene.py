"""The one way the course builds an interactive 3-D scene: :class:`Scene`.

A scene holds a pyvista plotter (always offscreen), named meshes and named ipywidgets
controls.  Controls change the meshes **in place** (points and normals, never a rebuild)
and the plotter renders a new frame.  How the frame reaches the reader depends on where
the scene is shown (:meth:`Scene.show`):

``"widget"``
    In a live Jupyter kernel: an ``ipywidgets.Image`` fed with offscreen screenshots,
    with the controls below it; dragging the image with the mouse turns the view
    (mouse events through ``ipyevents``).  Measured at 60-90 ms median from slider to
    pixels here (on two loaded cores), and it works with OSMesa (no display, no GPU, no
    trame server).
``"static"``
    Without a kernel (nbconvert slides, GitHub, a script): one PNG of the current frame.
``"html"`` (and ``export_html(path)``)
    A self-contained vtk.js page of the current frame, rotatable with the mouse, no
    kernel or server needed (about 1 MB).

The backend of :meth:`Scene.show` is chosen by its argument, else by the environment
variable ``VRMATH_VIZ_BACKEND`` (``widget``/``static``/``html``), else automatically
(``widget`` in a kernel, ``static`` elsewhere).
"""
from __future__ import annotations

import io
import os
import threading
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_float_array, check_finite, check_shape

__all__ = ["Scene", "in_kernel", "frame_stats", "BACKENDS"]

#: Readout positions by name, as fractions of the viewport (x, y of the text's corner:
#: the top left corner for the upper ones, so that they stay inside however large the
#: font or however many lines; the bottom left corner for the lower ones).
_TEXT_POSITIONS = {"upper_left": (0.015, 0.985), "lower_left": (0.015, 0.02),
                   "upper_right": (0.6, 0.985), "lower_right": (0.6, 0.02)}

#: Backends :meth:`Scene.show` understands.
BACKENDS = ("widget", "static", "html")


def _setup_offscreen() -> Any:
    """Import pyvista for offscreen use; OSMesa unless the caller chose a GL window."""
    # Without a display the VTK wheel may try X first and crash the kernel: pin the
    # offscreen window before VTK creates one.
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkOSOpenGLRenderWindow")
    import pyvista as pv

    pv.OFF_SCREEN = True
    return pv


def in_kernel() -> bool:
    """True inside a running IPython kernel (a notebook), where widgets can be shown."""
    try:
        from IPython import get_ipython
    except ImportError:  # pragma: no cover - IPython comes with ipywidgets
        return False
    ip = get_ipython()
    return ip is not None and getattr(ip, "kernel", None) is not None


def frame_stats(img: ArrayLike, background: ArrayLike | None = None) -> dict[str, float]:
    """Pixel statistics that tell a good frame from a blank, black or noisy one.

    Parameters
    ----------
    img : array_like, shape (h, w, 3) or (h, w, 4)
        RGB(A) pixels, 0..255.
    background : array_like, shape (3,), optional
        Background colour; default: the most common colour in the frame.

    Returns
    -------
    dict
        ``background``: fraction of pixels within 8 levels of the background colour;
        ``black``: fraction of pixels darker than 10 in every channel;
        ``std``: standard deviation of the grey levels;
        ``roughness``: mean absolute grey difference between horizontal neighbours
        (a rendered scene is mostly smooth, about 1-10; uniform noise gives about 85);
        ``colors``: number of distinct colours.

    Examples
    --------
    >>> img = np.zeros((4, 4, 3), np.uint8); img[:, 2:] = 255
    >>> s = frame_stats(img)
    >>> s["black"], s["background"]
    (0.5, 0.5)
    """
    a = np.asarray(img)
    check_shape(a, "img", [("h", "w", 3), ("h", "w", 4)])
    rgb = a[..., :3].astype(np.int32)
    flat = rgb.reshape(-1, 3)
    if background is None:
        keys = flat[:, 0] * 65536 + flat[:, 1] * 256 + flat[:, 2]
        vals, counts = np.unique(keys, return_counts=True)
        k = int(vals[np.argmax(counts)])
        bg = np.array([k // 65536, (k // 256) % 256, k % 256])
        ncolors = len(vals)
    else:
        bg = np.asarray(background, dtype=np.int32)
        ncolors = len(np.unique(flat[:, 0] * 65536 + flat[:, 1] * 256 + flat[:, 2]))
    grey = rgb.mean(axis=2)
    return {
        "background": float(np.mean(np.abs(flat - bg).max(axis=1) <= 8)),
        "black": float(np.mean(flat.max(axis=1) < 10)),
        "std": float(grey.std()),
        "roughness": float(np.abs(np.diff(grey, axis=1)).mean()),
        "colors": float(ncolors),
    }


def encode_png(img: NDArray[np.uint8], compress_level: int = 1) -> bytes:
    """PNG bytes of an RGB array; low compression because every frame is fresh."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(img)).save(buf, format="PNG", compress_level=compress_level)
    return buf.getvalue()


def encode_jpeg(img: NDArray[np.uint8], quality: int = 90) -> bytes:
    """JPEG bytes of an RGB array, for live frames."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(img)).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


class Scene:
    """A pyvista plotter with named meshes and ipywidgets controls that update them in place.

    Subclasses build their meshes and controls in ``__init__`` with :meth:`add_mesh` and
    :meth:`add_control`, and implement :meth:`apply`, which reads the controls' values
    and moves the meshes with :meth:`update`.  Any change of a control calls
    :meth:`refresh`: ``apply``, render, and (when shown live) a new image.

    Parameters
    ----------
    shape : (int, int)
        Rows and columns of viewports.
    window_size : (int, int)
        Width and height of the rendered frame in pixels.
    background : color
        Background colour of every viewport.
    **plotter_kw
        Passed to ``pyvista.Plotter`` (``groups``, ``row_weights``, ``col_weights`` ...).

    Attributes
    ----------
    plotter : pyvista.Plotter
        The offscreen plotter.
    meshes : dict of str to pyvista.PolyData
        The scene's meshes by name; :meth:`update` writes into these very objects.
    actors : dict of str to vtk actor
    widgets : dict of str to ipywidgets.Widget
        The controls by name, in the order they are shown.
    readouts : dict of str to str
        The current text of each readout (also drawn into the frame).

    Examples
    --------
    >>> import pyvista as pv
    >>> s = Scene(window_size=(120, 90))
    >>> _ = s.add_mesh("ball", pv.Sphere(), color="tomato")
    >>> s.screenshot().shape
    (90, 120, 3)
    >>> s.close()
    """

    def __init__(self, shape: tuple[int, int] = (1, 1), window_size: tuple[int, int] = (800, 500),
                 background: Any = "white", **plotter_kw: Any) -> None:
        pv = _setup_offscreen()
        self._pv = pv
        self.shape = tuple(int(v) for v in shape)
        self.window_size = tuple(int(v) for v in window_size)
        self.plotter = pv.Plotter(off_screen=True, shape=self.shape, window_size=self.window_size,
                                  border=False, **plotter_kw)
        self.plotter.set_background(background)
        # Multisampling costs OSMesa about three times the render time of a live frame
        # (45 ms against 140 ms for the 26,719-vertex face): live frames go without it,
        # static PNGs (png, save_png, show("static")) are rendered with it.
        self.plotter.ren_win.SetMultiSamples(0)
        self.meshes: dict[str, Any] = {}
        self.actors: dict[str, Any] = {}
        self.widgets: dict[str, Any] = {}
        self.readouts: dict[str, str] = {}
        self._text_actors: dict[str, Any] = {}
        self._text_fit: dict[str, tuple[Any, float, int]] = {}   # renderer, x, base size
        self._image = None
        self.last_refresh_thread: str | None = None
        #: The control values the last frame was rendered with.  A burst of slider
        #: events is coalesced by the ipywidgets front end (while one change is waiting
        #: for the kernel, later ones are merged and only the latest is sent), so the
        #: kernel renders fewer frames than key presses, and always the final value.
        self.rendered_values: dict[str, Any] = {}
        #: Wall-clock milliseconds of the last live frames in the kernel (apply, render,
        #: read back, encode), newest last: the kernel's share of slider-to-pixels.
        self.frame_ms: list[float] = []
        self._frames = 0
        self._suspended = False
        self._closed: dict[str, Any] = {}       # closed meshes and their renderers
        self._events = None                     # ipyevents of the live image
        self._drag_from: tuple[float, float] | None = None

    # ---- building ------------------------------------------------------------------
    def subplot(self, row: int, col: int = 0) -> None:
        """Make viewport ``(row, col)`` the one that meshes and texts are added to."""
        self.plotter.subplot(row, col)

    def add_mesh(self, name: str, mesh: Any, *, normals: bool = True, closed: bool = False,
                 **kwargs: Any) -> Any:
        """Add ``mesh`` under ``name`` to the current viewport; returns the actor.

        With ``normals=True`` the mesh gets point normals (kept in ``point_data["Normals"]``)
        and Gouraud shading that reads them, so :meth:`update` can move points and normals
        together.  (pyvista's ``smooth_shading=True`` would render a copy whose normals
        never change.)  ``closed=True`` promises a closed surface with outward triangles
        (like the skinned arm): its back faces are then skipped while the camera is
        outside the mesh's bounding box, where they are always hidden behind front faces.
        Under OSMesa that halves the arm's render time; the picture stays the same.
        Other keyword arguments go to ``pyvista.Plotter.add_mesh``.
        """
        if name in self.meshes:
            raise ValueError(f"name must be new, but a mesh called {name!r} exists")
        if normals and mesh.n_cells and "Normals" not in mesh.point_data:
            mesh = mesh.compute_normals(cell_normals=False, split_vertices=False)
        kwargs.setdefault("smooth_shading", False)
        actor = self.plotter.add_mesh(mesh, name=name, reset_camera=False, **kwargs)
        if normals and "Normals" in mesh.point_data:
            mesh.point_data.active_normals_name = "Normals"
            actor.prop.interpolation = "gouraud"
        self.meshes[name] = mesh
        self.actors[name] = actor
        if closed:
            self._closed[name] = self.plotter.renderer
        return actor

    def add_control(self, name: str, widget: Any) -> Any:
        """Register an ipywidgets control; a change of its value refreshes the scene."""
        if name in self.widgets:
            raise ValueError(f"name must be new, but a control called {name!r} exists")
        self.widgets[name] = widget
        if hasattr(widget, "value"):
            widget.observe(lambda change: self.refresh(), names="value")
        return widget

    def add_readout(self, name: str, text: str = "", position: Any = "upper_left",
                    font_size: int = 11, color: Any = "black") -> None:
        """A line of text drawn into the current viewport, set with :meth:`set_readout`."""
        # Corner annotations rescale with the window and share one actor per viewport;
        # a plain text actor at a viewport position keeps each readout separate.
        where = _TEXT_POSITIONS.get(position, position)
        actor = self._text_actors[name] = self.plotter.add_text(
            text, position=where, font_size=font_size, color=color, name=name, viewport=True)
        if isinstance(position, str) and position.startswith("upper"):
            actor.GetTextProperty().SetVerticalJustificationToTop()
        self._text_fit[name] = (self.plotter.renderer, float(where[0]),
                                int(actor.GetTextProperty().GetFontSize()))
        self.readouts[name] = text
        self._fit_readout(name)

    def set_readout(self, name: str, text: str, color: Any = None) -> None:
        """Change the text (and optionally the colour) of a readout."""
        actor = self._text_actors[name]
        actor.SetInput(text)
        if color is not None:
            actor.prop.color = color
        self.readouts[name] = text
        self._fit_readout(name)

    #: Smallest font (VTK pixels) a readout is shrunk to so that it fits its viewport.
    MIN_FONT_PX = 10

    def _fit_readout(self, name: str) -> None:
        """Shrink a readout's font until its longest line fits the width of its viewport.

        A text actor keeps its font size whatever the window size, so in a narrow
        scene a long readout would run into the next viewport or off the frame.
        """
        actor = self._text_actors[name]
        renderer, x, base = self._text_fit[name]
        prop = actor.GetTextProperty()
        x0, _, x1, _ = renderer.GetViewport()
        room = (x1 - x0) * self.window_size[0] * (1.0 - x) - 6.0
        size = base
        for _ in range(3):
            prop.SetFontSize(size)
            box = [0.0] * 4
            actor.GetBoundingBox(renderer, box)
            width = box[1] - box[0]
            if width <= room or size <= self.MIN_FONT_PX:
                break
            size = max(self.MIN_FONT_PX, int(size * room / width))

    # ---- changing ------------------------------------------------------------------
    def update(self, name: str, points: ArrayLike | None = None,
               normals: ArrayLike | None = None, *, recompute_normals: bool = False) -> None:
        """Change a mesh's points and normals in place (same VTK arrays, no rebuild).

        Parameters
        ----------
        name : str
            The mesh.
        points : array_like, shape (n, 3), optional
            New vertex positions (``n`` = the mesh's number of points).
        normals : array_like, shape (n, 3), optional
            New unit normals.
        recompute_normals : bool
            Compute area-weighted normals from the new points (for deforming meshes of
            triangles) instead of passing them.
        """
        mesh = self.meshes[name]
        if points is not None:
            p = as_float_array(points, "points", (mesh.n_points, 3), why=f" for mesh {name!r}")
            mesh.points[:] = p
            mesh.GetPoints().Modified()
        if recompute_normals:
            from ..meshes import vertex_normals

            normals = vertex_normals(np.asarray(mesh.points, dtype=np.float64),
                                     self._triangles(name))
        if normals is not None:
            n = as_float_array(normals, "normals", (mesh.n_points, 3), why=f" for mesh {name!r}")
            if "Normals" not in mesh.point_data:
                raise ValueError(f"normals: mesh {name!r} must have been added with "
                                 "normals=True to take new normals")
            mesh.point_data["Normals"][:] = n
            mesh.point_data["Normals"].VTKObject.Modified()
        mesh.Modified()

    def _triangles(self, name: str) -> NDArray[np.int64]:
        cache = getattr(self, "_tri_cache", None)
        if cache is None:
            cache = self._tri_cache = {}
        if name not in cache:
            mesh = self.meshes[name]
            if not mesh.is_all_triangles:
                raise ValueError(f"mesh {name!r} must be all triangles to recompute normals")
            cache[name] = mesh.faces.reshape(-1, 4)[:, 1:].astype(np.int64)
        return cache[name]

    def apply(self) -> None:
        """Read the controls and move the meshes (subclasses override this)."""

    def _cull_closed_meshes(self, allow: bool = True) -> None:
        """Back-face culling for the closed meshes that no clipping plane cuts open.

        Seen from outside, the back faces of a closed surface are hidden behind its
        front faces.  Where the near or far plane cuts through the mesh's bounding box
        (a camera close to or inside the mesh) they may show, so culling is off there.
        """
        for name, renderer in self._closed.items():
            lo, hi = np.reshape(self.meshes[name].bounds, (3, 2)).T
            pad = 0.02 * float(np.linalg.norm(hi - lo))
            corners = np.array(np.meshgrid(*zip(lo - pad, hi + pad), indexing="ij")).reshape(3, -1).T
            cam = renderer.camera
            eye = np.asarray(cam.position)
            view = np.asarray(cam.focal_point) - eye
            depth = (corners - eye) @ (view / np.linalg.norm(view))
            near, far = cam.clipping_range
            uncut = bool(depth.min() > near and depth.max() < far)
            self.actors[name].GetProperty().SetBackfaceCulling(allow and uncut)

    def _render(self) -> None:
        # The meshes move: fit each camera's near and far planes to them again, or a
        # pose that comes closer to the camera than the first one is cut open.
        for renderer in self.plotter.renderers:
            renderer.ResetCameraClippingRange()
        self._cull_closed_meshes()
        self.plotter.render()

    def refresh(self) -> None:
        """Apply the controls, render, and push the new frame to the live image if shown."""
        if self._suspended:
            return
        # Kept for diagnosis: rendering off the main thread (JupyterLab's comms over
        # subshells) gives black frames with some GL back ends.
        self.last_refresh_thread = threading.current_thread().name
        t0 = time.perf_counter()
        self.apply()
        self._render()
        self.rendered_values = {k: w.value for k, w in self.widgets.items() if hasattr(w, "value")}
        self._frames += 1
        self._push_frame()
        self._timed(t0)

    def _timed(self, t0: float) -> None:
        if self._image is not None:
            self.frame_ms = self.frame_ms[-63:] + [1e3 * (time.perf_counter() - t0)]

    def _push_frame(self) -> None:
        if self._image is not None:
            # JPEG: it encodes several times faster than PNG, and a live frame is
            # replaced within a fraction of a second anyway.
            self._image.value = encode_jpeg(self.screenshot())

    # ---- mouse rotation of the live view -------------------------------------------
    #: Degrees of camera rotation per pixel of mouse drag (about VTK's trackball feel).
    DRAG_DEG_PER_PIXEL = 0.4

    def rotate_view(self, dx: float, dy: float, x: float | None = None,
                    y: float | None = None) -> None:
        """Turn a viewport's camera about its focal point as a mouse drag does.

        Parameters
        ----------
        dx, dy : float
            Drag in pixels of the frame: right and down.
        x, y : float, optional
            Where the drag is (pixels from the frame's top left corner); it picks the
            viewport.  Default: the first viewport.  Linked views turn together.
        """
        renderer = self.plotter.renderers[0]
        if x is not None and y is not None:
            w, h = self.window_size
            u, v = x / w, 1.0 - y / h
            for r in self.plotter.renderers:
                x0, y0, x1, y1 = r.GetViewport()
                if x0 <= u <= x1 and y0 <= v <= y1:
                    renderer = r
                    break
        cam = renderer.GetActiveCamera()
        cam.Azimuth(-self.DRAG_DEG_PER_PIXEL * dx)
        cam.Elevation(self.DRAG_DEG_PER_PIXEL * dy)
        cam.OrthogonalizeViewUp()
        t0 = time.perf_counter()
        self._render()
        self._frames += 1
        self._push_frame()
        self._timed(t0)

    def _on_mouse(self, event: dict) -> None:
        """ipyevents handler: a move with the left button held turns the view."""
        x, y = event.get("relativeX"), event.get("relativeY")
        if event.get("type") != "mousemove" or not int(event.get("buttons", 0)) & 1 or x is None:
            self._drag_from = None
            return
        if self._drag_from is not None:
            x0, y0 = self._drag_from
            if (x, y) != (x0, y0):
                self.rotate_view(x - x0, y - y0, x0, y0)
        self._drag_from = (x, y)

    def set_values(self, **values: Any) -> None:
        """Set several controls at once with a single refresh, e.g. ``set_values(t=0.5)``."""
        self._suspended = True
        try:
            for k, v in values.items():
                if k not in self.widgets:
                    raise KeyError(f"no control {k!r}; controls are {list(self.widgets)}")
                self.widgets[k].value = v
        finally:
            self._suspended = False
        self.refresh()

    # ---- output --------------------------------------------------------------------
    def screenshot(self) -> NDArray[np.uint8]:
        """The current frame as an RGB array of shape ``(height, width, 3)``, uint8.

        It reads the last rendered frame: call :meth:`refresh` (or change a control)
        after moving meshes by hand with :meth:`update`.
        """
        img = self.plotter.screenshot(return_img=True, transparent_background=False)
        return np.asarray(img)[..., :3]

    def png(self) -> bytes:
        """The current frame as PNG bytes, rendered with 4x multisampling."""
        win = self.plotter.ren_win
        win.SetMultiSamples(4)
        try:
            self._render()
            img = self.screenshot()
        finally:
            win.SetMultiSamples(0)
            self._render()
        return encode_png(img, compress_level=6)

    def save_png(self, path: str | os.PathLike) -> None:
        """Write the current frame to a PNG file."""
        with open(path, "wb") as f:
            f.write(self.png())

    def export_html(self, path: str | os.PathLike | None = None) -> str | None:
        """A self-contained vtk.js page of the current frame, rotatable, no server.

        Writes it to ``path``; without a path, returns the HTML text.
        """
        import tempfile
        import warnings

        self.apply()
        # the page can be rotated and zoomed into a mesh: export every face
        self._cull_closed_meshes(allow=False)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                if path is not None:
                    self.plotter.trame.export_html(os.fspath(path))
                    return None
                with tempfile.TemporaryDirectory() as d:
                    out = os.path.join(d, "scene.html")
                    self.plotter.trame.export_html(out)
                    with open(out, encoding="utf-8") as f:
                        return f.read()
        finally:
            self._cull_closed_meshes()

    def controls(self) -> Any:
        """The controls laid out in a box (two columns when there are many)."""
        import ipywidgets as w

        items = list(self.widgets.values())
        if len(items) > 4:
            half = (len(items) + 1) // 2
            return w.HBox([w.VBox(items[:half]), w.VBox(items[half:])])
        return w.VBox(items)

    def widget(self) -> Any:
        """The live view: an ``ipywidgets.Image`` of the frame above the controls."""
        import ipywidgets as w

        if self._image is None:
            self.apply()
            self._image = w.Image(value=encode_jpeg(self.screenshot()), format="jpeg",
                                  width=self.window_size[0], height=self.window_size[1])
            self._image.add_class("vrmath-scene")
            self._events = self._mouse_events(self._image)
        return w.VBox([self._image, self.controls()])

    def _mouse_events(self, image: Any) -> Any:
        """Drag-to-rotate on the live image, with ipyevents (None without it)."""
        try:
            from ipyevents import Event
        except ImportError:  # pragma: no cover - ipyevents is in the course extra
            return None
        # Mouse moves arrive faster than frames: the browser sends at most one every
        # 40 ms (the latest position; the drag is measured between processed positions,
        # so merged moves lose nothing).  No default action: the browser would start
        # dragging the <img> itself.
        ev = Event(source=image, watched_events=["mousedown", "mousemove", "mouseup", "mouseleave"],
                   prevent_default_action=True, wait=40, throttle_or_debounce="throttle")
        ev.on_dom_event(self._on_mouse)
        return ev

    def show(self, backend: str | None = None) -> Any:
        """Show the scene: the live widget in a kernel, else a static PNG.

        Parameters
        ----------
        backend : {"widget", "static", "html"}, optional
            Default: ``$VRMATH_VIZ_BACKEND`` if set, else ``"widget"`` in a running
            kernel and ``"static"`` elsewhere.  ``"html"`` embeds the vtk.js export
            (about 1 MB; rotate with the mouse, no kernel needed, sliders do nothing).

        Returns
        -------
        ipywidgets.VBox, IPython.display.Image or IPython.display.HTML
            Display it (the last expression of a notebook cell is displayed).
        """
        backend = backend or os.environ.get("VRMATH_VIZ_BACKEND") or (
            "widget" if in_kernel() else "static")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if backend == "widget":
            return self.widget()
        if backend == "html":
            import html as _html

            from IPython.display import HTML

            page = _html.escape(self.export_html() or "", quote=True)
            w, h = self.window_size
            # (a bare <iframe> makes IPython suggest IFrame, which needs a URL)
            return HTML(f'<div class="vrmath-scene-html"><iframe srcdoc="{page}" width="{w}" '
                        f'height="{h}" style="border: 0"></iframe></div>')
        from IPython.display import Image

        self.apply()
        return Image(data=self.png(), format="png", width=self.window_size[0])

    def close(self) -> None:
        """Release the plotter (and its OpenGL context)."""
        self.plotter.close()

    def __repr__(self) -> str:
        return (f"<{type(self).__name__} {self.window_size[0]}x{self.window_size[1]} "
                f"meshes={list(self.meshes)} controls={list(self.widgets)}>")


def rigid(points: NDArray[np.float64], q: ArrayLike,
          offset: ArrayLike = (0.0, 0.0, 0.0)) -> NDArray[np.float64]:
    """Rotate body points by orientation ``q`` (body -> world) and move them by ``offset``."""
    from ..quaternion import quat_rotate

    return quat_rotate(q, points) + np.asarray(offset, dtype=np.float64)


def slider(description: str, value: float, lo: float, hi: float, step: float = 1.0,
           **kwargs: Any) -> Any:
    """A float slider with a readable, wide description."""
    import ipywidgets as w

    return w.FloatSlider(value=value, min=lo, max=hi, step=step, description=description,
                         continuous_update=True, style={"description_width": "initial"},
                         layout=w.Layout(width="420px"), **kwargs)

