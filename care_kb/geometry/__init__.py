"""Pure-numpy geometry for CARE-KB's constraint functions (the lowest layer: numpy + stdlib).

Poses are 4×4 homogeneous matrices, quaternions ``[x, y, z, w]``, metres and radians.
Split by concept: `se3` (poses, rotations, twists), `projections` (lines, planes, circles),
`grasp` (pick, 4.5.1), `pour` (pouring, 4.5.2), `surface` (wiping ROI, 4.5.3, distance
points). Every public name is re-exported here: ``from care_kb.geometry import X``.
"""

from ._util import EPS, Array, perpendicular
from .projections import (
    door_circle,
    plane_from_points,
    project_point_on_circle,
    project_point_on_line,
    project_point_on_plane,
    project_point_on_segment,
    signed_distance_to_plane,
)
from .se3 import (
    apply_twist,
    axis_angle_pose,
    invert,
    is_rigid,
    make_pose,
    matrix_to_quat,
    matrix_to_rpy,
    orthonormalize,
    pose_from_xyz_quat,
    pose_to_xyz_quat,
    quat_to_matrix,
    rodrigues,
    rot_x,
    rot_y,
    rot_z,
    rotate_about_line,
    rotation_angle,
    rpy_to_matrix,
    transform_point,
    translation,
    with_yaw,
    yaw_of,
)

__all__ = [
    "EPS",
    "Array",
    "apply_twist",
    "axis_angle_pose",
    "door_circle",
    "invert",
    "is_rigid",
    "make_pose",
    "matrix_to_quat",
    "matrix_to_rpy",
    "orthonormalize",
    "perpendicular",
    "plane_from_points",
    "pose_from_xyz_quat",
    "pose_to_xyz_quat",
    "project_point_on_circle",
    "project_point_on_line",
    "project_point_on_plane",
    "project_point_on_segment",
    "quat_to_matrix",
    "rodrigues",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotate_about_line",
    "rotation_angle",
    "rpy_to_matrix",
    "signed_distance_to_plane",
    "transform_point",
    "translation",
    "with_yaw",
    "yaw_of",
]
