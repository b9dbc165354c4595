"""A closed-loop trial as an MCAP recording: written by the bench, replayed by the app.

Example:
    >>> import os, tempfile
    >>> from neme.bench import BenchConfig, BenchWorld, RestPolicy, judge, make_trials
    >>> from neme.synth import draw_subject
    >>> trials = make_trials([draw_subject(1, seed=0)], ["still"], trials=1)
    >>> ep = BenchWorld(trials, BenchConfig(seconds={"still": 3.0})).run(RestPolicy())[0]
    >>> path = write_episode(os.path.join(tempfile.mkdtemp(), "still.mcap"), ep, judge(ep))
    >>> back = read_episode(path)
    >>> back.episode.frames, back.verdict.reason
    (30, 'stood still')
    >>> from neme.io.mcap import read_recording
    >>> sorted(read_recording(path, resample=False).channels)
    ['bench', 'currents', 'human', 'joints', 'walking']

The file is a recording of the project (:func:`neme.io.mcap.read_recording` and Foxglove open
it): ``/joint_states`` holds the robot's measured joints, ``/walking/command`` the walking
command the policy gave, ``/motor_currents`` the arm currents it observed, ``/human/skeleton``
the human's 15 keypoints in ``root_link`` (as the synthetic recordings have them). Beside them:

=========================== ============================== =======================================
topic                       type                           content
=========================== ============================== =======================================
``/tf``                     tf2_msgs/msg/TFMessage         ``world`` -> ``root_link``: the base pose
``/bench/payload``          geometry_msgs/msg/PoseStamped  the payload's centre and orientation in
                                                           ``world``, on the frames it is in play
``/bench/events``           std_msgs/msg/String            JSON ``{"i", "t_s", "name", "detail"}``
                                                           per world event (cue, offered, ...)
``/bench/verdict``          std_msgs/msg/String            the referee's verdict, JSON, once: at
                                                           the failure time, else the last frame
``/neme/bench``             std_msgs/msg/Float64MultiArray the referee's arrays, 47 named
                                                           columns (:data:`BENCH_COLUMNS`)
=========================== ============================== =======================================

The ``bench`` channel's columns: ``base.x, base.y, base.yaw`` (m, m, rad), ``target.<joint>``
(the 21 joint targets the policy gave, rad), ``palm.<l|r>.<x|y|z>``,
``shoulder.<l|r>.<x|y|z>``, ``human_hand.<l|r>.<x|y|z>``, ``human_torso.<x|y|z>`` (m, world
frame) and ``held``, ``human_holds`` (1 = true).

Log times are the episode's seconds from the trial's start (the file starts at time 0). The
``neme.recording`` metadata names the episode (behaviour, subject, trial, seed, cue and offer
times, policy, checkpoint, the payload's half-sizes) under ``extra.bench_episode``.
:func:`read_episode` gives back the episode exactly (every array bit for bit; the skeleton,
rotated into ``root_link`` and back, to 1e-12 m) and the verdict.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from neme.bench.episode import Episode
from neme.bench.referee import Verdict
from neme.errors import NemeError
from neme.recording import JOINT_NAMES, Channel, Recording

__all__ = [
    "BENCH_COLUMNS",
    "EPISODES_DIR",
    "EpisodeFileError",
    "EpisodeRecord",
    "episode_filename",
    "episode_recording",
    "read_episode",
    "write_episode",
]

#: Where a policy's episode files go, in its bench folder: ``episodes/<checkpoint>/``.
EPISODES_DIR = "episodes"
#: The metadata key (in ``neme.recording``'s ``extra``) that marks a file as a bench episode.
META_KEY = "bench_episode"
FORMAT = 1

TOPIC_TF = "/tf"
TOPIC_PAYLOAD = "/bench/payload"
TOPIC_EVENTS = "/bench/events"
TOPIC_VERDICT = "/bench/verdict"
WORLD_FRAME = "world"

_NS = 1_000_000_000
_XYZ = "xyz"
#: The channel of the referee's arrays, and its column groups: (prefix, Episode field, columns).
BENCH_CHANNEL = "bench"
_SIDES = ("l", "r")
_SIDED = tuple(f"{s}.{a}" for s in _SIDES for a in _XYZ)
_GROUPS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("base", "base", ("x", "y", "yaw")),
    ("target", "targets", JOINT_NAMES),
    ("palm", "palms", _SIDED),
    ("shoulder", "shoulders", _SIDED),
    ("human_hand", "human_hands", _SIDED),
    ("human_torso", "human_torso", tuple(_XYZ)),
    ("", "contact", ("held", "human_holds")),
)
#: The ``bench`` channel's column names, in order.
BENCH_COLUMNS: tuple[str, ...] = tuple(
    f"{p}.{c}" if p else c for p, _, cols in _GROUPS for c in cols
)


class EpisodeFileError(NemeError, ValueError):
    """A file that is not a bench episode, or one that cannot be read as one (says which)."""


@dataclass
class EpisodeRecord:
    """A bench episode read back: the episode, the referee's verdict and where it came from.

    ``box_half_m`` is the payload's half-sizes (m); ``meta`` the rest of the file's episode
    metadata (``policy``, ``checkpoint`` and anything the writer added).
    """

    episode: Episode
    verdict: Verdict | None
    id: str = ""
    policy: str = ""
    checkpoint: str = ""
    box_half_m: tuple[float, float, float] | None = None
    meta: dict[str, Any] = field(default_factory=dict)


def episode_filename(subject: str, behaviour: str, trial: int) -> str:
    """The file name of one trial's episode: ``<subject>_<behaviour>_<trial:02d>.mcap``.

    >>> episode_filename("s03", "pick", 7)
    's03_pick_07.mcap'
    """
    return f"{subject}_{behaviour}_{int(trial):02d}.mcap"


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def _yaw_quat_xyzw(yaw: np.ndarray) -> np.ndarray:
    z = np.zeros_like(yaw)
    return np.stack([z, z, np.sin(yaw / 2), np.cos(yaw / 2)], -1)


def _to_root(points: np.ndarray, base: np.ndarray, height: float) -> np.ndarray:
    """World points (T, K, 3) in the robot's root_link frame at base poses (T, 3)."""
    c, s = np.cos(base[:, 2])[:, None], np.sin(base[:, 2])[:, None]
    d = points - np.stack([base[:, 0], base[:, 1], np.full(len(base), height)], 1)[:, None]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], d[..., 2]], -1)


