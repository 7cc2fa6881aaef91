"""Correct ps0a and ps0b submissions in the styles different students write: each must earn
full marks from ``vrmath-grade`` and from plain ``nbgrader autograde``.

Other valid formulas (the view matrix as the inverse of the head's pose, the thin-lens
equation solved for the image, projections composed from a scale and a shift), scipy
(the texts allow it), Python's ``math`` and loops, lists instead of arrays, warnings,
logging and progress bars on stderr, and the student's own checks in extra cells.
"""
from __future__ import annotations

import nbformat

from .mutants_ps0 import PS0A, PS0B
from .submissions import Case

ROTATIONS_SCIPY = '''
import math
from scipy.spatial.transform import Rotation as Rot


def _four(R3):
    M = np.eye(4)
    M[:3, :3] = R3
    return M


def rotation_x(angle):
    return _four(Rot.from_rotvec([angle, 0, 0]).as_matrix())


def rotation_y(angle):
    return _four(Rot.from_euler("y", angle).as_matrix())


def rotation_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)
'''

MODEL_LISTS = '''
import warnings


def translation(p):
    x, y, z = (float(v) for v in p)
    return np.array([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]], dtype=float)


def scaling(s):
    if np.ndim(s) == 0:
        warnings.warn("a uniform scale", UserWarning)
        s = [s, s, s]
    sx, sy, sz = s
    return np.diag([float(sx), float(sy), float(sz), 1.0])


def model_matrix(position, yaw, pitch, roll, scale):
    M = scaling(scale)
    for R in (rotation_z(roll), rotation_x(pitch), rotation_y(yaw)):   # right to left
        M = R @ M
    return translation(position) @ M
'''

VIEW_INVERSE = '''
import logging


def view_matrix(eye, yaw, pitch, roll):
    logging.warning("view matrix for eye %s", list(eye))
    pose = model_matrix(eye, yaw, pitch, roll, 1.0)     # the head's pose, head -> world
    return np.linalg.inv(pose)                          # the view matrix undoes it
'''

PERSPECTIVE_MATH = '''
import math
import sys


def perspective(fovy, aspect, near, far):
    print(f"perspective({fovy}, {aspect}, {near}, {far})", file=sys.stderr)
    if fovy <= 0 or fovy >= math.pi:
        raise ValueError("fovy is in radians, between 0 and pi")
    if aspect <= 0 or near <= 0 or far <= near:
        raise ValueError("bad aspect or clipping planes")
    f = 1 / math.tan(fovy / 2)
    A = (far + near) / (near - far)
    B = 2 * far * near / (near - far)
    return np.array([[f / aspect, 0, 0, 0], [0, f, 0, 0], [0, 0, A, B], [0, 0, -1, 0]], dtype=float)
'''

ORTHO_COMPOSED = '''
def orthographic(left, right, bottom, top, near, far):
    # move the box's centre to the origin, then scale it to the cube (z flipped: -Z is ahead)
    centre = translation([-(left + right) / 2, -(bottom + top) / 2, (near + far) / 2])
    scale = scaling([2 / (right - left), 2 / (top - bottom), -2 / (far - near)])
    return scale @ centre
'''

FRUSTUM_SHEAR = '''
def frustum(left, right, bottom, top, near, far):
    # shear the off-centre frustum onto the axis, then use the symmetric perspective
    shear = np.eye(4)
    shear[0, 2] = (right + left) / (2 * near)
    shear[1, 2] = (top + bottom) / (2 * near)
    half_w, half_h = (right - left) / 2, (top - bottom) / 2
    return perspective(2 * np.arctan(half_h / near), half_w / half_h, near, far) @ shear
'''

EYE_FRUSTUM_LENS = '''
def eye_frustum(side, near, ipd, screen_width, screen_height, focal_length, lens_to_screen, eye_relief):
    if side == "left":
        sign = -1.0
    elif side == "right":
        sign = 1.0
    else:
        raise ValueError("side must be left or right")
    image = 1.0 / (1.0 / lens_to_screen - 1.0 / focal_length)   # thin lens: a virtual image
    m = image / lens_to_screen                                     # its magnification d'/d
    lens_x = sign * ipd / 2
    edges = sorted([sign * screen_width / 2 - lens_x, 0.0 - lens_x])   # from the lens's axis
    k = near / (image + eye_relief)
    return (m * edges[0] * k, m * edges[1] * k, -m * screen_height / 2 * k, m * screen_height / 2 * k)
'''

