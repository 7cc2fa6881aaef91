"""vrmath.datasets: the BROAD loader on the shared trials, and the checksummed fetch.

The fetch is tested against a local HTTP server on 127.0.0.1 that serves the shared
files (and, for the failure cases, a corrupted copy), never against the internet.
"""
from __future__ import annotations

import functools
import hashlib
import http.server
import shutil
import threading
from pathlib import Path

import h5py
import numpy as np
import pytest

import vrmath
from vrmath import datasets
from vrmath.fusion import GRAVITY

TRIALS = sorted(datasets.BROAD_SHA256)


@pytest.fixture(scope="module")
def broad(shared_data):
    return shared_data / "broad"


# --------------------------------------------------------------------------------------
# load_broad_trial
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", TRIALS)
def test_load_broad_trial(broad, name):
    rec = datasets.load_broad_trial(broad / f"{name}.hdf5")
    with h5py.File(broad / f"{name}.hdf5") as f:
        raw_q = f["opt_quat"][()]
        np.testing.assert_array_equal(rec.gyro, f["imu_gyr"][()])
        np.testing.assert_array_equal(rec.accel, f["imu_acc"][()])
        np.testing.assert_array_equal(rec.movement, f["movement"][()].astype(bool))
        assert rec.sampling_rate == pytest.approx(2000 / 7)       # 285.714 Hz
    n = len(rec.gyro)
    assert rec.gyro.shape == rec.accel.shape == (n, 3) and rec.orientation.shape == (n, 4)
    assert rec.movement.dtype == bool and 0 < rec.movement.sum() < n
    lost = np.isnan(raw_q).any(axis=1)
    assert lost.any()
    np.testing.assert_array_equal(np.isnan(rec.orientation).any(axis=1), lost)
    assert np.isnan(rec.orientation[lost]).all()
    ok = ~lost
    np.testing.assert_allclose(np.linalg.norm(rec.orientation[ok], axis=1), 1, atol=1e-9)
    # the conversion turns the world only: body vectors map to the same world vectors,
    # written in Y-up instead of ENU
    v = np.random.default_rng(0).normal(size=(ok.sum(), 3))
    np.testing.assert_allclose(vrmath.quat_rotate(rec.orientation[ok], v),
                               vrmath.enu_to_yup_vectors(vrmath.quat_rotate(raw_q[ok], v)),
                               atol=1e-9)


@pytest.mark.parametrize("name", TRIALS)
def test_broad_reference_and_imu_frames_agree(broad, name):
    # physics as the oracle: at rest (before the movement phase) the accelerometer,
    # turned into the world by the reference, points straight up (+Y) with |a| = g
    rec = datasets.load_broad_trial(broad / f"{name}.hdf5")
    start = np.argmax(rec.movement)
    rest = np.arange(start)
    rest = rest[~np.isnan(rec.orientation[rest]).any(axis=1)
                & (np.linalg.norm(rec.gyro[rest], axis=1) < 0.05)]
    assert len(rest) > 100
    a_world = vrmath.quat_rotate(rec.orientation[rest], rec.accel[rest]).mean(axis=0)
    assert np.degrees(np.arccos(a_world[1] / np.linalg.norm(a_world))) < 2.0
    assert abs(np.linalg.norm(a_world) - GRAVITY) < 0.2


def _write(path, **over):
    n = 4
    data = {"imu_gyr": np.zeros((n, 3)), "imu_acc": np.tile([0, 0, 9.81], (n, 1)),
            "opt_quat": np.tile([1.0, 0, 0, 0], (n, 1)), "movement": np.ones(n, bool)}
    data.update(over)
    with h5py.File(path, "w") as f:
        for k, v in data.items():
            if v is not None:
                f[k] = v
        if over.get("rate", 100.0) is not None:
            f.attrs["sampling_rate"] = over.get("rate", 100.0)


