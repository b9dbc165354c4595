"""Which offline criterion predicts closed-loop success: agreement with SR, with intervals.

Example:
    >>> import pandas as pd
    >>> from neme.evaluation.study import run_study
    >>> trials = pd.DataFrame({"policy": "p", "checkpoint": [1] * 4 + [2] * 4 + [3] * 4,
    ...     "subject": ["a", "a", "b", "b"] * 3, "trial": [1, 2] * 6, "behaviour": "wave",
    ...     "success": [0, 0, 1, 0,  1, 0, 1, 1,  1, 1, 1, 1]})
    >>> table = pd.DataFrame({"policy": "p", "checkpoint": [1, 2, 3], "mF1": [50.0, 60.0, 70.0]})
    >>> s = run_study(table, trials, n_boot=200)
    >>> row = s.agreement.set_index(["scope", "criterion"]).loc[("p", "mF1")]
    >>> float(row["spearman"]), float(row["regret"]), bool(row["within"])
    (1.0, 0.0, True)

The study judges every criterion of :data:`neme.evaluation.selection.STUDY_CRITERIA` present in
the per-checkpoint table (a missing column is listed in :attr:`Study.missing`, never fatal) in
two *scopes*: within each policy, across its checkpoints (the paper's figure 1), and across the
*zoo*, all policies' checkpoints pooled (when there are at least two policies). For each
(scope, criterion) it reports Pearson, Spearman, Kendall tau-b, MMRV (SR points), regret@1 (SR
points: the best SR of the scope minus the SR of the criterion's pick) and normalised regret@1
(regret over the best minus the worst SR of the scope; 0 when the pick is the best, 1 when it
is the worst, NaN when every SR is equal), each with a percentile bootstrap interval, and
whether the pick lands within the best checkpoint's own interval: its SR is at least the lower
bound of the 95% Wilson interval of the best SR (``within``, yes/no; ``within_share``, the
share of replicates where it does).

**The bootstrap.** A replicate resamples both sources of doubt:

- the trials (success-rate noise): subjects are drawn with replacement once for the whole
  study and, within each, its trials (:func:`neme.evaluation.success.sr_replicates` on all
  policies' trials together, so checkpoints and policies that share their trials, as on the
  bench, share the draws);
- the checkpoints: within a policy, its checkpoints are drawn with replacement (as many as it
  has); across the zoo, each policy's checkpoints are drawn so within that policy, then pooled
  (stratified: every replicate keeps each policy with its number of checkpoints; redrawing the
  policies themselves would leave a two-policy zoo with one policy in half the replicates).

A replicate's criterion values are those of its drawn checkpoints (they are computed offline
and have no noise of their own); its pick, best SR and statistics are recomputed on the draw
(:func:`neme.evaluation.selection.replicate_agreement`, vectorised over replicates). All
criteria of a scope see the same draws. ``resample_checkpoints=False`` keeps the checkpoints
fixed (trial noise only, as :func:`neme.evaluation.selection.agreement_intervals`). A criterion
is judged on the checkpoints it has a value for. The Wilson bound of a replicate's best
checkpoint uses the replicate's SR and the checkpoint's trial count.

**Winners and target.** :attr:`Study.winners` names, per scope and metric, the criterion with the
best point value (ties all named); :attr:`Study.ordering` says whether mF1 beats DTW and the
validation loss on each metric (the paper's ordering); :attr:`Study.target` checks every
criterion against :data:`TARGET` (Spearman >= 0.8, MMRV <= 5 points, regret@1 <= 5 points; MMRV
in SR points, so 0.05 of the SR range is 5 points).
"""

from __future__ import annotations

import html
import json
import math
import os
import warnings
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from neme.errors import NemeError
from neme.evaluation.selection import STUDY_CRITERIA, _oriented, pick, replicate_agreement
from neme.evaluation.success import sr_replicates, success_rates, wilson_interval

__all__ = [
    "METRICS",
    "TARGET",
    "ZOO",
    "Study",
    "StudyError",
    "checkpoint_table",
    "matched_trials",
    "run_study",
    "study_policies",
    "write_study",
]

#: The scope name of all policies' checkpoints pooled.
ZOO = "zoo"

