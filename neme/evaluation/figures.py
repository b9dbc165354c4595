"""Plotly figures of policy evaluation, each a pure function of library results.

Example:
    >>> from neme.evaluation.figures import mf1_bars
    >>> fig = mf1_bars({"xbg epoch_08": {"wave": 71.0, "shake": 64.5, "pick": 80.0,
    ...                                  "still": 90.0, "average": 76.4},
    ...                 "xbg_rgb epoch_05": {"wave": 62.0, "shake": 70.0, "pick": 75.5,
    ...                                      "still": 88.0, "average": 73.9}})
    >>> [bar.name for bar in fig.data], list(fig.data[0].y)
    (['xbg epoch_08', 'xbg_rgb epoch_05'], [71.0, 64.5, 80.0, 90.0, 76.4])

- :func:`probabilities_figure`: NeME's per-frame probabilities (:class:`neme.classifier.predict.Predictions`)
  over time, one line per behaviour in its colour, with segment lanes (ground truth, suggestions)
  underneath; long recordings are min/max decimated per line (:func:`minmax_indices`).
- :func:`mf1_bars`: per-class meta-F1 of several policies or checkpoints, grouped bars.
- :func:`dtw_alignment_figure`: one keypoint's DTW alignment (:class:`neme.evaluation.dtw.Alignment`): the
  accumulated cost matrix with the warping path, and the predicted and teleoperated coordinates
  with the matched frames joined.
- :func:`model_selection_figure`: the paper's figure 1 (:func:`neme.evaluation.report.figure1`) with chosen
  checkpoints marked.
- :func:`study_scatter`, :func:`study_figure1`, :func:`interval_figure`: the evaluator study
  (:mod:`neme.evaluation.study`): a criterion against SR over every checkpoint, figure 1 of one
  policy with the SR's Wilson band and a criterion's pick, a metric with its interval per scope.
- :func:`policy_comparison_table`: table 2 (:func:`neme.evaluation.report.table2`) as an HTML fragment whose
  style applies to itself only (to embed in a page).

Times on the x axis are seconds since the recording's first frame.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from neme.behaviours import BEHAVIOURS, behaviour
from neme.classifier.evaluate import TABLE2_CLASSES
from neme.evaluation.scoring import ALL, AVERAGE
from neme.plot import FigureError, minmax_indices
from neme.recording import Segment

if TYPE_CHECKING:  # pragma: no cover
    from neme.classifier.predict import Predictions
    from neme.evaluation.dtw import Alignment
    from neme.evaluation.scoring import PolicyScores

#: The classes of :func:`mf1_bars` by default: the paper's table 2 and their average.
MF1_CLASSES: tuple[str, ...] = (*TABLE2_CLASSES, AVERAGE)
_AXES = ("x", "y", "z")
_MAX_LINKS = 150  # matched-frame lines drawn per coordinate in the alignment figure
_NORMALISED = {"frames": "per frame", "path_length": "per path cell", "none": "total"}


# ------------------------------------------------------------------------------ probabilities


def _lanes(segments) -> dict[str, list[Segment]]:
    if segments is None:
        return {}
    if isinstance(segments, Mapping):
        return {str(k): list(v) for k, v in segments.items()}
    return {"ground truth": list(segments)}


def _lane_traces(lanes: Mapping[str, Sequence[Segment]], t0: float) -> list[go.Scatter]:
    """One filled trace per (lane, behaviour): its segments as rectangles around the lane's row."""
    traces = []
    for row, (lane, segs) in enumerate(lanes.items()):
        by_name: dict[str, list[Segment]] = {}
        for s in segs:
            by_name.setdefault(s.behaviour, []).append(s)
        for name, group in by_name.items():
            b = behaviour(name)
            start = np.array([s.start_s for s in group]) - t0
            end = np.array([s.end_s for s in group]) - t0
            nan = np.full(len(group), np.nan)
            x = np.stack([start, end, end, start, start, nan], axis=1).ravel()
            y = np.tile([row - 0.4, row - 0.4, row + 0.4, row + 0.4, row - 0.4, np.nan], len(group))
            traces.append(
                go.Scatter(
                    x=x,
                    y=y,
                    mode="lines",
                    fill="toself",
                    fillcolor=b.colour,
                    line={"width": 0, "color": b.colour},
                    name=f"{lane}: {b.label}",
                    legendgroup=b.name,
                    showlegend=False,
                    hoveron="fills",
                    hoverinfo="name",
                )
            )
    return traces


