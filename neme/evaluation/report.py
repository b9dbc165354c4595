"""Tables and figures of policy evaluation: the paper's table 2 and figure 1.

Example:
    >>> from neme.evaluation.report import table2, figure1, write_report
    >>> t = table2(scores, success)               # one row per policy          # doctest: +SKIP
    >>> print(markdown_table(t))                                              # doctest: +SKIP
    >>> figure1(scores[0], success).write_html("figure1_xbg.html")            # doctest: +SKIP
    >>> write_report("results/policies", scores, success)                     # doctest: +SKIP

**Table 2** has one row per policy and, for each of the paper's four classes (handwave,
handshake, payload reception, standstill) and their average, the columns mA, mF1 (percent),
D (DTW, cm) and S (success rate, percent). Each policy is shown at one checkpoint: by default
the one its table-2-average mF1 picks (``checkpoint="mF1"``; any criterion of
:data:`neme.evaluation.selection.CRITERIA`, ``"last"``, or a checkpoint name). S comes from the policy's
trial log (:mod:`neme.evaluation.success`) at that checkpoint; without one the cells are empty and the
report says that no trial log exists. **No success rate is ever estimated or invented.**

**The source of S.** A success-rate table with a ``source`` column (as
:meth:`neme.workspace.Workspace.success_rates` makes it: ``robot`` for real deployments,
``bench`` for the simulated bench's trials, one source per policy) is named by every table and
figure: the legend says ``S (bench, simulated)`` or ``S (robot)`` (both, by policy, when the
policies differ) and figure 1's SR trace and title say it too.

**Figure 1** plots, for one policy, every criterion over its checkpoints (validation loss,
DTW, mA and mF1) and, where a trial log exists, the success rate with a band of one standard
deviation over subjects (as the paper's figure), with the checkpoint each criterion picks
marked.
"""

from __future__ import annotations

import html
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from neme.behaviours import behaviour
from neme.classifier.evaluate import TABLE2_CLASSES
from neme.errors import NemeError
from neme.evaluation.scoring import AVERAGE, PolicyScores
from neme.io.atomic import atomic_file
from neme.workspace import SR_SOURCES

NO_TRIALS = "no trial log: success rates were not measured for this policy"
_MEASURES = ("mA", "mF1", "D", "S")


class ReportError(NemeError, ValueError):
    """A report that cannot be made (unknown checkpoint or criterion)."""


def _sr_lookup(
    success: pd.DataFrame | None, policy: str, checkpoint: str, epoch: int | None = None
) -> dict[str, dict]:
    """behaviour -> row of the success-rate table, for one policy checkpoint.

    A trial log names a checkpoint by its name (``epoch_08``) or by its epoch number (``8``).
    """
    if success is None or success.empty:
        return {}
    logged = success["checkpoint"].astype(str)
    match = logged == checkpoint
    if epoch is not None and not (isinstance(epoch, float) and np.isnan(epoch)):
        match |= logged == str(int(epoch))
    df = success[(success["policy"] == policy) & match]
    return {r["behaviour"]: r for r in df.to_dict("records")}


def unmatched_trials(success: pd.DataFrame | None, scores: PolicyScores) -> list[str]:
    """Checkpoints of ``scores.policy`` in the trial log that the policy does not have."""
    if not has_trials(success, scores.policy):
        return []
    known = set(scores.rows["checkpoint"].astype(str))
    known |= {str(int(e)) for e in scores.rows["epoch"].dropna()}
    logged = success.loc[success["policy"] == scores.policy, "checkpoint"].astype(str)
    return sorted(set(logged) - known)


def has_trials(success: pd.DataFrame | None, policy: str) -> bool:
    """Whether the success-rate table has any trial of ``policy``."""
    return success is not None and not success.empty and bool((success["policy"] == policy).any())


def sr_source(success: pd.DataFrame | None, policy: str) -> str | None:
    """Where ``policy``'s success rates come from: ``"robot"``, ``"bench"``, or None (no trial,
    or a table without a ``source`` column)."""
    if not has_trials(success, policy) or "source" not in success.columns:
        return None
    found = success.loc[success["policy"] == policy, "source"].dropna().unique()
    return str(found[0]) if len(found) else None


