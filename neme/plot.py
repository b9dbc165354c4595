"""Interactive plots of recordings: joint channels grouped, segments as coloured bands.

Example:
    >>> from neme.plot import recording_figure           # doctest: +SKIP
    >>> fig = recording_figure(rec)                      # doctest: +SKIP
    >>> fig.write_html("rec.html", include_plotlyjs=True)  # doctest: +SKIP

The figure is self-contained (plotly.js inlined), so it opens offline.
Long recordings are min/max decimated per line (:func:`minmax_indices`, also used by the
evaluation figures and the app's timeline), so every peak is drawn at its own time.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from neme.behaviours import behaviour
from neme.errors import NemeError
from neme.recording import (
    LEFT_ARM_JOINT_NAMES,
    NECK_JOINT_NAMES,
    RIGHT_ARM_JOINT_NAMES,
    TORSO_JOINT_NAMES,
    Recording,
    Segment,
)

#: The joint groups of the timeline: (title, channel, column names or None for all).
GROUPS: tuple[tuple[str, str, tuple[str, ...] | None], ...] = (
    ("Neck / head (rad)", "joints", NECK_JOINT_NAMES),
    ("Torso (rad)", "joints", TORSO_JOINT_NAMES),
    ("Left arm (rad)", "joints", LEFT_ARM_JOINT_NAMES),
    ("Right arm (rad)", "joints", RIGHT_ARM_JOINT_NAMES),
    ("Walking command", "walking", None),
    ("Motor currents (A)", "currents", None),
)


class FigureError(NemeError, ValueError):
    """Inputs a figure cannot be drawn from (shapes that disagree, nothing to draw)."""


def minmax_indices(y: np.ndarray, max_points: int) -> np.ndarray:
    """Per column, the indices of at most ``max_points`` samples keeping each bucket's extremes.

    Example:
        >>> y = np.sin(np.arange(100_000) / 50.0)[:, None]
        >>> idx = minmax_indices(y, 1000)
        >>> idx.shape[0] <= 1000, float(y[idx[:, 0], 0].max()) == float(y.max())
        (True, True)

    The first and last samples are kept (the line spans the whole recording); the others are
    cut into equal buckets, each giving its minimum and its maximum in time order, so every
    peak and trough survives. ``y`` (T,) or (T, D); the result is (n, D), non-decreasing down
    each column (all indices when T <= max_points).

    Raises:
        FigureError: ``max_points`` below 4.
    """
    arr = np.asarray(y)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise FigureError(f"minmax_indices takes (T,) or (T, D) values, not shape {arr.shape}")
    n, d = arr.shape
    if max_points < 4:
        raise FigureError(f"max_points must be at least 4, not {max_points}")
    if n <= max_points:
        return np.repeat(np.arange(n)[:, None], d, axis=1)
    inner = arr[1:-1]
    m = n - 2
    width = -(-m // ((max_points - 2) // 2))  # samples per bucket
    buckets = -(-m // width)
    pad = buckets * width - m  # the last bucket repeats its last sample
    padded = np.concatenate([inner, np.repeat(inner[-1:], pad, axis=0)]) if pad else inner
    blocks = padded.reshape(buckets, width, d)
    start = (1 + np.arange(buckets) * width)[:, None]
    lo = np.minimum(start + blocks.argmin(axis=1), n - 2)
    hi = np.minimum(start + blocks.argmax(axis=1), n - 2)
    pairs = np.stack([np.minimum(lo, hi), np.maximum(lo, hi)], axis=1).reshape(2 * buckets, d)
    return np.concatenate([np.zeros((1, d), int), pairs, np.full((1, d), n - 1)])


def recording_figure(
    rec: Recording,
    segments: Iterable[Segment] | None = None,
    *,
    max_points: int = 4000,
    title: str | None = None,
) -> go.Figure:
    """A plotly figure of ``rec``: one row per joint group, segments as bands in every row."""
    segs = list(rec.segments if segments is None else segments)
    groups = [g for g in GROUPS if g[1] in rec.channels]
    fig = make_subplots(
        rows=len(groups),
        cols=1,
        shared_xaxes=True,
        vertical_spacing=0.02,
        subplot_titles=[g[0] for g in groups],
    )
    t = rec.time
    t0 = rec.timestamps[0]
    for row, (_, chan, cols) in enumerate(groups, start=1):
        ch = rec.channels[chan]
        names = cols or ch.names
        data = np.stack([ch.column(c) for c in names], axis=1)
        idx = minmax_indices(data, max_points)
        for k, name in enumerate(names):
            fig.add_trace(
                go.Scattergl(
                    x=t[idx[:, k]],
                    y=data[idx[:, k], k],
                    name=name,
                    mode="lines",
                    line={"width": 1},
                    legendgroup=chan,
                    hovertemplate=f"{name}: %{{y:.3f}} at %{{x:.1f}} s<extra></extra>",
                ),
                row=row,
                col=1,
            )
    seen: set[str] = set()
    for s in segs:
        b = behaviour(s.behaviour)
        # one band per segment across all rows (the x axes are shared)
        fig.add_shape(
            type="rect",
            xref="x",
            yref="paper",
            x0=s.start_s - t0,
            x1=s.end_s - t0,
            y0=0,
            y1=1,
            fillcolor=b.colour,
            opacity=0.18,
            line_width=0,
            layer="below",
        )
        if b.name not in seen:  # one legend entry per behaviour
            seen.add(b.name)
            fig.add_trace(
                go.Scatter(
                    x=[None],
                    y=[None],
                    mode="markers",
                    name=b.label,
                    marker={"color": b.colour, "size": 10, "symbol": "square"},
                    legendgroup="behaviours",
                ),
                row=1,
                col=1,
            )
    fig.update_layout(
        height=180 * len(groups) + 120,
        hovermode="x unified",
        title=title
        or f"{rec.meta.id or 'recording'}: {rec.duration_s:.0f} s at {rec.rate_hz:g} Hz",
        margin={"l": 60, "r": 20, "t": 60, "b": 40},
    )
    fig.update_xaxes(title_text="time (s)", row=len(groups), col=1)
    fig.update_xaxes(rangeslider={"visible": True, "thickness": 0.04}, row=len(groups), col=1)
    return fig
