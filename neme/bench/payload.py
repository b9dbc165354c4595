"""The payload in the closed-loop bench: a rigid box simulated by MuJoCo, held (or not) by the
robot's palms and forearms, for many trials at once.

Example:
    >>> import numpy as np
    >>> world = PayloadWorld(n_trials=2)
    >>> hands = HandPoses.level_palms(2, centre=(0.35, 0.0, 0.95), gap_m=0.02)
    >>> world.set_hands(hands)
    >>> world.place_box(np.array([[0.35, 0.0, 0.95 + hands_to_box_m(world.config)]] * 2))
    >>> for _ in range(10):
    ...     world.step(hands, 0.1)             # one policy step of 100 ms each
    >>> world.held().tolist()
    [True, True]

Physics (MuJoCo): the payload is a free rigid box (``PayloadConfig``: 1 kg, 30 x 20 x 15 cm,
friction 0.8, as a parcel handed over in the paper's payload tasks). The robot's hands are
collision primitives: each palm a thin plate (10 x 8 x 1.6 cm) and each forearm a capsule,
free bodies pulled onto targets given from the robot's measured pose by stiff weld constraints
to mocap bodies (time constant 5 ms), so that they have the velocity of the motion and carry
the box by friction rather than teleporting under it. Every trial lives in the same MuJoCo
model, 10 m from the next along x, and all trials advance together in one ``mj_step``.

Contacts use MuJoCo's elliptic friction cones with ``impratio`` 10, so that static friction
holds up to the friction angle (``atan(friction)``; checked in the tests). With 10 cm palms under
a 15 cm box, the box tips over the palms' edges from about 31 degrees whatever the friction.

Held, from the simulation: the box touches a geometry of each hand (palm or forearm) and its
centre has not fallen more than ``PayloadConfig.fallen_m`` below the lower palm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from neme.errors import ConfigError
from neme.fields import check_numbers

__all__ = ["HandPoses", "PayloadConfig", "PayloadWorld", "hands_to_box_m"]

#: Distance between two trials' origins along x (m): far beyond any reach, so that MuJoCo's
#: broad phase never pairs geometries of different trials.
TRIAL_SPACING_M = 10.0
#: Where a box that is not in play waits (trial-local, m): far below everything, asleep.
PARKED = np.array([0.0, 0.0, -50.0])


@dataclass(frozen=True)
class PayloadConfig:
    """The box, the hands' collision primitives and the simulation step.

    Example:
        >>> PayloadConfig().mass_kg, PayloadConfig(mass_kg=2.0).box_half_m
        (1.0, (0.15, 0.1, 0.075))
    """

    mass_kg: float = 1.0
    box_half_m: tuple[float, float, float] = (0.15, 0.10, 0.075)
    friction: float = 0.8
    palm_half_m: tuple[float, float, float] = (0.05, 0.04, 0.008)
    forearm_radius_m: float = 0.035
    forearm_half_length_m: float = 0.10
    hand_mass_kg: float = 0.3
    timestep_s: float = 0.002
    weld_time_constant_s: float = 0.005
    fallen_m: float = 0.10

    def __post_init__(self) -> None:
        check_numbers(self, ["mass_kg", "friction", "forearm_radius_m", "forearm_half_length_m",
                             "hand_mass_kg", "timestep_s", "weld_time_constant_s", "fallen_m"],
                      ConfigError)  # fmt: skip
        for name in ("box_half_m", "palm_half_m"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v) & (v > 0)):
                raise ConfigError(f"PayloadConfig.{name} must be 3 positive half-sizes, not {v!r}")
        if self.weld_time_constant_s < 2 * self.timestep_s:
            raise ConfigError(
                "PayloadConfig.weld_time_constant_s must be at least twice timestep_s "
                f"({self.weld_time_constant_s} < 2 x {self.timestep_s}): MuJoCo's constraints "
                "are unstable faster than that"
            )


def hands_to_box_m(config: PayloadConfig) -> float:
    """Height of the box's centre above the palms' centres when it rests on them (m).

    Example:
        >>> round(hands_to_box_m(PayloadConfig()), 3)
        0.083
    """
    return float(config.box_half_m[2] + config.palm_half_m[2])


@dataclass
class HandPoses:
    """Where the hands' collision primitives go, per trial, in the trial's frame (m).

    ``palm_pos`` (n, 2, 3) and ``palm_rot`` (n, 2, 3, 3): the centre and orientation of the
    left (0) and right (1) palm plates (the plate's normal is the rotation's z axis);
    ``elbow`` and ``wrist`` (n, 2, 3): the ends of each forearm's axis.
    """

    palm_pos: np.ndarray
    palm_rot: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.palm_pos)
        for name, shape in (
            ("palm_pos", (n, 2, 3)),
            ("palm_rot", (n, 2, 3, 3)),
            ("elbow", (n, 2, 3)),
            ("wrist", (n, 2, 3)),
        ):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.shape != shape:
                raise ConfigError(f"HandPoses.{name} must have shape {shape}, not {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ConfigError(f"HandPoses.{name} holds NaN or infinite values")
            setattr(self, name, a)

    @classmethod
    def level_palms(
        cls,
        n: int,
        centre=(0.35, 0.0, 0.95),
        gap_m: float = 0.02,
        tilt_rad: float = 0.0,
        config: PayloadConfig | None = None,
    ) -> HandPoses:
        """Both palms up, side by side along y with ``gap_m`` between them, tilted by
        ``tilt_rad`` about y (the forearms point back toward the robot along -x).

        Example:
            >>> HandPoses.level_palms(3).palm_pos.shape
            (3, 2, 3)
        """
        config = config or PayloadConfig()
        c = np.asarray(centre, dtype=float)
        half_y = config.palm_half_m[1] + gap_m / 2
        ca, sa = np.cos(tilt_rad), np.sin(tilt_rad)
        rot = np.array([[ca, 0.0, sa], [0.0, 1.0, 0.0], [-sa, 0.0, ca]])
        palm = np.stack([c + rot @ [0.0, half_y, 0.0], c + rot @ [0.0, -half_y, 0.0]])
        back = rot @ [-(config.palm_half_m[0] + 0.01), 0.0, -0.04]
        along = rot @ [-2 * config.forearm_half_length_m, 0.0, 0.0]
        wrist = palm + back
        elbow = wrist + along
        return cls(
            np.broadcast_to(palm, (n, 2, 3)).copy(),
            np.broadcast_to(rot, (n, 2, 3, 3)).copy(),
            np.broadcast_to(elbow, (n, 2, 3)).copy(),
            np.broadcast_to(wrist, (n, 2, 3)).copy(),
        )


def _quat_wxyz(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) of rotation matrices (..., 3, 3), w >= 0."""
    from scipy.spatial.transform import Rotation

    lead = rot.shape[:-2]
    q = Rotation.from_matrix(rot.reshape(-1, 3, 3)).as_quat()[:, [3, 0, 1, 2]]
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return q.reshape(*lead, 4)


