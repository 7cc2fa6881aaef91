"""Skinning and blend shapes: time per frame against libigl, printed as ratios.

For meshes of 10k and 100k vertices with 2 and 30 bones and 4 influences per vertex:

* libigl's LBS, the peer: ``igl.lbs_matrix(V, W)`` once (it depends only on the rest pose
  and weights), then per frame the product ``M @ T`` with the stacked transposed bone
  matrices, as libigl's tutorial does;
* vrmath's like-for-like: a ``Skin(V, weights)`` built once, then ``skin.lbs(T)`` per
  frame, with sparse ``(indices, weights)`` (as a glTF mesh has them) and with the dense
  ``(V, B)`` weights libigl gets;
* vrmath ``linear_blend_skinning(V, weights, T)``, which checks and lays out the rest pose
  and weights again on every call (shown, not a target);
* vrmath ``skin.dqs(T)`` with the sparse weights,

and blend shapes on the ICT head (26,719 vertices, 10 targets) if the shared data is there
(else on the procedural face, said so in the output).  Every call is checked against
the peer or against the formula once before it is timed.

Targets (issues 4 and 12): LBS at least as fast as libigl everywhere; LBS at 100k
vertices within 1.5x of the **memory roofline**, the time of a numpy operation moving
the same bytes (``np.add`` of flat float64 arrays, a third of the bytes written, measured
in the same run); DQS, bound by arithmetic rather than memory, printed beside its
roofline and its operation count (:data:`DQS_FLOPS`), and at 100k vertices and 30 bones
faster than the 9 ms of the two-step version it replaced; blend shapes under 2 ms a frame.
vrmath's kernels split large meshes over the numba threads (both cores here); libigl's
product runs on one.

``--quick`` runs small sizes and few repeats (a smoke run that keeps this script working).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

# The peer's BLAS product runs on one core, or the two cores of this machine (shared with
# other work) would make its times a lottery; vrmath's kernels use numba's threads
# (NUMBA_NUM_THREADS), which these variables do not limit.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from vrmath.datasets import data_root  # noqa: E402
from vrmath.morphing import blend_shape_deltas, blend_shapes  # noqa: E402
from vrmath.skinning import Skin, dual_quaternion_skinning, linear_blend_skinning  # noqa: E402


#: Floating-point operations per vertex of DQS with 4 influences, as the kernel does them
#: (an FMA counts 2): per influence the hemisphere dot (7), the weighted sum of 8
#: numbers (16) and the weight total (1), so 96; then |real| and 1/|real| (9), scaling
#: 8 numbers (8), real . dual (7) and removing it (8), the translation 2 dual real*
#: (3 components of a product, 21, and 3 doublings), the rotation v + w t + u x t
#: (6 + 3 + 3 for t, 15 + 3 for the rest) and adding the translation (3): 185.
DQS_FLOPS = 96 + 9 + 8 + 7 + 8 + 24 + 30 + 3


def bytes_per_vertex(skin, n_bones):
    """Bytes a skinning pass must read and write per vertex: the rest position, the
    weights as the :class:`Skin` laid them out, and the skinned position."""
    if skin._PT is not None:                       # bone by bone: a (B, V) weight table
        return 24 + 8 * n_bones + 24
    return 24 + 16 * skin._idx.shape[1] + 24       # per vertex: K indices and K weights


def roofline(nbytes, repeat):
    """Best time in ms of ``np.add`` on flat float64 arrays moving ``nbytes`` in all."""
    m = max(1, int(nbytes) // 24)
    a, b = np.ones(m), np.ones(m)
    np.add(a, b)
    best = np.inf
    for _ in range(max(repeat, 5) * 4):
        t0 = time.perf_counter()
        np.add(a, b)
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def per_frame(fn, frames, repeat):
    """Best of ``repeat`` passes over the frames, in ms per frame (first call warms up)."""
    fn(frames[0])
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for f in frames:
            fn(f)
        best = min(best, (time.perf_counter() - t0) / len(frames))
    return 1e3 * best


def random_rig(nv, nb, k, rng):
    V = rng.normal(size=(nv, 3))
    kk = min(k, nb)
    idx = np.stack([rng.choice(nb, size=kk, replace=False) for _ in range(min(nv, 4096))])
    idx = idx[rng.integers(0, len(idx), nv)]
    w = rng.random((nv, kk)) + 0.05
    w /= w.sum(1, keepdims=True)
    if kk < k:  # pad to k influences with zero weights, as glTF files do
        idx = np.c_[idx, np.zeros((nv, k - kk), dtype=idx.dtype)]
        w = np.c_[w, np.zeros((nv, k - kk))]
    W = np.zeros((nv, nb))
    np.add.at(W, (np.arange(nv)[:, None], idx), w)
    return V, idx.astype(np.int64), w, W


def random_bones(nb, n_frames, rng):
    from scipy.spatial.transform import Rotation
    T = np.zeros((n_frames, nb, 4, 4))
    T[..., :3, :3] = Rotation.random(n_frames * nb, random_state=rng).as_matrix().reshape(
        n_frames, nb, 3, 3)
    T[..., :3, 3] = rng.normal(size=(n_frames, nb, 3))
    T[..., 3, 3] = 1.0
    return T


def bench_skinning(sizes, bones, repeat, n_frames):
    import igl

    rng = np.random.default_rng(0)
    rows = []
    for nv in sizes:
        for nb in bones:
            V, idx, w, W = random_rig(nv, nb, 4, rng)
            frames = random_bones(nb, n_frames, rng)
            M = igl.lbs_matrix(V, W)
            # libigl's T: for each bone the transposed 3x4 [R t], stacked (4 nb, 3)
            stacked = [np.ascontiguousarray(T[:, :3, :].transpose(0, 2, 1).reshape(-1, 3))
                       for T in frames]
            ref = M @ stacked[0]
            sparse, dense = Skin(V, (idx, w)), Skin(V, W)
            for got in (sparse.lbs(frames[0]), dense.lbs(frames[0]),
                        linear_blend_skinning(V, (idx, w), frames[0])):
                assert np.allclose(got, ref, atol=1e-9), "vrmath LBS and libigl disagree"
            dqs = sparse.dqs(frames[0])
            assert np.allclose(dqs, dual_quaternion_skinning(V, (idx, w), frames[0]), atol=1e-12)
            t_igl = per_frame(lambda i: M @ stacked[i], range(n_frames), repeat)
            t_sparse = per_frame(lambda i: sparse.lbs(frames[i]), range(n_frames), repeat)
            t_dense = per_frame(lambda i: dense.lbs(frames[i]), range(n_frames), repeat)
            t_call = per_frame(lambda i: linear_blend_skinning(V, (idx, w), frames[i]),
                               range(n_frames), repeat)
            t_dqs = per_frame(lambda i: sparse.dqs(frames[i]), range(n_frames), repeat)
            roof = roofline(nv * bytes_per_vertex(sparse, nb), repeat)
            rows.append((nv, nb, t_igl, t_sparse, t_dense, t_dqs, t_call, roof))
    from vrmath import _kernels
    print(f"ms per frame, 4 influences per vertex; load average {os.getloadavg()[0]:.2f} on "
          f"{os.cpu_count()} cores, vrmath's kernels parallel on large meshes: "
          f"{_kernels._parallel_ok()} (VRMATH_PARALLEL={os.environ.get('VRMATH_PARALLEL', 'auto')}).")
    print("libigl: M = lbs_matrix(V, W) once,")
    print("then M @ T per frame (one thread).  vrmath: skin = Skin(V, weights) once, then")
    print("skin.lbs(T) per frame, with sparse (indices, weights) and with the dense (V, B) weights")
    print("libigl gets; 'best' is the faster of the two.  'LBS call' is linear_blend_skinning(V,")
    print("weights, T), which checks and lays out V and the weights again on every call.  'roof'")
    print("is a numpy operation moving the bytes of the sparse skin (see bytes_per_vertex).")
    print(f"{'vertices':>9} {'bones':>5} | {'libigl LBS':>10} {'LBS sparse':>10} {'LBS dense':>10} "
          f"{'LBS call':>9} {'DQS':>8} {'roof':>7} | {'igl/best':>8} {'igl/sparse':>10} "
          f"{'igl/call':>8} {'roof/LBS':>8} {'roof/DQS':>8} {'DQS GFLOP/s':>11}")
    for nv, nb, a, b, c, d, e, r in rows:
        print(f"{nv:>9} {nb:>5} | {a:10.3f} {b:10.3f} {c:10.3f} {e:9.3f} {d:8.3f} {r:7.3f} | "
              f"{a / min(b, c):8.2f} {a / b:10.2f} {a / e:8.2f} {r / b:8.2f} {r / d:8.2f} "
              f"{nv * DQS_FLOPS / d * 1e-6:11.2f}")
    print(f"DQS: {DQS_FLOPS} floating-point operations per vertex (DQS_FLOPS)")
    return rows


def bench_blend_shapes(repeat, quick):
    root = data_root()
    face_dir = root / "face" if root is not None else None
    if face_dir is not None and face_dir.is_dir() and not quick:
        from vrmath.io import read_ict_face
        face = read_ict_face(face_dir)
        label = "ICT head"
    else:
        from vrmath.course import procedural_face
        face = procedural_face()
        label = "procedural face (ICT data not used)"
    N, P = face.neutral, face.targets
    K = len(P)
    rng = np.random.default_rng(1)
    W = rng.uniform(0, 1, size=(50, K))
    D = blend_shape_deltas(N, P)
    S = blend_shape_deltas(N, P, sparse=True, tol=0.0)
    naive = lambda w: N + np.einsum("k,kvi->vi", w, P - N)           # noqa: E731
    for form in (lambda w: blend_shapes(N, P, w), lambda w: blend_shapes(N, D, w, deltas=True),
                 lambda w: blend_shapes(N, S, w)):
        assert np.allclose(form(W[0]), naive(W[0]), atol=1e-9)
    t_naive = per_frame(lambda i: naive(W[i]), range(len(W)), repeat)
    t_abs = per_frame(lambda i: blend_shapes(N, P, W[i]), range(len(W)), repeat)
    t_del = per_frame(lambda i: blend_shapes(N, D, W[i], deltas=True), range(len(W)), repeat)
    t_sp = per_frame(lambda i: blend_shapes(N, S, W[i]), range(len(W)), repeat)
    t_batch = per_frame(lambda i: blend_shapes(N, D, W, deltas=True), [0], repeat) / len(W)
    print(f"\nblend shapes, {label}: {len(N)} vertices, {K} targets (ms per frame)")
    print(f"  numpy einsum on P - N (peer)      {t_naive:8.3f}")
    print(f"  vrmath, absolute targets          {t_abs:8.3f}   ratio {t_naive / t_abs:6.2f}")
    print(f"  vrmath, dense deltas              {t_del:8.3f}   ratio {t_naive / t_del:6.2f}")
    print(f"  vrmath, sparse deltas             {t_sp:8.3f}   ratio {t_naive / t_sp:6.2f}")
    print(f"  vrmath, 50 frames in one call     {t_batch:8.3f}   ratio {t_naive / t_batch:6.2f}")
    return min(t_abs, t_del, t_sp)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, few repeats")
    args = ap.parse_args(argv)
    if args.quick:
        rows = bench_skinning([2000], [2, 30], repeat=1, n_frames=3)
        t_bs = bench_blend_shapes(repeat=1, quick=True)
        print("\n(quick run: the targets are checked only in a full run)")
        return 0
    rows = bench_skinning([10_000, 100_000], [2, 30], repeat=5, n_frames=10)
    t_bs = bench_blend_shapes(repeat=5, quick=False)
    lbs_ok = all(min(b, c) <= a for _, _, a, b, c, _, _, _ in rows)
    roof_ok = all(r / b >= 1 / 1.5 for nv, _, _, b, _, _, _, r in rows if nv == 100_000)
    big = [row for row in rows if row[0] == 100_000 and row[1] == 30][0]
    dqs, roof_dqs = big[5], big[7]
    print("\ntargets:")
    print(f"  LBS (Skin) at least as fast as libigl everywhere:   {'yes' if lbs_ok else 'NO'}")
    print(f"  LBS sparse at 100k within 1.5x of the roofline:     {'yes' if roof_ok else 'NO'} "
          f"(roof/LBS {', '.join(f'{r[7] / r[3]:.2f}' for r in rows if r[0] == 100_000)})")
    print(f"  DQS 100k vertices / 30 bones < 9 ms (was 9 ms):     {dqs:.2f} ms "
          f"{'yes' if dqs < 9 else 'NO'}; roofline {roof_dqs:.2f} ms, {DQS_FLOPS} flop/vertex")
    print(f"  blend shapes < 2 ms a frame:                        {t_bs:.3f} ms "
          f"{'yes' if t_bs < 2 else 'NO'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