#: Every metric of the study and which direction is better.
METRICS: Mapping[str, str] = {
    "pearson": "higher",
    "spearman": "higher",
    "kendall": "higher",
    "mmrv": "lower",
    "regret": "lower",
    "nregret": "lower",
    "within_share": "higher",
}

#: The statistics with an interval (``<stat>_lo``, ``<stat>_hi``).
INTERVAL_METRICS: tuple[str, ...] = tuple(m for m in METRICS if m != "within_share")

#: What a criterion must reach across the zoo: metric -> (comparison, threshold).
TARGET: Mapping[str, tuple[str, float]] = {
    "spearman": (">=", 0.8),
    "mmrv": ("<=", 5.0),
    "regret": ("<=", 5.0),
}

LABELS = {
    "pearson": "Pearson",
    "spearman": "Spearman",
    "kendall": "Kendall",
    "mmrv": "MMRV",
    "regret": "regret@1",
    "nregret": "normalised regret@1",
    "within_share": "pick within best's interval",
}

_SEP = "\x1f"


class StudyError(NemeError, ValueError):
    """A study that cannot be made: no policy with trials and scores, or no criterion."""


@dataclass
class Study:
    """The result of :func:`run_study`.

    Attributes:
        table: one row per (policy, checkpoint) with trials: ``policy``, ``checkpoint``, the
            criteria present, ``sr`` (percent), ``wilson_lo``/``wilson_hi``, ``trials``.
        agreement: one row per (scope, criterion): ``scope`` (a policy or :data:`ZOO`),
            ``kind`` (``policy``/``zoo``), ``criterion``, ``direction``, ``n_checkpoints``,
            ``pick_policy``, ``pick``, ``sr_at_pick``, ``best_policy``, ``best``, ``best_sr``,
            ``best_wilson_lo``, every metric of :data:`INTERVAL_METRICS` with ``_lo``/``_hi``,
            ``within`` (bool) and ``within_share`` (0-1).
        winners: per (scope, metric): ``better``, ``winner`` (criteria, comma-separated), ``value``.
        ordering: per (scope, metric): mF1, dtw and val_loss, and ``holds`` (mF1 better than both).
        target: per (scope, criterion): the :data:`TARGET` metrics and ``meets``.
        present, missing: the criteria with a column (in any policy) and those without.
        meta: how the study was made (``n_boot``, ``seed``, ``confidence``,
            ``resample_checkpoints``, ``paired``, ``scopes``).
    """

    table: pd.DataFrame
    agreement: pd.DataFrame
    winners: pd.DataFrame
    ordering: pd.DataFrame
    target: pd.DataFrame
    present: tuple[str, ...]
    missing: tuple[str, ...]
    meta: dict = field(default_factory=dict)

    def scope(self, name: str) -> pd.DataFrame:
        """The agreement rows of one scope, indexed by criterion."""
        return self.agreement[self.agreement["scope"] == name].set_index("criterion")


# ----------------------------------------------------------------------------- tables


def matched_trials(scores, trials: pd.DataFrame | None) -> pd.DataFrame:
    """The trials of the scored policies with each checkpoint named as the scores name it.

    A trial log names a checkpoint by its name (``epoch_08``) or its epoch number (``8``);
    trials of checkpoints or policies without scores are dropped.
    """
    if trials is None or trials.empty:
        return pd.DataFrame(columns=["policy", "checkpoint", "subject", "trial", "behaviour"])
    frames = []
    for s in scores:
        per = s.per_checkpoint()
        names = {str(c): c for c in per["checkpoint"]}
        for c, e in zip(per["checkpoint"], per["epoch"]):
            if e is not None and not (isinstance(e, float) and math.isnan(e)):
                names.setdefault(str(int(e)), c)
        mine = trials[trials["policy"] == s.policy]
        label = mine["checkpoint"].astype(str).map(names)
        frames.append(mine[label.notna()].assign(checkpoint=label[label.notna()]))
    return pd.concat(frames, ignore_index=True) if frames else trials.iloc[:0]


