"""Batched forward kinematics (keypoints, link poses) and gravity torques.

Example::

    import numpy as np
    from robot_model import Kinematics, load_ergocub
    kin = Kinematics(load_ergocub(visuals=False))
    q = np.zeros((100, 21))                  # T frames x the 21 controlled joints
    points = kin.keypoints(q)                # (100, 21, 3) metres, in root_link
    tau = kin.gravity_torques(q, payload_kg=2.0)   # (100, 8) N m, shoulders and elbows

The forward kinematics are vectorised over frames with numpy: each joint's fixed placement and
axis are read once from the Pinocchio model, then for every joint (a Python loop over joints,
never over frames) the T local rotations come from Rodrigues' formula and are composed along
the tree with one matrix product. The results equal Pinocchio's to rounding error.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .model import RobotModel, RobotModelError

logger = logging.getLogger(__name__)

#: The 21 controlled joints of ergoCub's upper body, in the order of NeME's ``joints`` channel.
CONTROLLED_JOINTS: tuple[str, ...] = (
    "neck_pitch",
    "neck_roll",
    "neck_yaw",
    "camera_tilt",
    "torso_pitch",
    "torso_roll",
    "torso_yaw",
    *(
        f"{side}_{j}"
        for side in ("l", "r")
        for j in (
            "shoulder_pitch",
            "shoulder_roll",
            "shoulder_yaw",
            "elbow",
            "wrist_roll",
            "wrist_pitch",
            "wrist_yaw",
        )
    ),
)

#: The joints whose gravity torques matter for the arm motor currents (left, then right).
ARM_TORQUE_JOINTS: tuple[str, ...] = tuple(
    f"{side}_{j}"
    for side in ("l", "r")
    for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")
)

#: Frames holding a carried payload (half of its mass each).
PALM_FRAMES: tuple[str, ...] = ("l_hand_palm", "r_hand_palm")

_CHUNK = 4096  # frames per block: keeps the per-joint work arrays in cache


class KinematicsError(RobotModelError, ValueError):
    """Bad input to a kinematics function (shape, names, values)."""


@dataclass(frozen=True)
class _Joint:
    """One Pinocchio joint, prepared for batched evaluation."""

    parent: int  # index of the parent joint (0 = universe)
    column: int  # column of the input array driving it, or -1 (held at its neutral value)
    prismatic: bool
    axis: np.ndarray  # unit axis in the joint frame
    # [A | B | C | p0]: placement rotation A, A K, A K^2 (K = cross-product matrix of the axis)
    # and placement translation p0, as a (3, 10) block for a single matrix product per joint.
    block: np.ndarray
    neutral: float


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


class Kinematics:
    """Forward kinematics and gravity torques of a fixed-base robot, batched over frames.

    Example::

        kin = Kinematics(load_ergocub(visuals=False), keypoint_frames=["l_hand_palm", "head"])
        kin.keypoints(np.zeros((5, 21))).shape      # (5, 2, 3)

    Args:
        robot: a :class:`RobotModel` (or a bare ``pinocchio.Model``).
        joint_names: the joints given, in the column order of ``q``; every other joint of the
            model stays at its neutral value (0 for revolute joints).
        keypoint_frames: frames returned by :meth:`keypoints`; default the child links of
            ``joint_names``.
        base_frame: positions are expressed in this frame (default ``root_link`` when the model
            has it, else the model's world).
    """

    def __init__(
        self,
        robot: RobotModel | pin.Model,
        joint_names: Sequence[str] = CONTROLLED_JOINTS,
        keypoint_frames: Sequence[str] | None = None,
        base_frame: str | None = None,
    ) -> None:
        model = robot.model if isinstance(robot, RobotModel) else robot
        self.model: pin.Model = model
        self.joint_names: tuple[str, ...] = tuple(joint_names)
        self._joint_ids = [self._joint_id(n) for n in self.joint_names]
        for name, jid in zip(self.joint_names, self._joint_ids):
            if model.joints[jid].nq != 1 or model.joints[jid].nv != 1:
                raise KinematicsError(
                    f"joint {name!r} has {model.joints[jid].nq} configuration values; "
                    "only 1-dof (revolute or prismatic) joints can be driven"
                )
        self._joints = self._prepare_joints()
        if keypoint_frames is None:
            keypoint_frames = [self._child_link(jid) for jid in self._joint_ids]
        self.keypoint_frames: tuple[str, ...] = tuple(keypoint_frames)
        self._keypoint_ids = [self._frame_id(n) for n in self.keypoint_frames]
        self.link_names: tuple[str, ...] = tuple(
            f.name for f in model.frames if f.type == pin.FrameType.BODY
        )
        if base_frame is None:
            base_frame = "root_link" if model.existFrame("root_link") else None
        self.base_frame = base_frame
        self._base_id = self._frame_id(base_frame) if base_frame is not None else None
        self._neutral = pin.neutral(model)

    # ---------------------------------------------------------------- model bookkeeping

    def _joint_id(self, name: str) -> int:
        if not self.model.existJointName(name):
            known = ", ".join(list(self.model.names)[1:])
            raise KinematicsError(
                f"joint {name!r} is not in model {self.model.name!r}; its joints are: {known}"
            )
        return int(self.model.getJointId(name))

    def _frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            links = ", ".join(f.name for f in self.model.frames if f.type == pin.FrameType.BODY)
            raise KinematicsError(
                f"frame {name!r} is not in model {self.model.name!r}; its links are: {links}"
            )
        return int(self.model.getFrameId(name))

    def _child_link(self, jid: int) -> str:
        for frame in self.model.frames:
            if frame.parentJoint == jid and frame.type == pin.FrameType.BODY:
                return frame.name
        return self.model.names[jid]

    def _prepare_joints(self) -> list[_Joint | None]:
        model = self.model
        columns = {jid: c for c, jid in enumerate(self._joint_ids)}
        neutral = pin.neutral(model)
        joints: list[_Joint | None] = [None]
        for jid in range(1, model.njoints):
            jm = model.joints[jid]
            name = model.names[jid]
            if jm.nq != 1 or jm.nv != 1:
                if jid in columns:
                    raise KinematicsError(f"joint {name!r} ({jm.shortname()}) is not a 1-dof joint")
                raise KinematicsError(
                    f"joint {name!r} of type {jm.shortname()} is not supported by the batched "
                    "kinematics (revolute and prismatic only); fix it in the URDF"
                )
            jd = jm.createData()
            jm.calc(jd, np.zeros(1))
            motion = np.asarray(jd.S).reshape(6)
            linear, angular = motion[:3], motion[3:]
            prismatic = bool(np.linalg.norm(angular) < 1e-12)
            axis = linear if prismatic else angular
            if abs(np.linalg.norm(axis) - 1.0) > 1e-9 or (
                not prismatic and np.linalg.norm(linear) > 1e-12
            ):
                raise KinematicsError(
                    f"joint {name!r} ({jm.shortname()}) is neither a pure rotation nor a translation"
                )
            placement = model.jointPlacements[jid]
            A = np.asarray(placement.rotation)
            K = _skew(axis)
            block = np.hstack(
                [A, A @ K, A @ K @ K, np.asarray(placement.translation).reshape(3, 1)]
            )
            joints.append(
                _Joint(
                    int(model.parents[jid]),
                    columns.get(jid, -1),
                    prismatic,
                    axis.copy(),
                    block,
                    float(neutral[jm.idx_q]),
                )
            )
        return joints

    def _needed(self, frame_ids: Sequence[int], extra_joints: Sequence[int] = ()) -> list[int]:
        """Joints (sorted, parents first) on the paths from the root to the given frames."""
        needed: set[int] = set()
        starts = [self.model.frames[f].parentJoint for f in frame_ids] + list(extra_joints)
        if self._base_id is not None:
            starts.append(self.model.frames[self._base_id].parentJoint)
        for jid in starts:
            while jid > 0 and jid not in needed:
                needed.add(jid)
                jid = int(self.model.parents[jid])
        return sorted(needed)

    # ---------------------------------------------------------------- input checks

    def _check_q(self, q: np.ndarray) -> tuple[np.ndarray, bool]:
        arr = np.asarray(q, dtype=np.float64)
        single = arr.ndim == 1
        if single:
            arr = arr[None, :]
        n = len(self.joint_names)
        if arr.ndim != 2 or arr.shape[1] != n:
            got = f"{arr.shape[-1]} columns" if arr.ndim == 2 else f"shape {np.shape(q)}"
            raise KinematicsError(
                f"q has {got}; expected (T, {n}) with {n} joints: {', '.join(self.joint_names)}"
            )
        if not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0]
            raise KinematicsError(
                f"q is not finite at frame {bad[0]}, joint {self.joint_names[bad[1]]!r}"
            )
        return arr, single

    # ---------------------------------------------------------------- batched kinematics

    def _joint_placements(
        self, q: np.ndarray, joint_ids: Sequence[int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (njoints, 3, 3, T) and translations (njoints, 3, T) of the given joints.

        Frames are the last, contiguous axis: every entry of every matrix is one length-T vector,
        so Rodrigues' formula and the composition are a few vector operations per joint, and the
        product with the joint's constant (3, 10) block is one batched matrix multiplication.
        Entries of joints not listed are left uninitialised; the universe (0) is the identity.
        """
        T = q.shape[0]
        R = np.empty((self.model.njoints, 3, 3, T))
        p = np.empty((self.model.njoints, 3, T))
        R[0] = np.eye(3)[:, :, None]
        p[0] = 0.0
        for jid in joint_ids:
            j = self._joints[jid]
            assert j is not None
            theta = q[:, j.column] if j.column >= 0 else np.full(T, j.neutral)
            # X[i, c, t] = sum_k R_parent[i, k, t] block[k, c]: R_parent [A | A K | A K^2 | p0]
            X = (
                np.matmul(j.block.T, R[j.parent])
                if j.parent
                else np.broadcast_to(j.block[:, :, None], (3, 10, T))
            )
            if j.prismatic:
                R[jid] = X[:, 0:3]
                p[jid] = X[:, 9] + p[j.parent] + theta * np.einsum("ijt,j->it", X[:, 0:3], j.axis)
            else:  # Rodrigues: R_local = A (I + sin K + (1 - cos) K^2)
                np.multiply(X[:, 3:6], np.sin(theta), out=R[jid])
                R[jid] += X[:, 0:3]
                R[jid] += X[:, 6:9] * (1.0 - np.cos(theta))
                np.add(X[:, 9], p[j.parent], out=p[jid])
        return R, p

    def _frames(
        self, q: np.ndarray, frame_ids: Sequence[int], rotations: bool
    ) -> tuple[np.ndarray | None, np.ndarray]:
        """Positions (T, F, 3) and optionally rotations (T, F, 3, 3) of frames, in the base frame."""
        T = q.shape[0]
        out_p = np.empty((T, len(frame_ids), 3))
        out_R = np.empty((T, len(frame_ids), 3, 3)) if rotations else None
        needed = self._needed(frame_ids)
        frames = [self.model.frames[f] for f in frame_ids]
        base = self.model.frames[self._base_id] if self._base_id is not None else None
        base_moves = base is not None and base.parentJoint != 0
        # A base frame fixed to the world (e.g. root_link) is a constant change of coordinates.
        base_inv = (
            base.placement.inverse() if base is not None and not base_moves else pin.SE3.Identity()
        )
        Rb0, pb0 = np.asarray(base_inv.rotation), np.asarray(base_inv.translation)
        for start in range(0, T, _CHUNK):
            block = q[start : start + _CHUNK]
            t = block.shape[0]
            R, p = self._joint_placements(block, needed)
            if base_moves:  # (3, 3, t) and (3, t): the inverse of the base pose, per frame
                assert base is not None
                Rw = np.einsum(
                    "ijt,jk->ikt", R[base.parentJoint], np.asarray(base.placement.rotation)
                )
                pw = (
                    np.einsum(
                        "ijt,j->it", R[base.parentJoint], np.asarray(base.placement.translation)
                    )
                    + p[base.parentJoint]
                )
                Rb = np.swapaxes(Rw, 0, 1)
                pb = -np.einsum("ijt,jt->it", Rb, pw)
            for k, frame in enumerate(frames):
                Rj, pj = R[frame.parentJoint], p[frame.parentJoint]
                pos = (
                    np.einsum("ijt,j->it", Rj, np.asarray(frame.placement.translation)) + pj
                )  # (3, t) world
                rot = (
                    np.einsum("ijt,jk->ikt", Rj, np.asarray(frame.placement.rotation))
                    if out_R is not None
                    else None
                )
                if base_moves:
                    pos = np.einsum("ijt,jt->it", Rb, pos) + pb
                    rot = np.einsum("ijt,jkt->ikt", Rb, rot) if rot is not None else None
                elif base is not None:
                    pos = Rb0 @ pos + pb0[:, None]
                    rot = np.einsum("ij,jkt->ikt", Rb0, rot) if rot is not None else None
                out_p[start : start + t, k] = pos.T
                if out_R is not None:
                    out_R[start : start + t, k] = np.moveaxis(rot, -1, 0)
        return out_R, out_p

    def keypoints(self, q: np.ndarray) -> np.ndarray:
        """Keypoint positions (T, K, 3) [m] in the base frame, for joint angles q (T, J).

        Example::

            kin.keypoints(np.zeros((10, 21)))[:, kin.keypoint_frames.index("head")]

        A 1-D ``q`` of length J gives (K, 3).
        """
        arr, single = self._check_q(q)
        _, pos = self._frames(arr, self._keypoint_ids, rotations=False)
        return pos[0] if single else pos

    def poses(self, q: np.ndarray, frames: Sequence[str] | None = None) -> np.ndarray:
        """Homogeneous poses (T, F, 4, 4) in the base frame; default every link (``link_names``).

        Example::

            M = kin.poses(q)                     # pose visual i with M[t, kin.link_names.index(link)]
        """
        arr, single = self._check_q(q)
        names = self.link_names if frames is None else tuple(frames)
        R, p = self._frames(arr, [self._frame_id(n) for n in names], rotations=True)
        assert R is not None
        out = np.zeros(R.shape[:2] + (4, 4))
        out[..., :3, :3] = R
        out[..., :3, 3] = p
        out[..., 3, 3] = 1.0
        return out[0] if single else out

    # ---------------------------------------------------------------- gravity

    def gravity_torques(
        self,
        q: np.ndarray,
        payload_kg: float | np.ndarray = 0.0,
        joints: Sequence[str] = ARM_TORQUE_JOINTS,
        payload_frames: Sequence[str] = PALM_FRAMES,
    ) -> np.ndarray:
        """Gravity torques (T, len(joints)) [N m] holding the robot (and a payload) still.

        Example::

            tau = kin.gravity_torques(q, payload_kg=2.0)     # (T, 8): l/r shoulder x3, elbow

        Equals Pinocchio's generalised gravity (RNEA with v = a = 0) for a fixed base with
        gravity along the model's world -z. The payload is a point mass split equally over the
        origins of ``payload_frames`` (the palms); ``payload_kg`` is one mass or one per frame.
        Computed in closed form over all frames at once:
        tau_i = -a_i . ((sum_b m_b c_b - M_i o_i) x g) over the bodies b below joint i.
        """
        arr, single = self._check_q(q)
        T = arr.shape[0]
        payload = np.asarray(payload_kg, dtype=np.float64)
        if payload.ndim == 0:
            payload = np.full(T, float(payload))
        if payload.shape != (T,):
            raise KinematicsError(
                f"payload_kg has shape {payload.shape}; expected a number or ({T},), one per frame"
            )
        if not np.all(np.isfinite(payload)) or np.any(payload < 0):
            raise KinematicsError("payload_kg must be finite and >= 0 (kilograms)")
        torque_ids = [self._joint_id(n) for n in joints]
        for name, jid in zip(joints, torque_ids):
            if self._joints[jid].prismatic:  # type: ignore[union-attr]
                raise KinematicsError(
                    f"joint {name!r} is prismatic; gravity_torques reports revolute joints"
                )
        payload_ids = [self._frame_id(n) for n in payload_frames]
        model = self.model
        bodies = sorted({b for jid in torque_ids for b in model.subtrees[jid]})
        needed = self._needed(payload_ids, list(torque_ids) + bodies)
        gravity = np.asarray(model.gravity.linear, dtype=np.float64)
        mass = np.array([model.inertias[b].mass for b in range(model.njoints)])
        lever = np.array([np.asarray(model.inertias[b].lever) for b in range(model.njoints)])
        pay_parent = np.array([model.frames[f].parentJoint for f in payload_ids], dtype=int)
        pay_local = np.array(
            [np.asarray(model.frames[f].placement.translation) for f in payload_ids]
        ).reshape(-1, 3)
        share = 1.0 / max(len(payload_ids), 1)
        out = np.empty((T, len(torque_ids)))
        for start in range(0, T, _CHUNK):
            block = arr[start : start + _CHUNK]
            m_pay = payload[start : start + _CHUNK] * share  # (t,)
            R, p = self._joint_placements(block, needed)
            t = block.shape[0]
            com = {b: np.einsum("ijt,j->it", R[b], lever[b]) + p[b] for b in bodies}  # (3, t) world
            pay_pos = [
                np.einsum("ijt,j->it", R[j], v) + p[j] for j, v in zip(pay_parent, pay_local)
            ]
            for k, jid in enumerate(torque_ids):
                subtree = [int(b) for b in model.subtrees[jid]]
                moment = sum(mass[b] * com[b] for b in subtree)  # sum of m c over the subtree
                total = np.full(t, mass[subtree].sum())
                for f, parent in enumerate(pay_parent):
                    if parent in subtree:
                        moment = moment + m_pay * pay_pos[f]
                        total = total + m_pay
                lever_arm = moment - total * p[jid]
                axis = np.einsum("ijt,j->it", R[jid], self._joints[jid].axis)  # type: ignore[union-attr]
                torque = np.cross(lever_arm, gravity, axis=0)
                out[start : start + t, k] = -np.einsum("it,it->t", axis, torque)
        return out[0] if single else out

    # ---------------------------------------------------------------- Pinocchio baselines

    def full_configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio configurations (T, nq): neutral, with the driven joints set from q (T, J)."""
        arr, single = self._check_q(q)
        full = np.tile(self._neutral, (arr.shape[0], 1))
        full[:, [self.model.joints[j].idx_q for j in self._joint_ids]] = arr
        return full[0] if single else full

    def reference_keypoints(self, q: np.ndarray) -> np.ndarray:
        """:meth:`keypoints` computed frame by frame with Pinocchio (the slow baseline)."""
        arr, _ = self._check_q(q)
        full = self.full_configuration(arr)
        data = self.model.createData()
        out = np.empty((arr.shape[0], len(self._keypoint_ids), 3))
        for t in range(arr.shape[0]):
            pin.forwardKinematics(self.model, data, full[t])
            pin.updateFramePlacements(self.model, data)
            base = (
                data.oMf[self._base_id].inverse()
                if self._base_id is not None
                else pin.SE3.Identity()
            )
            for k, fid in enumerate(self._keypoint_ids):
                out[t, k] = (base * data.oMf[fid]).translation
        return out

    def reference_gravity_torques(
        self,
        q: np.ndarray,
        payload_kg: float | np.ndarray = 0.0,
        joints: Sequence[str] = ARM_TORQUE_JOINTS,
        payload_frames: Sequence[str] = PALM_FRAMES,
    ) -> np.ndarray:
        """:meth:`gravity_torques` frame by frame with Pinocchio's RNEA (point masses appended)."""
        arr, _ = self._check_q(q)
        payload = np.broadcast_to(np.asarray(payload_kg, dtype=np.float64), (arr.shape[0],))
        full = self.full_configuration(arr)
        cols = [self.model.joints[self._joint_id(n)].idx_v for n in joints]
        frames = [self.model.frames[self._frame_id(n)] for n in payload_frames]
        out = np.empty((arr.shape[0], len(cols)))
        for t in range(arr.shape[0]):
            model = self.model.copy()
            for frame in frames:
                point = pin.Inertia(
                    payload[t] / len(frames),
                    np.asarray(frame.placement.translation),
                    np.zeros((3, 3)),
                )
                model.appendBodyToJoint(frame.parentJoint, point, pin.SE3.Identity())
            data = model.createData()
            zero = np.zeros(model.nv)
            out[t] = pin.rnea(model, data, full[t], zero, zero)[cols]
        return out


def gravity_torques(
    robot: RobotModel | Kinematics,
    q: np.ndarray,
    payload_kg: float | np.ndarray = 0.0,
    joints: Sequence[str] = ARM_TORQUE_JOINTS,
) -> np.ndarray:
    """Gravity torques of ``joints`` (default the 8 shoulder/elbow joints) for q (T, 21).

    Example::

        tau = gravity_torques(load_ergocub(visuals=False), np.zeros((1, 21)), payload_kg=2.0)

    See :meth:`Kinematics.gravity_torques`.
    """
    kin = robot if isinstance(robot, Kinematics) else Kinematics(robot)
    return kin.gravity_torques(q, payload_kg, joints)
