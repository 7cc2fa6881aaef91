"""Per-element loops for the hot quaternion operations.

Each kernel is plain Python over rows of C-contiguous float64 arrays and reads like the
formula on the slide.  On first use it is compiled with numba (cached on disk), which
makes it as fast as a C extension; without numba, or with ``NUMBA_DISABLE_JIT=1``, the
very same code runs as Python (slowly, but identically).  The public functions in
:mod:`vrmath.quaternion` and :mod:`vrmath.euler` validate and broadcast their inputs and
then call these kernels; nothing else should call them.

Conventions: quaternions are rows ``[w, x, y, z]``, Hamilton product.  Kernels that
cannot raise (numba nopython code) report problems through their return value, and the
caller turns that into a ``ValueError`` naming the argument.
"""
from __future__ import annotations

import functools
import math
import os
from typing import Any, Callable

import numpy as np

#: Return codes of the kernels.
OK, NONFINITE, NOT_UNIT_A, NOT_UNIT_B, ANTIPODAL = 0, 1, 2, 3, 4
_UNIT_TOL2 = 2e-6  # |n^2 - 1| for |n - 1| <= 1e-6


def kernel(fn: Callable[..., Any] | None = None, *, contract: bool = False) -> Any:
    """Compile ``fn`` with numba the first time it is called.

    Importing numba costs about half a second, so it is deferred until a kernel is
    first needed; ``import vrmath`` stays fast.  ``@kernel(contract=True)`` lets the
    compiler fuse ``a * b + c`` into one fused multiply-add (one rounding instead of
    two, never reordered sums): for streaming loops where that is the speed.
    """
    if fn is None:
        return functools.partial(kernel, contract=contract)
    compiled: list[Callable[..., Any]] = []

    @functools.wraps(fn)
    def wrapper(*args: Any) -> Any:
        if not compiled:
            compiled.append(_compile(fn, contract))
        return compiled[0](*args)

    wrapper.py_func = fn  # type: ignore[attr-defined]
    return wrapper


def _compile(fn: Callable[..., Any], contract: bool = False) -> Callable[..., Any]:
    if os.environ.get("NUMBA_DISABLE_JIT") == "1":
        return fn
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a dependency
        return fn
    flags = {"fastmath": {"contract"}} if contract else {}
    return numba.njit(cache=_cache_ok(), nogil=True, error_model="numpy", **flags)(fn)


@functools.lru_cache(maxsize=1)
def _cache_ok() -> bool:
    # numba caches next to the module or in NUMBA_CACHE_DIR; on a read-only install
    # without a cache dir it would warn on every import, so only cache when writable.
    d = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(os.path.dirname(__file__), "__pycache__")
    try:
        os.makedirs(d, exist_ok=True)
        return os.access(d, os.W_OK)
    except OSError:
        return False


# --------------------------------------------------------------------------------------
# products and rotations
# --------------------------------------------------------------------------------------
@kernel
def multiply(q: np.ndarray, p: np.ndarray, out: np.ndarray) -> int:
    """Hamilton product of rows ``q[n] p[n]``."""
    acc = 0.0
    for n in range(q.shape[0]):
        qw, qx, qy, qz = q[n, 0], q[n, 1], q[n, 2], q[n, 3]
        pw, px, py, pz = p[n, 0], p[n, 1], p[n, 2], p[n, 3]
        w = qw * pw - qx * px - qy * py - qz * pz
        x = qw * px + qx * pw + qy * pz - qz * py
        y = qw * py - qx * pz + qy * pw + qz * px
        z = qw * pz + qx * py - qy * px + qz * pw
        out[n, 0] = w
        out[n, 1] = x
        out[n, 2] = y
        out[n, 3] = z
        s = w + x + y + z
        acc += s - s  # stays 0 unless something was NaN or infinite
    return OK if acc == 0.0 else NONFINITE


