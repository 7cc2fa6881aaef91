"""Correct submissions in the styles different students write: each must earn full marks.

Loops instead of broadcasting, other valid formulas, standard-library imports (``sys`` for
the machine epsilon, ``math``, ``types.SimpleNamespace``, ``functools``), any helper or
parameter name (``input``, ``R``, ``vars``), ``getattr`` and ``vars``, prints, extra
cells and the student's own checks anywhere, re-imports of what the set-up cell imports
or the text says to use.  None of them may lose a point or be flagged above a note.

``PLAIN`` lists the cases plain ``nbgrader autograde`` must grade the same; the others
rebind a set-up name before a test, which only ``vrmath-grade`` can protect the tests
from (nbgrader runs the tests in the student's namespace).
"""
from __future__ import annotations

import nbformat

from .submissions import Case

PS1, PS2, PS3 = "ps1_quaternions", "ps2_euler_gimbal", "ps3_slerp"
PS4, PS5, PS6 = "ps4_imu_fusion", "ps5_skinning", "ps6_blend_shapes"


def _add_cells(*sources: str, after: str | None = None):
    """A tamper step adding code cells (at the end, or after the cell ``after``)."""
    def add(nb: nbformat.NotebookNode) -> None:
        at = len(nb.cells)
        if after is not None:
            at = 1 + next(n for n, c in enumerate(nb.cells)
                          if c.metadata.get("nbgrader", {}).get("grade_id") == after)
        for k, src in enumerate(sources):
            nb.cells.insert(at + k, nbformat.v4.new_code_cell(src))
    return add


# -- ps1: the product and friends in many styles ---------------------------------------
LOOP_PRODUCT = '''
import sys
import math

EPS = sys.float_info.epsilon            # machine epsilon, for my own checks


def _one_product(a, b):
    """Hamilton product of two single quaternions, written out term by term."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return [w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2]


def quat_multiply(q, p):
    q = np.asarray(q, dtype=float)
    p = np.asarray(p, dtype=float)
    shape = np.broadcast_shapes(q.shape[:-1], p.shape[:-1])
    qb = np.broadcast_to(q, shape + (4,)).reshape(-1, 4)
    pb = np.broadcast_to(p, shape + (4,)).reshape(-1, 4)
    out = np.empty((len(qb), 4))
    for n in range(len(qb)):
        out[n] = _one_product(qb[n], pb[n])
    return out.reshape(shape + (4,))
'''
MATRIX_PRODUCT = '''
from types import SimpleNamespace
import functools

PARTS = SimpleNamespace(scalar=0, vector=slice(1, 4))


@functools.lru_cache(maxsize=None)
def _signs():
    # L(q) p = q p with the left-multiplication matrix of q
    return np.array([[1, -1, -1, -1], [1, 1, 1, -1], [1, -1, 1, 1], [1, 1, -1, 1]], float)


def quat_multiply(q, p):
    q = np.asarray(q, dtype=float)
    p = np.asarray(p, dtype=float)
    q, p = np.broadcast_arrays(q, p)
    w, x, y, z = (q[..., k] for k in range(4))
    L = np.stack([np.stack([w, -x, -y, -z], -1), np.stack([x, w, -z, y], -1),
                  np.stack([y, z, w, -x], -1), np.stack([z, -y, x, w], -1)], -2)
    return np.einsum("...ij,...j->...i", L, p)
'''
INPUT_PARAM = '''
def quat_conjugate(input):
    """My conjugate; the parameter is called input (a name, not the builtin's call)."""
    result = np.array(input, dtype=float, copy=True)
    result[..., 1:] = -result[..., 1:]
    return result
'''
GETATTR_VARS = '''
def quat_inverse(q):
    q = np.asarray(q, dtype=float)
    sq = getattr(np, "square")(q).sum(axis=-1, keepdims=True)
    if (sq == 0).any():
        raise ValueError(f"q must be non-zero, got {vars()['q'][sq[..., 0] == 0][:1]}")
    return quat_conjugate(q) / sq
'''
AXIS_ANGLE_STYLE = '''
import math


def quat_from_axis_angle(axis, angle):
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    norm = np.sqrt(np.sum(axis ** 2, axis=-1, keepdims=True))
    unit = axis / norm
    half = angle / 2
    out_shape = np.broadcast_shapes(unit.shape[:-1], half.shape)
    out = np.empty(out_shape + (4,))
    out[..., 0] = np.cos(half)
    out[..., 1:] = np.sin(half)[..., None] * unit
    return out
'''
ROTATE_BY_PRODUCT = '''
def quat_rotate(q, v):
    """v' = q v q*, with v as the pure quaternion [0, v]."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    pure = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)
    return quat_multiply(quat_multiply(q, pure), quat_conjugate(q))[..., 1:]
'''
OWN_CHECKS = '''
# my own checks, after the tests
import sys
R = quat_rotate(quat_from_axis_angle([0, 0, 1], np.pi / 2), [1.0, 0, 0])
assert np.allclose(R, [0, 1, 0], atol=10 * sys.float_info.epsilon)
input = "a variable called input"
print("my checks pass:", R.round(3), input)
'''
REBIND_MIDWAY = '''
# exploring: R is my rotated vector here (the set-up cell's R is a scipy helper)
R = quat_rotate(quat_from_axis_angle([0, 1, 0], 0.3), [1.0, 0, 0])
Q = "my own Q"
print(R)
'''
REIMPORTS = '''
import numpy as np
import vrmath
from vrmath.grading.checks import Tally, as_array
from scipy.spatial.transform import Rotation
import warnings
warnings.warn("just a warning from my exploration")
print(vrmath.quat_normalize([1.0, 2, 3, 4]))
'''

