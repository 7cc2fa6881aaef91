"""vrmath: the mathematics of virtual reality, as a library the course's notebooks share.

Conventions everywhere: quaternions are arrays ``(..., 4)`` scalar first ``[w, x, y, z]``,
Hamilton product, active rotations ``v' = q v q*``; right-handed world with Y up;
radians; an orientation maps body (sensor) coordinates to world coordinates.  Every
function broadcasts over leading dimensions.

>>> import vrmath
>>> vrmath.slerp([1, 0, 0, 0], [0, 0, 1, 0], 0.5).round(6)   # 90 degrees about Y
array([0.707107, 0.      , 0.707107, 0.      ])
"""
from ._version import __version__
from .euler import (
    LOCK_TOL,
    GimbalLockWarning,
    euler_to_matrix,
    euler_to_quat,
    gimbal_lock_margin,
    matrix_to_euler,
    quat_to_euler,
)
from .frames import (
    ENU_TO_YUP_QUAT,
    WORLD_UP,
    enu_to_yup_orientation,
    enu_to_yup_vectors,
    from_scipy,
    to_scipy,
)
from .quaternion import (
    Quaternion,
    nlerp,
    quat_angle_between,
    quat_conjugate,
    quat_exp,
    quat_from_axis_angle,
    quat_from_matrix,
    quat_identity,
    quat_inverse,
    quat_log,
    quat_multiply,
    quat_norm,
    quat_normalize,
    quat_rotate,
    quat_to_axis_angle,
    quat_to_matrix,
    slerp,
)
from .transforms import (
    look_at,
    orthographic,
    perspective,
    rotation_matrix_4x4,
    scaling,
    translation,
    view_matrix,
)

__all__ = [
    "__version__",
    # quaternion algebra
    "quat_multiply", "quat_conjugate", "quat_inverse", "quat_norm", "quat_normalize",
    "quat_identity", "quat_from_axis_angle", "quat_to_axis_angle", "quat_rotate",
    "quat_to_matrix", "quat_from_matrix", "quat_exp", "quat_log", "slerp", "nlerp",
    "quat_angle_between", "Quaternion",
    # Euler angles
    "euler_to_quat", "quat_to_euler", "euler_to_matrix", "matrix_to_euler",
    "GimbalLockWarning", "gimbal_lock_margin", "LOCK_TOL",
    # frames and interop
    "to_scipy", "from_scipy", "enu_to_yup_vectors", "enu_to_yup_orientation",
    "ENU_TO_YUP_QUAT", "WORLD_UP",
    # 4x4 matrices
    "translation", "scaling", "rotation_matrix_4x4", "view_matrix", "look_at",
    "perspective", "orthographic",
]
