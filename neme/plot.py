"""Interactive plots of recordings: joint channels grouped, segments as coloured bands.

Example:
    >>> from neme.plot import recording_figure           # doctest: +SKIP
    >>> fig = recording_figure(rec)                      # doctest: +SKIP
    >>> fig.write_html("rec.html", include_plotlyjs=True)  # doctest: +SKIP

The figure is self-contained (plotly.js inlined), so it opens offline.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from neme.behaviours import behaviour
from neme.recording import Recording, Segment

#: The joint groups of the timeline: (title, channel, column names or None for all).
GROUPS: tuple[tuple[str, str, tuple[str, ...] | None], ...] = (
    ("Neck / head (rad)", "joints", ("neck_pitch", "neck_roll", "neck_yaw", "camera_tilt")),
    ("Torso (rad)", "joints", ("torso_pitch", "torso_roll", "torso_yaw")),
    (
        "Left arm (rad)",
        "joints",
        tuple(
            f"l_{j}"
            for j in (
                "shoulder_pitch",
                "shoulder_roll",
                "shoulder_yaw",
                "elbow",
                "wrist_roll",
                "wrist_pitch",
                "wrist_yaw",
            )
        ),
    ),
    (
        "Right arm (rad)",
        "joints",
        tuple(
            f"r_{j}"
            for j in (
                "shoulder_pitch",
                "shoulder_roll",
                "shoulder_yaw",
                "elbow",
                "wrist_roll",
                "wrist_pitch",
                "wrist_yaw",
            )
        ),
    ),
    ("Walking command", "walking", None),
    ("Motor currents (A)", "currents", None),
)


def decimate_for_display(
    t: np.ndarray, y: np.ndarray, max_points: int
) -> tuple[np.ndarray, np.ndarray]:
    """Min/max decimation: at most ``max_points`` samples per column, keeping the envelope.

    Each bucket of consecutive samples contributes its minimum and its maximum (in time order),
    so peaks survive while the number of points drawn stays at screen resolution.

    >>> t = np.arange(10_000) / 10.0
    >>> td, yd = decimate_for_display(t, np.sin(t)[:, None], 1000)
    >>> len(td) <= 1000, float(yd.max()) > 0.999
    (True, True)
    """
    n = len(t)
    if n <= max_points:
        return t, y
    buckets = max(1, max_points // 2)
    edges = np.linspace(0, n, buckets + 1).astype(int)
    size = np.diff(edges)
    idx_min = np.empty((buckets, y.shape[1]), int)
    idx_max = np.empty_like(idx_min)
    starts = edges[:-1]
    for width in np.unique(size):  # few distinct widths: vectorised per width
        sel = np.flatnonzero(size == width)
        rows = starts[sel, None] + np.arange(width)[None, :]
        block = y[rows]  # (b, width, D)
        idx_min[sel] = starts[sel, None] + block.argmin(axis=1)
        idx_max[sel] = starts[sel, None] + block.argmax(axis=1)
    # Per column the min and max indices differ; use the column-0 order for time and gather values.
    first = np.minimum(idx_min[:, 0], idx_max[:, 0])
    second = np.maximum(idx_min[:, 0], idx_max[:, 0])
    order = np.stack([first, second], axis=1).ravel()
    lo = np.stack([np.minimum(idx_min, idx_max), np.maximum(idx_min, idx_max)], axis=1).reshape(
        -1, y.shape[1]
    )
    vals = np.take_along_axis(y, lo, axis=0)
    return t[order], vals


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
        td, yd = decimate_for_display(t, data, max_points)
        for k, name in enumerate(names):
            fig.add_trace(
                go.Scattergl(
                    x=td,
                    y=yd[:, k],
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
