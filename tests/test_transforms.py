"""4x4 matrices of the MVP pipeline, against VTK's camera and closed forms."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

import vrmath as vm
from strategies import unit_quat

vec3 = hnp.arrays(np.float64, 3, elements=st.floats(-10, 10, width=64))


def vtk_matrix(m) -> np.ndarray:
    return np.array([[m.GetElement(r, c) for c in range(4)] for r in range(4)])


def vtk_camera(eye, target, up):
    from vtkmodules.vtkRenderingCore import vtkCamera

    cam = vtkCamera()
    cam.SetPosition(*eye)
    cam.SetFocalPoint(*target)
    cam.SetViewUp(*up)
    return cam


@given(vec3, vec3)
def test_translation_and_scaling(t, p):
    P = np.append(p, 1.0)
    assert_allclose(vm.translation(t) @ P, np.append(p + t, 1.0))
    assert_allclose(vm.scaling(t) @ P, np.append(p * t, 1.0))
    assert_allclose(vm.scaling(2.5) @ P, np.append(2.5 * p, 1.0))
    assert vm.translation(np.zeros((2, 5, 3))).shape == (2, 5, 4, 4)


@given(unit_quat(), vec3)
def test_rotation_matrix_4x4_from_quat_or_matrix(q, p):
    R = Rotation.from_quat(np.roll(q, -1)).as_matrix()
    M = vm.rotation_matrix_4x4(q)
    assert_allclose(M @ np.append(p, 1.0), np.append(R @ p, 1.0), atol=1e-12)
    assert_allclose(vm.rotation_matrix_4x4(R), M, atol=1e-14)


@given(vec3, st.floats(-np.pi, np.pi), st.floats(-1.5, 1.5), st.floats(-np.pi, np.pi), vec3)
def test_view_matrix_inverts_the_head_pose(eye, yaw, pitch, roll, p):
    M = vm.view_matrix(eye, yaw, pitch, roll)
    # the head's pose: Ry(yaw) Rx(pitch) Rz(roll), i.e. intrinsic YXZ, then placed at eye
    head = Rotation.from_euler("YXZ", [yaw, pitch, roll])
    expected = head.inv().apply(p - eye)
    assert_allclose(M @ np.append(p, 1.0), np.append(expected, 1.0), atol=1e-10)
    # and it is R T(-eye) with R = Rz(-roll) Rx(-pitch) Ry(-yaw), as on the slide
    R = vm.rotation_matrix_4x4(vm.euler_to_quat([-roll, -pitch, -yaw], "ZXY"))
    assert_allclose(M, R @ vm.translation(-eye), atol=1e-12)


@given(vec3, vec3, vec3)
def test_look_at_matches_vtk_camera(eye, target, up):
    f = target - eye
    assume(np.linalg.norm(f) > 1e-3 and np.linalg.norm(up) > 1e-3)
    assume(np.linalg.norm(np.cross(f / np.linalg.norm(f), up / np.linalg.norm(up))) > 1e-3)
    cam = vtk_camera(eye, target, up)
    cam.OrthogonalizeViewUp()
    assert_allclose(vm.look_at(eye, target, up), vtk_matrix(cam.GetViewTransformMatrix()),
                    atol=1e-9)


def test_look_at_default_camera():
    # a camera at +Z looking at the origin with Y up: the identity rotation
    M = vm.look_at([0, 0, 5], [0, 0, 0])
    assert_allclose(M, vm.translation([0, 0, -5]), atol=1e-15)


@pytest.mark.parametrize("fovy_deg,aspect,near,far", [(60, 1.5, 0.1, 100), (90, 1, 1, 10),
                                                      (30, 0.5, 2, 3), (120, 16 / 9, 0.01, 1e4)])
def test_perspective_matches_vtk_camera(fovy_deg, aspect, near, far):
    cam = vtk_camera([0, 0, 0], [0, 0, -1], [0, 1, 0])
    cam.SetViewAngle(fovy_deg)          # VTK's API takes degrees
    cam.SetClippingRange(near, far)
    ref = vtk_matrix(cam.GetProjectionTransformMatrix(aspect, -1, 1))
    assert_allclose(vm.perspective(np.radians(fovy_deg), aspect, near, far), ref, rtol=1e-12,
                    atol=1e-12)


def test_perspective_maps_near_and_far_to_clip_bounds():
    P = vm.perspective(np.radians(70), 1.3, 0.5, 20.0)
    for z, ndc in [(-0.5, -1.0), (-20.0, 1.0)]:
        c = P @ [0.1, -0.2, z, 1.0]
        assert_allclose(c[2] / c[3], ndc, atol=1e-12)
        assert_allclose(c[3], -z)          # w_clip is the distance along -Z


@given(st.floats(-5, 5), st.floats(0.1, 5), st.floats(-5, 5), st.floats(0.1, 5),
       st.floats(0.01, 5), st.floats(0.1, 50))
def test_orthographic_maps_box_to_cube(l, w, b, h, n, d):
    r, t, f = l + w, b + h, n + d
    M = vm.orthographic(l, r, b, t, n, f)
    for x, y, z, ex, ey, ez in [(l, b, -n, -1, -1, -1), (r, t, -f, 1, 1, 1)]:
        assert_allclose(M @ [x, y, z, 1.0], [ex, ey, ez, 1.0], atol=1e-9)


def test_mvp_chain_puts_a_point_in_front_of_the_viewer_on_screen():
    model = vm.translation([0, 1.6, -3]) @ vm.rotation_matrix_4x4(
        vm.quat_from_axis_angle([0, 1, 0], 0.5))
    view = vm.view_matrix([0, 1.6, 0], 0.0, 0.0, 0.0)
    proj = vm.perspective(np.radians(90), 1.0, 0.1, 10)
    clip = proj @ view @ model @ [0, 0, 0, 1]
    ndc = clip[:3] / clip[3]
    assert_allclose(ndc[:2], 0.0, atol=1e-12)    # straight ahead: the centre of the screen
    assert -1 < ndc[2] < 1