def test_load_broad_trial_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="no BROAD trial file"):
        datasets.load_broad_trial(tmp_path / "missing.hdf5")
    (tmp_path / "text.hdf5").write_text("not hdf5")
    with pytest.raises(ValueError, match="is not a readable HDF5 file"):
        datasets.load_broad_trial(tmp_path / "text.hdf5")
    _write(tmp_path / "nokey.hdf5", opt_quat=None)
    with pytest.raises(ValueError, match=r"keys \['opt_quat'\] are missing"):
        datasets.load_broad_trial(tmp_path / "nokey.hdf5")
    _write(tmp_path / "short.hdf5", imu_acc=np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"imu_acc must have shape \(4, 3\), got shape \(3, 3\)"):
        datasets.load_broad_trial(tmp_path / "short.hdf5")
    _write(tmp_path / "norate.hdf5", rate=None)
    with pytest.raises(ValueError, match="no 'sampling_rate' attribute"):
        datasets.load_broad_trial(tmp_path / "norate.hdf5")
    _write(tmp_path / "zerorate.hdf5", rate=0.0)
    with pytest.raises(ValueError, match="sampling_rate must be a finite number > 0 Hz, got 0.0"):
        datasets.load_broad_trial(tmp_path / "zerorate.hdf5")
    _write(tmp_path / "notunit.hdf5", opt_quat=np.tile([2.0, 0, 0, 0], (4, 1)))
    with pytest.raises(ValueError, match="unit quaternions"):
        datasets.load_broad_trial(tmp_path / "notunit.hdf5")
    partial = np.tile([1.0, 0, 0, 0], (4, 1))
    partial[2, 1] = np.nan                       # a half-lost row counts as lost
    _write(tmp_path / "partial.hdf5", opt_quat=partial)
    rec = datasets.load_broad_trial(tmp_path / "partial.hdf5")
    assert np.isnan(rec.orientation[2]).all() and np.isfinite(rec.orientation[[0, 1, 3]]).all()


# --------------------------------------------------------------------------------------
# fetch_broad_trial against a loopback HTTP server
# --------------------------------------------------------------------------------------
class _Server:
    """A small static file server on 127.0.0.1 that counts the requests it answers."""

    def __init__(self, root):
        self.requests = []
        outer = self

        class Handler(http.server.SimpleHTTPRequestHandler):
            def log_message(self, *args):  # keep the test output clean
                pass

            def do_GET(self):
                outer.requests.append(self.path)
                super().do_GET()

        self.httpd = http.server.ThreadingHTTPServer(
            ("127.0.0.1", 0), functools.partial(Handler, directory=str(root)))
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(timeout=10)


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_fetch_downloads_verifies_and_caches(broad, tmp_path):
    name = "25_disturbed_tapping_B"
    cache = tmp_path / "cache"
    with _Server(broad) as server:
        path = datasets.fetch_broad_trial(name, cache_dir=cache, base_url=server.url)
        assert path == cache / f"{name}.hdf5" and path.is_file()
        assert _sha(path) == datasets.BROAD_SHA256[name] == _sha(broad / f"{name}.hdf5")
        assert server.requests == [f"/{name}.hdf5"]
        # cached and still valid: no second download
        again = datasets.fetch_broad_trial(name + ".hdf5", cache_dir=cache, base_url=server.url)
        assert again == path and len(server.requests) == 1
    rec = datasets.load_broad_trial(path)
    assert rec.gyro.shape[0] == rec.orientation.shape[0] > 50000