@kernel
def rotate(q: np.ndarray, v: np.ndarray, out: np.ndarray) -> int:
    """Rotate rows ``v[n]`` by ``q[n]``: ``q v q*`` for (nearly) unit ``q``.

    Uses ``v' = v + (w t + u x t) / |q|^2`` with ``t = 2 u x v``, which is ``q v q^-1``
    written out, so a quaternion within rounding of unit length still rotates exactly.
    """
    acc = 0.0
    for n in range(q.shape[0]):
        w, ux, uy, uz = q[n, 0], q[n, 1], q[n, 2], q[n, 3]
        n2 = w * w + ux * ux + uy * uy + uz * uz
        if not (abs(n2 - 1.0) <= _UNIT_TOL2):  # written so that NaN fails too
            return NOT_UNIT_A if n2 == n2 else NONFINITE
        vx, vy, vz = v[n, 0], v[n, 1], v[n, 2]
        tx = 2.0 * (uy * vz - uz * vy)
        ty = 2.0 * (uz * vx - ux * vz)
        tz = 2.0 * (ux * vy - uy * vx)
        inv = 1.0 / n2
        x = vx + (w * tx + uy * tz - uz * ty) * inv
        y = vy + (w * ty + uz * tx - ux * tz) * inv
        z = vz + (w * tz + ux * ty - uy * tx) * inv
        out[n, 0] = x
        out[n, 1] = y
        out[n, 2] = z
        s = x + y + z
        acc += s - s
    return OK if acc == 0.0 else NONFINITE


@kernel
def to_matrix(q: np.ndarray, out: np.ndarray) -> int:
    """Rotation matrices (rows of 3x3) of (nearly) unit quaternions."""
    for n in range(q.shape[0]):
        w, x, y, z = q[n, 0], q[n, 1], q[n, 2], q[n, 3]
        n2 = w * w + x * x + y * y + z * z
        if not (abs(n2 - 1.0) <= _UNIT_TOL2):  # written so that NaN fails too
            return NOT_UNIT_A if n2 == n2 else NONFINITE
        s = 2.0 / n2
        xx, yy, zz = s * x * x, s * y * y, s * z * z
        xy, xz, yz = s * x * y, s * x * z, s * y * z
        wx, wy, wz = s * w * x, s * w * y, s * w * z
        out[n, 0, 0] = 1.0 - yy - zz
        out[n, 0, 1] = xy - wz
        out[n, 0, 2] = xz + wy
        out[n, 1, 0] = xy + wz
        out[n, 1, 1] = 1.0 - xx - zz
        out[n, 1, 2] = yz - wx
        out[n, 2, 0] = xz - wy
        out[n, 2, 1] = yz + wx
        out[n, 2, 2] = 1.0 - xx - yy
    return OK


@kernel
def from_matrix(R: np.ndarray, out: np.ndarray) -> int:
    """Unit quaternions (``w >= 0``) of rotation matrices, robust for every trace.

    Shepperd's choice of the largest of ``trace, R00, R11, R22`` picks the quaternion
    component that is certainly far from zero; the other three follow from sums and
    differences of off-diagonal entries (the column of Markley's K matrix), and the
    result is normalised, so rounding in ``R`` never produces a NaN.
    """
    for n in range(R.shape[0]):
        r00, r01, r02 = R[n, 0, 0], R[n, 0, 1], R[n, 0, 2]
        r10, r11, r12 = R[n, 1, 0], R[n, 1, 1], R[n, 1, 2]
        r20, r21, r22 = R[n, 2, 0], R[n, 2, 1], R[n, 2, 2]
        tr = r00 + r11 + r22
        if tr >= r00 and tr >= r11 and tr >= r22:
            w, x, y, z = 1.0 + tr, r21 - r12, r02 - r20, r10 - r01
        elif r00 >= r11 and r00 >= r22:
            w, x, y, z = r21 - r12, 1.0 + r00 - r11 - r22, r01 + r10, r02 + r20
        elif r11 >= r22:
            w, x, y, z = r02 - r20, r01 + r10, 1.0 - r00 + r11 - r22, r12 + r21
        else:
            w, x, y, z = r10 - r01, r02 + r20, r12 + r21, 1.0 - r00 - r11 + r22
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        if not norm > 0.0:
            return NONFINITE
        if w < 0.0:
            norm = -norm
        out[n, 0] = w / norm
        out[n, 1] = x / norm
        out[n, 2] = y / norm
        out[n, 3] = z / norm
    return OK