def _to_world(points: np.ndarray, base: np.ndarray, height: float) -> np.ndarray:
    c, s = np.cos(base[:, 2])[:, None], np.sin(base[:, 2])[:, None]
    x = c * points[..., 0] - s * points[..., 1] + base[:, 0][:, None]
    y = s * points[..., 0] + c * points[..., 1] + base[:, 1][:, None]
    return np.stack([x, y, points[..., 2] + height], -1)


def _field(episode: Episode, name: str) -> np.ndarray:
    n = episode.frames
    if name == "targets":
        return episode.actions[:, :21]
    if name == "contact":
        return np.stack([episode.held, episode.human_holds], 1).astype(float)
    return np.asarray(getattr(episode, name), dtype=float).reshape(n, -1)


def episode_recording(
    episode: Episode,
    *,
    id: str = "",
    robot: str = "ergoCubSN001",
    extra: Mapping[str, Any] | None = None,
) -> Recording:
    """The episode as a :class:`~neme.recording.Recording` (times from 0 s): the measured
    joints, the commanded walking, the currents, the human in ``root_link`` and the bench's
    arrays as extra channels (module docstring). What :func:`write_episode` writes, and what
    the app's 3D view draws.

    Raises:
        EpisodeFileError: the episode has no motor currents (a recording needs them; the
            bench records them).
    """
    from neme.bench.world import ROOT_HEIGHT_M
    from neme.synth.human_motion import KEYPOINTS

    ep = episode
    if ep.currents is None:
        raise EpisodeFileError(
            f"episode {ep.subject} {ep.behaviour} #{ep.trial} has no motor currents; a "
            "recording needs them (BenchWorld records them)"
        )
    data = np.concatenate([_field(ep, attr) for _, attr, _ in _GROUPS], axis=1)
    unit = "m, rad (base.yaw, target.*), 1 = true (held, human_holds)"
    chans = {BENCH_CHANNEL: Channel(BENCH_CHANNEL, BENCH_COLUMNS, data, unit)}
    if ep.human_keypoints is not None:
        kp = ep.human_keypoints
        names = (
            KEYPOINTS if kp.shape[1] == len(KEYPOINTS) else [f"kp{k}" for k in range(kp.shape[1])]
        )
        local = _to_root(kp, ep.base, ROOT_HEIGHT_M)
        chans["human"] = Channel(
            "human",
            tuple(f"{k}.{a}" for k in names for a in _XYZ),
            local.reshape(ep.frames, -1),
            "m",
        )
    rec = Recording.from_arrays(
        ep.t,
        joints=ep.joints,
        walking=ep.actions[:, 21:],
        currents=ep.currents,
        extra=chans,
        id=id,
        subject=ep.subject,
        robot=robot,
        source="neme bench",
    )
    meta = dataclasses.replace(rec.meta, extra=dict(extra or {}))
    return dataclasses.replace(rec, meta=meta)


