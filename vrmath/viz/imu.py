"""IMU playback: four orientation estimates beside the motion-capture truth, over time.

The estimates are vrmath.fusion's (gyro integration, accelerometer tilt, the
complementary filter and the robust filter), computed once for the whole recording; the
time slider only poses the models and moves the marker of the error plot.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import as_float_array
from ..euler import euler_to_quat
from ..quaternion import quat_identity
from .deform import shared_data_root
from .models import airplane
from .rotations import _RigidScene
from .scene import slider

__all__ = ["ImuScene", "load_imu", "simulated_recording", "estimates", "BROAD_TRIAL"]

#: The BROAD trial the lecture plays back: fast translations that fool the accelerometer.
BROAD_TRIAL = "16_undisturbed_fast_translation_B"

METHODS = ("gyro only", "accelerometer only", "complementary", "robust")
COLORS = {"gyro only": "#1f77b4", "accelerometer only": "#7f7f7f",
          "complementary": "#d62728", "robust": "#2ca02c"}


def simulated_recording(duration: float = 60.0, rate: float = 100.0, seed: int = 0) -> Any:
    """A synthetic head motion with fast side-to-side translations, through simulate_imu.

    Turns in yaw, pitch and roll throughout; from 20 s to 40 s the head also shakes
    sideways by +-15 cm at 1.5 Hz (about 13 m/s^2 peak), which fools the accelerometer.
    The gyro has a bias of 0.01 rad/s and noise; the accelerometer has noise.

    Returns
    -------
    vrmath.fusion.ImuRecording
    """
    from ..fusion import simulate_imu

    t = np.arange(int(duration * rate)) / rate
    angles = np.c_[0.8 * np.sin(0.21 * t), 0.35 * np.sin(0.37 * t + 1.0),
                   0.3 * np.sin(0.29 * t + 2.0)]
    q = euler_to_quat(angles, "YXZ")
    shake = np.where((t > 20) & (t < 40), 0.15 * np.sin(2 * np.pi * 1.5 * t), 0.0)
    pos = np.c_[shake, np.zeros_like(t), np.zeros_like(t)]
    return simulate_imu(q, rate, positions=pos, gyro_bias=[0.01, -0.006, 0.004],
                        gyro_noise=0.004, accel_noise=0.05, seed=seed)


def load_imu(trial: str = BROAD_TRIAL) -> tuple[Any, str]:
    """The BROAD trial from the shared data if it is there, else a simulated recording.

    Returns
    -------
    (ImuRecording, str)
        The recording and a description of where it came from.
    """
    root = shared_data_root()
    path = None if root is None else root / "broad" / f"{trial}.hdf5"
    if path is not None and path.is_file():
        from ..datasets import load_broad_trial

        parts = trial.split("_")
        return load_broad_trial(path), f"BROAD {parts[0]}: {' '.join(parts[1:-1])}"
    return simulated_recording(), "simulated recording"


def estimates(rec: Any) -> dict[str, NDArray[np.float64]]:
    """The four orientation estimates of a recording, ``(N, 4)`` each.

    The gyro integration starts from the first known reference orientation (a gyro
    alone cannot know where it starts); the filters start from the accelerometer.
    """
    from .. import fusion as F

    ref = rec.orientation
    known = np.isfinite(ref).all(axis=1)
    k = int(np.argmax(known)) if known.any() else 0
    q0 = ref[k] if known.any() else quat_identity()
    # Sample k's orientation is q0; sample j > k is reached by the rates of k+1 .. j.
    gyro = np.empty((len(ref), 4))
    gyro[: k + 1] = q0
    if k + 1 < len(ref):
        gyro[k + 1:] = F.integrate_gyro(rec.gyro[k + 1:], rec.dt, q0=q0)
    return {
        "gyro only": gyro,
        "accelerometer only": F.accel_tilt(rec.accel),
        "complementary": F.complementary_filter(rec.gyro, rec.accel, rec.dt),
        "robust": F.robust_complementary_filter(rec.gyro, rec.accel, rec.dt),
    }


_library_estimates = estimates   # ImuScene's keyword of the same name hides it there


def _given_estimates(given: dict[str, Any] | None, n: int) -> dict[str, NDArray[np.float64]]:
    """Check the ``estimates`` passed to :class:`ImuScene`: known names, ``(n, 4)`` each."""
    if given is None:
        return {}
    if not isinstance(given, dict):
        raise TypeError(f"estimates must be a dict of method name to (N, 4) quaternions, "
                        f"got {type(given).__name__}")
    unknown = sorted(set(given) - set(METHODS))
    if unknown:
        raise ValueError(f"estimates: unknown methods {unknown}; the scene shows {list(METHODS)}")
    out = {}
    for name, q in given.items():
        out[name] = as_float_array(q, f"estimates[{name!r}]", (n, 4),
                                   why=" like the recording").copy()
    return out

def _plot_blocks(t: NDArray[np.float64], err: NDArray[np.float64], max_points: int
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """At most about ``max_points`` points of an error curve: the worst error of each block.

    A block with a sample without truth (NaN) stays NaN, so a gap in the reference
    stays a gap in the chart however much the curve is thinned; the maximum (not every
    k-th sample) keeps short spikes visible.
    """
    step = max(1, len(err) // max(1, max_points))
    nb = len(err) // step
    if nb == 0:
        return t, err
    e = err[: nb * step].reshape(nb, step).max(axis=1)    # NaN anywhere in a block: NaN
    return t[: nb * step: step], e


class ImuScene(_RigidScene):
    """Play back an IMU recording: four estimates beside the truth, with a time slider.

    Top row: the motion-capture truth, gyro only, accelerometer only.  Bottom row: the
    complementary filter, the robust filter, and the inclination error of each estimate
    over time (:func:`vrmath.fusion.inclination_error`, degrees; the worst of each short
    block when thinned, with gaps where the motion-capture truth is missing) with a
    marker at the slider's time.  The estimates are turned about the vertical to the truth's heading
    (:func:`vrmath.fusion.align_heading`): the accelerometer cannot know the heading and
    the gyro's drifts, and the lecture is about the tilt.

    Parameters
    ----------
    rec : ImuRecording, optional
        Default :func:`load_imu` (BROAD if available, else simulated).
    source : str, optional
        Shown in the title.
    estimates : dict of str to array_like (N, 4), optional
        Orientation estimates (body -> Y-up world) to show instead of vrmath's, keyed by
        the names in ``METHODS`` (``"gyro only"``, ``"accelerometer only"``,
        ``"complementary"``, ``"robust"``); the ones not given are vrmath's.  This is how
        an exercise shows a student's own filter in the scene.

    Examples
    --------
    >>> s = ImuScene(simulated_recording(duration=5.0), window_size=(360, 240))
    >>> s.set_values(time=2.5)
    >>> s.index
    250
    >>> s.close()

    Someone else's estimate in place of vrmath's (here: a filter that never moves):

    >>> rec = simulated_recording(duration=2.0)
    >>> still = np.tile([1.0, 0.0, 0.0, 0.0], (len(rec.gyro), 1))
    >>> s = ImuScene(rec, window_size=(360, 240), estimates={"complementary": still})
    >>> from vrmath.fusion import inclination_error
    >>> bool(np.allclose(s.err["complementary"], np.degrees(inclination_error(still, rec.orientation))))
    True
    >>> s.close()
    """

    def __init__(self, rec: Any = None, source: str | None = None,
                 window_size: tuple[int, int] = (900, 560), max_plot_points: int = 1500,
                 *, estimates: dict[str, Any] | None = None) -> None:
        from .. import fusion as F

        if rec is None:
            rec, source = load_imu()
        given = _given_estimates(estimates, len(rec.gyro))
        self.rec, self.source = rec, source or "recording"
        super().__init__(shape=(2, 3), window_size=window_size)
        n = len(rec.gyro)
        self.duration = (n - 1) * rec.dt
        self.truth = rec.orientation
        known = np.isfinite(self.truth).all(axis=1)
        self.known = known
        raw = {**(_library_estimates(rec) if len(given) < len(METHODS) else {}), **given}
        mask = rec.movement & known
        self.q = {m: F.align_heading(q, self.truth, mask) for m, q in raw.items()}
        self.err = {m: np.degrees(F.inclination_error(q, self.truth)) for m, q in raw.items()}
        self.rmse = {m: float(np.degrees(F.rmse(F.inclination_error(q, self.truth), rec.movement)))
                     for m, q in raw.items()}
        # hold the last known truth where the optical reference lost the markers
        last = np.maximum.accumulate(np.where(known, np.arange(n), 0))
        self._truth_idx = np.where(known.any(), last, 0)

        self.add_control("time", slider("time (s)", round(0.3 * self.duration, 1), 0.0,
                                        round(self.duration, 1), 0.1))
        panels = [("truth", "motion-capture truth")] + [(m, m) for m in METHODS]
        cam = [(2.6, 1.9, 3.4), (0, 0, 0), (0, 1, 0)]
        for k, (name, title) in enumerate(panels):
            self.subplot(k // 3, k % 3)
            kw = {"scalars": "rgb", "rgb": True} if name == "truth" else {"color": COLORS[name]}
            self.add_body(name, airplane(1.8), specular=0.3, **kw)
            floor = self._pv.Plane(center=(0, -0.8, 0), direction=(0, 1, 0), i_size=2.4,
                                   j_size=2.4, i_resolution=6, j_resolution=6)
            self.add_mesh(f"floor_{name}", floor, color="#f0f0f0", show_edges=True,
                          edge_color="#cccccc", normals=False)
            # each title in its method's colour: the chart's legend, also when it is hidden
            self.add_readout(f"title_{name}", title, font_size=9,
                             color=COLORS.get(name, "black"))
            if name != "truth":
                self.add_readout(f"err_{name}", "", position="lower_left", font_size=9)
            self.plotter.camera_position = cam

        self.subplot(1, 2)
        t = np.arange(n) * rec.dt
        chart = self._pv.Chart2D(x_label="time (s)", y_label="inclination error (deg)")
        top = 0.0
        for m in METHODS:
            tb, e = _plot_blocks(t, self.err[m], max_plot_points)
            # NaN where the truth is missing: VTK's line breaks there, a gap, not 0 deg
            chart.line(tb, e, color=COLORS[m], width=2.0, label=m)
            if np.isfinite(e).any():
                top = max(top, float(np.nanpercentile(e, 99.5)))
        self._top = min(max(5.0, 1.1 * top), 90.0)
        t0 = self.widgets["time"].value
        self._tline = chart.line([t0, t0], [0.0, self._top], color="black", width=1.0, style="--")
        chart.x_range = [0.0, float(t[-1])]
        chart.y_range = [0.0, self._top]
        # a small chart is all legend: the coloured panel titles say which line is which
        chart.legend_visible = window_size[1] / 2 >= 250
        self.plotter.add_chart(chart)
        self.chart = chart
        self.subplot(0, 0)
        self.add_readout("source", self.source, position="lower_left", font_size=7)
        self.apply()

    @property
    def index(self) -> int:
        """The sample shown: the slider's time times the sampling rate."""
        i = int(round(self.widgets["time"].value * self.rec.sampling_rate))
        return min(max(i, 0), len(self.rec.gyro) - 1)

    def apply(self) -> None:
        i = self.index
        self.pose("truth", self.truth[self._truth_idx[i]])
        for m in METHODS:
            self.pose(m, self.q[m][i])
            e = self.err[m][i]
            now = "no reference" if np.isnan(e) else f"{e:.1f} deg"
            self.set_readout(f"err_{m}", f"tilt error {now}\nRMSE {self.rmse[m]:.1f} deg")
        t = self.widgets["time"].value
        self._tline.update([t, t], [0.0, self._top])
