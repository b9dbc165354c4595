"""Checkpoint selection by offline criteria, and how well each criterion agrees with real SR.

Example:
    >>> import pandas as pd
    >>> from neme.evaluation.selection import select
    >>> table = pd.DataFrame({"checkpoint": [1, 2, 3], "val_loss": [0.8, 0.9, 1.0],
    ...                       "mF1": [60.0, 71.0, 65.0], "sr": [30.0, 70.0, 75.0]})
    >>> s = select(table)
    >>> s["mF1"].checkpoint, s["mF1"].regret, s["val_loss"].checkpoint
    (2, 5.0, 1)

A *criterion* is a column scored on every checkpoint offline (validation loss, DTW, NeME's
meta-accuracy mA and meta-F1 mF1) with a direction: ``"lower"`` or ``"higher"`` is better
(:data:`CRITERIA`; pass your own mapping to add one, e.g. ``{**CRITERIA, "mA_wave": "higher"}``).
Each criterion *picks* the checkpoint with its best value; the success rate (SR, percent)
measured on the robot says how good that pick was:

- regret@1: best SR over the checkpoints minus the SR of the criterion's pick (points), and
  normalised regret@1: the same over the SR's range (best minus worst SR; 0 when the pick is
  the best, 1 when it is the worst; NaN when every SR is equal);
- Spearman rho, Kendall tau-b and Pearson r between the criterion oriented so that higher is
  better and SR, with their p-values (:mod:`scipy.stats`);
- MMRV, the Mean Maximum Rank Violation of SIMPLER (:func:`mmrv`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from neme.errors import NemeError

__all__ = [
    "CRITERIA",
    "CriterionResult",
    "Selection",
    "SelectionError",
    "INTERVAL_STATS",
    "STUDY_CRITERIA",
    "agreement",
    "agreement_intervals",
    "mmrv",
    "pick",
    "rank_policies",
    "regret_at_1",
    "replicate_agreement",
    "select",
]

CRITERIA: Mapping[str, str] = MappingProxyType(
    {"val_loss": "lower", "dtw": "lower", "mA": "higher", "mF1": "higher"}
)
"""The paper's selection criteria: column name -> which direction is better."""

#: Every criterion of the evaluator study: the paper's four, then those the study adds (each a
#: column of the per-checkpoint table, computed offline; ``neme.evaluation.scoring``):
#: ``p_intended`` NeME's mean probability of the intended behaviour over the chunks (%),
#: ``nll`` its negative log-likelihood, ``mA_ar`` / ``mF1_ar`` / ``dtw_ar`` the paper's measures
#: on autoregressive offline rollouts (the policy's own joints and currents fed back),
#: ``ci_mse`` the action error from each cue to the end of its response, ``fd`` the Fréchet
#: distance between NeME's embeddings of rollouts and of the teleoperated data (mean over
#: classes), ``mF1_ens`` mF1 of an ensemble of NeME seeds.
STUDY_CRITERIA: Mapping[str, str] = MappingProxyType(
    {
        **CRITERIA,
        "p_intended": "higher",
        "nll": "lower",
        "mA_ar": "higher",
        "mF1_ar": "higher",
        "dtw_ar": "lower",
        "ci_mse": "lower",
        "fd": "lower",
        "mF1_ens": "higher",
    }
)

DIRECTIONS = ("lower", "higher")