def lanes_figure(
    lanes: Mapping[str, Sequence[Segment]], t0: float, duration_s: float, title: str = ""
) -> go.Figure:
    """Segments of several annotations, one lane each (top to bottom in the given order),
    coloured by behaviour, over seconds from ``t0`` (e.g. two blind passes and the labels).

    >>> from neme.recording import Segment
    >>> f = lanes_figure({"ana": [Segment(1, 3, "wave")], "bob": []}, 0.0, 10.0)
    >>> list(f.layout.yaxis.ticktext)  # bottom to top
    ['bob', 'ana']
    """
    names = list(lanes)
    rows = {n: lanes[n] for n in reversed(names)}  # the first lane on top
    fig = go.Figure(_lane_traces(rows, t0))
    used = {s.behaviour for segs in lanes.values() for s in segs}
    for b in BEHAVIOURS:  # a legend of the behaviours drawn
        if b.name in used:
            fig.add_trace(
                go.Scatter(x=[None], y=[None], mode="markers", name=b.label,
                           marker={"color": b.colour, "size": 10, "symbol": "square"})
            )  # fmt: skip
    fig.update_layout(
        title={"text": title} if title else None,
        height=90 + 34 * max(len(names), 1),
        margin={"l": 10, "r": 10, "t": 40 if title else 10, "b": 40},
        legend={"orientation": "h", "y": -0.35 if len(names) < 3 else -0.2},
        xaxis={"title": "time (s from the first frame)", "range": [0, duration_s]},
        yaxis={
            "tickvals": list(range(len(names))),
            "ticktext": list(reversed(names)),
            "range": [-0.6, len(names) - 0.4],
            "fixedrange": True,
        },
    )
    return fig


