"""vrmath.viz: scenes render real pictures, react to their controls, and do the right maths.

Pictures are judged by pixel statistics (not blank, not black, not noise, and changed
by a control); the maths behind the scenes is checked against scipy.
"""
from __future__ import annotations

import io
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image
from scipy.spatial.transform import Rotation

import vrmath
from vrmath import viz
from vrmath.viz import EulerScene, InterpolationScene, frame_stats

SEQS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "xyz", "xzy", "yxz", "yzx", "zxy", "zyx",
        "XYX", "YZY", "zxz"]


def assert_good_frame(img: np.ndarray, what: str) -> dict:
    """A frame a student can use: mostly background, but a real, smooth picture."""
    s = frame_stats(img)
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3, what
    assert 0.3 < s["background"] < 0.97, f"{what}: background fraction {s['background']:.3f}"
    assert s["black"] < 0.05, f"{what}: {s['black']:.1%} black pixels"
    assert s["std"] > 10, f"{what}: almost uniform (std {s['std']:.1f})"
    assert s["roughness"] < 25, f"{what}: looks like noise (roughness {s['roughness']:.1f})"
    assert s["colors"] > 200, f"{what}: only {s['colors']:.0f} colours"
    return s


def changed_fraction(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean(np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 24))


# --------------------------------------------------------------------------------------
# frame statistics themselves
# --------------------------------------------------------------------------------------
def test_frame_stats_tell_blank_black_and_noise_apart():
    rng = np.random.default_rng(0)
    white = np.full((60, 80, 3), 255, np.uint8)
    black = np.zeros((60, 80, 3), np.uint8)
    noise = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    assert frame_stats(white)["background"] == 1.0 and frame_stats(white)["std"] == 0.0
    assert frame_stats(black)["black"] == 1.0
    # uniform noise: E|X - Y| of two greys (means of 3 uniforms) is about 50
    assert frame_stats(noise)["roughness"] > 40
    assert frame_stats(noise)["colors"] > 4000
    with pytest.raises(ValueError, match="img must have shape"):
        frame_stats(np.zeros((4, 4)))


# --------------------------------------------------------------------------------------
# the Euler / quaternion scene
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def euler():
    s = EulerScene(window_size=(480, 240))
    yield s
    s.close()


def test_euler_scene_renders_and_reacts_to_each_euler_slider(euler, tmp_path):
    euler.set_values(e0=30.0, e1=20.0, e2=10.0, az=0.0, el=90.0, angle=0.0)
    before = euler.screenshot()
    assert before.shape == (240, 480, 3)
    assert_good_frame(before, "Euler scene")
    Image.fromarray(before).save(tmp_path / "euler.png")
    for name in ("e0", "e1", "e2"):
        old = euler.widgets[name].value
        euler.widgets[name].value = old + 40.0       # the widget's own value setter
        after = euler.screenshot()
        assert_good_frame(after, f"Euler scene after {name}")
        assert changed_fraction(before, after) > 0.01, f"{name} did not change the picture"
        euler.widgets[name].value = old
        assert changed_fraction(before, euler.screenshot()) < 0.002, "not back where it was"


def test_axis_angle_sliders_move_only_the_right_viewport(euler):
    euler.set_values(e0=30.0, e1=20.0, e2=10.0, az=0.0, el=90.0, angle=0.0)
    before = euler.screenshot()
    euler.widgets["angle"].value = 120.0
    after = euler.screenshot()
    w = before.shape[1] // 2
    assert changed_fraction(before[:, :w], after[:, :w]) < 0.002
    assert changed_fraction(before[:, w:], after[:, w:]) > 0.01


def test_match_reaches_the_euler_target_by_one_rotation(euler):
    angles_deg = [70.0, -35.0, 120.0]
    euler.set_values(e0=angles_deg[0], e1=angles_deg[1], e2=angles_deg[2], angle=0.0)
    euler.widgets["match"].click()
    axis, angle = euler.axis_angle()
    target = Rotation.from_euler("YXZ", angles_deg, degrees=True)   # scipy: upper = intrinsic
    reached = Rotation.from_rotvec(axis * angle)
    # the match sets the sliders to exact values (their 1 degree step is for the keys)
    assert np.degrees((target.inv() * reached).magnitude()) < 1.0
    assert "off the target" in euler.readouts["qinfo"]


def test_gimbal_lock_is_visible_in_the_rings(euler):
    """At pitch 90 deg the outer and inner rings lie in one plane; elsewhere they do not."""
    def ring_normal(name):
        mesh = euler.meshes[name]
        p = np.asarray(mesh.points)
        torus = p[np.asarray(mesh.point_data["ring"]) == 1]  # the ring, not its axle or pivots
        assert len(torus) > 100
        return np.linalg.svd(torus - torus.mean(0))[2][-1]  # least-variance direction

    euler.set_values(e0=25.0, e1=90.0, e2=40.0)
    assert abs(ring_normal("ring0") @ ring_normal("ring2")) > 0.999
    # each ring's pivots lie on its own axis, where the ring outside it holds it
    for r in range(3):
        mesh = euler.meshes[f"ring{r}"]
        pins = np.asarray(mesh.points)[np.asarray(mesh.point_data["ring"]) == 0]
        reach = np.linalg.norm(pins, axis=1)
        far = pins[reach > reach.max() - 0.05]
        axis = ring_normal(f"ring{r}")
        assert np.allclose(np.abs(far @ axis), np.linalg.norm(far, axis=1), rtol=0.05)
    assert "LOCKED" in euler.readouts["margin"]
    euler.set_values(e1=45.0)
    assert abs(ring_normal("ring0") @ ring_normal("ring2")) < 0.8
    assert "LOCKED" not in euler.readouts["margin"]
    assert euler.readouts["margin"].startswith("gimbal lock margin: 45.0 deg")


