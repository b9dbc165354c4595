"""The "Summary" tab: the stakeholder's screen, and its export as one self-contained HTML file.

Example:
    >>> from app.summary import StakeholderData
    >>> view = StakeholderData(evaluation).view("mF1")     # doctest: +SKIP
    >>> view.decision.headline                              # doctest: +SKIP
    'xbg at epoch_09 wins: picked by mF1 among 24 checkpoints of 2 policies; ...'

What it shows is :func:`neme.evaluation.stakeholder.stakeholder_page` of the data root's
scored policies (:class:`app.evaluate.EvaluationData`: the scores, the success rates, the
study): which checkpoint of which policy the chosen criterion picks, why to trust it or not,
the criteria's agreement with the success rate, figure 1 and table 2; two buttons replay a
successful and a failed bench trial of the winner in the page's 3D view, and the export button
downloads the same page (with its replays as 3D animations) as one HTML file. The view is
made again when a trial log changes (a bench landed a checkpoint) or the criterion changes.
"""

from __future__ import annotations

import logging
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path

import gradio as gr  # at module level: handlers' gr.Request annotations resolve here

from neme.errors import NemeError
from neme.evaluation.stakeholder import write_stakeholder

log = logging.getLogger(__name__)

__all__ = ["StakeholderData", "SummaryView", "build_summary_tab"]


class StakeholderData:
    """The summaries of one data root, each made once per criterion and trial-log version."""

    def __init__(self, evaluation) -> None:
        self.evaluation = evaluation
        self._lock = threading.Lock()
        self._views: dict[tuple, SummaryView] = {}
        self._dir = Path(tempfile.mkdtemp(prefix="neme-summary-"))

    def __deepcopy__(self, memo) -> StakeholderData:
        return self

    def criteria(self) -> list[str]:
        """The criteria to choose from: the study's (mF1 first), or the paper's four."""
        from neme.evaluation.selection import CRITERIA

        present = self.evaluation.study_criteria() if self.evaluation.policies() else []
        names = present or list(CRITERIA)
        return sorted(names, key=lambda c: (c != "mF1", names.index(c)))

    def view(self, criterion: str = "mF1") -> SummaryView:
        """The summary by ``criterion`` (cached until a trial log changes)."""
        ev = self.evaluation
        key = (criterion, ev.default_neme, ev.success_version())
        with self._lock:
            hit = self._views.get(key)
        if hit is not None:
            return hit
        view = self._make(criterion)
        with self._lock:
            self._views = {k: v for k, v in self._views.items() if k[2] == key[2]}
            self._views[key] = view
        return view

    def _make(self, criterion: str):
        from neme.evaluation.stakeholder import stakeholder_page

        ev = self.evaluation
        policies = ev.policies()
        if not policies:
            raise SummaryError(
                "no policy to summarise: train one (`neme policy train`) or add a policy folder"
            )
        scores = [ev.scores(p) for p in policies]
        neme = scores[0].neme
        provenance = {"data": ev.workspace.root.name, "NeME": str(neme.get("name", "")),
                      "NeME weights": str(neme.get("weights_sha256", ""))[:12]}  # fmt: skip
        page = stakeholder_page(ev.workspace, scores, success=ev.success(), study=ev.study(),
                                criterion=criterion, provenance=provenance)  # fmt: skip
        d = page.decision
        safe = "".join(ch if ch.isalnum() or ch in "._-" else "_" for ch in criterion)
        path = self._dir / f"stakeholder_{d.policy}_{d.checkpoint}_{safe}.html"
        write_stakeholder(path, page.html)
        return SummaryView(page, path)


@dataclass
class SummaryView:
    """One criterion's summary: the page's parts and the file the export button gives."""

    page: object
    html_path: Path

    @property
    def decision(self):
        return self.page.decision


class SummaryError(NemeError, LookupError):
    """Nothing to summarise (no policy)."""


def _reasons(decision) -> str:
    return "\n".join(f"- {r}" for r in decision.reasons)


def build_summary_tab(summary: StakeholderData, show_replay_in) -> None:
    """The "Summary" tab, inside an open ``gr.Tabs``; ``show_replay_in(request, policy,
    checkpoint, trial_id)`` draws a bench trial in the tab's 3D view and returns its line."""
    criteria = summary.criteria()
    with gr.Tab("Summary") as tab:
        with gr.Row():
            criterion = gr.Dropdown(criteria, value=criteria[0] if criteria else None,
                                    label="decide by (criterion)", elem_id="neme-stake-criterion",
                                    scale=2)  # fmt: skip
            export = gr.DownloadButton("Export HTML report", size="sm", scale=1,
                                       elem_id="neme-stake-export")  # fmt: skip
        headline = gr.Markdown("", elem_id="neme-stake-headline")
        reasons = gr.Markdown("", elem_id="neme-stake-reasons")
        with gr.Row():
            good = gr.Button("Replay the success in 3D", size="sm", elem_id="neme-stake-good",
                             interactive=False)  # fmt: skip
            bad = gr.Button("Replay the failure in 3D", size="sm", elem_id="neme-stake-bad",
                            interactive=False)  # fmt: skip
        replay_line = gr.Markdown("", elem_id="neme-stake-replay")
        table = gr.Dataframe(None, label="how each criterion agrees with the success rate",
                             interactive=False, elem_id="neme-stake-criteria")  # fmt: skip
        fig1 = gr.Plot(label="figure 1 of the winning policy", elem_id="neme-stake-fig1")
        table2_html = gr.HTML(elem_id="neme-stake-table2")
        examples = gr.State([])

    def render(crit):
        try:
            v = summary.view(crit or "mF1")
        except NemeError as e:
            off = gr.update(interactive=False)
            return (f"**{e}**", "", off, off, None, None, "", None, [])
        ex = [(c, p.stem) for c, p in v.page.examples]  # the trial id is the file's stem
        marks = {c[0] for c, _ in ex}
        return (
            f"### {v.decision.headline}",
            _reasons(v.decision),
            gr.update(interactive="✔" in marks),
            gr.update(interactive="✖" in marks),
            v.page.comparison,
            v.page.figure1,
            v.page.table2_html,
            str(v.html_path),
            ex,
        )

    outs = [headline, reasons, good, bad, table, fig1, table2_html, export, examples]
    tab.select(render, [criterion], outs)
    criterion.input(render, [criterion], outs)

    def replay(mark: str):
        def handler(crit, ex, request: gr.Request):
            hit = [(c, trial) for c, trial in ex if c.startswith(mark)]
            if not hit:
                return "no such trial on the bench for the winner"
            v = summary.view(crit or "mF1")
            caption, trial = hit[0]
            show_replay_in(request, v.decision.policy, v.decision.checkpoint, trial)
            return f"{v.decision.policy} {v.decision.checkpoint}, in the 3D view: {caption}"

        return handler

    good.click(replay("✔"), [criterion, examples], [replay_line])
    bad.click(replay("✖"), [criterion, examples], [replay_line])
