"""The Review tab: blind passes of a recording, how well they agree, and the review into labels.

Example:
    >>> from app.catalog import DataRoot
    >>> from app.review import ReviewView
    >>> view = ReviewView(DataRoot("data/demo"), "s01_session1")       # doctest: +SKIP
    >>> print(view.summary())                                          # doctest: +SKIP
    **ana vs bob**: kappa 0.68 (substantial) over 600 frames, ...
    >>> view.candidates_table().head(2)                                # doctest: +SKIP

A :class:`ReviewView` reads what the tab shows of one recording: every annotator's blind pass
(:func:`neme.review.passes_of`), the pairwise agreement (:func:`neme.agreement.agreement`:
frame-level Cohen's kappa overall and per behaviour, segments matched within an onset
tolerance), the candidates of the review (:func:`neme.review.candidates`) and the decisions
recorded in the recording's labels. Times are seconds from the recording's first frame, as on
the Annotate tab. :func:`build_review_tab` is the Gradio tab over it; every decision is one
:func:`neme.review.decide`, saved at once as a version of the labels.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import gradio as gr  # at module level: handlers' gr.Request annotations resolve here
import pandas as pd

from app.catalog import DataRoot
from neme.agreement import ONSET_TOLERANCE_S, Agreement, agreement, kappa_band
from neme.behaviours import BEHAVIOURS, behaviour
from neme.errors import NemeError
from neme.evaluation.figures import lanes_figure
from neme.io.labels import LabelConflictError, LabelError
from neme.recording import Segment
from neme.review import Candidate, candidates, decide, decisions, passes_of

__all__ = ["ReviewView", "build_review_tab"]

_DONE = {"accept": "accepted", "fix": "fixed", "reject": "rejected"}
_PAIR = " vs "


def _num(v: float, digits: int = 2) -> str:
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


class ReviewView:
    """The passes, agreement and review state of one recording (see the module docstring)."""

    def __init__(
        self, data: DataRoot, recording_id: str, tolerance_s: float = ONSET_TOLERANCE_S
    ) -> None:
        self.recording_id = recording_id
        self.tolerance_s = float(tolerance_s)
        self.recording = data.read(recording_id)
        self.t0 = float(self.recording.timestamps[0])
        self.passes = passes_of(data.path_of(recording_id))
        self.store = data.label_store(recording_id)
        self.labels = self.store.load()
        self.candidates: list[Candidate] = candidates(self.passes, onset_tolerance_s=tolerance_s)
        self.decided = decisions(self.store)

    @property
    def pairs(self) -> list[str]:
        """``"ana vs bob"`` for every two annotators with a pass."""
        return [f"{a}{_PAIR}{b}" for a, b in itertools.combinations(sorted(self.passes), 2)]

    def agreement(self, pair: str) -> Agreement:
        a, b = pair.split(_PAIR, 1)
        return agreement(
            self.passes[a],
            self.passes[b],
            self.recording.timestamps,
            onset_tolerance_s=self.tolerance_s,
        )

    def summary(self) -> str:
        """The tab's headline, in markdown: who labelled, how well they agree, the review."""
        rid, n = self.recording_id, len(self.passes)
        if n == 0:
            return (
                f"No blind passes of **{rid}** yet. Annotators tick **Blind pass** on the "
                "Annotate tab to label it without seeing anyone else's labels; their passes "
                "appear here to compare and review."
            )
        lines = []
        if n == 1:
            (who,) = self.passes
            lines.append(
                f"One blind pass of **{rid}** ({who}): agreement needs a second annotator. "
                "Its segments can be reviewed below."
            )
        for pair in self.pairs:
            a, b = pair.split(_PAIR, 1)
            g = self.agreement(pair)
            lines.append(
                f"**{pair}**: kappa {_num(g.kappa)} ({kappa_band(g.kappa)}) over {g.frames} "
                f"frames, {g.frame_agreement:.0%} of frames agree; segments: {g.matched} "
                f"matched within ±{self.tolerance_s:g} s, {g.only_a} only {a}, {g.only_b} only "
                f"{b} (segment F1 {_num(g.segment_f1)})"
            )
        done = [self.decided[c.key].review["action"] for c in self.candidates
                if c.key in self.decided]  # fmt: skip
        counts = ", ".join(f"{done.count(k)} {v}" for k, v in _DONE.items())
        lines.append(
            f"Review: {len(done)} of {len(self.candidates)} candidates decided ({counts}); "
            f"the labels are at version {self.labels.version}."
        )
        return "\n\n".join(lines)

    def agreement_table(self, pair: str | None) -> pd.DataFrame:
        """Per behaviour either annotator used: frames and segments of each, kappa, matched,
        segment F1, onset error."""
        cols = ["behaviour", "frames A", "frames B", "kappa", "segments A", "segments B",
                "matched", "segment F1", "onset error (s)"]  # fmt: skip
        if not pair or pair not in self.pairs:
            return pd.DataFrame(columns=cols)
        per = self.agreement(pair).per_behaviour
        rows = [
            [
                r.label,
                r.frames_a,
                r.frames_b,
                _num(r.kappa),
                r.segments_a,
                r.segments_b,
                r.matched,
                _num(r.segment_f1),
                _num(r.onset_error_s),
            ]  # fmt: skip
            for r in per.itertuples()
            if r.frames_a or r.frames_b
        ]
        a, b = pair.split(_PAIR, 1)
        frame = pd.DataFrame(rows, columns=cols)
        return frame.rename(columns=lambda c: c.replace(" A", f" {a}").replace(" B", f" {b}"))

    def status_of(self, c: Candidate) -> str:
        st = self.decided.get(c.key)
        if st is None:
            return "pending"
        return f"{_DONE[st.review['action']]} by {st.author} (v{st.version})"

    def candidates_table(self) -> pd.DataFrame:
        """One row per candidate: #, behaviour, start and end (s), who drew it, agreed, status."""
        rows = [
            {
                "#": k + 1,
                "behaviour": behaviour(c.behaviour).label,
                "start (s)": round(c.start_s - self.t0, 2),
                "end (s)": round(c.end_s - self.t0, 2),
                "from": ", ".join(c.annotators),
                "agreed": "✔" if c.agreed else "✖",
                "status": self.status_of(c),
            }
            for k, c in enumerate(self.candidates)
        ]
        return pd.DataFrame(
            rows, columns=["#", "behaviour", "start (s)", "end (s)", "from", "agreed", "status"]
        )

    def figure(self):
        lanes = {f"{who} (blind)": segs for who, segs in sorted(self.passes.items())}
        lanes[f"labels v{self.labels.version}"] = self.labels.segments
        return lanes_figure(lanes, self.t0, self.recording.duration_s)

    def decide(
        self, index: int, action: str, reviewer: str, start=None, end=None, behaviour_name=None
    ) -> str:
        """Record ``action`` on candidate ``index`` (1-based, as the table); returns the status.

        For ``fix``, ``start``/``end`` (s from the first frame) and ``behaviour_name`` give the
        corrected segment. Raises :class:`neme.errors.NemeError` subclasses with the reason.
        """
        try:
            c = self.candidates[int(index) - 1]
        except (TypeError, ValueError, IndexError):
            raise ReviewTabError(
                f"no candidate #{index}: select one of the {len(self.candidates)} in the table"
            ) from None
        seg = None
        if action == "fix":
            try:
                seg = Segment(float(start) + self.t0, float(end) + self.t0, str(behaviour_name))
            except (TypeError, ValueError) as e:
                raise ReviewTabError(f"the fixed segment is not valid: {e}") from None
        st = decide(self.store, c, action, reviewer=reviewer,
                    expected_version=self.labels.version, segment=seg, t0=self.t0)  # fmt: skip
        return f"✔ {st.message}: saved v{st.version} by {st.author}"


