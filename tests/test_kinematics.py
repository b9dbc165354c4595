"""Batched forward kinematics and gravity torques against Pinocchio's own algorithms."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from robot_model import (
    ARM_TORQUE_JOINTS,
    CONTROLLED_JOINTS,
    Kinematics,
    KinematicsError,
    embedded_urdf,
    gravity_torques,
    load_icub,
    load_urdf,
)

SN001 = (
    Path(__file__).resolve().parents[1].parent
    / "shared"
    / "robots"
    / "ergoCub"
    / "robots"
    / "ergoCubSN001"
    / "model.urdf"
)
needs_shared = pytest.mark.skipif(
    not SN001.is_file(), reason="../shared/robots (real ergoCub URDFs) absent"
)


@pytest.fixture(scope="module")
def kin():
    return Kinematics(load_urdf(embedded_urdf(), visuals=False))


def random_q(kin: Kinematics, n: int, seed: int = 0) -> np.ndarray:
    model = kin.model
    idx = [model.joints[model.getJointId(name)].idx_q for name in kin.joint_names]
    rng = np.random.default_rng(seed)
    return rng.uniform(model.lowerPositionLimit[idx], model.upperPositionLimit[idx], (n, len(idx)))


def test_controlled_joints_follow_the_joints_channel_order():
    assert len(CONTROLLED_JOINTS) == 21
    assert CONTROLLED_JOINTS[:7] == (
        "neck_pitch",
        "neck_roll",
        "neck_yaw",
        "camera_tilt",
        "torso_pitch",
        "torso_roll",
        "torso_yaw",
    )
    assert CONTROLLED_JOINTS[7:14] == tuple(
        "l_" + j
        for j in (
            "shoulder_pitch",
            "shoulder_roll",
            "shoulder_yaw",
            "elbow",
            "wrist_roll",
            "wrist_pitch",
            "wrist_yaw",
        )
    )
    assert CONTROLLED_JOINTS[14:] == tuple("r_" + j[2:] for j in CONTROLLED_JOINTS[7:14])


def test_default_keypoints_are_the_child_links_of_the_controlled_joints(kin):
    assert len(kin.keypoint_frames) == 21
    assert kin.keypoint_frames[CONTROLLED_JOINTS.index("neck_yaw")] == "head"
    assert kin.keypoint_frames[CONTROLLED_JOINTS.index("camera_tilt")] == "realsense"
    assert kin.keypoint_frames[CONTROLLED_JOINTS.index("torso_yaw")] == "chest"
    assert kin.keypoint_frames[CONTROLLED_JOINTS.index("l_wrist_pitch")] == "l_hand_palm"


def test_batched_keypoints_equal_the_per_frame_pinocchio_loop(kin):
    q = random_q(kin, 3000)
    points = kin.keypoints(q)
    assert points.shape == (3000, 21, 3) and points.dtype == np.float64
    np.testing.assert_allclose(points, kin.reference_keypoints(q), rtol=0, atol=1e-9)


def test_keypoints_use_pinocchio_directly_not_only_our_baseline(kin):
    q = random_q(kin, 5, seed=3)
    model, data = kin.model, kin.model.createData()
    full = kin.full_configuration(q)
    for t in range(len(q)):
        pin.framesForwardKinematics(model, data, full[t])
        head = data.oMf[model.getFrameId("head")].translation
        np.testing.assert_allclose(
            kin.keypoints(q[t])[kin.keypoint_frames.index("head")], head, atol=1e-12
        )


def test_keypoints_move_with_the_joints_and_zero_pose_is_sensible(kin):
    zero = kin.keypoints(np.zeros(21))
    assert zero.shape == (21, 3)
    head = zero[kin.keypoint_frames.index("head")]
    assert 0.5 < head[2] < 0.6 and abs(head[1]) < 1e-9
    palm_l = zero[kin.keypoint_frames.index("l_hand_palm")]
    palm_r = zero[kin.keypoint_frames.index("r_hand_palm")]
    np.testing.assert_allclose(palm_l * [1, -1, 1], palm_r, atol=2e-3)  # left/right mirror images
    q = np.zeros(21)
    q[CONTROLLED_JOINTS.index("l_shoulder_pitch")] = -np.pi / 2  # arm forward
    raised = kin.keypoints(q)[kin.keypoint_frames.index("l_hand_palm")]
    assert raised[0] > palm_l[0] + 0.25 and raised[2] > palm_l[2] + 0.25


def test_configurable_frames_and_poses_for_rendering(kin):
    custom = Kinematics(kin.model, keypoint_frames=["l_sole", "head"])
    q = random_q(kin, 50)
    assert custom.keypoints(q).shape == (50, 2, 3)
    np.testing.assert_allclose(
        custom.keypoints(q)[:, 0], np.broadcast_to(custom.keypoints(np.zeros(21))[0], (50, 3))
    )
    poses = kin.poses(q)
    assert poses.shape == (50, len(kin.link_names), 4, 4)
    assert {"root_link", "chest", "head", "l_sole", "r_hand_palm"} <= set(kin.link_names)
    model, data = kin.model, kin.model.createData()
    full = kin.full_configuration(q)
    for t in (0, 17, 49):
        pin.framesForwardKinematics(model, data, full[t])
        for i, name in enumerate(kin.link_names):
            np.testing.assert_allclose(
                poses[t, i], data.oMf[model.getFrameId(name)].homogeneous, atol=1e-9
            )


def test_positions_are_relative_to_the_base_frame(kin):
    rel = Kinematics(kin.model, keypoint_frames=["head", "chest"], base_frame="chest")
    q = random_q(kin, 200, seed=5)
    out = rel.keypoints(q)
    np.testing.assert_allclose(out[:, 1], 0.0, atol=1e-12)  # the chest is at its own origin
    np.testing.assert_allclose(out, rel.reference_keypoints(q), atol=1e-9)


@needs_shared
def test_batched_fk_on_the_real_sn001_equals_pinocchio():
    real = Kinematics(load_urdf(SN001, visuals=False))
    q = random_q(real, 500, seed=2)
    np.testing.assert_allclose(real.keypoints(q), real.reference_keypoints(q), atol=1e-9)


@needs_shared
def test_embedded_keypoints_equal_sn001_keypoints():
    ours = Kinematics(load_urdf(embedded_urdf(), visuals=False))
    real = Kinematics(load_urdf(SN001, visuals=False))
    assert ours.keypoint_frames == real.keypoint_frames
    q = random_q(ours, 2000, seed=4)
    assert np.abs(ours.keypoints(q) - real.keypoints(q)).max() < 1e-6


def test_other_robots_work_too():
    robot = load_icub(visuals=False)
    with pytest.raises(KinematicsError, match="joint 'camera_tilt' is not in model"):
        Kinematics(robot)  # iCub has no camera_tilt: say so, and list its joints
    upper = [n for n in robot.joint_names if not any(k in n for k in ("hip", "knee", "ankle"))]
    icub = Kinematics(robot, joint_names=upper, keypoint_frames=["l_hand", "r_hand", "head"])
    q = random_q(icub, 100)
    np.testing.assert_allclose(icub.keypoints(q), icub.reference_keypoints(q), atol=1e-9)


def test_bad_inputs_raise_clear_messages(kin):
    with pytest.raises(
        KinematicsError, match=r"q has 20 columns; expected .*21 joints: neck_pitch, neck_roll"
    ):
        kin.keypoints(np.zeros((4, 20)))
    with pytest.raises(KinematicsError, match="shape"):
        kin.keypoints(np.zeros((2, 3, 21)))
    q = np.zeros((3, 21))
    q[1, 4] = np.nan
    with pytest.raises(KinematicsError, match="frame 1, joint 'torso_pitch'"):
        kin.keypoints(q)
    with pytest.raises(KinematicsError, match="frame 'l_hand' is not in model"):
        Kinematics(kin.model, keypoint_frames=["l_hand"])
    with pytest.raises(KinematicsError, match="joint 'l_thumb' is not in model"):
        Kinematics(kin.model, joint_names=["l_thumb"])
    with pytest.raises(KinematicsError, match="payload_kg has shape"):
        kin.gravity_torques(np.zeros((3, 21)), payload_kg=np.ones(4))
    with pytest.raises(KinematicsError, match=">= 0"):
        kin.gravity_torques(np.zeros((3, 21)), payload_kg=-1.0)


def test_gravity_torques_equal_pinocchio_rnea_with_the_payload(kin):
    q = random_q(kin, 200, seed=7)
    payload = np.random.default_rng(0).uniform(0.0, 3.0, 200)
    tau = kin.gravity_torques(q, payload)
    assert tau.shape == (200, 8)
    np.testing.assert_allclose(tau, kin.reference_gravity_torques(q, payload), atol=1e-9)
    # without payload: Pinocchio's generalised gravity
    model, data = kin.model, kin.model.createData()
    full = kin.full_configuration(q[:5])
    cols = [model.joints[model.getJointId(n)].idx_v for n in ARM_TORQUE_JOINTS]
    expected = np.array([pin.computeGeneralizedGravity(model, data, f)[cols] for f in full])
    np.testing.assert_allclose(kin.gravity_torques(q[:5]), expected, atol=1e-9)


def test_a_payload_held_forward_loads_the_shoulders_more(kin):
    q = np.zeros(21)
    for side in ("l", "r"):
        q[CONTROLLED_JOINTS.index(f"{side}_shoulder_pitch")] = -np.pi / 2  # arms straight forward
    empty = gravity_torques(kin, q)
    loaded = gravity_torques(kin, q, payload_kg=2.0)
    assert empty.shape == (8,)
    for side in ("l", "r"):
        k = ARM_TORQUE_JOINTS.index(f"{side}_shoulder_pitch")
        assert abs(loaded[k]) > abs(empty[k]) + 1.0  # about 1 kg at ~0.35 m: > 3 N m more
        e = ARM_TORQUE_JOINTS.index(f"{side}_elbow")
        assert abs(loaded[e]) > abs(empty[e])
    hanging = gravity_torques(kin, np.zeros(21), payload_kg=2.0)
    k = ARM_TORQUE_JOINTS.index("l_shoulder_pitch")
    assert abs(hanging[k]) < abs(loaded[k])  # arms down: the payload barely loads the pitch