def probabilities_figure(
    predictions: Predictions,
    segments: Sequence[Segment] | Mapping[str, Sequence[Segment]] | None = None,
    *,
    max_points: int = 4000,
    title: str | None = None,
) -> go.Figure:
    """NeME's probabilities over time: one line per behaviour, segment lanes underneath.

    Example:
        >>> from neme.classifier.predict import Predictions
        >>> p = np.full((50, 7), 1 / 7, dtype=np.float32)
        >>> preds = Predictions(100 + np.arange(50) / 10.0, p, ("wave", "shake", "pick", "walk",
        ...                     "pick_walk", "still", "pick_still"), recording_id="s01_session1")
        >>> fig = probabilities_figure(preds, [Segment(101.0, 102.5, "wave")])
        >>> len(fig.data), fig.data[0].name                   # 7 lines and one lane trace
        (8, 'Handwave')

    Args:
        predictions: from :meth:`neme.classifier.predict.Predictor.predict_recording`.
        segments: segments on the recording's clock: one list (the lane ``"ground truth"``) or
            lane name -> list (e.g. ground truth and NeME suggestions); None for no lanes.
        max_points: points per line at most; longer recordings are min/max decimated per
            behaviour (:func:`minmax_indices`), so every peak is kept.
        title: default the recording id and the checkpoint's name.
    """
    t = np.asarray(predictions.timestamps, dtype=np.float64)
    p = np.asarray(predictions.probabilities)
    if p.ndim != 2 or p.shape != (len(t), len(predictions.classes)):
        raise FigureError(
            f"probabilities of shape {p.shape} do not match {len(t)} timestamps and "
            f"{len(predictions.classes)} classes"
        )
    if len(t) == 0:
        raise FigureError("the predictions have no frames")
    t0 = float(t[0])
    lanes = _lanes(segments)
    if lanes:
        fig = make_subplots(
            rows=2, cols=1, shared_xaxes=True, row_heights=[0.8, 0.2], vertical_spacing=0.04
        )
        where = {"row": 1, "col": 1}
    else:
        fig, where = go.Figure(), {}
    idx = minmax_indices(p, max_points)
    x = t - t0
    for k, name in enumerate(predictions.classes):
        b = behaviour(name)
        rows = idx[:, k]
        fig.add_trace(
            go.Scattergl(
                x=x[rows],
                y=p[rows, k],
                mode="lines",
                name=b.label,
                legendgroup=b.name,
                line={"color": b.colour, "width": 1.5},
                hovertemplate=f"{b.label}: %{{y:.2f}} at %{{x:.1f}} s<extra></extra>",
            ),
            **where,
        )
    for trace in _lane_traces(lanes, t0):
        fig.add_trace(trace, row=2, col=1)
    checkpoint = (predictions.checkpoint or {}).get("name", "NeME")
    fig.update_layout(
        title=title or f"{predictions.recording_id or 'recording'}: {checkpoint} probabilities",
        template="plotly_white",
        height=460,
        legend={"orientation": "h", "y": -0.15},
        margin={"l": 60, "r": 20, "t": 60, "b": 40},
    )
    if lanes:
        fig.update_yaxes(title_text="probability", range=[0, 1.02], row=1, col=1)
        fig.update_yaxes(
            tickvals=list(range(len(lanes))),
            ticktext=list(lanes),
            range=[-0.6, len(lanes) - 0.4],
            fixedrange=True,
            row=2,
            col=1,
        )
        fig.update_xaxes(title_text="time (s)", row=2, col=1)
    else:
        fig.update_layout(
            yaxis={"title": "probability", "range": [0, 1.02]}, xaxis={"title": "time (s)"}
        )
    return fig


# ------------------------------------------------------------------------------ mF1 bars


def _class_label(name: str) -> str:
    return {AVERAGE: "Average", ALL: "All classes"}.get(name) or behaviour(name).label


def _value(entry, name: str, measure: str) -> float:
    if isinstance(entry, pd.DataFrame):
        entry = entry[measure]
    v = entry.get(name) if hasattr(entry, "get") else None
    return math.nan if v is None or pd.isna(v) else float(v)


#: One colour per compared policy, in order (A, B, ...): the bars here and the robots in 3D.
POLICY_COLOURS: tuple[str, ...] = ("#ff8c00", "#00aabe", "#a050e6", "#3cb44b", "#e63296", "#326ef0")
POLICY_COLOUR_NAMES: tuple[str, ...] = ("orange", "teal", "purple", "green", "pink", "blue")


