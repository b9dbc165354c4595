"""Score every checkpoint of a policy: NeME meta-evaluation (mA, mF1) and per-class DTW, cached.

Example:
    >>> from neme.workspace import Workspace
    >>> from neme.evaluation.scoring import score_policy
    >>> ws = Workspace("data/demo")
    >>> scores = score_policy(ws.policy("xbg"), ws.read_split("test"),
    ...                       ws.default_classifier().path)                     # doctest: +SKIP
    >>> scores.per_checkpoint()[["checkpoint", "val_loss", "mA", "mF1", "dtw"]]  # doctest: +SKIP

For each checkpoint of the policy and each recording it has a rollout for:

1. the rollout is aligned to the recording (:func:`neme.io.rollouts.align_rollout`);
2. NeME reads the rollout's actions (:func:`neme.classifier.evaluate.meta_evaluate`): per-class mA
   (recall) and mF1 over the windows of all recordings together;
3. forward kinematics of the predicted and teleoperated joints, with the kinematics of the
   robot the recording was made on (:class:`neme.workspace.RobotKinematics`), and DTW per
   ground-truth segment (:func:`neme.evaluation.dtw.class_dtw`), combined over recordings
   (each chunk counts once).

Every checkpoint must have rollouts for the same recordings, so the numbers compare.
Results are tidy rows (:attr:`PolicyScores.rows`): one per (checkpoint, behaviour), plus the
averages ``"average"`` (the four classes of the paper's table 2, its "Average" column) and
``"all"`` (all seven classes). mA and mF1 are in percent, DTW in the unit of the conventions
(cm by default); the checkpoint's own metrics (e.g. ``val_loss``) are columns too.

**The study's criteria** (columns of :data:`neme.evaluation.selection.STUDY_CRITERIA`), per
behaviour and in the average rows as mA and mF1 are (the mean over the classes that have a
value):

- ``p_intended``, ``nll`` (``study=True``, the default): NeME's mean probability of the
  intended behaviour (%) and its mean negative log-likelihood over the scored windows, from
  the same forward pass as mA and mF1 (:mod:`neme.evaluation.soft`);
- ``ci_mse`` (``study``): the normalised action error on the task-critical frames
  (:mod:`neme.evaluation.action_error`; None for ``still``);
- ``fd`` (``study``): the Fréchet distance between NeME's embeddings of the rollouts' windows
  and of the teleoperated recordings' windows, per class (:mod:`neme.evaluation.fidelity`);
- ``mA_ar``, ``mF1_ar``, ``dtw_ar`` (``autoregressive=True``): mA, mF1 and DTW of the
  autoregressive offline rollouts (``<policy>/rollouts_ar/``,
  :func:`neme.evaluation.policies.rollout.autoregressive_rollout`);
- ``mF1_ens`` (``ensemble=[...]``, other NeME checkpoints): mF1 of the scoring NeME and those
  together, probabilities averaged (:mod:`neme.evaluation.ensemble`).

In the ``"all"`` row, ``mF1_ar`` and ``mF1_ens`` are macro-F1 over the seven classes, as
``mF1``.

**Cache.** Scores are stored in ``<policy>/scores/<NeME name>-<weights sha256[:12]>.json``,
one entry per checkpoint keyed by a fingerprint of what it depends on (the rollout files'
SHA-256, the recordings' ids, frame counts and ground truth, the DTW conventions, the stride,
and what is computed: the study's criteria or not, the autoregressive rollout files' SHA-256,
the ensemble members' weights); a checkpoint whose fingerprint is unchanged is not scored
again. The file is rewritten atomically after each checkpoint, so an interrupted run keeps
what it did; a file of another format version (e.g. one without the study's columns) is not
read, its checkpoints are scored again.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from neme.behaviours import NAMES
from neme.classifier.evaluate import TABLE2_CLASSES, EvaluationError, meta_evaluate
from neme.errors import NemeError
from neme.io.atomic import atomic_file
from neme.recording import Recording

SCORES_FORMAT = "neme.scores"
SCORES_VERSION = 2
SCORES_DIR = "scores"
#: The pseudo-behaviours of the average rows.
AVERAGE, ALL = "average", "all"
#: The columns of each kind of criterion (module docstring), in table order.
STUDY_COLUMNS = ("p_intended", "nll", "ci_mse", "fd")
AR_COLUMNS = ("mA_ar", "mF1_ar", "dtw_ar")
ENSEMBLE_COLUMNS = ("mF1_ens",)


class ScoringError(NemeError, ValueError):
    """Rollouts that cannot be scored together (missing recordings, unknown recordings)."""


@dataclass
class PolicyScores:
    """The scores of every checkpoint of one policy; see the module docstring."""

    policy: str
    rows: pd.DataFrame
    neme: dict = field(default_factory=dict)
    dtw_conventions: dict = field(default_factory=dict)
    recordings: tuple[str, ...] = ()
    timing: dict = field(default_factory=dict)
    cache_path: Path | None = None

    def per_checkpoint(self, behaviour: str = AVERAGE) -> pd.DataFrame:
        """One row per checkpoint (in order): its metrics and mA, mF1, dtw of ``behaviour``."""
        df = self.rows[self.rows["behaviour"] == behaviour]
        return df.drop(columns=["behaviour"]).reset_index(drop=True)

    def at(self, checkpoint: str) -> pd.DataFrame:
        """The rows of one checkpoint, indexed by behaviour."""
        df = self.rows[self.rows["checkpoint"] == checkpoint]
        if df.empty:
            known = ", ".join(dict.fromkeys(self.rows["checkpoint"]))
            raise ScoringError(
                f"policy {self.policy!r} has no scored checkpoint {checkpoint!r}; scored: {known}"
            )
        return df.set_index("behaviour")


def _kinematics_of(kinematics) -> Callable[[Recording], object]:
    """A function giving each recording's kinematics (see :func:`score_policy`)."""
    from robot_model import Kinematics

    if kinematics is None:
        from neme.workspace import RobotKinematics

        return RobotKinematics()
    if isinstance(kinematics, Kinematics):
        return lambda rec: kinematics
    return kinematics


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _recording_key(rec: Recording) -> list:
    return [
        rec.meta.id,
        len(rec),
        round(float(rec.timestamps[0]), 6),
        [[round(s.start_s, 6), round(s.end_s, 6), s.behaviour] for s in rec.segments],
    ]


