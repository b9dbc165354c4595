"""The stakeholder's page: which checkpoint of which policy wins, and why, in one self-contained file.

Example:
    >>> from neme.evaluation.stakeholder import decide_winner, stakeholder_html
    >>> d = decide_winner(scores, success, study, criterion="mF1")      # doctest: +SKIP
    >>> print(d.headline)                                               # doctest: +SKIP
    xbg at epoch_05 wins: picked by mF1 among 18 checkpoints of 2 policies; ...
    >>> html = stakeholder_html(d, figure1=fig, table2_html=t2, comparison=rows,
    ...                         replays=[("success", fig_ok), ("failure", fig_ko)])  # doctest: +SKIP

**The decision** (:func:`decide_winner`): the checkpoint the chosen criterion picks, across
every policy's checkpoints when there are several policies (the study's "zoo" scope), else
within the one policy. With trials (bench or robot), the study
(:func:`neme.evaluation.study.study_policies`) says how far that criterion can be trusted
here: its Spearman correlation with the success rate over the checkpoints, its regret@1 (SR
points lost against the best checkpoint), each with its bootstrap interval, whether the pick is
within the best checkpoint's 95% interval, and which criterion the study found to have the
lowest regret, so the page says so when it is not the chosen one. Without trials the pick is
the criterion's alone, and the page says that no success rate backs it.

**The page** (:func:`stakeholder_html`) holds the headline and the reasons, the criteria's
agreement table, figure 1 of the winning policy with the pick marked, table 2, and 3D replays
of a successful and a failed bench trial of the winning checkpoint
(:func:`neme.bench.replay.replay_figure`). It is one HTML file with plotly.js inside: it opens
without the app, without a network, and can be mailed.
"""

from __future__ import annotations

import html
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from neme.errors import NemeError
from neme.io.atomic import atomic_file
from neme.recording import now_iso

SOURCES = {"bench": "bench, simulated", "robot": "robot"}


class StakeholderError(NemeError, ValueError):
    """A decision that cannot be made: no scored policy, or a criterion none of them has."""


@dataclass(frozen=True)
class Decision:
    """Which checkpoint wins and why (see the module docstring); SR in percent."""

    criterion: str
    scope: str
    policy: str
    checkpoint: str
    policies: int
    checkpoints: int
    sr: float | None = None
    sr_lo: float | None = None
    sr_hi: float | None = None
    trials: int | None = None
    source: str | None = None
    best_policy: str | None = None
    best_checkpoint: str | None = None
    best_sr: float | None = None
    agreement: dict = field(default_factory=dict)
    lowest_regret: tuple[str, ...] = ()
    headline: str = ""
    reasons: tuple[str, ...] = ()


def _f(v, digits: int = 0) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def _offline_pick(scores, criterion: str) -> tuple[str, str, int]:
    """(policy, checkpoint, checkpoints) the criterion picks over every policy's checkpoints."""
    from neme.evaluation.report import selection_table
    from neme.evaluation.selection import STUDY_CRITERIA, pick

    rows = []
    for s in scores:
        t = selection_table(s)
        if criterion in t.columns:
            rows += [(s.policy, str(c), float(v)) for c, v in zip(t["checkpoint"], t[criterion])]
    rows = [r for r in rows if not math.isnan(r[2])]
    if not rows:
        raise StakeholderError(
            f"no scored checkpoint has a {criterion!r} value; criteria: {', '.join(STUDY_CRITERIA)}"
        )
    k = pick(pd.Series([r[2] for r in rows]).to_numpy(), STUDY_CRITERIA.get(criterion, "higher"))
    return rows[k][0], rows[k][1], len(rows)