# --------------------------------------------------------------------------------------
# interpolation
# --------------------------------------------------------------------------------------
@kernel
def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray, shortest: bool,
          out: np.ndarray) -> int:
    """Spherical linear interpolation of unit rows; ``t`` has one entry per row.

    ``theta = 2 atan2(|q1 - q0|, |q1 + q0|)`` is the angle between the two points on
    the 4-D unit sphere, accurate for tiny and for nearly opposite inputs alike.
    """
    for n in range(q0.shape[0]):
        aw, ax, ay, az = q0[n, 0], q0[n, 1], q0[n, 2], q0[n, 3]
        bw, bx, by, bz = q1[n, 0], q1[n, 1], q1[n, 2], q1[n, 3]
        na = aw * aw + ax * ax + ay * ay + az * az
        nb = bw * bw + bx * bx + by * by + bz * bz
        tn = t[n]
        if not (abs(na - 1.0) <= _UNIT_TOL2):
            return NOT_UNIT_A if na == na else NONFINITE
        if not (abs(nb - 1.0) <= _UNIT_TOL2):
            return NOT_UNIT_B if nb == nb else NONFINITE
        if tn != tn or abs(tn) == math.inf:
            return NONFINITE
        if shortest and aw * bw + ax * bx + ay * by + az * bz < 0.0:
            bw, bx, by, bz = -bw, -bx, -by, -bz
        dw, dx, dy, dz = bw - aw, bx - ax, by - ay, bz - az
        sw, sx, sy, sz = bw + aw, bx + ax, by + ay, bz + az
        dn = math.sqrt(dw * dw + dx * dx + dy * dy + dz * dz)
        sn = math.sqrt(sw * sw + sx * sx + sy * sy + sz * sz)
        theta = 2.0 * math.atan2(dn, sn)
        if math.pi - theta < 1e-7:
            return ANTIPODAL  # the long way between q and -q has no unique plane
        # c = sin(a theta) / sin(theta); its Taylor series where sin(theta) vanishes
        # (error below 1e-17 for theta < 1e-4), so q0 ~ q1 needs no special case.
        if theta < 1e-4:
            t2 = theta * theta / 6.0
            c0 = (1.0 - tn) * (1.0 - ((1.0 - tn) ** 2 - 1.0) * t2)
            c1 = tn * (1.0 - (tn * tn - 1.0) * t2)
        else:
            st = math.sin(theta)
            c0 = math.sin((1.0 - tn) * theta) / st
            c1 = math.sin(tn * theta) / st
        w = c0 * aw + c1 * bw
        x = c0 * ax + c1 * bx
        y = c0 * ay + c1 * by
        z = c0 * az + c1 * bz
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        out[n, 0] = w / norm
        out[n, 1] = x / norm
        out[n, 2] = y / norm
        out[n, 3] = z / norm
    return OK


# --------------------------------------------------------------------------------------
# Euler angles
# --------------------------------------------------------------------------------------
@kernel
def euler_to_quat(angles: np.ndarray, i: int, j: int, k: int, intrinsic: bool,
                  out: np.ndarray) -> int:
    """Quaternions of Euler angles about axes ``i, j, k`` (0 = x, 1 = y, 2 = z).

    Intrinsic: ``q = q_i(a0) q_j(a1) q_k(a2)``; extrinsic: ``q = q_k(a2) q_j(a1) q_i(a0)``.
    """
    e = np.zeros((3, 4))
    for n in range(angles.shape[0]):
        a0, a1, a2 = angles[n, 0], angles[n, 1], angles[n, 2]
        if a0 - a0 != 0.0 or a1 - a1 != 0.0 or a2 - a2 != 0.0:
            return NONFINITE
        # three elementary rotations q(angle, axis) = [cos(a/2), sin(a/2) e_axis]
        e[:, :] = 0.0
        e[0, 0] = math.cos(0.5 * a0)
        e[0, 1 + i] = math.sin(0.5 * a0)
        e[1, 0] = math.cos(0.5 * a1)
        e[1, 1 + j] = math.sin(0.5 * a1)
        e[2, 0] = math.cos(0.5 * a2)
        e[2, 1 + k] = math.sin(0.5 * a2)
        if intrinsic:
            first, last = 0, 2
        else:
            first, last = 2, 0
        # r = e[first] e[1]
        qw, qx, qy, qz = e[first, 0], e[first, 1], e[first, 2], e[first, 3]
        pw, px, py, pz = e[1, 0], e[1, 1], e[1, 2], e[1, 3]
        rw = qw * pw - qx * px - qy * py - qz * pz
        rx = qw * px + qx * pw + qy * pz - qz * py
        ry = qw * py - qx * pz + qy * pw + qz * px
        rz = qw * pz + qx * py - qy * px + qz * pw
        # out = r e[last]
        pw, px, py, pz = e[last, 0], e[last, 1], e[last, 2], e[last, 3]
        out[n, 0] = rw * pw - rx * px - ry * py - rz * pz
        out[n, 1] = rw * px + rx * pw + ry * pz - rz * py
        out[n, 2] = rw * py - rx * pz + ry * pw + rz * px
        out[n, 3] = rw * pz + rx * py - ry * px + rz * pw
    return OK