def checkpoint_table(
    scores, trials: pd.DataFrame | None, criteria: Mapping[str, str] = STUDY_CRITERIA
) -> pd.DataFrame:
    """One row per scored (policy, checkpoint) with trials: the criteria present (table-2
    averages), SR (percent, macro over behaviours), its Wilson interval, trials, ``source``.

    ``trials`` as :meth:`neme.workspace.Workspace.trials` (matched by :func:`matched_trials`).
    """
    trials = matched_trials(scores, trials)
    rows = []
    if not trials.empty:
        rates = success_rates(trials.drop(columns="source", errors="ignore"), n_boot=1)
        rates = rates[rates["behaviour"] == "overall"].set_index(["policy", "checkpoint"])
    for s in scores:
        per = s.per_checkpoint()
        keep = ["checkpoint", "epoch"] + [c for c in criteria if c in per.columns]
        for r in per[keep].to_dict("records"):
            key = (s.policy, r["checkpoint"])
            if trials.empty or key not in rates.index:
                continue
            rate = rates.loc[key]
            source = (
                trials.loc[trials["policy"] == s.policy, "source"] if "source" in trials else []
            )
            rows.append(
                {
                    "policy": s.policy,
                    **r,
                    "sr": float(rate["sr"]),
                    "wilson_lo": float(rate["wilson_lo"]),
                    "wilson_hi": float(rate["wilson_hi"]),
                    "sr_std": float(rate["subject_std"]),
                    "trials": int(rate["trials"]),
                    "source": str(source.iloc[0]) if len(source) else "",
                }
            )
    table = pd.DataFrame(rows)
    for c in criteria:
        if c in table.columns:
            table[c] = pd.to_numeric(table[c], errors="coerce").astype(np.float64)
    return table


# ----------------------------------------------------------------------------- the study