def mf1_bars(
    scores: Mapping[str, pd.Series | pd.DataFrame | Mapping[str, float | None]],
    classes: Sequence[str] = MF1_CLASSES,
    *,
    measure: str = "mF1",
    title: str | None = None,
    colours: Sequence[str] = POLICY_COLOURS,
) -> go.Figure:
    """Grouped bars of a measure per class, one bar group per class and one colour per entry.

    Example:
        >>> fig = mf1_bars({"a": {"wave": 50.0, "shake": None}, "b": {"wave": 60.0, "shake": 70.0}},
        ...                classes=["wave", "shake"])
        >>> list(fig.data[0].x), list(fig.data[0].text)
        (['Handwave', 'Handshake'], ['50.0', '–'])

    Args:
        scores: legend name (e.g. ``"xbg epoch_08"``) -> behaviour -> value in percent: a
            ``PolicyScores.at(ck)["mF1"]`` Series, a mapping, or the ``PolicyScores.at(ck)``
            frame itself (its ``measure`` column is read). A class without a value (None, NaN,
            absent) gets no bar and the text ``–``.
        classes: behaviour names, ``"average"`` (table 2's four classes) or ``"all"``.
        measure: the column read from a frame (``"mF1"`` or ``"mA"``), also the axis title.
        colours: the entries' colours, in order (default :data:`POLICY_COLOURS`, as the
            compared robots are drawn in 3D).

    Raises:
        FigureError: no entries.
    """
    if not scores:
        raise FigureError("mf1_bars needs at least one entry to draw")
    labels = [_class_label(c) for c in classes]
    fig = go.Figure()
    for k, (name, entry) in enumerate(scores.items()):
        values = [_value(entry, c, measure) for c in classes]
        fig.add_trace(
            go.Bar(
                name=str(name),
                marker={"color": colours[k % len(colours)]},
                x=labels,
                y=values,
                text=["–" if math.isnan(v) else f"{v:.1f}" for v in values],
                textposition="outside",
                cliponaxis=False,
                hovertemplate=(f"{html.escape(str(name))}<br>%{{x}}: %{{y:.1f}} %<extra></extra>"),
            )
        )
    fig.update_layout(
        barmode="group",
        template="plotly_white",
        height=420,
        title=title or f"{measure} per class (%)",
        yaxis={"title": f"{measure} (%)", "range": [0, 108]},
        legend={"orientation": "h", "y": -0.15},
        margin={"l": 60, "r": 20, "t": 60, "b": 40},
    )
    return fig


# ------------------------------------------------------------------------------ DTW alignment


def _keypoint_track(name: str, kp: np.ndarray, frames: int) -> np.ndarray:
    arr = np.asarray(kp, dtype=np.float64)
    if arr.shape != (frames, 3):
        raise FigureError(
            f"{name} has shape {arr.shape}; the alignment expects ({frames}, 3) "
            "positions of one keypoint [m]"
        )
    return arr


