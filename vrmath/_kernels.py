"""The one kernel layer: scalar formulas ("device functions") and the loops built on them.

Every formula that a compiled loop needs is written here once, as a small function of
scalars (or tuples of scalars) that reads like the slide: the Hamilton product
:func:`qmul`, the rotation of a vector :func:`qrot`, the gyro step :func:`gyro_step`, the
accelerometer's tilt correction :func:`tilt_correction`, the point map of a unit dual
quaternion :func:`dq_point`, ...  They are marked with :func:`device`.  The loops
("kernels", marked with :func:`kernel`) here and in :mod:`vrmath.fusion`,
:mod:`vrmath.skinning` and :mod:`vrmath.dualquat` call them instead of writing the
formula out again.

Compilation is lazy: ``import vrmath`` does not import numba (it costs half a second).
The first call of a kernel compiles it with numba (cached on disk), and with it the
device functions it calls, inlined into the loop (``numba.njit(inline="always")``), so a
call costs nothing.  Without numba, or with ``NUMBA_DISABLE_JIT=1``, the very same code
runs as Python: slowly, but identically (the tests run both and compare).

Kernels whose rows are independent take ``parallel=True``: for large inputs they run
their rows in contiguous chunks on every core numba is allowed to use
(``NUMBA_NUM_THREADS``, ``numba.set_num_threads``; ``VRMATH_PARALLEL=0`` switches it off).
Each row is computed by the same code whichever chunk it lands in, so the result does
not depend on the number of threads.  numba picks its threading layer itself (tbb, omp,
or its own workqueue).  Where the cores are busy with other work a parallel call waits
for them, so by default a call goes parallel only while the load average leaves a core
free (:func:`_parallel_ok`); ``VRMATH_PARALLEL=0`` keeps every kernel on the calling
thread, ``VRMATH_PARALLEL=1`` always splits large calls.

Kernels cannot raise (nopython code), so they return a **status**: a bit set of the
codes below, OR-ed over rows and chunks; the caller turns it into a ``ValueError``
that names the argument (and usually re-runs the plain checks of
:mod:`vrmath._validate` to say which entry is wrong).  Checking costs no extra pass over
memory: each kernel tests the values it has in registers anyway.

Conventions: quaternions are rows ``[w, x, y, z]``, Hamilton product; a quaternion in a
device function is a 4-tuple, a vector a 3-tuple.
"""
from __future__ import annotations

import functools
import math
import os
import types
from typing import Any, Callable

import numpy as np

# --------------------------------------------------------------------------------------
# status codes: one vocabulary for every kernel (bit flags, so chunks can be OR-ed)
# --------------------------------------------------------------------------------------
OK = 0
NONFINITE = 1         #: a NaN or infinity in the input or the result
NOT_UNIT = 2          #: a quaternion that must be unit is not (within UNIT_TOL2)
ANTIPODAL = 4         #: slerp without shortest between q and -q
NEGATIVE_WEIGHT = 8   #: a skinning weight below zero
BAD_WEIGHT_SUM = 16   #: a vertex's weights do not sum to one
BAD_INDEX = 32        #: a bone index outside the bones
ZERO_BLEND = 64       #: a blended dual quaternion with zero real part

#: ``|n^2 - 1|`` accepted for ``|n - 1| <= 1e-6`` (vrmath._validate.UNIT_TOL)
UNIT_TOL2 = 2e-6

#: Elements of the first argument below which a parallel kernel stays on one thread:
#: waking the other threads costs tens of microseconds, and far more when the cores are
#: busy with other work, so only calls that take milliseconds are split.
PARALLEL_MIN_SIZE = 1 << 18

_JIT_DEVICES: dict[Callable[..., Any], Any] = {}  # device function -> its numba function