def _episode_meta(episode: Episode, box_half_m, meta: Mapping[str, Any]) -> dict[str, Any]:
    ep = episode
    return {
        "format": FORMAT,
        "behaviour": ep.behaviour,
        "subject": ep.subject,
        "trial": int(ep.trial),
        "seed": int(ep.seed),
        "cue_s": ep.cue_s,
        "offered_s": ep.offered_s,
        "rate_hz": ep.rate_hz,
        "frames": ep.frames,
        "recorded": {
            "human_keypoints": ep.human_keypoints is not None,
            "box_quat": ep.box_quat is not None,
        },
        "box_half_m": None if box_half_m is None else [float(v) for v in box_half_m],
        **dict(meta),
    }


def _bench_topics(episode: Episode, verdict: Verdict | None) -> list:
    from neme.bench.world import ROOT_HEIGHT_M
    from neme.io import cdr
    from neme.io.mcap import EncodedTopic, _split_rows, _to_ns

    ep = episode
    ns = _to_ns(ep.t)
    out = []
    tf = np.zeros((ep.frames, 7))
    tf[:, 0:2] = ep.base[:, :2]
    tf[:, 2] = ROOT_HEIGHT_M
    tf[:, 3:] = _yaw_quat_xyzw(ep.base[:, 2])
    lay = cdr.tf_message_layout(frame_id=WORLD_FRAME, child_frame_id="root_link")
    out.append(
        EncodedTopic(
            TOPIC_TF,
            "tf2_msgs/msg/TFMessage",
            {"meaning": "the robot's base pose: world -> root_link (root 0.78 m above the floor)"},
            ns,
            _split_rows(cdr.encode_batch(lay, ns, transform=tf)),
        )
    )
    live = np.isfinite(ep.box).all(axis=1)
    if live.any():
        pose = np.zeros((ep.frames, 7))
        pose[:, :3] = ep.box
        pose[:, 6] = 1.0
        if ep.box_quat is not None:
            pose[:, 3:6] = ep.box_quat[:, 1:]
            pose[:, 6] = ep.box_quat[:, 0]
        lay = cdr.pose_stamped_layout(frame_id=WORLD_FRAME)
        out.append(
            EncodedTopic(
                TOPIC_PAYLOAD,
                "geometry_msgs/msg/PoseStamped",
                {
                    "meaning": "the payload's centre (m) and orientation, on the frames it is in play"
                },
                ns[live],
                _split_rows(cdr.encode_batch(lay, ns[live], pose=pose[live])),
            )
        )
    if ep.events:
        order = sorted(range(len(ep.events)), key=lambda i: (ep.events[i][0], i))
        out.append(
            EncodedTopic(
                TOPIC_EVENTS,
                "std_msgs/msg/String",
                {"meaning": 'JSON {"i": order in the episode, "t_s", "name", "detail"}'},
                _to_ns(np.array([ep.events[i][0] for i in order], dtype=float)),
                [
                    cdr.encode_string(
                        json.dumps(
                            {
                                "i": i,
                                "t_s": ep.events[i][0],
                                "name": ep.events[i][1],
                                "detail": ep.events[i][2],
                            }  # fmt: skip
                        )
                    )
                    for i in order
                ],
            )
        )
    if verdict is not None:
        at = verdict.failed_at_s if verdict.failed_at_s is not None else float(ep.t[-1])
        at = min(max(float(at), 0.0), float(ep.t[-1]))
        out.append(
            EncodedTopic(
                TOPIC_VERDICT,
                "std_msgs/msg/String",
                {"meaning": "the referee's verdict (JSON), at the failure time or the last frame"},
                _to_ns(np.array([at])),
                [cdr.encode_string(json.dumps(dataclasses.asdict(verdict), default=_json_default))],
            )
        )
    return out


