"""Scenes for the rotation lectures: Euler angles and gimbal lock, quaternions, slerp.

All the mathematics is vrmath's (``euler_to_quat``, ``quat_rotate``, ``slerp``, ...);
these classes only move meshes.  Angles are radians in code; the sliders and readouts
show degrees and say so.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_float_array, check_seq
from ..euler import euler_to_quat, gimbal_lock_margin, quat_to_euler
from ..quaternion import (
    nlerp,
    quat_angle_between,
    quat_conjugate,
    quat_from_axis_angle,
    quat_identity,
    quat_multiply,
    quat_normalize,
    quat_rotate,
    quat_to_axis_angle,
    slerp,
)
from .models import AXIS_COLORS, NOSE, airplane, axis_triad, gimbal_ring
from .scene import Scene, slider

__all__ = [
    "EulerScene",
    "InterpolationScene",
    "gimbal_orientations",
    "interpolation_paths",
    "angular_speed",
    "axis_from_angles",
]

_E = np.eye(3)
_NAMES = {"y": "yaw", "x": "pitch", "z": "roll"}
_ORD = ("1st", "2nd", "3rd")
METHOD_COLORS = {"slerp": "#ff7f0e", "nlerp": "#9467bd", "Euler": "#17becf"}


def _rig_order(seq: str) -> list[tuple[int, int]]:
    """(axis, angle index) of the rings from the outermost to the innermost."""
    (i, j, k), intrinsic = check_seq(seq)
    # Intrinsic: the first rotation carries everything after it, so it is the outer
    # ring.  Extrinsic "ijk" equals intrinsic "kji" with the angles reversed.
    return [(i, 0), (j, 1), (k, 2)] if intrinsic else [(k, 2), (j, 1), (i, 0)]


def gimbal_orientations(angles: ArrayLike, seq: str) -> NDArray[np.float64]:
    """Orientations of the three rings of a gimbal that realises Euler angles.

    Ring 0 (outermost) turns about a world axis; each inner ring is mounted on the ring
    outside it and turns about its own axis; the innermost ring carries the object, so
    its orientation equals ``euler_to_quat(angles, seq)``.

    Parameters
    ----------
    angles : array_like, shape (3,)
        Euler angles in radians, in the order of ``seq``.
    seq : str
        Axis sequence (``"YXZ"`` intrinsic, ``"yxz"`` extrinsic, ...).

    Returns
    -------
    ndarray, shape (3, 4)
        Unit quaternions (body -> world) of the rings, outermost first.

    Examples
    --------
    >>> a = [0.3, -0.4, 1.1]
    >>> bool(np.allclose(gimbal_orientations(a, "YXZ")[2], euler_to_quat(a, "YXZ")))
    True
    """
    a = as_float_array(angles, "angles", (3,))
    q = quat_identity()
    out = []
    for axis, k in _rig_order(seq):
        q = quat_multiply(q, quat_from_axis_angle(_E[axis], a[k]))
        out.append(q)
    return np.array(out)


def axis_from_angles(azimuth: float, elevation: float) -> NDArray[np.float64]:
    """Unit axis from azimuth about world Y (0 = +X, +90 deg = -Z) and elevation above XZ.

    Examples
    --------
    >>> axis_from_angles(0.0, np.pi / 2).round(12) + 0.0
    array([0., 1., 0.])
    """
    q = euler_to_quat([azimuth, elevation, 0.0], "YZX")
    return quat_rotate(q, _E[0])


def _angles_from_axis(axis: NDArray[np.float64]) -> tuple[float, float]:
    return float(np.arctan2(-axis[2], axis[0])), float(np.arcsin(np.clip(axis[1], -1, 1)))


class _RigidScene(Scene):
    """A Scene whose meshes are rigid bodies posed by a quaternion and an offset."""

    def add_body(self, name: str, mesh: Any, **kwargs: Any) -> Any:
        actor = self.add_mesh(name, mesh, **kwargs)
        m = self.meshes[name]
        if not hasattr(self, "_body"):
            self._body = {}
        self._body[name] = (np.array(m.points, dtype=np.float64),
                            np.array(m.point_data["Normals"], dtype=np.float64))
        return actor

    def pose(self, name: str, q: ArrayLike, offset: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """Place body ``name`` with orientation ``q`` (body -> world) at ``offset``."""
        p, n = self._body[name]
        self.update(name, quat_rotate(q, p) + np.asarray(offset, dtype=np.float64),
                    quat_rotate(q, n))


class EulerScene(_RigidScene):
    """Euler angles on a gimbal, beside the same orientation reached by one axis-angle turn.

    Left: an airplane inside a three-ring gimbal driven by the three Euler-angle sliders
    of ``seq``; the rings are coloured by their axis (x red, y green, z blue) and the
    gimbal-lock margin (:func:`vrmath.gimbal_lock_margin`) is shown.  At lock the outer
    and inner rings fall into one plane and share an axle: two sliders then do the same
    thing.  Right: the airplane turned by a single rotation about an axis (azimuth,
    elevation, angle sliders), over a ghost of the Euler target; the button sets the
    axis and angle that reach the target exactly.

    Parameters
    ----------
    seq : str
        Euler sequence, default the head pose ``"YXZ"`` (yaw, pitch, roll).
    angles : array_like, shape (3,)
        Initial Euler angles in radians.
    window_size : (int, int)

    Examples
    --------
    >>> s = EulerScene(window_size=(320, 160))
    >>> s.set_values(e1=90.0)              # pitch up 90 degrees: gimbal lock
    >>> s.readouts["margin"].splitlines()
    ['gimbal lock margin: 0.0 deg  LOCKED:', 'yaw and roll now turn about one axis']
    >>> s.close()
    """

    def __init__(self, seq: str = "YXZ", angles: ArrayLike = (0.5, 0.35, 0.2),
                 window_size: tuple[int, int] = (880, 440)) -> None:
        check_seq(seq)
        a0 = as_float_array(angles, "angles", shape=(..., 3))
        super().__init__(shape=(1, 2), window_size=window_size)
        self.seq = seq
        self.order = _rig_order(seq)
        low = seq.lower()
        labels = []
        for k, c in enumerate(low):
            name = _NAMES[c] if len(set(low)) == 3 else f"{_ORD[k]} angle"
            labels.append(f"{name} about {c.upper()} (deg)")
        for k in range(3):
            self.add_control(f"e{k}", slider(labels[k], float(np.degrees(a0[k])), -180, 180, 1))
        self.add_control("az", slider("axis azimuth about Y (deg)", 0.0, -180, 180, 1))
        self.add_control("el", slider("axis elevation (deg)", 90.0, -90, 90, 1))
        self.add_control("angle", slider("turn about the axis (deg)", 0.0, 0, 180, 1))
        import ipywidgets as w

        button = w.Button(description="one turn to the Euler target",
                          layout=w.Layout(width="260px"))
        button.on_click(lambda _: self.match())
        self.add_control("match", button)

        cam = [(4.4, 3.2, 5.6), (0.0, -0.1, 0.0), (0.0, 1.0, 0.0)]
        # Left: the gimbal.  Ring k turns about the axis of its sequence letter.
        self.subplot(0, 0)
        # Each ring is pinned to the ring outside it (the outermost to a fixed stand) on
        # its own axis: the pivots show which ring carries which.
        radii = [1.5 - 0.2 * r for r in range(3)]
        for r, (axis, _) in enumerate(self.order):
            outer = radii[r - 1] if r else radii[0] + 0.25
            self.add_body(f"ring{r}", gimbal_ring(axis, radius=radii[r], pivot_to=outer),
                          scalars="rgb", rgb=True, specular=0.3)
        stand_axis = _E[self.order[0][0]]
        stand = self._pv.PolyData()
        for sign in (-1.0, 1.0):
            c = sign * (radii[0] + 0.25 + 0.12) * stand_axis
            stand = stand.merge(self._pv.Cube(center=c, x_length=0.16, y_length=0.16,
                                              z_length=0.16).triangulate())
        self.add_mesh("stand", stand, color="#666666", normals=False)
        self.add_body("plane", airplane(1.55), scalars="rgb", rgb=True, specular=0.3)
        self.add_body("plane axes", axis_triad(0.95), scalars="rgb", rgb=True)
        self.add_readout("title", f"Euler angles {seq!r} on a gimbal\n"
                         "arrows: the body's x (red), y (green), z (blue)", font_size=9)
        self.add_readout("margin", "", position="lower_left", font_size=9)
        # aimed a little higher and further out: the stand, and room for the title
        self.plotter.camera_position = [(4.4, 3.65, 5.6), (0.0, 0.35, 0.0), (0.0, 1.0, 0.0)]
        self.plotter.camera.zoom(0.78)
        # Right: one rotation about one axis.
        self.subplot(0, 1)
        self.add_body("target", airplane(1.55), color="#888888", opacity=0.25)
        self.add_body("quat", airplane(1.55), scalars="rgb", rgb=True, specular=0.3)
        self.add_body("quat axes", axis_triad(0.95), scalars="rgb", rgb=True)
        arrow = self._pv.Arrow(start=(0, 0, 0), direction=(1, 0, 0), scale=1.3,
                               tip_length=0.12, tip_radius=0.04, shaft_radius=0.012)
        self.add_body("axis", arrow.triangulate(), color="#333333")
        self.add_readout("qtitle", "one turn about one axis; grey: the Euler target",
                         font_size=9)
        self.add_readout("qinfo", "", position="lower_left", font_size=9)
        self.plotter.camera_position = cam
        self.plotter.camera.zoom(1.15)
        self.apply()

    # ---- state read from the controls ----------------------------------------------
    def euler_angles(self) -> NDArray[np.float64]:
        """The Euler angles of the sliders, in radians."""
        return np.radians([self.widgets[f"e{k}"].value for k in range(3)])

    def axis_angle(self) -> tuple[NDArray[np.float64], float]:
        """Axis (unit) and angle (radians) of the axis-angle sliders."""
        axis = axis_from_angles(np.radians(self.widgets["az"].value),
                                np.radians(self.widgets["el"].value))
        return axis, float(np.radians(self.widgets["angle"].value))

    def target(self) -> NDArray[np.float64]:
        """The orientation the Euler sliders describe, ``euler_to_quat(angles, seq)``."""
        return euler_to_quat(self.euler_angles(), self.seq)

    def match(self) -> None:
        """Set the axis-angle sliders to the single rotation that reaches the target."""
        axis, angle = quat_to_axis_angle(self.target())
        az, el = _angles_from_axis(axis)
        self.set_values(az=np.degrees(az), el=np.degrees(el), angle=np.degrees(angle))

    def apply(self) -> None:
        ang = self.euler_angles()
        rings = gimbal_orientations(ang, self.seq)
        for r in range(3):
            self.pose(f"ring{r}", rings[r])
        q = self.target()
        self.pose("plane", q)
        self.pose("plane axes", q)
        self.pose("target", q)
        margin = float(gimbal_lock_margin(ang, self.seq))
        text = f"gimbal lock margin: {np.degrees(margin):.1f} deg"
        first, third = (self.widgets[f"e{k}"].description.split()[0] for k in (0, 2))
        if np.degrees(margin) < 0.05:
            text += f"  LOCKED:\n{first} and {third} now turn about one axis"
        elif np.degrees(margin) < 10:
            text += "\n(close to lock)"
        self.set_readout("margin", text, color="#c00000" if np.degrees(margin) < 10 else "black")
        axis, angle = self.axis_angle()
        qa = quat_from_axis_angle(axis, angle)
        self.pose("quat", qa)
        self.pose("quat axes", qa)
        # The arrow is built along +X; turn +X onto the axis with the same sliders.
        self.pose("axis", euler_to_quat(np.radians([self.widgets["az"].value,
                                                    self.widgets["el"].value, 0.0]), "YZX"))
        miss = float(quat_angle_between(qa, q))
        self.set_readout("qinfo", f"{np.degrees(angle):.1f} deg about ({axis[0]:+.2f}, "
                         f"{axis[1]:+.2f}, {axis[2]:+.2f})\n{np.degrees(miss):.1f} deg off the target")


# --------------------------------------------------------------------------------------
# interpolation
# --------------------------------------------------------------------------------------
def interpolation_paths(q0: ArrayLike, q1: ArrayLike, t: ArrayLike,
                        seq: str = "YXZ") -> dict[str, NDArray[np.float64]]:
    """Orientations between two keys by slerp, nlerp and linear Euler-angle interpolation.

    Parameters
    ----------
    q0, q1 : array_like, shape (4,)
        Unit quaternions of the keys.
    t : array_like, shape (n,)
        Interpolation parameters.
    seq : str
        Euler sequence for the Euler-angle interpolation: ``quat_to_euler`` of both keys,
        linear in the three angles, back with ``euler_to_quat``.

    Returns
    -------
    dict
        ``{"slerp": (n, 4), "nlerp": (n, 4), "Euler": (n, 4)}``.

    Examples
    --------
    >>> q1 = quat_from_axis_angle([0, 1, 0], 1.0)
    >>> p = interpolation_paths([1, 0, 0, 0], q1, [0.0, 0.5, 1.0])
    >>> bool(np.allclose(p["slerp"][-1], q1) and np.allclose(p["Euler"][-1], q1))
    True
    """
    tt = as_float_array(t, "t")
    e0, e1 = quat_to_euler(q0, seq), quat_to_euler(q1, seq)
    e = (1.0 - tt)[:, None] * e0 + tt[:, None] * e1
    return {"slerp": slerp(q0, q1, tt), "nlerp": nlerp(q0, q1, tt),
            "Euler": euler_to_quat(e, seq)}


def angular_speed(q: ArrayLike, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Angular speed along a sampled path of orientations, by finite differences.

    Parameters
    ----------
    q : array_like, shape (n, 4)
        Unit quaternions at parameters ``t``.
    t : array_like, shape (n,)
        Increasing parameters.

    Returns
    -------
    t_mid : ndarray, shape (n - 1,)
        Midpoints of the intervals.
    speed : ndarray, shape (n - 1,)
        ``quat_angle_between(q[i], q[i+1]) / (t[i+1] - t[i])`` in radians per unit ``t``.

    Examples
    --------
    >>> t = np.linspace(0, 1, 5)
    >>> _, w = angular_speed(slerp([1, 0, 0, 0], [0, 1, 0, 0], t), t)
    >>> np.round(w, 12)                   # half a turn at constant speed: pi per unit t
    array([3.14159265, 3.14159265, 3.14159265, 3.14159265])
    """
    qa = as_float_array(q, "q", shape=(..., 4))
    tt = as_float_array(t, "t", ("N",), sizes={"N": len(qa)}, at_least={"N": 2},
                        why=" (one time per quaternion)")
    if np.any(np.diff(tt) <= 0):
        raise ValueError(f"t must be increasing, but t[{int(np.argmax(np.diff(tt) <= 0)) + 1}] "
                         "is not after the time before it")
    return 0.5 * (tt[1:] + tt[:-1]), quat_angle_between(qa[:-1], qa[1:]) / np.diff(tt)