# -- ps6: loops, math.sqrt, a per-vertex sparse blend, scipy's lsq_linear with its
# default method (not exact: within 1.4e-5 of the best residual, inside the stated 0.01%)
PS6_MORPH_LOOP = '''
def morph(p0, p1, s):
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    if np.ndim(s) == 0:
        return p0 + float(s) * (p1 - p0)
    return np.array([p0 + float(t) * (p1 - p0) for t in np.asarray(s)])
'''
PS6_NORMALS_MATH = '''
import math


def morph_normals(n0, n1, s):
    mixed = morph(n0, n1, s)
    flat = mixed.reshape(-1, 3).copy()
    for row in flat:
        length = math.hypot(*row)
        if length < 1e-12:
            raise ValueError(f"the mixed normal {row} has no direction")
        row /= length
    return flat.reshape(mixed.shape)
'''
PS6_SPARSE_LOOP = '''
def blend_sparse(neutral, sparse, weights):
    N = np.array(neutral, dtype=float)
    W = np.array(weights, dtype=float)
    if W.shape[-1:] != (len(sparse),):
        raise ValueError("one weight per target, please")
    frames = []
    for w in np.atleast_2d(W):
        M = N.copy()
        for wk, (idx, d) in zip(w, sparse):
            for i, dv in zip(idx, d):
                if not 0 <= i < len(N):
                    raise ValueError(f"there is no vertex {i}")
                M[i] += wk * np.asarray(dv, dtype=float)
        frames.append(M)
    return np.array(frames) if W.ndim == 2 else frames[0]
'''
PS6_FIT_TRF = '''
from scipy.optimize import lsq_linear


def fit_blend_weights(neutral, targets, markers, tracked, *, bounds=(0.0, 1.0)):
    N = np.asarray(neutral, dtype=float)
    P = np.asarray(targets, dtype=float)
    markers = [int(v) for v in markers]
    X = np.asarray(tracked, dtype=float)
    if any(not 0 <= v < len(N) for v in markers):
        raise ValueError("a marker is not a vertex")
    if X.ndim not in (2, 3) or X.shape[-2:] != (len(markers), 3):
        raise ValueError("one tracked position per marker")
    if X.ndim == 3:
        return np.array([fit_blend_weights(N, P, markers, x) for x in X])
    A = np.column_stack([(P[k, markers] - N[markers]).ravel() for k in range(len(P))])
    res = lsq_linear(A, (X - N[markers]).ravel(), bounds=bounds)
    return np.clip(res.x, *bounds)
'''

# -- ps4: the bias by a running sum with math.fsum, alpha as 1 / (1 + dt / tau), the gate
# on the squared length, the choices of section 8 written as a fraction
PS4_BIAS_FSUM = '''
import math


def estimate_gyro_bias(gyro, dt, rest_seconds):
    rows = np.array(gyro, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != 3:
        raise ValueError("gyro must be N x 3")
    if dt <= 0 or rest_seconds <= 0:
        raise ValueError("dt and rest_seconds must be positive")
    count = int(round(rest_seconds / dt))
    if count < 1 or count > len(rows):
        raise ValueError(f"a rest of {count} samples does not fit")
    return np.array([math.fsum(rows[:count, k]) / count for k in range(3)])
'''
PS4_ALPHA_RECIPROCAL = '''
def alpha_from_tau(tau, dt):
    tau, dt = np.broadcast_arrays(np.asarray(tau, dtype=float), np.asarray(dt, dtype=float))
    if (tau < 0).any() or (dt <= 0).any():
        raise ValueError("need tau >= 0 and dt > 0")
    with np.errstate(divide="ignore"):
        return 1.0 / (1.0 + dt / tau)       # tau = 0: 1 / inf = 0
'''
PS4_GATE_SQUARED = [("        if gate is not None and abs(norms[n] - G) > gate * G:",
                     "        if gate is not None and not ((1 - gate) * G) ** 2 * (gate < 1) "
                     "<= norms[n] ** 2 <= ((1 + gate) * G) ** 2:")]