def test_update_writes_into_the_same_vtk_arrays(euler):
    mesh = euler.meshes["quat"]
    def normals_ptr():
        return mesh.GetPointData().GetArray("Normals").GetVoidPointer(0)

    nptr = normals_ptr()
    ptr = mesh.GetPoints().GetData().GetVoidPointer(0)
    new = np.asarray(mesh.points) + [0.0, 0.5, 0.0]
    euler.update("quat", new, np.asarray(mesh.point_data["Normals"]))
    assert mesh is euler.meshes["quat"]
    assert mesh.GetPoints().GetData().GetVoidPointer(0) == ptr
    assert normals_ptr() == nptr
    assert np.allclose(mesh.points, new)
    with pytest.raises(ValueError, match=r"points must have shape \(\d+, 3\)"):
        euler.update("quat", new[:10])
    euler.refresh()


def test_show_picks_a_backend(euler, monkeypatch):
    from IPython.display import Image as IPImage

    monkeypatch.delenv("VRMATH_VIZ_BACKEND", raising=False)
    static = euler.show()                       # no kernel in pytest: a static PNG
    assert isinstance(static, IPImage) and static.data[:8] == b"\x89PNG\r\n\x1a\n"
    monkeypatch.setenv("VRMATH_VIZ_BACKEND", "widget")
    box = euler.show()
    image = box.children[0]
    assert image.format == "jpeg" and "vrmath-scene" in image._dom_classes
    rotatable = euler.show("html")             # vtk.js, for the mouse, without a kernel
    assert "<iframe srcdoc=" in rotatable.data and "vtk" in rotatable.data.lower()
    with pytest.raises(ValueError, match="backend must be one of"):
        euler.show("trame")


def test_live_image_follows_the_slider(euler):
    box = euler.widget()
    image = box.children[0]
    frames = []
    for v in (0.0, 60.0):
        euler.widgets["e0"].value = v
        frames.append(np.asarray(Image.open(io.BytesIO(image.value)).convert("RGB")))
    assert_good_frame(frames[1], "live JPEG frame")
    assert changed_fraction(frames[0], frames[1]) > 0.01


def test_dragging_the_live_image_turns_the_camera_under_the_mouse():
    s = EulerScene(window_size=(480, 240))
    try:
        box = s.widget()
        assert s._events is not None and s._events.source is box.children[0]
        assert {"mousemove", "mouseup"} <= set(s._events.watched_events)
        left, right = (r.GetActiveCamera() for r in s.plotter.renderers)
        left.OrthogonalizeViewUp()       # (a turn about it then keeps it: turns compose)
        pos0, up0, right0 = np.array(left.GetPosition()), np.array(left.GetViewUp()), right.GetPosition()
        focal = np.array(left.GetFocalPoint())
        frame0, frames0, values0 = box.children[0].value, s._frames, dict(s.rendered_values)
        # moving without a button, or a click, does nothing
        for e in [{"type": "mousemove", "buttons": 0, "relativeX": 50, "relativeY": 100},
                  {"type": "mousemove", "buttons": 0, "relativeX": 90, "relativeY": 100},
                  {"type": "mousedown", "buttons": 1, "relativeX": 90, "relativeY": 100}]:
            s._on_mouse(e)
        assert np.allclose(left.GetPosition(), pos0) and s._frames == frames0
        # a drag of 50 px to the right in the left viewport: an azimuth of -0.4 * 50 deg
        for x in (60, 80, 100, 110):
            s._on_mouse({"type": "mousemove", "buttons": 1, "relativeX": x, "relativeY": 100})
        s._on_mouse({"type": "mouseup", "buttons": 0, "relativeX": 110, "relativeY": 100})
        angle = np.radians(-s.DRAG_DEG_PER_PIXEL * 50)
        want = focal + Rotation.from_rotvec(angle * up0 / np.linalg.norm(up0)).apply(pos0 - focal)
        np.testing.assert_allclose(left.GetPosition(), want, atol=1e-9)
        assert right.GetPosition() == right0                 # the other viewport stays
        assert s._frames == frames0 + 3 and s.rendered_values == values0   # no re-apply
        frame = np.asarray(Image.open(io.BytesIO(box.children[0].value)).convert("RGB"))
        assert_good_frame(frame, "after a drag")
        assert changed_fraction(np.asarray(Image.open(io.BytesIO(frame0)).convert("RGB")), frame) > 0.01
        # a new drag starts where the button goes down again: no jump from the old one
        s._on_mouse({"type": "mousemove", "buttons": 1, "relativeX": 400, "relativeY": 20})
        assert s._frames == frames0 + 3
        s._on_mouse({"type": "mousemove", "buttons": 1, "relativeX": 400, "relativeY": 40})
        assert not np.allclose(right.GetPosition(), right0)   # a drag over the right one
    finally:
        s.close()


