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

Targets (issues 4 and 12): LBS at least as fast as libigl everywhere libigl runs (its
dense ``(V, 4B)`` matrix is left out at 1e6 vertices: 1 GB with 30 bones); LBS on large
inputs within 1.5x of the **memory roofline**, the time of a numpy operation moving the
same bytes (``np.add`` of flat float64 arrays, a third of the bytes written, measured in
the same run).  "Large" means that the bytes do not fit in the last-level cache (more
than twice its size, :func:`last_level_cache`): at 100k vertices a sparse skin moves
6-11 MB, which this machine's 16 MB L3 holds, so ``np.add`` runs at cache speed there
while LBS, 4 gathers of 12 numbers and some 120 floating-point operations per vertex,
is bound by arithmetic; those rows are printed beside the 1e6 rows, not hidden.  Every
row prints both bounds: the memory roofline and the **arithmetic bound**, the time of
the kernel's floating-point operations (:func:`lbs_flops`, :data:`DQS_FLOPS`) at the
rate of numpy's in-cache matrix product on one core (:func:`peak_flops`, measured in
the same run).  DQS, bound by arithmetic rather than memory, printed beside both bounds
and its operation count, and at 100k vertices and 30 bones faster than the 9 ms of the
two-step version it replaced; blend shapes under 2 ms a frame.
vrmath's kernels split large meshes over the numba threads (both cores here, while the
load average leaves one free); libigl's product and both bounds run on one.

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


def lbs_flops(skin, n_bones):
    """Floating-point operations per vertex of ``skin.lbs`` as its kernel does them (an
    FMA counts 2).  Bone by bone (few bones): per bone ``[R t] p`` (9 FMA, 3 adds) and
    the weighted sum (3 FMA, 3 multiplies for the first bone).  Vertex by vertex: per
    influence the blend of 12 matrix entries (12 FMA) and the weight total (1 add), then
    the blended matrix applied once (9 FMA, 3 adds)."""
    if skin._PT is not None:
        return 27 * n_bones - 3
    k = skin._idx.shape[1]
    return 25 * k + 21


def bytes_per_vertex(skin, n_bones, method="lbs"):
    """Bytes a skinning pass reads and writes per vertex: the rest position, the weights
    as the :class:`Skin` laid them out for ``method``, and the skinned position (the
    bones' matrices, a few kB, stay in cache)."""
    if method == "lbs" and skin._PT is not None:   # bone by bone: a (B, V) weight table
        return 24 + 8 * n_bones + 24
    k = skin._idx.shape[1]                         # per vertex: K indices and K weights
    return 24 + (skin._idx.itemsize + skin._w.itemsize) * k + 24


def last_level_cache():
    """Bytes of the largest CPU cache (Linux sysfs), or 32 MiB if it cannot be read."""
    import glob
    sizes = []
    for f in glob.glob("/sys/devices/system/cpu/cpu0/cache/index*/size"):
        txt = open(f).read().strip()
        mult = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30}.get(txt[-1:], 1)
        sizes.append(int(txt.rstrip("KMG")) * mult)
    return max(sizes, default=32 << 20)


def peak_flops(repeat):
    """Floating-point operations per second of numpy's matrix product of two 256 x 256
    float64 matrices (in cache; BLAS on one thread, see the top of this file)."""
    a = np.random.default_rng(2).random((256, 256))
    a @ a
    best = np.inf
    for _ in range(max(repeat, 5) * 4):
        t0 = time.perf_counter()
        a @ a
        best = min(best, time.perf_counter() - t0)
    return 2 * 256 ** 3 / best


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


def random_rig(nv, nb, k, rng, dense=True):
    V = rng.normal(size=(nv, 3))
    kk = min(k, nb)
    idx = np.stack([rng.choice(nb, size=kk, replace=False) for _ in range(min(nv, 4096))])
    idx = idx[rng.integers(0, len(idx), nv)]
    w = rng.random((nv, kk)) + 0.05
    w /= w.sum(1, keepdims=True)
    if kk < k:  # pad to k influences with zero weights, as glTF files do
        idx = np.c_[idx, np.zeros((nv, k - kk), dtype=idx.dtype)]
        w = np.c_[w, np.zeros((nv, k - kk))]
    W = None
    if dense:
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


#: libigl's dense (V, 4B) matrix and the dense (V, B) weights only up to this many vertices
#: (at 1e6 vertices and 30 bones the matrix alone takes 1 GB).
PEER_MAX_VERTICES = 200_000


