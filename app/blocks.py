"""The page: annotation timeline, 3D view, NeME overlay, policy comparison (Gradio Blocks).

Example:
    >>> from app.blocks import build_blocks      # used by app.main.create_app
    >>> # demo = build_blocks(DataRoot("data/demo"), SceneManager(), static_prefix="/neme-static")

Layout: a left column with tabs (**Annotate**: recording list, timeline with segment and
suggestion tracks, segment editing, NeME suggestions, probabilities, where to look next
(:mod:`app.look_next`), a blind pass of one's own; **Compare policies**: two
policy checkpoints side by side: mF1 bars, table 2, figure 1 of each, DTW alignment of a chunk,
and which criterion predicts SR: a criterion's pick on policy A's figure 1, the agreement table;
**Summary**: the stakeholder's screen, the winning checkpoint and why, exported as one HTML
file (:mod:`app.summary`); **Review**: blind passes compared and reviewed into the labels
(:mod:`app.review`); **Bench replays**: any benched trial in 3D with the referee's verdict,
:mod:`app.bench`)
and, on the right, the 3D view of this tab's own scene, the camera panel (the recording's
camera frame at the cursor, :mod:`app.camera`, hidden without a camera; scrubbing it moves the
cursor and the robot) and the page's transport controls (the only ones: the scene has no panel
of its own). The time cursor is shared: moving it on the
timeline poses the robot; playing or stepping moves the timeline's cursor (the page polls its
scene's ``/scene-state/<key>``, four times a second while it plays, twice otherwise: no Gradio
event per tick). The page's address names the recording open (``?recording=ID``,
and ``&blind=1`` for a blind pass):
a reload reopens it, and a link opens it for someone else; without one, a fresh page opens the
recording its user opened last.
Below the title, a line says how far a bench run has come (:mod:`app.progress`); while one is
going on, a second timer polls it every few seconds and draws table 2 and figure 1 of the
comparison again when a trial log has changed (a checkpoint landed).

Everything shown is computed by the library and the app modules (:mod:`app.annotate`,
:mod:`app.evaluate`, :mod:`app.scene`, :mod:`app.timeline`); the handlers here only route
events. Recordings, checkpoints and policies are chosen from lists (ids), never typed paths.
"""

from __future__ import annotations

import html
import logging
from collections.abc import Sequence

import gradio as gr
import pandas as pd

from app import look_next
from app.annotate import AnnotationSession
from app.bench import BenchReplays, build_bench_tab, show_replay
from app.catalog import DataRoot
from app.evaluate import EvaluationData, chunks_display, summary_display
from app.progress import BenchJob, bench_status
from app.proxy import scene_src
from app.review import build_review_tab
from app.scene import HUMAN_COLOUR, SceneLimitError, SceneManager
from app.summary import StakeholderData, build_summary_tab
from app.timeline import (
    cursor_payload,
    encode_props,
    make_timeline,
    parse_event,
    segments_payload,
    timeline_payload,
    timeline_update,
    view_payload,
)
from neme.behaviours import BEHAVIOURS, behaviour
from neme.errors import NemeError
from neme.evaluation.figures import POLICY_COLOUR_NAMES, POLICY_COLOURS

log = logging.getLogger(__name__)

SPEEDS = ("0.25", "0.5", "1", "2", "4")
CSS = """
#neme-status {font-family: monospace; font-size: 0.9em}
#neme-scene iframe {width: 100%; height: min(520px, calc(100vh - 250px)); border: 0; border-radius: 6px}
#neme-table2 {overflow-x: auto !important; max-width: 100%}
/* in sight while the fields, suggestions or the DTW alignment below are used: the 3D view's
   column and the timeline (its lanes fit the window's height, the labels lane last) */
.gradio-container {overflow: clip !important}  /* hidden made it a scroll box: no sticky */
#neme-view-col {position: sticky; top: 4px; align-self: flex-start; max-height: 100vh; overflow-y: auto}
#timeline {position: sticky; top: 0; z-index: 20; background: var(--background-fill-primary)}
/* the camera panel (app/static/camera.js); with a camera the 3D view gives it room */
#neme-camera[hidden] {display: none !important}
#neme-camera .nc-head {display: flex; gap: 8px; align-items: center; font-size: 12px; margin: 2px 0}
#neme-camera .nc-title {font-weight: 600}
#neme-camera .nc-caption {margin-left: auto; font-variant-numeric: tabular-nums; opacity: 0.8}
#neme-camera .nc-image {display: block; width: 100%; height: min(280px, calc(34vh - 40px));
                        object-fit: contain; background: #111; border-radius: 4px}
#neme-camera .nc-controls {display: flex; gap: 6px; align-items: center}
#neme-camera .nc-controls button {border: 1px solid var(--border-color-primary); border-radius: 4px;
                                  padding: 0 8px; background: var(--background-fill-secondary)}
#neme-camera .nc-scrub {flex: 1}
#neme-camera .nc-notes {font-size: 11px; color: #b45309}
#neme-view-col:has(#neme-camera:not([hidden])) #neme-scene iframe {height: min(340px, calc(50vh - 150px))}
"""


