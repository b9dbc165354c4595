"""The payload in the closed-loop bench: a rigid box simulated by MuJoCo, held (or not) by the
robot's hands and forearms, for many trials at once.

Example:
    >>> import numpy as np
    >>> world = PayloadWorld(n_trials=2)
    >>> hands = world.level_palms(centre=(0.35, 0.0, 0.95), gap_m=0.02)
    >>> world.set_hands(hands)
    >>> world.place_box(np.array([[0.35, 0.0, 0.95 + world.box_on_palms_m]] * 2))
    >>> for _ in range(10):
    ...     world.step(hands, 0.1)             # one policy step of 100 ms each
    >>> world.held().tolist()
    [True, True]

Physics (MuJoCo): the payload is a free rigid box (``PayloadConfig``: 1 kg, 30 x 20 x 15 cm,
friction 0.8, as a parcel handed over in the paper's payload tasks). The robot's hands are the
collision geometry of the robot description (:func:`robot_model.collision_shapes`) of the links
from the elbow down (:data:`HAND_LINKS`: forearm, wrist, palm; the fingers, at rest, belong to
the palm), placed in each link's frame as the description places them. With the embedded
description these are primitives sized from the real robot (``robot_model.ergocub.generate``):
the forearm a cylinder of radius 5.2 cm, the palm a box of 10.1 x 4.7 x 10 cm with the straight
fingers (12.2 x 2.8 x 8.2 cm) and the thumb beside it. A real description brings its collision
meshes (STL), loaded as MuJoCo mesh geoms: MuJoCo collides their convex hulls, which for each
rigid part of a hand (palm shell, phalanx, forearm shell) is close to the part itself.

Each link is a free body pulled onto its target, the link's placement from the robot's measured
pose (forward kinematics, batched over trials, in the bench), by a stiff weld constraint to a
mocap body (time constant 5 ms), so that it has the velocity of the motion and carries the box
by friction rather than teleporting under it. Every trial lives in the same MuJoCo model, 10 m
from the next along x, and all trials advance together in one ``mj_step``. Only the box collides
with the hands (``contype``/``conaffinity``): a robot's links never collide with each other.

Contacts: ``condim`` 3 (sliding friction, no torsional or rolling friction), MuJoCo's elliptic
friction cones with ``impratio`` 10, so that static friction holds up to the friction angle
(``atan(friction)``; checked in the tests); the friction of a pair is the larger of the two
geoms' (both ``PayloadConfig.friction``).

Held, from the simulation: the box touches a geometry of each hand (forearm, wrist or palm) and
its centre has not fallen more than ``PayloadConfig.fallen_m`` below the lower palm. A box
carried on two hands rocks as the hands move and may rest on one of them for a moment: it is
still held while it touches one hand no longer than ``PayloadConfig.contact_gap_s`` (0.3 s)
after it last touched both (sampled at each policy step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from neme.errors import ConfigError
from neme.fields import check_numbers

__all__ = [
    "HAND_LINKS",
    "PALM_CENTRE_M",
    "PALM_NORMALS",
    "HandPoses",
    "PayloadConfig",
    "PayloadWorld",
]

#: Distance between two trials' origins along x (m): far beyond any reach, so that MuJoCo's
#: broad phase never pairs geometries of different trials.
TRIAL_SPACING_M = 10.0
#: Where a box that is not in play waits (trial-local, m): far below everything, asleep.
PARKED = np.array([0.0, 0.0, -50.0])
#: The links whose collision geometry holds the box: left side, then right side.
HAND_LINKS = (
    "l_forearm",
    "l_wrist_1",
    "l_wrist_2",
    "l_hand_palm",
    "r_forearm",
    "r_wrist_1",
    "r_wrist_2",
    "r_hand_palm",
)
_PALMS = (3, 7)  # indices of the palm links in HAND_LINKS
#: The side of each palm (left, right) the bench turns up to carry, in the palm link's frame.
#: (It is the back of the real hand: the real fingers flex toward the other side.)
PALM_NORMALS = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
#: The palm's centre, from the wrist along the hand (-z of the palm link frame) (m).
PALM_CENTRE_M = 0.06
#: Half the palm's width (its x in the palm link frame) (m), for placing palms side by side.
PALM_HALF_WIDTH_M = 0.05


@dataclass(frozen=True)
class PayloadConfig:
    """The box, the hands' links and the simulation step.

    Example:
        >>> PayloadConfig().mass_kg, PayloadConfig(mass_kg=2.0).box_half_m
        (1.0, (0.15, 0.1, 0.075))
    """

    mass_kg: float = 1.0
    box_half_m: tuple[float, float, float] = (0.15, 0.10, 0.075)
    friction: float = 0.8
    hand_mass_kg: float = 0.3
    timestep_s: float = 0.002
    weld_time_constant_s: float = 0.005
    fallen_m: float = 0.10
    contact_gap_s: float = 0.3

    def __post_init__(self) -> None:
        check_numbers(self, ["mass_kg", "friction", "hand_mass_kg", "timestep_s",
                             "weld_time_constant_s", "fallen_m", "contact_gap_s"],
                      ConfigError)  # fmt: skip
        v = np.asarray(self.box_half_m, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v) & (v > 0)):
            raise ConfigError(f"PayloadConfig.box_half_m must be 3 positive half-sizes, not {v!r}")
        if self.weld_time_constant_s < 2 * self.timestep_s:
            raise ConfigError(
                "PayloadConfig.weld_time_constant_s must be at least twice timestep_s "
                f"({self.weld_time_constant_s} < 2 x {self.timestep_s}): MuJoCo's constraints "
                "are unstable faster than that"
            )


@dataclass
class HandPoses:
    """Where the hand links go, per trial: ``pos`` (n, 8, 3) and ``rot`` (n, 8, 3, 3), the
    placements of :data:`HAND_LINKS` in the trial's frame (m)."""

    pos: np.ndarray
    rot: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.pos)
        k = len(HAND_LINKS)
        for name, shape in (("pos", (n, k, 3)), ("rot", (n, k, 3, 3))):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.shape != shape:
                raise ConfigError(f"HandPoses.{name} must have shape {shape}, not {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ConfigError(f"HandPoses.{name} holds NaN or infinite values")
            setattr(self, name, a)

    def moved(self, offset: np.ndarray, side: int | None = None, trials=None) -> HandPoses:
        """These poses translated by ``offset`` (3,), for one ``side`` (0 left, 1 right; default
        both) of ``trials`` (default all).

        Example:
            >>> h = PayloadWorld(1).level_palms()
            >>> float(h.moved([0.0, 0.1, 0.0], side=0).pos[0, 3, 1] - h.pos[0, 3, 1])
            0.1
        """
        pos = self.pos.copy()
        rows = slice(None) if trials is None else np.asarray(trials)
        cols = slice(None) if side is None else slice(4 * side, 4 * side + 4)
        sub = pos[rows]
        sub[:, cols] += np.asarray(offset, dtype=float)
        pos[rows] = sub
        return HandPoses(pos, self.rot.copy())


def _quat_wxyz(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) of rotation matrices (..., 3, 3), w >= 0."""
    from scipy.spatial.transform import Rotation

    lead = rot.shape[:-2]
    q = Rotation.from_matrix(rot.reshape(-1, 3, 3)).as_quat()[:, [3, 0, 1, 2]]
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return q.reshape(*lead, 4)


def _extent_along(shape, direction: np.ndarray, frame: np.ndarray) -> float:
    """How far ``shape`` (a CollisionShape) reaches along ``direction`` in a frame in which its
    link's frame is at ``frame`` (4, 4)."""
    from robot_model.visual import load_mesh

    placement = frame @ shape.placement
    R, p = placement[:3, :3], placement[:3, 3]
    d = R.T @ direction  # the direction in the shape's frame
    if shape.kind == "box":
        return float(p @ direction + np.abs(d) @ shape.size)
    if shape.kind == "cylinder":
        radius, half = shape.size
        return float(p @ direction + half * abs(d[2]) + radius * np.hypot(d[0], d[1]))
    if shape.kind == "sphere":
        return float(p @ direction + shape.size[0])
    vertices = load_mesh(shape.mesh).vertices * np.asarray(shape.size)
    return float(np.max(vertices @ d) + p @ direction)


def _geom_xml(shape, mesh_names: dict, friction: str) -> str:
    pos = " ".join(f"{v:.9g}" for v in shape.placement[:3, 3])
    quat = " ".join(f"{v:.9g}" for v in _quat_wxyz(shape.placement[:3, :3]))
    common = f'pos="{pos}" quat="{quat}" friction="{friction}" contype="2" conaffinity="1"'
    if shape.kind == "box":
        return f'<geom type="box" size="{" ".join(f"{v:g}" for v in shape.size)}" {common}/>'
    if shape.kind == "cylinder":
        return f'<geom type="cylinder" size="{shape.size[0]:g} {shape.size[1]:g}" {common}/>'
    if shape.kind == "sphere":
        return f'<geom type="sphere" size="{shape.size[0]:g}" {common}/>'
    return f'<geom type="mesh" mesh="{mesh_names[(shape.mesh, shape.size)]}" {common}/>'


def _model_xml(n: int, c: PayloadConfig, shapes: list, links: list[int]) -> str:
    tc = c.weld_time_constant_s
    fr = f"{c.friction:g} 0.005 0.0001"
    bx, by, bz = c.box_half_m
    meshes = {}
    for s in shapes:
        if s.kind == "mesh":
            meshes.setdefault((s.mesh, s.size), f"mesh{len(meshes)}")
    parts = [
        f'<mujoco model="neme_payload"><option timestep="{c.timestep_s:g}" gravity="0 0 -9.81" '
        'cone="elliptic" impratio="10"/><asset>',
        *(
            f'<mesh name="{name}" file="{path}" scale="{" ".join(f"{v:g}" for v in size)}"/>'
            for (path, size), name in meshes.items()
        ),
        "</asset><worldbody>",
    ]
    geoms = {k: "".join(_geom_xml(s, meshes, fr) for s in shapes if s.link == HAND_LINKS[k]) for k in links}  # fmt: skip
    inertia = f"{c.hand_mass_kg * 1e-3:g}"
    welds = []
    for i in range(n):
        x0 = i * TRIAL_SPACING_M
        parts.append(
            f'<body name="box{i}" pos="{x0:g} 0 {PARKED[2]:g}"><freejoint/>'
            f'<geom name="box{i}" type="box" size="{bx:g} {by:g} {bz:g}" mass="{c.mass_kg:g}" '
            f'friction="{fr}" contype="1" conaffinity="2"/></body>'
        )
        for k in links:
            name = f"{HAND_LINKS[k]}{i}"
            parts.append(f'<body name="{name}_target" mocap="true" pos="{x0:g} 0 0"/>')
            parts.append(
                f'<body name="{name}" pos="{x0:g} 0 0"><freejoint/>'
                f'<inertial pos="0 0 0" mass="{c.hand_mass_kg:g}" '
                f'diaginertia="{inertia} {inertia} {inertia}"/>{geoms[k]}</body>'
            )
            welds.append(
                f'<weld body1="{name}_target" body2="{name}" solref="{tc:g} 1" '
                'solimp="0.95 0.99 0.001"/>'
            )
    parts.append("</worldbody><equality>")
    parts.extend(welds)
    parts.append("</equality></mujoco>")
    return "".join(parts)


class PayloadWorld:
    """``n_trials`` boxes and pairs of hands in one MuJoCo model, stepped together.

    ``robot`` is the description whose collision geometry makes the hands (a
    :class:`robot_model.RobotModel`; default the embedded ergoCub). ``active`` (n,) says
    which trials have a payload (default all): only those are simulated; the others' boxes stay
    parked, touch nothing and are never held (a wave trial costs the simulation nothing).

    Example:
        >>> w = PayloadWorld(n_trials=1)
        >>> w.box_position().round(1).tolist()      # parked far below until placed
        [[0.0, 0.0, -50.0]]
        >>> sorted({s.link for s in w.shapes})
        ['l_forearm', 'l_hand_palm', 'l_wrist_1', 'r_forearm', 'r_hand_palm', 'r_wrist_1']
    """

    def __init__(
        self,
        n_trials: int,
        config: PayloadConfig | None = None,
        robot=None,
        active: np.ndarray | None = None,
    ) -> None:
        import mujoco
        import pinocchio as pin

        from robot_model import collision_shapes, load_ergocub

        if int(n_trials) != n_trials or n_trials < 1:
            raise ConfigError(f"PayloadWorld needs n_trials >= 1, not {n_trials!r}")
        self.n = int(n_trials)
        mask = np.ones(self.n, bool) if active is None else np.asarray(active, bool).reshape(-1)
        if mask.shape != (self.n,):
            raise ConfigError(f"PayloadWorld.active must have {self.n} entries, not {mask.shape}")
        #: the simulated trials (their slots in the MuJoCo model, in order)
        self.active = np.flatnonzero(mask)
        self._slot = np.full(self.n, -1)
        self._slot[self.active] = np.arange(len(self.active))
        self.config = config or PayloadConfig()
        self.robot = robot or load_ergocub(prefer_real=False, visuals=False)
        self.shapes = collision_shapes(self.robot, HAND_LINKS)
        have = {s.link for s in self.shapes}
        for k in _PALMS:
            if HAND_LINKS[k] not in have:
                raise ConfigError(
                    f"{self.robot.urdf}: {HAND_LINKS[k]} has no collision geometry; the payload "
                    "needs the palms' (add <collision> elements to the description)"
                )
        self._links = [k for k, name in enumerate(HAND_LINKS) if name in have]
        # the hand links relative to their palm with the wrist straight (for level_palms)
        m = self.robot.model
        d = m.createData()
        pin.framesForwardKinematics(m, d, pin.neutral(m))
        palm = [d.oMf[m.getFrameId(HAND_LINKS[k])] for k in _PALMS]
        self._in_palm = np.stack(
            [
                palm[k // 4].actInv(d.oMf[m.getFrameId(name)]).homogeneous
                for k, name in enumerate(HAND_LINKS)
            ]  # fmt: skip
        )
        #: the top of the hand (the side of :data:`PALM_NORMALS`: palm, fingers, and the wrist
        #: and forearm with the wrist straight) above the palm link's origin (m)
        self.hand_top_m = max(
            _extent_along(s, PALM_NORMALS[0], self._in_palm[HAND_LINKS.index(s.link)])
            for s in self.shapes
            if s.link.startswith("l_")
        )
        self._mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(
            _model_xml(len(self.active), self.config, self.shapes, self._links)
        )
        self.data = mujoco.MjData(self.model)
        m = self.model
        body = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        k = len(self.active)
        self._offset = np.zeros((k, 3))
        self._offset[:, 0] = np.arange(k) * TRIAL_SPACING_M
        self._box_body = np.array([body(f"box{i}") for i in range(k)], dtype=int)
        self._box_qpos = m.jnt_qposadr[m.body_jntadr[self._box_body]]
        self._box_qvel = m.jnt_dofadr[m.body_jntadr[self._box_body]]
        names = [[f"{HAND_LINKS[j]}{i}" for j in self._links] for i in range(k)]
        cols = len(self._links)
        self._mocap = np.array(
            [[m.body_mocapid[body(f"{x}_target")] for x in row] for row in names], dtype=int
        ).reshape(k, cols)
        self._hand_body = np.array([[body(x) for x in row] for row in names], dtype=int)
        self._hand_body = self._hand_body.reshape(k, cols)
        self._hand_qpos = m.jnt_qposadr[m.body_jntadr[self._hand_body]]
        self._palm_col = [self._links.index(k) for k in _PALMS]
        # what each geometry is: (trial, role) with role 0 box, 1 left hand, 2 right hand
        self._geom_trial = np.full(m.ngeom, -1)
        self._geom_role = np.full(m.ngeom, -1)
        for i, trial in enumerate(self.active):
            self._geom_trial[m.body_geomadr[self._box_body[i]]] = trial
            self._geom_role[m.body_geomadr[self._box_body[i]]] = 0
            for col, k in enumerate(self._links):
                b = self._hand_body[i, col]
                g = slice(m.body_geomadr[b], m.body_geomadr[b] + m.body_geomnum[b])
                self._geom_trial[g], self._geom_role[g] = trial, 1 + k // 4
        self._targets: tuple[np.ndarray, np.ndarray] | None = None
        self.time_s = 0.0
        self._touch = np.zeros((self.n, 2), dtype=bool)
        self._both_s = np.full(self.n, -np.inf)  # when the box last touched both hands

    @property
    def box_on_palms_m(self) -> float:
        """Height of the box's centre above the palm links' origins when it is set down on level
        palms with straight wrists (m): on the highest part of the hands (with the embedded
        description, the forearms' tops, 2.1 cm above the backs of the hands).

        Example:
            >>> round(PayloadWorld(1).box_on_palms_m, 4)
            0.127
        """
        return float(self.hand_top_m + self.config.box_half_m[2])

    # --- the hands ---------------------------------------------------------------------------
    def level_palms(
        self,
        centre=(0.35, 0.0, 0.95),
        gap_m: float = 0.02,
        tilt_rad: float = 0.0,
        tilt_axis: str = "y",
    ) -> HandPoses:
        """Both palms up (:data:`PALM_NORMALS`), the hands pointing forward (+x) with the wrists
        straight, side by side along y with ``gap_m`` between them, their centres
        (:data:`PALM_CENTRE_M` from the wrists) about ``centre`` at the palm links' height,
        all tilted by ``tilt_rad`` about ``centre``'s ``tilt_axis``: ``"y"`` (positive: the
        fingertips go down) or ``"x"`` (positive: the right hand goes down).

        A box on level palms with straight wrists rests on the forearms and the fingertips:
        the real forearm is thicker than the back of the hand (its top 2.1 cm higher), so the
        box leans forward about 9 degrees.

        Example:
            >>> PayloadWorld(3).level_palms().pos.shape
            (3, 8, 3)
        """
        c = np.asarray(centre, dtype=float)
        ca, sa = np.cos(tilt_rad), np.sin(tilt_rad)
        if tilt_axis == "y":
            tilt = np.array([[ca, 0.0, sa], [0.0, 1.0, 0.0], [-sa, 0.0, ca]])
        elif tilt_axis == "x":
            tilt = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
        else:
            raise ConfigError(f"level_palms: tilt_axis must be 'x' or 'y', not {tilt_axis!r}")
        half_y = PALM_HALF_WIDTH_M + gap_m / 2
        out = np.zeros((len(HAND_LINKS), 4, 4))
        for side, sign in ((0, 1.0), (1, -1.0)):
            y = sign * np.array([0.0, 0.0, 1.0])  # the palm frame's y: the normal's sign
            z = np.array([-1.0, 0.0, 0.0])  # the hand extends along -z: forward
            palm = np.eye(4)
            palm[:3, :3] = tilt @ np.stack([np.cross(y, z), y, z], axis=1)
            palm[:3, 3] = c + tilt @ [-PALM_CENTRE_M, sign * half_y, 0.0]
            for k in range(4 * side, 4 * side + 4):
                out[k] = palm @ self._in_palm[k]
        return HandPoses(
            np.broadcast_to(out[:, :3, 3], (self.n, len(HAND_LINKS), 3)).copy(),
            np.broadcast_to(out[:, :3, :3], (self.n, len(HAND_LINKS), 3, 3)).copy(),
        )

    def _hand_targets(self, hands: HandPoses) -> tuple[np.ndarray, np.ndarray]:
        if len(hands.pos) != self.n:
            raise ConfigError(f"HandPoses for {len(hands.pos)} trials, the world has {self.n}")
        rows = self.active[:, None]
        pos = hands.pos[rows, self._links] + self._offset[:, None, :]
        return pos, _quat_wxyz(hands.rot[rows, self._links])

    def _slots(self, trials: np.ndarray | None) -> np.ndarray:
        """Model slots of ``trials`` (default: every simulated trial); a trial without a payload
        is refused."""
        if trials is None:
            return np.arange(len(self.active))
        idx = np.asarray(trials, dtype=int).reshape(-1)
        slots = self._slot[idx]
        if np.any(slots < 0):
            raise ConfigError(
                f"trial(s) {idx[slots < 0].tolist()} have no payload in this world "
                f"(simulated: {self.active.tolist()})"
            )
        return slots

    def _rest_hands(self, slots: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> None:
        """The hands of the model ``slots`` (mask or indices) at ``pos``/``quat`` (their rows):
        targets and bodies there, at rest."""
        d, m = self.data, self.model
        d.mocap_pos[self._mocap[slots]] = pos[slots]
        d.mocap_quat[self._mocap[slots]] = quat[slots]
        adr = self._hand_qpos[slots][..., None]
        d.qpos[adr + np.arange(3)] = pos[slots]
        d.qpos[adr + 3 + np.arange(4)] = quat[slots]
        dof = m.jnt_dofadr[m.body_jntadr[self._hand_body[slots]]]
        d.qvel[dof[..., None] + np.arange(6)] = 0.0

    def set_hands(self, hands: HandPoses) -> None:
        """Put the hands at ``hands`` at once (their targets and the bodies, at rest)."""
        pos, quat = self._hand_targets(hands)
        self._rest_hands(np.ones(len(pos), bool), pos, quat)
        self._targets = (pos, quat)
        self._mj.mj_forward(self.model, self.data)
        self._contacts()

    # --- the box -----------------------------------------------------------------------------
    def place_box(
        self,
        position: np.ndarray,
        quat_wxyz: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
        trials: np.ndarray | None = None,
    ) -> None:
        """Put the box of ``trials`` (default all) at ``position`` (k, 3) in each trial's frame,
        with ``quat_wxyz`` (k, 4; default level) and linear ``velocity`` (k, 3; default 0).

        A human carrying the box calls this each step (the box follows the human's hands);
        when the human lets go, the simulation takes over from the last velocity given.
        """
        idx = self._slots(trials)
        pos = np.asarray(position, dtype=float).reshape(len(idx), 3)
        q = np.tile([1.0, 0.0, 0.0, 0.0], (len(idx), 1)) if quat_wxyz is None else quat_wxyz
        v = np.zeros((len(idx), 3)) if velocity is None else np.asarray(velocity, float)
        a, dv = self._box_qpos[idx], self._box_qvel[idx]
        self.data.qpos[a[:, None] + np.arange(3)] = pos + self._offset[idx]
        self.data.qpos[a[:, None] + 3 + np.arange(4)] = q
        self.data.qvel[dv[:, None] + np.arange(3)] = v
        self.data.qvel[dv[:, None] + 3 + np.arange(3)] = 0.0

    def park_box(self, trials: np.ndarray | None = None) -> None:
        """Take the box of ``trials`` out of play (far below, at rest)."""
        idx = self.active if trials is None else np.asarray(trials, dtype=int).reshape(-1)
        self.place_box(np.tile(PARKED, (len(idx), 1)), trials=idx)

    def box_position(self) -> np.ndarray:
        """Each trial's box centre (n, 3), in the trial's frame (m); parked without a payload."""
        out = np.tile(PARKED, (self.n, 1))
        a = self._box_qpos
        out[self.active] = self.data.qpos[a[:, None] + np.arange(3)] - self._offset
        return out

    def box_quat(self) -> np.ndarray:
        """Each trial's box orientation (n, 4), w x y z (level without a payload)."""
        out = np.tile([1.0, 0.0, 0.0, 0.0], (self.n, 1))
        a = self._box_qpos
        out[self.active] = self.data.qpos[a[:, None] + 3 + np.arange(4)]
        return out

    # --- stepping and contacts ---------------------------------------------------------------
    def step(self, hands: HandPoses, duration_s: float, free: np.ndarray | None = None) -> None:
        """Advance ``duration_s`` with the hands moving linearly from where they were told to be
        to ``hands`` (quaternions interpolated and normalised).

        ``free`` (n,) marks the trials whose box the simulation moves (default all): the box
        rests on the hands or falls. The others' boxes are where they were put
        (:meth:`place_box`) and their hands end at ``hands``, at rest, as :meth:`set_hands`
        leaves them; with no free box nothing is simulated. A trial therefore evolves the same
        whatever it is stepped with (MuJoCo solves each trial's contacts as its own island).
        """
        pos, quat = self._hand_targets(hands)
        if self._targets is None:
            self.set_hands(hands)
        p0, q0 = self._targets
        q = np.where(np.sum(q0 * quat, axis=-1, keepdims=True) < 0, -quat, quat)
        steps = max(1, int(round(duration_s / self.config.timestep_s)))
        mask = np.ones(self.n, bool) if free is None else np.asarray(free, bool).reshape(self.n)
        moving = mask[self.active]  # per model slot
        d, m = self.data, self.model
        box_q = self._box_qpos[~moving, None] + np.arange(7)
        box_v = self._box_qvel[~moving, None] + np.arange(6)
        kept = d.qpos[box_q].copy(), d.qvel[box_v].copy()
        if moving.any():
            for k in range(1, steps + 1):
                f = k / steps
                qi = q0 * (1 - f) + q * f
                d.mocap_pos[self._mocap] = p0 * (1 - f) + pos * f
                d.mocap_quat[self._mocap] = qi / np.linalg.norm(qi, axis=-1, keepdims=True)
                self._mj.mj_step(m, d)
        # the trials without a free box: boxes as they were, hands at their targets at rest
        d.qpos[box_q], d.qvel[box_v] = kept
        self._rest_hands(~moving, pos, q)
        self._mj.mj_forward(m, d)
        self._targets = (pos, q)
        self.time_s += steps * self.config.timestep_s
        self._contacts()
        self._both_s[~mask] = -np.inf

    def _contacts(self) -> None:
        self._touch = self._touching()
        self._both_s[self._touch.all(axis=1)] = self.time_s

    def touching(self) -> np.ndarray:
        """(n, 2) booleans: the box touches the left hand, the right hand (after the last
        :meth:`step` or :meth:`set_hands`)."""
        return self._touch.copy()

    def _touching(self) -> np.ndarray:
        out = np.zeros((self.n, 2), dtype=bool)
        ncon = self.data.ncon
        if ncon == 0:
            return out
        g1 = self.data.contact.geom1[:ncon]
        g2 = self.data.contact.geom2[:ncon]
        dist = self.data.contact.dist[:ncon]
        touching = dist <= 1e-3
        for a, b in ((g1, g2), (g2, g1)):
            box = (self._geom_role[a] == 0) & (self._geom_role[b] >= 1) & touching
            out[self._geom_trial[a[box]], self._geom_role[b[box]] - 1] = True
        return out

    def held(self) -> np.ndarray:
        """(n,) booleans: the box rests on both hands (or on one, for at most ``contact_gap_s``
        since it touched both) and has not fallen below the palms."""
        palms = np.full((self.n, 2), np.inf)
        palms[self.active] = self.data.mocap_pos[self._mocap[:, self._palm_col], 2]
        above = self.box_position()[:, 2] >= palms.min(axis=1) - self.config.fallen_m
        recent = self.time_s - self._both_s <= self.config.contact_gap_s + 1e-9
        touch = self._touch
        return above & (touch.all(axis=1) | (touch.any(axis=1) & recent))
