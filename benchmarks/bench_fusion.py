"""IMU fusion on real recordings: vrmath's filters against vqf, imufusion and ahrs, one run.

For each BROAD trial (6-axis: gyro and accelerometer, no magnetometer) prints the
inclination RMSE in degrees over the movement phase and the samples per second of

* vrmath ``complementary_filter`` (the lecture's filter, default ``alpha``),
* vrmath ``robust_complementary_filter`` (default parameters, the same for every trial),
* ``vqf`` VQF 6D (``VQF.updateBatch``, C++),
* ``imufusion`` (x-io's Fusion AHRS, one call per sample, default settings),
* ``ahrs`` Madgwick (default gain),

each with its speed as a ratio against vqf measured in the same run, and then checks the
targets of issues 3 and 12: the robust filter beats Madgwick and imufusion on every trial,
stays under 2 degrees and within 1.25x of VQF 6D **without tuning on the trial**: a
leave-one-trial-out run (:func:`leave_one_trial_out`) chooses the filter's two time
constants from :data:`GRID` on the other trials and scores them on the one left out.
The same rule on all the trials gives :data:`vrmath.fusion.ROBUST_DEFAULTS`.  The
complementary filter runs at >= 4 M samples/s.  The process is pinned to one CPU core.

    python benchmarks/bench_fusion.py            # the four shared trials, in full
    python benchmarks/bench_fusion.py --quick    # one trial, 15,000 samples: a smoke run

Data: ``broad/`` in :func:`vrmath.datasets.data_root` (``$VRMATH_DATA``, else ``../shared/data``); without
either, the trials are fetched (checksummed) with :func:`vrmath.datasets.fetch_broad_trial`.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from vrmath import datasets, enu_to_yup_orientation, quat_normalize
from vrmath import fusion as F

TRIALS = ["02_undisturbed_slow_rotation_B", "07_undisturbed_fast_rotation_B",
          "16_undisturbed_fast_translation_B", "25_disturbed_tapping_B"]


def trial_path(name: str) -> Path:
    root = datasets.data_root()
    p = root / "broad" / f"{name}.hdf5" if root is not None else None
    return p if p is not None and p.is_file() else datasets.fetch_broad_trial(name, progress=True)


# --------------------------------------------------------------------------------------
# the contenders: each maps a recording to orientations body -> Y-up world
# --------------------------------------------------------------------------------------
def vrmath_plain(rec: F.ImuRecording) -> np.ndarray:
    return F.complementary_filter(rec.gyro, rec.accel, rec.dt)


def vrmath_robust(rec: F.ImuRecording) -> np.ndarray:
    return F.robust_complementary_filter(rec.gyro, rec.accel, rec.dt)


def vqf_6d(rec: F.ImuRecording) -> np.ndarray:
    import vqf

    out = vqf.VQF(rec.dt).updateBatch(np.ascontiguousarray(rec.gyro), np.ascontiguousarray(rec.accel))
    return enu_to_yup_orientation(quat_normalize(out["quat6D"]))  # z-up world, like ENU


def imufusion_ahrs(rec: F.ImuRecording) -> np.ndarray:
    import imufusion

    ahrs = imufusion.Ahrs()
    ahrs.set_settings(imufusion.AhrsSettings(sample_rate=rec.sampling_rate))
    gyro_deg, acc_g = np.degrees(rec.gyro), rec.accel / F.GRAVITY   # its units
    q = np.empty((len(rec.gyro), 4))
    for t in range(len(q)):
        ahrs.update_no_magnetometer(gyro_deg[t], acc_g[t])
        q[t] = ahrs.get_quaternion()
    return enu_to_yup_orientation(quat_normalize(q))                 # NWU: z up


def ahrs_madgwick(rec: F.ImuRecording) -> np.ndarray:
    from ahrs.filters import Madgwick

    q = Madgwick(gyr=rec.gyro, acc=rec.accel, frequency=rec.sampling_rate).Q
    return enu_to_yup_orientation(quat_normalize(q))                 # z-up world


METHODS: list[tuple[str, Callable[[F.ImuRecording], np.ndarray], int]] = [
    # name, function, repeats for timing (best of); the slow peers run once
    ("vrmath complementary", vrmath_plain, 7),
    ("vrmath robust", vrmath_robust, 7),
    ("vqf VQF 6D", vqf_6d, 7),
    ("imufusion", imufusion_ahrs, 1),
    ("ahrs Madgwick", ahrs_madgwick, 1),
]


#: The values the robust filter's two free time constants are chosen from (seconds); the
#: rest thresholds are the usual ones and not chosen.  ``tau_motion`` stays at least ten
#: times ``tau_acc``, so that the bias loop is well damped (see the filter's docstring).
GRID = [(ta, tm) for ta in (2.0, 3.0, 4.0, 5.0, 6.0, 8.0) for tm in (25.0, 50.0, 100.0, math.inf)
        if tm >= 10.0 * ta]


def choose(ratio: dict[tuple[float, float], dict[str, float]], trials: list[str]):
    """The grid point with the smallest worst ratio RMSE / VQF's RMSE over ``trials``
    (ties: the smaller mean ratio, then the first in :data:`GRID`)."""
    return min(GRID, key=lambda p: (round(max(ratio[p][t] for t in trials), 6),
                                    round(sum(ratio[p][t] for t in trials), 6)))


def leave_one_trial_out(recs: dict[str, F.ImuRecording], vqf_rmse: dict[str, float]):
    """For each trial, the parameters :func:`choose` picks on the *other* trials, and the
    robust filter's RMSE with them on this one: a score without tuning on the trial."""
    ratio: dict[tuple[float, float], dict[str, float]] = {}
    for ta, tm in GRID:
        ratio[(ta, tm)] = {}
        for name, rec in recs.items():
            q = F.robust_complementary_filter(rec.gyro, rec.accel, rec.dt, tau_acc=ta,
                                              tau_motion=tm)
            ratio[(ta, tm)][name] = math.degrees(
                F.rmse(F.inclination_error(q, rec.orientation), rec.movement)) / vqf_rmse[name]
    held = {}
    for name in recs:
        p = choose(ratio, [t for t in recs if t != name])
        held[name] = (p, ratio[p][name] * vqf_rmse[name])
    return held, choose(ratio, list(recs))