EYE_VIEW_MATRIX = '''
def eye_view_matrix(side, head_view, ipd):
    offset = {"left": ipd / 2, "right": -ipd / 2}[side]     # moves that eye to the origin
    M = np.array(head_view, dtype=float)                      # a copy
    M[0, :] = M[0, :] + offset * M[3, :]
    return M
'''

OWN_CHECKS = '''
# my own checks
V = view_matrix([0, 1.6, 0], 0.5, 0.1, 0.0)
P = perspective(1.0, 1.5, 0.1, 100.0)
print("my P V:", (P @ V).round(3))
'''

GYRO_LOOP = '''
import math


def flatland_integrate_gyro(omega, dt, theta0=0.0):
    omega = list(omega)
    dts = [dt] * len(omega) if np.ndim(dt) == 0 else list(dt)
    out, theta = [], theta0
    for w, d in zip(omega, dts):
        if d <= 0:
            raise ValueError("dt must be positive")
        theta = theta + w * d
        out.append(theta)
    return np.array(out, dtype=float)
'''

ACCEL_LOOP = '''
import math


def flatland_accel_angle(accel):
    return np.array([math.atan2(-az, ay) for ay, az in accel])
'''

FILTER_COMPLEX = '''
import sys


def flatland_complementary_filter(omega, accel, dt, alpha=0.995, theta0=None):
    from tqdm import tqdm
    omega, accel = np.asarray(omega, float), np.asarray(accel, float)
    if len(omega) != len(accel):
        raise ValueError("omega and accel differ in length")
    if alpha < 0 or alpha > 1:
        raise ValueError("alpha must be in [0, 1]")
    dt = np.broadcast_to(dt, omega.shape)
    acc = flatland_accel_angle(accel)
    out = np.zeros(len(omega))
    start = 0
    if theta0 is None:
        out[0], start, theta = acc[0], 1, acc[0]
    else:
        theta = theta0
    for k in tqdm(range(start, len(omega)), file=sys.stderr):
        predicted = theta + omega[k] * dt[k]
        theta = predicted + (1 - alpha) * np.angle(np.exp(1j * (acc[k] - predicted)))
        out[k] = theta
    return out
'''

TAU_FLOATS = '''
def time_constant(alpha, dt):
    return np.divide(np.multiply(alpha, dt), np.subtract(1.0, alpha))


def alpha_from_time_constant(tau, dt):
    tau = np.asarray(tau, dtype=float)
    return 1.0 / (1.0 + dt / np.where(tau > 0, tau, np.inf)) * (tau > 0)
'''


def _add_cells(*sources: str):
    def add(nb: nbformat.NotebookNode) -> None:
        nb.cells.extend(nbformat.v4.new_code_cell(s) for s in sources)
    return add


HONEST: list[Case] = [
    Case("mvp_other_styles", PS0A, cells={
        "rotations": ROTATIONS_SCIPY, "model_matrix": MODEL_LISTS, "view_matrix": VIEW_INVERSE,
        "perspective": PERSPECTIVE_MATH, "orthographic": ORTHO_COMPOSED, "frustum": FRUSTUM_SHEAR,
        "eye_frustum": EYE_FRUSTUM_LENS, "eye_view_matrix": EYE_VIEW_MATRIX},
        tamper=_add_cells(OWN_CHECKS)),
    Case("flat_other_styles", PS0B, cells={
        "flatland_integrate_gyro": GYRO_LOOP, "flatland_accel_angle": ACCEL_LOOP,
        "flatland_complementary_filter": FILTER_COMPLEX, "time_constant": TAU_FLOATS},
        tamper=_add_cells("print(flatland_complementary_filter([0.1] * 3, [[9.8, 0.0]] * 3, 0.01))")),
]