def dtw_alignment_figure(
    alignment: Alignment,
    pred_kp: np.ndarray,
    ref_kp: np.ndarray,
    *,
    title: str | None = None,
    keypoint_name: str = "",
    max_cells: int = 250_000,
) -> go.Figure:
    """One keypoint's DTW: the accumulated cost with the warping path, and the aligned curves.

    Example:
        >>> from neme.evaluation.dtw import alignment
        >>> ref = np.stack([np.sin(np.arange(30) / 5.0)] * 3, axis=1) * 0.1
        >>> pred = ref[np.r_[0, 0, 0, np.arange(27)]]        # three frames late
        >>> al = alignment(pred, ref)
        >>> fig = dtw_alignment_figure(al, pred, ref, keypoint_name="l_hand_palm")
        >>> fig.data[0].z.shape, len(fig.data[1].x) == len(al.path)
        ((30, 30), True)

    Left: ``alignment.accumulated`` (rows: predicted frames, columns: teleoperated frames; empty
    outside a band) with ``alignment.path`` drawn on it. Right: the x, y and z coordinates of
    the predicted (solid) and teleoperated (dashed) keypoint against the frame index, grey
    lines joining frames the path matches (at most 150 per coordinate, evenly along the path).
    The title gives the normalised DTW, the cost and the path length, in the conventions' unit.

    Args:
        alignment: from :func:`neme.evaluation.dtw.alignment`.
        pred_kp, ref_kp: the keypoint's positions (T, 3) and (T', 3) in metres, as aligned.
        title: prefix of the title (e.g. the policy, checkpoint and chunk).
        keypoint_name: the keypoint's frame name.
        max_cells: a larger cost matrix is drawn every k-th row and column (the axes keep frame
            numbers); the path is always drawn whole.

    Raises:
        FigureError: keypoint arrays whose lengths differ from the alignment's matrix.
    """
    acc = np.asarray(alignment.accumulated, dtype=np.float64)
    T, Tr = acc.shape
    pred = _keypoint_track("pred_kp", pred_kp, T)
    ref = _keypoint_track("ref_kp", ref_kp, Tr)
    conv = alignment.conventions
    unit, scale = conv.unit, conv.scale
    path = alignment.path_array
    step = max(1, math.ceil(math.sqrt(T * Tr / max(1, max_cells))))
    z = np.where(np.isfinite(acc), acc, np.nan)[::step, ::step]
    fig = make_subplots(
        rows=3,
        cols=2,
        column_widths=[0.46, 0.54],
        horizontal_spacing=0.14,
        vertical_spacing=0.06,
        shared_xaxes=False,
        specs=[[{"rowspan": 3}, {}], [None, {}], [None, {}]],
    )
    fig.add_trace(
        go.Heatmap(
            z=z,
            x=np.arange(Tr)[::step],
            y=np.arange(T)[::step],
            colorscale="Viridis",
            name="accumulated cost",
            colorbar={"title": {"text": unit}, "x": 0.40, "len": 0.9},
            hovertemplate=(
                "pred %{y}, ref %{x}: %{z:.3g} " + unit + "<extra>accumulated cost</extra>"
            ),
        ),
        row=1,
        col=1,
    )
    fig.add_trace(
        go.Scatter(
            x=path[:, 1],
            y=path[:, 0],
            mode="lines",
            name="warping path",
            line={"color": "#d62728", "width": 2},
            hovertemplate="pred %{y} ↔ ref %{x}<extra>warping path</extra>",
        ),
        row=1,
        col=1,
    )
    links = path[np.unique(np.linspace(0, len(path) - 1, min(len(path), _MAX_LINKS)).astype(int))]
    for c, axis in enumerate(_AXES):
        row = c + 1
        yp, yr = pred[:, c] * scale, ref[:, c] * scale
        nan = np.full(len(links), np.nan)
        fig.add_trace(
            go.Scatter(
                x=np.stack([links[:, 0], links[:, 1], nan], 1).ravel(),
                y=np.stack([yp[links[:, 0]], yr[links[:, 1]], nan], 1).ravel(),
                mode="lines",
                line={"color": "rgba(120,120,120,0.35)", "width": 1},
                hoverinfo="skip",
                showlegend=False,
                name=f"matches {axis}",
            ),
            row=row,
            col=2,
        )
        for name, values, line in (
            ("predicted", yp, {"color": "#1f77b4"}),
            ("teleoperated", yr, {"color": "#ff7f0e", "dash": "dash"}),
        ):
            fig.add_trace(
                go.Scatter(
                    x=np.arange(len(values)),
                    y=values,
                    mode="lines",
                    name=name,
                    legendgroup=name,
                    showlegend=c == 0,
                    line=line,
                ),
                row=row,
                col=2,
            )
        fig.update_yaxes(title_text=f"{axis} ({unit})", row=row, col=2)
    fig.update_xaxes(title_text="teleoperated frame", row=1, col=1)
    fig.update_yaxes(title_text="predicted frame", row=1, col=1)
    fig.update_xaxes(title_text="frame", row=3, col=2)
    head = " · ".join(part for part in (title, keypoint_name) if part)
    summary = (
        f"DTW {alignment.normalised:.3g} {unit} {_NORMALISED.get(conv.normalisation, '')}"
        f" (cost {alignment.cost:.3g} {unit}, path {len(path)} cells"
        + (f", band {conv.band}" if conv.band is not None else "")
        + ")"
    )
    fig.update_layout(  # two lines: the title fits however narrow the figure is drawn
        title={
            "text": f"{head}<br><sub>{summary}</sub>" if head else summary,
            "font": {"size": 14},
        },
        template="plotly_white",
        height=540,
        legend={"orientation": "h", "y": -0.12},
        margin={"l": 60, "r": 20, "t": 80, "b": 40},
    )
    return fig


# ------------------------------------------------------------------------------ figure 1, table 2