class _Tab:
    """What one browser tab remembers besides its annotation session (kept in gr.State)."""

    def __init__(self) -> None:
        self.view: tuple[float, float] | None = None
        self.width_px = 1200
        self.lanes: list[str] | None = None
        self.selected: int | None = None
        self.last_frame = -1
        self.info_key: tuple | None = None
        self.compare: dict | None = None
        self.probabilities = None  # NeME Predictions of the open recording, once asked
        self.regions: list = []  # "where to look next" regions of the open recording

    def __deepcopy__(self, memo):
        return _Tab()


def _compare_notes(out: dict) -> str:
    """What the comparison's note says: who is where in 3D, then the notes of ``out``."""
    legend = (
        f"3D: teleoperated (centre), **{out['a']['label']}** and "
        f"**{out['b']['label']}** beside it, on {out['recording_id']}."
    )
    classes = (
        "mF1 and table 2 cover the four behaviours of the paper's table 2 (Handwave, "
        "Handshake, Payload reception, Standstill) and their average. As in the paper, the "
        "walking behaviours are left out: the policies drive the upper body's joints, the legs "
        "follow a walking command, so the legs' positions in a rollout are unknown."
    )
    return "  \n".join([legend, classes, *(out.get("notes") or [])])


def bounds_error(index, start, end, segments: int) -> str | None:
    """Why the selected segment's fields cannot be applied as typed (None: they can).

    >>> bounds_error(0, 40, 30, 2)
    'start 40 s is not before end 30 s: nothing was saved'
    >>> bounds_error(0, None, 30, 2), bounds_error(None, 1, 2, 2)
    ('start is empty: type the start in seconds', 'select a segment first (click it, or a row of the table)')
    >>> bounds_error(1, 10, 12.5, 2) is None
    True
    """
    if index is None or not 0 <= int(index) < segments:
        return "select a segment first (click it, or a row of the table)"
    for name, v in (("start", start), ("end", end)):
        if v is None or (isinstance(v, float) and v != v):
            return f"{name} is empty: type the {name} in seconds"
    if float(start) >= float(end):
        return f"start {start:g} s is not before end {end:g} s: nothing was saved"
    return None


def scene_legend_html(policies: Sequence[tuple[str, str]] = ()) -> str:
    """The 3D view's legend: the teleoperated robot, the human, each compared policy in the
    colour its bars have (``policies``: (label, hex colour)).

    >>> "#ff8c00" in scene_legend_html([("xbg epoch_03", "#ff8c00")])
    True
    """
    human = "#{:02x}{:02x}{:02x}".format(*HUMAN_COLOUR)
    items = [("teleoperated (the recording)", "#b4b4b4"), ("human", human), *policies]
    return "".join(
        f'<span class="neme-key" style="margin-right:14px;white-space:nowrap">'
        f'<span style="display:inline-block;width:11px;height:11px;border-radius:2px;'
        f'background:{c};margin-right:4px;vertical-align:-1px"></span>{html.escape(n)}</span>'
        for n, c in items
    )


def _choices(data: DataRoot) -> list[tuple[str, str]]:
    out = []
    for e in data.recordings():
        if e.duration_s is None or "cannot be read" in e.problem:  # the table says why
            out.append((f"{e.id} (⚠ cannot be read)", e.id))
            continue
        flag = ", ⚠ labels cannot be read" if e.problem else ""
        out.append((f"{e.id} ({e.duration_s / 60:.1f} min, {e.progress:.0%} labelled{flag})", e.id))
    return out


def _try_open(
    data: DataRoot,
    s: AnnotationSession,
    rec_id: str,
    name: str,
    gt: bool,
    blind: bool,
    read_only: bool = False,
):
    """Open ``rec_id`` in ``s``; None, or why it cannot be opened (``s`` is left as it was)."""
    try:
        s.open(data, rec_id, name, start_from_ground_truth=gt, blind=blind, read_only=read_only)
    except NemeError as e:
        log.warning("cannot open %s: %s", rec_id, e)
        return f"cannot open {rec_id}: {e}"
    return None


def _segment_rows(session: AnnotationSession) -> pd.DataFrame:
    p = session.as_payload()
    rows = [
        {
            "#": s["index"] + 1,  # as the timeline's hint counts them ("Segment 1")
            "behaviour": behaviour(s["behaviour"]).label,  # as the rest of the page names them
            "start (s)": round(s["start"], 2),
            "end (s)": round(s["end"], 2),
            "source": s["source"],
            "author": s["author"],
        }
        for s in p["segments"]
    ]
    return pd.DataFrame(
        rows, columns=["#", "behaviour", "start (s)", "end (s)", "source", "author"]
    )


def _status(session: AnnotationSession) -> str:
    kind = session.status_kind
    icon = {"saved": "✔", "conflict": "⚠", "refused": "✖", "error": "✖"}.get(kind, "•")
    return f"{icon} {session.status}"


