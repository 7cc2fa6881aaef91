"""A catalogue of mistakes students really make, as edits of the solution.

Each mutant names the grade cell that tests the function it breaks; the pipeline test
requires that this cell scores less than full marks (and the solution full marks).
The mutants of ps0a/ps0b, ps4 and ps5 live in ``mutants_ps0.py``, ``mutants_ps4.py`` and
``mutants_ps5.py``.
"""
from __future__ import annotations

from .submissions import Case

PS1 = "ps1_quaternions"
PS2 = "ps2_euler_gimbal"
PS3 = "ps3_slerp"
PS4 = "ps4_imu_fusion"
PS5 = "ps5_skinning"
PS6 = "ps6_blend_shapes"


def _m(name: str, assignment: str, answer: str, edits: list[tuple[str, str]], loses: str) -> Case:
    return Case(name=name, assignment=assignment, replace={answer: edits}, loses=(loses,))


MUTANTS: list[Case] = [
    # --- ps1: quaternions -------------------------------------------------------------
    _m("product_order_reversed", PS1, "quat_multiply",
       [("np.cross(v1, v2)", "np.cross(v2, v1)")], "test_quat_multiply"),
    _m("product_scalar_plus_dot", PS1, "quat_multiply",
       [("w1 * w2 - np.sum", "w1 * w2 + np.sum")], "test_quat_multiply"),
    _m("product_normalised", PS1, "quat_multiply",
       [("return np.concatenate([w, v], axis=-1)",
         "out = np.concatenate([w, v], axis=-1)\n    return out / np.linalg.norm(out, axis=-1, keepdims=True)")],
       "test_quat_multiply"),
    _m("conjugate_negates_w", PS1, "quat_conjugate",
       [("out[..., 1:] *= -1.0", "out[..., :1] *= -1.0")], "test_quat_conjugate"),
    _m("conjugate_in_place", PS1, "quat_conjugate",
       [("out = np.array(q, dtype=float)", "out = np.asarray(q, dtype=float)")], "test_quat_conjugate"),
    _m("inverse_is_conjugate", PS1, "quat_inverse",
       [("return quat_conjugate(q) / n2", "return quat_conjugate(q)")], "test_quat_inverse"),
    _m("inverse_divides_by_norm", PS1, "quat_inverse",
       [("return quat_conjugate(q) / n2", "return quat_conjugate(q) / np.sqrt(n2)")], "test_quat_inverse"),
    _m("inverse_zero_gives_nan", PS1, "quat_inverse",
       [("if np.any(n2 == 0):", "if False:")], "test_quat_inverse"),
    _m("axis_angle_half_angle_missing", PS1, "quat_from_axis_angle",
       [("half = 0.5 * np.asarray(angle", "half = 1.0 * np.asarray(angle")], "test_quat_from_axis_angle"),
    _m("axis_not_normalised", PS1, "quat_from_axis_angle",
       [("u = axis / np.linalg.norm(axis, axis=-1, keepdims=True)", "u = axis")], "test_quat_from_axis_angle"),
    _m("to_axis_angle_not_doubled", PS1, "quat_to_axis_angle",
       [("angle = 2.0 * np.arctan2", "angle = np.arctan2")], "test_quat_to_axis_angle"),
    _m("to_axis_angle_sign_ignored", PS1, "quat_to_axis_angle",
       [("q = np.where(q[..., :1] < 0, -q, q)", "q = q")], "test_quat_to_axis_angle"),
    _m("to_axis_angle_arccos", PS1, "quat_to_axis_angle",
       [("angle = 2.0 * np.arctan2(s, q[..., 0])", "angle = 2.0 * np.arccos(np.clip(q[..., 0], -1, 1))")],
       "test_quat_to_axis_angle"),
    _m("rotate_inverse", PS1, "quat_rotate",
       [("t = 2.0 * np.cross(u, v)", "t = 2.0 * np.cross(-u, v)"), ("np.cross(u, t)", "np.cross(-u, t)")],
       "test_quat_rotate"),
    _m("rotate_forgets_w", PS1, "quat_rotate",
       [("return v + w * t + np.cross(u, t)", "return v + t + np.cross(u, t)")], "test_quat_rotate"),
    _m("successive_world_pitch", PS1, "q_head",
       [("quat_multiply(q_yaw, q_pitch)", "quat_multiply(q_pitch, q_yaw)")], "test_q_head"),
    # --- ps2: Euler angles ------------------------------------------------------------
    _m("intrinsic_extrinsic_swapped", PS2, "euler_to_matrix",
       [("if seq.isupper():      # body axes", "if seq.islower():      # body axes")], "test_euler_to_matrix"),
    _m("angles_with_wrong_axes", PS2, "euler_to_matrix",
       [('angles[..., n]) for n, ch in enumerate', 'angles[..., 2 - n]) for n, ch in enumerate')],
       "test_euler_to_matrix"),
    _m("degrees_not_radians", PS2, "euler_to_matrix",
       [("    angles = np.asarray(angles, dtype=float)\n", "    angles = np.radians(np.asarray(angles, dtype=float))\n")],
       "test_euler_to_matrix"),
    _m("sine_sign_flipped", PS2, "euler_to_matrix",
       [("m[..., a, b] = -s\n        m[..., b, a] = s", "m[..., a, b] = s\n        m[..., b, a] = -s")],
       "test_euler_to_matrix"),
    _m("margin_proper_as_tait_bryan", PS2, "gimbal_lock_margin",
       [("if seq[0].upper() == seq[2].upper():", "if False:")], "test_gimbal_lock_margin"),
    _m("margin_not_periodic", PS2, "gimbal_lock_margin",
       [("return np.arctan2(c, s)", "return np.pi / 2 - np.abs(middle)")], "test_gimbal_lock_margin"),
    _m("euler_no_lock_branch", PS2, "quat_to_euler",
       [("locked = np.pi / 2 - np.abs(middle) <= lock_tol", "locked = np.zeros(np.shape(middle), dtype=bool)")],
       "test_quat_to_euler"),
    _m("euler_extrinsic_as_intrinsic", PS2, "quat_to_euler",
       [("order = seq.upper() if intrinsic else seq.upper()[::-1]", "order = seq.upper()")],
       "test_quat_to_euler"),
    _m("euler_extrinsic_angles_not_reversed", PS2, "quat_to_euler",
       [("return out if intrinsic else out[..., ::-1]", "return out")], "test_quat_to_euler"),
    _m("euler_lock_zeroes_first", PS2, "quat_to_euler",
       [("first = np.where(locked, np.arctan2(s * m[..., k, j], m[..., j, j]), first)\n        third = np.where(locked, 0.0, third)",
         "first = np.where(locked, 0.0, first)")], "test_quat_to_euler"),
    # --- ps3: slerp -------------------------------------------------------------------
    _m("exp_full_angle", PS3, "quat_exp",
       [("np.cos(0.5 * theta)", "np.cos(theta)"), ("0.5 * np.sinc(theta / (2 * np.pi))", "np.sinc(theta / np.pi)")],
       "test_quat_exp"),
    _m("exp_divides_by_zero", PS3, "quat_exp",
       [("scale = 0.5 * np.sinc(theta / (2 * np.pi))", "scale = np.sin(0.5 * theta) / theta")], "test_quat_exp"),
    _m("log_half_angle", PS3, "quat_log",
       [("np.where(s > 1e-12, 2 * half", "np.where(s > 1e-12, half"), ("2 / q[..., :1]", "1 / q[..., :1]")],
       "test_quat_log"),
    _m("log_sign_ignored", PS3, "quat_log",
       [("q = np.where(q[..., :1] < 0, -q, q)", "q = q")], "test_quat_log"),
    _m("slerp_no_shortest_flip", PS3, "slerp",
       [("q1 = np.where(d < 0, -q1, q1)\n        d = np.abs(d)", "pass")], "test_slerp"),
    _m("slerp_divides_by_zero", PS3, "slerp",
       [("small = theta < 1e-6", "small = theta < 0")], "test_slerp"),
    _m("slerp_weights_swapped", PS3, "slerp",
       [("np.sin((1 - t) * theta) / sin_theta)", "np.sin(t * theta) / sin_theta)"),
        ("w1 = np.where(small, t, np.sin(t * theta) / sin_theta)", "w1 = np.where(small, t, np.sin((1 - t) * theta) / sin_theta)")],
       "test_slerp"),
    _m("slerp_is_nlerp", PS3, "slerp",
       [("out = w0 * q0 + w1 * q1\n    return np.where(small, out / np.linalg.norm(out, axis=-1, keepdims=True), out)",
         "out = (1 - t) * q0 + t * q1\n    return out / np.linalg.norm(out, axis=-1, keepdims=True)")],
       "test_slerp"),
    _m("omega_in_body_frame", PS3, "omega_world",
       [("vrmath.quat_multiply(q_end, vrmath.quat_conjugate(q_start))",
         "vrmath.quat_multiply(vrmath.quat_conjugate(q_start), q_end)")], "test_omega_world"),
    _m("omega_not_divided_by_duration", PS3, "omega_world",
       [(") / duration", ")")], "test_omega_world"),
    # --- ps6: blend shapes ------------------------------------------------------------
    _m("deltas_reversed", PS6, "blend_shape_deltas", [("return T - N", "return N - T")],
       "test_blend_shape_deltas"),
    _m("deltas_from_first_target", PS6, "blend_shape_deltas", [("return T - N", "return T - T[0]")],
       "test_blend_shape_deltas"),
    _m("blend_adds_targets", PS6, "blend_shapes", [("D = T if deltas else T - N", "D = T")],
       "test_blend_shapes"),
    _m("blend_weights_normalised", PS6, "blend_shapes",
       [("    D = T if deltas", "    w = w / np.maximum(np.abs(w).sum(axis=-1, keepdims=True), 1e-12)\n    D = T if deltas")],
       "test_blend_shapes"),
    _m("blend_ignores_deltas_flag", PS6, "blend_shapes", [("D = T if deltas else T - N", "D = T - N")],
       "test_blend_shapes"),
    _m("support_tol_inclusive", PS6, "target_support", [("> tol", ">= tol")], "test_target_support"),
    _m("support_as_mask", PS6, "target_support", [("return [np.flatnonzero(row) for row in moved]",
                                                    "return [row for row in moved]")], "test_target_support"),
    _m("morph_poses_swapped", PS6, "morph", [("return (1 - s) * p0 + s * p1", "return (1 - s) * p1 + s * p0")],
       "test_morph"),
    _m("morph_clamps_s", PS6, "morph",
       [("s = np.asarray(s, dtype=float)[..., None, None]", "s = np.clip(np.asarray(s, dtype=float), 0, 1)[..., None, None]")],
       "test_morph"),
    _m("normals_not_renormalised", PS6, "morph_normals", [("return mixed / norms", "return mixed")], "test_morph_normals"),
    _m("normals_zero_length_nan", PS6, "morph_normals", [("if (norms < 1e-12).any():", "if False:")],
       "test_morph_normals"),
    _m("sparse_indices_one_based", PS6, "blend_sparse", [("M[:, idx] +=", "M[:, idx - 1] +=")], "test_blend_sparse"),
    _m("sparse_delta_subtracted", PS6, "blend_sparse", [("M[:, idx] +=", "M[:, idx] -=")], "test_blend_sparse"),
    _m("sparse_negative_index_accepted", PS6, "blend_sparse",
       [("if idx.size and (idx.min() < 0 or idx.max() >= len(N)):", "if idx.size and idx.max() >= len(N):")],
       "test_blend_sparse"),
    _m("fit_clipped_lstsq", PS6, "fit_blend_weights",
       [('lsq_linear(A, b, bounds=bounds, method="bvls").x', "np.linalg.lstsq(A, b, rcond=None)[0]")],
       "test_fit_blend_weights"),
    _m("fit_bounds_ignored", PS6, "fit_blend_weights",
       [('lsq_linear(A, b, bounds=bounds, method="bvls").x', "np.linalg.lstsq(A, b, rcond=None)[0]"),
        ("W = np.clip(W, *bounds)", "pass")], "test_fit_blend_weights"),
    _m("fit_deltas_reversed", PS6, "fit_blend_weights",
       [("D = np.asarray(targets, dtype=float) - N", "D = N - np.asarray(targets, dtype=float)")],
       "test_fit_blend_weights"),
    _m("fit_markers_one_based", PS6, "fit_blend_weights",
       [("m = np.asarray(markers, dtype=int)", "m = np.asarray(markers, dtype=int) - 1")], "test_fit_blend_weights"),
]

#: test cells that also call other graded functions than their own (a mutant of one of
#: those may change them too)
USES: dict[str, set[str]] = {
    "test_quat_inverse": {"quat_conjugate"},
    "test_q_head": {"quat_multiply", "quat_from_axis_angle", "quat_rotate"},
    "test_omega_world": {"quat_log", "slerp"},
    "test_target_support": {"blend_shape_deltas"},
    "test_morph_normals": {"morph"},
}

from . import mutants_ps0, mutants_ps4, mutants_ps5  # noqa: E402  (they import _m and the names above)

MUTANTS += mutants_ps0.MUTANTS + mutants_ps4.MUTANTS + mutants_ps5.MUTANTS
USES.update(mutants_ps0.USES)
USES.update(mutants_ps4.USES)
USES.update(mutants_ps5.USES)
