"""Replays of the closed-loop bench: any benched trial in 3D, its verdict on the timeline.

Example:
    >>> from app.bench import BenchReplays
    >>> replays = BenchReplays("data/demo")                             # doctest: +SKIP
    >>> replays.policies()                                              # doctest: +SKIP
    ['xbg', 'xbg_rgb']
    >>> table = replays.trials("xbg", "epoch_05", outcome="failure")    # doctest: +SKIP
    >>> r = replays.replay("xbg", "epoch_05", table.iloc[0]["trial_id"])  # doctest: +SKIP
    >>> r.verdict.reason, r.recording.rate_hz                           # doctest: +SKIP
    ('reaction at 6.0 s: no reaction, more than 3 s after the cue at 3.0 s', 10.0)

:class:`BenchReplays` reads a data root's bench trial logs (``policies/<name>/bench/trials.csv``)
and their episode files (``bench/episodes/<checkpoint>/*.mcap``, :mod:`neme.bench.recording`);
a trial is chosen by its id in the log (``<subject>_<behaviour>_<trial:02d>``), never by a
path. :meth:`BenchReplays.replay` gives what the page draws: the episode as a recording (the
robot's measured joints, the human), the robot's base pose and the payload for the 3D view, and
the referee's lane for the timeline (:func:`referee_lane`: the cue, the reaction, the world's
events, the failure or the success, with the verdict and its reason as the lane's title).
:func:`build_bench_tab` is the Gradio tab over it.
"""

from __future__ import annotations

import logging
import os
import re
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gradio as gr  # at module level: handlers' gr.Request annotations resolve here
import numpy as np
import pandas as pd

from neme.bench.recording import EpisodeRecord, episode_filename, episode_recording, read_episode
from neme.bench.referee import Verdict
from neme.errors import NemeError
from neme.recording import Recording

log = logging.getLogger(__name__)

__all__ = ["BenchReplayError", "BenchReplays", "Replay", "build_bench_tab", "referee_lane"]

OUTCOMES = ("all", "success", "failure")
_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,128}$")
_TABLE_COLUMNS = ["trial_id", "checkpoint", "subject", "behaviour", "trial", "success", "reason",
                  "failed_rule", "failed_at_s", "episode"]  # fmt: skip


class BenchReplayError(NemeError, LookupError):
    """A policy, checkpoint or trial that has no bench log or episode (says how to make one)."""


def how_to_bench(root: str | os.PathLike, policies: list[str] | None = None) -> str:
    """What to run to get bench logs to replay (for a page with none yet)."""
    name = (policies or ["<name>"])[0]
    known = f" (policies here: {', '.join(policies)})" if policies else ""
    return (
        "No bench trials to replay in this data root yet. Bench a policy's checkpoints in the "
        f"closed loop with `neme bench --data {root} --policy {name}`{known}; every trial is "
        "then kept as an MCAP recording and listed here."
    )


def referee_lane(episode, verdict: Verdict | None) -> dict:
    """The referee's lane of the timeline for one episode (:func:`app.timeline.events_payload`):
    the cue, the robot's reaction, the world's events and the failure (rule, time, reason) or
    the success, titled with the verdict and its reason.

    >>> from neme.bench import Episode, judge
    >>> ep = Episode.still(seconds=4.0)
    >>> lane = referee_lane(ep, judge(ep))
    >>> lane["title"], [e["kind"] for e in lane["items"]]
    ('Referee: ✔ success: stood still', ['success'])
    """
    from app.timeline import events_payload

    ep = episode
    items: list[dict[str, Any]] = []
    for t, name, detail in ep.events:
        items.append({"t_s": t, "name": name, "detail": detail,
                      "kind": "cue" if name == "cue" else "event"})  # fmt: skip
    end = float(ep.t[-1])
    if verdict is None:
        return events_payload(items, title="Referee: no verdict in this file", success=None)
    checks = verdict.checks or {}
    rt = checks.get("reaction_s")
    if ep.cue_s is not None and isinstance(rt, (int, float)) and np.isfinite(rt):
        items.append({"t_s": min(ep.cue_s + rt, end), "name": "reaction",
                      "detail": f"{rt:.1f} s after the cue", "kind": "reaction"})  # fmt: skip
    if verdict.success:
        at = checks.get("action_end_s")
        at = float(at) if isinstance(at, (int, float)) and np.isfinite(at) else end
        items.append({"t_s": min(at, end), "name": "success", "detail": verdict.reason,
                      "kind": "success"})  # fmt: skip
        title = f"Referee: ✔ success: {verdict.reason}"
    else:
        at = verdict.failed_at_s if verdict.failed_at_s is not None else end
        items.append({"t_s": min(max(float(at), 0.0), end), "name": f"failed: {verdict.failed_rule}",
                      "detail": verdict.reason, "kind": "failure"})  # fmt: skip
        title = f"Referee: ✖ failure: {verdict.reason}"
    return events_payload(items, title=title, success=bool(verdict.success))


