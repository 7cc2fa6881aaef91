"""Mistakes students make in ps5 (see ``mutants.py`` for the format)."""
from __future__ import annotations

from .submissions import Case

PS5 = "ps5_skinning"


def _m(name: str, answer: str, edits: list[tuple[str, str]]) -> Case:
    return Case(name=name, assignment=PS5, replace={answer: edits}, loses=(f"test_{answer}",))


MUTANTS: list[Case] = [
    # skinning matrices: the bind pose forgotten or undone on the wrong side
    _m("bent_without_inverse_bind", "T_bent", [("T_bent = B @ ARM.inverse_bind", "T_bent = B")]),
    _m("bent_inverse_bind_on_the_left", "T_bent",
       [("T_bent = B @ ARM.inverse_bind", "T_bent = ARM.inverse_bind @ B")]),
    # LBS
    _m("lbs_weights_not_checked", "linear_blend_skinning",
       [("if np.any(W < 0) or np.any(np.abs(W.sum(axis=1) - 1.0) > 1e-6):", "if False:")]),
    _m("lbs_weights_normalised_per_bone", "linear_blend_skinning",
       [("    Ph = np.concatenate", "    W = W / W.sum(axis=0, keepdims=True)\n    Ph = np.concatenate")]),
    _m("lbs_point_as_direction", "linear_blend_skinning",
       [("np.concatenate([P, np.ones((len(P), 1))], axis=1)", "np.concatenate([P, np.zeros((len(P), 1))], axis=1)")]),
    # DQS
    _m("dqs_no_sign_correction", "dual_quaternion_skinning",
       [("sign = np.where(r @ r.T < 0, -1.0, 1.0)[dom]", "sign = np.ones_like(W)")]),
    _m("dqs_hemisphere_of_first_bone", "dual_quaternion_skinning",
       [("dom = np.argmax(W, axis=1)", "dom = np.zeros(len(W), dtype=int)")]),
    _m("dqs_not_normalised", "dual_quaternion_skinning", [("br, bd = br / n, bd / n", "pass")]),
    _m("dqs_translation_without_factor_2", "dual_quaternion_skinning",
       [("shift = 2.0 * quat_multiply(bd", "shift = quat_multiply(bd")]),
    _m("dqs_dual_without_half", "dual_quaternion_skinning",
       [("d = 0.5 * quat_multiply(t, r)", "d = quat_multiply(t, r)")]),
    _m("dqs_translation_read_out_reversed", "dual_quaternion_skinning",
       [("quat_multiply(bd, quat_conjugate(br))", "quat_multiply(quat_conjugate(br), bd)")]),
    # the volume
    _m("volume_half_not_sixth", "mesh_volume", [("/ 6.0", "/ 2.0")]),
    _m("volume_cross_reversed", "mesh_volume", [("np.cross(b, c)", "np.cross(c, b)")]),
    _m("volume_abs_per_triangle", "mesh_volume",
       [("np.sum(a * np.cross(b, c), axis=(-2, -1))", "np.sum(np.abs(np.sum(a * np.cross(b, c), axis=-1)), axis=-1)")]),
    # the candy-wrapper table
    _m("table_twist_angle_halved", "candy_wrapper_table",
       [("quat_from_axis_angle([1.0, 0.0, 0.0], theta)", "quat_from_axis_angle([1.0, 0.0, 0.0], theta / 2)")]),
    _m("table_volume_not_a_ratio", "candy_wrapper_table",
       [("mesh_volume(p, arm.faces) / rest_volume", "mesh_volume(p, arm.faces)")]),
]
#: test cells of ps5 that call other graded functions than their own
USES: dict[str, set[str]] = {
    "test_candy_wrapper_table": {"linear_blend_skinning", "dual_quaternion_skinning", "mesh_volume"},
}