def run(fn: Callable[[F.ImuRecording], np.ndarray], rec: F.ImuRecording,
        repeats: int) -> tuple[np.ndarray, float]:
    q = fn(rec)  # warm-up: numba compiles or loads its cache on the first call
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        q = fn(rec)
        best = min(best, time.perf_counter() - t0)
    return q, len(rec.gyro) / best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="one trial cut to 15,000 samples, timing without repeats")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):  # "on one core", and steadier timings
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    names = TRIALS[:1] if args.quick else TRIALS
    results: dict[str, dict[str, tuple[float, float]]] = {}
    recs: dict[str, F.ImuRecording] = {}
    for name in names:
        rec = datasets.load_broad_trial(trial_path(name))
        if args.quick:
            n = 15_000
            rec = rec._replace(gyro=rec.gyro[:n], accel=rec.accel[:n],
                               orientation=rec.orientation[:n], movement=rec.movement[:n])
        recs[name] = rec
        rows = {}
        for label, fn, repeats in METHODS:
            q, speed = run(fn, rec, 1 if args.quick else repeats)
            err = math.degrees(F.rmse(F.inclination_error(q, rec.orientation), rec.movement))
            rows[label] = (err, speed)
        results[name] = rows
        ref = rows["vqf VQF 6D"][1]
        print(f"\n{name}  ({len(rec.gyro):,} samples at {rec.sampling_rate:.1f} Hz, "
              f"{int(rec.movement.sum()):,} scored)")
        print(f"{'method':<22} {'incl. RMSE (deg)':>17} {'samples/s':>12} {'speed / vqf':>12}")
        for label, (err, speed) in rows.items():
            print(f"{label:<22} {err:>17.3f} {speed:>12,.0f} {speed / ref:>12.2f}")

    vqf_rmse = {name: rows["vqf VQF 6D"][0] for name, rows in results.items()}
    ok = True
    if len(recs) > 1:
        held, on_all = leave_one_trial_out(recs, vqf_rmse)
        print("\nrobust filter, leave one trial out: (tau_acc, tau_motion) chosen from GRID on "
              "the other trials (smallest worst RMSE / VQF), scored on this one")
        print(f"{'trial':<36} {'chosen':>14} {'RMSE (deg)':>11} {'VQF 6D':>8} {'ratio':>7}")
        for name, ((ta, tm), err) in held.items():
            r = err / vqf_rmse[name]
            good = r <= 1.25
            ok &= good
            print(f"{name:<36} {f'({ta:g}, {tm:g})':>14} {err:>11.3f} {vqf_rmse[name]:>8.3f} "
                  f"{r:>7.2f}  <= 1.25: {'met' if good else 'NOT MET'}")
        chosen = dict(tau_acc=on_all[0], tau_motion=on_all[1])
        same = all(F.ROBUST_DEFAULTS[k] == v for k, v in chosen.items())
        print(f"the same rule on all {len(recs)} trials: {chosen}; ROBUST_DEFAULTS "
              f"{'agree' if same else 'DIFFER: ' + str(F.ROBUST_DEFAULTS)}")
        ok &= same

    print("\ntargets (issues 3 and 12)")
    for name, rows in results.items():
        mine = rows["vrmath robust"][0]
        checks = [
            ("beats ahrs Madgwick", mine < rows["ahrs Madgwick"][0]),
            ("beats imufusion", mine < rows["imufusion"][0]),
            ("within 1.25x of VQF 6D", mine <= 1.25 * rows["vqf VQF 6D"][0]),
            ("under 2 deg", mine < 2.0),
        ]
        for what, good in checks:
            print(f"  {name[:2]} robust {what:<24} {'met' if good else 'NOT MET'}")
            ok &= good
    speeds = [rows["vrmath complementary"][1] for rows in results.values()]
    fast = min(speeds) >= 4e6
    print(f"  complementary filter >= 4 M samples/s on one core: "
          f"{'met' if fast else 'NOT MET'} (slowest trial {min(speeds) / 1e6:.2f} M/s; "
          f"timings depend on the machine's load, so this one is reported, not enforced)")
    if args.quick:
        print("(--quick: a cut trial and single timings; the targets are for the full run)")
        return 0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