def decide_winner(scores, success=None, study=None, criterion: str = "mF1") -> Decision:
    """The winner by ``criterion`` and the reasons to trust it or not (module docstring).

    Args:
        scores: every policy's :class:`neme.evaluation.scoring.PolicyScores`.
        success: not used beyond the study's table (kept for symmetry with the report).
        study: :func:`neme.evaluation.study.study_policies` of them, or None (no trials).
        criterion: a study criterion (``mF1``, ``val_loss``, ``dtw``, ...).
    """
    from neme.evaluation.study import ZOO

    if not scores:
        raise StakeholderError("no scored policy to decide between: run `neme report` first")
    n_pol = len(scores)
    if study is None or criterion not in study.present:
        policy, ck, n = _offline_pick(scores, criterion)
        why = (
            "no success rate backs it: bench the policies (`neme bench`) or add the robot's "
            "trials.csv to see how this criterion agrees with closed-loop success"
            if study is None
            else f"the study has no {criterion!r} column, so nothing says how it agrees with SR"
        )
        return Decision(criterion, ZOO if n_pol > 1 else policy, policy, ck, n_pol, n,
                        headline=f"{policy} at {ck} is the pick of {criterion} among {n} "
                        f"checkpoints of {n_pol} {'policies' if n_pol > 1 else 'policy'}; "
                        + why.split(":")[0], reasons=(why,))  # fmt: skip
    scope = ZOO if ZOO in study.meta["scopes"] else study.meta["scopes"][0]
    row = study.scope(scope).loc[criterion].to_dict()
    policy = str(row["pick_policy"]) if scope == ZOO else scope
    ck = str(row["pick"])
    table = study.table
    at = table[(table["policy"] == policy) & (table["checkpoint"].astype(str) == ck)].iloc[0]
    source = study.meta.get("sources", {}).get(policy)
    best_policy = str(row["best_policy"]) if scope == ZOO else scope
    wins = study.winners[(study.winners["scope"] == scope) & (study.winners["metric"] == "regret")]
    lowest = tuple(wins["winner"].iloc[0].split(", ")) if len(wins) else ()
    n = int(row["n_checkpoints"])
    n_pol_sr = len(study.meta.get("policies", [])) or n_pol
    where = f" ({SOURCES.get(source, source)})" if source else ""
    headline = (
        f"{policy} at {ck} wins: picked by {criterion} among {n} checkpoints of {n_pol_sr} "
        f"{'policies' if n_pol_sr > 1 else 'policy'}; its success rate{where} is "
        f"{_f(at['sr'])}% [{_f(at['wilson_lo'])}, {_f(at['wilson_hi'])}] over "
        f"{int(at['trials'])} trials."
    )
    reasons = [
        f"{criterion} agrees with the success rate over the checkpoints: Spearman "
        f"{_f(row['spearman'], 2)} [{_f(row['spearman_lo'], 2)}, {_f(row['spearman_hi'], 2)}], "
        f"regret@1 {_f(row['regret'], 1)} SR points [{_f(row['regret_lo'], 1)}, "
        f"{_f(row['regret_hi'], 1)}] (95% bootstrap intervals).",
        f"The checkpoint with the best success rate is {best_policy} {row['best']} at "
        f"{_f(row['best_sr'])}%; the pick is "
        + ("within" if row["within"] else "not within")
        + f" its 95% Wilson interval (in {100 * row['within_share']:.0f}% of the replicates).",
    ]
    if lowest and criterion not in lowest:
        other = study.scope(scope).loc[lowest[0]]
        reasons.append(
            f"On this data the criterion with the lowest regret is {', '.join(lowest)} "
            f"(regret@1 {_f(other['regret'], 1)}, Spearman {_f(other['spearman'], 2)}), not "
            f"{criterion}: its pick would be {'' if scope != ZOO else other['pick_policy'] + ' '}"
            f"{other['pick']} at {_f(other['sr_at_pick'])}%."
        )
    elif lowest:
        reasons.append(
            f"Of the {len(study.present)} criteria studied, {criterion} has the lowest regret"
            + (
                f" (tied with {', '.join(c for c in lowest if c != criterion)})."
                if len(lowest) > 1
                else "."
            )  # fmt: skip
        )
    if source == "bench":
        reasons.append(
            "The success rates are the bench's simulated trials, not the robot's: confirm the "
            "pick on the robot before deploying it."
        )
    return Decision(
        criterion, scope, policy, ck, n_pol, n, float(at["sr"]), float(at["wilson_lo"]),
        float(at["wilson_hi"]), int(at["trials"]), source, best_policy, str(row["best"]),
        float(row["best_sr"]), row, lowest, headline, tuple(reasons),
    )  # fmt: skip