def write_episode(
    path: str | os.PathLike,
    episode: Episode,
    verdict: Verdict | None = None,
    *,
    policy: str = "",
    checkpoint: str = "",
    box_half_m: tuple[float, float, float] | None = None,
    meta: Mapping[str, Any] | None = None,
    robot: str = "ergoCubSN001",
    overwrite: bool = False,
) -> Path:
    """Write one trial (and the referee's ``verdict`` of it) as an MCAP recording, atomically.

    Example:
        >>> # write_episode("s03_pick_07.mcap", ep, judge(ep), policy="xbg",
        >>> #               checkpoint="epoch_05", box_half_m=(0.2, 0.12, 0.075))

    Args:
        path: the ``.mcap`` file.
        episode: the episode (with its motor currents, as :class:`BenchWorld` records them).
        verdict: the referee's verdict, if judged.
        policy, checkpoint: who acted (kept in the metadata, and in the recording's id).
        box_half_m: the payload's half-sizes (m), for drawing it.
        meta: more JSON-ready facts to keep in the episode's metadata.
        robot: the robot's name (the recording's ``meta.robot``).
        overwrite: replace an existing file (the bench rewrites a re-benched trial).

    Raises:
        EpisodeFileError: the episode has no motor currents, or a ``meta`` key clashes.
        RecordingExistsError: ``path`` exists and ``overwrite`` is False.
    """
    from neme.io.mcap import write_recording

    ep = episode
    clash = sorted(set(meta or {}) & {"format", "behaviour", "subject", "trial", "policy"})
    if clash:
        raise EpisodeFileError(f"write_episode meta: {clash} are the episode's own keys")
    stem = Path(episode_filename(ep.subject, ep.behaviour, ep.trial)).stem
    rid = "/".join(p for p in ("bench", policy, checkpoint, stem) if p)
    info = _episode_meta(
        ep, box_half_m, {"policy": policy, "checkpoint": checkpoint, **(meta or {})}
    )
    rec = episode_recording(ep, id=rid, robot=robot, extra={META_KEY: info})
    return write_recording(
        path, rec, overwrite=overwrite, topics=_bench_topics(ep, verdict), chunk_size=1 << 20
    )


def _strings(path: Path, topic: str) -> list[tuple[int, str]]:
    from mcap.reader import make_reader

    from neme.io import cdr

    with open(path, "rb") as f:
        return [
            (m.log_time, cdr.decode_string(m.data))
            for _, _, m in make_reader(f).iter_messages(topics=[topic])
        ]