def test_export_html_is_self_contained(euler, tmp_path):
    path = tmp_path / "scene.html"
    euler.export_html(path)
    html = path.read_text(errors="replace")
    assert path.stat().st_size > 100_000 and "vtk" in html.lower()
    import re

    assert not re.findall(r"<(?:script|link)[^>]+(?:src|href)=[\"']https?://", html)


def test_bad_sequence_is_refused():
    with pytest.raises(ValueError, match="seq must be three axis letters"):
        EulerScene(seq="XXY")


# --------------------------------------------------------------------------------------
# the maths the scenes show, against scipy
# --------------------------------------------------------------------------------------
angle = st.floats(-np.pi, np.pi, allow_nan=False)


@settings(max_examples=60)
@given(a=st.tuples(angle, angle, angle), seq=st.sampled_from(SEQS))
def test_gimbal_rings_compose_to_the_euler_rotation(a, seq):
    rings = viz.gimbal_orientations(a, seq)
    assert np.allclose(vrmath.quat_norm(rings), 1.0)
    # the innermost ring carries the object: it is the whole Euler rotation (scipy)
    R = Rotation.from_euler(seq, a).as_matrix()
    assert np.allclose(vrmath.quat_to_matrix(rings[2]), R, atol=1e-9)
    # the outermost ring turns about a fixed world axis by one of the angles
    if seq.isupper():
        outer = Rotation.from_euler(seq[0], a[0])
    else:
        outer = Rotation.from_euler(seq[2], a[2])
    assert np.allclose(vrmath.quat_to_matrix(rings[0]), outer.as_matrix(), atol=1e-9)


@settings(max_examples=60)
@given(az=angle, el=st.floats(-np.pi / 2, np.pi / 2))
def test_axis_from_angles_is_a_unit_vector_with_that_elevation(az, el):
    u = viz.axis_from_angles(az, el)
    assert np.isclose(np.linalg.norm(u), 1.0)
    assert np.isclose(u[1], np.sin(el), atol=1e-12)
    assert np.isclose(np.hypot(u[0], u[2]), np.cos(el), atol=1e-12)