_CSS = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:24px auto;padding:0 16px;color:#222}
h1{font-size:1.5em}h2{font-size:1.15em;margin-top:1.6em;border-bottom:1px solid #ddd}
.headline{font-size:1.2em;background:#f3f7ff;border-left:4px solid #285ac8;padding:10px 14px}
table{border-collapse:collapse;font-size:.85em}td,th{border:1px solid #ccc;padding:3px 7px}
.replays{display:flex;gap:12px;flex-wrap:wrap}.replays>div{flex:1 1 480px}
.meta{color:#666;font-size:.85em}
"""


def stakeholder_html(
    decision: Decision,
    *,
    figure1=None,
    table2_html: str = "",
    comparison: pd.DataFrame | None = None,
    replays: Sequence[tuple[str, object]] = (),
    provenance: Mapping[str, str] | None = None,
    title: str = "Which checkpoint to deploy",
) -> str:
    """The page as one HTML document (plotly.js inside; no link leaves the file)."""
    from plotly.offline import get_plotlyjs

    def fig(f) -> str:
        return f.to_html(full_html=False, include_plotlyjs=False, default_width="100%",
                         config={"displaylogo": False, "responsive": True})  # fmt: skip

    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_CSS}</style>",
        f"<script>{get_plotlyjs()}</script></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f"<p class='headline' id='headline'>{html.escape(decision.headline)}</p>",
        "<h2>Why</h2><ul id='reasons'>",
        *[f"<li>{html.escape(r)}</li>" for r in decision.reasons],
        "</ul>",
    ]
    if comparison is not None and not comparison.empty:
        head = "".join(f"<th>{html.escape(str(c))}</th>" for c in comparison.columns)
        body = "".join(
            "<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in row) + "</tr>"
            for row in comparison.to_numpy()
        )
        parts += [
            "<h2>How each criterion agrees with the success rate</h2>",
            f"<table id='criteria'><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>",
        ]
    if figure1 is not None:
        parts += [f"<h2>Figure 1: {html.escape(decision.policy)} over its checkpoints</h2>",
                  fig(figure1)]  # fmt: skip
    if table2_html:
        parts += ["<h2>Table 2: the policies at their picked checkpoints</h2>", table2_html]
    if replays:
        parts += [f"<h2>{html.escape(decision.policy)} {html.escape(decision.checkpoint)} on "
                  "the bench: a success and a failure</h2><div class='replays'>"]  # fmt: skip
        for caption, f in replays:
            parts += [f"<div><p>{html.escape(caption)}</p>{fig(f)}</div>"]
        parts += ["</div>"]
    meta = {"made": now_iso(), **dict(provenance or {})}
    parts += [
        "<p class='meta'>"
        + " · ".join(f"{html.escape(k)}: {html.escape(str(v))}" for k, v in meta.items())
        + "</p></body></html>"
    ]
    return "\n".join(parts)


def table2_fragment(table2_page: str) -> str:
    """The ``<table>`` and notes of :func:`neme.evaluation.report.html_table`'s page."""
    start, end = table2_page.find("<table>"), table2_page.rfind("</body>")
    return table2_page[start:end] if start >= 0 and end > start else table2_page


def write_stakeholder(path: str | os.PathLike, text: str) -> Path:
    """Write the page atomically; returns its path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(out, "w") as f:
        f.write(text)
    return out


def bench_examples(workspace, policy: str, checkpoint: str) -> list[tuple[str, Path]]:
    """A successful and a failed bench trial of ``policy`` at ``checkpoint`` that have episode
    files: ``[(caption, episode path), ...]`` (success first; either may be missing). Among
    several, the trials of the behaviour with the most of both are preferred, so the two show
    the same behaviour when they can."""
    from neme.bench.recording import episode_filename
    from neme.evaluation.success import read_trials

    log = workspace.policies_dir / policy / "bench" / "trials.csv"
    if not log.is_file():
        return []
    t = read_trials(log)
    t = t[t["checkpoint"].astype(str) == str(checkpoint)]
    folder = log.parent / "episodes" / str(checkpoint)
    t = t.assign(path=[folder / episode_filename(s, b, int(k))
                       for s, b, k in zip(t["subject"].astype(str), t["behaviour"], t["trial"])])  # fmt: skip
    t = t[[p.is_file() for p in t["path"]]]
    if t.empty:
        return []
    both = t.groupby("behaviour")["success"].agg(lambda s: min(s.sum(), (~s.astype(bool)).sum()))
    first = both.idxmax() if both.max() > 0 else None
    out = []
    for ok in (True, False):
        rows = t[t["success"].astype(bool) == ok]
        if first is not None and (rows["behaviour"] == first).any():
            rows = rows[rows["behaviour"] == first]
        if rows.empty:
            continue
        r = rows.iloc[0]
        reason = str(r.get("reason", "") or "")
        mark = "✔ success" if ok else "✖ failure"
        caption = f"{mark}: {r['subject']} asks for {r['behaviour']} (trial {int(r['trial'])})"
        out.append((caption + (f": {reason}" if reason and reason != "nan" else ""), r["path"]))
    return out


@dataclass
class StakeholderPage:
    """What the page shows, part by part (for the app), and the page itself (``html``)."""

    decision: Decision
    comparison: pd.DataFrame | None
    figure1: object
    table2_html: str
    examples: list[tuple[str, Path]]
    replays: list[tuple[str, object]]
    html: str


def stakeholder_page(
    workspace,
    scores,
    *,
    success=None,
    study=None,
    criterion: str = "mF1",
    provenance: Mapping[str, str] | None = None,
) -> StakeholderPage:
    """The decision and the whole page for a data root's scored policies (module docstring).

    ``comparison`` is the study's agreement rows of the decision's scope, as text
    (:func:`neme.evaluation.study.display_table`); ``examples`` the bench trials replayed
    (:func:`bench_examples`); ``replays`` their 3D animations."""
    from neme.bench.recording import episode_recording, read_episode
    from neme.bench.replay import replay_figure
    from neme.evaluation.figures import study_figure1
    from neme.evaluation.report import figure1, html_table, sr_legend, table2
    from neme.evaluation.selection import CRITERIA
    from neme.evaluation.study import display_table

    decision = decide_winner(scores, success, study, criterion)
    comparison = None
    if study is not None:
        rows = display_table(study.agreement[study.agreement["scope"] == decision.scope])
        comparison = rows.drop(columns=["scope"])
    if study is not None and decision.policy in study.meta["scopes"]:
        chosen = criterion if criterion in study.present else None
        fig1 = study_figure1(study, decision.policy, chosen)
    else:
        fig1 = figure1(next(s for s in scores if s.policy == decision.policy), success)
    rule = criterion if criterion in CRITERIA else "mF1"
    t2 = table2_fragment(html_table(table2(scores, success, rule), (),
                                    sr_legend(success, [s.policy for s in scores])))  # fmt: skip
    examples = bench_examples(workspace, decision.policy, decision.checkpoint)
    replays = []
    for caption, path in examples:
        record = read_episode(path)
        kin = workspace.kinematics(episode_recording(record.episode))
        replays.append((caption, replay_figure(record, kin)))
    meta = {"criterion": criterion, **dict(provenance or {})}
    page = stakeholder_html(decision, figure1=fig1, table2_html=t2, comparison=comparison,
                            replays=replays, provenance=meta)  # fmt: skip
    return StakeholderPage(decision, comparison, fig1, t2, examples, replays, page)
