"""The robot: descriptions (URDF via Pinocchio), batched kinematics, visuals. No NeME concepts here.

Example::

    import numpy as np
    from robot_model import Kinematics, load_ergocub, robot_for_log, robot_visual

    robot = load_ergocub()                     # real ergoCub if installed, else the embedded one
    robot = robot_for_log("ergoCubSN002").load()   # the description of a log's robot
    shapes = collision_shapes(robot, ["l_hand_palm"])   # collision geometry in link frames
    kin = Kinematics(robot)
    points = kin.keypoints(np.zeros((10, 21)))  # (10, 21, 3) metres, relative to root_link
    visual = robot_visual(robot)               # meshes and primitives, placed on moving links
    positions, wxyz = visual.anchor_poses(np.zeros((10, 21)))   # viser-ready poses per frame
"""

from .collision import CollisionShape, collision_shapes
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
from .visual import (
    POSE_BLOCK_FRAMES,
    ROOT_HEIGHT_M,
    MeshFormatError,
    PoseTrack,
    RobotVisual,
    TriangleMesh,
    VisualError,
    VisualPart,
    capsule_mesh,
    load_mesh,
    read_stl,
    robot_visual,
    rotation_to_wxyz,
)

__all__ = [
    "ARM_TORQUE_JOINTS",
    "CONTROLLED_JOINTS",
    "CollisionShape",
    "DEFAULT_ERGOCUB",
    "MODEL_PATH_VARIABLES",
    "PALM_FRAMES",
    "POSE_BLOCK_FRAMES",
    "ROOT_HEIGHT_M",
    "FoundRobot",
    "Kinematics",
    "KinematicsError",
    "MeshFormatError",
    "MeshNotFoundError",
    "PoseTrack",
    "RobotChoice",
    "RobotModel",
    "RobotModelError",
    "RobotVisual",
    "TriangleMesh",
    "URDFNotFoundError",
    "URDFParseError",
    "VisualError",
    "VisualPart",
    "capsule_mesh",
    "collision_shapes",
    "default_ergocub",
    "discover_robots",
    "embedded_urdf",
    "find_ergocub",
    "gravity_torques",
    "load_ergocub",
    "load_icub",
    "load_mesh",
    "load_urdf",
    "model_path_roots",
    "read_stl",
    "robot_for_log",
    "robot_visual",
    "robots_table",
    "rotation_to_wxyz",
]