def _payload(path: Path, t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Box centres (T, 3) and orientations (T, 4, wxyz), NaN where the payload is not in play."""
    from mcap.reader import make_reader

    from neme.io import cdr

    n = len(t_ns)
    box, quat = np.full((n, 3), np.nan), np.full((n, 4), np.nan)
    lay = cdr.pose_stamped_layout(frame_id=WORLD_FRAME)
    with open(path, "rb") as f:
        msgs = [(m.log_time, m.data) for _, _, m in make_reader(f).iter_messages([TOPIC_PAYLOAD])]
    if not msgs:
        return box, quat
    rows = (
        np.stack([np.frombuffer(d, np.uint8) for _, d in msgs])
        if all(len(d) == lay.size for _, d in msgs)
        else None
    )
    if rows is None or not cdr.rows_match(lay, rows):
        raise EpisodeFileError(
            f"{path}: topic {TOPIC_PAYLOAD} is not the bench's PoseStamped in frame {WORLD_FRAME!r}"
        )
    pose = cdr.decode_batch(lay, rows)["pose"]
    k = np.searchsorted(t_ns, [t for t, _ in msgs])
    if np.any(k >= n) or np.any(t_ns[np.minimum(k, n - 1)] != [t for t, _ in msgs]):
        raise EpisodeFileError(f"{path}: topic {TOPIC_PAYLOAD} has poses between the frames")
    box[k] = pose[:, :3]
    quat[k, 0] = pose[:, 6]
    quat[k, 1:] = pose[:, 3:6]
    return box, quat


def read_episode(path: str | os.PathLike) -> EpisodeRecord:
    """Read a file written by :func:`write_episode` back as an episode and its verdict.

    Example:
        >>> # r = read_episode("policies/xbg/bench/episodes/epoch_05/s03_pick_07.mcap")
        >>> # judge(r.episode).success == r.verdict.success

    Raises:
        FileNotFoundError: no such file.
        EpisodeFileError: the file is not an MCAP recording, or is one but not a bench episode
            (no ``bench_episode`` metadata), or its bench topics are damaged.
    """
    from neme.bench.world import ROOT_HEIGHT_M
    from neme.io import NemeIOError
    from neme.io.mcap import read_recording

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no episode file {path}")
    try:
        rec = read_recording(path, resample=False)
    except (NemeIOError, ValueError) as e:
        raise EpisodeFileError(f"{path} is not a bench episode: {e}") from None
    info = rec.meta.extra.get(META_KEY)
    if not isinstance(info, dict):
        raise EpisodeFileError(
            f"{path} is a recording but not a bench episode (its metadata has no "
            f"{META_KEY!r}); bench episodes are written by `neme bench`"
        )
    if info.get("format") != FORMAT:
        raise EpisodeFileError(
            f"{path}: bench episode format {info.get('format')!r}; this version reads {FORMAT}"
        )
    bench = rec.channels.get(BENCH_CHANNEL)
    if bench is None or tuple(bench.names) != BENCH_COLUMNS:
        raise EpisodeFileError(
            f"{path}: the bench episode lacks its {BENCH_CHANNEL!r} channel of "
            f"{len(BENCH_COLUMNS)} columns (topic /neme/{BENCH_CHANNEL})"
        )
    n = len(rec)
    t_ns = np.round(rec.timestamps * _NS).astype(np.int64)
    rate = float(info.get("rate_hz") or rec.rate_hz)
    grid = np.arange(n) * (1.0 / rate)  # the bench's own clock, when the frames are on it
    t = grid if np.array_equal(np.round(grid * _NS).astype(np.int64), t_ns) else t_ns / _NS
    ch, k = {}, 0
    for _, attr, cols in _GROUPS:
        ch[attr] = bench.data[:, k : k + len(cols)]
        k += len(cols)
    box, quat = _payload(path, t_ns)
    recorded = info.get("recorded", {})
    human = None
    if recorded.get("human_keypoints") and "human" in rec.channels:
        local = rec.channels["human"].data.reshape(n, -1, 3)
        human = _to_world(local, ch["base"], ROOT_HEIGHT_M)
    events = sorted(
        (json.loads(s) for _, s in _strings(path, TOPIC_EVENTS)), key=lambda e: e.get("i", 0)
    )
    verdicts = _strings(path, TOPIC_VERDICT)
    verdict = None
    if verdicts:
        try:
            verdict = Verdict(**json.loads(verdicts[-1][1]))
        except (TypeError, ValueError) as e:
            raise EpisodeFileError(
                f"{path}: topic {TOPIC_VERDICT} is not a verdict ({e})"
            ) from None
    try:
        ep = Episode(
            behaviour=info["behaviour"],
            subject=info["subject"],
            trial=int(info["trial"]),
            seed=int(info["seed"]),
            t=t,
            cue_s=info.get("cue_s"),
            joints=rec.joints,
            actions=np.concatenate([ch["targets"], rec.walking], axis=1),
            base=ch["base"],
            palms=ch["palms"].reshape(n, 2, 3),
            shoulders=ch["shoulders"].reshape(n, 2, 3),
            human_hands=ch["human_hands"].reshape(n, 2, 3),
            human_torso=ch["human_torso"],
            box=box,
            held=ch["contact"][:, 0] > 0.5,
            human_holds=ch["contact"][:, 1] > 0.5,
            offered_s=info.get("offered_s"),
            events=[(e["t_s"], e["name"], e["detail"]) for e in events],
            human_keypoints=human,
            box_quat=quat if recorded.get("box_quat") else None,
            currents=rec.currents,
        )
    except (KeyError, ValueError) as e:
        raise EpisodeFileError(f"{path}: the bench episode does not fit together: {e}") from None
    half = info.get("box_half_m")
    own = {"format", "behaviour", "subject", "trial", "seed", "cue_s", "offered_s", "rate_hz",
           "frames", "recorded", "box_half_m", "policy", "checkpoint"}  # fmt: skip
    return EpisodeRecord(
        episode=ep,
        verdict=verdict,
        id=rec.meta.id,
        policy=str(info.get("policy", "")),
        checkpoint=str(info.get("checkpoint", "")),
        box_half_m=None if half is None else tuple(float(v) for v in half),
        meta={k: v for k, v in info.items() if k not in own},
    )