def _checkpoint_x(table: pd.DataFrame, checkpoint: str) -> float:
    """The x of ``checkpoint`` in :func:`neme.evaluation.report.criteria_figure` (epoch, else position)."""
    names = list(table["checkpoint"].astype(str))
    if checkpoint not in names:
        raise FigureError(
            f"no checkpoint {checkpoint!r} in the table; checkpoints: {', '.join(names)}"
        )
    i = names.index(checkpoint)
    if "epoch" in table and table["epoch"].notna().all():
        return float(table["epoch"].iloc[i])
    return float(i + 1)


def model_selection_figure(
    scores: PolicyScores, success: pd.DataFrame | None = None, checkpoints: Sequence[str] = ()
) -> go.Figure:
    """The paper's figure 1 of one policy (:func:`neme.evaluation.report.figure1`), checkpoints marked.

    Example:
        >>> # fig = model_selection_figure(scores, None, ["epoch_08"])   # a dotted line at epoch 8

    Each of ``checkpoints`` gets a dotted vertical line labelled with its name.

    Raises:
        FigureError: a checkpoint the scores do not have.
    """
    from neme.evaluation.report import figure1, selection_table

    fig = figure1(scores, success)
    table = selection_table(scores, success)
    for ck in dict.fromkeys(checkpoints):
        fig.add_vline(
            x=_checkpoint_x(table, ck),
            line={"dash": "dot", "color": "#444", "width": 1},
            annotation_text=ck,
            annotation_position="top",
        )
    return fig


_DIGITS = {"mA": 1, "mF1": 1, "D": 2, "S": 1}


def _cell(v, digits: int) -> str:
    return "–" if v is None or pd.isna(v) else f"{v:.{digits}f}"


def policy_comparison_table(
    t2: pd.DataFrame,
    notes: Sequence[str] = (),
    *,
    unit: str = "cm",
    s_legend: str = "S: success rate (%)",
) -> str:
    """Table 2 (:func:`neme.evaluation.report.table2`) as an HTML fragment styled only within itself.

    Example:
        >>> cols = pd.MultiIndex.from_tuples([("Handwave", "mF1"), ("Handwave", "S")])
        >>> t2 = pd.DataFrame([[71.25, np.nan]], columns=cols,
        ...                   index=pd.MultiIndex.from_tuples([("xbg", "epoch_08")]))
        >>> "<td>71.2</td><td>–</td>" in policy_comparison_table(t2)
        True

    The fragment is a ``<div class="neme-table2">`` with a two-level header (class, measure),
    one row per (policy, checkpoint), the legend of the measures (D in ``unit``, that of the
    scores' DTW conventions; S as ``s_legend`` says, naming its source:
    :func:`neme.evaluation.report.sr_legend`) and ``notes`` below.
    """
    classes = list(dict.fromkeys(c for c, _ in t2.columns))
    head1 = "".join(
        f'<th colspan="{sum(1 for cc, _ in t2.columns if cc == c)}">{html.escape(c)}</th>'
        for c in classes
    )
    head2 = "".join(f"<th>{html.escape(m)}</th>" for _, m in t2.columns)
    body = []
    for (policy, ck), row in t2.iterrows():
        cells = "".join(f"<td>{_cell(row[col], _DIGITS.get(col[1], 2))}</td>" for col in t2.columns)
        body.append(
            f"<tr><th>{html.escape(str(policy))}</th><td>{html.escape(str(ck))}</td>{cells}</tr>"
        )
    foot = "".join(f"<p>{html.escape(n)}</p>" for n in notes)
    style = (
        ".neme-table2 table{border-collapse:collapse;font-family:sans-serif}"
        ".neme-table2 td,.neme-table2 th{border:1px solid #ccc;padding:3px 7px;text-align:right}"
        ".neme-table2 p{font-size:0.85em;margin:4px 0}"
    )
    return (
        f'<div class="neme-table2"><style>{style}</style><table><thead>'
        f"<tr><th rowspan='2'>policy</th><th rowspan='2'>checkpoint</th>{head1}</tr>"
        f"<tr>{head2}</tr></thead><tbody>{''.join(body)}</tbody></table>"
        "<p>mA: meta-accuracy (recall of the class, %), mF1: meta-F1 (%), D: DTW on the 21 "
        f"body points ({html.escape(unit)} per keypoint and time step), "
        f"{html.escape(s_legend)}.</p>"
        f"{foot}</div>"
    )