#: ``VRMATH_KERNEL_ARGS=canonical``: every kernel is called with its arrays C-contiguous,
#: writable and of dtype float64, int64 or bool (others are copied) and numpy scalars as
#: Python's, so one compiled signature per call site serves every caller.  The grading
#: sandbox sets it (and so does its cache warm-up): there the scalar building blocks a
#: graded exercise asks for are withheld, so kernels cannot compile, only load the
#: compiled code of the real ones from the warm cache (:mod:`vrmath.grading.sandbox`).
_CANONICAL = os.environ.get("VRMATH_KERNEL_ARGS") == "canonical"


def device(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Mark a scalar formula that kernels call: inlined into them when they compile.

    The function itself is returned unchanged, so it is also plain Python that tests and
    ``NUMBA_DISABLE_JIT=1`` runs call directly.  Device functions may live in any
    module and call each other.
    """
    fn._vrmath_device = True  # type: ignore[attr-defined]
    return fn


def prange(*args: int) -> range:
    """``range``; inside a compiled kernel ``numba.prange`` (chunks run in parallel)."""
    return range(*args)


def kernel(fn: Callable[..., Any] | None = None, *, contract: bool = False,
           parallel: bool = False) -> Any:
    """Compile ``fn`` with numba the first time it is called.

    ``@kernel(contract=True)`` lets the compiler fuse ``a * b + c`` into one fused
    multiply-add (one rounding instead of two, never reordered sums): for streaming loops
    where that is the speed.  ``@kernel(parallel=True)`` is for kernels that split their
    rows into ``prange`` chunks (see :func:`chunk`): calls whose first argument has at
    least :data:`PARALLEL_MIN_SIZE` elements run on every numba thread.
    """
    if fn is None:
        return functools.partial(kernel, contract=contract, parallel=parallel)
    compiled: dict[bool, Callable[..., Any]] = {}

    def variant(par: bool) -> Callable[..., Any]:
        """The compiled serial (``False``) or parallel (``True``) kernel."""
        f = compiled.get(par)
        if f is None:
            f = _compile(fn, contract, par and parallel)
            # only compiled code is kept: a process that turns the JIT off for a while (a
            # profiler, a test) compiles when it is back on instead of running Python for good
            if f is not fn:
                compiled[par] = f
        return f

    @functools.wraps(fn)
    def wrapper(*args: Any) -> Any:
        if _CANONICAL:
            args = _canonical(args)
        return variant(parallel and args[0].size >= PARALLEL_MIN_SIZE and _parallel_ok())(*args)

    wrapper.py_func = fn  # type: ignore[attr-defined]
    wrapper.variant = variant  # type: ignore[attr-defined]
    return wrapper


_CANONICAL_DTYPES = {"f": np.float64, "i": np.int64, "u": np.int64, "b": np.bool_}


def _canonical(args: tuple) -> tuple:
    """``args`` in the types of :data:`_CANONICAL` (a kernel's outputs, made by vrmath
    with ``np.empty``, are canonical already and pass through as they are)."""
    out = []
    for a in args:
        if isinstance(a, np.ndarray):
            dtype = _CANONICAL_DTYPES.get(a.dtype.kind, a.dtype)
            if not (a.dtype == dtype and a.flags.c_contiguous and a.flags.writeable):
                a = np.array(a, dtype=dtype, order="C")      # a copy: only inputs get here
        elif isinstance(a, np.generic):
            a = a.item()
        out.append(a)
    return tuple(out)


def _jit_off() -> bool:
    """Whether kernels run as Python: ``NUMBA_DISABLE_JIT=1`` now, or numba absent.

    numba copies the variable into ``numba.config`` at import and again whenever it
    compiles anything; a process that set it for a while (a profiler, a test) can be left
    with ``numba.config.DISABLE_JIT`` still on and ``njit`` returning plain functions.  The
    environment is the truth: numba's copy is brought back in line with it first."""
    if os.environ.get("NUMBA_DISABLE_JIT") == "1":
        return True
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a dependency
        return True
    if numba.config.DISABLE_JIT:
        numba.core.config.reload_config()
    return bool(numba.config.DISABLE_JIT)


def _parallel_ok() -> bool:
    """Whether a large call may use every thread: ``VRMATH_PARALLEL=1`` always, ``0``
    never, and by default (``auto``) while the load average leaves a core free.

    On shared cores (a class hub, a busy laptop) a parallel loop waits for threads that
    other work keeps off the CPU: measured here at a load of 8 on 2 cores, 20 ms instead
    of 0.6 ms for 1e5 products.  On free cores it is twice as fast.
    """
    mode = os.environ.get("VRMATH_PARALLEL", "auto")
    if mode == "0" or _jit_off():
        return False
    if mode == "1":
        return True
    try:
        return os.getloadavg()[0] < (os.cpu_count() or 1) - 0.5
    except (OSError, AttributeError):  # pragma: no cover - no load average here
        return True


def _jit_globals(module_globals: dict[str, Any]) -> dict[str, Any]:
    """A module's globals as a kernel sees them when it compiles: every device function
    an inlined numba function, and ``prange`` numba's."""
    import numba

    g = dict(module_globals)
    for name, value in module_globals.items():
        if value is prange:
            g[name] = numba.prange
        elif getattr(value, "_vrmath_device", False):
            g[name] = _jit_device(value)
    return g


def _jit_device(fn: Callable[..., Any]) -> Any:
    d = _JIT_DEVICES.get(fn)
    if d is None:
        import numba

        g: dict[str, Any] = {}  # filled after registering: devices may call each other
        d = _JIT_DEVICES[fn] = numba.njit(inline="always", error_model="numpy")(_rebind(fn, g))
        g.update(_jit_globals(fn.__globals__))
    return d


def _rebind(fn: Callable[..., Any], g: dict[str, Any], suffix: str = "") -> Any:
    f = types.FunctionType(fn.__code__, g, fn.__name__, fn.__defaults__, fn.__closure__)
    f.__qualname__ = fn.__qualname__ + suffix
    f.__module__ = fn.__module__
    f.__doc__ = fn.__doc__
    return f


def _compile(fn: Callable[..., Any], contract: bool = False,
             parallel: bool = False) -> Callable[..., Any]:
    if _jit_off():
        return fn
    if parallel:
        # idle OpenMP threads sleep instead of spinning: spinning takes the cores from
        # the work the waiting thread needs (read when numba starts its threads)
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    import numba

    g = _jit_globals(fn.__globals__)
    # the parallel variant is cached under its own name (numba's cache is per function)
    f = _rebind(fn, g, ".parallel" if parallel else "")
    flags: dict[str, Any] = {"fastmath": {"contract"}} if contract else {}
    disp = numba.njit(nogil=True, error_model="numpy", parallel=parallel, **flags)(f)
    if _cache_ok():
        _enable_cache(disp, fn)
    return disp


def _enable_cache(disp: Any, fn: Callable[..., Any]) -> None:
    """Cache on disk, stale whenever the kernel's file or this one changes (numba checks
    only the file of the kernel itself, but the inlined device functions live here)."""
    disp.enable_caching()
    try:
        disp._cache._cache_file._source_stamp = (_source_stamp(fn.__code__.co_filename),
                                                 _source_stamp(__file__))
    except AttributeError:  # pragma: no cover - numba's internals moved: do not cache
        from numba.core.caching import NullCache
        disp._cache = NullCache()


@functools.lru_cache(maxsize=None)
def _source_stamp(path: str) -> str:
    """A hash of the source file ``path``.

    A copy of this package whose functions were withheld (the grading sandbox's) names
    the original files' hashes in ``_kernels.stamp`` (JSON, ``{file name: hash}``): its
    kernels then load the compiled code of the real ones from the warm cache."""
    import hashlib  # here: it loads OpenSSL, too slow for import vrmath
    import json

    here = os.path.dirname(os.path.abspath(__file__))
    if os.path.dirname(os.path.abspath(path)) == here:
        try:
            with open(os.path.join(here, "_kernels.stamp")) as f:
                return json.load(f)[os.path.basename(path)]
        except (OSError, ValueError, KeyError):
            pass
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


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
# device functions: each formula once
# --------------------------------------------------------------------------------------
@device
def row4(a, i):
    """Row ``i`` of an ``(n, 4)`` array as a 4-tuple."""
    return a[i, 0], a[i, 1], a[i, 2], a[i, 3]


@device
def row3(a, i):
    """Row ``i`` of an ``(n, 3)`` array as a 3-tuple."""
    return a[i, 0], a[i, 1], a[i, 2]


@device
def put4(out, i, q):
    out[i, 0], out[i, 1], out[i, 2], out[i, 3] = q[0], q[1], q[2], q[3]


@device
def put3(out, i, v):
    out[i, 0], out[i, 1], out[i, 2] = v[0], v[1], v[2]


@device
def dot4(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]


@device
def conj(q):
    """``q* = [w, -x, -y, -z]``."""
    return q[0], -q[1], -q[2], -q[3]


@device
def qmul(a, b):
    """Hamilton product ``a b`` of two quaternions ``[w, x, y, z]``."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


@device
def qrot(q, v, inv_n2):
    """``q v q^-1`` for a quaternion ``q`` with ``1 / |q|^2 = inv_n2`` (1.0 for unit ``q``).

    ``v' = v + (w t + u x t) / |q|^2`` with ``t = 2 u x v``: the sandwich product written
    out (15 multiplications instead of 28), exact for a ``q`` within rounding of unit.
    """
    w, ux, uy, uz = q
    vx, vy, vz = v
    tx = 2.0 * (uy * vz - uz * vy)
    ty = 2.0 * (uz * vx - ux * vz)
    tz = 2.0 * (ux * vy - uy * vx)
    return (vx + (w * tx + uy * tz - uz * ty) * inv_n2,
            vy + (w * ty + uz * tx - ux * tz) * inv_n2,
            vz + (w * tz + ux * ty - uy * tx) * inv_n2)


@device
def normalize4(q):
    """``q / |q|``."""
    inv = 1.0 / math.sqrt(dot4(q, q))
    return q[0] * inv, q[1] * inv, q[2] * inv, q[3] * inv


@device
def unit_status(n2):
    """Status of a quaternion whose squared norm is ``n2`` where a rotation is needed."""
    if abs(n2 - 1.0) <= UNIT_TOL2:
        return OK
    return NOT_UNIT if n2 == n2 else NONFINITE  # NaN fails the test above too


@device
def finite_probe(v):
    """0.0 if every entry of the tuple ``v`` is finite, NaN otherwise (``x - x``): summed
    over rows, a few adds per row say whether any result was NaN or infinite.  Each
    entry on its own, so that large finite results (1e308 + 1e308) do not count."""
    s = 0.0
    for x in v:
        s += x - x
    return s


@device
def probe_status(acc):
    return OK if acc == 0.0 else NONFINITE


@device
def chunk(c, n_chunks, n):
    """Rows ``[start, stop)`` of chunk ``c`` of ``n_chunks`` over ``n`` rows."""
    return c * n // n_chunks, (c + 1) * n // n_chunks


@device
def chunks(n):
    """How many chunks to split ``n`` rows into: up to 64 of at least 4096 rows.

    A fixed number, not one per thread: numba hands each thread a contiguous run of
    chunks, and a kernel that asked for the thread count could not be cached.
    """
    return max(1, min(64, n // 4096))


@device
def merge(status):
    s = 0
    for i in range(status.shape[0]):
        s |= status[i]
    return s


@device
def axis_quat(half, axis):
    """``[cos(h), sin(h) e_axis]``: the rotation by ``2 h`` about coordinate axis 0, 1 or 2."""
    s = math.sin(half)
    return (math.cos(half), s if axis == 0 else 0.0, s if axis == 1 else 0.0,
            s if axis == 2 else 0.0)


@device
def gyro_step(w, h):
    """The step rotation ``q(|w| h, w / |w|) = [cos(|w| h / 2), sin(|w| h / 2) w / |w|]``
    of a body rate ``w`` held for ``h`` seconds (``sin(x) / |w| -> h / 2`` at rest)."""
    wx, wy, wz = w
    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
    s = math.sin(0.5 * wn * h) / wn if wn > 1e-12 else 0.5 * h
    return math.cos(0.5 * wn * h), s * wx, s * wy, s * wz


@device
def tilt_correction(a_world, gain):
    """The turn that lays the fraction ``gain`` of the way from ``a_world`` onto world up.

    Axis ``n = a_w x up = (-a_wz, 0, a_wx)`` (horizontal: the heading is never touched),
    angle ``phi`` between ``a_w`` and up; a positive turn about ``n`` takes ``a_w``
    towards up.  Returns the quaternion ``q(gain phi, n)`` and the full error as a
    rotation vector ``phi n / |n|`` (zero when ``a_w`` is already up).
    """
    ax, ay, az = a_world
    nx, nz = -az, ax
    nn = math.sqrt(nx * nx + nz * nz)
    phi = math.atan2(nn, ay)
    half = 0.5 * gain * phi
    if nn > 0.0:
        sn = math.sin(half) / nn
        q = (math.cos(half), sn * nx, 0.0, sn * nz)
        err = (phi * nx / nn, 0.0, phi * nz / nn)
    else:  # a_w exactly along +up (no error) or -up (any horizontal axis will do)
        q = (math.cos(half), math.sin(half), 0.0, 0.0)
        err = (0.0, 0.0, 0.0)
    return q, err


@device
def low_pass(y, x, k):
    """One first-order low-pass step ``y + k (x - y)`` of a 3-vector."""
    return y[0] + k * (x[0] - y[0]), y[1] + k * (x[1] - y[1]), y[2] + k * (x[2] - y[2])


@device
def slerp_weights(theta, t):
    """``sin((1 - t) theta) / sin(theta)`` and ``sin(t theta) / sin(theta)``.

    Below ``theta = 1e-4`` their Taylor series (error below 1e-17), so ``q0 ~ q1``
    needs no special case.
    """
    if theta < 1e-4:
        t2 = theta * theta / 6.0
        return ((1.0 - t) * (1.0 - ((1.0 - t) ** 2 - 1.0) * t2),
                t * (1.0 - (t * t - 1.0) * t2))
    st = math.sin(theta)
    return math.sin((1.0 - t) * theta) / st, math.sin(t * theta) / st


@device
def dq_point(real, dual, p):
    """Apply the unit dual quaternion ``(real, dual)`` to a point: ``real p real* + t``
    with ``(0, t) = 2 dual real*``."""
    t = qmul(dual, conj(real))
    r = qrot(real, p, 1.0)
    return r[0] + 2.0 * t[1], r[1] + 2.0 * t[2], r[2] + 2.0 * t[3]


@device
def affine_rows(T, b):
    """The top three rows of the 4x4 matrix ``T[b]`` as a 12-tuple (row-major)."""
    return (T[b, 0, 0], T[b, 0, 1], T[b, 0, 2], T[b, 0, 3],
            T[b, 1, 0], T[b, 1, 1], T[b, 1, 2], T[b, 1, 3],
            T[b, 2, 0], T[b, 2, 1], T[b, 2, 2], T[b, 2, 3])


@device
def affine_point(M, x, y, z):
    """``[R t] [x, y, z, 1]`` for the 12-tuple ``M`` of :func:`affine_rows`."""
    return (M[0] * x + M[1] * y + M[2] * z + M[3],
            M[4] * x + M[5] * y + M[6] * z + M[7],
            M[8] * x + M[9] * y + M[10] * z + M[11])


@device
def cofactor_apply(m, n):
    """``det(A) A^-T n`` for the 3x3 ``A`` given by its rows in the 12-tuple ``m`` (the
    cofactor matrix: how normals transform, right even under non-uniform scale)."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = m[0], m[1], m[2], m[4], m[5], m[6], \
        m[8], m[9], m[10]
    nx, ny, nz = n
    return ((m11 * m22 - m12 * m21) * nx + (m12 * m20 - m10 * m22) * ny
            + (m10 * m21 - m11 * m20) * nz,
            (m21 * m02 - m22 * m01) * nx + (m22 * m00 - m20 * m02) * ny
            + (m20 * m01 - m21 * m00) * nz,
            (m01 * m12 - m02 * m11) * nx + (m02 * m10 - m00 * m12) * ny
            + (m00 * m11 - m01 * m10) * nz)


@device
def unit3(v):
    """``v / |v|``, and the zero vector for ``v = 0``."""
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n == 0.0:
        return 0.0, 0.0, 0.0
    return v[0] / n, v[1] / n, v[2] / n


# --------------------------------------------------------------------------------------
# products and rotations
# --------------------------------------------------------------------------------------
@kernel(parallel=True)
def multiply(q, p, out):
    """Hamilton product of rows ``q[i] p[i]``."""
    n = q.shape[0]
    nc = chunks(n)
    status = np.zeros(nc, np.int64)
    for c in prange(nc):
        start, stop = chunk(c, nc, n)
        acc = 0.0
        for i in range(start, stop):
            r = qmul(row4(q, i), row4(p, i))
            put4(out, i, r)
            acc += finite_probe(r)
        status[c] = probe_status(acc)
    return merge(status)


@kernel(parallel=True)
def rotate(q, v, out):
    """Rotate rows ``v[i]`` by (nearly) unit ``q[i]``: ``q v q^-1``."""
    n = q.shape[0]
    nc = chunks(n)
    status = np.zeros(nc, np.int64)
    for c in prange(nc):
        start, stop = chunk(c, nc, n)
        acc = 0.0
        for i in range(start, stop):
            qi = row4(q, i)
            n2 = dot4(qi, qi)
            s = unit_status(n2)
            if s != OK:
                status[c] = s
                break
            r = qrot(qi, row3(v, i), 1.0 / n2)
            put3(out, i, r)
            acc += finite_probe(r)
        status[c] |= probe_status(acc)
    return merge(status)


@kernel(parallel=True)
def to_matrix(q, out):
    """Rotation matrices (rows of 3x3) of (nearly) unit quaternions."""
    n = q.shape[0]
    nc = chunks(n)
    status = np.zeros(nc, np.int64)
    for c in prange(nc):
        start, stop = chunk(c, nc, n)
        for i in range(start, stop):
            w, x, y, z = row4(q, i)
            n2 = w * w + x * x + y * y + z * z
            s = unit_status(n2)
            if s != OK:
                status[c] = s
                break
            s2 = 2.0 / n2
            xx, yy, zz = s2 * x * x, s2 * y * y, s2 * z * z
            xy, xz, yz = s2 * x * y, s2 * x * z, s2 * y * z
            wx, wy, wz = s2 * w * x, s2 * w * y, s2 * w * z
            out[i, 0, 0] = 1.0 - yy - zz
            out[i, 0, 1] = xy - wz
            out[i, 0, 2] = xz + wy
            out[i, 1, 0] = xy + wz
            out[i, 1, 1] = 1.0 - xx - zz
            out[i, 1, 2] = yz - wx
            out[i, 2, 0] = xz - wy
            out[i, 2, 1] = yz + wx
            out[i, 2, 2] = 1.0 - xx - yy
    return merge(status)


@kernel(parallel=True)
def from_matrix(R, out):
    """Unit quaternions (``w >= 0``) of rotation matrices, robust for every trace.

    Shepperd's choice of the largest of ``trace, R00, R11, R22`` picks the quaternion
    component that is certainly far from zero; the other three follow from sums and
    differences of off-diagonal entries (the column of Markley's K matrix), and the
    result is normalised, so rounding in ``R`` never produces a NaN.
    """
    n = R.shape[0]
    nc = chunks(n)
    status = np.zeros(nc, np.int64)
    for c in prange(nc):
        start, stop = chunk(c, nc, n)
        for i in range(start, stop):
            r00, r01, r02 = R[i, 0, 0], R[i, 0, 1], R[i, 0, 2]
            r10, r11, r12 = R[i, 1, 0], R[i, 1, 1], R[i, 1, 2]
            r20, r21, r22 = R[i, 2, 0], R[i, 2, 1], R[i, 2, 2]
            tr = r00 + r11 + r22
            if tr >= r00 and tr >= r11 and tr >= r22:
                q = (1.0 + tr, r21 - r12, r02 - r20, r10 - r01)
            elif r00 >= r11 and r00 >= r22:
                q = (r21 - r12, 1.0 + r00 - r11 - r22, r01 + r10, r02 + r20)
            elif r11 >= r22:
                q = (r02 - r20, r01 + r10, 1.0 - r00 + r11 - r22, r12 + r21)
            else:
                q = (r10 - r01, r02 + r20, r12 + r21, 1.0 - r00 - r11 + r22)
            n2 = dot4(q, q)
            if not n2 > 0.0:
                status[c] = NONFINITE
                break
            q = normalize4(q)
            if q[0] < 0.0:
                q = (-q[0], -q[1], -q[2], -q[3])
            put4(out, i, q)
    return merge(status)


@kernel(parallel=True)
def dq_transform(real, dual, p, out):
    """Points ``p[i]`` moved by the unit dual quaternions ``(real[i], dual[i])``."""
    n = p.shape[0]
    nc = chunks(n)
    for c in prange(nc):
        start, stop = chunk(c, nc, n)
        for i in range(start, stop):
            put3(out, i, dq_point(row4(real, i), row4(dual, i), row3(p, i)))
    return OK


# --------------------------------------------------------------------------------------
# interpolation
# --------------------------------------------------------------------------------------
@kernel(parallel=True)
def slerp(q0, q1, t, shortest, out):
    """Spherical linear interpolation of unit rows; ``t`` has one entry per row.

    ``theta = 2 atan2(|q1 - q0|, |q1 + q0|)`` is the angle between the two points on
    the 4-D unit sphere, accurate for tiny and for nearly opposite inputs alike.
    """
    n = q0.shape[0]
    nc = chunks(n)
    status = np.zeros(nc, np.int64)
    for c in prange(nc):
        start, stop = chunk(c, nc, n)
        for i in range(start, stop):
            a, b, tn = row4(q0, i), row4(q1, i), t[i]
            s = unit_status(dot4(a, a)) | unit_status(dot4(b, b))
            if tn != tn or abs(tn) == math.inf:
                s |= NONFINITE
            if s != OK:
                status[c] = s
                break
            if shortest and dot4(a, b) < 0.0:
                b = (-b[0], -b[1], -b[2], -b[3])
            d = (b[0] - a[0], b[1] - a[1], b[2] - a[2], b[3] - a[3])
            m = (b[0] + a[0], b[1] + a[1], b[2] + a[2], b[3] + a[3])
            theta = 2.0 * math.atan2(math.sqrt(dot4(d, d)), math.sqrt(dot4(m, m)))
            if math.pi - theta < 1e-7:
                status[c] = ANTIPODAL  # the long way between q and -q has no unique plane
                break
            c0, c1 = slerp_weights(theta, tn)
            put4(out, i, normalize4((c0 * a[0] + c1 * b[0], c0 * a[1] + c1 * b[1],
                                     c0 * a[2] + c1 * b[2], c0 * a[3] + c1 * b[3])))
    return merge(status)


# --------------------------------------------------------------------------------------
# Euler angles
# --------------------------------------------------------------------------------------
@kernel(parallel=True)
def euler_to_quat(angles, i, j, k, intrinsic, out):
    """Quaternions of Euler angles about axes ``i, j, k`` (0 = x, 1 = y, 2 = z).

    Intrinsic: ``q = q_i(a0) q_j(a1) q_k(a2)``; extrinsic: ``q = q_k(a2) q_j(a1) q_i(a0)``.
    """
    n = angles.shape[0]
    nc = chunks(n)
    status = np.zeros(nc, np.int64)
    for c in prange(nc):
        start, stop = chunk(c, nc, n)
        for r in range(start, stop):
            a0, a1, a2 = row3(angles, r)
            if a0 - a0 != 0.0 or a1 - a1 != 0.0 or a2 - a2 != 0.0:
                status[c] = NONFINITE
                break
            e0, e1, e2 = axis_quat(0.5 * a0, i), axis_quat(0.5 * a1, j), axis_quat(0.5 * a2, k)
            if intrinsic:
                put4(out, r, qmul(qmul(e0, e1), e2))
            else:
                put4(out, r, qmul(qmul(e2, e1), e0))
    return merge(status)


@kernel(parallel=True)
def quat_to_euler(q, i, j, k, intrinsic, lock_tol, out, locked):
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
    n = q.shape[0]
    nc = chunks(n)
    status = np.zeros(nc, np.int64)
    for c in prange(nc):
        start, stop = chunk(c, nc, n)
        for r in range(start, stop):
            w, v0, v1, v2 = row4(q, r)
            s = unit_status(w * w + v0 * v0 + v1 * v1 + v2 * v2)
            if s != OK:
                status[c] = s
                break
            vi = v0 if i == 0 else (v1 if i == 1 else v2)
            vj = v0 if j == 0 else (v1 if j == 1 else v2)
            vk = v0 if k == 0 else (v1 if k == 1 else v2)
            if proper:
                a, b, cc, d = w, vi, vj, vk * sign
            else:
                a, b, cc, d = w - vj, vi + vk * sign, vj + w, vk * sign - vi
            mid = 2.0 * math.atan2(math.hypot(cc, d), math.hypot(a, b))
            half_sum = math.atan2(b, a)
            half_diff = math.atan2(d, cc)
            # the ext. first angle is the one applied first; which one is "third as
            # written" depends on the reading direction
            if mid <= lock_tol:
                locked[r] = True
                combined = 2.0 * half_sum  # only ext_first + ext_third is determined
                if intrinsic:
                    ext_first, ext_third = 0.0, combined
                else:
                    ext_first, ext_third = combined, 0.0
            elif mid >= math.pi - lock_tol:
                locked[r] = True
                combined = 2.0 * half_diff  # only ext_third - ext_first is determined
                if intrinsic:
                    ext_first, ext_third = 0.0, combined
                else:
                    ext_first, ext_third = -combined, 0.0
            else:
                locked[r] = False
                ext_first = half_sum - half_diff
                ext_third = half_sum + half_diff
            if not proper:
                ext_third *= sign
                mid -= 0.5 * math.pi
            # wrap the outer angles to [-pi, pi] (sums of two angles in [-pi, pi])
            if ext_first > math.pi:
                ext_first -= 2.0 * math.pi
            elif ext_first < -math.pi:
                ext_first += 2.0 * math.pi
            if ext_third > math.pi:
                ext_third -= 2.0 * math.pi
            elif ext_third < -math.pi:
                ext_third += 2.0 * math.pi
            if intrinsic:
                put3(out, r, (ext_third, mid, ext_first))
            else:
                put3(out, r, (ext_first, mid, ext_third))
    return merge(status)
