"""The policy-evaluation half of NeME (paper sections 3 and 4): baseline policies, scoring
of checkpoints (meta-accuracy, meta-F1, per-class DTW), success rates, selection and agreement,
reports and figures.

Example:
    >>> from neme.evaluation import wilson_interval
    >>> lo, hi = wilson_interval(27, 30)
    >>> round(float(lo), 3), round(float(hi), 3)
    (0.744, 0.965)
    >>> # scores = score_policies(policies, recordings, predictor)   # table 2 and figure 1 from them

Modules, one concept each: :mod:`~neme.evaluation.policies` (XBG-like behaviour cloning),
:mod:`~neme.evaluation.scoring` (every checkpoint of a policy, cached),
:mod:`~neme.evaluation.dtw` (per-class DTW on the 21 keypoints),
:mod:`~neme.evaluation.success` (trial logs, Wilson and subject-bootstrap intervals),
:mod:`~neme.evaluation.selection` (picks, regret@1, Spearman, Kendall, Pearson, MMRV),
:mod:`~neme.evaluation.report` (table 2, figure 1) and :mod:`~neme.evaluation.figures` (the
app's figures). The names below load their module on first use.
"""

from __future__ import annotations

_LAZY = {
    "PolicyConfig": "policies",
    "ObservationSpec": "policies",
    "build_baselines": "policies",
    "train_policy": "policies",
    "rollout_policy": "policies",
    "PolicyScores": "scoring",
    "ScoringError": "scoring",
    "score_policy": "scoring",
    "score_policies": "scoring",
    "DTWConventions": "dtw",
    "DTWError": "dtw",
    "alignment": "dtw",
    "class_dtw": "dtw",
    "keypoint_dtw": "dtw",
    "TrialLogError": "success",
    "read_trials": "success",
    "success_rates": "success",
    "subject_bootstrap": "success",
    "wilson_interval": "success",
    "CRITERIA": "selection",
    "Selection": "selection",
    "SelectionError": "selection",
    "agreement": "selection",
    "rank_policies": "selection",
    "select": "selection",
    "ReportError": "report",
    "figure1": "report",
    "table2": "report",
    "write_report": "report",
    "FigureError": "figures",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"neme.evaluation.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'neme.evaluation' has no attribute {name!r}")
