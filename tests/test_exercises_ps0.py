"""ps0a_mvp and ps0b_flatland: the instructor's solutions and the notebooks' own oracles,
checked against oracles the notebooks cannot use (a VTK camera, vrmath's library).

The hidden tests of ps0a compare the student's matrices with references built without
any projection formula (the inverse of the head's pose; projections solved by least
squares from where the frustum's corners must go), because VTK is not available to the
grading kernel (a VTK camera computes the answers). Here VTK's ``vtkCamera`` checks both
the solutions and those references: its view transform, its perspective and parallel
projections, and its off-axis projection through a screen rectangle seen from an eye
position, which is exactly the head-mounted display's per-eye frustum.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import vrmath
import vrmath.fusion

sys.path.insert(0, str(Path(__file__).resolve().parent))
from grading_cases.submissions import REPO, solution_sources  # noqa: E402

import nbformat  # noqa: E402
from vtkmodules import vtkRenderingCore as vtk_core  # noqa: E402


def _namespace(assignment: str) -> dict:
    """The set-up cell, then every answer cell (solutions) of ``assignment``, executed."""
    nb = nbformat.read(REPO / "solutions" / assignment / f"{assignment}.ipynb", as_version=4)
    ns: dict = {}
    setup = next(c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id") == "setup")
    # (not its stderr_to_stdout(): that is for the notebook's kernel, not for pytest)
    source = setup.source.replace("\nstderr_to_stdout()", "\npass  # stderr_to_stdout()")
    assert source != setup.source
    exec(compile(source, f"{assignment}:setup", "exec"), ns)
    for gid, src in solution_sources(assignment).items():
        exec(compile(src, f"{assignment}:{gid}", "exec"), ns)
    return ns


A = _namespace("ps0a_mvp")
B = _namespace("ps0b_flatland")


def _np(m) -> np.ndarray:
    return np.array([[m.GetElement(i, j) for j in range(4)] for i in range(4)])


def vtk_view(eye, yaw, pitch, roll) -> np.ndarray:
    R = Rotation.from_euler("YXZ", [yaw, pitch, roll]).as_matrix()
    cam = vtk_core.vtkCamera()
    eye = np.asarray(eye, float)
    cam.SetPosition(*eye)
    cam.SetFocalPoint(*(eye + R @ [0.0, 0.0, -1.0]))
    cam.SetViewUp(*(R @ [0.0, 1.0, 0.0]))
    return _np(cam.GetViewTransformMatrix())


def vtk_perspective(fovy, aspect, near, far) -> np.ndarray:
    cam = vtk_core.vtkCamera()
    cam.SetViewAngle(math.degrees(fovy))
    cam.SetClippingRange(near, far)
    return _np(cam.GetProjectionTransformMatrix(aspect, -1.0, 1.0))


def vtk_parallel(half_height, aspect, near, far) -> np.ndarray:
    cam = vtk_core.vtkCamera()
    cam.ParallelProjectionOn()
    cam.SetParallelScale(half_height)
    cam.SetClippingRange(near, far)
    return _np(cam.GetProjectionTransformMatrix(aspect, -1.0, 1.0))


def vtk_off_axis(eye_x, screen_x, screen_y, distance, near, far) -> tuple[np.ndarray, np.ndarray]:
    """VTK's off-axis camera (head at the origin): the eye at [eye_x, 0, 0] looking through
    the rectangle screen_x x screen_y in the plane z = -distance. Eye separation 0: VTK would
    otherwise move the eye by half of its default 6 cm for a stereo left/right eye."""
    cam = vtk_core.vtkCamera()
    cam.SetUseOffAxisProjection(True)
    cam.SetEyeSeparation(0.0)
    (l, r), (b, t) = screen_x, screen_y
    cam.SetScreenBottomLeft(l, b, -distance)
    cam.SetScreenBottomRight(r, b, -distance)
    cam.SetScreenTopRight(r, t, -distance)
    cam.SetEyePosition([eye_x, 0.0, 0.0])
    cam.SetClippingRange(near, far)
    return _np(cam.GetViewTransformMatrix()), _np(cam.GetProjectionTransformMatrix(1.0, -1.0, 1.0))


angle = st.floats(-3.5, 3.5)
position = st.lists(st.floats(-5, 5), min_size=3, max_size=3)


# --- ps0a: the view matrix ------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(position, angle, st.one_of(angle, st.sampled_from([math.pi / 2, -math.pi / 2, 1.5707963])), angle)
def test_view_matrix_is_vtk_cameras_and_vrmaths(eye, yaw, pitch, roll):
    want = vtk_view(eye, yaw, pitch, roll)
    assert np.allclose(A["view_matrix"](eye, yaw, pitch, roll), want, atol=1e-9)
    assert np.allclose(vrmath.view_matrix(eye, yaw, pitch, roll), want, atol=1e-9)
    assert np.allclose(A["reference_view"](eye, yaw, pitch, roll), want, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(position, angle, angle, angle, st.floats(0.1, 3))
def test_model_matrix_is_vrmaths(p, yaw, pitch, roll, s):
    want = (vrmath.translation(p) @ vrmath.rotation_matrix_4x4(vrmath.euler_to_quat([yaw, pitch, roll], "YXZ"))
            @ vrmath.scaling(s))
    assert np.allclose(A["model_matrix"](p, yaw, pitch, roll, s), want, atol=1e-12)
    for axis, f in zip("xyz", (A["rotation_x"], A["rotation_y"], A["rotation_z"])):
        q = vrmath.quat_from_axis_angle(np.eye(3)["xyz".index(axis)], yaw)
        assert np.allclose(f(yaw), vrmath.rotation_matrix_4x4(q), atol=1e-12)


# --- ps0a: projections ----------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(st.floats(0.01, 3.1), st.floats(0.2, 5), st.floats(0.001, 1), st.floats(1.5, 1e4))
def test_perspective_is_vtk_cameras_and_vrmaths(fovy, aspect, near, far_factor):
    far = near * far_factor
    want = vtk_perspective(fovy, aspect, near, far)
    assert np.allclose(A["perspective"](fovy, aspect, near, far), want, rtol=1e-9, atol=1e-9)
    assert np.allclose(vrmath.perspective(fovy, aspect, near, far), want, rtol=1e-9, atol=1e-9)
    # the notebook's least-squares reference: well conditioned for sane frusta only
    if far_factor < 1e3 and fovy > 0.05:
        assert np.allclose(A["reference_perspective"](fovy, aspect, near, far), want, rtol=1e-6, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.1, 10), st.floats(0.2, 5), st.floats(0.01, 5), st.floats(0.1, 100))
def test_orthographic_is_vtk_parallel_camera(h, aspect, near, depth):
    far = near + depth
    want = vtk_parallel(h, aspect, near, far)
    for f in (A["orthographic"], vrmath.orthographic, A["reference_orthographic"]):
        assert np.allclose(f(-h * aspect, h * aspect, -h, h, near, far), want, atol=1e-9)


def test_perspective_rejects_degrees_like_vrmath():
    for f in (A["perspective"], vrmath.perspective):
        with pytest.raises(ValueError):
            f(60.0, 1.0, 0.1, 10.0)


@settings(max_examples=40, deadline=None)
@given(st.floats(-1, 0.5), st.floats(0.1, 2), st.floats(-1, 0.5), st.floats(0.1, 2), st.floats(0.01, 1),
       st.floats(2, 500))
def test_frustum_is_vtks_off_axis_projection(l, w, b, h, near, far_factor):
    l, r, b, t = l * near, (l + w) * near, b * near, (b + h) * near
    _, want = vtk_off_axis(0.0, (l, r), (b, t), near, near, near * far_factor)
    assert np.allclose(A["frustum"](l, r, b, t, near, near * far_factor), want, atol=1e-9)
    assert np.allclose(A["reference_frustum"](l, r, b, t, near, near * far_factor), want, atol=1e-6)


def _hmd_screen(side: str, g: dict) -> tuple[float, tuple, tuple, float]:
    """Where the virtual image of one eye's half of the screen is (head coordinates), by
    ray geometry: the lens magnifies about its own axis (an independent derivation)."""
    f, d = g["focal_length"], g["lens_to_screen"]
    image = 1.0 / (1.0 / d - 1.0 / f)                 # thin lens: 1/d - 1/d' = 1/f, virtual image
    m = image / d                                     # upright, magnified by d'/d
    lens = (-1 if side == "left" else 1) * g["ipd"] / 2
    edges = sorted([-g["screen_width"] / 2 if side == "left" else g["screen_width"] / 2, 0.0])
    xs = tuple(lens + m * (x - lens) for x in edges)
    ys = (-m * g["screen_height"] / 2, m * g["screen_height"] / 2)
    return lens, xs, ys, image + g["eye_relief"]


@settings(max_examples=40, deadline=None)
@given(st.floats(0.055, 0.075), st.floats(0.09, 0.16), st.floats(0.05, 0.09), st.floats(0.03, 0.06),
       st.floats(0.6, 0.98), st.floats(0.005, 0.03), st.floats(0.01, 0.5), st.sampled_from(["left", "right"]))
def test_eye_frustum_and_view_are_vtks_off_axis_camera(ipd, width, height, focal, ratio, relief, near, side):
    g = dict(ipd=ipd, screen_width=width, screen_height=height, focal_length=focal,
             lens_to_screen=focal * ratio, eye_relief=relief)
    lens, xs, ys, distance = _hmd_screen(side, g)
    want_view, want_proj = vtk_off_axis(lens, xs, ys, distance, near, 100.0)
    got = A["frustum"](*A["eye_frustum"](side, near, **g), near, 100.0)
    assert np.allclose(got, want_proj, rtol=1e-9, atol=1e-9)
    assert np.allclose(A["eye_view_matrix"](side, np.eye(4), ipd), want_view, atol=1e-12)
    _, ref = A["reference_off_axis"](lens, xs, ys, distance, near, 100.0)
    assert np.allclose(ref, want_proj, rtol=1e-6, atol=1e-6)


def test_the_headset_in_the_notebook_is_plausible():
    """The HMD geometry of the set-up cell gives a headset-like eye: about 75 deg wide and
    80 deg high, and a frustum that is asymmetric (the outer side wider)."""
    l, r, b, t = A["eye_frustum"]("left", 1.0, **A["HMD"])
    horizontal = math.degrees(math.atan(-l) + math.atan(r))
    vertical = math.degrees(2 * math.atan(t))
    assert 65 < horizontal < 100 and 70 < vertical < 110, (horizontal, vertical)
    assert -l > 1.02 * r


def test_mvp_scene_draws_the_students_matrices():
    """The closing cell's MVPScene with the solution's matrices shows what vrmath's shows."""
    from vrmath import viz
    ours = viz.MVPScene(window_size=(320, 160))
    theirs = viz.MVPScene(window_size=(320, 160), view=A["view_matrix"], projection=A["perspective"],
                          model=lambda position, yaw, scale: A["model_matrix"](position, yaw, 0.0, 0.0, scale))
    try:
        for values in [dict(yaw=0.0, pitch=0.0, roll=0.0, x=0.0), dict(yaw=40.0, pitch=-10.0, roll=30.0, x=0.5)]:
            ours.set_values(**values)
            theirs.set_values(**values)
            for a, b in zip(ours.matrices(), theirs.matrices()):
                assert np.allclose(a, b)
            assert np.allclose(ours.ndc("blue box"), theirs.ndc("blue box"))
    finally:
        ours.close()
        theirs.close()