class UnknownCriterionError(NemeError, KeyError):
    """A criterion this selection does not have (the message lists the ones it has)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class SelectionError(NemeError, ValueError):
    """Inputs a selection cannot be made from: bad direction, lengths, columns or values."""


def _vector(values, name: str) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise SelectionError(f"{name} must be numeric: {exc}") from None
    if array.ndim != 1:
        raise SelectionError(f"{name} must be one-dimensional, got shape {array.shape}")
    return array


def _oriented(values, direction: str) -> np.ndarray:
    """The criterion with higher = better."""
    if direction not in DIRECTIONS:
        raise SelectionError(f"direction must be 'lower' or 'higher', got {direction!r}")
    array = _vector(values, "values")
    return array if direction == "higher" else -array


def _pair(values, sr, direction: str) -> tuple[np.ndarray, np.ndarray]:
    p = _oriented(values, direction)
    s = _vector(sr, "sr")
    if p.shape != s.shape:
        raise SelectionError(f"values and sr differ in length ({len(p)} and {len(s)})")
    return p, s


def pick(values, direction: str) -> int:
    """Index of the best value (``direction`` "lower" or "higher"); NaN ignored, ties -> earliest.

    Example:
        >>> pick([0.9, 0.8, float("nan"), 0.8], "lower")
        1

    Raises:
        SelectionError: for an unknown direction, or no non-NaN value.
    """
    p = _oriented(values, direction)
    if p.size == 0:
        raise SelectionError("pick needs at least one value, got none")
    if np.all(np.isnan(p)):
        raise SelectionError(f"pick needs a non-NaN value; all {p.size} values are NaN")
    return int(np.nanargmax(p))


def regret_at_1(values, sr, direction: str) -> float:
    """Best SR minus the SR of the checkpoint the criterion picks (points).

    Example:
        >>> round(regret_at_1([0.877, 0.936, 0.984], [33.33, 55.83, 75.0], "lower"), 2)
        41.67

    The pick is :func:`pick` over all checkpoints with a value; the best SR is over the
    checkpoints whose SR is known. NaN when the SR of the pick is unknown.

    Raises:
        SelectionError: as :func:`pick`, or for lengths that differ.
    """
    _, s = _pair(values, sr, direction)
    chosen = pick(values, direction)
    if np.isnan(s[chosen]):
        return math.nan
    return float(np.nanmax(s) - s[chosen])


def mmrv(values, sr, direction: str) -> float:
    """SIMPLER's Mean Maximum Rank Violation of a criterion against SR (points of SR).

    Example:
        >>> mmrv([1, 2, 3], [10.0, 30.0, 20.0], "higher")   # 2 and 3 swapped, gap 10, N = 3
        6.666666666666667

    With ``p`` the criterion oriented so that higher is better and ``s`` the SR::

        MMRV = (1/N) sum_i max_j |s_i - s_j| * 1[(p_i > p_j) != (s_i > s_j)]

    the mean over checkpoints of the largest SR gap to a checkpoint the criterion orders the
    other way (SIMPLER's implementation; without ties, the same as with ``<``). 0 when the
    criterion orders the checkpoints as SR does. A tie in ``p`` where SR differs counts as a
    violation, charged to the checkpoint with the higher SR. Checkpoints missing either value
    are dropped; NaN when none remains.

    Raises:
        SelectionError: for an unknown direction or lengths that differ.
    """
    p, s = _pair(values, sr, direction)
    keep = ~(np.isnan(p) | np.isnan(s))
    p, s = p[keep], s[keep]
    if p.size == 0:
        return math.nan
    violated = (p[:, None] > p[None, :]) != (s[:, None] > s[None, :])
    gaps = np.abs(s[:, None] - s[None, :]) * violated
    return float(gaps.max(axis=1).mean())


def _correlation(test, x: np.ndarray, y: np.ndarray, **kwargs) -> tuple[float, float]:
    if x.size < 2 or np.all(x == x[0]) or np.all(y == y[0]):
        return math.nan, math.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = test(x, y, **kwargs)
    return float(result.statistic), float(result.pvalue)


def agreement(values, sr, direction: str) -> dict[str, Any]:
    """How a criterion agrees with SR: its pick, regret@1, rank and linear correlations, MMRV.

    Example:
        >>> a = agreement([2.8, 2.4, 2.2, 2.1], [33.0, 57.5, 75.0, 66.6], "lower")
        >>> a["picked"], round(a["regret"], 2), round(a["spearman"], 3)
        (3, 8.4, 0.8)

    Keys: ``picked`` (index, :func:`pick`), ``sr_at_pick``, ``best_sr``, ``regret``
    (:func:`regret_at_1`), ``nregret`` (normalised regret@1: ``regret`` over the best minus the
    worst SR of the checkpoints with an SR; NaN when they are all equal); ``spearman``/``spearman_p`` (:func:`scipy.stats.spearmanr`),
    ``kendall``/``kendall_p`` (:func:`scipy.stats.kendalltau`, tau-b), ``pearson``/``pearson_p``
    (:func:`scipy.stats.pearsonr`), all of the criterion oriented so that higher is better
    against SR; ``mmrv`` (:func:`mmrv`); ``n`` the checkpoints with both values, on which the
    correlations and MMRV are computed, and ``dropped`` those missing either. Correlations are
    NaN with fewer than two checkpoints or a constant input.

    Raises:
        SelectionError: as :func:`pick`, or for lengths that differ.
    """
    p, s = _pair(values, sr, direction)
    chosen = pick(values, direction)
    keep = ~(np.isnan(p) | np.isnan(s))
    pk, sk = p[keep], s[keep]
    rho, rho_p = _correlation(stats.spearmanr, pk, sk)
    tau, tau_p = _correlation(stats.kendalltau, pk, sk, variant="b")
    r, r_p = _correlation(stats.pearsonr, pk, sk)
    known = ~np.isnan(s)
    regret = regret_at_1(values, sr, direction) if known.any() else math.nan
    spread = float(np.ptp(s[known])) if known.any() else math.nan
    return {
        "picked": chosen,
        "sr_at_pick": float(s[chosen]),
        "best_sr": float(np.max(s[known])) if known.any() else math.nan,
        "regret": regret,
        "nregret": regret / spread if spread > 0 else math.nan,
        "spearman": rho,
        "spearman_p": rho_p,
        "kendall": tau,
        "kendall_p": tau_p,
        "pearson": r,
        "pearson_p": r_p,
        "mmrv": mmrv(values, sr, direction),
        "n": int(keep.sum()),
        "dropped": int((~keep).sum()),
    }


@dataclass(frozen=True)
class CriterionResult:
    """One criterion's pick and, when SR is known, its agreement with SR (None: not known)."""

    name: str
    direction: str
    column: str
    index: int
    checkpoint: Any
    value: float
    sr: float | None = None
    regret: float | None = None
    spearman: float | None = None
    spearman_p: float | None = None
    kendall: float | None = None
    kendall_p: float | None = None
    pearson: float | None = None
    pearson_p: float | None = None
    mmrv: float | None = None
    n: int = 0
    dropped: int = 0


def _none(value) -> float | None:
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else value


@dataclass(frozen=True)
class Selection:
    """The picks of every criterion on one policy's checkpoints, and the best-SR checkpoints.

    Example:
        >>> s = select(pd.DataFrame({"checkpoint": [1, 2], "mF1": [60.0, 70.0]}))
        >>> s.has_sr, s["mF1"].checkpoint, s["mF1"].regret
        (False, 2, None)
    """

    criteria: tuple[CriterionResult, ...]
    checkpoints: tuple
    has_sr: bool
    best_sr: float | None = None
    best_sr_checkpoints: tuple = ()
    missing: tuple[str, ...] = ()

    def __getitem__(self, name: str) -> CriterionResult:
        for result in self.criteria:
            if result.name == name:
                return result
        raise UnknownCriterionError(
            f"no criterion {name!r} in this selection "
            f"(has {', '.join(r.name for r in self.criteria)})"
        )

    def to_frame(self) -> pd.DataFrame:
        """One row per criterion with every field of :class:`CriterionResult` (None -> NaN)."""
        names = [f.name for f in fields(CriterionResult)]
        frame = pd.DataFrame([[getattr(r, n) for n in names] for r in self.criteria], columns=names)
        for column in (
            "sr",
            "regret",
            "spearman",
            "spearman_p",
            "kendall",
            "kendall_p",
            "pearson",
            "pearson_p",
            "mmrv",
        ):
            frame[column] = pd.to_numeric(frame[column], errors="coerce").astype(np.float64)
        return frame

    def format(self) -> str:
        """A text table: per criterion its pick, value, SR there, regret, correlations, MMRV."""

        def num(value, digits: int = 2) -> str:
            return "-" if value is None else f"{value:.{digits}f}"

        head = (
            f"{'criterion':<10} {'better':<6} {'pick':>10} {'value':>9} {'SR':>7} "
            f"{'regret':>7} {'spearman':>9} {'kendall':>8} {'pearson':>8} {'MMRV':>7}"
        )
        lines = [head, "-" * len(head)]
        for r in self.criteria:
            lines.append(
                f"{r.name:<10} {r.direction:<6} {str(r.checkpoint):>10} "
                f"{r.value:>9.4g} {num(r.sr):>7} {num(r.regret):>7} "
                f"{num(r.spearman, 3):>9} {num(r.kendall, 3):>8} "
                f"{num(r.pearson, 3):>8} {num(r.mmrv):>7}"
            )
        if self.has_sr:
            where = ", ".join(map(str, self.best_sr_checkpoints))
            lines.append(f"best SR {self.best_sr:.2f} at checkpoint {where}")
        else:
            lines.append("no success rate: picks only")
        if self.missing:
            lines.append(f"not scored (no column or no value): {', '.join(self.missing)}")
        return "\n".join(lines)


def _find_column(table: pd.DataFrame, name: str) -> str | None:
    """The column called ``name``: exactly, or else the only one equal ignoring case."""
    if name in table.columns:
        return name
    matches = [c for c in table.columns if str(c).lower() == name.lower()]
    if len(matches) > 1:
        raise SelectionError(f"column {name!r} is ambiguous: {', '.join(map(str, matches))}")
    return matches[0] if matches else None


def _numeric(table: pd.DataFrame, column: str, label) -> np.ndarray:
    raw = table[column]
    values = pd.to_numeric(raw, errors="coerce")
    bad = values.isna() & raw.notna() & (raw.astype(str).str.strip() != "")
    if bad.any():
        where = [str(v) for v in table.loc[bad, label].tolist()[:5]] if label else []
        raise SelectionError(
            f"column {column!r} has non-numeric value(s) "
            f"{raw[bad].tolist()[:5]!r} at checkpoint(s) {', '.join(where)}"
        )
    return values.to_numpy(dtype=np.float64)


def _check_directions(criteria: Mapping[str, str]) -> None:
    for name, direction in criteria.items():
        if direction not in DIRECTIONS:
            raise SelectionError(
                f"criterion {name!r} has direction {direction!r}; use 'lower' or 'higher'"
            )


def select(
    table: pd.DataFrame,
    *,
    sr: str = "sr",
    checkpoint: str = "checkpoint",
    criteria: Mapping[str, str] = CRITERIA,
) -> Selection:
    """Pick a checkpoint with every criterion present in ``table`` and compare with SR.

    Example:
        >>> table = pd.read_csv("tests/fixtures/figure1.csv")   # doctest: +SKIP
        >>> print(select(table, checkpoint="epoch").format())   # doctest: +SKIP

    ``table`` has one row per checkpoint, in order, with the ``checkpoint`` column, the ``sr``
    column (percent; optional) and any of the ``criteria`` columns (a column whose name equals
    a criterion's ignoring case counts, e.g. ``mf1``). Criteria without a column or without a
    value are listed in ``missing``. When the SR column is absent or all NaN, each criterion's
    pick is still reported and every SR-dependent field is None (``has_sr=False``). Otherwise
    the regret and SR are None when the SR of the pick is unknown, and correlations and MMRV
    use the checkpoints with both values (:func:`agreement`).

    Raises:
        SelectionError: no checkpoint column, repeated checkpoints, non-numeric values,
            an unknown direction, or no criterion with a value.
    """
    _check_directions(criteria)
    label = _find_column(table, checkpoint)
    if label is None:
        raise SelectionError(
            f"table has no {checkpoint!r} column (columns: {', '.join(map(str, table.columns))})"
        )
    ids = table[label]
    if ids.duplicated().any():
        raise SelectionError(
            f"checkpoint(s) {sorted(set(ids[ids.duplicated()].tolist()))!r} "
            f"appear more than once in column {label!r}"
        )
    sr_column = _find_column(table, sr)
    sr_values = (
        _numeric(table, sr_column, label) if sr_column is not None else np.full(len(table), np.nan)
    )
    has_sr = bool(np.any(~np.isnan(sr_values)))

    results, missing = [], []
    for name, direction in criteria.items():
        column = _find_column(table, name)
        if column is None or column == label or column == sr_column:
            missing.append(name)
            continue
        values = _numeric(table, column, label)
        if np.all(np.isnan(values)):
            missing.append(name)
            continue
        chosen = pick(values, direction)
        base = dict(
            name=name,
            direction=direction,
            column=str(column),
            index=chosen,
            checkpoint=ids.iloc[chosen].item()
            if hasattr(ids.iloc[chosen], "item")
            else ids.iloc[chosen],
            value=float(values[chosen]),
        )
        if has_sr:
            a = agreement(values, sr_values, direction)
            base.update(
                sr=_none(a["sr_at_pick"]),
                regret=_none(a["regret"]),
                spearman=_none(a["spearman"]),
                spearman_p=_none(a["spearman_p"]),
                kendall=_none(a["kendall"]),
                kendall_p=_none(a["kendall_p"]),
                pearson=_none(a["pearson"]),
                pearson_p=_none(a["pearson_p"]),
                mmrv=_none(a["mmrv"]),
                n=a["n"],
                dropped=a["dropped"],
            )
        results.append(CriterionResult(**base))
    if not results:
        raise SelectionError(
            f"none of the criteria {', '.join(criteria)} has a value in the "
            f"table (columns: {', '.join(map(str, table.columns))})"
        )
    checkpoints = tuple(v.item() if hasattr(v, "item") else v for v in ids.tolist())
    best, best_ids = None, ()
    if has_sr:
        best = float(np.nanmax(sr_values))
        best_ids = tuple(
            checkpoints[i] for i in np.flatnonzero(np.isclose(sr_values, best, rtol=0.0, atol=1e-9))
        )
    return Selection(tuple(results), checkpoints, has_sr, best, best_ids, tuple(missing))


def rank_policies(
    rows: pd.DataFrame,
    *,
    by: str = "mF1",
    sr: str = "sr",
    policy: str = "policy",
    checkpoint: str = "checkpoint",
    criteria: Mapping[str, str] = CRITERIA,
) -> pd.DataFrame:
    """Select each policy's checkpoint by ``by``, then rank the policies by ``by`` there.

    Example:
        >>> rows = pd.DataFrame({"policy": ["xbg", "xbg", "rgb"], "checkpoint": [4, 8, 4],
        ...                      "mF1": [68.6, 71.3, 69.9], "sr": [66.7, 70.0, 61.7]})
        >>> rank_policies(rows)[["rank", "policy", "checkpoint", "sr"]].values.tolist()
        [[1, 'xbg', 8, 70.0], [2, 'rgb', 4, 61.7]]

    ``rows``: one row per (policy, checkpoint) with the ``by`` column (direction from
    ``criteria``) and optionally SR (percent). Result, best first: ``rank`` (1 = best by
    ``by``; equal values share the lowest rank), ``policy``, ``checkpoint`` (the selected one),
    ``by``, and when the table has an SR column, ``sr`` at the selected checkpoint (NaN if not
    measured) and ``sr_rank`` (1 = highest SR) when SR is known for every policy. Then
    ``result.attrs`` holds ``by``, ``direction``, ``n_policies`` and, when SR is known for all,
    ``spearman``, ``spearman_p``, ``kendall``, ``kendall_p`` (tau-b) between the criterion
    (oriented, higher = better) and SR across the policies (NaN with fewer than two policies
    or constant values).

    Raises:
        SelectionError: unknown ``by``, missing columns, or a policy without a ``by`` value.
    """
    _check_directions(criteria)
    if by not in criteria:
        raise SelectionError(f"unknown criterion {by!r}; known: {', '.join(criteria)}")
    direction = criteria[by]
    columns = {}
    for role, name in (("policy", policy), ("checkpoint", checkpoint), ("by", by)):
        found = _find_column(rows, name)
        if found is None:
            raise SelectionError(
                f"rows have no {name!r} column (columns: {', '.join(map(str, rows.columns))})"
            )
        columns[role] = found
    sr_column = _find_column(rows, sr)
    values = _numeric(rows, columns["by"], columns["checkpoint"])
    sr_values = _numeric(rows, sr_column, columns["checkpoint"]) if sr_column is not None else None
    out = []
    for name, index in rows.groupby(columns["policy"], sort=False).indices.items():
        index = np.asarray(index)
        if np.all(np.isnan(values[index])):
            raise SelectionError(f"policy {name!r} has no {by!r} value")
        chosen = index[pick(values[index], direction)]
        ck = rows[columns["checkpoint"]].iloc[chosen]
        entry = {
            "policy": name,
            "checkpoint": ck.item() if hasattr(ck, "item") else ck,
            by: float(values[chosen]),
        }
        if sr_values is not None:
            entry["sr"] = float(sr_values[chosen])
        out.append(entry)
    result = pd.DataFrame(out)
    oriented = _oriented(result[by].to_numpy(), direction)
    result.insert(0, "rank", stats.rankdata(-oriented, method="min").astype(np.int64))
    attrs: dict[str, Any] = {"by": by, "direction": direction, "n_policies": len(result)}
    if sr_values is not None and result["sr"].notna().all():
        s = result["sr"].to_numpy()
        result["sr_rank"] = stats.rankdata(-s, method="min").astype(np.int64)
        attrs["spearman"], attrs["spearman_p"] = _correlation(stats.spearmanr, oriented, s)
        attrs["kendall"], attrs["kendall_p"] = _correlation(
            stats.kendalltau, oriented, s, variant="b"
        )
    result = result.sort_values("rank", kind="stable").reset_index(drop=True)
    result.attrs.update(attrs)
    return result


#: The statistics :func:`agreement_intervals` reports, each with its interval.
INTERVAL_STATS: tuple[str, ...] = ("regret", "nregret", "spearman", "kendall", "pearson", "mmrv")


def _rowwise_pearson(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Pearson r of ``x`` (N,) or (R, N) with each row of ``y`` (R, N); NaN where constant."""
    xc = x - x.mean(axis=-1, keepdims=True)
    yc = y - y.mean(axis=1, keepdims=True)
    den = np.sqrt((xc**2).sum(axis=-1) * (yc**2).sum(axis=1))
    num = yc @ xc if xc.ndim == 1 else np.einsum("rn,rn->r", yc, xc)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


#: Replicates handled at once by :func:`replicate_agreement` (bounds its (rows, N, N) buffers).
_BLOCK_CELLS = 1 << 22


def replicate_agreement(values, sr: np.ndarray, direction: str) -> dict[str, np.ndarray]:
    """regret@1, normalised regret@1, Spearman, Kendall tau-b, Pearson and MMRV of one criterion
    against many SR vectors at once: ``sr`` is (R, N), one row per replicate; each statistic
    comes back (R,).

    Example:
        >>> import numpy as np
        >>> sr = np.array([[10.0, 20, 30], [30, 20, 10]])
        >>> r = replicate_agreement([0.9, 0.8, 0.7], sr, "lower")
        >>> r["spearman"].tolist(), r["regret"].tolist(), r["nregret"].tolist()
        ([1.0, -1.0], [0.0, 20.0], [0.0, 1.0])

    Each row gives what :func:`agreement` gives for that SR (tested against it): the best SR is
    the row's. ``values`` is (N,), the criterion fixed over the replicates (its pick is fixed;
    correlations and MMRV use the checkpoints with a value), or (R, N), one criterion vector per
    replicate (checkpoints redrawn with the replicate, :mod:`neme.evaluation.study`), then
    without NaN. Statistics are NaN where a row is constant (and ``nregret`` where its SR is).

    Raises:
        SelectionError: for lengths that differ, or NaN in a two-dimensional ``values``.
    """
    p = _oriented(np.ravel(values), direction).reshape(np.shape(values))
    s = np.atleast_2d(np.asarray(sr, dtype=np.float64))
    if p.ndim == 2:
        if p.shape != s.shape:
            raise SelectionError(f"values {p.shape} and sr {s.shape} differ in shape")
        if np.isnan(p).any():
            raise SelectionError("per-replicate values must not hold NaN; drop those checkpoints")
        chosen = np.argmax(p, axis=1)
    else:
        if p.ndim != 1 or s.shape[1] != p.shape[0]:
            raise SelectionError(f"values and sr differ in length ({len(p)} and {s.shape[1]})")
        chosen = np.full(len(s), pick(values, direction))
        keep = ~np.isnan(p)
    rows = np.arange(len(s))
    best = np.nanmax(s, axis=1)
    regret = best - s[rows, chosen]
    spread = best - np.nanmin(s, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        nregret = np.where(spread > 0, regret / np.where(spread > 0, spread, 1.0), np.nan)
    if p.ndim == 1:
        p, s = p[keep], s[:, keep]
    n = s.shape[1]
    i, j = np.triu_indices(n, k=1)
    out = {k: np.empty(len(s)) for k in ("kendall", "spearman", "pearson", "mmrv")}
    block = max(1, _BLOCK_CELLS // max(n * n, 1))
    for a in range(0, len(s), block):
        sb = s[a : a + block]
        pb = p if p.ndim == 1 else p[a : a + block]
        sx = np.sign(pb[..., i] - pb[..., j])
        sy = np.sign(sb[:, i] - sb[:, j])
        n0 = len(i)
        ties_x = np.count_nonzero(sx == 0, axis=-1)
        den = np.sqrt((n0 - ties_x) * (n0 - np.count_nonzero(sy == 0, axis=1)))
        num = sy @ sx if sx.ndim == 1 else np.einsum("rk,rk->r", sy, sx)
        with np.errstate(invalid="ignore", divide="ignore"):
            out["kendall"][a : a + block] = np.where(
                den > 0, num / np.where(den > 0, den, 1.0), np.nan
            )
        ranks = stats.rankdata(pb, axis=-1)
        out["spearman"][a : a + block] = _rowwise_pearson(ranks, stats.rankdata(sb, axis=1))
        out["pearson"][a : a + block] = _rowwise_pearson(pb, sb)
        violated = (pb[..., :, None] > pb[..., None, :]) != (sb[:, :, None] > sb[:, None, :])
        gaps = np.abs(sb[:, :, None] - sb[:, None, :]) * violated
        out["mmrv"][a : a + block] = gaps.max(axis=2).mean(axis=1) if n else np.nan
    return {"regret": regret, "nregret": nregret, **out}


def agreement_intervals(
    table: pd.DataFrame,
    replicates,
    *,
    checkpoint: str = "checkpoint",
    criteria: Mapping[str, str] = CRITERIA,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """Each criterion's agreement with SR, with percentile intervals over SR's bootstrap.

    Example:
        >>> from neme.evaluation.success import sr_replicates
        >>> trials = pd.DataFrame({"policy": "p", "checkpoint": [1] * 4 + [2] * 4 + [3] * 4,
        ...     "subject": ["a", "a", "b", "b"] * 3, "trial": [1, 2] * 6, "behaviour": "wave",
        ...     "success": [0, 0, 1, 0,  1, 0, 1, 1,  1, 1, 1, 1]})
        >>> table = pd.DataFrame({"checkpoint": [1, 2, 3], "mF1": [50.0, 60.0, 70.0]})
        >>> a = agreement_intervals(table, sr_replicates(trials, n_boot=300))
        >>> a.loc["mF1", ["regret", "spearman"]].tolist(), bool(a.loc["mF1", "spearman_lo"] < 1)
        ([0.0, 1.0], True)

    ``table`` has one row per checkpoint with the criteria (as :func:`select`); ``replicates``
    is a :class:`neme.evaluation.success.SuccessReplicates` of the same policy (subjects and
    trials resampled). One row per criterion present: ``pick``, ``sr_at_pick``, and for each of
    :data:`INTERVAL_STATS` the value on the measured SR and ``<stat>_lo`` / ``<stat>_hi``, the
    ``confidence`` percentile interval over the replicates (the criterion's values are fixed:
    they are computed offline, without trials). Checkpoints without a trial are left out.

    Raises:
        SelectionError: no checkpoint in common, or no criterion with a value.
    """
    label = _find_column(table, checkpoint)
    if label is None:
        raise SelectionError(f"table has no {checkpoint!r} column")
    order = {str(c): i for i, c in enumerate(replicates.checkpoints)}
    rows = [i for i, c in enumerate(table[label]) if str(c) in order]
    if not rows:
        raise SelectionError(
            f"no checkpoint of the table ({', '.join(map(str, table[label]))}) has trials "
            f"(the trials have {', '.join(map(str, replicates.checkpoints))})"
        )
    sub = table.iloc[rows]
    cols = [order[str(c)] for c in sub[label]]
    point, reps = replicates.sr[cols], replicates.replicates[:, cols]
    alpha = 100.0 * (1.0 - confidence) / 2.0
    out = {}
    for name, direction in criteria.items():
        column = _find_column(sub, name)
        if column is None or column == label:
            continue
        values = _numeric(sub, column, label)
        if np.all(np.isnan(values)):
            continue
        here = replicate_agreement(values, point[None, :], direction)
        boot = replicate_agreement(values, reps, direction)
        chosen = pick(values, direction)
        row: dict[str, Any] = {"pick": sub[label].iloc[chosen], "sr_at_pick": point[chosen]}
        for stat in INTERVAL_STATS:
            row[stat] = float(here[stat][0])
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                lo, hi = np.nanpercentile(boot[stat], [alpha, 100.0 - alpha])
            row[f"{stat}_lo"], row[f"{stat}_hi"] = float(lo), float(hi)
        out[name] = row
    if not out:
        raise SelectionError(f"none of the criteria {', '.join(criteria)} has a value")
    return pd.DataFrame.from_dict(out, orient="index")