def test_fetch_refuses_a_corrupted_download(broad, tmp_path):
    name = "02_undisturbed_slow_rotation_B"
    served = tmp_path / "served"
    served.mkdir()
    data = bytearray((broad / f"{name}.hdf5").read_bytes())
    data[len(data) // 2] ^= 0xFF                       # one flipped byte
    (served / f"{name}.hdf5").write_bytes(bytes(data))
    cache = tmp_path / "cache"
    with _Server(served) as server:
        with pytest.raises(ValueError, match="(?i)hash"):
            datasets.fetch_broad_trial(name, cache_dir=cache, base_url=server.url)
        assert len(server.requests) == 1
    assert not (cache / f"{name}.hdf5").exists()      # nothing unverified is kept


def test_fetch_replaces_a_corrupted_cached_copy(broad, tmp_path):
    name = "07_undisturbed_fast_rotation_B"
    cache = tmp_path / "cache"
    cache.mkdir()
    shutil.copyfile(broad / f"{name}.hdf5", cache / f"{name}.hdf5")
    with open(cache / f"{name}.hdf5", "r+b") as f:     # damage the cached copy
        f.seek(1000)
        f.write(b"\0" * 16)
    with _Server(broad) as server:
        path = datasets.fetch_broad_trial(name, cache_dir=cache, base_url=server.url)
        assert len(server.requests) == 1
    assert _sha(path) == datasets.BROAD_SHA256[name]


def test_fetch_other_trials_need_a_checksum(tmp_path):
    served = tmp_path / "served"
    served.mkdir()
    _write(served / "99_tiny.hdf5")
    with pytest.raises(ValueError, match="no checksum is known for BROAD trial '99_tiny'"):
        datasets.fetch_broad_trial("99_tiny", cache_dir=tmp_path / "c")
    with pytest.raises(ValueError, match="sha256 must be 64 hexadecimal digits"):
        datasets.fetch_broad_trial("99_tiny", cache_dir=tmp_path / "c", sha256="abc")
    with pytest.raises(TypeError, match="name must be a trial name"):
        datasets.fetch_broad_trial(None)
    with _Server(served) as server:
        path = datasets.fetch_broad_trial("99_tiny", cache_dir=tmp_path / "c",
                                          base_url=server.url,
                                          sha256=_sha(served / "99_tiny.hdf5").upper())
    assert datasets.load_broad_trial(path).sampling_rate == 100.0


def test_fetch_reports_download_failures(tmp_path):
    with _Server(tmp_path) as server:           # serves an empty folder: 404
        with pytest.raises(ConnectionError, match="could not download BROAD trial"):
            datasets.fetch_broad_trial("25_disturbed_tapping_B", cache_dir=tmp_path / "c",
                                       base_url=server.url)
        url = server.url
    # the server is gone: nothing listens on that port any more
    with pytest.raises(ConnectionError, match=url.rstrip("/")):
        datasets.fetch_broad_trial("25_disturbed_tapping_B", cache_dir=tmp_path / "c",
                                   base_url=url)
    assert not (tmp_path / "c" / "25_disturbed_tapping_B.hdf5").exists()


def test_cache_dir_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("VRMATH_CACHE_DIR", str(tmp_path / "mine"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert datasets.cache_dir() == tmp_path / "mine"
    assert datasets.broad_cache_dir() == tmp_path / "mine" / "broad"
    monkeypatch.setenv("VRMATH_CACHE_DIR", "")             # empty counts as unset
    assert datasets.broad_cache_dir() == tmp_path / "xdg" / "vrmath" / "broad"
    monkeypatch.delenv("VRMATH_CACHE_DIR")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert datasets.cache_dir() == tmp_path / "home" / ".cache" / "vrmath"
    monkeypatch.setenv("VRMATH_CACHE", str(tmp_path / "old"))  # the retired name is ignored
    assert datasets.cache_dir() == tmp_path / "home" / ".cache" / "vrmath"


def test_the_grading_cache_is_the_same_folder(tmp_path, monkeypatch):
    from vrmath.grading.sandbox import cache_root

    monkeypatch.setenv("VRMATH_CACHE_DIR", str(tmp_path))
    assert cache_root() == datasets.cache_dir() == tmp_path


def test_data_root_policy(tmp_path, monkeypatch):
    monkeypatch.setenv("VRMATH_DATA", str(tmp_path))
    assert datasets.data_root() == tmp_path
    # set to a missing folder: the real data is off, no fallback to the shared folder
    monkeypatch.setenv("VRMATH_DATA", str(tmp_path / "missing"))
    assert datasets.data_root() is None
    # unset (or empty): the shared folder beside the checkout
    monkeypatch.setenv("VRMATH_DATA", "")
    beside = Path(datasets.__file__).resolve().parents[2] / "shared" / "data"
    assert datasets.data_root() == (beside if beside.is_dir() else None)
    monkeypatch.delenv("VRMATH_DATA")
    assert datasets.data_root() == (beside if beside.is_dir() else None)
    assert datasets.BROAD_BASE_URL.startswith("https://")