# --- ps0b: flatland ---------------------------------------------------------------------------
def test_flatland_solutions_are_vrmaths():
    r = np.random.default_rng(7)
    n = 500
    truth = np.cumsum(r.normal(0, 0.05, n))            # wanders past +-pi: the seam is crossed
    dts = r.uniform(0.002, 0.02, n)
    omega = np.diff(np.r_[0.0, truth]) / dts + r.normal(0, 0.1, n)
    accel = B["at_rest"](truth) * r.uniform(0.5, 2, (n, 1)) + r.normal(0, 0.5, (n, 2))
    F = vrmath.fusion
    assert np.abs(truth).max() > np.pi
    assert np.allclose(B["flatland_integrate_gyro"](omega, dts, 0.3), F.flatland_integrate_gyro(omega, dts, 0.3))
    assert np.allclose(B["flatland_accel_angle"](accel), F.flatland_accel_angle(accel))
    for theta0 in (None, 0.4):
        assert np.allclose(B["flatland_complementary_filter"](omega, accel, dts, 0.97, theta0),
                           F.flatland_complementary_filter(omega, accel, dts, 0.97, theta0), atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.floats(0.0, 0.9999), st.floats(1e-5, 0.1))
def test_time_constant_is_the_decay_of_an_error(alpha, dt):
    """tau from the decay itself: the error alpha^k of a filter at rest, fitted to exp(-t/tau)
    in the limit of small steps, -dt / log(alpha), agrees with alpha dt / (1 - alpha) to first
    order, and alpha_from_time_constant inverts time_constant exactly."""
    tau = B["time_constant"](alpha, dt)
    assert np.isclose(B["alpha_from_time_constant"](tau, dt), alpha, atol=1e-12)
    if alpha > 0.99:
        assert np.isclose(tau, -dt / math.log(alpha), rtol=0.01)


def test_the_notebooks_linear_filter_oracle_is_the_filter():
    """ps0b's hidden tests use scipy's lfilter as the oracle of the filter; away from the seam
    it is vrmath's flatland filter."""
    r = np.random.default_rng(3)
    n = 300
    omega, dts = r.normal(0, 0.5, n), r.uniform(0.005, 0.01, n)
    accel = B["at_rest"](0.3 * np.sin(np.arange(n) / 20)) + r.normal(0, 0.3, (n, 2))
    want = vrmath.fusion.flatland_complementary_filter(omega, accel, dts, 0.95, 0.1)
    got = B["linear_filter"](omega, np.arctan2(-accel[:, 1], accel[:, 0]), dts, 0.95, 0.1)
    assert np.allclose(got, want, atol=1e-12)