@dataclass
class Replay:
    """One benched trial ready to draw: the recording (times from 0 s), the base pose (T, 3),
    the payload (centres (T, 3), wxyz (T, 4), half-sizes; None without one), the verdict and
    the referee's timeline lane."""

    policy: str
    checkpoint: str
    trial_id: str
    record: EpisodeRecord
    recording: Recording
    base: np.ndarray
    payload: tuple[np.ndarray, np.ndarray, tuple[float, float, float]] | None
    lane: dict

    @property
    def verdict(self) -> Verdict | None:
        return self.record.verdict

    @property
    def id(self) -> str:
        return self.recording.meta.id

    def summary(self) -> str:
        """One line for people: who, what, the verdict and why."""
        ep, v = self.record.episode, self.verdict
        head = f"**{self.policy} {self.checkpoint}**, {ep.subject} asks for **{ep.behaviour}** (trial {ep.trial})"
        if v is None:
            return f"{head}: no verdict in the file"
        mark = "✔ success" if v.success else "✖ failure"
        return f"{head}: {mark}: {v.reason}"


class BenchReplays:
    """The bench trial logs and episodes of a data root (one per app, shared by every tab)."""

    def __init__(self, root, *, cache_size: int = 8) -> None:
        from neme.workspace import Workspace

        self.workspace = root if isinstance(root, Workspace) else Workspace(root)
        self._lock = threading.Lock()
        self._logs: dict[Path, tuple[tuple, pd.DataFrame]] = {}
        self._replays: dict[tuple, tuple[tuple, Replay]] = {}
        self._cache_size = cache_size

    def __deepcopy__(self, memo) -> BenchReplays:
        return self

    def _bench_dir(self, policy: str) -> Path:
        if not _NAME.match(str(policy or "")):
            raise BenchReplayError(f"{policy!r} is not a policy name")
        return self.workspace.policies_dir / policy / "bench"

    def policies(self) -> list[str]:
        """The policies with a bench trial log, by name."""
        d = self.workspace.policies_dir
        if not d.is_dir():
            return []
        return sorted(p.name for p in d.iterdir() if (p / "bench" / "trials.csv").is_file())

    def all_policies(self) -> list[str]:
        """Every policy folder's name (benched or not), to say what could be benched."""
        d = self.workspace.policies_dir
        return sorted(p.name for p in d.iterdir() if p.is_dir()) if d.is_dir() else []

    def how_to(self) -> str:
        """What to run when there is nothing to replay."""
        return how_to_bench(self.workspace.root, self.all_policies())

    def log(self, policy: str) -> pd.DataFrame:
        """The policy's bench trial log with ``trial_id`` and ``episode`` (the file is there)."""
        from neme.evaluation.success import read_trials

        path = self._bench_dir(policy) / "trials.csv"
        if not path.is_file():
            raise BenchReplayError(
                f"policy {policy!r} has no bench trial log; {how_to_bench(self.workspace.root, [policy])}"
            )
        st = path.stat()
        key = (st.st_mtime_ns, st.st_size, st.st_ino)
        with self._lock:
            hit = self._logs.get(path)
        if hit is not None and hit[0] == key:
            frame = hit[1]
        else:
            frame = read_trials(path)
            frame["checkpoint"] = frame["checkpoint"].astype(str)
            frame["subject"] = frame["subject"].astype(str)
            frame["trial_id"] = [
                Path(episode_filename(s, b, int(t))).stem
                for s, b, t in zip(frame["subject"], frame["behaviour"], frame["trial"])
            ]
            with self._lock:
                self._logs[path] = (key, frame)
        episodes = path.parent / "episodes"
        out = frame.copy()
        out["episode"] = [
            (episodes / c / f"{i}.mcap").is_file()
            for c, i in zip(out["checkpoint"], out["trial_id"])
        ]
        return out

    def checkpoints(self, policy: str) -> list[str]:
        """The checkpoints in the policy's bench log, in the log's order."""
        return list(dict.fromkeys(self.log(policy)["checkpoint"]))

    def trials(
        self,
        policy: str,
        checkpoint: str | None = None,
        *,
        outcome: str = "all",
        behaviour: str | None = None,
    ) -> pd.DataFrame:
        """The benched trials (one row each: ``trial_id``, checkpoint, subject, behaviour,
        trial, success, reason, failed_rule, failed_at_s, ``episode``), filtered by checkpoint,
        ``outcome`` (:data:`OUTCOMES`) and behaviour (None or ``"all"``: every one)."""
        if outcome not in OUTCOMES:
            raise BenchReplayError(f"outcome {outcome!r} is not one of {', '.join(OUTCOMES)}")
        frame = self.log(policy)
        if checkpoint:
            frame = frame[frame["checkpoint"] == str(checkpoint)]
        if outcome != "all":
            frame = frame[frame["success"] == (outcome == "success")]
        if behaviour and behaviour != "all":
            frame = frame[frame["behaviour"] == behaviour]
        cols = [c for c in _TABLE_COLUMNS if c in frame.columns]
        return frame[cols].reset_index(drop=True)

    def episode_path(self, policy: str, checkpoint: str, trial_id: str) -> Path:
        """The episode file of a trial of the log (chosen by id; never a path typed in).

        Raises:
            BenchReplayError: the trial is not in the log, or its file is missing (benched
                with ``--no-episodes``, or before episodes were kept).
        """
        frame = self.log(policy)
        hit = frame[(frame["checkpoint"] == str(checkpoint)) & (frame["trial_id"] == str(trial_id))]
        if hit.empty:
            raise BenchReplayError(
                f"no trial {trial_id!r} of {policy} {checkpoint} in the bench log"
            )
        if not (_NAME.match(str(checkpoint)) and _NAME.match(str(trial_id))):
            raise BenchReplayError(f"trial {trial_id!r} of checkpoint {checkpoint!r}: bad name")
        path = self._bench_dir(policy) / "episodes" / str(checkpoint) / f"{trial_id}.mcap"
        if not path.is_file():
            raise BenchReplayError(
                f"trial {trial_id} of {policy} {checkpoint} has no episode file (benched with "
                f"--no-episodes?); bench it again with `neme bench --data {self.workspace.root} "
                f"--policy {policy} --checkpoints {checkpoint}` after removing its rows from "
                "the log"
            )
        return path

    def replay(self, policy: str, checkpoint: str, trial_id: str) -> Replay:
        """What the page draws for one trial (cached by file identity)."""
        path = self.episode_path(policy, checkpoint, trial_id)
        st = path.stat()
        key = (st.st_mtime_ns, st.st_size, st.st_ino)
        ck = (policy, str(checkpoint), str(trial_id))
        with self._lock:
            hit = self._replays.get(ck)
        if hit is not None and hit[0] == key:
            return hit[1]
        record = read_episode(path)
        ep = record.episode
        rec = episode_recording(ep, id=record.id or f"bench/{policy}/{checkpoint}/{trial_id}")
        payload = None
        if np.isfinite(ep.box).all(axis=1).any():
            from neme.bench.world import BOX_HALF_M

            quat = ep.box_quat if ep.box_quat is not None else None
            payload = (ep.box, quat, record.box_half_m or BOX_HALF_M)
        out = Replay(policy, str(checkpoint), str(trial_id), record, rec, ep.base, payload,
                     referee_lane(ep, record.verdict))  # fmt: skip
        with self._lock:
            self._replays[ck] = (key, out)
            while len(self._replays) > self._cache_size:
                self._replays.pop(next(iter(self._replays)))
        return out