def _draws(groups: np.ndarray, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """(n_boot, m) checkpoint indices drawn with replacement within each group."""
    idx = np.empty((n_boot, len(groups)), dtype=np.int64)
    for g in pd.unique(groups):
        pos = np.flatnonzero(groups == g)
        idx[:, pos] = pos[rng.integers(0, len(pos), size=(n_boot, len(pos)))]
    return idx


def _wilson_lo(sr: np.ndarray, n: np.ndarray, confidence: float) -> np.ndarray:
    """Lower bound (percent) of the Wilson interval of an SR (percent) over ``n`` trials."""
    lo, _ = wilson_interval(np.clip(sr, 0, 100) / 100.0 * n, n, confidence)
    return 100.0 * np.asarray(lo)


def _within(sr: np.ndarray, n: np.ndarray, chosen: np.ndarray, confidence: float) -> np.ndarray:
    """Per row of ``sr`` (R, m): whether the SR at ``chosen`` is within the best's interval."""
    rows = np.arange(len(sr))
    best = np.nanargmax(sr, axis=1)
    lo = _wilson_lo(sr[rows, best], n[rows, best], confidence)
    return sr[rows, chosen] >= lo - 1e-9


def _scope_rows(
    name: str,
    kind: str,
    sub: pd.DataFrame,
    point: np.ndarray,
    reps: np.ndarray,
    criteria: Mapping[str, str],
    *,
    seed: int,
    confidence: float,
    resample: bool,
) -> list[dict]:
    alpha = 100.0 * (1.0 - confidence) / 2.0
    n_trials = sub["trials"].to_numpy(np.float64)
    groups = pd.factorize(sub["policy"])[0]
    out = []
    for criterion, direction in criteria.items():
        if criterion not in sub.columns:
            continue
        values = sub[criterion].to_numpy(np.float64)
        ok = ~np.isnan(values)
        if ok.sum() < 2:
            continue
        v, s0, r, n, g = values[ok], point[ok], reps[:, ok], n_trials[ok], groups[ok]
        labels = sub[["policy", "checkpoint"]].to_numpy()[ok]
        here = replicate_agreement(v, s0[None, :], direction)
        chosen, best = pick(v, direction), int(np.nanargmax(s0))
        row: dict[str, Any] = {
            "scope": name,
            "kind": kind,
            "criterion": criterion,
            "direction": direction,
            "n_checkpoints": int(ok.sum()),
            "n_policies": len(pd.unique(g)),
            "pick_policy": labels[chosen][0],
            "pick": labels[chosen][1],
            "sr_at_pick": float(s0[chosen]),
            "best_policy": labels[best][0],
            "best": labels[best][1],
            "best_sr": float(s0[best]),
            "best_wilson_lo": float(_wilson_lo(s0[best], n[best], confidence)),
        }
        if resample:
            # one stream per (scope, checkpoints judged): every criterion sees the same draws
            stream = [int(seed), 1, zlib.crc32(name.encode()), zlib.crc32(ok.tobytes())]
            idx = _draws(g, len(r), np.random.default_rng(stream))
            vb, sb, nb = v[idx], np.take_along_axis(r, idx, axis=1), n[idx]
        else:
            vb, sb, nb = np.broadcast_to(v, r.shape), r, np.broadcast_to(n, r.shape)
        boot = replicate_agreement(vb if resample else v, sb, direction)
        picks = np.argmax(_oriented(vb.ravel(), direction).reshape(vb.shape), axis=1)
        within = _within(sb, nb, picks, confidence)
        for stat in INTERVAL_METRICS:
            row[stat] = float(here[stat][0])
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                lo, hi = np.nanpercentile(boot[stat], [alpha, 100.0 - alpha])
            row[f"{stat}_lo"], row[f"{stat}_hi"] = float(lo), float(hi)
        row["within"] = bool(s0[chosen] >= row["best_wilson_lo"] - 1e-9)
        row["within_share"] = float(within.mean())
        out.append(row)
    return out


def _winners(agreement: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for scope, df in agreement.groupby("scope", sort=False):
        for metric, better in METRICS.items():
            values = df[metric].astype(float)
            if values.isna().all():
                continue
            top = values.max() if better == "higher" else values.min()
            names = df.loc[np.isclose(values, top, rtol=0, atol=1e-12), "criterion"]
            rows.append(
                {
                    "scope": scope,
                    "metric": metric,
                    "better": better,
                    "winner": ", ".join(names),
                    "value": float(top),
                }
            )
    return pd.DataFrame(rows, columns=["scope", "metric", "better", "winner", "value"])


def _ordering(agreement: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for scope, df in agreement.groupby("scope", sort=False):
        df = df.set_index("criterion")
        for metric, better in METRICS.items():
            got = {c: float(df.loc[c, metric]) if c in df.index else math.nan for c in
                   ("mF1", "dtw", "val_loss")}  # fmt: skip
            others = [got[c] for c in ("dtw", "val_loss") if not math.isnan(got[c])]
            if math.isnan(got["mF1"]) or not others:
                holds = None
            elif better == "higher":
                holds = all(got["mF1"] > o for o in others)
            else:
                holds = all(got["mF1"] < o for o in others)
            rows.append({"scope": scope, "metric": metric, **got, "holds": holds})
    return pd.DataFrame(rows, columns=["scope", "metric", "mF1", "dtw", "val_loss", "holds"])


def _target(agreement: pd.DataFrame) -> pd.DataFrame:
    frame = agreement[["scope", "criterion", *TARGET]].copy()
    meets = np.ones(len(frame), dtype=bool)
    for metric, (op, threshold) in TARGET.items():
        v = frame[metric].to_numpy(float)
        meets &= (v >= threshold) if op == ">=" else (v <= threshold)
    frame["meets"] = meets
    return frame.reset_index(drop=True)


def run_study(
    table: pd.DataFrame,
    trials: pd.DataFrame,
    *,
    criteria: Mapping[str, str] = STUDY_CRITERIA,
    n_boot: int = 2000,
    seed: int = 0,
    confidence: float = 0.95,
    resample_checkpoints: bool = True,
) -> Study:
    """Every criterion's agreement with SR within each policy and across the zoo (module doc).

    ``table``: one row per (policy, checkpoint) with the criteria (as :func:`checkpoint_table`;
    ``sr`` and ``trials`` are recomputed from ``trials``); ``trials``: the trial log rows of
    those checkpoints (:func:`neme.evaluation.success.read_trials`' columns; a checkpoint is
    matched by its name as text). Checkpoints without trials are left out.

    Raises:
        StudyError: no checkpoint with trials, or no criterion with a value.
    """
    key = lambda p, c: f"{p}{_SEP}{c}"
    trials = trials.drop(columns="source", errors="ignore")
    keys = {key(p, c) for p, c in zip(trials["policy"], trials["checkpoint"].astype(str))}
    table = table[
        [key(p, c) in keys for p, c in zip(table["policy"], table["checkpoint"].astype(str))]
    ].reset_index(drop=True)
    if table.empty:
        raise StudyError("no scored checkpoint has trials: nothing to compare the criteria with")
    present = tuple(c for c in criteria if c in table.columns and table[c].notna().any())
    missing = tuple(c for c in criteria if c not in present)
    if not present:
        raise StudyError(
            f"none of the criteria {', '.join(criteria)} has a value "
            f"(columns: {', '.join(map(str, table.columns))})"
        )
    wanted = {key(p, c) for p, c in zip(table["policy"], table["checkpoint"].astype(str))}
    joint = trials.assign(
        checkpoint=[key(p, c) for p, c in zip(trials["policy"], trials["checkpoint"].astype(str))],
        policy=ZOO,
    )
    joint = joint[joint["checkpoint"].isin(wanted)]
    reps = sr_replicates(joint, n_boot=n_boot, seed=seed)
    column = {c: i for i, c in enumerate(reps.checkpoints)}
    cols = [column[key(p, c)] for p, c in zip(table["policy"], table["checkpoint"].astype(str))]
    counts = joint.groupby("checkpoint").size()
    table = table.assign(
        sr=reps.sr[cols], trials=[int(counts[key(p, c)]) for p, c in
                                  zip(table["policy"], table["checkpoint"].astype(str))],
    )  # fmt: skip
    if "wilson_lo" not in table.columns or "wilson_hi" not in table.columns:
        n = table["trials"].to_numpy(np.float64)
        lo, hi = wilson_interval(table["sr"].to_numpy() / 100.0 * n, n, confidence)
        table = table.assign(wilson_lo=100.0 * lo, wilson_hi=100.0 * hi)
    point, boot = reps.sr[cols], reps.replicates[:, cols]
    chosen = {c: criteria[c] for c in present}
    options = dict(seed=seed, confidence=confidence, resample=resample_checkpoints)
    rows, scopes = [], []
    policies = list(dict.fromkeys(table["policy"]))
    for policy in policies:
        at = np.flatnonzero(table["policy"].to_numpy() == policy)
        if len(at) < 2:
            continue
        sub = table.iloc[at]
        rows += _scope_rows(policy, "policy", sub, point[at], boot[:, at], chosen, **options)
        scopes.append(policy)
    if len(policies) > 1:
        rows += _scope_rows(ZOO, "zoo", table, point, boot, chosen, **options)
        scopes.append(ZOO)
    if not rows:
        raise StudyError("no policy has two checkpoints with trials and a criterion value")
    agreement = pd.DataFrame(rows)
    meta = {
        "n_boot": int(n_boot),
        "seed": int(seed),
        "confidence": float(confidence),
        "resample_checkpoints": bool(resample_checkpoints),
        "paired": bool(reps.paired),
        "scopes": scopes,
    }
    return Study(
        table,
        agreement,
        _winners(agreement),
        _ordering(agreement),
        _target(agreement),
        present,
        missing,
        meta,
    )


def study_policies(
    scores, trials: pd.DataFrame | None, *, criteria: Mapping[str, str] = STUDY_CRITERIA, **kw
) -> Study:
    """:func:`run_study` of scored policies (:class:`neme.evaluation.scoring.PolicyScores`) and
    their trials (:meth:`neme.workspace.Workspace.trials`, bench or robot, with ``source``).

    ``meta`` also holds ``policies`` (those with trials), ``without_trials``, ``checkpoints``
    and ``trials`` per policy and checkpoint, and ``sources``.

    Raises:
        StudyError: no policy with trials, as :func:`run_study`.
    """
    matched = matched_trials(scores, trials)
    if matched.empty:
        raise StudyError(
            "no trial of a scored checkpoint: bench the policies (`neme bench`) or add their "
            "trials.csv (see data/README.md)"
        )
    table = checkpoint_table(scores, trials, criteria)
    study = run_study(table, matched, criteria=criteria, **kw)
    t = study.table
    study.meta.update(
        policies=list(dict.fromkeys(t["policy"])),
        without_trials=[s.policy for s in scores if s.policy not in set(t["policy"])],
        checkpoints={p: list(map(str, df["checkpoint"])) for p, df in t.groupby("policy")},
        trials={
            p: dict(zip(map(str, df["checkpoint"]), map(int, df["trials"])))
            for p, df in t.groupby("policy")
        },
        sources={p: str(df["source"].iloc[0]) for p, df in t.groupby("policy")}
        if "source" in t
        else {},
        missing_by_policy={
            s.policy: [c for c in criteria if c not in s.per_checkpoint().columns] for s in scores
        },
    )
    return study


# ----------------------------------------------------------------------------- files


def _fmt(v, digits: int) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


_DIGITS = {"pearson": 2, "spearman": 2, "kendall": 2, "mmrv": 1, "regret": 1, "nregret": 2}


def display_table(agreement: pd.DataFrame) -> pd.DataFrame:
    """The agreement rows as text: ``value [lo, hi]`` per metric, the pick and the within test.

    Example:
        >>> # display_table(study.scope("xbg").reset_index())
    """
    rows = []
    for r in agreement.to_dict("records"):
        pick_name = str(r["pick"]) if r["kind"] == "policy" else f"{r['pick_policy']} {r['pick']}"
        row = {
            "scope": r["scope"],
            "criterion": r["criterion"],
            "pick": pick_name,
            "SR at pick": _fmt(r["sr_at_pick"], 1),
        }
        for m, d in _DIGITS.items():
            row[LABELS[m]] = f"{_fmt(r[m], d)} [{_fmt(r[m + '_lo'], d)}, {_fmt(r[m + '_hi'], d)}]"
        row["within best's interval"] = (
            f"{'yes' if r['within'] else 'no'} ({100 * r['within_share']:.0f}%)"
        )
        rows.append(row)
    return pd.DataFrame(rows)


def _markdown(frame: pd.DataFrame) -> str:
    if frame.empty:
        return "(none)"
    cols = list(frame.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.to_numpy()]
    return "\n".join(lines)


def _html(frame: pd.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in frame.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in row) + "</tr>"
        for row in frame.to_numpy()
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _explained(study: Study) -> str:
    m = study.meta
    how = (
        "trials (subjects, then their trials) and checkpoints (within each policy; across "
        "the zoo, within each policy, then pooled)"
        if m.get("resample_checkpoints", True)
        else "trials (subjects, then their trials); the checkpoints are fixed"
    )
    return (
        f"Intervals: {100 * m.get('confidence', 0.95):.0f}% percentile intervals of "
        f"{m.get('n_boot')} bootstrap replicates (seed {m.get('seed')}) that resample {how}. "
        "regret@1 and MMRV in SR points; normalised regret@1 over the scope's SR range; "
        "'within best's interval': the pick's SR is at least the lower bound of the 95% Wilson "
        "interval of the best checkpoint's SR (point estimate, and share of replicates)."
    )


def _sections(study: Study) -> list[tuple[str, pd.DataFrame]]:
    shown = display_table(study.agreement)
    out = []
    for scope in study.meta.get("scopes", []):
        title = (
            "Across the zoo (all policies' checkpoints pooled)"
            if scope == ZOO
            else f"Within {scope} (across its checkpoints)"
        )
        out.append((title, shown[shown["scope"] == scope].drop(columns="scope")))
    winners = study.winners.assign(metric=study.winners["metric"].map(LABELS))
    out.append(("Winners (best point value per scope and metric)", winners.round(3)))
    order = study.ordering.assign(metric=study.ordering["metric"].map(LABELS))
    out.append(("The paper's ordering: mF1 ahead of DTW and validation loss", order.round(3)))
    target = study.target[study.target["scope"] == (ZOO if ZOO in study.meta["scopes"] else
                                                     study.target["scope"].iloc[0])]  # fmt: skip
    out.append(
        (
            "Target: Spearman >= 0.8, MMRV <= 5 points (0.05 of the SR range), "
            "regret@1 <= 5 points",
            target.round(3),
        )
    )
    return out


def agreement_markdown(study: Study) -> str:
    """The agreement tables, winners, the paper's ordering and the target check, in Markdown."""
    doc = ["# Which offline criterion predicts the success rate", "", _explained(study), ""]
    if study.missing:
        doc += [f"Criteria without a column (not judged): {', '.join(study.missing)}.", ""]
    for title, frame in _sections(study):
        doc += [f"## {title}", "", _markdown(frame), ""]
    return "\n".join(doc)


def agreement_html(study: Study, *, fragment: bool = False) -> str:
    """:func:`agreement_markdown` as HTML: a page, or a fragment styled on its own
    (``class="neme-study"``) to embed."""
    parts = [f"<p>{html.escape(_explained(study))}</p>"]
    if study.missing:
        parts.append(
            f"<p>Criteria without a column (not judged): {html.escape(', '.join(study.missing))}.</p>"
        )
    for title, frame in _sections(study):
        parts.append(f"<h3>{html.escape(title)}</h3>{_html(frame)}")
    style = (
        ".neme-study table{border-collapse:collapse;font-family:sans-serif;font-size:0.9em}"
        ".neme-study td,.neme-study th{border:1px solid #ccc;padding:2px 6px;text-align:right}"
    )
    body = f'<div class="neme-study"><style>{style}</style>{"".join(parts)}</div>'
    if fragment:
        return body
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>Agreement with the success "
        f"rate</title></head><body><h2>Which offline criterion predicts the success rate</h2>"
        f"{body}</body></html>"
    )


def _write(path: Path, text: str) -> Path:
    from neme.io.atomic import atomic_file

    with atomic_file(path, "w") as f:
        f.write(text)
    return path


def write_study(
    out_dir: str | os.PathLike, study: Study, *, figures: bool = True, extra: dict | None = None
) -> dict[str, Path]:
    """Write ``agreement.md``, ``agreement.csv``, ``agreement.html``, ``scatter_<criterion>.html``
    (each criterion against SR), ``figure1_<policy>.html`` (every criterion over the checkpoints,
    the SR with its Wilson band), ``intervals_<metric>.html`` (each metric with its interval,
    every scope) and ``study.json`` (what was used: :attr:`Study.meta`, the criteria present and
    missing, ``extra``); returns the files by name."""
    from neme.evaluation.figures import interval_figure, study_figure1, study_scatter

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "agreement.md": _write(out / "agreement.md", agreement_markdown(study)),
        "agreement.csv": _write(
            out / "agreement.csv", study.agreement.to_csv(index=False, lineterminator="\n")
        ),
        "agreement.html": _write(out / "agreement.html", agreement_html(study)),
    }
    if figures:
        html_of = lambda fig: fig.to_html(include_plotlyjs=True, full_html=True)
        for c in study.present:
            files[f"scatter_{c}.html"] = _write(
                out / f"scatter_{c}.html", html_of(study_scatter(study, c))
            )
        for p in study.meta.get("scopes", []):
            if p != ZOO:
                files[f"figure1_{p}.html"] = _write(
                    out / f"figure1_{p}.html", html_of(study_figure1(study, p))
                )
        for m in METRICS:
            files[f"intervals_{m}.html"] = _write(
                out / f"intervals_{m}.html", html_of(interval_figure(study, m))
            )
    meta = {
        **study.meta,
        "criteria_present": list(study.present),
        "criteria_missing": list(study.missing),
        "target": {m: list(t) for m, t in TARGET.items()},
        **(extra or {}),
    }
    files["study.json"] = _write(out / "study.json", json.dumps(meta, indent=2, default=str) + "\n")
    return files


def summary_lines(study: Study) -> list[str]:
    """What ``neme study`` prints: the winners per scope and metric, then the target check."""
    lines = ["winners (best point value):"]
    for r in study.winners.to_dict("records"):
        lines.append(
            f"  {r['scope']:<10} {LABELS[r['metric']]:<28} {r['winner']} ({r['value']:.3g})"
        )
    scope = ZOO if ZOO in study.meta["scopes"] else study.meta["scopes"][0]
    target = study.target[study.target["scope"] == scope]
    met = list(target.loc[target["meets"], "criterion"])
    lines.append(
        f"target on {scope} (Spearman >= 0.8, MMRV <= 5 points, regret@1 <= 5 points): "
        + (f"met by {', '.join(met)}" if met else "met by no criterion")
    )
    order = study.ordering[study.ordering["scope"] == scope]
    known = [(m, bool(h)) for m, h in zip(order["metric"], order["holds"]) if not pd.isna(h)]
    held = [LABELS[m] for m, h in known if h]
    failed = [LABELS[m] for m, h in known if not h]
    lines.append(
        f"paper's ordering (mF1 ahead of DTW and validation loss) on {scope}: holds on "
        f"{', '.join(held) or 'no metric'}; fails on {', '.join(failed) or 'no metric'}"
    )
    return lines
