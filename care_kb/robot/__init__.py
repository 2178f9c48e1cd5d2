"""Robot layer: the iiwa-with-hand URDF, Pinocchio kinematics, IK and reachability.

Imports only numpy, Pinocchio, ``care_kb.paths`` (and ``care_kb.geometry``): never the KB,
the simulator, the controller or the CLI. Poses are 4×4 arrays in the world frame (the base
pose is a parameter of :func:`load_robot`), quaternions ``[x, y, z, w]``, ``q`` the 7 arm
joints in :data:`ARM_JOINTS` order.
"""

from care_kb.robot.ik import IKOptions, IKResult, IKSolver
from care_kb.robot.kinematics import Kinematics, finger_positions
from care_kb.robot.model import (
    ARM_JOINTS,
    BASE_LINK,
    DEFAULT_BASE_POSITION,
    DEFAULT_BASE_QUATERNION,
    EE_FRAME,
    FINGER_JOINTS,
    FOREFINGER_FRAME,
    FOREFINGER_JOINT,
    HAND_FRAMES,
    MAX_OPENING,
    PEDESTAL_HALF_WIDTH,
    THUMB_FRAME,
    THUMB_JOINT,
    RobotModel,
    default_base_pose,
    load_robot,
    pedestal_box,
    pos_quat_from_pose,
    pose_from_pos_quat,
    urdf_path,
)
from care_kb.robot.reachability import Reachability, Workspace, approach_frame, ik_reachability

__all__ = [
    "ARM_JOINTS",
    "BASE_LINK",
    "DEFAULT_BASE_POSITION",
    "DEFAULT_BASE_QUATERNION",
    "EE_FRAME",
    "FINGER_JOINTS",
    "FOREFINGER_FRAME",
    "FOREFINGER_JOINT",
    "HAND_FRAMES",
    "MAX_OPENING",
    "PEDESTAL_HALF_WIDTH",
    "THUMB_FRAME",
    "THUMB_JOINT",
    "IKOptions",
    "IKResult",
    "IKSolver",
    "Kinematics",
    "Reachability",
    "RobotModel",
    "Workspace",
    "approach_frame",
    "default_base_pose",
    "finger_positions",
    "ik_reachability",
    "load_robot",
    "pedestal_box",
    "pos_quat_from_pose",
    "pose_from_pos_quat",
    "urdf_path",
]