def _z_to(direction: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) whose z axis is along ``direction`` (n, 3)."""
    z = direction / np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-12)
    helper = np.where(np.abs(z[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def _model_xml(n: int, c: PayloadConfig) -> str:
    tc = c.weld_time_constant_s
    fr = f"{c.friction:g} 0.005 0.0001"
    bx, by, bz = c.box_half_m
    px, py, pz = c.palm_half_m
    parts = [
        f'<mujoco model="neme_payload"><option timestep="{c.timestep_s:g}" gravity="0 0 -9.81" cone="elliptic" impratio="10"/>',
        "<worldbody>",
    ]
    welds = []
    for i in range(n):
        x0 = i * TRIAL_SPACING_M
        parts.append(
            f'<body name="box{i}" pos="{x0:g} 0 {PARKED[2]:g}"><freejoint/>'
            f'<geom name="box{i}" type="box" size="{bx:g} {by:g} {bz:g}" mass="{c.mass_kg:g}" '
            f'friction="{fr}"/></body>'
        )
        for side in "lr":
            for part in ("palm", "forearm"):
                name = f"{side}_{part}{i}"
                if part == "palm":
                    geom = f'type="box" size="{px:g} {py:g} {pz:g}"'
                else:
                    geom = (
                        f'type="capsule" size="{c.forearm_radius_m:g} {c.forearm_half_length_m:g}"'
                    )
                parts.append(f'<body name="{name}_target" mocap="true" pos="{x0:g} 0 0"/>')
                parts.append(
                    f'<body name="{name}" pos="{x0:g} 0 0"><freejoint/>'
                    f'<geom name="{name}" {geom} mass="{c.hand_mass_kg:g}" friction="{fr}"/>'
                    "</body>"
                )
                welds.append(
                    f'<weld body1="{name}_target" body2="{name}" solref="{tc:g} 1" '
                    'solimp="0.95 0.99 0.001"/>'
                )
    parts.append("</worldbody><equality>")
    parts.extend(welds)
    parts.append("</equality>")
    # the hands of one robot never collide with each other: only the box touches them
    parts.append("<contact>")
    for i in range(n):
        hand = [f"{s}_{p}{i}" for s in "lr" for p in ("palm", "forearm")]
        for a in range(4):
            for b in range(a + 1, 4):
                parts.append(f'<exclude body1="{hand[a]}" body2="{hand[b]}"/>')
    parts.append("</contact></mujoco>")
    return "".join(parts)


class PayloadWorld:
    """``n_trials`` boxes and pairs of hands in one MuJoCo model, stepped together.

    Example:
        >>> w = PayloadWorld(n_trials=1)
        >>> w.box_position().round(1).tolist()      # parked far below until placed
        [[0.0, 0.0, -50.0]]
    """

    def __init__(self, n_trials: int, config: PayloadConfig | None = None) -> None:
        import mujoco

        if int(n_trials) != n_trials or n_trials < 1:
            raise ConfigError(f"PayloadWorld needs n_trials >= 1, not {n_trials!r}")
        self.n = int(n_trials)
        self.config = config or PayloadConfig()
        self._mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(_model_xml(self.n, self.config))
        self.data = mujoco.MjData(self.model)
        m = self.model
        body = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        geom = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        self._offset = np.zeros((self.n, 3))
        self._offset[:, 0] = np.arange(self.n) * TRIAL_SPACING_M
        self._box_body = np.array([body(f"box{i}") for i in range(self.n)])
        self._box_qpos = m.jnt_qposadr[m.body_jntadr[self._box_body]]
        self._box_qvel = m.jnt_dofadr[m.body_jntadr[self._box_body]]
        # hand parts in the order (left palm, left forearm, right palm, right forearm)
        names = [[f"{s}_{p}{i}" for s in "lr" for p in ("palm", "forearm")] for i in range(self.n)]
        self._mocap = np.array(
            [[m.body_mocapid[body(f"{x}_target")] for x in row] for row in names]
        )
        self._hand_body = np.array([[body(x) for x in row] for row in names])
        self._hand_qpos = m.jnt_qposadr[m.body_jntadr[self._hand_body]]
        # what each geometry is: (trial, role) with role 0 box, 1 left hand, 2 right hand
        self._geom_trial = np.full(m.ngeom, -1)
        self._geom_role = np.full(m.ngeom, -1)
        for i in range(self.n):
            self._geom_trial[geom(f"box{i}")], self._geom_role[geom(f"box{i}")] = i, 0
            for k, x in enumerate(names[i]):
                self._geom_trial[geom(x)], self._geom_role[geom(x)] = i, 1 + k // 2
        self._targets: tuple[np.ndarray, np.ndarray] | None = None
        self.time_s = 0.0

    # --- the hands ---------------------------------------------------------------------------
    def _hand_targets(self, hands: HandPoses) -> tuple[np.ndarray, np.ndarray]:
        if len(hands.palm_pos) != self.n:
            raise ConfigError(f"HandPoses for {len(hands.palm_pos)} trials, the world has {self.n}")
        fore_rot = _z_to((hands.wrist - hands.elbow).reshape(-1, 3)).reshape(self.n, 2, 3, 3)
        pos = (
            np.stack(
                [
                    hands.palm_pos[:, 0],
                    (hands.elbow[:, 0] + hands.wrist[:, 0]) / 2,
                    hands.palm_pos[:, 1],
                    (hands.elbow[:, 1] + hands.wrist[:, 1]) / 2,
                ],
                axis=1,
            )
            + self._offset[:, None, :]
        )
        rot = np.stack(
            [hands.palm_rot[:, 0], fore_rot[:, 0], hands.palm_rot[:, 1], fore_rot[:, 1]], axis=1
        )
        return pos, _quat_wxyz(rot)

    def set_hands(self, hands: HandPoses) -> None:
        """Put the hands at ``hands`` at once (their targets and the bodies, at rest)."""
        pos, quat = self._hand_targets(hands)
        self.data.mocap_pos[self._mocap] = pos
        self.data.mocap_quat[self._mocap] = quat
        qpos = self.data.qpos
        qpos[self._hand_qpos[..., None] + np.arange(3)] = pos
        qpos[self._hand_qpos[..., None] + 3 + np.arange(4)] = quat
        dof = self.model.jnt_dofadr[self.model.body_jntadr[self._hand_body]]
        self.data.qvel[dof[..., None] + np.arange(6)] = 0.0
        self._targets = (pos, quat)
        self._mj.mj_forward(self.model, self.data)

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
        idx = np.arange(self.n) if trials is None else np.asarray(trials, dtype=int).reshape(-1)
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
        idx = np.arange(self.n) if trials is None else np.asarray(trials, dtype=int).reshape(-1)
        self.place_box(np.tile(PARKED, (len(idx), 1)), trials=idx)

    def box_position(self) -> np.ndarray:
        """Each trial's box centre (n, 3), in the trial's frame (m)."""
        a = self._box_qpos
        return self.data.qpos[a[:, None] + np.arange(3)] - self._offset

    def box_quat(self) -> np.ndarray:
        """Each trial's box orientation (n, 4), w x y z."""
        a = self._box_qpos
        return self.data.qpos[a[:, None] + 3 + np.arange(4)].copy()

    # --- stepping and contacts ---------------------------------------------------------------
    def step(self, hands: HandPoses, duration_s: float) -> None:
        """Advance ``duration_s`` with the hands moving linearly from where they were told to be
        to ``hands`` (quaternions interpolated and normalised)."""
        pos, quat = self._hand_targets(hands)
        if self._targets is None:
            self.set_hands(hands)
        p0, q0 = self._targets
        q = np.where(np.sum(q0 * quat, axis=-1, keepdims=True) < 0, -quat, quat)
        steps = max(1, int(round(duration_s / self.config.timestep_s)))
        for k in range(1, steps + 1):
            f = k / steps
            qi = q0 * (1 - f) + q * f
            self.data.mocap_pos[self._mocap] = p0 * (1 - f) + pos * f
            self.data.mocap_quat[self._mocap] = qi / np.linalg.norm(qi, axis=-1, keepdims=True)
            self._mj.mj_step(self.model, self.data)
        self._targets = (pos, q)
        self.time_s += steps * self.config.timestep_s

    def touching(self) -> np.ndarray:
        """(n, 2) booleans: the box touches the left hand, the right hand."""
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
        """(n,) booleans: the box rests on both hands and has not fallen below the palms."""
        palm_z = np.minimum(
            self.data.mocap_pos[self._mocap[:, 0], 2], self.data.mocap_pos[self._mocap[:, 2], 2]
        )
        above = self.box_position()[:, 2] >= palm_z - self.config.fallen_m
        return self.touching().all(axis=1) & above