class InterpolationScene(_RigidScene):
    """slerp, nlerp and linear Euler-angle interpolation between two key orientations.

    Top left: the path of the airplane's nose on the unit sphere for each method, dots
    at equal steps of ``t`` (even spacing = constant speed), markers at the current
    ``t``, the slerp airplane in the middle and the fixed axis (grey) that slerp turns
    about: its nose path is a circle about that axis.  Top right: angular speed along each
    path (constant for slerp).  Bottom: the airplane of each method at
    ``t = 0, 1/4, 1/2, 3/4, 1`` and, at the right, at the current ``t``.

    Parameters
    ----------
    q0, q1 : array_like, shape (4,), optional
        Key orientations; default two keys far apart in yaw, pitch and roll.
    seq : str
        Euler sequence of the Euler-angle interpolation.
    window_size : (int, int)

    Examples
    --------
    >>> s = InterpolationScene(window_size=(300, 200))
    >>> s.set_values(t=0.25)
    >>> s.readouts["t"]
    't = 0.25'
    >>> s.close()
    """

    def __init__(self, q0: ArrayLike | None = None, q1: ArrayLike | None = None,
                 seq: str = "YXZ", window_size: tuple[int, int] = (900, 600)) -> None:
        check_seq(seq)
        # Top: sphere and speed plot; bottom: the film strip across the whole width.
        super().__init__(shape=(2, 2), window_size=window_size, groups=[(1, np.s_[:])],
                         row_weights=[3, 2])
        self.seq = seq
        self.q0 = quat_normalize(euler_to_quat([-0.9, 0.15, 0.0], seq) if q0 is None else q0)
        self.q1 = quat_normalize(euler_to_quat([2.2, 1.05, 1.3], seq) if q1 is None else q1)
        self.add_control("t", slider("t", 0.4, 0.0, 1.0, 0.01))
        self.t_grid = np.linspace(0.0, 1.0, 101)
        self.paths = interpolation_paths(self.q0, self.q1, self.t_grid, seq)
        pv = self._pv

        # Left: nose paths on the sphere.  Radii differ a little so that the slerp and
        # nlerp paths, which are the same great arc, do not hide each other.
        self.subplot(0, 0)
        self.add_mesh("sphere", pv.Sphere(radius=1.0, theta_resolution=48, phi_resolution=24),
                      color="#dddddd", opacity=0.25, normals=False)
        self.add_mesh("equator", pv.Circle(radius=1.0, resolution=96).rotate_x(90, inplace=False)
                      .extract_feature_edges(boundary_edges=True), color="#bbbbbb", normals=False)
        dot_size = {"slerp": 0.036, "nlerp": 0.022, "Euler": 0.028}
        # the markers at the current t: nlerp's (small) outside slerp's (large), on a ray
        # through its nose, so that it shows when the two are at the same place
        now_size = {"slerp": 0.065, "nlerp": 0.04, "Euler": 0.05}
        #: Distance of each method's current-t marker from the centre.
        self.marker_radius = {"slerp": 1.0, "nlerp": 1.08, "Euler": 1.05}
        for r, (m, qs) in zip((1.0, 1.025, 1.05), self.paths.items()):
            nose = r * quat_rotate(qs, NOSE)
            self.add_mesh(f"path_{m}", pv.lines_from_points(nose).tube(radius=0.012),
                          color=METHOD_COLORS[m], normals=False)
            # slerp and nlerp share one arc: the dots further out are smaller, so that
            # every method's dots show, none hidden under another's
            dots = pv.PolyData(nose[::10]).glyph(geom=pv.Sphere(radius=dot_size[m]),
                                                 scale=False, orient=False)
            self.add_mesh(f"dots_{m}", dots, color=METHOD_COLORS[m], normals=False)
            self.add_body(f"now_{m}", pv.Sphere(radius=now_size[m]).triangulate(),
                          color=METHOD_COLORS[m], specular=0.4)
        # slerp turns about one fixed world axis, that of q1 q0*: the slerp nose moves on
        # a circle about it (a great circle only if the nose is perpendicular to it).
        self.slerp_axis, _ = quat_to_axis_angle(quat_multiply(self.q1, quat_conjugate(self.q0)))
        self.add_mesh("slerp_axis", pv.Line(-1.3 * self.slerp_axis, 1.3 * self.slerp_axis)
                      .tube(radius=0.008), color="#555555", normals=False)
        self.add_body("plane", airplane(1.7), scalars="rgb", rgb=True, specular=0.3)
        self.add_readout("legend", "nose paths: slerp (orange),\nnlerp (purple), Euler (teal)",
                         font_size=8)
        # lower right: clear of the film strip's caption right below this viewport
        self.add_readout("t", "", position="lower_right", font_size=10)
        # Look at the middle of the paths from outside, a little from the side.
        mid = quat_rotate(self.paths["slerp"][50], NOSE)
        side = np.cross(mid, [0.0, 1.0, 0.0])
        eye = mid + 0.7 * side / max(np.linalg.norm(side), 1e-9) + [0.0, 0.5, 0.0]
        self.plotter.camera_position = [tuple(4.6 * eye / np.linalg.norm(eye)), (0, 0, 0),
                                        (0, 1, 0)]

        # Bottom: a film strip per method.
        self.subplot(1, 0)
        self.strip_t = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
        strip = interpolation_paths(self.q0, self.q1, self.strip_t, seq)
        self.rows = {m: 1.3 * (1 - i) for i, m in enumerate(strip)}
        for m, qs in strip.items():
            for c, q in enumerate(qs):
                name = f"strip_{m}_{c}"
                self.add_body(name, airplane(0.9), scalars="rgb", rgb=True)
                self.pose(name, q, (1.15 * c - 2.3, self.rows[m], 0.0))
            self.add_body(f"strip_{m}_now", airplane(0.9), color=METHOD_COLORS[m], specular=0.4)
        labels = pv.PolyData(np.array([[-3.7, y, 0.0] for y in self.rows.values()]))
        self.plotter.add_point_labels(labels, list(self.rows), font_size=11, point_size=1,
                                      shape=None, text_color="black", show_points=False,
                                      always_visible=True)
        self.add_readout("strip", "the airplane at t = 0, 1/4, 1/2, 3/4, 1 and (right) now",
                         font_size=8)
        # aimed a little above the middle row: room for the caption over the top row
        self.plotter.camera_position = [(0.7, 2.3, 8.0), (0.7, 0.3, 0.0), (0, 1, 0)]
        self.plotter.camera.zoom(1.1)

        # Right: angular speed along each path.
        self.subplot(0, 1)
        chart = pv.Chart2D(x_label="t", y_label="angular speed (deg per unit t)")
        top = 0.0
        self.speeds = {}
        for m, qs in self.paths.items():
            tm, w = angular_speed(qs, self.t_grid)
            self.speeds[m] = (tm, w)
            top = max(top, float(np.degrees(w).max()))
            chart.line(tm, np.degrees(w), color=METHOD_COLORS[m], width=3.0, label=m)
        self._top = 1.1 * top
        self._tline = chart.line([0.4, 0.4], [0.0, self._top], color="black", width=1.0,
                                 style="--")
        chart.y_range = [0.0, self._top]
        chart.x_range = [0.0, 1.0]
        self.plotter.add_chart(chart)
        self.chart = chart
        self.apply()

    def orientations(self, t: float) -> dict[str, NDArray[np.float64]]:
        """Orientation of each method at parameter ``t``."""
        return {m: q[0] for m, q in interpolation_paths(self.q0, self.q1, [t], self.seq).items()}

    def apply(self) -> None:
        t = float(self.widgets["t"].value)
        now = self.orientations(t)
        for m, q in now.items():
            self.pose(f"now_{m}", quat_identity(), self.marker_radius[m] * quat_rotate(q, NOSE))
            self.pose(f"strip_{m}_now", q, (4.2, self.rows[m], 0.0))
        self.pose("plane", now["slerp"])
        self._tline.update([t, t], [0.0, self._top])
        self.set_readout("t", f"t = {t:.2f}")