def sr_legend(success: pd.DataFrame | None, policies: Sequence[str]) -> str:
    """The legend of S for ``policies``, naming the source of their success rates.

    Example:
        >>> t = pd.DataFrame({"policy": ["a", "b"], "source": ["bench", "bench"]})
        >>> sr_legend(t, ["a", "b"])
        'S (bench, simulated): success rate (%)'
        >>> sr_legend(t.assign(source=["robot", "bench"]), ["a", "b"])
        'S: success rate (%); robot: a; bench, simulated: b'
    """
    by_source: dict[str, list[str]] = {}
    for p in dict.fromkeys(policies):
        if (src := sr_source(success, p)) is not None:
            by_source.setdefault(src, []).append(p)
    if not by_source:
        return "S: success rate (%)"
    if len(by_source) == 1:
        return (
            f"S ({SR_SOURCES.get(next(iter(by_source)), next(iter(by_source)))}): success rate (%)"
        )
    return "S: success rate (%); " + "; ".join(
        f"{SR_SOURCES.get(src, src)}: {', '.join(ps)}" for src, ps in by_source.items()
    )


def sr_per_checkpoint(
    success: pd.DataFrame | None,
    policy: str,
    checkpoints: Sequence[str],
    behaviour_name: str = "overall",
    epochs: Sequence[int | None] | None = None,
) -> pd.DataFrame:
    """SR, its subject band and Wilson interval per checkpoint (NaN where none was measured)."""
    cols = ("sr", "subject_std", "wilson_lo", "wilson_hi", "trials")
    out = {c: [] for c in cols}
    epochs = list(epochs) if epochs is not None else [None] * len(checkpoints)
    for ck, ep in zip(checkpoints, epochs):
        row = _sr_lookup(success, policy, ck, ep).get(behaviour_name)
        for c in cols:
            out[c].append(np.nan if row is None else float(row.get(c, np.nan)))
    return pd.DataFrame({"checkpoint": list(checkpoints), **out})


