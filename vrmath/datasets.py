"""Real recordings: the BROAD IMU benchmark, loaded into the course's conventions.

BROAD (Berlin Robust Orientation estimation Assessment Dataset; Laidig, Caruso,
Cereatti and Seel, *Data* 6(7):72, 2021, CC BY 4.0) holds 6-axis IMU recordings (plus a
magnetometer, unused here) with an optical motion-capture reference orientation.  Each
trial is one HDF5 file:

=============  ===========  =================================================
key            shape        meaning
=============  ===========  =================================================
``imu_gyr``    (N, 3)       body angular rate, rad/s
``imu_acc``    (N, 3)       body specific force, m/s^2 (``+g`` up at rest)
``opt_quat``   (N, 4)       reference orientation, scalar first, **body -> ENU**
                            (east, north, up; z up); NaN rows where the cameras
                            lost the markers
``movement``   (N,)         true in the movement phase, the rows to score
attribute      ``sampling_rate`` in Hz (285.714 Hz)
=============  ===========  =================================================

In the published files the IMU and the marker body frames are already aligned (at
rest, ``opt_quat`` turns the measured acceleration onto ENU up), so only the world
frame has to change: :func:`load_broad_trial` converts the reference with
:func:`vrmath.frames.enu_to_yup_orientation`, ``q_yup = q_C q_enu``, and leaves the
body frame and the IMU samples untouched.

:func:`fetch_broad_trial` downloads a trial from its public home into a local cache and
verifies its SHA-256 checksum (with pooch), so a damaged or altered file is refused.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ._validate import as_real, check_shape
from .frames import enu_to_yup_orientation
from .fusion import ImuRecording

__all__ = [
    "data_root",
    "cache_dir",
    "BROAD_BASE_URL",
    "BROAD_SHA256",
    "broad_cache_dir",
    "fetch_broad_trial",
    "load_broad_trial",
]

def data_root() -> Path | None:
    """The folder of real data the lectures, tests and grading read, or ``None``.

    The one place that decides where the data is (``face/``, ``broad/``, ``gltf/``, ...);
    every other module asks this function.  The policy:

    1. ``$VRMATH_DATA`` if it is set and not empty, and only that: pointing it at a missing
       or empty folder turns the real data off (the lectures then use generated data);
    2. otherwise ``shared/data`` beside the checkout (``../shared/data`` seen from the
       repository, the course machine's layout).

    Returns
    -------
    pathlib.Path or None
        The folder, or ``None`` if it does not exist.
    """
    env = os.environ.get("VRMATH_DATA")
    root = Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "data"
    return root if root.is_dir() else None


def cache_dir() -> Path:
    """The folder vrmath may write to and reuse between runs (downloads, grading caches).

    ``$VRMATH_CACHE_DIR`` if it is set and not empty, else ``$XDG_CACHE_HOME/vrmath``, else
    ``~/.cache/vrmath``.  Nothing is created here; callers make their own sub-folder.
    """
    env = os.environ.get("VRMATH_CACHE_DIR")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "vrmath"


#: Where the BROAD HDF5 files are published (the authors' repository, pinned to a
#: commit so that the files, and so their checksums, cannot change under us).
BROAD_BASE_URL = (
    "https://github.com/dlaidig/broad/raw/afbaa4d75c4cd7c8ca76b8145b1812312d87fb7f/data_hdf5/"
)

#: SHA-256 of the trials the course uses.  Others can be fetched by passing ``sha256``.
BROAD_SHA256 = {
    "02_undisturbed_slow_rotation_B":
        "33ed3432ece89cfbd8c5c069a176106a05dad019302759353244c71d70d7e5f5",
    "07_undisturbed_fast_rotation_B":
        "bff6444d38b836482040a328d6060741816ed0150cf2640db94550c6a796b3d8",
    "16_undisturbed_fast_translation_B":
        "eebc009755c4fc53c49369a19bae942cf093342a13a51a1ca0eeb23b2cc74abc",
    "25_disturbed_tapping_B":
        "d6d9b55c5c84821eaaae96d93cc857b852af24fcb7c93a5fa98b7e6c1e9cae5d",
}

_KEYS = ("imu_gyr", "imu_acc", "opt_quat", "movement")


def load_broad_trial(path: str | os.PathLike) -> ImuRecording:
    """Load one BROAD trial (HDF5) in the course's conventions.

    Parameters
    ----------
    path : str or path-like
        A BROAD ``.hdf5`` file, e.g. from :func:`fetch_broad_trial`.

    Returns
    -------
    ImuRecording
        ``gyro`` (N, 3) rad/s and ``accel`` (N, 3) m/s^2 in the IMU's body frame, as
        recorded; ``sampling_rate`` in Hz; ``orientation`` (N, 4) the optical
        reference, body -> **Y-up** world (converted from ENU by
        :func:`vrmath.frames.enu_to_yup_orientation`), with NaN rows where the
        reference was lost; ``movement`` (N,) bool, the movement phase.  Score a filter
        on the rows where ``movement`` is true and the reference is finite, which is
        what ``rmse(inclination_error(q, rec.orientation), rec.movement)`` does.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If the file is not HDF5 or is not a BROAD trial (keys missing, shapes that do
        not agree, no sampling rate).

    Examples
    --------
    A tiny file in BROAD's layout: two samples of a level IMU at rest, the second
    without a reference.

    >>> import h5py, tempfile
    >>> path = Path(tempfile.mkdtemp()) / "tiny.hdf5"
    >>> with h5py.File(path, "w") as f:
    ...     f["imu_gyr"] = np.zeros((2, 3))
    ...     f["imu_acc"] = [[0.0, 0.0, 9.81]] * 2              # z up in the sensor
    ...     f["opt_quat"] = [[1.0, 0.0, 0.0, 0.0], [np.nan] * 4]
    ...     f["movement"] = [True, True]
    ...     f.attrs["sampling_rate"] = 100.0
    >>> rec = load_broad_trial(path)
    >>> rec.orientation.round(6)              # body z (ENU up) -> world +Y: Rx(-90 deg)
    array([[ 0.707107, -0.707107,  0.      ,  0.      ],
           [       nan,        nan,        nan,        nan]])
    >>> rec.sampling_rate, rec.dt
    (100.0, 0.01)

    Scoring a filter on a real trial:

    >>> import vrmath.fusion as F
    >>> rec = load_broad_trial(fetch_broad_trial("25_disturbed_tapping_B"))  # doctest: +SKIP
    >>> q = F.robust_complementary_filter(rec.gyro, rec.accel, rec.dt)     # doctest: +SKIP
    >>> F.rmse(F.inclination_error(q, rec.orientation), rec.movement)     # doctest: +SKIP
    """
    import h5py

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"path: no BROAD trial file at {str(p)!r}")
    try:
        f = h5py.File(p, "r")
    except OSError as exc:
        raise ValueError(f"path: {str(p)!r} is not a readable HDF5 file ({exc})") from None
    with f:
        missing = [k for k in _KEYS if k not in f]
        if missing:
            raise ValueError(
                f"path: {p.name} is not a BROAD trial: keys {missing} are missing "
                f"(found {sorted(f.keys())})"
            )
        if "sampling_rate" not in f.attrs:
            raise ValueError(f"path: {p.name} has no 'sampling_rate' attribute")
        rate = float(np.asarray(f.attrs["sampling_rate"]).squeeze())
        gyro = np.asarray(f["imu_gyr"][()], dtype=np.float64)
        accel = np.asarray(f["imu_acc"][()], dtype=np.float64)
        q_enu = np.asarray(f["opt_quat"][()], dtype=np.float64)
        movement = np.asarray(f["movement"][()]).astype(bool).reshape(-1)
    n = gyro.shape[0]
    for key, a, want in (("imu_gyr", gyro, (n, 3)), ("imu_acc", accel, (n, 3)),
                         ("opt_quat", q_enu, (n, 4)), ("movement", movement, (n,))):
        check_shape(a, f"path: {p.name}: {key}", want)
    rate = as_real(rate, f"path: {p.name}: sampling_rate", positive=True, what=" Hz")
    # a row is either a whole reference quaternion or all NaN (marker lost)
    q_enu[np.isnan(q_enu).any(axis=1)] = np.nan
    orientation = enu_to_yup_orientation(q_enu)
    return ImuRecording(np.ascontiguousarray(gyro), np.ascontiguousarray(accel), rate,
                        orientation, movement)


def broad_cache_dir() -> Path:
    """The download cache of the BROAD trials: ``broad`` in :func:`cache_dir`."""
    return cache_dir() / "broad"


def fetch_broad_trial(name: str, *, cache_dir: str | os.PathLike | None = None,
                      base_url: str | None = None, sha256: str | None = None,
                      progress: bool = False) -> Path:
    """Download a BROAD trial into a local cache (once) and verify its checksum.

    The file is fetched from :data:`BROAD_BASE_URL` (or ``base_url``) with pooch,
    written to the cache only when its SHA-256 matches, and re-used on later calls as
    long as the cached copy still matches (a damaged cached copy is downloaded anew).

    Parameters
    ----------
    name : str
        Trial name, e.g. ``"02_undisturbed_slow_rotation_B"`` (``.hdf5`` optional).
    cache_dir : str or path-like, optional
        Default :func:`broad_cache_dir`.
    base_url : str, optional
        Folder URL holding ``<name>.hdf5``; default :data:`BROAD_BASE_URL`.
    sha256 : str, optional
        Expected checksum (hex); required for trials not in :data:`BROAD_SHA256`.
    progress : bool
        Show a progress bar.

    Returns
    -------
    pathlib.Path
        The verified local file, for :func:`load_broad_trial`.

    Raises
    ------
    ValueError
        For an unknown trial without ``sha256``, or a download whose checksum does not
        match (nothing is kept then).
    ConnectionError
        If the file cannot be downloaded (no network, not found at ``base_url``).

    Examples
    --------
    (Needs the network, so it is not run as a doctest; the tests serve the files from
    a local HTTP server instead.) ::

        path = fetch_broad_trial("02_undisturbed_slow_rotation_B")
        rec = load_broad_trial(path)
    """
    import pooch

    if not isinstance(name, str) or not name:
        raise TypeError(f"name must be a trial name such as '02_undisturbed_slow_rotation_B', "
                        f"got {name!r}")
    stem = name[:-5] if name.endswith(".hdf5") else name
    if sha256 is None:
        if stem not in BROAD_SHA256:
            raise ValueError(
                f"name: no checksum is known for BROAD trial {stem!r}; pass sha256=... to "
                f"fetch it (known trials: {', '.join(sorted(BROAD_SHA256))})"
            )
        sha256 = BROAD_SHA256[stem]
    sha = sha256.lower().removeprefix("sha256:")
    if len(sha) != 64 or any(c not in "0123456789abcdef" for c in sha):
        raise ValueError(f"sha256 must be 64 hexadecimal digits, got {sha256!r}")
    base = base_url if base_url is not None else BROAD_BASE_URL
    url = base.rstrip("/") + "/" + stem + ".hdf5"
    folder = Path(cache_dir) if cache_dir is not None else broad_cache_dir()
    import requests  # pooch's own HTTP client

    try:
        path = pooch.retrieve(url, known_hash=f"sha256:{sha}", fname=stem + ".hdf5",
                              path=folder, progressbar=progress)
    except requests.exceptions.RequestException as exc:
        raise ConnectionError(
            f"could not download BROAD trial {stem!r} from {url} ({exc}); check the "
            "network, or point base_url at a copy of the files"
        ) from exc
    return Path(path)