# ----------------------------------------------------------------------------- the study

_PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")


def study_scatter(study, criterion: str) -> go.Figure:
    """A criterion against SR over every checkpoint of the study, one trace per policy.

    Example:
        >>> # study_scatter(study, "mF1").write_html("scatter_mF1.html")

    x is the criterion's value (table-2 average), y the SR (percent) with its 95% Wilson
    interval as error bars; the hover names the checkpoint. The title gives the criterion's
    Spearman across the zoo (or within the only policy) with its interval.

    Raises:
        FigureError: a criterion the study did not judge.
    """
    from neme.evaluation.study import ZOO

    if criterion not in study.present:
        raise FigureError(
            f"the study has no criterion {criterion!r}; it has {', '.join(study.present)}"
        )
    fig = go.Figure()
    for k, (policy, df) in enumerate(study.table.groupby("policy", sort=False)):
        df = df[df[criterion].notna()]
        fig.add_trace(
            go.Scatter(
                x=df[criterion].to_numpy(float),
                y=df["sr"].to_numpy(float),
                mode="markers",
                name=str(policy),
                marker={"color": _PALETTE[k % len(_PALETTE)], "size": 9},
                error_y={
                    "type": "data",
                    "symmetric": False,
                    "array": (df["wilson_hi"] - df["sr"]).to_numpy(float),
                    "arrayminus": (df["sr"] - df["wilson_lo"]).to_numpy(float),
                    "thickness": 1,
                },
                text=list(df["checkpoint"].astype(str)),
                hovertemplate="%{text}: "
                + criterion
                + " %{x:.4g}, SR %{y:.1f}%<extra>"
                + str(policy)
                + "</extra>",
            )
        )
    scope = ZOO if ZOO in study.meta.get("scopes", []) else study.meta["scopes"][0]
    row = study.scope(scope).loc[criterion]
    better = "lower" if row["direction"] == "lower" else "higher"
    fig.update_layout(
        title=f"{criterion} ({better} is better) against SR; Spearman ({scope}) "
        f"{row['spearman']:.2f} [{row['spearman_lo']:.2f}, {row['spearman_hi']:.2f}]",
        xaxis={"title": criterion},
        yaxis={"title": "success rate (%), 95% Wilson interval"},
        template="plotly_white",
        height=460,
    )
    return fig


