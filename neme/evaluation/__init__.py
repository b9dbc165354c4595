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
:mod:`~neme.evaluation.study` (which criterion predicts SR, within policies and across the zoo),
:mod:`~neme.evaluation.zoo` (a zoo of policies trained, scored and benched in one call),
:mod:`~neme.evaluation.report` (table 2, figure 1) and :mod:`~neme.evaluation.figures` (the
app's figures). The names below load their module on first use.
"""

from __future__ import annotations

from neme._lazy import lazy_exports

_LAZY = {
    "PolicyConfig": "neme.evaluation.policies",
    "ObservationSpec": "neme.evaluation.policies",
    "build_baselines": "neme.evaluation.policies",
    "train_policy": "neme.evaluation.policies",
    "rollout_policy": "neme.evaluation.policies",
    "PolicyScores": "neme.evaluation.scoring",
    "ScoringError": "neme.evaluation.scoring",
    "score_policy": "neme.evaluation.scoring",
    "score_policies": "neme.evaluation.scoring",
    "DTWConventions": "neme.evaluation.dtw",
    "DTWError": "neme.evaluation.dtw",
    "alignment": "neme.evaluation.dtw",
    "class_dtw": "neme.evaluation.dtw",
    "keypoint_dtw": "neme.evaluation.dtw",
    "TrialLogError": "neme.evaluation.success",
    "read_trials": "neme.evaluation.success",
    "success_rates": "neme.evaluation.success",
    "subject_bootstrap": "neme.evaluation.success",
    "wilson_interval": "neme.evaluation.success",
    "CRITERIA": "neme.evaluation.selection",
    "Selection": "neme.evaluation.selection",
    "SelectionError": "neme.evaluation.selection",
    "agreement": "neme.evaluation.selection",
    "rank_policies": "neme.evaluation.selection",
    "select": "neme.evaluation.selection",
    "ReportError": "neme.evaluation.report",
    "figure1": "neme.evaluation.report",
    "table2": "neme.evaluation.report",
    "write_report": "neme.evaluation.report",
    "FigureError": "neme.evaluation.figures",
    "Study": "neme.evaluation.study",
    "StudyError": "neme.evaluation.study",
    "run_study": "neme.evaluation.study",
    "study_policies": "neme.evaluation.study",
    "write_study": "neme.evaluation.study",
    "ZooConfig": "neme.evaluation.zoo",
    "ZooMember": "neme.evaluation.zoo",
    "build_zoo": "neme.evaluation.zoo",
    "default_zoo": "neme.evaluation.zoo",
}

__all__ = sorted(_LAZY)
__getattr__ = lazy_exports("neme.evaluation", _LAZY)
