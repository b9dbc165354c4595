"""Data access of the evaluation panels: policies, scores, NeME predictions, DTW chunks, figures.

Example:
    >>> from app.evaluate import EvaluationData
    >>> data = EvaluationData("data/demo")                                    # doctest: +SKIP
    >>> data.policies(), data.checkpoints("xbg")[:2], data.recordings()       # doctest: +SKIP
    (['xbg', 'xbg_rgb'], ['epoch_01', 'epoch_02'], ['s01_session1', 's04_session1'])
    >>> out = data.compare("xbg", "epoch_08", "xbg_rgb", "epoch_05")          # doctest: +SKIP
    >>> out["mf1_figure"], out["table2_html"], out["joints_a"].shape          # doctest: +SKIP
    (Figure(...), '<div class="neme-table2">...', (4800, 21))
    >>> data.chunks("xbg", "epoch_08", "s01_session1")[0]                     # doctest: +SKIP
    {'index': 0, 'behaviour': 'still', 'label': 'Standstill', 'start_s': ..., 'dtw': 1.93, ...}
    >>> data.alignment_figure("xbg", "epoch_08", "s01_session1", 3, "r_hand_palm")  # doctest: +SKIP

Everything shown is computed by the library: scores by :func:`neme.evaluation.scoring.score_policy` (its
cache in the policy folder is used and kept up to date), predictions by
:class:`neme.classifier.predict.Predictor`, DTW by :mod:`neme.evaluation.dtw`, figures by :mod:`neme.evaluation.figures` and
:mod:`neme.evaluation.report`. This module only finds things by name under one data root and keeps what
it computed in memory (thread-safe: concurrent requests for the same item compute it once).

The data root is a :class:`neme.workspace.Workspace`: its manifest's split (``test`` by
default) names the recordings that are scored, its classifiers are the NeME checkpoints, its
``policies/<name>/`` the policies (:mod:`neme.io.rollouts`), its trial logs the success rates,
and each recording is analysed with the kinematics of the robot it was recorded on. Items are
chosen by name; an unknown name raises :class:`EvaluationDataError` listing the known ones.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np
import pandas as pd

from neme.behaviours import behaviour
from neme.classifier.predict import Predictions, Predictor
from neme.errors import NemeError
from neme.evaluation.dtw import Alignment, DTWConventions, DTWResult, alignment, class_dtw
from neme.evaluation.figures import (
    MF1_CLASSES,
    dtw_alignment_figure,
    mf1_bars,
    model_selection_figure,
    policy_comparison_table,
    probabilities_figure,
)
from neme.evaluation.report import NO_TRIALS, has_trials, sr_legend, sr_source, table2
from neme.evaluation.scoring import AVERAGE, PolicyScores, score_policy
from neme.io.rollouts import Policy
from neme.recording import Recording, Segment
from neme.workspace import ManifestError, UnknownClassifierError, Workspace

_V = TypeVar("_V")


class EvaluationDataError(NemeError, ValueError):
    """An unknown policy, checkpoint, recording, NeME checkpoint, chunk or keypoint (the known
    ones are listed), or a data root without what the panels need."""


def _unknown(what: str, name: object, known) -> EvaluationDataError:
    known = list(known)
    return EvaluationDataError(
        f"unknown {what} {name!r}; known: {', '.join(map(str, known)) or 'none'}"
    )


class _Memo:
    """A bounded, thread-safe memo: a key is computed once even under concurrent requests."""

    def __init__(self, size: int | None = None):
        self._size = size
        self._values: OrderedDict[Hashable, object] = OrderedDict()
        self._locks: dict[Hashable, threading.Lock] = {}
        self._guard = threading.Lock()

    def get(self, key: Hashable, make: Callable[[], _V]) -> _V:
        with self._guard:
            if key in self._values:
                self._values.move_to_end(key)
                return self._values[key]  # type: ignore[return-value]
            lock = self._locks.setdefault(key, threading.Lock())
        with lock:
            with self._guard:
                if key in self._values:
                    return self._values[key]  # type: ignore[return-value]
            value = make()
            with self._guard:
                self._values[key] = value
                self._locks.pop(key, None)
                while self._size is not None and len(self._values) > self._size:
                    self._values.popitem(last=False)
        return value

    def clear(self) -> None:
        with self._guard:
            self._values.clear()


@dataclass(frozen=True)
class ChunkAlignment:
    """One keypoint's DTW alignment in one chunk of a rollout, with what it was computed from.

    ``pred_kp`` and ``ref_kp`` are the keypoint's positions (T, 3) and (T', 3) in metres;
    ``chunk`` is the row of :meth:`EvaluationData.chunks`.
    """

    alignment: Alignment
    pred_kp: np.ndarray
    ref_kp: np.ndarray
    keypoint: str
    chunk: dict
    policy: str
    checkpoint: str
    recording_id: str


class EvaluationData:
    """The policies, NeME checkpoints and test recordings of one data root, with cached results.

    Example:
        >>> # data = EvaluationData("data/demo"); data.scores("xbg").per_checkpoint()

    Args:
        root: the data root (a folder, or a :class:`neme.workspace.Workspace` to share).
        neme: the NeME checkpoint used when none is named (default: the workspace's default
            classifier, ``lstm_L32`` if present, else the first under ``neme/``).
        split: the dataset split whose recordings are scored (every checkpoint's rollouts must
            be for these).
        conventions: DTW conventions of the chunks and alignments; the scores use the default
            ones (:func:`neme.evaluation.scoring.score_policy`), so keep the default to compare with them.
        kinematics: forward kinematics for every recording (default: each recording's own
            robot's, :meth:`neme.workspace.Workspace.kinematics`, as the scores).
    """

    def __init__(
        self,
        root: str | Path | Workspace,
        *,
        neme: str | None = None,
        split: str = "test",
        conventions: DTWConventions | None = None,
        kinematics=None,
    ):
        self.workspace = root if isinstance(root, Workspace) else Workspace(root)
        self.root = self.workspace.root
        self.split = split
        self.conventions = conventions or DTWConventions()
        self._kinematics = kinematics
        self._neme = neme
        self._lock = threading.Lock()
        self._policies: dict[str, Policy] | None = None
        self._manifest: dict[str, Path] | None = None
        self._recs = _Memo()
        self._predictors = _Memo()
        self._scores = _Memo()
        self._success = _Memo(2)
        self._study = _Memo(2)
        self._rollouts = _Memo(16)
        self._predictions = _Memo(32)
        self._dtw = _Memo(64)

    # ---------------------------------------------------------------- listings

    def _policy_map(self) -> dict[str, Policy]:
        with self._lock:
            if self._policies is None:
                self._policies = {p.name: p for p in self.workspace.policies()}
            return self._policies

    def refresh(self) -> None:
        """Forget the listings and everything computed (after files changed on disk)."""
        with self._lock:
            self._policies = None
            self._manifest = None
        for memo in (
            self._recs,
            self._predictors,
            self._scores,
            self._success,
            self._study,
            self._rollouts,
            self._predictions,
            self._dtw,
        ):
            memo.clear()

    def policies(self) -> list[str]:
        """The policy names under ``<root>/policies`` (sorted)."""
        return list(self._policy_map())

    def policy(self, name: str) -> Policy:
        """The policy called ``name``."""
        pols = self._policy_map()
        if name not in pols:
            raise _unknown("policy", name, pols)
        return pols[name]

    def checkpoints(self, policy: str) -> list[str]:
        """The checkpoints of ``policy`` in training order."""
        return list(self.policy(policy).checkpoint_names)

    def _checked(self, policy: str, checkpoint: str) -> Policy:
        pol = self.policy(policy)
        if checkpoint not in pol.checkpoint_names:
            raise _unknown(f"checkpoint of policy {policy!r}:", checkpoint, pol.checkpoint_names)
        return pol

    def nemes(self) -> list[str]:
        """The NeME checkpoints of the workspace (:meth:`neme.workspace.Workspace.classifiers`:
        ``neme/<name>`` by name, then ``runs/...``)."""
        return [c.name for c in self.workspace.classifiers()]

    @property
    def default_neme(self) -> str:
        """The NeME checkpoint used when none is named."""
        if self._neme is not None:
            known = self.nemes()
            if self._neme not in known:
                raise _unknown("NeME checkpoint", self._neme, known)
            return self._neme
        try:
            return self.workspace.default_classifier().name
        except UnknownClassifierError as exc:
            raise EvaluationDataError(str(exc)) from None

    def _recording_paths(self) -> dict[str, Path]:
        with self._lock:
            if self._manifest is None:
                try:
                    entries = self.workspace.recordings(self.split)
                except ManifestError as exc:
                    raise EvaluationDataError(str(exc)) from None
                self._manifest = {e.id: self.root / e.path for e in entries}
            return self._manifest

    def recordings(self) -> list[str]:
        """The ids of the split's recordings (those the policies are scored on), sorted."""
        return list(self._recording_paths())

    def keypoints(self, recording_id: str | None = None) -> list[str]:
        """The names of the 21 keypoints DTW compares: the frames of the kinematics of
        ``recording_id`` (default the split's first recording)."""
        ids = [recording_id] if recording_id is not None else self.recordings()[:1]
        if not ids:
            kin = self._kinematics or self.workspace.kinematics_for(None)
        else:
            kin = self.kinematics(ids[0])
        return list(kin.keypoint_frames)

    # ---------------------------------------------------------------- loading

    def kinematics(self, recording_id: str):
        """The forward kinematics of the recording's own robot (or the one given to the
        constructor), each description loaded once."""
        if self._kinematics is not None:
            return self._kinematics
        return self.workspace.kinematics(self.recording(recording_id))

    def _kinematics_of(self, rec: Recording):
        return self._kinematics if self._kinematics is not None else self.workspace.kinematics(rec)

    def recording(self, recording_id: str) -> Recording:
        """The recording ``recording_id`` of the split, read at 10 Hz."""
        paths = self._recording_paths()
        if recording_id not in paths:
            raise _unknown(f"{self.split} recording", recording_id, paths)
        return self._recs.get(recording_id, lambda: self.workspace.read(recording_id))

    def test_recordings(self) -> list[Recording]:
        """Every recording of the split (what :func:`neme.evaluation.scoring.score_policy` scores on)."""
        return [self.recording(rid) for rid in self.recordings()]

    def predictor(self, neme: str | None = None) -> Predictor:
        """The loaded NeME checkpoint ``neme`` (default :attr:`default_neme`)."""
        name = neme or self.default_neme
        if name not in self.nemes():
            raise _unknown("NeME checkpoint", name, self.nemes())
        return self._predictors.get(
            name, lambda: Predictor.from_checkpoint(self.workspace.classifier(name).path)
        )

    def scores(self, policy: str, neme: str | None = None) -> PolicyScores:
        """Every checkpoint's scores of ``policy`` with ``neme`` (from the policy folder's cache;
        checkpoints missing from it are scored and added, which takes seconds each)."""
        pol = self.policy(policy)
        name = neme or self.default_neme
        return self._scores.get(
            (policy, name),
            lambda: score_policy(
                pol,
                self.test_recordings(),
                self.predictor(name),
                kinematics=self._kinematics_of,
                cache=True,
                progress=False,
            ),
        )

    def success_version(self) -> tuple:
        """The identity of the trial logs that apply (paths, modification times, sizes): it
        changes when a log is written, e.g. by a bench run as each checkpoint lands."""
        from neme.workspace import _stat_key

        logs = self.workspace.trial_logs(list(self._policy_map().values()))
        return tuple((str(p), _stat_key(p)) for p in logs)

    def success(self) -> pd.DataFrame | None:
        """Success rates (:meth:`neme.workspace.Workspace.success_rates`: each policy's robot
        trials, else its bench trials, with their ``source``) of every trial log under the root;
        None when there is none. Read again when a log changes (:meth:`success_version`)."""

        def make():
            return self.workspace.success_rates(list(self._policy_map().values()))

        return self._success.get(self.success_version(), make)

    def rollout_recording(self, policy: str, checkpoint: str, recording_id: str) -> Recording:
        """The recording with the rollout's actions in place of its joints and walking command."""
        pol = self._checked(policy, checkpoint)
        rec = self.recording(recording_id)
        return self._rollouts.get(
            (policy, checkpoint, recording_id),
            lambda: pol.load_rollout(checkpoint, recording_id).to_recording(rec),
        )

    def rollout_joints(self, policy: str, checkpoint: str, recording_id: str) -> np.ndarray:
        """The rollout's joints (T, 21) [rad], one row per frame of the recording (3D ghosts)."""
        return self.rollout_recording(policy, checkpoint, recording_id).joints

    def predictions(
        self,
        recording_id: str,
        neme: str | None = None,
        *,
        policy: str | None = None,
        checkpoint: str | None = None,
    ) -> Predictions:
        """NeME's predictions on the recording's teleoperated actions, or, with ``policy`` and
        ``checkpoint``, on that checkpoint's rollout (what meta-evaluation reads)."""
        name = neme or self.default_neme
        if (policy is None) != (checkpoint is None):
            raise EvaluationDataError(
                "give both policy and checkpoint (a rollout), or neither "
                "(the teleoperated recording)"
            )
        if policy is None:
            rec = self.recording(recording_id)
        else:
            rec = self.rollout_recording(policy, checkpoint, recording_id)
        predictor = self.predictor(name)
        return self._predictions.get(
            (recording_id, name, policy, checkpoint), lambda: predictor.predict_recording(rec)
        )

    # ---------------------------------------------------------------- panels

    def probabilities(
        self,
        recording_id: str,
        neme_name: str | None = None,
        *,
        policy: str | None = None,
        checkpoint: str | None = None,
        lanes: Mapping[str, Sequence[Segment]] | None = None,
        max_points: int = 4000,
    ):
        """The NeME predictions panel: probabilities over time with the ground-truth lane.

        Example:
            >>> # data.probabilities("s01_session1")                          # teleoperated
            >>> # data.probabilities("s01_session1", policy="xbg", checkpoint="epoch_08")

        ``lanes`` adds segment lanes under the ground truth (e.g. ``{"NeME": suggestions}``).
        """
        preds = self.predictions(recording_id, neme_name, policy=policy, checkpoint=checkpoint)
        rec = self.recording(recording_id)
        source = "teleoperated" if policy is None else f"{policy} {checkpoint}"
        name = (preds.checkpoint or {}).get("name", neme_name or self.default_neme)
        return probabilities_figure(
            preds,
            {"ground truth": list(rec.segments), **(lanes or {})},
            max_points=max_points,
            title=f"{recording_id} ({source}): {name} probabilities",
        )

    def compare(
        self,
        policy_a: str,
        checkpoint_a: str,
        policy_b: str,
        checkpoint_b: str,
        recording_id: str | None = None,
        *,
        neme: str | None = None,
    ) -> dict:
        """Everything the comparison panels show for two (policy, checkpoint) pairs.

        Example:
            >>> # out = data.compare("xbg", "epoch_03", "xbg", "epoch_12")   # same policy works

        Returns a dict with:

        - ``"a"``, ``"b"``: ``{"policy", "checkpoint", "label"}`` of each side (labels
          ``"<policy> <checkpoint>"``, the legend names);
        - ``"scores_a"``, ``"scores_b"``: ``PolicyScores.at(checkpoint)`` (one row per behaviour
          and ``average``/``all``: mA, mF1 in %, dtw, windows, chunks, the checkpoint's metrics);
        - ``"summary"``: a two-row frame (label, policy, checkpoint, epoch, val_loss if known,
          and the table-2 averages mA, mF1, dtw);
        - ``"mf1_figure"``: :func:`neme.evaluation.figures.mf1_bars` of the four classes and their average;
        - ``"table2"``, ``"table2_html"``: table 2 of the two rows (S from the trial logs, empty
          without one) as a frame and as an HTML fragment;
        - ``"figure1_a"``, ``"figure1_b"``: each policy's criteria over checkpoints with its
          compared checkpoint marked (both marked on one figure when the policies are one);
        - ``"recording_id"``, ``"timestamps"`` (T,), ``"reference_joints"``, ``"joints_a"``,
          ``"joints_b"`` (T, 21) rad: the teleoperated and rollout joints of one recording
          (default the first of the split), frame by frame;
        - ``"notes"``: what the reader should know (no trial log, ...).
        """
        sides = [(policy_a, checkpoint_a), (policy_b, checkpoint_b)]
        for p, ck in sides:
            self._checked(p, ck)
        rid = recording_id or self.recordings()[0]
        rec = self.recording(rid)
        scores = [self.scores(p, neme) for p, _ in sides]
        ats = [s.at(ck) for s, (_, ck) in zip(scores, sides)]
        labels = [f"{p} {ck}" for p, ck in sides]
        if labels[0] == labels[1]:
            labels = [f"{labels[0]} (a)", f"{labels[1]} (b)"]
        views = self.success_views(policy_a, checkpoint_a, policy_b, checkpoint_b, neme=neme)
        return {
            "a": {"policy": policy_a, "checkpoint": checkpoint_a, "label": labels[0]},
            "b": {"policy": policy_b, "checkpoint": checkpoint_b, "label": labels[1]},
            "scores_a": ats[0],
            "scores_b": ats[1],
            "summary": _summary(ats, sides, labels),
            "dtw_unit": str(scores[0].dtw_conventions.get("unit", "cm")),
            "mf1_figure": mf1_bars(
                {lab: at["mF1"] for lab, at in zip(labels, ats)},
                MF1_CLASSES,
                title="meta-F1 per class (%)",
            ),
            **views,
            "recording_id": rid,
            "timestamps": rec.timestamps,
            "reference_joints": rec.joints,
            "joints_a": self.rollout_joints(policy_a, checkpoint_a, rid),
            "joints_b": self.rollout_joints(policy_b, checkpoint_b, rid),
        }

    def success_views(
        self,
        policy_a: str,
        checkpoint_a: str,
        policy_b: str,
        checkpoint_b: str,
        *,
        neme: str | None = None,
    ) -> dict:
        """What of :meth:`compare` shows success rates, from the trial logs as they are now:
        ``"table2"``, ``"table2_html"``, ``"figure1_a"``, ``"figure1_b"``, ``"notes"`` and
        ``"success_version"`` (:meth:`success_version` of the logs they were made from).

        The page draws these again when a bench run adds checkpoints to a log. S, its legend
        and figure 1 name their source (robot, or bench: simulated).
        """
        sides = [(policy_a, checkpoint_a), (policy_b, checkpoint_b)]
        for p, ck in sides:
            self._checked(p, ck)
        version = self.success_version()
        success = self.success()
        scores = [self.scores(p, neme) for p, _ in sides]
        pinned = [_at_checkpoint(s, ck) for s, (_, ck) in zip(scores, sides)]
        t2 = table2(pinned, success, checkpoint="last")
        names = list(dict.fromkeys(p for p, _ in sides))
        notes = [f"{p}: {NO_TRIALS}" for p in names if not has_trials(success, p)]
        notes += [
            f"{p}: S is the bench's (simulated trials), not the robot's"
            for p in names
            if sr_source(success, p) == "bench"
        ]
        unit = str(scores[0].dtw_conventions.get("unit", "cm"))
        same = policy_a == policy_b
        figure1 = [
            model_selection_figure(s, success, [checkpoint_a, checkpoint_b] if same else [ck])
            for s, (_, ck) in zip(scores, sides)
        ]
        legend = sr_legend(success, names)
        return {
            "table2": t2,
            "table2_html": policy_comparison_table(t2, notes, unit=unit, s_legend=legend),
            "figure1_a": figure1[0],
            "figure1_b": figure1[1],
            "notes": notes,
            "success_version": version,
        }

    # ---------------------------------------------------------------- the study

    def study(self, neme: str | None = None):
        """The evaluator study of every policy with trials
        (:func:`neme.evaluation.study.study_policies`: each criterion's agreement with SR within
        each policy and across them, with intervals); None when no scored checkpoint has
        trials. Made again when a trial log changes."""
        from neme.evaluation.study import StudyError, study_policies

        name = neme or self.default_neme

        def make():
            trials = self.workspace.trials(list(self._policy_map().values()))
            if trials is None:
                return None
            scores = [self.scores(p, name) for p in self.policies()]
            try:
                return study_policies(scores, trials)
            except StudyError:
                return None

        return self._study.get((name, self.success_version()), make)

    def study_criteria(self, neme: str | None = None) -> list[str]:
        """The study criteria (:data:`neme.evaluation.selection.STUDY_CRITERIA`) the data has,
        in that order; empty without trials."""
        study = self.study(neme)
        return [] if study is None else list(study.present)

    def study_view(self, criterion: str, policy: str, *, neme: str | None = None) -> dict:
        """What the comparison tab shows of the study for one criterion and policy:
        ``"figure1"`` (:func:`neme.evaluation.figures.study_figure1`: the policy's criteria over
        its checkpoints, the SR's Wilson band, the criterion's pick marked), ``"table_html"``
        (the agreement tables within each policy and, with several policies, across them) and
        ``"notes"``.

        Raises:
            EvaluationDataError: an unknown policy, or a criterion the study does not have.
        """
        from neme.evaluation.figures import study_figure1
        from neme.evaluation.study import agreement_html

        self.policy(policy)
        study = self.study(neme)
        if study is None:
            return {"figure1": None, "table_html": "", "notes": ["no policy has trials"]}
        if criterion not in study.present:
            raise _unknown("study criterion", criterion, study.present)
        notes = [f"criteria without a column: {', '.join(study.missing)}"] if study.missing else []
        if policy in study.meta["scopes"]:
            figure = study_figure1(study, policy, criterion)
        else:
            figure = None
            notes.append(f"{policy}: fewer than two checkpoints with trials; no figure 1 here")
        return {
            "figure1": figure,
            "table_html": agreement_html(study, fragment=True),
            "notes": notes,
        }

    def dtw(self, policy: str, checkpoint: str, recording_id: str) -> DTWResult:
        """Per-class DTW of one rollout against its recording (:func:`neme.evaluation.dtw.class_dtw`)."""
        rec = self.recording(recording_id)
        return self._dtw.get(
            (policy, checkpoint, recording_id),
            lambda: class_dtw(
                self.rollout_joints(policy, checkpoint, recording_id),
                rec,
                self._kinematics_of(rec),
                self.conventions,
            ),
        )

    def chunks(self, policy: str, checkpoint: str, recording_id: str) -> list[dict]:
        """The DTW chunks of a rollout (one per ground-truth segment of at least two frames).

        Example:
            >>> # pd.DataFrame(data.chunks("xbg", "epoch_08", "s01_session1"))   # for a table

        Each is ``{"index", "behaviour", "label", "start_s", "end_s" (recording clock),
        "start_rel_s", "end_rel_s" (since the first frame), "frames", "dtw"}``, in time order;
        ``dtw`` is the mean over keypoints in the conventions' unit.
        """
        result = self.dtw(policy, checkpoint, recording_id)
        t0 = float(self.recording(recording_id).timestamps[0])
        return [
            {
                "index": i,
                "behaviour": c.behaviour,
                "label": behaviour(c.behaviour).label,
                "start_s": c.start_s,
                "end_s": c.end_s,
                "start_rel_s": round(c.start_s - t0, 6),
                "end_rel_s": round(c.end_s - t0, 6),
                "frames": c.frames,
                "dtw": c.dtw,
            }
            for i, c in enumerate(result.chunks)
        ]

    def _keypoint_index(self, keypoint: str | int, recording_id: str | None = None) -> int:
        names = self.keypoints(recording_id)
        if isinstance(keypoint, (int, np.integer)) and not isinstance(keypoint, bool):
            if not 0 <= keypoint < len(names):
                raise _unknown("keypoint index", keypoint, range(len(names)))
            return int(keypoint)
        if keypoint not in names:
            raise _unknown("keypoint", keypoint, names)
        return names.index(keypoint)

    def alignment(
        self, policy: str, checkpoint: str, recording_id: str, chunk_index: int, keypoint: str | int
    ) -> ChunkAlignment:
        """One keypoint's DTW alignment (:func:`neme.evaluation.dtw.alignment`) in one chunk of a rollout.

        Example:
            >>> # al = data.alignment("xbg", "epoch_08", "s01_session1", 3, "r_hand_palm")
            >>> # al.alignment.normalised      # = that keypoint's value in the chunk's dtw
        """
        chunks = self.chunks(policy, checkpoint, recording_id)
        if not isinstance(chunk_index, (int, np.integer)) or not 0 <= chunk_index < len(chunks):
            raise EvaluationDataError(
                f"chunk index {chunk_index!r} is out of range: the rollout of "
                f"{policy} {checkpoint} on {recording_id} has {len(chunks)} "
                f"chunks (0..{len(chunks) - 1})"
            )
        chunk = chunks[int(chunk_index)]
        k = self._keypoint_index(keypoint, recording_id)
        rec = self.recording(recording_id)
        kin = self._kinematics_of(rec)
        lo, hi = (
            int(x)
            for x in np.searchsorted(
                rec.timestamps, [chunk["start_s"], chunk["end_s"]], side="left"
            )
        )
        pred_q = self.rollout_joints(policy, checkpoint, recording_id)[lo:hi]
        kp = kin.keypoints(np.concatenate([pred_q, rec.joints[lo:hi]]))[:, k]
        pred_kp, ref_kp = kp[: hi - lo], kp[hi - lo :]
        return ChunkAlignment(
            alignment(pred_kp, ref_kp, self.conventions),
            pred_kp,
            ref_kp,
            self.keypoints(recording_id)[k],
            chunk,
            policy,
            checkpoint,
            recording_id,
        )

    def alignment_figure(
        self, policy: str, checkpoint: str, recording_id: str, chunk_index: int, keypoint: str | int
    ):
        """The DTW alignment panel: :func:`neme.evaluation.figures.dtw_alignment_figure` of one chunk."""
        al = self.alignment(policy, checkpoint, recording_id, chunk_index, keypoint)
        c = al.chunk
        title = (
            f"{policy} {checkpoint}, {recording_id} chunk {c['index']} ({c['label']}, "
            f"{c['start_rel_s']:.1f}–{c['end_rel_s']:.1f} s)"
        )
        return dtw_alignment_figure(
            al.alignment, al.pred_kp, al.ref_kp, title=title, keypoint_name=al.keypoint
        )


def _at_checkpoint(scores: PolicyScores, checkpoint: str) -> PolicyScores:
    """``scores`` restricted to one checkpoint (so that table 2 shows that one)."""
    rows = scores.rows[scores.rows["checkpoint"] == checkpoint].reset_index(drop=True)
    return PolicyScores(
        scores.policy,
        rows,
        scores.neme,
        scores.dtw_conventions,
        scores.recordings,
        scores.timing,
        scores.cache_path,
    )


SUMMARY_COLUMNS = ("label", "policy", "checkpoint", "epoch", "val_loss", "mA", "mF1", "dtw")


def _summary(ats: list[pd.DataFrame], sides, labels: list[str]) -> pd.DataFrame:
    rows = []
    for at, (p, ck), label in zip(ats, sides, labels):
        avg = at.loc[AVERAGE]
        row = {"label": label, "policy": p, "checkpoint": ck, "epoch": avg.get("epoch")}
        if "val_loss" in at.columns:
            row["val_loss"] = avg["val_loss"]
        row.update({"mA": avg["mA"], "mF1": avg["mF1"], "dtw": avg["dtw"]})
        rows.append(row)
    return pd.DataFrame(rows)


def summary_display(summary: pd.DataFrame | None, unit: str = "cm") -> pd.DataFrame:
    """The comparison's summary as the page shows it: named columns with their units (also
    before the first comparison, with no rows), numbers rounded as the report rounds them.

    >>> summary_display(None).columns.tolist()[-3:]
    ['mA (%)', 'mF1 (%)', 'DTW (cm)']
    >>> f = pd.DataFrame([{"label": "x e1", "val_loss": 0.5149564258257405, "mF1": 61.234}])
    >>> summary_display(f)[["validation loss", "mF1 (%)"]].to_dict("records")
    [{'validation loss': 0.515, 'mF1 (%)': 61.2}]
    """
    names = {"val_loss": "validation loss", "mA": "mA (%)", "mF1": "mF1 (%)",
             "dtw": f"DTW ({unit})"}  # fmt: skip
    digits = {"val_loss": 3, "mA": 1, "mF1": 1, "dtw": 2}
    frame = pd.DataFrame(columns=list(SUMMARY_COLUMNS)) if summary is None else summary.copy()
    for col, d in digits.items():
        if col in frame:
            frame[col] = pd.to_numeric(frame[col], errors="coerce").round(d)
    return frame.rename(columns=names)


CHUNK_COLUMNS = ("#", "behaviour", "start (s)", "end (s)", "frames")


def chunks_display(chunks: list[dict], unit: str = "cm") -> pd.DataFrame:
    """The DTW chunks as the page lists them, one row per chunk in :meth:`EvaluationData.chunks`'
    order: counted from 1, the behaviour's name, seconds since the first frame, the DTW with
    its unit.

    >>> c = [{"index": 0, "label": "Handwave", "start_rel_s": 12.0, "end_rel_s": 18.5,
    ...       "frames": 65, "dtw": 3.14159}]
    >>> chunks_display(c).to_dict("records")  # doctest: +NORMALIZE_WHITESPACE
    [{'#': 1, 'behaviour': 'Handwave', 'start (s)': 12.0, 'end (s)': 18.5, 'frames': 65,
      'DTW (cm)': 3.14}]
    """
    rows = [
        {"#": c["index"] + 1, "behaviour": c["label"], "start (s)": round(c["start_rel_s"], 2),
         "end (s)": round(c["end_rel_s"], 2), "frames": c["frames"],
         f"DTW ({unit})": round(float(c["dtw"]), 2)}
        for c in chunks
    ]  # fmt: skip
    return pd.DataFrame(rows, columns=[*CHUNK_COLUMNS, f"DTW ({unit})"])


__all__ = [
    "ChunkAlignment",
    "EvaluationData",
    "EvaluationDataError",
    "chunks_display",
    "summary_display",
]
