"""Procedural models for the scenes, in body coordinates of the course's convention.

Body frame (as for a head or a camera): ``+X`` right, ``+Y`` up, forward is ``-Z``.
Each model is a triangle mesh with per-cell colours in ``cell_data["rgb"]`` (uint8) and
split sharp edges, so that flat parts stay flat under Gouraud shading.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ..quaternion import quat_from_axis_angle, quat_rotate
from .scene import _setup_offscreen

__all__ = ["airplane", "gimbal_ring", "axis_triad", "AXIS_COLORS", "NOSE"]

#: Colours of the x, y and z axes (red, green, blue), used for rings, axes and arrows.
AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")

#: The airplane's nose direction in body coordinates (forward = -Z).
NOSE = np.array([0.0, 0.0, -1.0])

_GREY = (200, 200, 205)
_NOSE = (255, 160, 20)
_PORT = (215, 40, 40)        # left wing tip: red, as a navigation light
_STARBOARD = (40, 170, 60)   # right wing tip: green
_FIN = (40, 90, 200)


def _colored(mesh: Any, rgb: tuple[int, int, int]) -> Any:
    mesh = mesh.triangulate()
    mesh.cell_data["rgb"] = np.tile(np.array(rgb, dtype=np.uint8), (mesh.n_cells, 1))
    return mesh


def _creased(mesh: Any, feature_angle: float) -> Any:
    """Point normals split at edges sharper than ``feature_angle`` (degrees), so flat
    parts shade flat; the models are built with outward faces, so nothing is reoriented."""
    return mesh.compute_normals(cell_normals=False, split_vertices=True, feature_angle=feature_angle,
                                auto_orient_normals=False, consistent_normals=False)


def airplane(length: float = 2.0) -> Any:
    """A small procedural airplane, nose along ``-Z``, fin up ``+Y``, right wing ``+X``.

    The nose is orange, the left wing tip red and the right one green (navigation
    lights), the fin blue, so every orientation can be read off a still image.

    Parameters
    ----------
    length : float
        Nose-to-tail length; the model is centred on the origin.

    Returns
    -------
    pyvista.PolyData
        Triangles with ``cell_data["rgb"]`` and ``point_data["Normals"]``.

    Examples
    --------
    >>> m = airplane()
    >>> bool(np.isclose(m.bounds[4], -1.0))       # the nose tip at z = -length / 2
    True
    """
    pv = _setup_offscreen()
    s = length / 2.0
    parts = [
        _colored(pv.ParametricEllipsoid(0.11 * s, 0.11 * s, 0.8 * s, u_res=24, v_res=12,
                                        w_res=12).translate((0, 0, 0.2 * s)), _GREY),
        _colored(pv.Cone(center=(0, 0, -0.75 * s), direction=(0, 0, -1), height=0.5 * s,
                         radius=0.085 * s, resolution=24), _NOSE),
        _colored(pv.Box((-0.9 * s, 0.9 * s, -0.02 * s, 0.02 * s, -0.05 * s, 0.25 * s)), _GREY),
        _colored(pv.Box((-0.95 * s, -0.85 * s, -0.025 * s, 0.025 * s, -0.05 * s, 0.25 * s)),
                 _PORT),
        _colored(pv.Box((0.85 * s, 0.95 * s, -0.025 * s, 0.025 * s, -0.05 * s, 0.25 * s)),
                 _STARBOARD),
        _colored(pv.Box((-0.35 * s, 0.35 * s, -0.015 * s, 0.015 * s, 0.72 * s, 0.9 * s)), _GREY),
        _colored(pv.Box((-0.015 * s, 0.015 * s, 0.0, 0.4 * s, 0.68 * s, 0.95 * s)), _FIN),
    ]
    mesh = parts[0].merge(parts[1:], merge_points=False)
    mesh = _creased(mesh, 35.0)
    return mesh


def gimbal_ring(axis: int, radius: float, tube: float = 0.035, color: Any = None,
                pivot_to: float | None = None) -> Any:
    """A gimbal ring turning about coordinate axis ``axis`` (0 = x, 1 = y, 2 = z).

    The ring lies in the plane perpendicular to its axis and carries a thin axle along
    the axis, so that two rings whose axes line up (gimbal lock) are seen to lie in one
    plane with one axle.  With ``pivot_to`` it also has its two pivots: pins along the
    axis from the ring out to radius ``pivot_to`` (the ring it is mounted in, or the
    stand), with a bearing ball where they meet it.

    Parameters
    ----------
    axis : int
        0, 1 or 2.
    radius : float
        Ring radius.
    tube : float
        Radius of the ring's cross-section.
    color : color, optional
        Default :data:`AXIS_COLORS` of the axis.
    pivot_to : float, optional
        Radius the pivot pins reach, larger than ``radius``.

    Returns
    -------
    pyvista.PolyData
        Triangles with ``cell_data["rgb"]``; ``point_data["ring"]`` is 1 on the ring
        itself and 0 on the axle and pivots.

    Examples
    --------
    >>> r = gimbal_ring(1, 1.0, pivot_to=1.3)
    >>> bool(np.isclose(np.abs(r.points[:, 1]).max(), 1.3 + 0.07, atol=0.01))  # pins + ball
    True
    """
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2, got {axis!r}")
    if pivot_to is not None and not pivot_to > radius:
        raise ValueError(f"pivot_to must be larger than radius ({radius}), got {pivot_to!r}")
    pv = _setup_offscreen()
    import matplotlib.colors as mcolors

    rgb = tuple(int(round(255 * c)) for c in mcolors.to_rgb(color or AXIS_COLORS[axis]))
    torus = _colored(pv.ParametricTorus(ringradius=radius, crosssectionradius=tube, u_res=72,
                                        v_res=12, w_res=12), rgb)
    torus.point_data["ring"] = np.ones(torus.n_points, dtype=np.uint8)
    parts = [pv.Cylinder(center=(0, 0, 0), direction=(0, 0, 1), radius=0.3 * tube,
                         height=2.3 * radius, resolution=12, capping=True)]
    if pivot_to is not None:
        for sign in (-1.0, 1.0):
            mid = 0.5 * (radius + pivot_to) * sign
            parts.append(pv.Cylinder(center=(0, 0, mid), direction=(0, 0, 1), radius=0.9 * tube,
                                     height=pivot_to - radius, resolution=16, capping=True))
            parts.append(pv.Sphere(radius=2.0 * tube, center=(0, 0, sign * pivot_to),
                                   theta_resolution=16, phi_resolution=10))
    for k, part in enumerate(parts):
        part = _colored(part, rgb)
        part.point_data["ring"] = np.zeros(part.n_points, dtype=np.uint8)
        parts[k] = part
    ring = torus.merge(parts, merge_points=False)
    # Built about z; turn z onto the requested axis.
    to_axis = {0: quat_from_axis_angle([0, 1, 0], np.pi / 2),
               1: quat_from_axis_angle([1, 0, 0], -np.pi / 2),
               2: np.array([1.0, 0.0, 0.0, 0.0])}[axis]
    ring.points = quat_rotate(to_axis, np.asarray(ring.points, dtype=np.float64))
    return _creased(ring, 60.0)


def axis_triad(length: float = 1.0) -> Any:
    """Three arrows along the body's ``+X`` (red), ``+Y`` (green) and ``+Z`` (blue) axes.

    Posed with an orientation, it shows where that orientation takes the three axes.

    Parameters
    ----------
    length : float
        Length of each arrow.

    Returns
    -------
    pyvista.PolyData
        Triangles with ``cell_data["rgb"]`` and ``point_data["Normals"]``.

    Examples
    --------
    >>> t = axis_triad(0.5)
    >>> bool(np.allclose(np.asarray(t.bounds)[1::2], 0.5, atol=1e-6))
    True
    """
    pv = _setup_offscreen()
    import matplotlib.colors as mcolors

    arrows = []
    for k, color in enumerate(AXIS_COLORS):
        rgb = tuple(int(round(255 * c)) for c in mcolors.to_rgb(color))
        arrows.append(_colored(pv.Arrow(start=(0, 0, 0), direction=np.eye(3)[k], scale=length,
                                        tip_length=0.22, tip_radius=0.06, shaft_radius=0.022,
                                        tip_resolution=16, shaft_resolution=12), rgb))
    mesh = arrows[0].merge(arrows[1:], merge_points=False)
    return _creased(mesh, 60.0)