@kernel
def quat_to_euler(q: np.ndarray, i: int, j: int, k: int, intrinsic: bool, lock_tol: float,
                  out: np.ndarray, locked: np.ndarray) -> int:
    """Euler angles of unit quaternions (Bernardes and Viollet, PLoS ONE 2022).

    The direct method for any of the 12 sequences: permute the quaternion so that the
    sequence looks like ``z x z`` (or its Tait-Bryan variant), read the middle angle off
    ``atan2`` of two norms and the outer angles off the half sum and half difference.
    It works on the extrinsic form; an intrinsic sequence is the extrinsic one read
    backwards.  At gimbal lock (middle angle within ``lock_tol`` of its singular value)
    the third angle of the sequence as written is set to zero and the first carries the
    whole rotation about the locked axis; ``locked[n]`` is set for those rows.
    """
    if intrinsic:  # read as extrinsic: axes and angles reversed
        i, k = k, i
    proper = i == k
    if proper:
        k = 3 - i - j
    sign = float((i - j) * (j - k) * (k - i) // 2)  # +1 for an even permutation of xyz
    for n in range(q.shape[0]):
        w, v0, v1, v2 = q[n, 0], q[n, 1], q[n, 2], q[n, 3]
        n2 = w * w + v0 * v0 + v1 * v1 + v2 * v2
        if not (abs(n2 - 1.0) <= _UNIT_TOL2):
            return NOT_UNIT_A if n2 == n2 else NONFINITE
        vi = v0 if i == 0 else (v1 if i == 1 else v2)
        vj = v0 if j == 0 else (v1 if j == 1 else v2)
        vk = v0 if k == 0 else (v1 if k == 1 else v2)
        if proper:
            a, b, c, d = w, vi, vj, vk * sign
        else:
            a, b, c, d = w - vj, vi + vk * sign, vj + w, vk * sign - vi
        mid = 2.0 * math.atan2(math.hypot(c, d), math.hypot(a, b))
        half_sum = math.atan2(b, a)
        half_diff = math.atan2(d, c)
        # the ext. first angle is the one applied first; which one is "third as written"
        # depends on the reading direction
        if mid <= lock_tol:
            locked[n] = True
            combined = 2.0 * half_sum  # only ext_first + ext_third is determined
            if intrinsic:
                ext_first, ext_third = 0.0, combined
            else:
                ext_first, ext_third = combined, 0.0
        elif mid >= math.pi - lock_tol:
            locked[n] = True
            combined = 2.0 * half_diff  # only ext_third - ext_first is determined
            if intrinsic:
                ext_first, ext_third = 0.0, combined
            else:
                ext_first, ext_third = -combined, 0.0
        else:
            locked[n] = False
            ext_first = half_sum - half_diff
            ext_third = half_sum + half_diff
        if not proper:
            ext_third *= sign
            mid -= 0.5 * math.pi
        # wrap the outer angles to [-pi, pi] (they are sums of two angles in [-pi, pi])
        if ext_first > math.pi:
            ext_first -= 2.0 * math.pi
        elif ext_first < -math.pi:
            ext_first += 2.0 * math.pi
        if ext_third > math.pi:
            ext_third -= 2.0 * math.pi
        elif ext_third < -math.pi:
            ext_third += 2.0 * math.pi
        if intrinsic:
            out[n, 0], out[n, 1], out[n, 2] = ext_third, mid, ext_first
        else:
            out[n, 0], out[n, 1], out[n, 2] = ext_first, mid, ext_third
    return OK
