"""The robot: descriptions (URDF via Pinocchio) and batched kinematics. No NeME concepts here.

Example::

    import numpy as np
    from robot_model import Kinematics, load_ergocub, robot_for_log

    robot = load_ergocub()                     # real ergoCub if installed, else the embedded one
    robot = robot_for_log("ergoCubSN002").load()   # the description of a log's robot
    kin = Kinematics(robot)
    points = kin.keypoints(np.zeros((10, 21)))  # (10, 21, 3) metres, relative to root_link
"""

from .discovery import (
    FoundRobot,
    RobotChoice,
    default_ergocub,
    discover_robots,
    robot_for_log,
    robots_table,
)
from .kinematics import (
    ARM_TORQUE_JOINTS,
    CONTROLLED_JOINTS,
    PALM_FRAMES,
    Kinematics,
    KinematicsError,
    gravity_torques,
)
from .model import (
    DEFAULT_ERGOCUB,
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
    model_path_roots,
)

__all__ = [
    "ARM_TORQUE_JOINTS",
    "CONTROLLED_JOINTS",
    "DEFAULT_ERGOCUB",
    "MODEL_PATH_VARIABLES",
    "PALM_FRAMES",
    "FoundRobot",
    "Kinematics",
    "KinematicsError",
    "MeshNotFoundError",
    "RobotChoice",
    "RobotModel",
    "RobotModelError",
    "URDFNotFoundError",
    "URDFParseError",
    "default_ergocub",
    "discover_robots",
    "embedded_urdf",
    "find_ergocub",
    "gravity_torques",
    "load_ergocub",
    "load_icub",
    "load_urdf",
    "model_path_roots",
    "robot_for_log",
    "robots_table",
]
