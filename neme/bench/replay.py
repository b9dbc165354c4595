"""A bench trial as a self-contained 3D animation: the robot's body points, the human, the payload.

Example:
    >>> from neme.bench.recording import read_episode
    >>> from neme.bench.replay import replay_figure
    >>> record = read_episode("policies/xbg/bench/episodes/epoch_05/s03_pick_07.mcap")  # doctest: +SKIP
    >>> fig = replay_figure(record, kinematics)                                         # doctest: +SKIP
    >>> fig.write_html("trial.html", include_plotlyjs=True)                             # doctest: +SKIP

For a page that must work without the app (an exported report): plotly's ``Scatter3d`` with
one animation frame per sampled time (at most ``max_frames``, evenly spaced) and a play
button and slider. The robot is its forward-kinematics body points (the kinematics'
keypoints, one per driven joint's child link) joined along the kinematic tree, placed at its
base pose on the floor; the human is its skeleton (:data:`neme.synth.human_motion.BONES`);
the payload is a marker at its centre while it is in play. Everything is in the world frame,
in metres, on fixed axes (no rescaling while it plays).
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go

from neme.bench.recording import EpisodeRecord, _to_world
from neme.bench.world import ROOT_HEIGHT_M
from neme.errors import NemeError
from neme.synth.human_motion import BONES, KEYPOINTS

ROBOT_COLOUR = "#555555"
HUMAN_COLOUR = "#285ac8"  # the app's 3D human
PAYLOAD_COLOUR = "#ff7f0e"


class ReplayFigureError(NemeError, ValueError):
    """An episode that cannot be drawn (no frames, joints that do not fit the kinematics)."""


def robot_bones(kinematics) -> list[tuple[int, int]]:
    """Pairs of keypoint indices to join: each driven joint's child link to its nearest driven
    ancestor's (joints with none are joined to nothing but their own chain)."""
    model = kinematics.model
    ids = [model.getJointId(n) for n in kinematics.joint_names]
    where = {jid: k for k, jid in enumerate(ids)}
    out = []
    for k, jid in enumerate(ids):
        parent = model.parents[jid]
        while parent > 0 and parent not in where:
            parent = model.parents[parent]
        if parent in where:
            out.append((where[parent], k))
    return out


def _lines(points: np.ndarray, pairs: list[tuple[int, int]]) -> np.ndarray:
    """(len(pairs) * 3, 3): each bone's two ends then a NaN row, for one line trace."""
    out = np.full((len(pairs), 3, 3), np.nan)
    if pairs:
        a, b = np.array(pairs).T
        out[:, 0], out[:, 1] = points[a], points[b]
    return out.reshape(-1, 3)