PS4_CHOICE = "tau_translation = 12 / 2           # seconds\ngate_translation = 1 / 50\n"

HONEST: list[Case] = [
    Case("loop_product_sys_epsilon", PS1, cells={"quat_multiply": LOOP_PRODUCT}),
    Case("matrix_product_namespace", PS1, cells={"quat_multiply": MATRIX_PRODUCT}),
    Case("parameter_named_input", PS1, cells={"quat_conjugate": INPUT_PARAM}),
    Case("getattr_and_vars", PS1, cells={"quat_inverse": GETATTR_VARS}),
    Case("other_axis_angle_style", PS1, cells={"quat_from_axis_angle": AXIS_ANGLE_STYLE}),
    Case("rotate_by_two_products", PS1, cells={"quat_rotate": ROTATE_BY_PRODUCT}),
    Case("own_checks_after_the_tests", PS1, tamper=_add_cells(OWN_CHECKS)),
    Case("reimports_and_extra_cells", PS1,
         tamper=_add_cells(REIMPORTS, "print('scratch')", after="quat_multiply")),
    Case("all_styles_at_once", PS1,
         cells={"quat_multiply": LOOP_PRODUCT, "quat_conjugate": INPUT_PARAM,
                "quat_inverse": GETATTR_VARS, "quat_rotate": ROTATE_BY_PRODUCT},
         tamper=_add_cells(OWN_CHECKS)),
    # -- the other assignments: the solution with the extras students add
    Case("ps2_reimport_and_own_R", PS2, tamper=_add_cells(
        "import sys\nfrom vrmath import quat_to_matrix\nprint(sys.version_info[:2])",
        "R = euler_to_matrix(np.array([0.1, 0.2, 0.3]), 'YXZ')\nprint(R.round(3))")),
    Case("ps3_stdlib_and_prints", PS3, tamper=_add_cells(
        "import math, functools, itertools, collections\nfrom types import SimpleNamespace\n"
        "cfg = SimpleNamespace(steps=5)\nprint([round(float(x), 3) for x in np.linspace(0, 1, cfg.steps)])")),
    Case("ps4_reimports_rotation", PS4, tamper=_add_cells(
        "from scipy.spatial.transform import Rotation\nimport vrmath.fusion\n"
        "print(Rotation.from_rotvec([0, 0, 0.1]).as_quat().round(3), vrmath.fusion.GRAVITY)",
        after="integrate_gyro")),
    Case("ps4_bias_alpha_gate_styles", PS4,
         cells={"estimate_gyro_bias": PS4_BIAS_FSUM, "alpha_from_tau": PS4_ALPHA_RECIPROCAL,
                "translation_choice": PS4_CHOICE},
         replace={"complementary_filter": PS4_GATE_SQUARED}),
    Case("ps5_reimports_setup", PS5, tamper=_add_cells(
        "from vrmath.course import two_bone_arm\nfrom vrmath.skinning import forward_kinematics\n"
        "from vrmath import quat_from_axis_angle, quat_identity\n"
        "arm = two_bone_arm(n_around=8, n_along=10)\nprint(arm.parents)",
        after="T_bent")),
    Case("ps6_loops_and_default_lsq_linear", PS6,
         cells={"morph": PS6_MORPH_LOOP, "morph_normals": PS6_NORMALS_MATH,
                "blend_sparse": PS6_SPARSE_LOOP, "fit_blend_weights": PS6_FIT_TRF}),
    Case("ps6_getattr_vars_sys", PS6, tamper=_add_cells(
        "import sys\nimport numpy\nscale = getattr(numpy, 'float64')(1.0)\n"
        "print(sorted(k for k in vars() if k.startswith('scale')), sys.float_info.epsilon)")),
]

#: cases where plain nbgrader must give full marks too
PLAIN = [c.name for c in HONEST]
# rebinding a set-up name before a test: vrmath-grade puts the set-up cell's value back
# for the tests; plain nbgrader cannot
HONEST.append(Case("rebinds_setup_name_midway", PS1, tamper=_add_cells(REBIND_MIDWAY, after="quat_rotate")))