class ReviewTabError(NemeError, ValueError):
    """A review asked of the tab with a missing or wrong field."""


@dataclass
class _ReviewTab:
    view: ReviewView | None = None
    pair: str | None = None
    selected: int | None = None

    def __deepcopy__(self, memo):  # Gradio copies states per session; a view is re-read
        return _ReviewTab()


def build_review_tab(data: DataRoot, author, recording, is_viewer=lambda request: False) -> None:
    """The "Review" tab, inside an open ``gr.Tabs``: ``author`` is the page's name field (the
    reviewer, unless logged in), ``recording`` the Annotate tab's recording (shown first);
    ``is_viewer(request)``: a viewer's decisions are refused."""
    ids = data.ids()
    with gr.Tab("Review") as tab:
        state = gr.State(_ReviewTab())
        with gr.Row():
            rec = gr.Dropdown(ids, value=ids[0] if ids else None, label="Recording",
                              elem_id="neme-review-recording", scale=3)  # fmt: skip
            tol = gr.Number(ONSET_TOLERANCE_S, label="onset tolerance (s)", minimum=0,
                            elem_id="neme-review-tolerance", scale=1)  # fmt: skip
            pair = gr.Dropdown([], label="annotators compared", elem_id="neme-review-pair",
                               scale=2)  # fmt: skip
            refresh = gr.Button("Refresh", size="sm", scale=0)
        summary = gr.Markdown("", elem_id="neme-agreement-summary")
        lanes = gr.Plot(label="blind passes and labels", elem_id="neme-passes-plot")
        table = gr.Dataframe(None, label="agreement per behaviour (frame-level kappa: this "
                             "behaviour or not)", interactive=False, elem_id="neme-agreement")  # fmt: skip
        cands = gr.Dataframe(None, label="review candidates (select one)", interactive=False,
                             max_height=260, elem_id="neme-candidates")  # fmt: skip
        with gr.Row():
            index = gr.Number(label="#", precision=0, interactive=False,
                              elem_id="neme-review-index")  # fmt: skip
            start = gr.Number(label="start (s)", elem_id="neme-review-start")
            end = gr.Number(label="end (s)", elem_id="neme-review-end")
            beh = gr.Dropdown([(b.label, b.name) for b in BEHAVIOURS], label="behaviour",
                              elem_id="neme-review-behaviour")  # fmt: skip
        with gr.Row():
            accept = gr.Button("Accept", size="sm", variant="primary", elem_id="neme-accept")
            fix = gr.Button("Fix (save the fields)", size="sm", elem_id="neme-fix")
            reject = gr.Button("Reject", size="sm", variant="stop", elem_id="neme-reject")
        status = gr.Markdown("", elem_id="neme-review-status")

    outputs = [state, rec, pair, summary, lanes, table, cands, index, start, end, beh]

    def render(rid, tolerance, chosen, t: _ReviewTab, keep_selection: bool = False):
        if not rid or rid not in data.ids():
            return (t, gr.update(choices=data.ids()), gr.update(choices=[], value=None),
                    "no recording", None, None, None, None, None, None, None)  # fmt: skip
        try:
            tolerance = float(tolerance)
        except (TypeError, ValueError):
            tolerance = ONSET_TOLERANCE_S
        v = ReviewView(data, rid, max(tolerance, 0.0))
        t.view = v
        t.pair = chosen if chosen in v.pairs else (v.pairs[0] if v.pairs else None)
        sel = t.selected if keep_selection else None
        t.selected = sel if sel is not None and sel <= len(v.candidates) else None
        c = v.candidates[t.selected - 1] if t.selected else None
        return (
            t,
            gr.update(choices=data.ids(), value=rid),
            gr.update(choices=v.pairs, value=t.pair),
            v.summary(),
            v.figure(),
            v.agreement_table(t.pair),
            v.candidates_table(),
            t.selected,
            None if c is None else round(c.start_s - v.t0, 3),
            None if c is None else round(c.end_s - v.t0, 3),
            None if c is None else c.behaviour,
        )

    def on_tab(current, rid, tolerance, chosen, t):
        """On opening the tab: the recording the Annotate tab has open."""
        return render(current or rid, tolerance, chosen, t)

    tab.select(on_tab, [recording, rec, tol, pair, state], outputs)
    for ev in (rec.input, tol.submit, pair.input, refresh.click):
        ev(render, [rec, tol, pair, state], outputs)

    def on_select(t: _ReviewTab, evt: gr.SelectData):
        if t.view is None or evt.index is None:
            return t, *[gr.skip()] * 4
        row = evt.index[0] if isinstance(evt.index, list | tuple) else evt.index
        if not 0 <= int(row) < len(t.view.candidates):
            return t, *[gr.skip()] * 4
        t.selected = int(row) + 1
        c = t.view.candidates[int(row)]
        return (t, t.selected, round(c.start_s - t.view.t0, 3), round(c.end_s - t.view.t0, 3),
                c.behaviour)  # fmt: skip

    cands.select(on_select, [state], [state, index, start, end, beh])

    def action(kind: str):
        def handler(rid, tolerance, chosen, name, idx, a, b, bname, t, request: gr.Request):
            reviewer = request.username or (name or "").strip()
            if t.view is None:
                return "✖ open a recording first", *render(rid, tolerance, chosen, t)
            if is_viewer(request):
                return (f"✖ refused: {reviewer} may look, not decide (a viewer)",
                        *render(rid, tolerance, chosen, t, keep_selection=True))  # fmt: skip
            try:
                msg = t.view.decide(idx, kind, reviewer, a, b, bname)
            except LabelConflictError as e:
                msg = f"⚠ not saved: {e}"
            except (NemeError, LabelError) as e:
                msg = f"✖ not saved: {e}"
            return msg, *render(rid, tolerance, chosen, t, keep_selection=True)

        return handler

    for button, kind in ((accept, "accept"), (fix, "fix"), (reject, "reject")):
        button.click(
            action(kind),
            [rec, tol, pair, author, index, start, end, beh, state],
            [status, *outputs],
        )
