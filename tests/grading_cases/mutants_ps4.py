"""Mistakes students make in ps4 (see ``mutants.py`` for the format)."""
from __future__ import annotations

from .submissions import Case

PS4 = "ps4_imu_fusion"


def _m(name: str, answer: str, edits: list[tuple[str, str]]) -> Case:
    return Case(name=name, assignment=PS4, replace={answer: edits}, loses=(f"test_{answer}",))


def _gate(name: str, edits: list[tuple[str, str]]) -> Case:
    """A mistake in the gate, which lives in complementary_filter but is tested in section 7."""
    return Case(name=name, assignment=PS4, replace={"complementary_filter": edits},
                loses=("test_gate",))


MUTANTS: list[Case] = [
    # --- integrate_gyro ---------------------------------------------------------------
    _m("gyro_world_frame", "integrate_gyro",
       [("q = vrmath.quat_multiply(q, steps[n])", "q = vrmath.quat_multiply(steps[n], q)")]),
    _m("gyro_half_angle_missing", "integrate_gyro", [("half = 0.5 * angle", "half = angle")]),
    _m("gyro_not_normalised", "integrate_gyro", [("        q = q / np.linalg.norm(q)\n", "")]),
    _m("gyro_dt_ignored", "integrate_gyro", [("angle = rate * dt", "angle = rate")]),
    _m("gyro_first_dt_for_all", "integrate_gyro",
       [("dt = np.broadcast_to(np.asarray(dt, dtype=float), (n_samples,))",
         "dt = np.full(n_samples, np.ravel(dt)[0])")]),
    _m("gyro_first_order", "integrate_gyro",     # q + q [0, w dt / 2], then normalised
       [("steps = np.column_stack([np.cos(half), np.sin(half)[:, None] * axis])",
         "steps = np.column_stack([np.ones(n_samples), half[:, None] * axis])")]),
    # --- accel_tilt -------------------------------------------------------------------
    _m("tilt_gravity_down", "accel_tilt", [("u = a / norm ", "u = -a / norm ")]),
    _m("tilt_axis_flipped", "accel_tilt", [("axis = np.cross(u, up)", "axis = np.cross(up, u)")]),
    _m("tilt_z_up", "accel_tilt", [("up = np.array([0.0, 1.0, 0.0])", "up = np.array([0.0, 0.0, 1.0])")]),
    _m("tilt_level_case_missing", "accel_tilt",     # a level device: axis 0 / 0
       [("    axis = np.where(straight[..., None], [1.0, 0.0, 0.0], axis)\n", "")]),
    # --- complementary_filter ---------------------------------------------------------
    _m("filter_alpha_swapped", "complementary_filter", [("k = 1.0 - alpha", "k = alpha")]),
    _m("filter_tilt_axis_flipped", "complementary_filter",
       [("n_axis = np.array([-a_w[2], 0.0, a_w[0]])", "n_axis = np.array([a_w[2], 0.0, -a_w[0]])")]),
    _m("filter_corrects_yaw", "complementary_filter",     # pulled towards accel_tilt's heading zero
       [("q = vrmath.quat_multiply(c, q_gyro) ", "q = vrmath.slerp(q_gyro, accel_tilt(accel[n]), k) ")]),
    _m("filter_correction_on_the_right", "complementary_filter",
       [("q = vrmath.quat_multiply(c, q_gyro) ", "q = vrmath.quat_multiply(q_gyro, c) ")]),
    _m("filter_accel_in_body_frame", "complementary_filter",
       [("a_w = vrmath.quat_rotate(q_gyro, accel[n])", "a_w = accel[n]")]),
    _m("filter_axis_not_normalised", "complementary_filter", [("* n_axis / s])", "* n_axis])")]),
    _m("filter_gyro_world_frame", "complementary_filter",
       [("q_gyro = vrmath.quat_multiply(q, steps[n])", "q_gyro = vrmath.quat_multiply(steps[n], q)")]),
    _m("filter_half_angle_missing", "complementary_filter", [("half = 0.5 * rate * dt", "half = rate * dt")]),
    _m("filter_starts_at_identity", "complementary_filter",
       [("q = accel_tilt(accel[0])", "q = np.array([1.0, 0.0, 0.0, 0.0])")]),
    # --- the gate of complementary_filter (section 7) ---------------------------------
    _gate("gate_in_m_per_s2", [("abs(norms[n] - G) > gate * G", "abs(norms[n] - G) > gate")]),
    _gate("gate_on_a_y", [("abs(norms[n] - G) > gate * G", "abs(accel[n][1] - G) > gate * G")]),
    _gate("gate_one_sided", [("abs(norms[n] - G) > gate * G", "norms[n] - G > gate * G")]),
    _gate("gate_skips_the_gyro_step",
          [("q = q_gyro / np.linalg.norm(q_gyro)      # gated", "q = q / np.linalg.norm(q)      # gated")]),
    # --- estimate_gyro_bias -----------------------------------------------------------
    _m("bias_sign_flipped", "estimate_gyro_bias",
       [("return gyro[:n].mean(axis=0)", "return -gyro[:n].mean(axis=0)")]),
    _m("bias_from_the_whole_recording", "estimate_gyro_bias",
       [("return gyro[:n].mean(axis=0)", "return gyro.mean(axis=0)")]),
    _m("bias_rest_seconds_as_samples", "estimate_gyro_bias",
       [("n = round(rest_seconds / dt)", "n = round(rest_seconds)")]),
    # --- alpha_from_tau ---------------------------------------------------------------
    _m("alpha_inverted", "alpha_from_tau", [("return tau / (tau + dt)", "return dt / (tau + dt)")]),
    _m("alpha_first_order", "alpha_from_tau", [("return tau / (tau + dt)", "return 1 - dt / tau")]),
]

#: test cells of ps4 that call other graded functions than their own (the filter starts
#: from the student's accel_tilt; the gate is the filter's keyword; the BROAD cells run
#: the student's filter, section 8's with the student's bias and alpha)
USES: dict[str, set[str]] = {
    "test_complementary_filter": {"accel_tilt"},
    "test_broad_rmse": {"complementary_filter", "accel_tilt"},
    "test_gate": {"complementary_filter", "accel_tilt"},
    "test_broad_translation": {"estimate_gyro_bias", "alpha_from_tau", "complementary_filter",
                               "accel_tilt"},
}
