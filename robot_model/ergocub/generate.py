"""Generate the project's own ergoCub description, ``robot_model/ergocub/ergoCub.urdf``.

Example::

    python -m robot_model.ergocub.generate            # rewrite ergoCub.urdf
    python -m robot_model.ergocub.generate --check    # exit 1 if the file is stale

The kinematics (joint names, origins, axes, limits) are facts of the robot, taken from the
ergoCubSN001 description of icub-tech-iit/ergocub-software (BSD-3-Clause). Values that are
numerical noise in that file (|x| < 1e-9 away from a round number) are written as the round
number; values that carry information (shoulder and camera rotations, the right knee's tiny
misalignment) keep full precision, so the forward kinematics agree to well below a micrometre.

Masses, centres of mass and inertia tensors are the real ones lumped per link: every real link
rigidly attached to one of ours (F/T sensor plates, foot plates, fingers at rest) is merged into
it (total mass, combined centre of mass, inertia by the parallel-axis theorem). About 56.7 kg.

Visuals are primitives (boxes, cylinders, spheres): a white shell, dark joint housings and a
black visor on the head, placed from the joint origins so a render reads as a 1.5 m humanoid.

Collisions are primitives too (URDF has no capsule): one box or cylinder per link of the upper
body, sized to the bounding box of the real link's collision mesh (ergoCubSN002, in the link's
frame, mm rounded), e.g. the forearm a cylinder of radius 5.2 cm and length 18 cm, the upper arm
5.3 x 17.3 cm, the chest a box of 27.6 x 25.2 x 29.8 cm. The hand (``*_hand_palm``) has three
boxes for the real palm and fingers at rest: the palm (10.1 x 4.7 x 10 cm, its back 3.1 cm
from the wrist axis on the +y side of the left hand), the four straight fingers (12.2 x 2.8 x
8.2 cm, reaching 18.9 cm from the wrist) and the thumb (12.1 x 4.1 x 5 cm, along +x). The real
fingers flex toward -y of the left palm frame (+y of the right one): that is the palm's inner
side. The legs and the small wrist_2 and sensor-plate links have none. A real description, when
used, brings its own collision meshes instead.

The output is deterministic: same tables, same bytes.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

logger = logging.getLogger(__name__)

OUTPUT = Path(__file__).with_name("ergoCub.urdf")

Vec3 = tuple[float, float, float]

# --------------------------------------------------------------------------------------------
# Kinematics: one row per joint, in tree order (parents first).
# (name, parent link, child link, origin xyz [m], origin rpy [rad], axis, (lower, upper) [rad])
# --------------------------------------------------------------------------------------------

REVOLUTE: tuple[tuple[str, str, str, Vec3, Vec3, Vec3, tuple[float, float]], ...] = (
    # torso: root_link -> torso_1 -> torso_2 -> chest
    (
        "torso_roll",
        "root_link",
        "torso_1",
        (0.0, 0.0, 0.0605),
        (0.0, 0.0, 0.0),
        (-1.0, 0.0, 0.0),
        (-0.4363323129985824, 0.4363323129985824),
    ),
    (
        "torso_pitch",
        "torso_1",
        "torso_2",
        (0.0, 0.0, 0.118),
        (0.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        (-0.3490658503988659, 1.1344640137963142),
    ),
    (
        "torso_yaw",
        "torso_2",
        "chest",
        (0.0, 0.0, 0.06447),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, -1.0),
        (-0.7853981633974483, 0.7853981633974483),
    ),
    # neck and camera: chest -> neck_2 -> neck_3 -> head -> realsense
    (
        "neck_pitch",
        "chest",
        "neck_2",
        (0.004861512347971912, 0.0, 0.2253),
        (0.0, 0.0, 0.0),
        (0.0, -1.0, 0.0),
        (-0.7853981633974483, 0.3839724354387525),
    ),
    (
        "neck_roll",
        "neck_2",
        "neck_3",
        (0.0, 0.0, 0.0095),
        (0.0, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        (-0.3490658503988659, 0.3490658503988659),
    ),
    (
        "neck_yaw",
        "neck_3",
        "head",
        (0.0, 0.0, 0.06915),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 1.0),
        (-0.7853981633974483, 0.7853981633974483),
    ),
    (
        "camera_tilt",
        "head",
        "realsense",
        (0.06251, -3e-05, 0.0763925),
        (0.0, 0.0002595819949100105, 0.0),
        (0.0, -1.0, 0.0),
        (-0.5235987755982988, 0.5235987755982988),
    ),
    # left arm (the F/T sensor plate l_shoulder_3 sits between roll and yaw, see FIXED)
    (
        "l_shoulder_pitch",
        "chest",
        "l_shoulder_1",
        (-0.013518676842610159, 0.06704761117227499, 0.12351981080941767),
        (0.2536123238732541, -0.05203160550449479, -0.27527873241387235),
        (0.0, 1.0, 0.0),
        (-2.9670597283903604, 0.6108652381980153),
    ),
    (
        "l_shoulder_roll",
        "l_shoulder_1",
        "l_shoulder_2",
        (0.005, 0.0933, 0.0),
        (0.0, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        (-0.2617993877991494, 2.6179938779914944),
    ),
    (
        "l_shoulder_yaw",
        "l_shoulder_3",
        "l_upper_arm",
        (0.0, 0.0, -0.0225),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, -1.0),
        (-0.9075712110370514, 1.4311699866353502),
    ),
    (
        "l_elbow",
        "l_upper_arm",
        "l_forearm",
        (0.01, -0.0015, -0.1237),
        (0.0, 0.0, 0.0),
        (0.0, -1.0, 0.0),
        (-0.08726646259971647, 2.0943951023931953),
    ),
    (
        "l_wrist_yaw",
        "l_forearm",
        "l_wrist_1",
        (-0.015, 0.002, -0.19435),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, -1.0),
        (-1.6057029118347832, 1.6057029118347832),
    ),
    (
        "l_wrist_roll",
        "l_wrist_1",
        "l_wrist_2",
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        (-1.0, 0.0, 0.0),
        (-0.3490658503988659, 0.5235987755982988),
    ),
    (
        "l_wrist_pitch",
        "l_wrist_2",
        "l_hand_palm",
        (0.0, 0.0, 0.0),
        (0.0, 1.0798191507621624e-10, 0.0),
        (0.0, -1.0, 0.0),
        (-0.3490658503988659, 0.3490658503988659),
    ),
    # right arm
    (
        "r_shoulder_pitch",
        "chest",
        "r_shoulder_1",
        (-0.013518676842610352, -0.06704761117227452, 0.12351981080941783),
        (-0.25361232387326116, -0.05203160550449495, 0.2752787324138702),
        (0.0, 1.0, 0.0),
        (-2.9670597283903604, 0.6108652381980153),
    ),
    (
        "r_shoulder_roll",
        "r_shoulder_1",
        "r_shoulder_2",
        (0.0075, -0.0933, 0.0),
        (0.0, 0.0, 0.0),
        (-1.0, 0.0, 0.0),
        (-0.2617993877991494, 2.6179938779914944),
    ),
    (
        "r_shoulder_yaw",
        "r_shoulder_3",
        "r_upper_arm",
        (0.0, 0.0, -0.0225),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 1.0),
        (-0.9075712110370514, 1.4311699866353502),
    ),
    (
        "r_elbow",
        "r_upper_arm",
        "r_forearm",
        (0.01, 0.0015, -0.1237),
        (0.0, 0.0, 0.0),
        (0.0, -1.0, 0.0),
        (-0.08726646259971647, 2.0943951023931953),
    ),
    (
        "r_wrist_yaw",
        "r_forearm",
        "r_wrist_1",
        (-0.015, -0.002, -0.19435),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 1.0),
        (-1.6057029118347832, 1.6057029118347832),
    ),
    (
        "r_wrist_roll",
        "r_wrist_1",
        "r_wrist_2",
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        (-0.3490658503988659, 0.5235987755982988),
    ),
    (
        "r_wrist_pitch",
        "r_wrist_2",
        "r_hand_palm",
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        (0.0, -1.0, 0.0),
        (-0.3490658503988659, 0.3490658503988659),
    ),
    # left leg (the F/T sensor plate l_hip_3 sits between roll and yaw, see FIXED)
    (
        "l_hip_pitch",
        "root_link",
        "l_hip_1",
        (0.0211, 0.0505, 0.0),
        (0.0, 0.0, 0.0),
        (0.0, -1.0, 0.0),
        (-0.767944870877505, 1.9198621771937625),
    ),
    (
        "l_hip_roll",
        "l_hip_1",
        "l_hip_2",
        (-0.04725, 0.0331, -0.009),
        (0.0, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        (-0.3490658503988659, 1.9373154697137058),
    ),
    (
        "l_hip_yaw",
        "l_hip_3",
        "l_upper_leg",
        (0.0, -0.015, -0.0727),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 1.0),
        (-1.413716694115407, 1.413716694115407),
    ),
    (
        "l_knee",
        "l_upper_leg",
        "l_lower_leg",
        (0.0106, -0.0079, -0.1797),
        (0.0, 0.0, 0.0),
        (0.0, -1.0, 0.0),
        (-1.8325957145940461, 0.12217304763960307),
    ),
    (
        "l_ankle_pitch",
        "l_lower_leg",
        "l_ankle_1",
        (0.0, 0.0319, -0.321),
        (0.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        (-0.7853981633974483, 0.7853981633974483),
    ),
    (
        "l_ankle_roll",
        "l_ankle_1",
        "l_ankle_2",
        (-0.05275, -0.0182, -0.035),
        (0.0, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        (-0.4363323129985824, 0.4363323129985824),
    ),
    # right leg (its yaw and knee carry a 1.2 micro-radian misalignment of the real unit)
    (
        "r_hip_pitch",
        "root_link",
        "r_hip_1",
        (0.0211, -0.0505, 0.0),
        (0.0, 0.0, 0.0),
        (0.0, -1.0, 0.0),
        (-0.767944870877505, 1.9198621771937625),
    ),
    (
        "r_hip_roll",
        "r_hip_1",
        "r_hip_2",
        (-0.04725, -0.0331, -0.009),
        (0.0, 0.0, 0.0),
        (-1.0, 0.0, 0.0),
        (-0.3490658503988659, 1.9373154697137058),
    ),
    (
        "r_hip_yaw",
        "r_hip_3",
        "r_upper_leg",
        (0.0, 0.015, -0.0727),
        (0.0, 0.0, 1.2193157749540276e-06),
        (0.0, 0.0, -1.0),
        (-1.413716694115407, 1.413716694115407),
    ),
    (
        "r_knee",
        "r_upper_leg",
        "r_lower_leg",
        (0.01060000963260985, 0.007899987075259289, -0.1797),
        (0.0, 0.0, -1.2193157700904425e-06),
        (1.2193157766326317e-06, -1.0, 0.0),
        (-1.8325957145940461, 0.12217304763960307),
    ),
    (
        "r_ankle_pitch",
        "r_lower_leg",
        "r_ankle_1",
        (0.0, -0.0319, -0.321),
        (0.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        (-0.7853981633974483, 0.7853981633974483),
    ),
    (
        "r_ankle_roll",
        "r_ankle_1",
        "r_ankle_2",
        (-0.05275, 0.0182, -0.035),
        (0.0, 0.0, 0.0),
        (-1.0, 0.0, 0.0),
        (-0.4363323129985824, 0.4363323129985824),
    ),
)

# The real description leaves effort and velocity unbounded (1e9); so do we.
EFFORT_LIMIT = 1e9
VELOCITY_LIMIT = 1e9

# Fixed joints: (name, parent, child, xyz, rpy). The sensor plates keep the real names; the
# soles are the real foot_rear_ft_sensor + sole offsets composed (the foot plates are merged
# into the ankle_2 links).
FIXED: tuple[tuple[str, str, str, Vec3, Vec3], ...] = (
    ("l_arm_ft_sensor", "l_shoulder_2", "l_shoulder_3", (-0.00435, 0.0, -0.0543), (0.0, 0.0, 0.0)),
    ("r_arm_ft_sensor", "r_shoulder_2", "r_shoulder_3", (-0.00685, 0.0, -0.0543), (0.0, 0.0, 0.0)),
    ("l_leg_ft_sensor", "l_hip_2", "l_hip_3", (0.0367, 0.0, -0.0897), (0.0, 0.0, 0.0)),
    ("r_leg_ft_sensor", "r_hip_2", "r_hip_3", (0.0367, 0.0, -0.0897), (0.0, 0.0, 0.0)),
    ("l_sole_fixed_joint", "l_ankle_2", "l_sole", (0.07563, 0.0, -0.0722), (0.0, 0.0, 0.0)),
    ("r_sole_fixed_joint", "r_ankle_2", "r_sole", (0.07563, 0.0, -0.0722), (0.0, 0.0, 0.0)),
)

# --------------------------------------------------------------------------------------------
# Inertials, lumped from the real links (see module docstring), in each link's frame.
# link: (mass [kg], centre of mass [m], (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2] about the COM)
# --------------------------------------------------------------------------------------------

Inertial = tuple[float, Vec3, tuple[float, float, float, float, float, float]]

INERTIALS: dict[str, Inertial] = {
    "root_link": (
        2.8238,
        (0.00247, -0.00011, 0.02345),
        (0.00563061, 0.00438003, 0.00361668, 1.4369e-06, 2.32993e-05, 1.40984e-05),
    ),
    "torso_1": (
        2.0646,
        (-0.00964, 0.00062, 0.08244),
        (0.00740609, 0.00594707, 0.00317801, 0.0, 0.0, 0.0),
    ),
    "torso_2": (
        0.7052,
        (0.00157, 0.00362, 0.02602),
        (0.00125903, 0.000667553, 0.00114582, 4.19862e-06, -5.39816e-06, 7.0143e-05),
    ),
    "chest": (
        8.0655,
        (-0.01072, -0.00035, 0.07611),
        (0.0484548, 0.0449388, 0.0306877, 0.000176119, -0.000312409, -0.00012962),
    ),
    "neck_2": (
        0.1210,
        (-0.00631, 0.00003, 0.00637),
        (4.53838e-05, 3.84831e-05, 3.75355e-05, -9.37575e-08, 8.62266e-06, 4.87004e-08),
    ),
    "neck_3": (
        0.1781,
        (0.00076, -0.00004, 0.03604),
        (9.70549e-05, 0.000107599, 3.62642e-05, 1.76295e-07, 6.13067e-06, -2.50397e-07),
    ),
    "head": (
        1.9721,
        (-0.01620, -0.00227, 0.03501),
        (0.00799191, 0.00988312, 0.00786001, 0.000181867, -0.000192445, -3.99407e-05),
    ),
    "realsense": (
        0.0973,
        (-0.01567, 0.00452, 0.00275),
        (0.000133631, 0.000187086, 0.000296333, 4.78774e-05, 2.54822e-05, -7.17107e-06),
    ),
    "l_shoulder_1": (
        0.7914,
        (0.00015, 0.06783, 0.00050),
        (0.00120903, 0.000329701, 0.00119532, 3.83745e-06, 3.498e-07, 1.0258e-05),
    ),
    "l_shoulder_2": (
        0.4409,
        (0.00752, 0.00019, -0.02049),
        (0.00029146, 0.000431647, 0.000271157, 1.14545e-06, -9.91047e-05, 1.43785e-06),
    ),
    "l_shoulder_3": (
        0.2715,
        (0.00008, 0.00003, -0.00797),
        (7.62028e-05, 7.64872e-05, 0.000127402, -3.655e-07, 3.62401e-08, 6.05136e-08),
    ),
    "l_upper_arm": (
        1.7709,
        (0.00013, 0.00225, -0.05007),
        (0.00341715, 0.0035109, 0.00157161, -2.95245e-05, 2.67523e-05, 0.000103881),
    ),
    "l_forearm": (
        1.4604,
        (-0.01855, 0.00231, -0.08919),
        (0.00389374, 0.00396743, 0.0015062, -3.46425e-06, -4.19026e-05, -1.21577e-05),
    ),
    "l_wrist_1": (
        0.1227,
        (0.00015, -0.00016, 0.02238),
        (4.99469e-05, 4.93614e-05, 5.04083e-05, -2.78717e-07, -6.01781e-07, 7.09013e-07),
    ),
    "l_wrist_2": (
        0.0212,
        (0.0, -0.00079, -0.00470),
        (1.58824e-06, 1.60731e-06, 2.5065e-06, 0.0, 0.0, -7.55407e-08),
    ),
    "l_hand_palm": (
        0.3256,
        (0.00817, 0.00037, -0.06882),
        (0.000541725, 0.000882878, 0.000392923, 2.12876e-05, -9.44901e-05, 2.69039e-06),
    ),  # + fingers
    "r_shoulder_1": (
        0.7923,
        (0.00017, -0.06784, 0.00048),
        (0.00120965, 0.000330671, 0.00119583, -3.68081e-06, 8.22943e-07, -1.01723e-05),
    ),
    "r_shoulder_2": (
        0.4392,
        (0.00511, -0.00021, -0.02043),
        (0.000290422, 0.000427171, 0.000266473, -9.55753e-07, -9.74929e-05, -1.22277e-06),
    ),
    "r_shoulder_3": (
        0.2715,
        (-0.00008, -0.00003, -0.00797),
        (7.62028e-05, 7.64872e-05, 0.000127402, -3.655e-07, -3.62401e-08, -6.05136e-08),
    ),
    "r_upper_arm": (
        1.7722,
        (0.00015, -0.00234, -0.05012),
        (0.00342192, 0.00351088, 0.00157655, 3.08103e-05, 2.5743e-05, -0.000109384),
    ),
    "r_forearm": (
        1.4761,
        (-0.01831, -0.00221, -0.08815),
        (0.00401814, 0.0040944, 0.00151762, -1.01698e-06, -6.09275e-05, 2.36226e-05),
    ),
    "r_wrist_1": (
        0.1227,
        (-0.00015, 0.00016, 0.02238),
        (4.99483e-05, 4.93633e-05, 5.04086e-05, -2.78477e-07, 6.01952e-07, -7.10182e-07),
    ),
    "r_wrist_2": (
        0.0212,
        (0.0, 0.00079, -0.00470),
        (1.58868e-06, 1.60756e-06, 2.50642e-06, 0.0, 0.0, 7.53429e-08),
    ),
    "r_hand_palm": (
        0.3239,
        (0.00823, -0.00046, -0.06913),
        (0.000536446, 0.000877881, 0.000394349, -2.06848e-05, -9.68071e-05, -8.58568e-07),
    ),  # + fingers
    "l_hip_1": (
        2.2318,
        (-0.00402, 0.02825, -0.00068),
        (0.00221092, 0.00269533, 0.00246104, 5.97126e-05, -1.54322e-05, -5.83854e-06),
    ),
    "l_hip_2": (
        1.8338,
        (-0.00413, 0.00004, -0.03751),
        (0.00315951, 0.00548824, 0.00339849, -1.65428e-06, 0.000997737, -2.19041e-06),
    ),
    "l_hip_3": (
        2.1475,
        (0.00518, -0.01283, -0.05175),
        (0.00724216, 0.00819796, 0.00572746, -3.32139e-05, 2.50599e-05, 0.000124749),
    ),
    "l_upper_leg": (
        2.7849,
        (0.00850, 0.01448, -0.12675),
        (0.0118523, 0.0121098, 0.00225363, -4.90715e-05, 0.000539393, 0.000392089),
    ),
    "l_lower_leg": (
        3.7676,
        (0.00142, 0.00619, -0.21383),
        (0.0464711, 0.0477673, 0.00484049, -2.11893e-05, -0.000811071, 0.00181238),
    ),
    "l_ankle_1": (
        0.3481,
        (-0.00139, 0.00066, -0.01409),
        (0.00024734, 0.000575332, 0.000462659, -8.88208e-06, -7.86844e-06, -5.52393e-05),
    ),
    "l_ankle_2": (
        1.9840,
        (0.04848, -0.00008, -0.03368),
        (0.00318576, 0.0126361, 0.0119273, 1.87725e-05, 0.00186515, -1.35893e-05),
    ),  # + foot plates
    "r_hip_1": (
        2.2321,
        (-0.00403, -0.02825, -0.00067),
        (0.00221226, 0.00269555, 0.00246089, -6.12672e-05, -1.50357e-05, 6.44336e-06),
    ),
    "r_hip_2": (
        1.8425,
        (-0.00434, -0.00004, -0.03712),
        (0.0031203, 0.00545917, 0.003419, 2.37353e-06, 0.00101247, -1.8524e-06),
    ),
    "r_hip_3": (
        2.1479,
        (0.00515, 0.01283, -0.05169),
        (0.00719318, 0.008149, 0.00572783, 3.49873e-05, 2.40967e-05, -0.000125728),
    ),
    "r_upper_leg": (
        2.7849,
        (0.00852, -0.01447, -0.12675),
        (0.0118601, 0.0121091, 0.00226097, 5.45545e-05, 0.000539357, -0.00040331),
    ),
    "r_lower_leg": (
        3.7622,
        (0.00122, -0.00618, -0.21373),
        (0.0464422, 0.0477389, 0.00483967, 3.72693e-05, -0.000851989, -0.0018043),
    ),
    "r_ankle_1": (
        0.3481,
        (-0.00137, -0.00066, -0.01409),
        (0.00024734, 0.000575349, 0.000462676, 8.99187e-06, -1.0337e-05, 5.52393e-05),
    ),
    "r_ankle_2": (
        1.9840,
        (0.04848, -0.00007, -0.03368),
        (0.00319279, 0.0126361, 0.0119344, 2.20116e-05, 0.00186233, -2.94696e-05),
    ),  # + foot plates
}

# --------------------------------------------------------------------------------------------
# Visuals: primitives in each link's frame. Left-side shapes are mirrored (y -> -y) for the right.
# --------------------------------------------------------------------------------------------

MATERIALS: dict[str, tuple[float, float, float, float]] = {
    "shell": (0.94, 0.94, 0.92, 1.0),  # white covers
    "frame": (0.55, 0.57, 0.60, 1.0),  # grey structure, sensor plates, hands
    "joint": (0.16, 0.17, 0.19, 1.0),  # dark motor housings
    "visor": (0.04, 0.04, 0.06, 1.0),  # black face
    "eyes": (0.35, 0.80, 1.00, 1.0),  # light-blue LEDs
}


@dataclass(frozen=True)
class Shape:
    """A primitive: kind "box" (size = x, y, z), "cylinder" (radius, length along z) or "sphere"."""

    kind: str
    size: tuple[float, ...]
    xyz: Vec3
    material: str
    rpy: Vec3 = (0.0, 0.0, 0.0)

    def mirrored(self) -> Shape:
        x, y, z = self.xyz
        r, p, w = self.rpy
        return Shape(self.kind, self.size, (x, -y, z), self.material, (-r, p, -w))


ALONG_X: Vec3 = (0.0, math.pi / 2, 0.0)  # a cylinder's z axis turned onto x
ALONG_Y: Vec3 = (math.pi / 2, 0.0, 0.0)  # ... onto y


def box(
    sx: float, sy: float, sz: float, at: Vec3, material: str = "shell", rpy: Vec3 = (0.0, 0.0, 0.0)
) -> Shape:
    return Shape("box", (sx, sy, sz), at, material, rpy)


def cylinder(
    radius: float, length: float, at: Vec3, material: str = "shell", rpy: Vec3 = (0.0, 0.0, 0.0)
) -> Shape:
    return Shape("cylinder", (radius, length), at, material, rpy)


def sphere(radius: float, at: Vec3, material: str = "shell") -> Shape:
    return Shape("sphere", (radius,), at, material)


CENTRE_VISUALS: dict[str, tuple[Shape, ...]] = {
    "root_link": (  # pelvis, with the hip-pitch housings
        box(0.11, 0.17, 0.09, (0.005, 0.0, 0.02)),
        cylinder(0.045, 0.03, (0.0211, 0.062, 0.0), "joint", ALONG_Y),
        cylinder(0.045, 0.03, (0.0211, -0.062, 0.0), "joint", ALONG_Y),
    ),
    "torso_1": (  # waist, roll housing at the bottom
        cylinder(0.04, 0.09, (0.0, 0.0, 0.0), "joint", ALONG_X),
        box(0.09, 0.12, 0.09, (-0.005, 0.0, 0.06), "frame"),
    ),
    "torso_2": (cylinder(0.045, 0.11, (0.0, 0.0, 0.0), "joint", ALONG_Y),),
    "chest": (  # the big white chest shell and the backpack
        box(0.17, 0.25, 0.20, (0.0, 0.0, 0.11)),
        box(0.10, 0.20, 0.18, (-0.115, 0.0, 0.11), "frame"),
        box(0.13, 0.30, 0.05, (-0.01, 0.0, 0.19)),  # shoulder yoke
        cylinder(0.03, 0.04, (0.004, 0.0, 0.205), "joint"),  # neck base
    ),
    "neck_2": (cylinder(0.022, 0.05, (0.0, 0.0, 0.0), "joint", ALONG_Y),),
    "neck_3": (cylinder(0.028, 0.06, (0.0, 0.0, 0.032), "frame"),),
    "head": (  # round white helmet with a black visor and two LED eyes
        sphere(0.105, (-0.015, 0.0, 0.085)),
        box(0.04, 0.17, 0.10, (0.07, 0.0, 0.075), "visor"),
        box(0.005, 0.03, 0.012, (0.0915, 0.035, 0.095), "eyes"),
        box(0.005, 0.03, 0.012, (0.0915, -0.035, 0.095), "eyes"),
    ),
    "realsense": (box(0.02, 0.09, 0.025, (0.005, 0.0, 0.0), "joint"),),
}

LEFT_VISUALS: dict[str, tuple[Shape, ...]] = {  # keys without the "l_" prefix
    "shoulder_1": (
        cylinder(0.04, 0.07, (0.0, 0.035, 0.0), "joint", ALONG_Y),
        sphere(0.045, (0.003, 0.085, 0.0)),
    ),
    "shoulder_2": (
        cylinder(0.035, 0.08, (0.0, 0.0, 0.0), "joint", ALONG_X),
        cylinder(0.038, 0.05, (-0.002, 0.0, -0.03)),
    ),
    "shoulder_3": (cylinder(0.036, 0.02, (0.0, 0.0, -0.012), "frame"),),
    "upper_arm": (cylinder(0.04, 0.11, (0.005, -0.0008, -0.06)),),
    "forearm": (
        cylinder(0.036, 0.08, (0.0, 0.0, 0.0), "joint", ALONG_Y),
        cylinder(0.036, 0.16, (-0.008, 0.001, -0.10)),
    ),
    "wrist_1": (sphere(0.024, (0.0, 0.0, 0.0), "joint"),),
    "hand_palm": (
        box(0.035, 0.075, 0.09, (0.005, 0.0, -0.06), "frame"),
        box(0.022, 0.07, 0.07, (0.008, 0.0, -0.14), "frame"),  # fingers, closed
        box(0.025, 0.02, 0.05, (0.02, 0.045, -0.05), "frame"),  # thumb
    ),
    "hip_1": (cylinder(0.045, 0.05, (-0.02, 0.033, -0.005), "joint", ALONG_Y),),
    "hip_2": (
        cylinder(0.045, 0.10, (0.0, 0.0, 0.0), "joint", ALONG_X),
        box(0.09, 0.08, 0.08, (0.02, 0.0, -0.045)),
    ),
    "hip_3": (
        cylinder(0.045, 0.03, (0.0, 0.0, -0.015), "frame"),
        cylinder(0.05, 0.05, (0.0, -0.0075, -0.05)),
    ),
    "upper_leg": (cylinder(0.055, 0.17, (0.005, -0.004, -0.09)),),
    "lower_leg": (
        cylinder(0.05, 0.10, (0.0, 0.0, 0.0), "joint", ALONG_Y),
        cylinder(0.048, 0.27, (0.0, 0.016, -0.165)),
    ),
    "ankle_1": (cylinder(0.032, 0.07, (0.0, 0.0, 0.0), "joint", ALONG_Y),),
    "ankle_2": (
        cylinder(0.03, 0.08, (0.0, 0.0, 0.0), "joint", ALONG_X),
        box(0.06, 0.06, 0.04, (0.02, 0.0, -0.03), "frame"),
        box(0.23, 0.10, 0.03, (0.07563, 0.0, -0.0572)),  # foot; its bottom face is the sole
    ),
}


# --------------------------------------------------------------------------------------------
# Collisions: primitives in each link's frame, sized to the bounding boxes of the real collision
# meshes of ergoCubSN002 (the fingers at rest, straight, counted in the palm's link). Their
# material is not written. Left-side shapes are mirrored for the right, as the real ones are.
# --------------------------------------------------------------------------------------------

CENTRE_COLLISIONS: dict[str, tuple[Shape, ...]] = {
    "root_link": (box(0.091, 0.12, 0.13, (0.006, 0.0, 0.031)),),
    "torso_1": (box(0.136, 0.101, 0.196, (-0.017, 0.0, 0.055)),),
    "torso_2": (box(0.084, 0.119, 0.107, (0.007, 0.0, 0.019)),),
    "chest": (box(0.276, 0.252, 0.298, (-0.021, 0.0, 0.065)),),
    "neck_2": (box(0.098, 0.08, 0.049, (-0.01, 0.0, 0.01)),),
    "neck_3": (box(0.074, 0.056, 0.119, (-0.016, 0.0, 0.033)),),
    "head": (box(0.198, 0.182, 0.226, (-0.023, 0.0, 0.032)),),
    "realsense": (box(0.025, 0.133, 0.036, (0.0, 0.0, 0.0)),),
}

LEFT_COLLISIONS: dict[str, tuple[Shape, ...]] = {  # keys without the "l_" prefix
    "shoulder_1": (box(0.068, 0.132, 0.063, (0.002, 0.058, 0.001)),),
    "shoulder_2": (box(0.075, 0.055, 0.078, (-0.001, 0.002, -0.015)),),
    "shoulder_3": (cylinder(0.033, 0.034, (0.0, -0.001, -0.013)),),
    "upper_arm": (cylinder(0.053, 0.173, (-0.002, 0.0, -0.054)),),
    "forearm": (cylinder(0.052, 0.18, (-0.016, 0.002, -0.08)),),
    "wrist_1": (box(0.062, 0.059, 0.053, (0.0, -0.006, 0.02)),),
    "hand_palm": (
        box(0.101, 0.047, 0.1, (0.001, 0.007, -0.057)),  # palm, its back at y = +0.031
        box(0.122, 0.028, 0.082, (0.01, 0.004, -0.148)),  # four fingers, straight
        box(0.121, 0.041, 0.05, (0.076, -0.007, -0.036)),  # thumb, at rest along +x
    ),
}


def _mirrored_sides(
    centre: dict[str, tuple[Shape, ...]], left: dict[str, tuple[Shape, ...]]
) -> dict[str, tuple[Shape, ...]]:
    out = dict(centre)
    for part, shapes in left.items():
        out["l_" + part] = shapes
        out["r_" + part] = tuple(s.mirrored() for s in shapes)
    return out


def visuals() -> dict[str, tuple[Shape, ...]]:
    """All visuals by link name: the centre line, the left side, and its mirror image."""
    return _mirrored_sides(CENTRE_VISUALS, LEFT_VISUALS)


def collisions() -> dict[str, tuple[Shape, ...]]:
    """All collision primitives by link name, as :func:`visuals`."""
    return _mirrored_sides(CENTRE_COLLISIONS, LEFT_COLLISIONS)


# --------------------------------------------------------------------------------------------
# Writing the URDF
# --------------------------------------------------------------------------------------------


def _num(x: float) -> str:
    """Shortest text that reads back as the same float (so the output is exact and stable)."""
    x = float(x)
    return "0" if x == 0.0 else repr(x)


def _nums(values: Sequence[float]) -> str:
    return " ".join(_num(v) for v in values)


def _origin(xyz: Vec3, rpy: Vec3) -> str:
    return f'<origin xyz="{_nums(xyz)}" rpy="{_nums(rpy)}"/>'


def _geometry(shape: Shape) -> str:
    if shape.kind == "box":
        return f'<box size="{_nums(shape.size)}"/>'
    if shape.kind == "cylinder":
        radius, length = shape.size
        return f'<cylinder radius="{_num(radius)}" length="{_num(length)}"/>'
    if shape.kind == "sphere":
        return f'<sphere radius="{_num(shape.size[0])}"/>'
    raise ValueError(f"unknown primitive kind {shape.kind!r}; use box, cylinder or sphere")


def _link(name: str, shapes: Sequence[Shape], solids: Sequence[Shape] = ()) -> list[str]:
    lines = [f'  <link name="{name}">']
    if name in INERTIALS:
        mass, com, (ixx, iyy, izz, ixy, ixz, iyz) = INERTIALS[name]
        lines += [
            "    <inertial>",
            f'      <mass value="{_num(mass)}"/>',
            f"      {_origin(com, (0.0, 0.0, 0.0))}",
            f'      <inertia ixx="{_num(ixx)}" ixy="{_num(ixy)}" ixz="{_num(ixz)}"'
            f' iyy="{_num(iyy)}" iyz="{_num(iyz)}" izz="{_num(izz)}"/>',
            "    </inertial>",
        ]
    for shape in shapes:
        rgba = MATERIALS[shape.material]
        lines += [
            "    <visual>",
            f"      {_origin(shape.xyz, shape.rpy)}",
            f"      <geometry>{_geometry(shape)}</geometry>",
            f'      <material name="{shape.material}"><color rgba="{_nums(rgba)}"/></material>',
            "    </visual>",
        ]
    for shape in solids:
        lines += [
            "    <collision>",
            f"      {_origin(shape.xyz, shape.rpy)}",
            f"      <geometry>{_geometry(shape)}</geometry>",
            "    </collision>",
        ]
    lines.append("  </link>")
    return lines


def build_urdf() -> str:
    """Return the URDF text (deterministic: a pure function of the tables above)."""
    shapes = visuals()
    solids = collisions()
    children = [row[2] for row in REVOLUTE] + [row[2] for row in FIXED]
    link_names = ["root_link"] + children
    frames_only = {"l_sole", "r_sole"}  # massless frames
    missing = sorted(set(link_names) - set(INERTIALS) - frames_only)
    if missing:
        raise ValueError(f"links without an inertial row: {missing}; add them to INERTIALS")
    stray = sorted((set(shapes) | set(solids)) - set(link_names))
    if stray:
        raise ValueError(f"visuals or collisions for unknown links: {stray}; check the names")

    lines = [
        '<?xml version="1.0" encoding="utf-8"?>',
        "<!-- Generated by `python -m robot_model.ergocub.generate`; do not edit by hand.",
        "     NeME's own ergoCub description: kinematics and lumped inertials of ergoCubSN001",
        "     (icub-tech-iit/ergocub-software, BSD-3-Clause), primitive visuals and collisions. -->",
        '<robot name="ergoCub">',
    ]
    for name in link_names:
        lines += _link(name, shapes.get(name, ()), solids.get(name, ()))
    for name, parent, child, xyz, rpy, axis, (lower, upper) in REVOLUTE:
        lines += [
            f'  <joint name="{name}" type="revolute">',
            f"    {_origin(xyz, rpy)}",
            f'    <axis xyz="{_nums(axis)}"/>',
            f'    <parent link="{parent}"/>',
            f'    <child link="{child}"/>',
            f'    <limit lower="{_num(lower)}" upper="{_num(upper)}" effort="{_num(EFFORT_LIMIT)}"'
            f' velocity="{_num(VELOCITY_LIMIT)}"/>',
            "  </joint>",
        ]
    for name, parent, child, xyz, rpy in FIXED:
        lines += [
            f'  <joint name="{name}" type="fixed">',
            f"    {_origin(xyz, rpy)}",
            f'    <parent link="{parent}"/>',
            f'    <child link="{child}"/>',
            "  </joint>",
        ]
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--output", type=Path, default=OUTPUT, help=f"where to write (default {OUTPUT.name})"
    )
    parser.add_argument(
        "--check", action="store_true", help="do not write; exit 1 if the file differs"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    text = build_urdf()
    if args.check:
        current = args.output.read_text(encoding="utf-8") if args.output.exists() else ""
        if current != text:
            logger.error("%s is stale; run `python -m robot_model.ergocub.generate`", args.output)
            return 1
        logger.info("%s is up to date", args.output)
        return 0
    args.output.write_text(text, encoding="utf-8")
    logger.info("wrote %s (%d bytes)", args.output, len(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
