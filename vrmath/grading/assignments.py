"""What each assignment grades, and which of vrmath's functions it therefore withholds.

While an assignment is autograded in the sandbox, the kernel's ``vrmath`` lacks the
graded functions and their close equivalents (the rotation vector exponential is
axis-angle in disguise, a rotation matrix rotates vectors too), together with the
numba kernels behind them: calling the reference cannot earn points.

>>> "quat_multiply" in WITHHELD["ps1_quaternions"].functions
True
"""
from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Withheld", "WITHHELD", "withheld_for"]


@dataclass(frozen=True)
class Withheld:
    """Names removed from the sandbox's vrmath for one assignment."""

    functions: tuple[str, ...]
    kernels: tuple[str, ...] = ()
    #: modules students must not import at all while solving it
    modules: tuple[str, ...] = field(default=("scipy.spatial.transform",))


WITHHELD: dict[str, Withheld] = {
    "ps1_quaternions": Withheld(
        functions=("quat_multiply", "quat_conjugate", "quat_inverse", "quat_from_axis_angle",
                   "quat_to_axis_angle", "quat_rotate", "quat_exp", "quat_log",
                   "quat_to_matrix", "quat_from_matrix", "euler_to_quat", "euler_to_matrix"),
        kernels=("multiply", "rotate", "to_matrix", "from_matrix", "euler_to_quat"),
    ),
    "ps2_euler_gimbal": Withheld(
        functions=("euler_to_matrix", "euler_to_quat", "quat_to_euler", "matrix_to_euler",
                   "gimbal_lock_margin"),
        kernels=("euler_to_quat", "quat_to_euler"),
    ),
    "ps3_slerp": Withheld(
        functions=("slerp", "quat_exp", "quat_log"),
        kernels=("slerp",),
    ),
    "ps4_imu_fusion": Withheld(
        functions=("integrate_gyro", "accel_tilt", "complementary_filter",
                   "robust_complementary_filter", "flatland_integrate_gyro", "flatland_accel_angle",
                   "flatland_complementary_filter", "_integrate_kernel", "_complementary_kernel",
                   "_robust_kernel"),
        # the data modules too: a filter that read the motion-capture truth itself would
        # score without filtering
        modules=("scipy.spatial.transform", "ahrs", "imufusion", "vqf", "vrmath.datasets",
                 "h5py", "pooch"),
    ),
    # the dual-quaternion read-in (d = 1/2 t r) and read-out (t = 2 d r*) are part of
    # DQS, the volume of the candy wrapper; Skin and the kernels compute the same blends
    "ps5_skinning": Withheld(
        functions=("linear_blend_skinning", "dual_quaternion_skinning", "Skin",
                   "rigid_bone_dual_quaternions", "candy_wrapper_table", "mesh_volume",
                   "dq_from_rt", "dq_to_rt", "dq_from_matrix", "dq_to_matrix",
                   "dq_transform_points", "dq_normalize", "_move",
                   "_lbs_by_bone_kernel", "_lbs_kernel", "_dq_blend_kernel"),
        modules=("scipy.spatial.transform", "igl"),
    ),
    "ps6_blend_shapes": Withheld(
        functions=("blend_shapes", "blend_shape_deltas", "target_support", "morph",
                   "_sparse_blend_kernel"),
        modules=(),
    ),
}


def withheld_for(assignment: str) -> Withheld:
    """The :class:`Withheld` names of ``assignment`` (nothing for an unknown one).

    >>> withheld_for("no_such_assignment").functions
    ()
    """
    return WITHHELD.get(assignment, Withheld(functions=()))