def lbs_reference(V, idx, w, T, block=65536):
    """``sum_k w_k T_{idx_k} [p, 1]`` by einsum, in blocks of vertices (an oracle for the
    rows where libigl does not run)."""
    out = np.empty_like(V)
    for s in range(0, len(V), block):
        e = slice(s, s + block)
        ph = np.c_[V[e], np.ones(len(V[e]))]
        out[e] = np.einsum("vk,vkij,vj->vi", w[e], T[idx[e]][:, :, :3, :], ph)
    return out


def bench_skinning(sizes, bones, repeat, n_frames):
    import igl

    rng = np.random.default_rng(0)
    peak = peak_flops(repeat)
    llc = last_level_cache()
    rows = []
    for nv in sizes:
        for nb in bones:
            peer = nv <= PEER_MAX_VERTICES
            M = stacked = dense = None
            nf = n_frames if nv <= 100_000 else max(2, n_frames // 3)
            V, idx, w, W = random_rig(nv, nb, 4, rng, dense=peer)
            frames = random_bones(nb, nf, rng)
            sparse = Skin(V, (idx, w))
            if peer:
                M = igl.lbs_matrix(V, W)
                # libigl's T: for each bone the transposed 3x4 [R t], stacked (4 nb, 3)
                stacked = [np.ascontiguousarray(T[:, :3, :].transpose(0, 2, 1).reshape(-1, 3))
                           for T in frames]
                ref = M @ stacked[0]
                dense = Skin(V, W)
                assert np.allclose(dense.lbs(frames[0]), ref, atol=1e-9), "dense LBS is off"
            else:
                ref = lbs_reference(V, idx, w, frames[0])
            for got in (sparse.lbs(frames[0]), linear_blend_skinning(V, (idx, w), frames[0])):
                assert np.allclose(got, ref, atol=1e-9), "vrmath LBS and the reference disagree"
            dqs = sparse.dqs(frames[0])
            assert np.allclose(dqs, dual_quaternion_skinning(V, (idx, w), frames[0]), atol=1e-12)
            nbytes = nv * bytes_per_vertex(sparse, nb)
            nbytes_dqs = nv * bytes_per_vertex(sparse, nb, "dqs")
            # the bounds before and after vrmath's timings, the best of both (the harder
            # target), so that a burst of other work on the machine does not excuse vrmath
            roof = roofline(nbytes, repeat)
            roof_dqs = roofline(nbytes_dqs, repeat)
            ms = lambda fn: per_frame(fn, range(nf), repeat)  # noqa: E731
            r = dict(nv=nv, nb=nb, large=nbytes > 2 * llc, mb=nbytes / 1e6,
                     flops=lbs_flops(sparse, nb),
                     igl=ms(lambda i: M @ stacked[i]) if peer else None,
                     sparse=ms(lambda i: sparse.lbs(frames[i])),
                     dense=ms(lambda i: dense.lbs(frames[i])) if peer else None,
                     call=ms(lambda i: linear_blend_skinning(V, (idx, w), frames[i])),
                     dqs=ms(lambda i: sparse.dqs(frames[i])))
            r["roof"] = min(roof, roofline(nbytes, repeat))
            r["roof_dqs"] = min(roof_dqs, roofline(nbytes_dqs, repeat))
            r["arith"] = 1e3 * nv * r["flops"] / peak
            r["arith_dqs"] = 1e3 * nv * DQS_FLOPS / peak
            rows.append(r)
            M = stacked = dense = W = None  # at 1e6 vertices the next rig needs the memory
    from vrmath import _kernels
    print(f"ms per frame, 4 influences per vertex; load average {os.getloadavg()[0]:.2f} on "
          f"{os.cpu_count()} cores, vrmath's kernels parallel on large meshes: "
          f"{_kernels._parallel_ok()} (VRMATH_PARALLEL={os.environ.get('VRMATH_PARALLEL', 'auto')}).")
    print("libigl: M = lbs_matrix(V, W) once,")
    print("then M @ T per frame (one thread).  vrmath: skin = Skin(V, weights) once, then")
    print("skin.lbs(T) per frame, with sparse (indices, weights) and with the dense (V, B) weights")
    print("libigl gets; 'best' is the faster of the two.  'LBS call' is linear_blend_skinning(V,")
    print("weights, T), which checks and lays out V and the weights again on every call.")
    print(f"libigl and the dense weights only up to {PEER_MAX_VERTICES} vertices ('-').")
    def dash(x, f):
        return format(x, f) if x is not None else "-".rjust(int(f.split(".")[0]))
    print(f"{'vertices':>9} {'bones':>5} | {'libigl LBS':>10} {'LBS sparse':>10} {'LBS dense':>10} "
          f"{'LBS call':>9} {'DQS':>8} | {'igl/best':>8} {'igl/sparse':>10} {'igl/call':>8}")
    for r in rows:
        a, b, c, e = r["igl"], r["sparse"], r["dense"], r["call"]
        print(f"{r['nv']:>9} {r['nb']:>5} | {dash(a, '10.3f')} {b:10.3f} {dash(c, '10.3f')} "
              f"{e:9.3f} {r['dqs']:8.3f} | "
              f"{dash(a / min(b, c) if a else None, '8.2f')} {dash(a / b if a else None, '10.2f')} "
              f"{dash(a / e if a else None, '8.2f')}")
    print(f"\nbounds (one core each): 'roof' = np.add moving the bytes the kernel reads and "
          f"writes\n(bytes_per_vertex); 'arith' = the kernel's flops (lbs_flops, DQS_FLOPS) at "
          f"{peak * 1e-9:.1f} GFLOP/s,\nnumpy's in-cache 256x256 matrix product on one core "
          f"(peak_flops).  'in cache': the bytes fit in\ntwice the {llc >> 20} MiB last-level "
          f"cache, so the roofline runs at cache speed, not memory speed.")
    print(f"{'vertices':>9} {'bones':>5} {'MB':>6} {'in cache':>8} | {'LBS flop':>8} {'roof':>7} "
          f"{'arith':>7} {'LBS':>7} {'roof/LBS':>8} {'arith/LBS':>9} | {'DQS roof':>8} "
          f"{'arith':>7} {'DQS':>7} {'roof/DQS':>8} {'arith/DQS':>9} {'DQS GFLOP/s':>11}")
    for r in rows:
        print(f"{r['nv']:>9} {r['nb']:>5} {r['mb']:6.1f} {'no' if r['large'] else 'yes':>8} | "
              f"{r['flops']:8d} {r['roof']:7.3f} {r['arith']:7.3f} {r['sparse']:7.3f} "
              f"{r['roof'] / r['sparse']:8.2f} {r['arith'] / r['sparse']:9.2f} | "
              f"{r['roof_dqs']:8.3f} {r['arith_dqs']:7.3f} {r['dqs']:7.3f} "
              f"{r['roof_dqs'] / r['dqs']:8.2f} {r['arith_dqs'] / r['dqs']:9.2f} "
              f"{r['nv'] * DQS_FLOPS / r['dqs'] * 1e-6:11.2f}")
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
    rows = bench_skinning([10_000, 100_000, 1_000_000], [2, 30], repeat=5, n_frames=10)
    t_bs = bench_blend_shapes(repeat=5, quick=False)
    with_peer = [r for r in rows if r["igl"] is not None]
    lbs_ok = all(min(r["sparse"], r["dense"]) <= r["igl"] for r in with_peer)
    large = [r for r in rows if r["large"]]
    cached = [r for r in rows if r["nv"] == 100_000]
    roof_ok = bool(large) and all(r["roof"] / r["sparse"] >= 1 / 1.5 for r in large)
    big = [r for r in rows if r["nv"] == 100_000 and r["nb"] == 30][0]
    fmt = lambda rs, key, t: ", ".join(  # noqa: E731
        f"{r['nv'] // 1000}k x {r['nb']} bones {r[key] / r[t]:.2f}" for r in rs)
    print(f"\ntargets (load average now {os.getloadavg()[0]:.2f}):")
    print(f"  LBS (Skin) at least as fast as libigl where libigl runs: "
          f"{'yes' if lbs_ok else 'NO'}")
    print(f"  LBS sparse on large inputs (beyond the cache) within 1.5x of the memory roofline: "
          f"{'yes' if roof_ok else 'NO'} (roof/LBS {fmt(large, 'roof', 'sparse')})")
    print(f"    at 100k vertices, in cache (shown, not the target): roof/LBS "
          f"{fmt(cached, 'roof', 'sparse')}; arith/LBS {fmt(cached, 'arith', 'sparse')}")
    print(f"  DQS 100k vertices / 30 bones < 9 ms (was 9 ms):     {big['dqs']:.2f} ms "
          f"{'yes' if big['dqs'] < 9 else 'NO'}; roofline {big['roof_dqs']:.2f} ms, arithmetic "
          f"bound {big['arith_dqs']:.2f} ms, {DQS_FLOPS} flop/vertex")
    print(f"  blend shapes < 2 ms a frame:                        {t_bs:.3f} ms "
          f"{'yes' if t_bs < 2 else 'NO'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