def selection_table(scores: PolicyScores, success: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per checkpoint: val_loss (if known), dtw, mA, mF1 (table-2 averages) and sr."""
    per = scores.per_checkpoint(AVERAGE)
    sr = sr_per_checkpoint(
        success, scores.policy, list(per["checkpoint"]), epochs=list(per["epoch"])
    )
    keep = [c for c in ("checkpoint", "epoch", "val_loss", "dtw", "mA", "mF1") if c in per.columns]
    table = per[keep].copy()
    table["sr"] = sr["sr"].to_numpy()
    table["sr_std"] = sr["subject_std"].to_numpy()
    return table


def chosen_checkpoint(
    scores: PolicyScores, success: pd.DataFrame | None = None, checkpoint: str = "mF1"
) -> str:
    """The checkpoint a report shows for a policy: picked by a criterion, ``last``, or named."""
    from neme.evaluation.selection import CRITERIA, pick

    table = selection_table(scores, success)
    names = list(table["checkpoint"])
    if checkpoint == "last":
        return names[-1]
    if checkpoint in CRITERIA:
        if checkpoint not in table.columns or table[checkpoint].isna().all():
            raise ReportError(
                f"policy {scores.policy!r} has no {checkpoint!r} values to pick a "
                f"checkpoint with; choose another criterion or a checkpoint name"
            )
        return names[pick(table[checkpoint].to_numpy(float), CRITERIA[checkpoint])]
    if checkpoint in names:
        return checkpoint
    raise ReportError(
        f"unknown checkpoint or criterion {checkpoint!r} for policy "
        f"{scores.policy!r}; criteria: {', '.join(CRITERIA)}, 'last', or one of "
        f"{', '.join(names)}"
    )


def table2(
    scores: Sequence[PolicyScores], success: pd.DataFrame | None = None, checkpoint: str = "mF1"
) -> pd.DataFrame:
    """The paper's table 2: rows = policies, columns = (class, measure); see the module doc."""
    rows, index = [], []
    for s in scores:
        ck = chosen_checkpoint(s, success, checkpoint)
        at = s.at(ck)
        sr = _sr_lookup(success, s.policy, ck, s.at(ck)["epoch"].iloc[0])
        row = {}
        for cls in (*TABLE2_CLASSES, AVERAGE):
            label = "Average" if cls == AVERAGE else behaviour(cls).label
            r = at.loc[cls]
            row[(label, "mA")] = r["mA"]
            row[(label, "mF1")] = r["mF1"]
            row[(label, "D")] = r["dtw"]
            if cls != AVERAGE:
                row[(label, "S")] = sr[cls]["sr"] if cls in sr else np.nan
        measured = [row[(behaviour(c).label, "S")] for c in TABLE2_CLASSES]
        # the average S is over the four classes, like the other averages (only if all have it)
        row[("Average", "S")] = np.nan if np.isnan(measured).any() else float(np.mean(measured))
        rows.append(row)
        index.append((s.policy, ck))
    df = pd.DataFrame(rows, index=pd.MultiIndex.from_tuples(index, names=["policy", "checkpoint"]))
    df.columns = pd.MultiIndex.from_tuples(df.columns, names=["class", "measure"])
    return df.astype(float)


def _fmt(v, digits: int) -> str:
    return "–" if v is None or (isinstance(v, float) and np.isnan(v)) else f"{v:.{digits}f}"


_DIGITS = {"mA": 1, "mF1": 1, "D": 2, "S": 1}


def markdown_table(t2: pd.DataFrame) -> str:
    """Table 2 as Markdown (one header row of ``class measure``)."""
    heads = ["policy", "checkpoint"] + [f"{c} {m}" for c, m in t2.columns]
    lines = [
        "| " + " | ".join(heads) + " |",
        "|" + "|".join(["---"] * 2 + ["---:"] * len(t2.columns)) + "|",
    ]
    for (policy, ck), row in t2.iterrows():
        cells = [policy, ck] + [_fmt(row[col], _DIGITS[col[1]]) for col in t2.columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def html_table(
    t2: pd.DataFrame, notes: Sequence[str] = (), s_legend: str = "S: success rate (%)"
) -> str:
    """Table 2 as a standalone HTML page with a two-level header; ``s_legend`` explains S
    (:func:`sr_legend`)."""
    classes = list(dict.fromkeys(c for c, _ in t2.columns))
    head1 = "".join(f'<th colspan="4">{html.escape(c)}</th>' for c in classes)
    head2 = "".join(f"<th>{m}</th>" for _ in classes for m in _MEASURES)
    body = []
    for (policy, ck), row in t2.iterrows():
        cells = "".join(f"<td>{_fmt(row[col], _DIGITS[col[1]])}</td>" for col in t2.columns)
        body.append(f"<tr><th>{html.escape(policy)}</th><td>{html.escape(ck)}</td>{cells}</tr>")
    foot = "".join(f"<p>{html.escape(n)}</p>" for n in notes)
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>Table 2</title><style>"
        "table{border-collapse:collapse;font-family:sans-serif}td,th{border:1px solid #ccc;"
        "padding:3px 7px;text-align:right}</style></head><body><table><thead>"
        f"<tr><th rowspan='2'>policy</th><th rowspan='2'>checkpoint</th>{head1}</tr>"
        f"<tr>{head2}</tr></thead><tbody>{''.join(body)}</tbody></table>"
        "<p>mA: meta-accuracy (recall of the class, %), mF1: meta-F1 (%), D: DTW on the 21 "
        f"body points (cm per keypoint and time step), {html.escape(s_legend)}.</p>"
        f"{foot}</body></html>"
    )


def csv_table(t2: pd.DataFrame, sources: dict[str, str | None] | None = None) -> str:
    """Table 2 as flat CSV (columns ``<class>_<measure>``, then ``S_source`` when ``sources``
    maps policies to the source of their S: ``robot``, ``bench`` or empty)."""
    flat = t2.copy()
    flat.columns = [f"{c}_{m}" for c, m in t2.columns]
    if sources is not None:
        flat["S_source"] = [sources.get(p) or "" for p, _ in t2.index]
    return flat.reset_index().to_csv(index=False, lineterminator="\n", float_format="%.4g")


def figure1(scores: PolicyScores, success: pd.DataFrame | None = None):
    """Every criterion of one policy over its checkpoints, SR with its subject band if logged."""
    title = f"{scores.policy}: criteria over checkpoints"
    if not has_trials(success, scores.policy):
        title += f" ({NO_TRIALS.split(':')[0]})"
    source = sr_source(success, scores.policy)
    if source is not None:
        title += f" (SR: {SR_SOURCES.get(source, source)})"
    return criteria_figure(selection_table(scores, success), title, sr_source=source)


def criteria_figure(
    table: pd.DataFrame, title: str = "criteria over checkpoints", sr_source: str | None = None
):
    """Plot a per-checkpoint table (columns checkpoint, epoch, any of val_loss, dtw, mA, mF1,
    sr, and the SR band as ``sr_std`` or ``sr_lower``/``sr_upper``) like the paper's figure 1.
    ``sr_source`` (``"robot"``, ``"bench"``) is named in the SR trace's legend.

    Example:
        >>> import pandas as pd
        >>> t = pd.DataFrame({"epoch": [1, 2], "mF1": [60.0, 65.0], "sr": [50.0, 70.0],
        ...                   "sr_std": [10.0, 5.0]})
        >>> len(criteria_figure(t).data)        # band, mF1 + its pick, SR, the picks' legend
        5
    """
    import plotly.graph_objects as go

    from neme.evaluation.selection import CRITERIA, pick

    table = table.rename(
        columns={c: {"mf1": "mF1", "ma": "mA"}.get(c.lower(), c) for c in table.columns}
    ).reset_index(drop=True)
    n = len(table)
    x = (
        table["epoch"].to_numpy()
        if "epoch" in table and table["epoch"].notna().all()
        else np.arange(1, n + 1)
    )
    names = (
        list(table["checkpoint"].astype(str))
        if "checkpoint" in table
        else [f"epoch {e}" for e in x]
    )
    fig = go.Figure()
    axes = {"mF1": "y", "mA": "y", "sr": "y", "val_loss": "y2", "dtw": "y3"}
    styles = {
        "mF1": ("mF1 (%)", "#1f77b4"),
        "mA": ("mA (%)", "#17becf"),
        "val_loss": ("validation loss", "#7f7f7f"),
        "dtw": ("DTW (cm)", "#2ca02c"),
        "sr": (
            "success rate (%)"
            if sr_source is None
            else f"success rate (%, {SR_SOURCES.get(sr_source, sr_source)})",
            "#d62728",
        ),
    }
    if "sr" in table and table["sr"].notna().any():
        if "sr_lower" in table and "sr_upper" in table:
            lo, hi, band = table["sr_lower"], table["sr_upper"], "SR band (sr_lower to sr_upper)"
        elif "sr_std" in table:
            lo = table["sr"] - table["sr_std"].fillna(0)
            hi = table["sr"] + table["sr_std"].fillna(0)
            band = "SR ± std over subjects"
        else:
            lo = hi = None
        if lo is not None:
            fig.add_trace(
                go.Scatter(
                    x=np.r_[x, x[::-1]],
                    y=np.r_[hi, lo[::-1]],
                    fill="toself",
                    fillcolor="rgba(214,39,40,0.15)",
                    line={"width": 0},
                    hoverinfo="skip",
                    name=band,
                    yaxis="y",
                )
            )
    picked = False
    for key in ("mF1", "mA", "sr", "val_loss", "dtw"):
        if key not in table.columns or table[key].isna().all():
            continue
        label, colour = styles[key]
        fig.add_trace(
            go.Scatter(
                x=x,
                y=table[key],
                mode="lines+markers",
                name=label,
                yaxis=axes[key],
                line={"color": colour},
                text=names,
                hovertemplate="%{text}: %{y:.3g}<extra>" + label + "</extra>",
            )
        )
        if key in CRITERIA:
            picked = True
            i = pick(table[key].to_numpy(float), CRITERIA[key])
            fig.add_trace(
                go.Scatter(
                    x=[x[i]],
                    y=[table[key].iloc[i]],
                    mode="markers",
                    marker={"symbol": "star", "size": 14, "color": colour},
                    yaxis=axes[key],
                    showlegend=False,
                    hovertemplate=f"{label} picks {names[i]}<extra></extra>",
                )
            )
    if picked:  # what the stars mean, in the legend
        fig.add_trace(
            go.Scatter(
                x=[None],
                y=[None],
                mode="markers",
                marker={"symbol": "star", "size": 12, "color": "#444"},
                name="★ the checkpoint each criterion picks (its colour)",
            )
        )
    # two right-hand axes: the DTW axis is shifted past the validation loss's ticks and title
    # (plotly's autoshift), however narrow the figure is drawn
    fig.update_layout(
        title=title,
        xaxis={"title": "epoch", "domain": [0, 0.8], "dtick": 1},
        yaxis={"title": "mF1, mA, SR (%)"},
        yaxis2={
            "title": "validation loss",
            "overlaying": "y",
            "side": "right",
            "tickformat": ".3f",
        },
        yaxis3={
            "title": "DTW (cm)",
            "overlaying": "y",
            "side": "right",
            "anchor": "free",
            "autoshift": True,
            "shift": 8,
            "tickformat": ".2f",
        },
        legend={"orientation": "h", "y": -0.2},
        template="plotly_white",
        height=480,
    )
    return fig


def agreement_table(
    scores: PolicyScores,
    success: pd.DataFrame | None,
    trials: pd.DataFrame | None,
    *,
    n_boot: int = 2000,
    seed: int = 0,
    confidence: float = 0.95,
) -> pd.DataFrame | None:
    """Each criterion's agreement with SR over one policy's checkpoints, with intervals (None
    when the policy has no trial).

    One row per criterion (:func:`neme.evaluation.selection.agreement_intervals`): its pick,
    the SR there, regret@1, Spearman, Kendall, Pearson and MMRV, each with the ``confidence``
    interval of ``n_boot`` replicates that redraw the subjects and their trials
    (:func:`neme.evaluation.success.sr_replicates`); the criteria are fixed (offline).
    """
    from neme.evaluation.selection import agreement_intervals
    from neme.evaluation.success import sr_replicates

    if trials is None or not (trials["policy"] == scores.policy).any():
        return None
    mine = trials[trials["policy"] == scores.policy].drop(columns="source", errors="ignore")
    reps = sr_replicates(mine, n_boot=n_boot, seed=seed)
    table = agreement_intervals(selection_table(scores, success), reps, confidence=confidence)
    table.index.name = "criterion"
    return table.reset_index().assign(policy=scores.policy, paired=reps.paired)


def agreement_markdown(
    scores: PolicyScores, success: pd.DataFrame | None, agreement: pd.DataFrame
) -> str:
    """SR per checkpoint (Wilson and subject-bootstrap intervals) and the agreement table."""
    rates = success[(success["policy"] == scores.policy) & (success["behaviour"] == "overall")]
    lines = [
        "| checkpoint | SR | Wilson 95% | subject bootstrap 95% | trials | subjects |",
        "|---|---|---|---|---|---|",
    ]
    for r in rates.to_dict("records"):
        lines.append(
            f"| {r['checkpoint']} | {r['sr']:.1f} | {r['wilson_lo']:.1f}-{r['wilson_hi']:.1f} "
            f"| {r['boot_lo']:.1f}-{r['boot_hi']:.1f} | {r['trials']} | {r['subjects']} |"
        )
    interval = lambda row, k, d: f"{row[k]:.{d}f} [{row[k + '_lo']:.{d}f}, {row[k + '_hi']:.{d}f}]"
    lines += [
        "",
        "| criterion | pick | SR at pick | regret@1 | Spearman | Kendall | Pearson | MMRV |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in agreement.to_dict("records"):
        lines.append(
            f"| {r['criterion']} | {r['pick']} | {r['sr_at_pick']:.1f} | "
            f"{interval(r, 'regret', 1)} | {interval(r, 'spearman', 2)} | "
            f"{interval(r, 'kendall', 2)} | {interval(r, 'pearson', 2)} | {interval(r, 'mmrv', 1)} |"
        )
    return "\n".join(lines)


@dataclass
class ReportFiles:
    """What :func:`write_report` wrote."""

    files: dict[str, Path]
    notes: list[str]
    table2: pd.DataFrame


def _write(path: Path, text: str) -> Path:
    with atomic_file(path, "w") as f:
        f.write(text)
    return path


def write_report(
    out_dir: str | os.PathLike,
    scores: Sequence[PolicyScores],
    success: pd.DataFrame | None = None,
    checkpoint: str = "mF1",
    figures: bool = True,
    trials: pd.DataFrame | None = None,
) -> ReportFiles:
    """Table 2 (md, csv, html), selection per policy (md, csv), figure 1 per policy (html),
    all scores (csv) and ``report.json`` (NeME identity, DTW conventions, checkpoints shown).

    With the ``trials`` behind ``success`` (:meth:`neme.workspace.Workspace.trials`), also
    ``agreement.md`` / ``agreement.csv``: each policy's SR per checkpoint with its Wilson and
    subject-bootstrap intervals, and every criterion's agreement with SR with intervals
    (:func:`agreement_table`)."""
    from neme.evaluation.selection import select

    for s in scores[1:]:
        for what, a, b in (
            ("DTW conventions", s.dtw_conventions, scores[0].dtw_conventions),
            ("NeME checkpoint", s.neme.get("weights_sha256"), scores[0].neme.get("weights_sha256")),
        ):
            if a != b:
                raise ReportError(
                    f"policies {scores[0].policy!r} and {s.policy!r} were scored "
                    f"with different {what}; score them together to compare"
                )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t2 = table2(scores, success, checkpoint)
    legend = sr_legend(success, [s.policy for s in scores])
    sources = {s.policy: sr_source(success, s.policy) for s in scores}
    notes = [f"{s.policy}: {NO_TRIALS}" for s in scores if not has_trials(success, s.policy)]
    notes += [
        f"{p}: S and its agreement statistics are from the bench's simulated trials "
        f"(policies/{p}/bench/trials.csv), not from the robot"
        for p, src in sources.items()
        if src == "bench"
    ]
    notes += [
        f"{s.policy}: the trial log has checkpoint(s) {', '.join(bad)} that the policy "
        "does not have (ignored)"
        for s in scores
        if (bad := unmatched_trials(success, s))
    ]
    files: dict[str, Path] = {}
    how = (
        f"each policy at the checkpoint picked by {checkpoint}"
        if checkpoint != "last"
        else "each policy at its last checkpoint"
    )
    md = [
        f"# Table 2: policies measured by NeME ({how})",
        "",
        markdown_table(t2),
        "",
        "mA: meta-accuracy (recall of the class, %); mF1: meta-F1 (%); D: DTW on the 21 body "
        f"points (cm per keypoint and time step); {legend}.",
        "",
    ]
    md += [f"- {n}" for n in notes]
    files["table2.md"] = _write(out / "table2.md", "\n".join(md) + "\n")
    files["table2.csv"] = _write(out / "table2.csv", csv_table(t2, sources))
    files["table2.html"] = _write(out / "table2.html", html_table(t2, notes, legend))
    sel_md, sel_frames = [], []
    for s in scores:
        sel = select(selection_table(s, success))
        frame = sel.to_frame()
        frame.insert(0, "policy", s.policy)
        frame["sr_source"] = sources[s.policy] or ""
        sel_frames.append(frame)
        src = sources[s.policy]
        where = f" (SR: {SR_SOURCES.get(src, src)})" if src else ""
        sel_md += [f"## {s.policy}{where}", "", sel.format(), ""]
        if figures:
            files[f"figure1_{s.policy}.html"] = out / f"figure1_{s.policy}.html"
            with atomic_file(files[f"figure1_{s.policy}.html"], "w") as f:
                f.write(figure1(s, success).to_html(include_plotlyjs=True, full_html=True))
    files["selection.md"] = _write(
        out / "selection.md", "# Checkpoint selection\n\n" + "\n".join(sel_md)
    )
    agreements = [(s, agreement_table(s, success, trials)) for s in scores]
    agreements = [(s, a) for s, a in agreements if a is not None]
    if agreements:
        doc = [
            "# Agreement of the offline criteria with the success rate",
            "",
            "Intervals: 95%, from 2000 replicates that redraw the subjects and, within each, "
            "the trials (the criteria are computed offline and stay fixed). regret@1 and MMRV "
            "in SR points; higher correlations are better.",
            "",
        ]
        for s, a in agreements:
            src = sources[s.policy]
            doc += [f"## {s.policy} (SR: {SR_SOURCES.get(src, src)})", ""]
            doc += [agreement_markdown(s, success, a), ""]
        files["agreement.md"] = _write(out / "agreement.md", "\n".join(doc))
        frame = pd.concat([a for _, a in agreements], ignore_index=True)
        files["agreement.csv"] = _write(
            out / "agreement.csv", frame.to_csv(index=False, lineterminator="\n")
        )
    files["selection.csv"] = _write(
        out / "selection.csv", pd.concat(sel_frames).to_csv(index=False, lineterminator="\n")
    )
    all_rows = pd.concat([s.rows.assign(policy=s.policy) for s in scores])
    files["scores.csv"] = _write(
        out / "scores.csv", all_rows.to_csv(index=False, lineterminator="\n", float_format="%.6g")
    )
    meta = {
        "checkpoint_rule": checkpoint,
        "shown": dict(t2.index),
        "neme": scores[0].neme if scores else {},
        "dtw_conventions": scores[0].dtw_conventions if scores else {},
        "recordings": {s.policy: list(s.recordings) for s in scores},
        "sr_source": sources,
        "notes": notes,
    }
    files["report.json"] = _write(
        out / "report.json", json.dumps(meta, indent=2, default=str) + "\n"
    )
    return ReportFiles(files, notes, t2)