def study_figure1(study, policy: str, criterion: str | None = None) -> go.Figure:
    """Figure 1 of one policy in the study: the criteria over its checkpoints and the SR with
    its 95% Wilson band (:func:`neme.evaluation.report.criteria_figure`), and, with
    ``criterion``, that criterion's pick marked by a dotted line (its curve added on an axis of
    its own when figure 1 does not draw it).

    Example:
        >>> # study_figure1(study, "xbg", "p_intended")

    Raises:
        FigureError: a policy or criterion the study does not have.
    """
    from neme.evaluation.report import criteria_figure
    from neme.evaluation.selection import CRITERIA, pick

    table = study.table[study.table["policy"] == policy].reset_index(drop=True)
    if table.empty:
        known = ", ".join(dict.fromkeys(study.table["policy"]))
        raise FigureError(f"the study has no policy {policy!r}; it has {known}")
    if criterion is not None and criterion not in study.present:
        raise FigureError(
            f"the study has no criterion {criterion!r}; it has {', '.join(study.present)}"
        )
    source = str(table["source"].iloc[0]) if "source" in table and table["source"].iloc[0] else None
    shown = table.assign(sr_lower=table["wilson_lo"], sr_upper=table["wilson_hi"])
    shown = shown.drop(columns=[c for c in ("sr_std",) if c in shown.columns])
    fig = criteria_figure(shown, f"{policy}: criteria over checkpoints", sr_source=source)
    for trace in fig.data:
        if trace.name == "SR band (sr_lower to sr_upper)":
            trace.name = "SR 95% Wilson interval"
    if criterion is None or table[criterion].isna().all():
        return fig
    values = table[criterion].to_numpy(float)
    i = pick(values, study.scope(policy).loc[criterion, "direction"])
    x = (
        table["epoch"].to_numpy(float)
        if table["epoch"].notna().all()
        else np.arange(1, len(table) + 1)
    )
    if criterion not in CRITERIA:
        fig.add_trace(
            go.Scatter(
                x=x,
                y=values,
                mode="lines+markers",
                name=criterion,
                yaxis="y4",
                line={"color": "#9467bd", "dash": "dash"},
                text=list(table["checkpoint"].astype(str)),
                hovertemplate="%{text}: %{y:.4g}<extra>" + criterion + "</extra>",
            )
        )
        fig.update_layout(
            yaxis4={
                "title": criterion,
                "overlaying": "y",
                "side": "left",
                "anchor": "free",
                "position": 0.0,
                "showgrid": False,
                "visible": False,
            }  # fmt: skip
        )
    fig.add_vline(
        x=float(x[i]),
        line={"dash": "dot", "color": "#9467bd", "width": 2},
        annotation_text=f"{criterion} picks {table['checkpoint'].iloc[i]}",
        annotation_position="top",
    )
    fig.update_layout(title=f"{policy}: criteria over checkpoints; {criterion}'s pick marked")
    return fig


def interval_figure(study, metric: str) -> go.Figure:
    """One metric of the study with its interval (a forest plot): criteria on the y axis, one
    trace per scope (each policy, then the zoo), the point value with its bootstrap interval.

    Example:
        >>> # interval_figure(study, "spearman").write_html("intervals_spearman.html")

    For ``within_share`` (a share of replicates, no interval) the points only.

    Raises:
        FigureError: an unknown metric.
    """
    from neme.evaluation.study import LABELS, METRICS

    if metric not in METRICS:
        raise FigureError(f"unknown metric {metric!r}; known: {', '.join(METRICS)}")
    fig = go.Figure()
    criteria = list(dict.fromkeys(study.agreement["criterion"]))
    scopes = study.meta.get("scopes", [])
    for k, scope in enumerate(scopes):
        df = study.scope(scope).reindex(criteria)
        y = np.arange(len(criteria)) + (k - (len(scopes) - 1) / 2) * 0.8 / max(len(scopes), 1)
        value = df[metric].to_numpy(float)
        if metric == "within_share":
            error = None
        else:
            error = {
                "type": "data",
                "symmetric": False,
                "array": df[f"{metric}_hi"].to_numpy(float) - value,
                "arrayminus": value - df[f"{metric}_lo"].to_numpy(float),
            }
        fig.add_trace(
            go.Scatter(
                x=value,
                y=y,
                mode="markers",
                name=scope if scope != "zoo" else "zoo (all policies)",
                marker={"symbol": "diamond" if scope == "zoo" else "circle", "size": 9},
                error_x=error,
                text=criteria,
                hovertemplate="%{text}: %{x:.3g}<extra>" + scope + "</extra>",
            )
        )
    better = METRICS[metric]
    fig.update_layout(
        title=f"{LABELS[metric]} of each criterion ({better} is better), with 95% intervals",
        xaxis={"title": LABELS[metric]},
        yaxis={
            "tickmode": "array",
            "tickvals": list(range(len(criteria))),
            "ticktext": criteria,
            "autorange": "reversed",
        },  # fmt: skip
        template="plotly_white",
        height=max(320, 60 + 36 * len(criteria)),
    )
    return fig


__all__ = [
    "MF1_CLASSES",
    "FigureError",
    "minmax_indices",
    "probabilities_figure",
    "mf1_bars",
    "dtw_alignment_figure",
    "model_selection_figure",
    "policy_comparison_table",
    "study_scatter",
    "study_figure1",
    "interval_figure",
]