def test_slerp_nose_path_is_a_circle_about_one_axis_at_constant_speed_and_euler_is_not():
    q0 = vrmath.euler_to_quat([-0.9, 0.15, 0.0], "YXZ")
    q1 = vrmath.euler_to_quat([2.2, 1.05, 1.3], "YXZ")
    t = np.linspace(0, 1, 41)
    paths = viz.interpolation_paths(q0, q1, t, "YXZ")
    total = (vrmath.to_scipy(q0).inv() * vrmath.to_scipy(q1)).magnitude()
    for m, q in paths.items():
        assert np.allclose(vrmath.quat_to_matrix(q[0]), vrmath.to_scipy(q0).as_matrix())
        assert np.allclose(vrmath.quat_to_matrix(q[-1]), vrmath.to_scipy(q1).as_matrix())
    nose = {m: vrmath.quat_rotate(q, [0.0, 0.0, -1.0]) for m, q in paths.items()}
    # slerp turns about one fixed world axis (that of q1 q0*): the nose moves on a circle
    # about that axis, so its points lie in a plane perpendicular to it.
    axis = Rotation.from_matrix(vrmath.to_scipy(q1).as_matrix()
                                @ vrmath.to_scipy(q0).as_matrix().T).as_rotvec()
    for m in ("slerp", "nlerp"):
        assert np.ptp(nose[m] @ axis) < 1e-9, m
        centred = nose[m] - nose[m].mean(axis=0)
        assert np.linalg.svd(centred, compute_uv=False)[2] < 1e-9
    # linear Euler-angle interpolation leaves that plane
    centred = nose["Euler"] - nose["Euler"].mean(axis=0)
    assert np.linalg.svd(centred, compute_uv=False)[2] > 0.02
    _, w = viz.angular_speed(paths["slerp"], t)
    assert np.allclose(w, total, rtol=1e-6)
    _, wn = viz.angular_speed(paths["nlerp"], t)
    assert wn.max() / wn.min() > 1.2 and wn[len(wn) // 2] > w[0]    # fastest in the middle
    with pytest.raises(ValueError, match="t must be increasing"):
        viz.angular_speed(paths["slerp"], t[::-1])


# --------------------------------------------------------------------------------------
# the interpolation scene
# --------------------------------------------------------------------------------------
def test_interpolation_scene_renders_and_follows_t(tmp_path):
    s = InterpolationScene(window_size=(450, 300))
    try:
        s.set_values(t=0.1)
        a = s.screenshot()
        assert_good_frame(a, "interpolation scene")
        Image.fromarray(a).save(tmp_path / "interp.png")
        s.widgets["t"].value = 0.8
        b = s.screenshot()
        assert_good_frame(b, "interpolation scene at t = 0.8")
        assert changed_fraction(a, b) > 0.005
        assert s.readouts["t"] == "t = 0.80"
        # the markers sit on the sphere where each method's nose points
        now = s.orientations(0.8)
        for m in now:
            centre = np.asarray(s.meshes[f"now_{m}"].points).mean(axis=0)
            r = s.marker_radius[m]
            assert 1.0 <= r <= 1.1
            assert np.allclose(centre, r * vrmath.quat_rotate(now[m], [0, 0, -1]), atol=1e-3)
    finally:
        s.close()


def test_png_export_for_static_pages(euler, tmp_path):
    path = tmp_path / "frame.png"
    euler.save_png(path)
    img = np.asarray(Image.open(path).convert("RGB"))
    assert img.shape == (240, 480, 3) and os.path.getsize(path) > 5_000
    assert_good_frame(img, "saved PNG")


# --------------------------------------------------------------------------------------
# the MVP scene
# --------------------------------------------------------------------------------------
def test_mvp_scene_projects_like_the_closed_form_and_reacts_to_the_head(tmp_path):
    s = viz.MVPScene(window_size=(480, 240))
    try:
        s.set_values(yaw=0.0, pitch=0.0, roll=0.0, x=0.0, fov=60.0)
        a = s.screenshot()
        assert_good_frame(a, "MVP scene")
        Image.fromarray(a).save(tmp_path / "mvp.png")
        # a point d metres straight ahead and h below the eye: x_ndc = 0,
        # y_ndc = -h cot(fov / 2) / d (perspective by hand)
        eye, V, P = s.matrices()
        clip = P @ V @ np.array([0.0, eye[1] - 0.6, -8.0, 1.0])
        assert np.allclose(viz.clip_to_ndc(clip)[:2], [0.0, -0.6 / np.tan(np.pi / 6) / 8.0])
        x0 = s.ndc("blue box")[:, 0].mean()
        s.widgets["yaw"].value = 20.0         # head turns left: the world slides right
        b = s.screenshot()
        assert s.ndc("blue box")[:, 0].mean() > x0 + 0.2
        assert changed_fraction(a, b) > 0.01
        assert_good_frame(b, "MVP scene after yaw")
        s.widgets["roll"].value = 30.0        # the box's top edge tilts the other way
        ndc = s.ndc("blue box")
        assert np.isfinite(ndc).all()
    finally:
        s.close()


def _clip_oracle_inside(c):
    """Inside the view volume, written out plane by plane (independent of CLIP_PLANES)."""
    x, y, z, w = c[..., 0], c[..., 1], c[..., 2], c[..., 3]
    return (np.abs(x) <= w) & (np.abs(y) <= w) & (np.abs(z) <= w) & (w > 0)


clip_coord = st.floats(-3.0, 3.0, allow_nan=False, width=32)


@settings(max_examples=150, deadline=None)
@given(tri=st.lists(st.tuples(clip_coord, clip_coord, clip_coord, st.floats(-1.0, 3.0, width=32)),
                    min_size=3, max_size=3))
def test_clipped_triangle_is_exactly_the_part_inside_the_view_volume(tri):
    """Oracle: sample the triangle by barycentric coordinates, keep what is inside."""
    from vrmath.viz.mvp import clip_triangles

    T = np.array(tri, dtype=np.float64)
    sv = np.linalg.svd(T, compute_uv=False)
    if sv[2] < 1e-3 * max(sv[0], 1e-12):
        return                                  # (nearly) degenerate: no area to compare
    pts, polys, parent = clip_triangles(T, [[0, 1, 2]])
    assert len(polys) == len(parent) <= 1
    rng = np.random.default_rng(0)
    b = rng.dirichlet([1.0, 1.0, 1.0], 20000)
    inside = _clip_oracle_inside(b @ T)
    if not polys:
        assert inside.mean() < 0.002
        return
    poly = pts[polys[0]]
    # every vertex is inside the volume (w > 0) and on the triangle
    x, y, z, w = poly.T
    assert (w > 0).all()
    assert (np.abs(poly[:, :3]) <= w[:, None] * (1 + 1e-9) + 1e-12).all()
    bary, *_ = np.linalg.lstsq(T.T, poly.T, rcond=None)
    assert np.allclose(bary.T @ T, poly, atol=1e-9)
    assert (bary > -1e-7).all() and np.allclose(bary.sum(axis=0), 1.0)
    # its area (in the triangle's barycentric plane) is the share of samples inside
    u, v = bary[1], bary[2]
    area = 0.5 * abs(np.dot(u, np.roll(v, -1)) - np.dot(v, np.roll(u, -1)))
    assert abs(area / 0.5 - inside.mean()) < 0.02, (area / 0.5, inside.mean())


def test_clip_triangles_keeps_inside_drops_outside_and_checks_its_arguments():
    from vrmath.viz.mvp import clip_triangles

    c = np.array([[0, 0, 0, 1], [0.5, 0, 0, 1], [0, 0.5, 0, 1],      # inside
                  [2, 2, 0, 1], [3, 2, 0, 1], [2, 3, 0, 1],          # off to the right
                  [0, 0, 0, -1], [0.1, 0, 0, -1], [0, 0.1, 0, -1]],  # behind the eye
                 dtype=np.float64)
    pts, polys, parent = clip_triangles(c, [[0, 1, 2], [3, 4, 5], [6, 7, 8]])
    assert parent.tolist() == [0] and polys[0].tolist() == [0, 1, 2]
    with pytest.raises(ValueError, match="triangles: vertex index out of range: triangle 0 refers "
                                         "to vertex 9, but there are 9 vertices"):
        clip_triangles(c, [[0, 1, 9]])
    with pytest.raises(TypeError, match="triangles must be integers, got dtype float64"):
        clip_triangles(c, [[0.0, 1.0, 2.0]])


def _saturated(img):
    a = img.astype(int)
    return (a.max(axis=2) - a.min(axis=2)) > 60


def test_mvp_scene_draws_nothing_outside_the_screen():
    """Yaw 40, roll 30 deg: the red and blue boxes cross the screen's edge; the right
    view shows only their parts inside [-1, 1]^2 (the boxes are strongly coloured,
    the screen, its edge and the text are not)."""
    s = viz.MVPScene(window_size=(480, 240))
    try:
        s.set_values(yaw=40.0, pitch=0.0, roll=30.0, x=0.0, fov=60.0)
        right = s.screenshot()[:, 240:]
        # the screen [-1, 1]^2 in a viewport of half-height parallel_scale = 1.25
        lo, hi = int(120 - 96) - 2, int(120 + 96) + 2
        outside = np.ones(right.shape[:2], bool)
        outside[lo:hi, lo:hi] = False
        assert _saturated(right)[~outside].mean() > 0.02, "no box on the screen at all?"
        assert _saturated(right)[outside].sum() == 0
        # the blue box really crosses the edge: some of its vertices are off screen
        ndc = s.ndc("blue box")
        assert (np.abs(ndc[:, :2]) > 1).any() and (np.abs(ndc[:, :2]) < 1).all(axis=1).any()
        assert s.readouts["info"] == "0 of 4 objects wholly on screen"
    finally:
        s.close()


def test_mvp_scene_takes_matrices_from_outside():
    """An exercise passes the student's functions or matrices; the scene uses them."""
    calls = []

    def my_view(eye, yaw, pitch, roll):
        calls.append((eye.tolist(), yaw, pitch, roll))
        return vrmath.view_matrix(eye, yaw, pitch, roll)

    ortho = vrmath.orthographic(-3.0, 3.0, -3.0, 3.0, 0.1, 20.0)
    moved = vrmath.translation([0.0, 1.6, -3.0])
    s = viz.MVPScene(window_size=(320, 160), view=my_view, projection=ortho,
                     model={"red box": moved})
    try:
        s.set_values(yaw=20.0, pitch=-10.0, roll=5.0, x=0.5)
        assert calls[-1][0] == [0.5, 1.6, 0.0]
        assert np.allclose(calls[-1][1:], np.radians([20.0, -10.0, 5.0]))
        eye, V, P = s.matrices()
        assert np.allclose(P, ortho)
        box = s.local["red box"]
        by_hand = np.c_[box, np.ones(len(box))] @ (ortho @ V @ moved).T
        assert np.allclose(s.ndc("red box"), by_hand[:, :3] / by_hand[:, 3:])
        assert np.allclose(s.models["red box"], moved)
        # orthographic: the view volume is a box, its edges parallel, 6 m by 6 m
        vol = s.view_volume(depth=4.0)
        edges = vol[4:] - vol[:4]
        assert np.allclose(np.cross(edges[0], edges[1:]), 0.0, atol=1e-9)
        assert np.isclose(np.linalg.norm(vol[1] - vol[0]), 6.0)
        # a projection function is called with the slider's field of view
        seen = []
        s.set_matrices(projection=lambda fovy, aspect, near, far:
                       seen.append(fovy) or vrmath.perspective(fovy, aspect, near, far))
        s.set_values(fov=75.0)
        assert np.isclose(seen[-1], np.radians(75.0))
        with pytest.raises(ValueError, match=r"projection must have shape \(4, 4\), got shape \(3, 3\)"):
            s.set_matrices(projection=np.eye(3))
        with pytest.raises(ValueError, match="model: unknown objects"):
            s.set_matrices(model={"teapot": np.eye(4)})
        s.set_matrices(view=lambda *a: np.full((4, 4), np.nan))
    except ValueError as e:
        assert "view(eye, yaw, pitch, roll) must be finite" in str(e)
    else:
        pytest.fail("a view function returning NaN was accepted")
    finally:
        s.close()


# --------------------------------------------------------------------------------------
# skinning and blend shapes
# --------------------------------------------------------------------------------------
def test_skinning_scene_lbs_candy_wrapper_against_the_closed_form(tmp_path):
    s = viz.SkinningScene(window_size=(480, 220), n_around=48, n_along=80)
    try:
        s.set_values(bend=0.0, twist=0.0, lift=0.0)
        a = s.screenshot()
        assert_good_frame(a, "skinning scene")
        r = s.arm.radius
        assert np.isclose(s.elbow_radius("lbs"), r, rtol=1e-3)
        # a 50/50 vertex of a joint twisted by theta: LBS at r cos(theta / 2), DQS at r
        for twist in (90.0, 150.0):
            s.widgets["twist"].value = twist
            expected = r * np.cos(np.radians(twist) / 2)
            assert np.isclose(s.elbow_radius("lbs"), expected, rtol=0.01), twist
            assert np.isclose(s.elbow_radius("dqs"), r, rtol=0.01), twist
        b = s.screenshot()
        assert_good_frame(b, "skinning scene twisted")
        Image.fromarray(b).save(tmp_path / "skinning.png")
        assert changed_fraction(a, b) > 0.01
        assert s.volume_ratio("lbs") < 0.97 < 0.995 < s.volume_ratio("dqs")
        s.widgets["bend"].value = 90.0
        assert changed_fraction(b, s.screenshot()) > 0.01
        # normals stay unit and the points were written in place
        n = np.asarray(s.meshes["dqs"].point_data["Normals"])
        assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    finally:
        s.close()


def _frame_without_culling(s):
    """The same frame with culling forced off (the closed-mesh bookkeeping set aside)."""
    closed, s._closed = s._closed, {}
    try:
        for name in closed:
            s.actors[name].GetProperty().SetBackfaceCulling(False)
        s.refresh()
        return s.screenshot()
    finally:
        s._closed = closed
        s.refresh()


def test_closed_arm_skips_back_faces_only_where_they_cannot_show():
    s = viz.SkinningScene(window_size=(440, 200), n_around=32, n_along=60)
    try:
        s.widget()
        culling = lambda: [s.actors[m].GetProperty().GetBackfaceCulling() for m in s.METHODS]
        # (-60, 0, 90) reaches closer to the camera than the first pose: with a stale
        # near plane the forearm was cut open and its inside showed
        for bend, twist, lift in [(60, 0, 0), (150, 0, 0), (0, 180, 0), (-60, 0, 90), (-150, 180, 90)]:
            s.set_values(bend=bend, twist=twist, lift=lift)
            assert culling() == [True, True]
            with_culling = s.screenshot()
            assert_good_frame(with_culling, f"arm {bend, twist, lift}")
            d = np.abs(with_culling.astype(int) - _frame_without_culling(s).astype(int)).max(axis=2)
            assert (d > 24).sum() <= 10, f"culling changed {(d > 24).sum()} pixels at {bend, twist, lift}"
        # near plane and mesh: the clipping range follows the moving arm
        r = s.plotter.renderers[0]
        near, far = r.camera.clipping_range
        lo, hi = np.reshape(s.meshes["lbs"].bounds, (3, 2)).T
        eye = np.asarray(r.camera.position)
        view = np.asarray(r.camera.focal_point) - eye
        view /= np.linalg.norm(view)
        corners = np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(3, -1).T
        assert near <= ((corners - eye) @ view).min() and far >= ((corners - eye) @ view).max()
        # a camera inside the arm sees its inside: no culling there
        s.plotter.camera_position = [(0.15, 0.0, 0.0), (0.4, 0.0, 0.0), (0, 1, 0)]
        s.set_values(bend=0.0, twist=0.0, lift=0.0)
        assert culling() == [False, False]
        # the vtk.js page can be zoomed into the arm: it gets every face
        seen = []
        s.plotter.camera_position = [(0.30, 0.42, 1.05), (0.30, 0.08, 0.0), (0, 1, 0)]
        orig = s.plotter.trame.export_html
        s.plotter.trame.export_html = lambda path: seen.append(culling())
        try:
            s.export_html("unused.html")
        finally:
            s.plotter.trame.export_html = orig
        assert seen == [[False, False]] and culling() == [True, True]
    finally:
        s.close()


def test_open_meshes_are_never_culled():
    from vrmath import course

    s = viz.BlendShapeScene(course.procedural_face(16, 24), window_size=(160, 120))
    try:
        s.set_values(jawOpen=1.0)
        assert not s._closed and not s.actors["face"].GetProperty().GetBackfaceCulling()
    finally:
        s.close()


def _obj_vertices(path):
    rows = [line.split()[1:4] for line in open(path) if line.startswith("v ")]
    return np.array(rows, dtype=np.float64)


def test_blend_shape_scene_procedural_face_extrapolates():
    from vrmath import course

    face = course.procedural_face(16, 24)
    s = viz.BlendShapeScene(face, window_size=(240, 200), source="procedural")
    try:
        a = s.screenshot()
        assert_good_frame(a, "procedural face")
        k = face.names.index("jawOpen")
        s.widgets["jawOpen"].value = -1.0                      # negative: the other way
        assert np.allclose(s.meshes["face"].points, 2 * face.neutral - face.targets[k], atol=1e-6)
        s.widgets["jawOpen"].value = 1.5                       # beyond the target
        expect = face.neutral + 1.5 * (face.targets[k] - face.neutral)
        assert np.allclose(s.meshes["face"].points, expect, atol=1e-6)
        assert changed_fraction(a, s.screenshot()) > 0.005
        assert not s.actors["arrows"].GetVisibility()
        s.widgets["arrows"].value = True
        assert s.actors["arrows"].GetVisibility()
        pts = np.asarray(s.meshes["arrows"].points)
        n = len(s.arrow_idx)
        assert np.allclose(pts[n:] - pts[:n], 1.5 * (face.targets[k] - face.neutral)[s.arrow_idx],
                           atol=1e-6)
    finally:
        s.close()


def test_blend_shape_scene_on_the_ict_face(shared_data, tmp_path, monkeypatch):
    monkeypatch.setenv("VRMATH_DATA", str(shared_data))
    face, source = viz.load_face()
    assert source == "ICT FaceKit" and face.neutral.shape == (26719, 3)
    s = viz.BlendShapeScene(face, window_size=(320, 240), source=source)
    try:
        a = s.screenshot()
        assert_good_frame(a, "ICT face")
        s.widgets["jawOpen"].value = 1.0
        b = s.screenshot()
        Image.fromarray(b).save(tmp_path / "ict_face.png")
        assert_good_frame(b, "ICT face, jaw open")
        assert changed_fraction(a, b) > 0.003
        # weight one of one target is that target's OBJ file, read here independently
        obj = _obj_vertices(shared_data / "face" / "jawOpen.obj")
        assert np.allclose(s.meshes["face"].points, obj, atol=1e-4)
    finally:
        s.close()


# --------------------------------------------------------------------------------------
# IMU playback
# --------------------------------------------------------------------------------------
def test_imu_scene_plays_back_a_simulated_recording(tmp_path):
    from vrmath import fusion

    # noise- and bias-free: gyro integration reproduces the truth (simulate_imu's contract)
    q = vrmath.euler_to_quat(np.c_[np.linspace(0, 2, 401), 0.4 * np.sin(np.linspace(0, 6, 401)),
                                   np.zeros(401)], "YXZ")
    rec = fusion.simulate_imu(q, 100.0)
    s = viz.ImuScene(rec, source="test", window_size=(450, 300))
    try:
        assert np.nanmax(s.err["gyro only"]) < 1e-5
        s.set_values(time=1.0)
        assert s.index == 100
        assert np.allclose(s.meshes["truth"].points, s.meshes["gyro only"].points, atol=1e-5)
        a = s.screenshot()
        assert_good_frame(a, "IMU scene")
        s.widgets["time"].value = 3.5
        b = s.screenshot()
        Image.fromarray(b).save(tmp_path / "imu.png")
        assert_good_frame(b, "IMU scene at 3.5 s")
        assert changed_fraction(a, b) > 0.01
        assert s.readouts["err_robust"].startswith("tilt error ")
    finally:
        s.close()


def test_imu_error_chart_leaves_gaps_where_the_truth_is_missing():
    from vrmath import fusion

    q = vrmath.euler_to_quat(np.c_[np.linspace(0, 2, 3001), 0.4 * np.sin(np.linspace(0, 6, 3001)),
                                   np.zeros(3001)], "YXZ")
    rec = fusion.simulate_imu(q, 100.0)
    rec.orientation[1000:1400] = np.nan          # the optical markers lost for 4 s
    s = viz.ImuScene(rec, source="test", window_size=(450, 300), max_plot_points=500)
    try:
        lines = [p for p in s.chart.plots() if p.label in viz.imu.METHODS]
        assert len(lines) == len(viz.imu.METHODS)
        for line in lines:
            x, y = np.asarray(line.x), np.asarray(line.y)
            lost = (x >= 10.0) & (x < 14.0 - 0.06)
            assert lost.sum() > 50 and np.isnan(y[lost]).all(), line.label
            assert np.isfinite(y[(x < 9.9) | (x > 14.1)]).all(), line.label
            # the worst of each thinned block is drawn, not an arbitrary sample
            err = s.err[line.label]
            assert np.nanmax(y) == np.nanmax(err)
        s.set_values(time=12.0)
        assert "no reference" in s.readouts["err_robust"]
    finally:
        s.close()


def _text_outside_its_viewport(s):
    """Readouts whose drawn text leaves their viewport, with their boxes (pixels)."""
    bad = []
    w, h = s.window_size
    for name, actor in s._text_actors.items():
        renderer = s._text_fit[name][0]
        x0, y0, x1, y1 = renderer.GetViewport()
        box = [0.0] * 4
        actor.GetBoundingBox(renderer, box)          # relative to the text's anchor
        ax, ay = actor.GetPositionCoordinate().GetComputedDisplayValue(renderer)
        box = [box[0] + ax, box[1] + ax, box[2] + ay, box[3] + ay]
        if box[1] - box[0] > 0 and not (x0 * w - 1 <= box[0] and box[1] <= x1 * w + 1
                                        and y0 * h - 1 <= box[2] and box[3] <= y1 * h + 1):
            bad.append((name, s.readouts[name], [round(v) for v in box]))
    return bad


@pytest.mark.parametrize("make", [
    lambda w: viz.ImuScene(viz.simulated_recording(duration=5.0), window_size=(w, 0.62 * w)),
    lambda w: viz.SkinningScene(window_size=(w, 0.45 * w), n_around=16, n_along=20),
    lambda w: viz.MVPScene(window_size=(w, w // 2)),
    lambda w: EulerScene(window_size=(w, w // 2)),
    lambda w: InterpolationScene(window_size=(w, 2 * w // 3)),
], ids=["imu", "skinning", "mvp", "euler", "interpolation"])
@pytest.mark.parametrize("width", [480, 640, 900])
def test_readouts_stay_inside_their_viewports(make, width):
    s = make(width)
    try:
        s.refresh()
        assert not _text_outside_its_viewport(s)
    finally:
        s.close()


def test_imu_scene_on_broad_the_robust_filter_holds(shared_data, monkeypatch):
    monkeypatch.setenv("VRMATH_DATA", str(shared_data))
    rec, source = viz.load_imu()
    assert source.startswith("BROAD 16")
    s = viz.ImuScene(rec, source=source, window_size=(450, 300))
    try:
        # the real recording is the oracle: the plain filter is fooled, the robust one not
        assert s.rmse["complementary"] > 10.0 > 2.0 > s.rmse["robust"]
        s.set_values(time=60.0)
        assert_good_frame(s.screenshot(), "BROAD playback")
    finally:
        s.close()


def test_gltf_skin_scene_plays_the_animation(shared_data):
    s = viz.GltfSkinScene(shared_data / "gltf" / "RiggedSimple.gltf", window_size=(400, 220))
    try:
        s.set_values(time=0.0)
        a = s.screenshot()
        assert_good_frame(a, "glTF skin")
        s.widgets["time"].value = 1.0
        b = s.screenshot()
        assert_good_frame(b, "glTF skin at 1 s")
        assert changed_fraction(a, b) > 0.01
        # the scene shows exactly what the glTF reader poses, for both methods
        for m in ("lbs", "dqs"):
            assert np.allclose(s.meshes[m].points, s.gltf.pose_mesh(s.node, 1.0, method=m),
                               atol=1e-6)
    finally:
        s.close()


def test_skinning_scene_draws_what_an_overridden_skin_returns():
    """ps5 shows the student's own skinning by overriding ``skin``: every frame must use it."""
    calls = []

    class Student(viz.SkinningScene):
        def skin(self, method):
            calls.append(method)
            p, n = super().skin(method)
            return p + [0.0, 0.05, 0.0], n        # visibly lifted

    s = Student(window_size=(320, 160), n_around=16, n_along=20)
    try:
        s.set_values(bend=30.0)
        assert set(calls) == set(s.METHODS)
        for m in s.METHODS:
            ref = viz.SkinningScene.skin(s, m)[0] + [0.0, 0.05, 0.0]
            np.testing.assert_allclose(np.asarray(s.meshes[m].points), ref, atol=1e-6)
    finally:
        s.close()


@pytest.mark.parametrize("make", [
    lambda: EulerScene(window_size=(160, 80)),
    lambda: viz.MVPScene(window_size=(160, 80)),
    lambda: viz.SkinningScene(window_size=(160, 80), n_around=8, n_along=8),
], ids=["euler", "mvp", "skinning"])
def test_angle_sliders_step_one_degree_and_take_typed_values(make):
    """Arrow keys move a slider by its step: 1 deg (0.5 deg took 140 presses from 20 to
    90).  The readout beside the slider is editable, so a typed value is taken."""
    s = make()
    try:
        angles = {k: w for k, w in s.widgets.items() if "(deg)" in getattr(w, "description", "")}
        assert len(angles) >= 3
        for k, w in angles.items():
            assert w.step == 1.0, (k, w.step)
            assert w.readout and w.continuous_update, k
        k, w = next(iter(angles.items()))
        w.value = 37.0                         # what the front end sends after typing 37
        assert s.rendered_values[k] == 37.0
    finally:
        s.close()


def test_skinning_scene_rigid_panel_and_stripes():
    """The rigid panel is LBS with one-hot weights (the library's LBS as the oracle); the
    stripes make a twist visible where the shape alone does not change."""
    from vrmath import skinning

    s = viz.SkinningScene(window_size=(600, 260), n_around=24, n_along=40)
    try:
        assert s.panels == ("lbs", "dqs", "rigid") and s.METHODS == ("lbs", "dqs")
        s.set_values(bend=70.0, twist=40.0, lift=10.0)
        onehot = np.eye(2)[np.argmax(s.arm.weights, axis=1)]
        want = skinning.linear_blend_skinning(s.arm.vertices, onehot, s.transforms())
        want = want[0] if isinstance(want, tuple) else want
        np.testing.assert_allclose(np.asarray(s.meshes["rigid"].points), want, atol=1e-9)
        assert "volume" in s.readouts["info_rigid"]
        # STRIPES dark stripes: around one ring the colour turns dark or light 2 STRIPES times
        ring = slice(10 * 24, 11 * 24)
        grey = s.skin_rgb[ring].astype(int).sum(axis=1)
        assert np.count_nonzero(np.diff(np.r_[grey, grey[:1]] < grey.max() * 0.8)) == 2 * s.STRIPES
        # twisting the forearm by one stripe's width moves its stripes, not its outline
        s.set_values(bend=0.0, twist=0.0, lift=0.0)
        a = s.screenshot()
        s.set_values(twist=360.0 / (2 * s.STRIPES))
        b = s.screenshot()
        w = a.shape[1] // 3
        assert changed_fraction(a[:, w:2 * w], b[:, w:2 * w]) > 0.005
        assert_good_frame(b, "striped arm")
        s2 = viz.SkinningScene(window_size=(400, 200), n_around=16, n_along=20, rigid=False)
        assert s2.panels == ("lbs", "dqs")
        s2.close()
    finally:
        s.close()


@pytest.mark.parametrize("width", [320, 640])
def test_face_weights_readout_stays_inside_with_every_weight_set(width):
    from vrmath import course

    face = course.procedural_face(16, 24)
    s = viz.BlendShapeScene(face, window_size=(width, 3 * width // 4), source="procedural")
    try:
        s.set_values(**{n: 0.5 for n in face.names})
        assert all(f"{n} +0.50" in s.readouts["info"] for n in face.names)
        assert not _text_outside_its_viewport(s)
    finally:
        s.close()


def test_mvp_scene_head_axes_follow_the_head_pose():
    s = viz.MVPScene(window_size=(320, 160))
    try:
        s.set_values(yaw=30.0, pitch=-20.0, roll=15.0, x=0.7)
        body = s._body["head axes"][0]
        want = Rotation.from_euler("YXZ", [30.0, -20.0, 15.0], degrees=True).apply(body) + s.eye()
        np.testing.assert_allclose(np.asarray(s.meshes["head axes"].points), want, atol=1e-6)
        # the head looks down its own -z: the view matrix takes it to the eye's -Z axis
        _, V, _ = s.matrices()
        ahead = s.eye() + Rotation.from_euler("YXZ", [30.0, -20.0, 15.0], degrees=True).apply([0, 0, -2.0])
        np.testing.assert_allclose((V @ np.r_[ahead, 1.0])[:3], [0.0, 0.0, -2.0], atol=1e-9)
    finally:
        s.close()