def show_replay(scene, replay: Replay, robot=None) -> None:
    """Load a replay into a :class:`app.scene.RobotScene`: the robot at its base pose, the
    human, and the payload box."""
    scene.load(replay.recording, label=f"{replay.policy} {replay.checkpoint}", robot=robot)
    scene.set_base(replay.base)
    if replay.payload is not None:
        centres, wxyz, half = replay.payload
        scene.add_box("payload", centres, wxyz, half_size=half)


# ======================================================================================
# the Gradio tab
# ======================================================================================
class _BenchTab:
    """What one browser tab remembers of its replay (kept in gr.State)."""

    def __init__(self) -> None:
        self.replay: Replay | None = None
        self.rows: pd.DataFrame | None = None
        self.view: tuple[float, float] | None = None
        self.width_px = 1200
        self.lanes: list[str] | None = None
        self.last_frame = -1

    def __deepcopy__(self, memo):
        return _BenchTab()


def build_bench_tab(demo, data, scenes, *, static_prefix: str | None = None, timer=None) -> None:
    """The "Bench replays" tab, inside an open ``gr.Tabs`` of ``demo`` (the page's
    ``gr.Blocks``, see :func:`app.blocks.build_blocks`): choose a
    policy, a checkpoint and a trial from the bench log (filter by outcome and behaviour); the
    tab's scene replays it (robot at its base pose, human, payload) and the timeline shows the
    referee's lane with the verdict and its reason; the page's play, pause and step buttons
    (and the scene's own) drive it, the timeline's cursor scrubs it.

    ``data``: the :class:`app.catalog.DataRoot`; ``scenes``: the :class:`app.scene.SceneManager`;
    ``timer``: a ``gr.Timer`` to follow the scene with (default: a new one, 4 per second).
    """
    from app.timeline import (
        cursor_payload,
        make_timeline,
        parse_event,
        timeline_payload,
        timeline_update,
        view_payload,
    )
    from neme.bench.episode import BENCH_BEHAVIOURS

    replays = BenchReplays(data.workspace)
    policies = replays.policies()
    with gr.Tab("Bench replays"):
        state = gr.State(_BenchTab())
        hint = gr.Markdown(
            "" if policies else replays.how_to(), elem_id="neme-bench-hint", visible=not policies
        )
        with gr.Row():
            policy = gr.Dropdown(policies, value=policies[0] if policies else None,
                                 label="Policy", elem_id="neme-bench-policy")  # fmt: skip
            checkpoint = gr.Dropdown([], label="Checkpoint", elem_id="neme-bench-checkpoint")
            outcome = gr.Radio(list(OUTCOMES), value="all", label="Outcome")
            behaviour = gr.Dropdown(["all", *BENCH_BEHAVIOURS], value="all", label="Behaviour")
            refresh = gr.Button("Refresh", size="sm")
        table = gr.Dataframe(None, label="Benched trials (select one to replay)",
                             interactive=False, max_height=260, elem_id="neme-bench-trials")  # fmt: skip
        verdict = gr.Markdown("", elem_id="neme-bench-verdict")
        timeline = make_timeline("bench-timeline", static_base=static_prefix, readonly=True)
    # follows the scene 4 times a second, from the first replay opened in this tab on
    timer = timer if timer is not None else gr.Timer(0.25, active=False)

    def bench_rows(pol, ck, out, beh, t):
        if not pol:
            t.rows = None
            return t, None
        try:
            frame = replays.trials(pol, ck or None, outcome=out, behaviour=beh)
        except BenchReplayError as e:
            gr.Warning(str(e))
            frame = pd.DataFrame(columns=_TABLE_COLUMNS)
        t.rows = frame
        shown = frame.assign(success=frame["success"].map({True: "✔", False: "✖"}))
        return t, shown

    def bench_on_policy(pol, out, beh, t):
        cks = replays.checkpoints(pol) if pol in replays.policies() else []
        ck = cks[-1] if cks else None
        t, shown = bench_rows(pol, ck, out, beh, t)
        return gr.update(choices=cks, value=ck), t, shown

    def bench_refresh(pol, ck, out, beh, t):
        pols = replays.policies()
        pol = pol if pol in pols else (pols[0] if pols else None)
        cks = replays.checkpoints(pol) if pol else []
        ck = ck if ck in cks else (cks[-1] if cks else None)
        t, shown = bench_rows(pol, ck, out, beh, t)
        hint_update = gr.update(value="" if pols else replays.how_to(), visible=not pols)
        return (gr.update(choices=pols, value=pol), gr.update(choices=cks, value=ck), t, shown,
                hint_update)  # fmt: skip

    policy.input(bench_on_policy, [policy, outcome, behaviour, state], [checkpoint, state, table])
    for control in (checkpoint, outcome, behaviour):
        control.input(bench_rows, [policy, checkpoint, outcome, behaviour, state], [state, table])
    refresh_outputs = [policy, checkpoint, state, table, hint]
    refresh.click(bench_refresh, [policy, checkpoint, outcome, behaviour, state], refresh_outputs)

    def _open(t, request, pol, ck, trial_id):
        try:
            r = replays.replay(pol, ck, trial_id)
        except (BenchReplayError, NemeError, OSError) as e:
            return t, f"✖ cannot replay {trial_id}: {e}", gr.skip(), gr.skip()
        robot, why = scenes.robot_for(r.recording.meta.robot)
        log.info("replay of %s in 3D: %s", r.id, why)
        show_replay(scenes.view_of(request.session_hash), r, robot=robot)
        t.replay, t.view, t.last_frame = r, None, -1
        payload = timeline_payload(r.recording, (), view=None, width_px=t.width_px,
                                   visible_groups=t.lanes, cursor_s=0.0, events=r.lane)  # fmt: skip
        return t, r.summary(), timeline_update(payload), gr.Timer(active=True)

    def bench_select(pol, t, request: gr.Request, evt: gr.SelectData):
        if t.rows is None or not len(t.rows) or not pol:
            return t, gr.skip(), gr.skip(), gr.skip()
        row = t.rows.iloc[int(evt.index[0])]
        return _open(t, request, pol, str(row["checkpoint"]), str(row["trial_id"]))

    table.select(bench_select, [policy, state], [state, verdict, timeline, timer])

    def bench_timeline(value, t, request: gr.Request):
        evt = parse_event(value)
        if evt is None or t.replay is None:
            return t, gr.skip()
        scene = scenes.find(request.session_hash)
        if evt.type == "cursor" and scene is not None and scene.recording_id == t.replay.id:
            t.last_frame = scene.set_time(evt.t_s)
            return t, gr.skip()
        if evt.type == "view":
            t.view, t.width_px = evt.view, int(evt.width_px)
            t.lanes = list(evt.lanes or []) or None
            update = view_payload(t.replay.recording, view=t.view, width_px=t.width_px,
                                  visible_groups=t.lanes, events=t.replay.lane)  # fmt: skip
            return t, timeline_update({"view": update})
        return t, gr.skip()

    timeline.change(bench_timeline, [timeline, state], [state, timeline],
                    trigger_mode="multiple", show_progress="hidden")  # fmt: skip

    def bench_tick(t, request: gr.Request):
        scene = scenes.find(request.session_hash)
        if t.replay is None or scene is None or scene.recording_id != t.replay.id:
            return t, gr.skip()
        frame = scene.frame
        if frame == t.last_frame or scene.frame_source == "timeline":
            t.last_frame = frame
            return t, gr.skip()
        t.last_frame = frame
        return t, timeline_update({"cursor": cursor_payload(scene.time_s)})

    timer.tick(bench_tick, [state], [state, timeline], concurrency_limit=None,
               show_progress="hidden")  # fmt: skip

    def bench_load(pol, out, beh, t):
        if not pol:
            return gr.skip(), t, None
        return bench_on_policy(pol, out, beh, t)

    demo.load(bench_load, [policy, outcome, behaviour, state], [checkpoint, state, table])