def build_blocks(
    data: DataRoot,
    scenes: SceneManager,
    *,
    static_prefix: str | None = None,
    scene_host: str | None = None,
    bench: BenchJob | None = None,
    role_of=None,
) -> gr.Blocks:
    """The Gradio page for ``data`` (see the module docstring); ``scene_host``: see
    :func:`app.proxy.scene_src`; ``bench``: the background bench whose progress is shown;
    ``role_of``: a logged-in user's role (:mod:`app.accounts`: ``viewer`` sessions edit
    nothing), None without a login."""

    def viewer(request) -> bool:
        return role_of is not None and role_of(getattr(request, "username", None)) == "viewer"

    evaluation = EvaluationData(data.workspace)
    ids = data.ids()
    neme_names = [n for n, _ in data.neme_checkpoints()]
    policies = evaluation.policies()

    bench_replays = BenchReplays(data.workspace)

    def show_bench_trial(request: gr.Request, policy: str, checkpoint: str, trial_id: str):
        """Replay a bench trial in this tab's 3D view, playing (the Summary tab's buttons)."""
        r = bench_replays.replay(policy, checkpoint, trial_id)
        robot, _ = scenes.robot_for(r.recording.meta.robot)
        scene = scenes.view_of(request.session_hash)
        show_replay(scene, r, robot=robot)
        scene.play()

    with gr.Blocks(title="NeME workbench") as demo:
        session = gr.State(AnnotationSession())
        tab = gr.State(_Tab())
        gr.Markdown("## NeME workbench")
        bench_line = gr.Markdown(bench_status(evaluation.workspace, bench), elem_id="neme-bench")
        with gr.Row():
            with gr.Column(scale=3):
                with gr.Tabs():
                    with gr.Tab("Annotate") as annotate_tab:
                        with gr.Row():
                            recording = gr.Dropdown(
                                _choices(data),
                                value=ids[0] if ids else None,
                                label="Recording",
                                scale=3,
                                elem_id="neme-recording",
                            )
                            author = gr.Textbox(
                                value="annotator", label="Your name", scale=1, elem_id="neme-author"
                            )
                            from_gt = gr.Checkbox(False, label="Start from ground truth")
                            blind = gr.Checkbox(
                                False,
                                label="Blind pass (my own labels; no one else's shown)",
                                elem_id="neme-blind",
                            )
                        status = gr.Markdown("", elem_id="neme-status")
                        timeline = make_timeline("timeline", static_base=static_prefix, camera=True)
                        with gr.Row():
                            undo = gr.Button("Undo", size="sm")
                            redo = gr.Button("Redo", size="sm")
                            reload_btn = gr.Button("Reload theirs", size="sm", visible=False)
                            overwrite_btn = gr.Button(
                                "Save mine over theirs", size="sm", visible=False
                            )
                        with gr.Accordion("Selected segment", open=True):
                            with gr.Row():
                                sel_index = gr.Number(
                                    label="#",
                                    precision=0,
                                    interactive=False,
                                    elem_id="neme-sel-index",
                                )
                                sel_start = gr.Number(label="start (s)", elem_id="neme-sel-start")
                                sel_end = gr.Number(label="end (s)", elem_id="neme-sel-end")
                                sel_behaviour = gr.Dropdown(
                                    [(b.label, b.name) for b in BEHAVIOURS], label="behaviour"
                                )
                            sel_error = gr.Markdown("", elem_id="neme-sel-error")
                            with gr.Row():
                                apply_btn = gr.Button("Apply", size="sm")
                                split_btn = gr.Button("Split at cursor", size="sm")
                                merge_btn = gr.Button("Merge with next", size="sm")
                                delete_btn = gr.Button("Delete", size="sm", variant="stop")
                        segments_table = gr.Dataframe(
                            None,
                            label="Segments",
                            interactive=False,
                            elem_id="neme-segments",
                            max_height=240,
                        )
                        with gr.Accordion("NeME suggestions", open=False):
                            with gr.Row():
                                neme_pick = gr.Dropdown(
                                    neme_names,
                                    value=neme_names[0] if neme_names else None,
                                    label="NeME checkpoint",
                                )
                                min_conf = gr.Slider(
                                    0, 1, value=0.0, step=0.05, label="minimum confidence"
                                )
                                suggest_btn = gr.Button("Suggest", size="sm")
                                accept_all = gr.Button("Accept all", size="sm")
                                accept_view = gr.Button("Accept in view", size="sm")
                            probabilities = gr.Plot(label="NeME probabilities over time")
                        with gr.Accordion("Where to look next", open=False):
                            with gr.Row():
                                next_score = gr.Dropdown(
                                    list(look_next.SCORE_CHOICES),
                                    value="attention",
                                    label="rank by (with the NeME checkpoint above)",
                                    elem_id="neme-next-score",
                                )
                                next_btn = gr.Button("Rank", size="sm", elem_id="neme-next-rank")
                            next_regions = gr.Dataframe(
                                None,
                                label="this recording: regions of 10 s (select one to go there)",
                                interactive=False,
                                max_height=240,
                                elem_id="neme-next-regions",
                            )
                            next_recordings = gr.Dataframe(
                                None,
                                label="all recordings (select one to open it)",
                                interactive=False,
                                max_height=240,
                                elem_id="neme-next-recordings",
                            )
                        with gr.Row():
                            export_json = gr.DownloadButton("Export JSON", size="sm")
                            export_csv = gr.DownloadButton("Export CSV", size="sm")
                        recordings_table = gr.Dataframe(
                            data.table(),
                            label="Recordings",
                            interactive=False,
                            max_height=200,
                            elem_id="neme-recordings",
                        )
                    with gr.Tab("Compare policies"):
                        with gr.Row():
                            pol_a = gr.Dropdown(
                                policies,
                                value=policies[0] if policies else None,
                                label="Policy A",
                                elem_id="neme-policy-a",
                            )
                            ck_a = gr.Dropdown([], label="Checkpoint A", elem_id="neme-ck-a")
                            pol_b = gr.Dropdown(
                                policies,
                                value=policies[-1] if policies else None,
                                label="Policy B",
                                elem_id="neme-policy-b",
                            )
                            ck_b = gr.Dropdown([], label="Checkpoint B", elem_id="neme-ck-b")
                        with gr.Row():
                            cmp_recording = gr.Dropdown(
                                evaluation.recordings() if policies else [],
                                label="Test recording (3D)",
                            )
                            compare_btn = gr.Button(
                                "Compare", variant="primary", elem_id="neme-compare"
                            )
                        cmp_notes = gr.Markdown("", elem_id="neme-compare-notes")
                        mf1_plot = gr.Plot(label="per-class mF1", elem_id="neme-mf1")
                        table2_html = gr.HTML(elem_id="neme-table2")
                        summary = gr.Dataframe(
                            summary_display(None),
                            label="summary (table-2 averages)",
                            interactive=False,
                            elem_id="neme-summary",
                        )
                        with gr.Row():
                            fig1_a = gr.Plot(label="Policy A over epochs", elem_id="neme-fig1-a")
                            fig1_b = gr.Plot(label="Policy B over epochs")
                        with gr.Accordion("Which criterion predicts SR", open=False):
                            study_criterion = gr.Dropdown(
                                [], label="criterion", elem_id="neme-study-criterion"
                            )
                            study_plot = gr.Plot(
                                label="Policy A: figure 1, the criterion's pick",
                                elem_id="neme-study-plot",
                            )
                            study_html = gr.HTML(elem_id="neme-study")
                        with gr.Accordion("DTW alignment of a chunk", open=False):
                            with gr.Row():
                                dtw_side = gr.Radio(["A", "B"], value="A", label="policy")
                                keypoint = gr.Dropdown(
                                    evaluation.keypoints() if policies else [],
                                    value=(evaluation.keypoints() or [None])[-1]
                                    if policies
                                    else None,
                                    label="keypoint",
                                )
                            chunks_table = gr.Dataframe(
                                chunks_display([]),
                                label="chunks: the ground-truth segments (select one)",
                                interactive=False,
                                max_height=200,
                                elem_id="neme-chunks",
                            )
                            alignment_plot = gr.Plot(label="alignment", elem_id="neme-alignment")
                    build_summary_tab(StakeholderData(evaluation), show_bench_trial)
                    build_review_tab(data, author, recording, viewer)
                    build_bench_tab(demo, data, scenes, static_prefix=static_prefix)
            with gr.Column(scale=2, elem_id="neme-view-col"):
                scene_html = gr.HTML("<p>starting the 3D view…</p>", elem_id="neme-scene")
                scene_legend = gr.HTML(scene_legend_html(), elem_id="neme-scene-legend")
                # the camera panel: drawn by camera.js, hidden when the recording has no camera
                gr.HTML('<div id="neme-camera" hidden></div>', elem_id="neme-camera-box")
                with gr.Row():
                    play = gr.Button("▶ Play", size="sm", elem_id="neme-play")
                    pause = gr.Button("❚❚ Pause", size="sm", elem_id="neme-pause")
                    back = gr.Button("◀ frame", size="sm", elem_id="neme-back")
                    fwd = gr.Button("frame ▶", size="sm", elem_id="neme-fwd")
                with gr.Row():
                    speed = gr.Dropdown(list(SPEEDS), value="1", label="speed")
                    prev_seg = gr.Button("« segment", size="sm")
                    next_seg = gr.Button("segment »", size="sm")
                trail = gr.Slider(0, 10, value=0, step=0.5, label="hand trails (s)")
                # the line under the view: written by the page as it follows its scene
                gr.Markdown("", elem_id="neme-frame")

        # --- helpers --------------------------------------------------------------------
        def scene_for(request: gr.Request):
            """The tab's scene; with every 3D view of the server in use, a stand-in that draws
            nothing (the page annotates without a view and says why)."""
            return scenes.view_of(request.session_hash)

        def show(request: gr.Request, rec):
            """Load ``rec`` into the tab's scene, drawn with the description of its robot."""
            robot, why = scenes.robot_for(rec.meta.robot)
            log.info("3D view of %s: %s", rec.meta.id, why)
            scene = scene_for(request)
            scene.load(rec, robot=robot)
            scene.set_legend([])
            return scene

        def annotation_outputs(
            s: AnnotationSession, t: _Tab, *, full: bool = False, ack=None, field_error: str = ""
        ):
            """Timeline update, status, table, conflict buttons, selected-segment fields, the
            fields' error, the export buttons' files."""
            if not s.is_open:
                return (
                    gr.skip(),
                    "no recording open",
                    None,
                    gr.update(visible=False),
                    gr.update(visible=False),
                    None,
                    None,
                    None,
                    None,
                    "",
                    None,
                    None,
                )
            if full:
                rec = data.read(s.recording_id)
                payload = timeline_payload(
                    rec,
                    s.segments,
                    suggestions=s.suggestions or None,
                    probabilities=t.probabilities,
                    view=t.view,
                    width_px=t.width_px,
                    visible_groups=t.lanes,
                    selected=t.selected,
                    unsaved=s.unsaved(),
                )
                update = timeline_update(payload)
            else:
                update = timeline_update(
                    {
                        "segments": segments_payload(
                            s.segments, t0=s.t0, selected=t.selected, ack=ack, unsaved=s.unsaved()
                        )
                    }
                )
            conflict = s.status_kind == "conflict"
            sel = t.selected if t.selected is not None and t.selected < len(s.segments) else None
            seg = s.as_payload()["segments"][sel] if sel is not None else None
            return (
                update,
                _status(s),
                _segment_rows(s),
                gr.update(visible=conflict),
                gr.update(visible=conflict),
                None if sel is None else sel + 1,  # counted from 1, as the timeline's hint
                None if seg is None else round(seg["start"], 3),
                None if seg is None else round(seg["end"], 3),
                None if seg is None else seg["behaviour"],
                f"**{field_error}**" if field_error else "",
                # the download buttons hold the current labels: a click downloads them at once
                s.export("json"),
                s.export("csv"),
            )

        ann_outputs = [
            timeline,
            status,
            segments_table,
            reload_btn,
            overwrite_btn,
            sel_index,
            sel_start,
            sel_end,
            sel_behaviour,
            sel_error,
            export_json,
            export_csv,
        ]

        # --- page load: this tab's scene and the recording of the URL, or this user's last ------
        last_opened: dict[str, str] = {}  # user -> the recording they last opened (this server)

        def on_load(rec_id, name, gt, bl, s, t, request: gr.Request):
            try:  # started before the iframe loads (viser retries only with focus)
                scenes.get(request.session_hash)
                key = scenes.key(request.session_hash)
            except SceneLimitError as e:
                key = None
                iframe = (
                    f'<p id="neme-no-scene">⚠ No 3D view for this page: {html.escape(str(e))}.</p>'
                )
            if key is not None:
                src = scene_src(
                    key,
                    request.headers.get("host", ""),
                    scene_host=scene_host,
                    scheme=request.headers.get("x-forwarded-proto", request.url.scheme),
                )
                iframe = (
                    f'<div data-neme-cursor-endpoint="/scene-cursor/{key}">'
                    f'<iframe src="{html.escape(src)}" title="3D view" allow="fullscreen" '
                    'referrerpolicy="no-referrer"></iframe></div>'
                )
            if request.username:
                name = request.username
                scenes.set_owner(request.session_hash, request.username)
            # the listing as it is now (labels saved since the server started), not as it was
            entries = data.recordings()
            ids_now = [e.id for e in entries]
            readable = [e.id for e in entries
                        if e.duration_s is not None and "cannot be read" not in e.problem]  # fmt: skip
            wanted = request.query_params.get("recording") or last_opened.get(name)
            rec_id = wanted if wanted in ids_now else (readable[0] if readable else None)
            bl = request.query_params.get("blind", "") in ("1", "true", "yes")
            problem = None
            for candidate in dict.fromkeys([rec_id, *readable]) if rec_id else ():
                why = _try_open(data, s, candidate, name, gt, bl, viewer(request))
                if why is None:
                    rec_id = candidate
                    break
                problem = problem or why  # the one asked for, then the next readable one
            if s.is_open:
                show(request, data.read(s.recording_id))
                last_opened[name] = s.recording_id
                t.selected = None
            listing = gr.update(choices=_choices(data), value=s.recording_id or rec_id)
            outs = list(annotation_outputs(s, t, full=True))
            if problem:
                outs[1] = f"✖ {problem}" + (f"; showing {s.recording_id}" if s.is_open else "")
            # logged in, the author is the login: the name field shows it and cannot change it
            who = gr.update(value=name, interactive=not request.username)
            return (iframe, who, listing, data.table(), bl, s, t, *outs)

        demo.load(
            on_load,
            [recording, author, from_gt, blind, session, tab],
            [scene_html, author, recording, recordings_table, blind, session, tab, *ann_outputs],
        )
        # the address names the recording open, to reload it or to share it
        recording.change(
            None,
            [recording],
            None,
            js="(v) => { if (v) { const u = new URL(window.location.href);"
            " u.searchParams.set('recording', v); history.replaceState(null, '', u); } }",
        )
        blind.change(  # and whether it is a blind pass
            None,
            [blind],
            None,
            js="(b) => { const u = new URL(window.location.href);"
            " if (b) u.searchParams.set('blind', '1'); else u.searchParams.delete('blind');"
            " history.replaceState(null, '', u); }",
        )

        def on_open(rec_id, name, gt, bl, s, t, request: gr.Request):
            if not rec_id:
                return (s, t, *annotation_outputs(s, t))
            name = request.username or name
            if bl and not name.strip():
                gr.Warning("a blind pass is an annotator's own: type your name first")
                bl = False
            problem = _try_open(data, s, rec_id, name, gt and not bl, bl, viewer(request))
            if problem:  # nothing changes but the message (and the list goes back)
                gr.Warning(problem)
                outs = list(annotation_outputs(s, t))
                outs[1] = f"✖ {problem}" + (
                    f"; still showing {s.recording_id}" if s.is_open else ""
                )
                return (s, t, *outs)
            last_opened[name] = rec_id
            t.view, t.selected, t.last_frame, t.probabilities = None, None, -1, None
            show(request, data.read(rec_id))
            return (s, t, *annotation_outputs(s, t, full=True))

        for changed in (recording.input, blind.input):
            changed(
                on_open,
                [recording, author, from_gt, blind, session, tab],
                [session, tab, *ann_outputs],
            )

        def on_annotate_tab(s, t, request: gr.Request):
            """Back on Annotate, the view shows the recording being labelled again (the
            comparison or a bench replay may have drawn other robots or another recording),
            and labels saved meanwhile (a review, another tab) are shown if nothing is unsaved."""
            if not s.is_open:
                return (gr.skip(), s, *[gr.skip()] * len(ann_outputs))
            moved_on = not s.dirty and s.store.load().version != s.version
            if moved_on:
                s.reload()
            scene = scenes.find(request.session_hash)
            legend = gr.skip()
            if scene is not None and (
                scene.recording_id != s.recording_id or len(scene.robots) > 1
            ):
                t_s = scene.time_s if scene.recording_id == s.recording_id else 0.0
                show(request, data.read(s.recording_id)).set_time(t_s)
                legend = scene_legend_html()
            outs = annotation_outputs(s, t) if moved_on else [gr.skip()] * len(ann_outputs)
            return (legend, s, *outs)

        annotate_tab.select(on_annotate_tab, [session, tab], [scene_legend, session, *ann_outputs])

        def on_author(name, s, t, request: gr.Request):
            # logged in, the author is the user; else the name as typed: an empty name makes
            # every edit refused (who made it is saved with it), never saved as the last name
            if not s.is_open:
                return (s, *[gr.skip()] * len(ann_outputs))
            who = request.username or name.strip()
            if s.blind and who and who != s.author:  # a blind pass is its annotator's own
                s.open(data, s.recording_id, who, blind=True, read_only=viewer(request))
                return (s, *annotation_outputs(s, t, full=True))
            s.author = who
            return (s, *[gr.skip()] * len(ann_outputs))

        author.change(on_author, [author, session, tab], [session, *ann_outputs])

        # --- timeline events ----------------------------------------------------------------
        def on_timeline(value, s, t, request: gr.Request):
            evt = parse_event(value)
            if evt is None or not s.is_open:
                return (s, t, *[gr.skip()] * len(ann_outputs))
            kind = evt.type
            if kind == "cursor":
                scene = scene_for(request)
                t.last_frame = scene.set_time(
                    evt.t_s, source="timeline"
                )  # no echo: the cursor stays put
                return (s, t, *[gr.skip()] * len(ann_outputs))
            if kind == "view":
                t.view, t.width_px, t.lanes = (
                    evt.view,
                    int(evt.width_px),
                    list(evt.lanes or []) or None,
                )
                rec = data.read(s.recording_id)
                update = timeline_update(
                    {
                        "view": view_payload(
                            rec,
                            suggestions=s.suggestions or None,
                            probabilities=t.probabilities,
                            view=t.view,
                            width_px=t.width_px,
                            visible_groups=t.lanes,
                        )
                    }
                )
                return (s, t, update, *[gr.skip()] * (len(ann_outputs) - 1))
            if kind == "select":
                t.selected = evt.index
            elif kind == "create":
                if s.add(evt.start_s, evt.end_s, evt.behaviour):
                    t.selected = s.segment_at((evt.start_s + evt.end_s) / 2)
            elif kind == "resize":
                s.set_bounds(evt.index, evt.start_s, evt.end_s)
            elif kind == "relabel":
                s.relabel(evt.index, evt.behaviour)
            elif kind == "delete":
                if s.delete(evt.index):
                    t.selected = None
            elif kind == "split":
                s.split(evt.index, evt.t_s)
            elif kind == "undo":
                s.undo()
            elif kind == "redo":
                s.redo()
            return (s, t, *annotation_outputs(s, t, ack=evt.seq))

        timeline.change(
            on_timeline,
            [timeline, session, tab],
            [session, tab, *ann_outputs],
            trigger_mode="multiple",
            show_progress="hidden",
        )

        # --- buttons and numeric fields -----------------------------------------------------
        def edit(op):
            def handler(s, t, shown, start, end, beh, request: gr.Request):
                error = ""
                idx = t.selected  # the selection this tab holds (the "#" field counts from 1)
                if s.is_open:
                    error = op(s, t, idx, start, end, beh, request) or ""
                return (s, t, *annotation_outputs(s, t, field_error=error))

            return handler

        def _apply(s, t, idx, start, end, beh, request):
            """The fields as typed, or an error shown beside them (nothing saved then)."""
            error = bounds_error(idx, start, end, len(s.segments))
            if error:
                return error
            i = int(idx)
            moved = s.set_bounds(i, float(start), float(end))
            if not moved and s.status_kind == "refused":
                return s.status
            if beh and i < len(s.segments) and s.segments[i].behaviour != beh:
                s.relabel(i, beh)
            return None

        def _split(s, t, idx, start, end, beh, request):
            if idx is not None:
                s.split(int(idx), scene_for(request).time_s)

        def _merge(s, t, idx, start, end, beh, request):
            if idx is not None and int(idx) + 1 < len(s.segments):
                s.merge(int(idx), int(idx) + 1)

        def _delete(s, t, idx, start, end, beh, request):
            if idx is not None and s.delete(int(idx)):
                t.selected = None

        edit_inputs = [session, tab, sel_index, sel_start, sel_end, sel_behaviour]
        for btn, op in (
            (apply_btn, _apply),
            (split_btn, _split),
            (merge_btn, _merge),
            (delete_btn, _delete),
            (undo, lambda s, *a: s.undo()),
            (redo, lambda s, *a: s.redo()),
            (reload_btn, lambda s, *a: s.reload()),
            (overwrite_btn, lambda s, *a: s.overwrite()),
        ):
            btn.click(edit(op), edit_inputs, [session, tab, *ann_outputs])

        def on_segment_row(s, t, evt: gr.SelectData):
            t.selected = int(evt.index[0])
            return (s, t, *annotation_outputs(s, t))

        segments_table.select(on_segment_row, [session, tab], [session, tab, *ann_outputs])

        # --- suggestions and probabilities --------------------------------------------------
        def on_suggest(name, conf, s, t):
            if not s.is_open or not name:
                return (s, t, gr.skip(), *annotation_outputs(s, t))
            s.suggest(name, min_confidence=float(conf))
            preds = data.predictions(s.recording_id, name)
            t.probabilities = preds
            if t.lanes is not None and "probabilities" not in t.lanes:
                t.lanes = [*t.lanes, "probabilities"]
            rec = data.read(s.recording_id)
            from neme.evaluation.figures import probabilities_figure

            fig = probabilities_figure(preds, {"labels": s.segments, "ground truth": rec.segments})
            return (s, t, fig, *annotation_outputs(s, t, full=True))

        suggest_btn.click(
            on_suggest,
            [neme_pick, min_conf, session, tab],
            [session, tab, probabilities, *ann_outputs],
        )

        def on_rank(name, score, s, t, progress=gr.Progress()):  # noqa: B008 (Gradio's way)
            if not name:
                gr.Warning("no NeME checkpoint in this data root: train one (neme train)")
                return t, None, None
            table = look_next.recordings_table(
                data, name, score, progress=lambda f, d: progress(f, desc=d)
            )
            t.regions = look_next.session_regions(data, s, name, score) if s.is_open else []
            return t, look_next.regions_table(t.regions, s.t0) if s.is_open else None, table

        next_btn.click(
            on_rank,
            [neme_pick, next_score, session, tab],
            [tab, next_regions, next_recordings],
        )

        def on_next_region(s, t, evt: gr.SelectData, request: gr.Request):
            row = evt.index[0] if isinstance(evt.index, list | tuple) else evt.index
            if not s.is_open or row is None or not 0 <= int(row) < len(t.regions):
                return (t, *[gr.skip()] * len(ann_outputs))
            r = t.regions[int(row)]
            a, b = r.start_s - s.t0, r.end_s - s.t0
            pad = 0.25 * (b - a)
            t.view = (max(a - pad, 0.0), b + pad)
            scene = scene_for(request)
            scene.pause()
            t.last_frame = scene.set_time(a)
            outs = list(annotation_outputs(s, t, full=True))
            outs[0]["cursor"] = encode_props({"cursor": cursor_payload(a, follow=False)})["cursor"]
            return (t, *outs)

        next_regions.select(on_next_region, [session, tab], [tab, *ann_outputs])

        def on_next_recording(name, gt, bl, s, t, evt: gr.SelectData, request: gr.Request):
            rid = (evt.row_value or [None])[0]
            if rid not in data.ids():
                return (gr.skip(), s, t, *[gr.skip()] * len(ann_outputs))
            t.regions = []
            return (
                rid,
                *on_open(rid, name, gt, bl, s, t, request),
            )

        next_recordings.select(
            on_next_recording,
            [author, from_gt, blind, session, tab],
            [recording, session, tab, *ann_outputs],
        )

        def on_accept(in_view):
            def handler(s, t):
                if s.is_open:
                    if in_view and t.view:
                        s.accept_suggestions(*t.view)
                    else:
                        s.accept_suggestions()
                return (s, t, *annotation_outputs(s, t))

            return handler

        accept_all.click(on_accept(False), [session, tab], [session, tab, *ann_outputs])
        accept_view.click(on_accept(True), [session, tab], [session, tab, *ann_outputs])

        # --- transport and the shared cursor ------------------------------------------------
        def transport(action):
            def handler(sp, request: gr.Request):
                scene = scene_for(request)
                if action == "play":
                    scene.play(float(sp))
                elif action == "pause":
                    scene.pause()
                else:
                    scene.step(action)

            return handler

        play.click(transport("play"), [speed], None, concurrency_limit=None)
        pause.click(transport("pause"), [speed], None, concurrency_limit=None)
        back.click(transport(-1), [speed], None, concurrency_limit=None)
        fwd.click(transport(1), [speed], None, concurrency_limit=None)

        def on_speed(sp, request: gr.Request):
            scene = scene_for(request)
            if scene.playing:
                scene.play(float(sp))

        speed.change(on_speed, [speed], None, concurrency_limit=None)

        def jump(direction):
            def handler(s, request: gr.Request):
                scene = scene_for(request)
                if not s.is_open or not s.segments:
                    return
                t_now = scene.time_s
                starts = [seg.start_s - s.t0 for seg in s.segments]
                later = [x for x in starts if x > t_now + 1e-6]
                earlier = [x for x in starts if x < t_now - 1e-6]
                target = (
                    (min(later) if later else None)
                    if direction > 0
                    else (max(earlier) if earlier else None)
                )
                if target is not None:
                    scene.pause()
                    scene.set_time(target)

            return handler

        prev_seg.click(jump(-1), [session], None, concurrency_limit=None)
        next_seg.click(jump(1), [session], None, concurrency_limit=None)

        def on_trail(sec, request: gr.Request):
            scene_for(request).set_trail(float(sec))

        trail.change(on_trail, [trail], None, concurrency_limit=None)

        # --- comparison ---------------------------------------------------------------------
        def checkpoints_of(policy):
            cks = evaluation.checkpoints(policy) if policy else []
            return gr.update(choices=cks, value=cks[-1] if cks else None)

        pol_a.change(checkpoints_of, [pol_a], [ck_a])
        pol_b.change(checkpoints_of, [pol_b], [ck_b])

        def on_compare(pa, ca, pb, cb, rid, t, request: gr.Request):
            if not (pa and ca and pb and cb):
                raise gr.Error("choose two policies and a checkpoint of each")
            out = evaluation.compare(pa, ca, pb, cb, rid or None)
            t.compare = out
            scene = show(request, evaluation.recording(out["recording_id"]))
            sides = [(out[k]["label"], POLICY_COLOURS[i]) for i, k in enumerate("ab")]
            for (label, colour), joints in zip(sides, (out["joints_a"], out["joints_b"])):
                rgb = tuple(int(colour[i : i + 2], 16) for i in (1, 3, 5))
                scene.add_robot(label, joints, colour=rgb)
            scene.set_legend(
                [(label, POLICY_COLOUR_NAMES[i]) for i, (label, _) in enumerate(sides)]
            )
            t.last_frame = -1
            chunks = chunks_display(evaluation.chunks(pa, ca, out["recording_id"]), out["dtw_unit"])
            return (
                t,
                out["mf1_figure"],
                out["table2_html"],
                summary_display(out["summary"], out["dtw_unit"]),
                out["figure1_a"],
                out["figure1_b"],
                chunks,
                _compare_notes(out),
                out["recording_id"],
                scene_legend_html(sides),
            )

        compare_btn.click(
            on_compare,
            [pol_a, ck_a, pol_b, ck_b, cmp_recording, tab],
            [
                tab,
                mf1_plot,
                table2_html,
                summary,
                fig1_a,
                fig1_b,
                chunks_table,
                cmp_notes,
                cmp_recording,
                scene_legend,
            ],
        )

        def on_chunk(side, kp, t, evt: gr.SelectData):
            if not t.compare:
                return gr.skip()
            s = t.compare["a" if side == "A" else "b"]
            return evaluation.alignment_figure(
                s["policy"], s["checkpoint"], t.compare["recording_id"], int(evt.index[0]), kp
            )

        chunks_table.select(on_chunk, [dtw_side, keypoint, tab], [alignment_plot])

        def on_side(side, t):
            if not t.compare:
                return gr.skip()
            s = t.compare["a" if side == "A" else "b"]
            chunks = evaluation.chunks(s["policy"], s["checkpoint"], t.compare["recording_id"])
            return chunks_display(chunks, t.compare["dtw_unit"])

        dtw_side.change(on_side, [dtw_side, tab], [chunks_table])

        # --- the study: which criterion predicts SR ------------------------------------------
        def on_study_choices(current):
            names = evaluation.study_criteria()
            value = current if current in names else ("mF1" if "mF1" in names else None)
            return gr.update(choices=names, value=value or (names[0] if names else None))

        def on_study_criterion(criterion, policy):
            if not (criterion and policy):
                return gr.skip(), gr.skip()
            view = evaluation.study_view(criterion, policy)
            notes = "".join(f"<p>{html.escape(n)}</p>" for n in view["notes"])
            return view["figure1"], notes + view["table_html"]

        compare_btn.click(on_study_choices, [study_criterion], [study_criterion])
        for source in (study_criterion, pol_a):
            source.change(on_study_criterion, [study_criterion, pol_a], [study_plot, study_html])

        # --- the background bench ---------------------------------------------------------
        def on_bench_tick(t):
            line = bench_status(evaluation.workspace, bench)
            out = t.compare
            if not out or out.get("success_version") == evaluation.success_version():
                return t, line, gr.skip(), gr.skip(), gr.skip(), gr.skip()
            a, b = out["a"], out["b"]
            out.update(
                evaluation.success_views(a["policy"], a["checkpoint"], b["policy"], b["checkpoint"])
            )
            return (
                t,
                line,
                out["table2_html"],
                out["figure1_a"],
                out["figure1_b"],
                _compare_notes(out),
            )

        demo.load(lambda: bench_status(evaluation.workspace, bench), None, [bench_line])
        gr.Timer(5, active=bench is not None or bool(bench_line.value)).tick(
            on_bench_tick,
            [tab],
            [tab, bench_line, table2_html, fig1_a, fig1_b, cmp_notes],
            concurrency_limit=None,
            show_progress="hidden",
        )
        demo.load(checkpoints_of, [pol_a], [ck_a])
        demo.load(checkpoints_of, [pol_b], [ck_b])
    # the page's handlers are not an API: none is listed in the API description, which Gradio
    # embeds even in the login page (with example values: every recording id and policy name)
    for fn in demo.fns.values():
        fn.api_visibility = "private"
    return demo
