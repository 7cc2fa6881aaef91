"""Mistakes students make in ps0a (the MVP pipeline) and ps0b (flatland); see ``mutants.py``
for the format."""
from __future__ import annotations

from .submissions import Case

PS0A = "ps0a_mvp"
PS0B = "ps0b_flatland"


def _m(name: str, assignment: str, answer: str, edits: list[tuple[str, str]]) -> Case:
    return Case(name=name, assignment=assignment, replace={answer: edits}, loses=(f"test_{answer}",))


def _a(name: str, answer: str, edits: list[tuple[str, str]]) -> Case:
    return _m(f"mvp_{name}", PS0A, answer, edits)


def _b(name: str, answer: str, edits: list[tuple[str, str]]) -> Case:
    return _m(f"flat_{name}", PS0B, answer, edits)


MUTANTS: list[Case] = [
    # --- ps0a: rotations about the axes -------------------------------------------------
    _a("rotation_y_signs_like_x", "rotations",     # R_y written with R_x's pattern of signs
       [("return np.array([[c, 0.0, s, 0.0],", "return np.array([[c, 0.0, -s, 0.0],"),
        ("                     [-s, 0.0, c, 0.0],", "                     [s, 0.0, c, 0.0],")]),
    _a("rotation_z_transposed", "rotations",
       [("return np.array([[c, -s, 0.0, 0.0],\n                     [s, c, 0.0, 0.0],",
         "return np.array([[c, s, 0.0, 0.0],\n                     [-s, c, 0.0, 0.0],")]),
    _a("rotation_x_in_degrees", "rotations",
       [("    c, s = np.cos(angle), np.sin(angle)\n    return np.array([[1.0, 0.0, 0.0, 0.0],",
         "    c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))\n    return np.array([[1.0, 0.0, 0.0, 0.0],")]),
    # --- ps0a: model matrices -----------------------------------------------------------
    _a("model_order_reversed", "model_matrix",
       [("return translation(position) @ R @ scaling(scale)", "return scaling(scale) @ R @ translation(position)")]),
    _a("model_euler_order_reversed", "model_matrix",
       [("R = rotation_y(yaw) @ rotation_x(pitch) @ rotation_z(roll)",
         "R = rotation_z(roll) @ rotation_x(pitch) @ rotation_y(yaw)")]),
    _a("translation_in_bottom_row", "model_matrix",      # the row-vector convention
       [("M[:3, 3] = np.asarray(p, dtype=float)", "M[3, :3] = np.asarray(p, dtype=float)")]),
    # --- ps0a: the view matrix ----------------------------------------------------------
    _a("view_translation_plus_eye", "view_matrix",
       [("return R @ translation(-np.asarray(eye, dtype=float))", "return R @ translation(np.asarray(eye, dtype=float))")]),
    _a("view_angles_not_negated", "view_matrix",
       [("R = rotation_z(-roll) @ rotation_x(-pitch) @ rotation_y(-yaw)",
         "R = rotation_z(roll) @ rotation_x(pitch) @ rotation_y(yaw)")]),
    _a("view_rotations_in_head_order", "view_matrix",
       [("R = rotation_z(-roll) @ rotation_x(-pitch) @ rotation_y(-yaw)",
         "R = rotation_y(-yaw) @ rotation_x(-pitch) @ rotation_z(-roll)")]),
    _a("view_negates_eye_in_place", "view_matrix",      # the caller's eye is changed
       [("return R @ translation(-np.asarray(eye, dtype=float))",
         "eye = np.asarray(eye, dtype=float)\n    eye *= -1.0\n    return R @ translation(eye)")]),
    _a("view_translation_after_rotation", "view_matrix",
       [("return R @ translation(-np.asarray(eye, dtype=float))", "return translation(-np.asarray(eye, dtype=float)) @ R")]),
    # --- ps0a: perspective --------------------------------------------------------------
    _a("perspective_full_angle", "perspective", [("c = 1.0 / np.tan(0.5 * fovy)", "c = 1.0 / np.tan(fovy)")]),
    _a("perspective_aspect_multiplied", "perspective", [("M[0, 0] = c / aspect", "M[0, 0] = c * aspect")]),
    _a("perspective_depth_reversed", "perspective",
       [("M[2, 2] = (far + near) / (near - far)", "M[2, 2] = (far + near) / (far - near)"),
        ("M[2, 3] = 2.0 * far * near / (near - far)", "M[2, 3] = 2.0 * far * near / (far - near)")]),
    _a("perspective_accepts_degrees", "perspective",
       [("    if not 0.0 < fovy < np.pi:\n", "    if not 0.0 < fovy:\n")]),
    # --- ps0a: orthographic -------------------------------------------------------------
    _a("ortho_depth_not_negated", "orthographic", [("M[2, 2] = -2.0 / (far - near)", "M[2, 2] = 2.0 / (far - near)")]),
    _a("ortho_no_shift", "orthographic",
       [("M[0, 3] = -(right + left) / (right - left)", "M[0, 3] = 0.0"),
        ("M[1, 3] = -(top + bottom) / (top - bottom)", "M[1, 3] = 0.0")]),
    # --- ps0a: the general frustum ------------------------------------------------------
    _a("frustum_shift_sign", "frustum",
       [("M[0, 2] = (right + left) / (right - left)", "M[0, 2] = -(right + left) / (right - left)"),
        ("M[1, 2] = (top + bottom) / (top - bottom)", "M[1, 2] = -(top + bottom) / (top - bottom)")]),
    _a("frustum_factor_two_missing", "frustum",
       [("M[0, 0] = 2.0 * near / (right - left)", "M[0, 0] = near / (right - left)"),
        ("M[1, 1] = 2.0 * near / (top - bottom)", "M[1, 1] = near / (top - bottom)")]),
    # --- ps0a: each eye's frustum -------------------------------------------------------
    _a("hmd_no_magnification", "eye_frustum",
       [("magnification = f / (f - d)", "magnification = 1.0"), ("image_distance = d * f / (f - d)", "image_distance = d")]),
    _a("hmd_eye_relief_forgotten", "eye_frustum",
       [("to_near = near / (image_distance + eye_relief)", "to_near = near / image_distance")]),
    _a("hmd_sides_swapped", "eye_frustum", [('if side == "left":', 'if side == "right":')]),
    _a("hmd_halves_from_screen_centre", "eye_frustum",     # the lens offset ignored
       [("outer = magnification * (screen_width - ipd) / 2", "outer = magnification * screen_width / 2"),
        ("inner = magnification * ipd / 2", "inner = 0.0 * ipd")]),
    _a("hmd_side_not_checked", "eye_frustum",
       [('''    if side not in ("left", "right"):\n        raise ValueError(f"side must be 'left' or 'right', got {side!r}")\n''', "")]),
    # --- ps0a: each eye's view matrix ---------------------------------------------------
    _a("eye_offset_sign", "eye_view_matrix",
       [('x = -0.5 * ipd if side == "left" else 0.5 * ipd', 'x = 0.5 * ipd if side == "left" else -0.5 * ipd')]),
    _a("eye_offset_in_world", "eye_view_matrix",
       [("return translation([-x, 0.0, 0.0]) @ np.asarray(head_view, dtype=float)",
         "return np.asarray(head_view, dtype=float) @ translation([-x, 0.0, 0.0])")]),
    # --- ps0b: the gyro -----------------------------------------------------------------
    _b("gyro_first_output_is_theta0", "flatland_integrate_gyro",
       [("return theta0 + np.cumsum(omega * dt)", "return theta0 + np.r_[0.0, np.cumsum(omega * dt)[:-1]]")]),
    _b("gyro_dt_ignored", "flatland_integrate_gyro", [("return theta0 + np.cumsum(omega * dt)", "return theta0 + np.cumsum(omega)")]),
    _b("gyro_first_dt_for_all", "flatland_integrate_gyro",
       [("dt = np.broadcast_to(np.asarray(dt, dtype=float), omega.shape)",
         "dt = np.full(omega.shape, np.ravel(dt)[0])")]),
    _b("gyro_wrapped", "flatland_integrate_gyro",
       [("return theta0 + np.cumsum(omega * dt)", "return np.arctan2(np.sin(theta0 + np.cumsum(omega * dt)), np.cos(theta0 + np.cumsum(omega * dt)))")]),
    # --- ps0b: the accelerometer --------------------------------------------------------
    _b("accel_arctan_of_ratio", "flatland_accel_angle",
       [("return np.arctan2(-a[:, 1], a[:, 0])", "return np.arctan(-a[:, 1] / a[:, 0])")]),
    _b("accel_sign_flipped", "flatland_accel_angle",
       [("return np.arctan2(-a[:, 1], a[:, 0])", "return np.arctan2(a[:, 1], a[:, 0])")]),
    _b("accel_arcsin_assumes_g", "flatland_accel_angle",
       [("return np.arctan2(-a[:, 1], a[:, 0])", "return np.arcsin(np.clip(-a[:, 1] / 9.80665, -1, 1))")]),
    # --- ps0b: the complementary filter -------------------------------------------------
    _b("filter_alpha_swapped", "flatland_complementary_filter",
       [("theta = theta_gyro + (1.0 - alpha) * error", "theta = theta_gyro + alpha * error")]),
    _b("filter_not_wrapped", "flatland_complementary_filter",
       [("error = math.remainder(theta_acc[k] - theta_gyro, 2 * math.pi)", "error = theta_acc[k] - theta_gyro")]),
    _b("filter_starts_at_zero", "flatland_complementary_filter",
       [("theta, first = theta_acc[0], 1", "theta, first = 0.0, 0")]),
    _b("filter_gyro_step_missing", "flatland_complementary_filter",
       [("theta_gyro = theta + omega[k] * dt[k]", "theta_gyro = theta")]),
    _b("filter_previous_rate", "flatland_complementary_filter",     # off by one sample
       [("theta_gyro = theta + omega[k] * dt[k]", "theta_gyro = theta + omega[k - 1] * dt[k - 1]")]),
    # --- ps0b: the time constant --------------------------------------------------------
    _b("tau_in_samples", "time_constant", [("return alpha * dt / (1.0 - alpha)", "return alpha / (1.0 - alpha)")]),
    _b("tau_without_alpha", "time_constant", [("return alpha * dt / (1.0 - alpha)", "return dt / (1.0 - alpha)")]),
    _b("alpha_first_order", "time_constant", [("return tau / (tau + dt)", "return 1.0 - dt / tau")]),
]

#: test cells that call other graded functions than their own
USES: dict[str, set[str]] = {
    "test_model_matrix": {"rotations"},
    "test_view_matrix": {"rotations", "model_matrix"},
    "test_eye_frustum": {"frustum"},
    "test_eye_view_matrix": {"model_matrix"},
    "test_flatland_complementary_filter": {"flatland_accel_angle"},
}
