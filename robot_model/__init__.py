"""The robot: descriptions (URDF via Pinocchio) and batched kinematics. No NeME concepts here.

Example::

    import numpy as np
    from robot_model import Kinematics, load_ergocub

    robot = load_ergocub()                     # real ergoCub if installed, else the embedded one
    kin = Kinematics(robot)
    points = kin.keypoints(np.zeros((10, 21)))  # (10, 21, 3) metres, relative to root_link
"""

from .kinematics import (
    ARM_TORQUE_JOINTS,
    CONTROLLED_JOINTS,
    PALM_FRAMES,
    Kinematics,
    KinematicsError,
    gravity_torques,
)
from .model import (
    MODEL_PATH_VARIABLES,
    MeshNotFoundError,
    RobotModel,
    RobotModelError,
    URDFNotFoundError,
    URDFParseError,
    embedded_urdf,
    find_ergocub,
    load_ergocub,
    load_icub,
    load_urdf,
)

__all__ = [
    "ARM_TORQUE_JOINTS",
    "CONTROLLED_JOINTS",
    "MODEL_PATH_VARIABLES",
    "PALM_FRAMES",
    "Kinematics",
    "KinematicsError",
    "MeshNotFoundError",
    "RobotModel",
    "RobotModelError",
    "URDFNotFoundError",
    "URDFParseError",
    "embedded_urdf",
    "find_ergocub",
    "gravity_torques",
    "load_ergocub",
    "load_icub",
    "load_urdf",
]