def _kinematics_key(kinematics) -> str:
    """What the keypoints of a :class:`robot_model.Kinematics` are: a hash of its keypoints at
    two fixed poses (the neutral one and a fixed bent one), so that a cache made with another
    robot description (another serial number, an edited URDF) is never taken for this one."""
    import numpy as np

    n = len(kinematics.joint_names)
    q = np.stack([np.zeros(n), 0.3 * np.sin(np.arange(1, n + 1))])
    kp = np.round(kinematics.keypoints(q), 6) + 0.0  # + 0.0: no negative zeros
    return hashlib.sha256(kp.astype("<f8").tobytes()).hexdigest()[:16]


def _fingerprint(
    paths: dict[str, Path],
    recs: dict[str, Recording],
    conventions: dict,
    stride: int,
    kinematics_keys: dict[str, str],
    computed: dict,
) -> str:
    payload = {
        "rollouts": {rid: _sha256_file(p) for rid, p in sorted(paths.items())},
        "recordings": [_recording_key(recs[rid]) for rid in sorted(paths)],
        "kinematics": {rid: kinematics_keys[rid] for rid in sorted(paths)},
        "dtw": conventions,
        "stride": stride,
        "computed": computed,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _pct(v):
    return None if v is None else 100.0 * v


def _rows(checkpoint, meta, dtw, extra: dict | None = None) -> list[dict]:
    """Tidy rows of one checkpoint from its meta-evaluation and combined DTW; ``extra``: more
    columns, ``{column: (per-class values, value of the "all" row or None for the mean)}``."""
    extra = extra or {}
    rows = []
    for name in NAMES:
        rows.append(
            {
                "behaviour": name,
                "mA": _pct(meta.mA.get(name)),
                "mF1": _pct(meta.mF1.get(name)),
                "dtw": dtw.per_class.get(name),
                "windows": meta.report["support"].get(name, 0),
                "chunks": int(dtw.counts.get(name, 0)),
                **{col: per_class.get(name) for col, (per_class, _) in extra.items()},
            }
        )

    def avg(classes):
        vals = lambda key: [
            r[key] for r in rows if r["behaviour"] in classes and r[key] is not None
        ]
        mean = lambda v: float(np.mean(v)) if v else None
        return {
            **{key: mean(vals(key)) for key in ("mA", "mF1", "dtw", *extra)},
            "windows": sum(r["windows"] for r in rows if r["behaviour"] in classes),
            "chunks": sum(r["chunks"] for r in rows if r["behaviour"] in classes),
        }

    rows.append({"behaviour": AVERAGE, **avg(TABLE2_CLASSES)})
    everything = avg(NAMES)
    everything["mF1"] = _pct(meta.report["macro_f1"])
    for col, (_, overall) in extra.items():
        if overall is not None:
            everything[col] = overall
    rows.append({"behaviour": ALL, **everything})
    for r in rows:
        r.update({"checkpoint": checkpoint.name, "epoch": checkpoint.epoch, **checkpoint.metrics})
    return rows


def _read_cache(path: Path, neme: dict, conventions: dict) -> dict:
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return {}  # a damaged cache is recomputed, never trusted
    if (
        data.get("format") != SCORES_FORMAT
        or data.get("version") != SCORES_VERSION
        or data.get("neme", {}).get("weights_sha256") != neme.get("weights_sha256")
        or data.get("dtw") != conventions
    ):
        return {}
    return data.get("checkpoints", {})


def _check_rollouts(policy, by_id: dict, folder: str) -> list[tuple]:
    """``[(checkpoint, {recording id: rollout file})]`` of ``folder``, every checkpoint with
    rollouts for the same recordings, all among ``by_id``."""
    from neme.io.rollouts import ROLLOUTS_DIR

    expected: set[str] | None = None
    plan = []
    for ck in policy.checkpoints:
        paths = policy.rollout_paths(ck.name, folder)
        if not paths:
            hint = "" if folder == ROLLOUTS_DIR else " (rollout_policy(..., autoregressive=True))"
            raise ScoringError(
                f"policy {policy.name!r} checkpoint {ck.name!r} has no rollouts "
                f"(expected files in {policy.root / folder / ck.name}){hint}"
            )
        unknown = sorted(set(paths) - set(by_id))
        if unknown:
            raise ScoringError(
                f"policy {policy.name!r} checkpoint {ck.name!r} has rollouts for "
                f"recordings that are not being scored: {', '.join(unknown)} "
                f"(scored recordings: {', '.join(sorted(by_id)) or 'none'})"
            )
        if expected is not None and set(paths) != expected:
            diff = sorted(expected ^ set(paths))
            raise ScoringError(
                f"policy {policy.name!r}: checkpoint {ck.name!r} has rollouts for "
                f"other recordings than {policy.checkpoints[0].name!r} "
                f"(differ in: {', '.join(diff)}); every checkpoint needs the same"
            )
        expected = set(paths)
        plan.append((ck, paths))
    return plan


@dataclass
class _Reference:
    """What the study's criteria compare a rollout with, computed once per scoring run."""

    scale: np.ndarray  # action_scale of the reference recordings
    embeddings: np.ndarray  # NeME's embeddings of their scored windows
    labels: np.ndarray


def _reference(predictor, recs: list[Recording], stride: int) -> _Reference:
    from neme.classifier.evaluate import scored_windows
    from neme.evaluation.action_error import action_scale

    windows = [scored_windows(predictor, r, None, stride, embeddings=True) for r in recs]
    return _Reference(
        action_scale([r.action for r in recs]),
        np.concatenate([w.embeddings for w in windows]),
        np.concatenate([w.y_true for w in windows]),
    )


def _study_columns(predictor, meta, rollouts, recs, reference: _Reference) -> dict:
    """``p_intended``, ``nll``, ``ci_mse``, ``fd`` of one checkpoint (as :func:`_rows` takes them)."""
    from neme.evaluation.action_error import ci_sums
    from neme.evaluation.fidelity import class_fd
    from neme.evaluation.soft import soft_scores

    classes = predictor.classes
    y = np.concatenate([w.y_true for w in meta.windows])
    soft = soft_scores(y, np.concatenate([w.probabilities for w in meta.windows]), classes)
    sums, counts = np.zeros(len(classes)), np.zeros(len(classes), np.int64)
    for ro, rec in zip(rollouts, recs):
        a, n = ci_sums(ro.actions, rec.action, rec.frame_labels(), reference.scale, classes)
        sums, counts = sums + a, counts + n
    emb = np.concatenate([w.embeddings for w in meta.windows])
    fd = class_fd(emb, y, reference.embeddings, reference.labels, classes)
    ci = {c: float(sums[i] / counts[i]) if counts[i] else None for i, c in enumerate(classes)}
    return {
        "p_intended": ({c: v["p_intended"] for c, v in soft.items()}, None),
        "nll": ({c: v["nll"] for c, v in soft.items()}, None),
        "ci_mse": (ci, None),
        "fd": (fd, None),
    }


def _predictor(neme):
    from neme.classifier.predict import Predictor

    return neme if isinstance(neme, Predictor) else Predictor.from_checkpoint(neme)


def score_policy(
    policy,
    recordings: Sequence[Recording],
    neme,
    *,
    kinematics=None,
    conventions=None,
    stride: int = 1,
    cache: bool = True,
    progress: bool = True,
    study: bool = True,
    autoregressive: bool | None = None,
    ensemble: Sequence | None = None,
) -> PolicyScores:
    """Score every checkpoint of ``policy`` (a :class:`neme.io.rollouts.Policy`).

    Args:
        policy: the policy folder.
        recordings: the reference recordings (ground truth, teleoperated actions); each
            checkpoint's rollouts must be for recordings among these, and all checkpoints
            for the same ones.
        neme: a NeME checkpoint folder or a loaded :class:`neme.classifier.predict.Predictor`.
        kinematics: a :class:`robot_model.Kinematics` used for every recording, or a
            function of a recording giving its kinematics (default: a
            :class:`neme.workspace.RobotKinematics`: each recording with its own robot's
            description, ``meta.robot``, as :func:`robot_model.robot_for_log` chooses it).
        conventions: :class:`neme.evaluation.dtw.DTWConventions` (the default ones if None).
        stride: frames between scored windows.
        cache: read and write ``<policy>/scores/``.
        study: also the study's ``p_intended``, ``nll``, ``ci_mse`` and ``fd`` columns.
        autoregressive: also ``mA_ar``, ``mF1_ar``, ``dtw_ar`` of the autoregressive
            rollouts (``<policy>/rollouts_ar/``, for the same recordings); default: when the
            policy has that folder.
        ensemble: other NeME checkpoints (folders or predictors): the ``mF1_ens`` column;
            default: the other seeds of ``neme`` beside it (``<name>_s<k>``,
            :func:`neme.evaluation.ensemble.seed_members`), when ``neme`` is a folder.

    Raises:
        ScoringError: a checkpoint without rollouts (or autoregressive rollouts, when asked
            for), rollouts of unknown recordings, or checkpoints with rollouts for different
            recordings.
        EnsembleError: ensemble members that read other windows than ``neme``.
    """
    from tqdm.auto import tqdm

    from neme.evaluation.dtw import DTWConventions, class_dtw, combine
    from neme.io.rollouts import AR_ROLLOUTS_DIR, ROLLOUTS_DIR

    if autoregressive is None:
        autoregressive = (Path(policy.root) / AR_ROLLOUTS_DIR).is_dir()
    if ensemble is None:
        from neme.evaluation.ensemble import seed_members

        ensemble = seed_members(neme) if isinstance(neme, (str, os.PathLike)) else ()
    predictor = _predictor(neme)
    members = [_predictor(m) for m in ensemble]
    if members:
        from neme.evaluation.ensemble import check_members

        check_members(predictor, members)
    conventions = conventions or DTWConventions()
    conv = conventions.to_dict()
    kinematics_of = _kinematics_of(kinematics)
    by_id = {r.meta.id: r for r in recordings}
    if not policy.checkpoints:
        raise ScoringError(f"policy {policy.name!r} ({policy.root}) has no checkpoints")
    plan = _check_rollouts(policy, by_id, ROLLOUTS_DIR)
    expected = set(plan[0][1])
    ar_plan = _check_rollouts(policy, by_id, AR_ROLLOUTS_DIR) if autoregressive else []
    for ck, ar_paths in ar_plan:
        if set(ar_paths) != expected:
            raise ScoringError(
                f"policy {policy.name!r} checkpoint {ck.name!r}: its autoregressive rollouts "
                f"are for {', '.join(sorted(ar_paths))}, its rollouts for "
                f"{', '.join(sorted(expected))}; both need the same recordings"
            )
    ar_of = {ck.name: paths for ck, paths in ar_plan}

    neme_id = dict(predictor.identity)
    cache_path = None
    cached: dict = {}
    if cache:
        sha = (neme_id.get("weights_sha256") or "unknown")[:12]
        cache_path = policy.root / SCORES_DIR / f"{neme_id.get('name', 'neme')}-{sha}.json"
        cached = _read_cache(cache_path, neme_id, conv)
    timing = {"read_s": 0.0, "neme_s": 0.0, "fk_s": 0.0, "dtw_s": 0.0, "study_s": 0.0}
    timing.update({"ar_s": 0.0, "ensemble_s": 0.0, "scored": 0, "cached": 0})
    rows: list[dict] = []
    entries: dict = {}
    kin_keys: dict[str, str] = {}  # recording id -> its kinematics' key
    key_of: dict[int, tuple] = {}  # id(Kinematics) -> (it, its key), hashed once
    reference: _Reference | None = None

    def evaluate(rollouts, recs, embeddings):
        meta = meta_evaluate(predictor, rollouts, recs, stride, embeddings)
        results = [
            class_dtw(ro.to_recording(rec).joints, rec, kinematics_of(rec), conventions)
            for ro, rec in zip(rollouts, recs)
        ]
        return meta, results

    bar = tqdm(plan, desc=f"scoring {policy.name}", unit="ckpt", disable=not progress)
    for ck, paths in bar:
        for rid in paths:
            if rid not in kin_keys:
                kin = kinematics_of(by_id[rid])
                kin_keys[rid] = key_of.setdefault(id(kin), (kin, _kinematics_key(kin)))[1]
        computed = {
            "study": bool(study),
            "autoregressive": {
                rid: _sha256_file(p) for rid, p in sorted(ar_of.get(ck.name, {}).items())
            }
            if autoregressive
            else None,
            "ensemble": [m.identity.get("weights_sha256") for m in members],
        }
        fp = _fingerprint(paths, by_id, conv, stride, kin_keys, computed)
        hit = cached.get(ck.name)
        if hit and hit.get("fingerprint") == fp:
            entries[ck.name] = hit
            timing["cached"] += 1
            continue
        t0 = time.perf_counter()
        ids = sorted(paths)
        rollouts = [policy.load_rollout(ck.name, rid) for rid in ids]
        recs = [by_id[rid] for rid in ids]
        t1 = time.perf_counter()
        meta, results = evaluate(rollouts, recs, study)
        dtw = combine(results)
        t2 = time.perf_counter()
        extra: dict = {}
        if study:
            reference = reference or _reference(predictor, recs, stride)
            extra.update(_study_columns(predictor, meta, rollouts, recs, reference))
        t3 = time.perf_counter()
        if autoregressive:
            ar = [policy.load_rollout(ck.name, rid, AR_ROLLOUTS_DIR) for rid in ids]
            ar_meta, ar_results = evaluate(ar, recs, False)
            ar_dtw = combine(ar_results)
            extra["mA_ar"] = ({c: _pct(v) for c, v in ar_meta.mA.items()}, None)
            extra["mF1_ar"] = (
                {c: _pct(v) for c, v in ar_meta.mF1.items()},
                _pct(ar_meta.report["macro_f1"]),
            )
            extra["dtw_ar"] = (dict(ar_dtw.per_class), None)
        t4 = time.perf_counter()
        if members:
            from neme.evaluation.ensemble import ensemble_report

            driven = [ro.to_recording(rec) for ro, rec in zip(rollouts, recs)]
            report = ensemble_report(members, driven, meta.windows)
            extra["mF1_ens"] = (
                {c: _pct(v) for c, v in report["per_class_f1"].items()},
                _pct(report["macro_f1"]),
            )
        t5 = time.perf_counter()
        fk_s = float(sum(r.fk_seconds for r in results))
        dtw_s = float(sum(r.dtw_seconds for r in results))
        ck_timing = {
            "read_s": t1 - t0,
            "neme_s": t2 - t1 - fk_s - dtw_s,
            "fk_s": fk_s,
            "dtw_s": dtw_s,
            "study_s": t3 - t2,
            "ar_s": t4 - t3,
            "ensemble_s": t5 - t4,
        }
        entries[ck.name] = {
            "fingerprint": fp,
            "rows": _rows(ck, meta, dtw, extra),
            "timing": ck_timing,
            "recordings": ids,
        }
        for k, v in ck_timing.items():
            timing[k] += v
        timing["scored"] += 1
        if cache_path is not None:
            _write_cache(cache_path, policy.name, neme_id, conv, {**cached, **entries})
    for ck, _ in plan:
        rows += entries[ck.name]["rows"]
    columns = ["checkpoint", "epoch", "behaviour", "mA", "mF1", "dtw", "windows", "chunks"]
    df = pd.DataFrame(rows)
    df = df[columns + [c for c in df.columns if c not in columns]]
    return PolicyScores(policy.name, df, neme_id, conv, tuple(sorted(expected)), timing, cache_path)


def _write_cache(path: Path, policy: str, neme: dict, conventions: dict, entries: dict) -> None:
    data = {
        "format": SCORES_FORMAT,
        "version": SCORES_VERSION,
        "policy": policy,
        "neme": neme,
        "dtw": conventions,
        "checkpoints": entries,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path, "w") as f:
        f.write(json.dumps(data, indent=1, allow_nan=False) + "\n")


def score_policies(policies, recordings: Sequence[Recording], neme, **kwargs) -> list[PolicyScores]:
    """:func:`score_policy` for several policies with one NeME, kinematics and conventions."""
    if not policies:
        raise EvaluationError("no policies to score")
    predictor = _predictor(neme)
    kwargs["kinematics"] = _kinematics_of(kwargs.get("kinematics"))
    if kwargs.get("ensemble") is None:
        from neme.evaluation.ensemble import seed_members

        kwargs["ensemble"] = seed_members(neme) if isinstance(neme, (str, os.PathLike)) else ()
    kwargs["ensemble"] = [_predictor(m) for m in kwargs["ensemble"]]
    return [score_policy(p, recordings, predictor, **kwargs) for p in policies]