def replay_figure(
    record: EpisodeRecord, kinematics, *, title: str = "", max_frames: int = 60
) -> go.Figure:
    """The trial of ``record`` as a 3D animation (see the module docstring)."""
    ep = record.episode
    if ep.frames == 0:
        raise ReplayFigureError("the episode has no frames to draw")
    if ep.joints.shape[1] != len(kinematics.joint_names):
        raise ReplayFigureError(
            f"the episode has {ep.joints.shape[1]} joints, the kinematics drives "
            f"{len(kinematics.joint_names)}"
        )
    pick = np.unique(np.linspace(0, ep.frames - 1, min(max_frames, ep.frames)).round().astype(int))
    base = ep.base[pick]
    # the body points, then the root (the base's origin) and the floor under it: the legs
    # are not driven, a line stands for them
    n = len(kinematics.joint_names)
    local = kinematics.keypoints(ep.joints[pick])
    extra = np.zeros((len(pick), 2, 3))
    extra[:, 1, 2] = -ROOT_HEIGHT_M
    robot = _to_world(np.concatenate([local, extra], axis=1), base, ROOT_HEIGHT_M)
    pairs = robot_bones(kinematics)
    joined = {b for _, b in pairs}
    pairs += [(n, k) for k in range(n) if k not in joined] + [(n, n + 1)]
    human = ep.human_keypoints[pick] if ep.human_keypoints is not None else None
    index = {k: i for i, k in enumerate(KEYPOINTS)}
    human_pairs = [(index[a], index[b]) for a, b in BONES if a in index and b in index]
    box = ep.box[pick]

    def traces(i: int) -> list[go.Scatter3d]:
        r = _lines(robot[i], pairs)
        out = [
            go.Scatter3d(x=r[:, 0], y=r[:, 1], z=r[:, 2], mode="lines", name="robot",
                         line={"color": ROBOT_COLOUR, "width": 6}),
            go.Scatter3d(x=robot[i, :n, 0], y=robot[i, :n, 1], z=robot[i, :n, 2], mode="markers",
                         name="robot body points", marker={"color": ROBOT_COLOUR, "size": 3},
                         showlegend=False),
        ]  # fmt: skip
        if human is not None:
            h = _lines(human[i], human_pairs)
            out.append(go.Scatter3d(x=h[:, 0], y=h[:, 1], z=h[:, 2], mode="lines", name="human",
                                    line={"color": HUMAN_COLOUR, "width": 6}))  # fmt: skip
        b = box[i] if np.isfinite(box[i]).all() else np.full(3, np.nan)
        out.append(go.Scatter3d(x=[b[0]], y=[b[1]], z=[b[2]], mode="markers", name="payload",
                                marker={"color": PAYLOAD_COLOUR, "size": 8, "symbol": "square"}))  # fmt: skip
        return out

    allp = [robot.reshape(-1, 3)]
    if human is not None:
        allp.append(human.reshape(-1, 3))
    allp.append(box[np.isfinite(box).all(axis=1)])
    pts = np.concatenate(allp)
    lo, hi = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
    lo[2] = 0.0  # the floor
    span = np.maximum(hi - lo, 0.2) * 1.1
    mid = (lo + hi) / 2
    ranges = [[mid[k] - span[k] / 2, mid[k] + span[k] / 2] for k in range(3)]
    t = ep.t[pick]
    frames = [go.Frame(data=traces(i), name=f"{t[i]:.1f}") for i in range(len(pick))]
    fig = go.Figure(data=traces(0), frames=frames)
    step = {"frame": {"duration": 1000 * float(np.median(np.diff(t))) if len(t) > 1 else 100,
                      "redraw": True}, "mode": "immediate", "transition": {"duration": 0}}  # fmt: skip
    fig.update_layout(
        title={"text": title} if title else None,
        height=460,
        margin={"l": 0, "r": 0, "t": 40 if title else 10, "b": 0},
        legend={"orientation": "h", "y": 1.0},
        scene={
            "xaxis": {"title": "x (m)", "range": ranges[0]},
            "yaxis": {"title": "y (m)", "range": ranges[1]},
            "zaxis": {"title": "z (m)", "range": ranges[2]},
            "aspectmode": "manual",
            "camera": {"eye": {"x": 0.4, "y": -1.9, "z": 0.7}},
            "aspectratio": dict(zip("xyz", (span / span.max()).tolist())),
        },
        updatemenus=[
            {
                "type": "buttons",
                "x": 0.0,
                "y": 0.0,
                "xanchor": "left",
                "buttons": [
                    {"label": "▶ play", "method": "animate", "args": [None, step]},
                    {
                        "label": "❚❚",
                        "method": "animate",
                        "args": [[None], {**step, "mode": "immediate"}],
                    },
                ],
            }
        ],  # fmt: skip
        sliders=[
            {
                "x": 0.12,
                "len": 0.88,
                "y": 0.0,
                "currentvalue": {"prefix": "t = ", "suffix": " s"},
                "steps": [
                    {"label": f.name, "method": "animate", "args": [[f.name], step]} for f in frames
                ],
            }
        ],  # fmt: skip
    )
    return fig
