"""Rotation core: vrmath against scipy, numpy-quaternion and the memory roofline, in one run.

Prints the best of several repeats for each operation on 1e6 elements and the ratios
peer / vrmath (above 1: vrmath is faster), and checks the targets of issue 12: faster
than scipy on every row and at least as fast as numpy-quaternion on every row; multiply
and rotate within 1.5x of the **memory roofline**.

The roofline of an operation is the time of a numpy operation that moves the same bytes
(``np.add`` of two flat float64 arrays into a new one, with a third of the bytes
written, like most rows here), measured in the same run: no loop over these arrays can
be much faster than reading and writing them once.  ``roof/vm`` is that time over
vrmath's (1 would be at the roofline).  vrmath's kernels split large inputs over the
numba threads (both cores here; ``NUMBA_NUM_THREADS=1`` for one); the peers use one.

    python benchmarks/bench_core.py            # 1,000,000 elements
    python benchmarks/bench_core.py --quick    # 10,000 elements, a smoke run
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from typing import Callable

import numpy as np

import vrmath as vm


def best_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up: numba compiles (or loads its cache) on first call
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * min(times)


def roofline_op(nbytes: int) -> Callable[[], object]:
    """``np.add(a, b)`` on flat float64 arrays moving ``nbytes`` in all: two thirds read,
    one third written into a new array, as an operation that allocates its result."""
    m = max(1, nbytes // 24)
    a, b = np.ones(m), np.ones(m)
    return lambda: np.add(a, b)


def interleaved_ms(fns: list[Callable[[], object]], repeats: int) -> list[float]:
    """Best time of each function in ms, the functions called in turn ``repeats`` times."""
    for f in fns:
        f()  # warm-up: numba compiles (or loads its cache) on first call
    best = [np.inf] * len(fns)
    for _ in range(repeats):
        for k, f in enumerate(fns):
            t0 = time.perf_counter()
            f()
            best[k] = min(best[k], time.perf_counter() - t0)
    return [1e3 * b for b in best]


def _threads() -> int:
    import numba
    return numba.get_num_threads()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="10,000 elements, 2 repeats")
    ap.add_argument("-n", type=int, default=None)
    args = ap.parse_args()
    n = args.n or (10_000 if args.quick else 1_000_000)
    repeats = 2 if args.quick else 7

    import quaternion as npq  # numpy-quaternion
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    q = vm.quat_normalize(rng.normal(size=(n, 4)))
    p = vm.quat_normalize(rng.normal(size=(n, 4)))
    v = rng.normal(size=(n, 3))
    t = rng.uniform(size=n)
    ang = rng.uniform(-np.pi, np.pi, size=(n, 3))
    ang[:, 1] *= 0.5

    rq, rp = Rotation.from_quat(q[:, [1, 2, 3, 0]]), Rotation.from_quat(p[:, [1, 2, 3, 0]])
    nq, np_ = npq.from_float_array(q), npq.from_float_array(p)
    nv = npq.from_vector_part(v)

    def npq_euler_zxy():
        h = 0.5 * ang
        z = np.zeros(n)
        qz = npq.from_float_array(np.stack([np.cos(h[:, 0]), z, z, np.sin(h[:, 0])], -1))
        qx = npq.from_float_array(np.stack([np.cos(h[:, 1]), np.sin(h[:, 1]), z, z], -1))
        qy = npq.from_float_array(np.stack([np.cos(h[:, 2]), z, np.sin(h[:, 2]), z], -1))
        return qz * qx * qy

    def scipy_slerp():
        rel = (rq.inv() * rp).as_rotvec()
        return rq * Rotation.from_rotvec(rel * t[:, None])

    rows = [
        # name, vrmath, scipy, numpy-quaternion, bytes read + written per element,
        # roofline target (roof/vm >= target) or None
        ("multiply", lambda: vm.quat_multiply(q, p), lambda: rq * rp, lambda: nq * np_,
         32 + 32 + 32, 1 / 1.5),
        ("rotate vectors", lambda: vm.quat_rotate(q, v), lambda: rq.apply(v),
         lambda: npq.as_vector_part(nq * nv * nq.conjugate()), 32 + 24 + 24, 1 / 1.5),
        ("slerp", lambda: vm.slerp(q, p, t), scipy_slerp,
         lambda: np.slerp_vectorized(nq, np_, t), 32 + 32 + 8 + 32, None),  # npq's ufunc
        ("Euler ZXY -> quat", lambda: vm.euler_to_quat(ang, "ZXY"),
         lambda: Rotation.from_euler("ZXY", ang), npq_euler_zxy, 24 + 32, None),
        ("quat -> matrix", lambda: vm.quat_to_matrix(q), lambda: rq.as_matrix(),
         lambda: npq.as_rotation_matrix(nq), 32 + 72, None),
    ]

    print(f"rotation core, {n:,} elements, best of {repeats} (ms); ratio = other / vrmath")
    from vrmath import _kernels
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; vrmath on "
          f"{_threads() if _kernels._parallel_ok() else 1} thread(s) (VRMATH_PARALLEL="
          f"{os.environ.get('VRMATH_PARALLEL', 'auto')}), the peers on one")
    head = (f"{'operation':<20}{'vrmath':>9}{'scipy':>9}{'npq':>9}{'roof':>8}"
            f"{'scipy/vm':>10}{'npq/vm':>8}{'roof/vm':>9}  targets")
    print(head)
    print("-" * len(head) + "-" * 30)
    ok = True
    for name, f_vm, f_sp, f_nq, nbytes, roof_target in rows:
        # vrmath, numpy-quaternion and the roofline timed in turn, so that a burst of other
        # work on the shared cores slows all three alike; scipy (slow) on its own
        t_vm, t_nq, t_roof = interleaved_ms([f_vm, f_nq, roofline_op(n * nbytes)], 3 * repeats)
        t_sp = best_ms(f_sp, max(2, repeats // 2))
        r_sp, r_nq, r_roof = t_sp / t_vm, t_nq / t_vm, t_roof / t_vm
        met = r_sp > 1.0 and r_nq >= 1.0 and (roof_target is None or r_roof >= roof_target)
        ok &= met
        want = "scipy/vm > 1, npq/vm >= 1" + (
            f", roof/vm >= {roof_target:.2f}" if roof_target else "")
        print(f"{name:<20}{t_vm:9.2f}{t_sp:9.2f}{t_nq:9.2f}{t_roof:8.2f}{r_sp:10.1f}{r_nq:8.2f}"
              f"{r_roof:9.2f}  {want}: {'met' if met else 'NOT MET'}")

    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import vrmath"], check=True)
    t_import = time.perf_counter() - t0
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    t_bare = time.perf_counter() - t0
    t_imp = t_import - t_bare
    ok &= t_imp < 0.5
    print(f"\nimport vrmath: {t_imp:.2f} s over a bare interpreter (target < 0.5 s): "
          f"{'met' if t_imp < 0.5 else 'NOT MET'}")
    if args.quick:
        print("(quick run: too small for the targets to mean anything)")
    else:
        print("all targets met" if ok else "some targets NOT met")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
