"""Behaviour labels in and out of standard formats: CSV, JSON, Label Studio, ELAN.

Example:
    >>> import os, tempfile
    >>> from neme.recording import Segment
    >>> from neme.io.interchange import read_labels, write_labels
    >>> folder = tempfile.mkdtemp()
    >>> segs = [Segment(1700000012.0, 1700000018.5, "wave", author="ana")]
    >>> p = write_labels(os.path.join(folder, "s01.eaf"), segs, t0=1700000000.0)
    >>> back = read_labels(p, t0=1700000000.0)
    >>> back[0].behaviour, back[0].start_s, back[0].author
    ('wave', 1700000012.0, 'ana')

Formats (``fmt=``; by default from the file name, see :func:`detect_format`):

============== =============================== ===========================================
``fmt``        file                            times
============== =============================== ===========================================
``csv``        ``*.csv`` (``labels_to_csv``)   seconds on the recording's clock
``json``       ``*.json`` (``labels_to_json``) seconds on the recording's clock
``labelstudio`` ``*.labelstudio.json``          seconds since the recording's first frame
``eaf``        ``*.eaf`` (ELAN, EAF 3.0)       milliseconds since the recording's first frame
============== =============================== ===========================================

The recording's first frame (``t0``, its first joint-state time) places relative times on the
recording's clock. It comes from ``t0=``, else from ``recording=`` (a :class:`Recording` or
its ``.mcap`` path), else from the origin the file itself records (NeME writes it in every
Label Studio and ELAN file), else the times are returned as they are in the file, as seconds
since the start. Writing a relative format needs ``t0`` or ``recording``.

Reading validates every segment: the behaviour must be known (names ``pick_walk`` and display
labels ``Pick + walk`` both work, case and spacing ignored), ``end > start``, no two segments
overlap, and, with a ``recording``, every segment lies within the recording (1 s of slack):
a file on another time base fails instead of landing elsewhere. Errors are
:class:`LabelFormatError` and name the file, the place in it (line, element, task) and the
value. Details of each format, with examples: ``data/README.md``.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any
from xml.parsers import expat

import numpy as np

from neme.behaviours import BEHAVIOURS, NAMES, UnknownBehaviourError, behaviour
from neme.io.atomic import TargetExistsError, atomic_file
from neme.io.labels import (
    LabelError,
    LabelState,
    LabelStore,
    check_overlaps,
    labels_to_csv,
    labels_to_json,
)
from neme.recording import Recording, RecordingError, Segment, now_iso

log = logging.getLogger(__name__)

__all__ = [
    "FORMATS",
    "LabelFormatError",
    "detect_format",
    "read_labels",
    "write_labels",
    "import_labels",
    "labelstudio_config",
    "labelstudio_series",
    "default_file_name",
]

FORMATS: tuple[str, ...] = ("csv", "json", "labelstudio", "eaf")
"""The label formats :func:`read_labels` and :func:`write_labels` know."""

#: Label Studio: the names of the labelling config's tags (see :func:`labelstudio_config`).
LS_FROM_NAME = "label"
LS_TO_NAME = "ts"
LS_TYPE = "timeserieslabels"
#: Label Studio: the task data key of the time-series CSV's URL, and its time column.
LS_CSV = "csv"
LS_TIME = "time"
#: Label Studio: the task data key of the provenance NeME exported (a list of segments).
LS_DATA_NEME = "neme_segments"
#: How close a segment's bounds must stay to the exported ones for their provenance to hold.
LS_RESOLUTION_S = 1e-3
#: ELAN: the tier, linguistic type and controlled vocabulary NeME writes.
EAF_TIER = "behaviour"
EAF_CV = "behaviours"
EAF_LANG = "und"
_EAF_LANG_DEF = "http://cdb.iso.org/lg/CDB-00130975-001"  # ELAN's "undetermined" language
_XSI = "http://www.w3.org/2001/XMLSchema-instance"
_EAF_XSD = "http://www.mpi.nl/tools/elan/EAFv3.0.xsd"
_EAF_CONSTRAINTS = {  # the four stereotypes every ELAN document declares
    "Time_Subdivision": "Time subdivision of parent annotation's time interval, no time gaps "
    "allowed within this interval",
    "Symbolic_Subdivision": "Symbolic subdivision of a parent annotation. Annotations refering "
    "to the same parent are ordered",
    "Symbolic_Association": "1-1 association with a parent annotation",
    "Included_In": "Time alignable annotations within the parent annotation's time interval, "
    "gaps are allowed",
}
_PROP_T0 = "neme.t0_s"
_PROP_ID = "neme.recording_id"
_PROP_VERSION = "neme.labels_version"
_PROP_SEGMENT = "neme.segment."
_SLACK_S = 1.0  # how far outside the recording a segment may reach before reading refuses it
_T0_TOLERANCE_S = 1e-3
_CSV_REQUIRED = ("start_s", "end_s", "behaviour")
_CSV_OPTIONAL = ("source", "author", "created", "confidence")
_SUFFIXES = {
    "csv": ".labels.csv",
    "json": ".labels.json",
    "labelstudio": ".labelstudio.json",
    "eaf": ".eaf",
}


class LabelFormatError(LabelError, ValueError):
    """A labels file that cannot be read or written as asked; ``path`` and ``where`` locate it."""

    def __init__(
        self, message: str, *, path: str | os.PathLike | None = None, where: str = ""
    ) -> None:
        super().__init__(message)
        self.path = None if path is None else str(path)
        self.where = where


def _fail(path, where: str, problem: str) -> LabelFormatError:
    at = f"{path}: {where}: " if where else f"{path}: "
    return LabelFormatError(at + problem, path=path, where=where)


# ======================================================================================
# formats, clock
# ======================================================================================
def detect_format(path: str | os.PathLike, fmt: str | None = None) -> str:
    """The format of ``path``: ``fmt`` if given, else from its name (``.json``: its content).

    Example:
        >>> detect_format("s01.eaf"), detect_format("s01.labelstudio.json"), detect_format("x.csv")
        ('eaf', 'labelstudio', 'csv')

    A ``.json`` file that exists is sniffed: a list of tasks (or one task) with
    ``annotations``/``predictions``/``data`` is Label Studio, anything else NeME's JSON.

    Raises:
        LabelFormatError: unknown ``fmt`` or suffix.
    """
    if fmt is not None:
        f = fmt.lower().replace("-", "").replace("_", "")
        f = {"elan": "eaf", "ls": "labelstudio"}.get(f, f)
        if f not in FORMATS:
            raise LabelFormatError(
                f"unknown label format {fmt!r}; formats: {', '.join(FORMATS)}", path=path
            )
        return f
    p = Path(path)
    name = p.name.lower()
    if name.endswith(".labelstudio.json"):
        return "labelstudio"
    suffix = p.suffix.lower()
    if suffix == ".csv":
        return "labelstudio" if _looks_like_labelstudio_csv(p) else "csv"
    if suffix == ".eaf":
        return "eaf"
    if suffix == ".json":
        if p.is_file():
            try:
                doc = json.loads(p.read_text(encoding="utf-8-sig"))
            except (ValueError, OSError, RecursionError):
                return "json"  # the reader reports the error
            if _looks_like_labelstudio(doc):
                return "labelstudio"
        return "json"
    raise LabelFormatError(
        f"{path}: cannot tell the label format from the suffix {suffix or '(none)'!r}; name the "
        f"file .csv, .json, .labelstudio.json or .eaf, or choose one with --format (fmt= in Python): {', '.join(FORMATS)}",
        path=path,
    )


def _looks_like_labelstudio(doc: Any) -> bool:
    keys = {"annotations", "predictions", "completions"}
    if isinstance(doc, dict):
        return bool(keys & doc.keys())
    if isinstance(doc, list) and doc and isinstance(doc[0], dict):
        if "start_s" in doc[0]:
            return False
        rows = [d for d in doc if isinstance(d, dict)]
        return bool((keys | {"data"}) & doc[0].keys()) or any(
            _is_regions(v) for d in rows for v in d.values()
        )  # the JSON_MIN export: a row per annotation, its regions under the control's name
    return False


def _looks_like_labelstudio_csv(path: Path) -> bool:
    """A CSV file whose header is that of Label Studio's CSV export, not NeME's."""
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:
            header = [h.strip() for h in next(csv.reader(f), [])]
    except (OSError, UnicodeDecodeError, csv.Error):
        return False
    return not set(_CSV_REQUIRED) <= set(header) and bool(
        {"annotation_id", "annotator"} & set(header)
    )


def default_file_name(recording_path: str | os.PathLike, fmt: str) -> str:
    """The file name :func:`neme.io.export.export_labels` gives a format, e.g. ``s01.eaf``.

    Example:
        >>> default_file_name("rec/s01.mcap", "labelstudio")
        's01.labelstudio.json'
    """
    return Path(recording_path).stem + _SUFFIXES[detect_format(recording_path, fmt)]


@dataclass(frozen=True)
class _Clock:
    """What is known of the recording the labels belong to."""

    t0: float | None = None  # its first frame, seconds on its clock
    span: tuple[float, float] | None = None  # first frame, end of the last frame
    id: str = ""
    file: str = ""
    explicit: bool = False  # t0 was given: it wins over the origin stored in the file


def _clock(recording: Recording | str | os.PathLike | None, t0: float | None) -> _Clock:
    if recording is None:
        return _Clock(t0=None if t0 is None else float(t0), explicit=t0 is not None)
    file = ""
    if not isinstance(recording, Recording):
        from neme.io.mcap import read_recording

        file = Path(recording).name
        recording = read_recording(recording, resample=False, fill_missing=True)
    ts = recording.timestamps
    period = float(np.median(np.diff(ts))) if len(ts) > 1 else 0.1
    first = float(ts[0])
    return _Clock(
        t0=first if t0 is None else float(t0),
        span=(first, float(ts[-1]) + period),
        id=recording.meta.id,
        file=file,
        explicit=t0 is not None,
    )


def _segments_of(labels: LabelState | Iterable[Segment]) -> list[Segment]:
    return list(labels.segments if isinstance(labels, LabelState) else labels)


def _behaviour_name(value: Any) -> str:
    """``"pick_walk"`` for ``"pick_walk"``, ``"Pick + walk"`` or ``"walk with payload"``."""
    from neme.evaluation.success import (
        canonical_behaviour,  # the vocabulary's aliases (display names...)
    )

    if not isinstance(value, str):
        raise UnknownBehaviourError(f"a behaviour must be a string, not {value!r}")
    return canonical_behaviour(value)


@dataclass
class _Item:
    """A segment read from a file, before validation, with where it came from."""

    start: float
    end: float
    value: Any
    where: str
    source: str = "human"
    author: str = ""
    created: str = ""
    confidence: float | None = None
    absolute: bool = False  # times already on the recording's clock


def _finish(
    path, items: list[_Item], clock: _Clock, file_t0: float | None, file_id: str, relative: bool
) -> list[Segment]:
    """Validate the items, place them on the recording's clock, check overlaps and range."""
    origin = 0.0
    if relative:
        if clock.t0 is not None:
            origin = clock.t0
            if (
                not clock.explicit
                and file_t0 is not None
                and abs(file_t0 - clock.t0) > _T0_TOLERANCE_S
            ):
                raise _fail(
                    path,
                    "",
                    (
                        f"its times are relative to t0 = {file_t0!r} s (recording "
                        f"{file_id or '?'}) but recording {clock.id or clock.file or '?'} starts at "
                        f"{clock.t0!r} s; these labels were made for another recording (pass t0= "
                        "to place them anyway: --t0 SECONDS from the command line)"
                    ),
                )
        elif file_t0 is not None:
            origin = file_t0
    segs: list[tuple[Segment, str]] = []
    for it in items:
        try:
            name = _behaviour_name(it.value)
        except UnknownBehaviourError as e:
            raise _fail(
                path,
                it.where,
                f"unknown behaviour {it.value!r}; known behaviours: "
                f"{', '.join(NAMES)} (or their display names: "
                f"{', '.join(b.label for b in BEHAVIOURS)})",
            ) from e
        off = 0.0 if it.absolute else origin
        start, end = it.start + off, it.end + off
        try:
            seg = Segment(start, end, name, it.source, it.author, it.created, it.confidence)
        except RecordingError as e:
            raise _fail(
                path, it.where, f"{e} (start {it.start!r}, end {it.end!r} in the file)"
            ) from e
        segs.append((seg, it.where))
    segs.sort(key=lambda p: (p[0].start_s, p[0].end_s))
    for (a, wa), (b, wb) in zip(segs, segs[1:]):
        if b.start_s < a.end_s - 1e-9:
            raise _fail(
                path,
                "",
                (
                    f"{wa} ({a.behaviour} [{a.start_s:.3f}, {a.end_s:.3f}) s) and {wb} "
                    f"({b.behaviour} [{b.start_s:.3f}, {b.end_s:.3f}) s) overlap; a recording's "
                    "segments never overlap: shorten or remove one"
                ),
            )
    if clock.span is not None:
        lo, hi = clock.span
        for s, w in segs:
            if s.start_s < lo - _SLACK_S or s.end_s > hi + _SLACK_S:
                raise _fail(
                    path,
                    w,
                    (
                        f"{s.behaviour} [{s.start_s:.3f}, {s.end_s:.3f}) s lies outside recording "
                        f"{clock.id or clock.file or '?'} ([{lo:.3f}, {hi:.3f}] s on its clock, "
                        f"{hi - lo:.1f} s long); the file's times are on another time base (CSV and "
                        "JSON: the recording's clock; Label Studio: seconds since its first frame; "
                        "ELAN: milliseconds since its first frame)"
                    ),
                )
    return [s for s, _ in segs]


# ======================================================================================
# writing
# ======================================================================================
def write_labels(
    path: str | os.PathLike,
    segments: LabelState | Sequence[Segment],
    *,
    fmt: str | None = None,
    recording: Recording | str | os.PathLike | None = None,
    t0: float | None = None,
    overwrite: bool = False,
    csv_url: str | None = None,
) -> Path:
    """Write labels to ``path`` in a standard format, atomically.

    Example:
        >>> # write_labels("s01.labelstudio.json", LabelStore("s01.mcap").load(),
        >>> #              recording="s01.mcap")

    Args:
        path: the file; its name picks the format unless ``fmt`` is given.
        segments: the segments, or a :class:`LabelState` (its version and author are recorded
            where the format can hold them).
        fmt: ``csv``, ``json``, ``labelstudio`` or ``eaf``.
        recording: the recording the labels belong to (a :class:`Recording` or its file): its
            first frame is the origin of Label Studio and ELAN times, its id is recorded.
        t0: the origin of relative times, seconds on the recording's clock (instead of
            ``recording``'s first frame).
        overwrite: replace an existing file (default: refuse).
        csv_url: Label Studio: the URL of the task's time-series CSV (``data.csv``;
            :func:`labelstudio_series`), which Label Studio needs to import and show the task.

    Raises:
        LabelFormatError: a relative format without ``recording`` or ``t0``; a segment before
            the origin (ELAN times are never negative).
        OverlapError: two segments overlap.
        TargetExistsError: ``path`` exists and ``overwrite`` is False.
    """
    path = Path(path)
    f = detect_format(path, fmt)
    state = segments if isinstance(segments, LabelState) else None
    segs = check_overlaps(_segments_of(segments))
    if f == "csv":
        text = labels_to_csv(segs)
    elif f == "json":
        text = labels_to_json(segs)
    else:
        clock = _clock(recording, t0)
        if clock.t0 is None:
            raise LabelFormatError(
                f"{path}: {f} files hold times relative to the recording's first frame: pass "
                "recording= (the Recording or its .mcap file) or t0= (seconds on its clock)",
                path=path,
            )
        rec_id = clock.id or (
            Path(recording).stem if isinstance(recording, (str, os.PathLike)) else ""
        )
        if f == "labelstudio":
            text = (
                json.dumps(
                    _to_labelstudio(segs, clock.t0, rec_id, clock.file, state, csv_url),
                    indent=1,
                    ensure_ascii=False,
                )
                + "\n"
            )
        else:
            text = _to_eaf(path, segs, clock.t0, rec_id, state)
    try:
        with atomic_file(path, "w", overwrite=overwrite) as out:
            out.write(text)
    except TargetExistsError as e:
        raise TargetExistsError(
            f"{e}: --overwrite (overwrite=True in Python) replaces it"
        ) from None
    return path


def labelstudio_config(channels: Sequence[str] = ("l_shoulder_pitch",)) -> str:
    """A Label Studio labelling config matching the files NeME writes (``label`` -> ``ts``).

    Example:
        >>> print(labelstudio_config().splitlines()[1])
          <TimeSeriesLabels name="label" toName="ts">
        >>> labelstudio_config(["neck_pitch", "walking_forward"]).count("<Channel ")
        2

    The time series CSV it expects (task ``data.csv``: its URL) has a ``time`` column in
    seconds since the recording's first frame (the time base NeME's Label Studio files use) and
    one column per channel; ``channels`` are the columns plotted (:func:`labelstudio_series`
    writes such a CSV with every joint and the walking command).
    """
    labels = "\n".join(
        f'    <Label value="{b.label}" background="{b.colour}"/>' for b in BEHAVIOURS
    )
    plotted = "\n".join(f'    <Channel column="{c}"/>' for c in channels)
    return (
        f'<View>\n  <TimeSeriesLabels name="{LS_FROM_NAME}" toName="{LS_TO_NAME}">\n'
        f"{labels}\n  </TimeSeriesLabels>\n"
        f'  <TimeSeries name="{LS_TO_NAME}" valueType="url" value="${LS_CSV}" '
        f'timeColumn="{LS_TIME}" sep=",">\n{plotted}\n  </TimeSeries>\n</View>\n'
    )


def labelstudio_series(recording: Recording) -> tuple[str, tuple[str, ...]]:
    """The time-series CSV of a Label Studio task: ``time`` (seconds since the first frame,
    6 decimals) and every joint (rad) and walking command channel; returns (text, columns).

    Example:
        >>> import numpy as np
        >>> rec = Recording.from_arrays(100 + np.arange(3) / 10, joints=np.zeros((3, 21)),
        ...                             walking=np.zeros((3, 3)), currents=np.zeros((3, 8)))
        >>> text, columns = labelstudio_series(rec)
        >>> text.splitlines()[2].split(",")[:2], len(columns)
        (['0.100000', '0'], 24)
    """
    joints, walking = recording.channels["joints"], recording.channels["walking"]
    columns = (*joints.names, *(f"walking_{n}" for n in walking.names))
    t = recording.timestamps - recording.timestamps[0]
    table = np.column_stack([t, joints.data, walking.data])
    buf = io.StringIO()
    buf.write(",".join((LS_TIME, *columns)) + "\n")
    for row in table:
        buf.write(f"{row[0]:.6f}," + ",".join(f"{v:.6g}" for v in row[1:]) + "\n")
    return buf.getvalue(), columns


def _provenance(s: Segment, **bounds: float | int) -> dict:
    """The segment's provenance, and what it describes (behaviour and bounds in the file's
    units): a reader trusts it only while the segment is unchanged."""
    return {
        "source": s.source,
        "author": s.author,
        "created": s.created,
        "confidence": s.confidence,
        "behaviour": s.behaviour,
        **bounds,
    }


def _to_labelstudio(
    segs: list[Segment],
    t0: float,
    rec_id: str,
    rec_file: str,
    state: LabelState | None,
    csv_url: str | None = None,
) -> list[dict]:
    result = []
    records = []
    for i, s in enumerate(segs):
        prov = _provenance(s, start=float(s.start_s - t0), end=float(s.end_s - t0))
        records.append({"id": f"neme{i + 1:04d}", **prov})
        item = {
            "id": f"neme{i + 1:04d}",
            "from_name": LS_FROM_NAME,
            "to_name": LS_TO_NAME,
            "type": LS_TYPE,
            "origin": "prediction" if s.source == "model" else "manual",
            "value": {
                "start": float(s.start_s - t0),
                "end": float(s.end_s - t0),
                "instant": False,
                "timeserieslabels": [behaviour(s.behaviour).label],
            },
            "neme": prov,
        }
        if s.confidence is not None:
            item["score"] = float(s.confidence)
        result.append(item)
    data: dict[str, Any] = {"recording_id": rec_id}
    if csv_url:
        data[LS_CSV] = csv_url
    if rec_file:
        data["recording"] = rec_file
    data["t0_s"] = float(t0)
    # Label Studio's editor drops the regions' own keys on save; the task's data keeps these
    data[LS_DATA_NEME] = records
    created = max((s.created for s in segs if s.created), default="") or now_iso()
    ann: dict[str, Any] = {
        "result": result,
        "was_cancelled": False,
        "ground_truth": False,
        "created_at": state.saved_at if state and state.saved_at else created,
    }
    if state is not None:
        ann["neme"] = {"version": state.version, "author": state.author, "message": state.message}
    return [{"data": data, "annotations": [ann], "predictions": []}]


def _to_eaf(
    path: Path, segs: list[Segment], t0: float, rec_id: str, state: LabelState | None
) -> str:
    ms = []
    for s in segs:
        a, b = int(round((s.start_s - t0) * 1000)), int(round((s.end_s - t0) * 1000))
        if a < 0:
            raise LabelFormatError(
                f"{path}: {s.behaviour} [{s.start_s:.3f}, {s.end_s:.3f}) s starts "
                f"{t0 - s.start_s:.3f} s before the recording's first frame (t0 = {t0!r} s); "
                "ELAN times are never negative",
                path=path,
            )
        if b <= a:
            raise LabelFormatError(
                f"{path}: {s.behaviour} [{s.start_s:.6f}, {s.end_s:.6f}) s is shorter than the "
                "millisecond ELAN resolves",
                path=path,
            )
        ms.append((a, b))
    root = ET.Element(
        "ANNOTATION_DOCUMENT",
        {
            "AUTHOR": state.author if state else "",
            "DATE": _xsd_now(),
            "FORMAT": "3.0",
            "VERSION": "3.0",
            "xmlns:xsi": _XSI,
            "xsi:noNamespaceSchemaLocation": _EAF_XSD,
        },
    )
    header = ET.SubElement(root, "HEADER", {"MEDIA_FILE": "", "TIME_UNITS": "milliseconds"})

    def prop(name: str, value: str) -> None:
        ET.SubElement(header, "PROPERTY", {"NAME": name}).text = value

    prop(_PROP_ID, rec_id)
    prop(_PROP_T0, repr(float(t0)))
    if state is not None:
        prop(_PROP_VERSION, str(state.version))
    for i, (s, (a, b)) in enumerate(zip(segs, ms)):
        prov = _provenance(s, start_ms=a, end_ms=b)
        prop(f"{_PROP_SEGMENT}a{i + 1}", json.dumps(prov, ensure_ascii=False))
    prop("lastUsedAnnotation", str(len(segs)))
    order = ET.SubElement(root, "TIME_ORDER")
    slots: dict[int, str] = {}
    for v in sorted({v for pair in ms for v in pair}):
        slots[v] = f"ts{len(slots) + 1}"
        ET.SubElement(order, "TIME_SLOT", {"TIME_SLOT_ID": slots[v], "TIME_VALUE": str(v)})
    tier = ET.SubElement(root, "TIER", {"LINGUISTIC_TYPE_REF": EAF_TIER, "TIER_ID": EAF_TIER})
    for i, (s, (a, b)) in enumerate(zip(segs, ms)):
        ann = ET.SubElement(
            ET.SubElement(tier, "ANNOTATION"),
            "ALIGNABLE_ANNOTATION",
            {
                "ANNOTATION_ID": f"a{i + 1}",
                "TIME_SLOT_REF1": slots[a],
                "TIME_SLOT_REF2": slots[b],
                "CVE_REF": f"cve_{s.behaviour}",
            },
        )
        ET.SubElement(ann, "ANNOTATION_VALUE").text = behaviour(s.behaviour).label
    ET.SubElement(
        root,
        "LINGUISTIC_TYPE",
        {
            "GRAPHIC_REFERENCES": "false",
            "LINGUISTIC_TYPE_ID": EAF_TIER,
            "TIME_ALIGNABLE": "true",
            "CONTROLLED_VOCABULARY_REF": EAF_CV,
        },
    )
    ET.SubElement(
        root,
        "LANGUAGE",
        {"LANG_DEF": _EAF_LANG_DEF, "LANG_ID": EAF_LANG, "LANG_LABEL": "undetermined (und)"},
    )
    for stereotype, desc in _EAF_CONSTRAINTS.items():
        ET.SubElement(root, "CONSTRAINT", {"DESCRIPTION": desc, "STEREOTYPE": stereotype})
    cv = ET.SubElement(root, "CONTROLLED_VOCABULARY", {"CV_ID": EAF_CV})
    ET.SubElement(cv, "DESCRIPTION", {"LANG_REF": EAF_LANG}).text = "NeME behaviours"
    for b in BEHAVIOURS:
        entry = ET.SubElement(cv, "CV_ENTRY_ML", {"CVE_ID": f"cve_{b.name}"})
        ET.SubElement(
            entry, "CVE_VALUE", {"DESCRIPTION": f"{b.name}: {b.description}", "LANG_REF": EAF_LANG}
        ).text = b.label
    ET.indent(root, space="    ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _xsd_now() -> str:
    return datetime.now(timezone.utc).replace(microsecond=0).isoformat()


# ======================================================================================
# reading
# ======================================================================================
def read_labels(
    path: str | os.PathLike,
    *,
    fmt: str | None = None,
    recording: Recording | str | os.PathLike | None = None,
    t0: float | None = None,
    tier: str | None = None,
    annotation: int | str | None = None,
) -> list[Segment]:
    """Read labels from a CSV, JSON, Label Studio or ELAN file, as segments sorted by start.

    Example:
        >>> # read_labels("s01.eaf", recording="s01.mcap")      # times on s01's clock
        >>> # read_labels("project-3.json", fmt="labelstudio", recording=rec, annotation=17)

    Args:
        path: the file; its name (or content, for ``.json``) picks the format.
        fmt: ``csv``, ``json``, ``labelstudio`` or ``eaf``.
        recording: the recording (a :class:`Recording` or its file): places relative times on
            its clock, picks its task in a Label Studio export of several, and checks every
            segment lies within it.
        t0: the origin of relative times, seconds on the recording's clock (wins over
            ``recording`` and over the origin stored in the file).
        tier: ELAN: the tier to read (default ``behaviour``, else the only tier, else the only
            tier with time-aligned annotations).
        annotation: Label Studio: the id of the annotation (or prediction) to read when a task
            has several, or ``"latest"``: the last saved (``updated_at``).

    Raises:
        LabelFormatError: an unreadable file, an unknown behaviour, ``end <= start``,
            overlapping segments, a segment outside the recording; the message names the file,
            the place and the value.
        FileNotFoundError: no file at ``path``.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no labels file {path}")
    if path.stat().st_size > MAX_LABELS_BYTES:
        raise _fail(path, "", f"{path.stat().st_size:,} bytes is more than a labels file holds "
                    f"({MAX_LABELS_BYTES:,} at most)")  # fmt: skip
    try:
        return _read_labels(path, fmt, recording, t0, tier, annotation)
    except RecursionError:
        raise _fail(path, "", "nested too deeply to be a labels file") from None
    except UnicodeDecodeError as e:
        raise _fail(path, "", f"not UTF-8 text (byte at position {e.start})") from None
    except csv.Error as e:
        raise _fail(path, "", f"not a readable CSV file ({e})") from None


#: A labels file larger than this is refused unread.
MAX_LABELS_BYTES = 64 << 20


def _read_labels(path: Path, fmt, recording, t0, tier, annotation) -> list[Segment]:
    f = detect_format(path, fmt)
    clock = _clock(recording, t0)
    if f == "csv":
        return _finish(path, _read_csv(path), clock, None, "", relative=False)
    if f == "json":
        return _finish(path, _read_json(path), clock, None, "", relative=False)
    if f == "labelstudio":
        items, file_t0, file_id = _read_labelstudio(path, clock, annotation)
    else:
        items, file_t0, file_id = _read_eaf(path, tier)
    if clock.span is not None and file_id and clock.id and file_id != clock.id:
        log.warning("%s: labels of recording %s read for recording %s", path, file_id, clock.id)
    return _finish(path, items, clock, file_t0, file_id, relative=True)


def _number(path, where: str, field: str, value: Any, what: str = "a number of seconds") -> float:
    if isinstance(value, bool) or value is None:
        raise _fail(path, where, f"{field} must be {what}, not {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise _fail(path, where, f"{field} must be {what}, not {value!r}") from None
    if not np.isfinite(x):
        raise _fail(path, where, f"{field} must be finite, not {value!r}")
    return x


def _confidence(path, where: str, value: Any) -> float | None:
    if value is None or value == "":
        return None
    return _number(path, where, "confidence", value, "a number")


def _source(path, where: str, value: Any) -> str:
    v = "human" if value in (None, "") else value
    if v not in ("human", "model"):
        raise _fail(path, where, f"source must be 'human' or 'model', not {value!r}")
    return v


def _read_csv(path: Path) -> list[_Item]:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as e:
        raise _fail(path, "", f"not UTF-8 text ({e})") from e
    rows = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(rows)
    except StopIteration:
        raise _fail(
            path, "", f"empty file: no header line ({','.join(_CSV_REQUIRED + _CSV_OPTIONAL)})"
        ) from None
    header = [h.strip() for h in header]
    missing = [c for c in _CSV_REQUIRED if c not in header]
    if missing:
        raise _fail(
            path,
            "line 1",
            f"missing column(s) {', '.join(missing)} in the header "
            f"{header}; needed: {', '.join(_CSV_REQUIRED)} (optional: "
            f"{', '.join(_CSV_OPTIONAL)})",
        )
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise _fail(path, "line 1", f"repeated column(s) {', '.join(dup)}")
    col = {h: i for i, h in enumerate(header)}
    items = []
    for row in rows:
        line = rows.line_num
        if not any(c.strip() for c in row):
            continue
        where = f"line {line}"
        if len(row) != len(header):
            raise _fail(path, where, f"{len(row)} fields for the header's {len(header)}")
        items.append(_clock_item(path, where, {h: row[i].strip() for h, i in col.items()}))
    return items


def _clock_item(path: Path, where: str, d: Mapping[str, Any]) -> _Item:
    """The segment of one CSV row or JSON object ``d`` (times on the recording's clock)."""
    return _Item(
        _number(path, where, "start_s", d["start_s"]),
        _number(path, where, "end_s", d["end_s"]),
        d["behaviour"],
        where,
        _source(path, where, d.get("source")),
        d.get("author", ""),
        d.get("created", ""),
        _confidence(path, where, d.get("confidence")),
        absolute=True,
    )


def _load_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8-sig"))
    except UnicodeDecodeError as e:
        raise _fail(path, "", f"not UTF-8 text ({e})") from e
    except json.JSONDecodeError as e:
        raise _fail(path, f"line {e.lineno}, column {e.colno}", f"invalid JSON ({e.msg})") from e


def _read_json(path: Path) -> list[_Item]:
    doc = _load_json(path)
    segs = doc
    if isinstance(doc, dict):  # a sidecar, a LabelState dict, an exported MCAP's neme.labels
        segs = doc.get("segments")
        if isinstance(segs, str):
            try:
                segs = json.loads(segs)
            except ValueError as e:
                raise _fail(path, "segments", f"not a JSON list ({e})") from e
    if not isinstance(segs, list):
        raise _fail(
            path,
            "",
            "expected a JSON list of segments ({start_s, end_s, behaviour, "
            "...}) or an object with a 'segments' list",
        )
    items = []
    for i, d in enumerate(segs):
        where = f"segment {i}"
        if not isinstance(d, dict):
            raise _fail(path, where, f"expected an object, not {d!r}")
        missing = [k for k in _CSV_REQUIRED if k not in d]
        if missing:
            raise _fail(path, where, f"missing {', '.join(missing)}")
        if not isinstance(d.get("author", ""), str) or not isinstance(d.get("created", ""), str):
            raise _fail(path, where, "author and created must be strings")
        items.append(_clock_item(path, where, d))
    return items


# Label Studio -------------------------------------------------------------------------------
def _ls_time(path, where: str, field: str, value: Any) -> tuple[float, bool]:
    """(seconds, absolute): numbers are relative seconds, date strings absolute UTC times."""
    if isinstance(value, str):
        try:
            return float(value), False
        except ValueError:
            pass
        try:
            dt = datetime.fromisoformat(value.strip().replace("Z", "+00:00"))
        except ValueError:
            raise _fail(
                path,
                where,
                f"value.{field} {value!r} is neither a number of seconds "
                "nor an ISO-8601 date and time",
            ) from None
        if dt.tzinfo is None:  # Label Studio formats times in UTC
            dt = dt.replace(tzinfo=timezone.utc)
        return dt.timestamp(), True
    return _number(path, where, f"value.{field}", value), False


def _ls_author(ann: dict) -> str:
    by = ann.get("completed_by")
    if isinstance(by, dict):
        return str(by.get("email") or by.get("username") or by.get("id") or "")
    if isinstance(by, str):
        return by
    if ann.get("created_username"):
        return str(ann["created_username"])
    if isinstance(by, int) and not isinstance(by, bool):
        return f"Label Studio user {by}"
    return ""


def _ls_id(x: dict) -> str:
    return f" (id {x['id']})" if "id" in x else ""


def _pick_task(path, tasks: list, clock: _Clock) -> tuple[int, dict]:
    for i, t in enumerate(tasks):
        if not isinstance(t, dict):
            raise _fail(path, f"task {i}", f"expected an object, not {type(t).__name__}")
    if len(tasks) == 1:
        return 0, tasks[0]

    def rid(t: dict) -> str:
        d = t.get("data") if isinstance(t.get("data"), dict) else {}
        return str(d.get("recording_id", ""))

    listing = ", ".join(f"task {i}{_ls_id(t)}: {rid(t) or '?'}" for i, t in enumerate(tasks))
    if not clock.id:
        raise _fail(
            path,
            "",
            f"holds {len(tasks)} tasks ({listing}); pass recording= so its "
            "task (data.recording_id) is picked",
        )
    hits = [(i, t) for i, t in enumerate(tasks) if rid(t) == clock.id]
    if len(hits) != 1:
        raise _fail(
            path,
            "",
            f"{len(hits)} of its {len(tasks)} tasks have data.recording_id "
            f"{clock.id!r} ({listing}); need exactly one",
        )
    return hits[0]


def _is_regions(value: Any) -> bool:
    """Whether ``value`` is a JSON_MIN/CSV export's list of time-series regions."""
    return (
        isinstance(value, list)
        and bool(value)
        and all(isinstance(r, dict) and {"start", "end", LS_TYPE} <= r.keys() for r in value)
    )


_MIN_KEYS = {"id", "annotator", "annotation_id", "created_at", "updated_at", "lead_time"}


def _rows_as_tasks(rows: list) -> list[dict]:
    """Label Studio's JSON_MIN or CSV export (a row per annotation: the task's data, the
    annotation's id, annotator and times, the regions under the control's name) as tasks."""
    tasks: dict[str, dict] = {}
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            return rows  # not rows of an export: the task reader says what is wrong
        control = next((k for k, v in row.items() if _is_regions(v)), LS_FROM_NAME)
        tid = str(row.get("id", f"row {i}"))
        data = {k: v for k, v in row.items() if k not in _MIN_KEYS | {control}}
        task = tasks.setdefault(tid, {"id": row.get("id", tid), "data": data, "annotations": []})
        regions = row.get(control) if _is_regions(row.get(control)) else []
        task["annotations"].append(
            {
                "id": row.get("annotation_id"),
                "completed_by": row.get("annotator"),
                "created_at": row.get("created_at", ""),
                "updated_at": row.get("updated_at", ""),
                "result": [{"type": LS_TYPE, "from_name": control, "value": r} for r in regions],
            }
        )
    return list(tasks.values())


def _csv_cell(value: str) -> Any:
    """A CSV export's cell: JSON where it holds a list or an object, else the text."""
    text = value.strip()
    if text[:1] in "[{":
        try:
            return json.loads(text)
        except ValueError:
            return value
    return value


def _load_labelstudio(path: Path) -> list:
    """The tasks of a Label Studio export: JSON (a list of tasks, or one), JSON_MIN or CSV."""
    if path.suffix.lower() == ".csv":
        try:
            text = path.read_text(encoding="utf-8-sig")
        except UnicodeDecodeError as e:
            raise _fail(path, "", f"not UTF-8 text ({e})") from e
        rows = [
            {k: _csv_cell(v or "") for k, v in row.items() if k}
            for row in csv.DictReader(io.StringIO(text, newline=""))
        ]
        return _rows_as_tasks(rows)
    doc = _load_json(path)
    tasks = [doc] if isinstance(doc, dict) else doc
    if not isinstance(tasks, list):
        raise _fail(path, "", "expected Label Studio's JSON export: a list of tasks")
    keys = {"annotations", "completions", "predictions"}
    if tasks and all(isinstance(t, dict) and not keys & t.keys() for t in tasks):
        if any(_is_regions(v) for t in tasks for v in t.values()):
            return _rows_as_tasks(tasks)
    return tasks


def _ls_time_of(ann: dict) -> datetime:
    """When an annotation was last saved (``updated_at``, else ``created_at``), for ``latest``."""
    for key in ("updated_at", "created_at"):
        value = ann.get(key)
        if isinstance(value, str) and value:
            try:
                dt = datetime.fromisoformat(value.strip().replace("Z", "+00:00"))
            except ValueError:
                continue
            return dt if dt.tzinfo else dt.replace(tzinfo=timezone.utc)
    return datetime.min.replace(tzinfo=timezone.utc)


def _choose(path, tw: str, task: dict, annotation: int | str | None) -> list[tuple]:
    """The annotation (or prediction) to read: [(kind, index, object)], or [] for none."""
    anns = [
        ("annotation", k, a)
        for k, a in enumerate(task.get("annotations") or task.get("completions") or [])
    ]
    preds, pred_ids = [], []
    for k, p in enumerate(task.get("predictions") or []):
        if isinstance(p, dict):
            preds.append(("prediction", k, p))
        elif isinstance(p, (int, str)) and not isinstance(p, bool):
            pred_ids.append(p)  # the JSON export's default: a prediction by its id only
        else:
            raise _fail(path, f"{tw}, prediction {k}", f"expected an object or an id, not {p!r}")
    for kind, k, a in anns:
        if not isinstance(a, dict):
            raise _fail(path, f"{tw}, {kind} {k}", f"expected an object, not {a!r}")
    live = [x for x in anns if not x[2].get("was_cancelled")]
    only_ids = (
        f"its predictions are in the file as ids only ({', '.join(map(str, pred_ids))}), "
        "which hold no segments"
    )
    if annotation == "latest":
        if not live:
            raise _fail(path, tw, "has no annotation to take as the latest" +
                        (f"; {only_ids}" if pred_ids else ""))  # fmt: skip
        return [max(live, key=lambda x: _ls_time_of(x[2]))]
    if annotation is not None:
        chosen = [x for x in anns + preds if str(x[2].get("id")) == str(annotation)]
        if chosen:
            return chosen[:1]
        if str(annotation) in map(str, pred_ids):
            raise _fail(path, tw, f"prediction {annotation} is in the file as its id only, "
                        "without its segments: pick an annotation (--annotation ID or latest)")  # fmt: skip
        ids = [x[2].get("id") for x in anns + preds]
        raise _fail(path, tw, f"no annotation or prediction with id {annotation!r} "
                    f"(--annotation); ids: {ids}")  # fmt: skip
    chosen = live or preds
    if len(chosen) > 1:
        listing = "; ".join(
            f"{kind} id {a.get('id', k)} by {_ls_author(a) or a.get('model_version') or '?'}, "
            f"{len(a.get('result') or [])} results, saved {a.get('updated_at') or a.get('created_at') or '?'}"
            for kind, k, a in chosen
        )
        raise _fail(
            path,
            tw,
            f"has {len(chosen)} {chosen[0][0]}s ({listing}); pick one with --annotation ID, "
            "or --annotation latest for the last saved (annotation= in Python)",
        )
    if not chosen and pred_ids:
        raise _fail(path, tw, f"has no annotation, and {only_ids}: save an annotation of the "
                    "task in Label Studio (or accept its prediction) and export again")  # fmt: skip
    return chosen


def _unchanged(record: Any, label: Any, start: float, end: float, resolution: float) -> bool:
    """Whether a provenance ``record`` describes this very segment (same behaviour, bounds
    within ``resolution``): provenance is trusted only while the segment is unchanged."""
    if not isinstance(record, dict) or "behaviour" not in record:
        return False
    bounds = [record.get(k) for k in (("start", "end") if "start" in record else ("start_ms", "end_ms"))]  # fmt: skip
    try:
        same = _behaviour_name(record["behaviour"]) == _behaviour_name(label)
        a, b = (float(x) for x in bounds)
    except (UnknownBehaviourError, TypeError, ValueError):
        return False
    return same and abs(a - start) <= resolution and abs(b - end) <= resolution


def _read_labelstudio(
    path: Path, clock: _Clock, annotation: int | str | None
) -> tuple[list[_Item], float | None, str]:
    tasks = _load_labelstudio(path)
    if not tasks:
        return [], None, ""
    ti, task = _pick_task(path, tasks, clock)
    tw = f"task {ti}{_ls_id(task)}"
    if not ({"annotations", "completions", "predictions"} & task.keys()):
        raise _fail(
            path,
            tw,
            "has no 'annotations' and no time-series regions: not a Label Studio export of a "
            "time-series project (its JSON, JSON_MIN and CSV exports are read)",
        )
    data = task.get("data") if isinstance(task.get("data"), dict) else {}
    file_t0 = data.get("t0_s")
    if file_t0 is not None:
        file_t0 = _number(path, f"{tw}, data", "t0_s", file_t0)
    file_id = str(data.get("recording_id", ""))
    records = data.get(LS_DATA_NEME)
    records = records if isinstance(records, list) else []
    chosen = _choose(path, tw, task, annotation)
    if not chosen:
        return [], file_t0, file_id
    kind, k, ann = chosen[0]
    aw = f"{tw}, {kind} {k}{_ls_id(ann)}"
    # a segment without trusted provenance is the tool user's edit, made when it was saved
    if kind == "annotation":
        default = (
            "human",
            _ls_author(ann),
            str(ann.get("updated_at") or ann.get("created_at") or ""),
        )
    else:
        default = ("model", str(ann.get("model_version", "")), str(ann.get("created_at", "") or ""))
    results = ann.get("result") or []
    if not isinstance(results, list):
        raise _fail(path, aw, "'result' must be a list")
    items = []
    for r, res in enumerate(results):
        where = f"{aw}, result {r}{_ls_id(res) if isinstance(res, dict) else ''}"
        if not isinstance(res, dict):
            raise _fail(path, where, f"expected an object, not {res!r}")
        if res.get("type") != LS_TYPE:
            continue  # relations, text areas, choices: not segments
        value = res.get("value")
        if not isinstance(value, dict) or "start" not in value or "end" not in value:
            raise _fail(path, where, "value must hold start and end")
        labels = value.get(LS_TYPE)
        if not isinstance(labels, list) or len(labels) != 1:
            raise _fail(
                path,
                where,
                f"value.timeserieslabels must hold exactly one behaviour, not {labels!r}",
            )
        if value.get("instant"):
            raise _fail(
                path,
                where,
                f"{labels[0]!r} is an instant (a single time); a behaviour needs a time span",
            )
        start, abs_a = _ls_time(path, where, "start", value["start"])
        end, abs_b = _ls_time(path, where, "end", value["end"])
        if abs_a != abs_b:
            raise _fail(path, where, "start and end mix a date with a number of seconds")
        own = res.get("neme")
        prov = None
        if not abs_a:
            prov = next((c for c in [own, *records]
                         if _unchanged(c, labels[0], start, end, LS_RESOLUTION_S)), None)  # fmt: skip
        if prov is not None:
            source, author, created = (
                prov.get("source"),
                prov.get("author", ""),
                prov.get("created", ""),
            )
            conf = prov.get("confidence")
        else:
            source, author, created = default
            conf = None
            if kind == "prediction":  # a model's region, as the model gave it
                conf = res.get("score", ann.get("score"))
        items.append(
            _Item(
                start,
                end,
                labels[0],
                where,
                _source(path, where, source),
                author if isinstance(author, str) else str(author),
                created if isinstance(created, str) else str(created),
                _confidence(path, where, conf),
                absolute=abs_a,
            )
        )
    return items, file_t0, file_id


# ELAN -------------------------------------------------------------------------------------------
def _parse_xml(path: Path) -> tuple[ET.Element, dict[ET.Element, int]]:
    """Parse with expat, keeping each element's line number."""
    builder = ET.TreeBuilder()
    lines: dict[ET.Element, int] = {}
    parser = expat.ParserCreate()

    def start(tag, attrs):
        lines[builder.start(tag, attrs)] = parser.CurrentLineNumber

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    try:
        with open(path, "rb") as fh:
            parser.ParseFile(fh)
        root = builder.close()
    except expat.ExpatError as e:
        raise _fail(
            path, f"line {e.lineno}", f"not well-formed XML ({expat.errors.messages[e.code]})"
        ) from e
    except (AssertionError, IndexError) as e:  # empty document
        raise _fail(path, "", "empty XML document") from e
    return root, lines


def _read_eaf(path: Path, tier: str | None) -> tuple[list[_Item], float | None, str]:
    root, lines = _parse_xml(path)

    def at(el: ET.Element) -> str:
        return f"line {lines.get(el, '?')}"

    if root.tag != "ANNOTATION_DOCUMENT":
        raise _fail(
            path,
            at(root),
            f"root element is <{root.tag}>, not <ANNOTATION_DOCUMENT>: not an ELAN .eaf file",
        )
    header = root.find("HEADER")
    props: dict[str, tuple[str, ET.Element]] = {}
    if header is not None:
        units = header.get("TIME_UNITS", "milliseconds")
        if units != "milliseconds":
            raise _fail(path, at(header), f"TIME_UNITS {units!r}: only milliseconds are read")
        for p in header.findall("PROPERTY"):
            if p.get("NAME"):
                props[p.get("NAME")] = ((p.text or "").strip(), p)
    slots: dict[str, int | None] = {}
    for ts in root.iterfind("TIME_ORDER/TIME_SLOT"):
        sid, val = ts.get("TIME_SLOT_ID"), ts.get("TIME_VALUE")
        if sid is None:
            raise _fail(path, at(ts), "TIME_SLOT without TIME_SLOT_ID")
        try:
            slots[sid] = None if val is None else int(val)
        except ValueError:
            raise _fail(
                path,
                at(ts),
                f"TIME_SLOT {sid}: TIME_VALUE {val!r} is not a whole number of milliseconds",
            ) from None

    tiers = root.findall("TIER")
    if not tiers:
        raise _fail(path, "", "has no TIER")
    chosen = None
    if tier is not None:
        chosen = next((t for t in tiers if t.get("TIER_ID") == tier), None)
        if chosen is None:
            raise _fail(
                path, "", f"no tier {tier!r} (--tier); tiers: {[t.get('TIER_ID') for t in tiers]}"
            )
    else:
        named = [t for t in tiers if (t.get("TIER_ID") or "").lower() in ("behaviour", "behavior")]
        aligned = [t for t in tiers if t.find("ANNOTATION/ALIGNABLE_ANNOTATION") is not None]
        if len(named) == 1:
            chosen = named[0]
        elif len(tiers) == 1:
            chosen = tiers[0]
        elif len(aligned) == 1:
            chosen = aligned[0]
        else:
            listing = ", ".join(
                f"{t.get('TIER_ID')!r} ({len(t.findall('ANNOTATION'))} annotations)" for t in tiers
            )
            raise _fail(
                path,
                "",
                f"has {len(tiers)} tiers ({listing}) and none is called "
                f"'{EAF_TIER}'; pick one with --tier NAME (tier= in Python)",
            )
    tid = chosen.get("TIER_ID")
    annotator = chosen.get("ANNOTATOR", "")
    saved = root.get("DATE", "")  # ELAN sets it on every save
    items = []
    for wrap in chosen.findall("ANNOTATION"):
        for ann in wrap:
            aid = ann.get("ANNOTATION_ID", "?")
            where = f"{at(ann)}, tier {tid!r}, annotation {aid}"
            if ann.tag == "REF_ANNOTATION":
                raise _fail(
                    path,
                    where,
                    "is a REF_ANNOTATION (a symbolic tier with no times of "
                    "its own); read a time-aligned tier (tier=)",
                )
            if ann.tag != "ALIGNABLE_ANNOTATION":
                continue
            t = []
            for ref in ("TIME_SLOT_REF1", "TIME_SLOT_REF2"):
                sid = ann.get(ref)
                if sid not in slots:
                    raise _fail(path, where, f"{ref} {sid!r} names no TIME_SLOT")
                if slots[sid] is None:
                    raise _fail(
                        path,
                        where,
                        f"{ref} {sid!r} is an unaligned time slot (no "
                        "TIME_VALUE); align the annotation in ELAN first",
                    )
                t.append(slots[sid] / 1000.0)
            value_el = ann.find("ANNOTATION_VALUE")
            value = (value_el.text or "").strip() if value_el is not None else ""
            # without provenance for this very segment: the ELAN user's edit, made when saved
            source, author, created, conf = "human", annotator, saved, None
            prop = props.get(f"{_PROP_SEGMENT}{aid}")
            if prop is not None:
                try:
                    d = json.loads(prop[0])
                    if not isinstance(d, dict):
                        raise ValueError("not an object")
                except ValueError as e:
                    raise _fail(
                        path,
                        f"{at(prop[1])}, PROPERTY {_PROP_SEGMENT}{aid}",
                        f"provenance is not a JSON object ({e})",
                    ) from e
                ms = [slots[ann.get(ref)] for ref in ("TIME_SLOT_REF1", "TIME_SLOT_REF2")]
                if _unchanged(d, value, ms[0], ms[1], 0.5):  # EAF resolves whole milliseconds
                    source = _source(path, where, d.get("source"))
                    author = str(d.get("author", "") or "")
                    created = str(d.get("created", "") or "")
                    conf = _confidence(path, where, d.get("confidence"))
            items.append(_Item(t[0], t[1], value, where, source, author, created, conf))
    file_t0 = None
    if _PROP_T0 in props:
        text, el = props[_PROP_T0]
        file_t0 = _number(path, f"{at(el)}, PROPERTY {_PROP_T0}", _PROP_T0, text)
    file_id = props.get(_PROP_ID, ("", None))[0]
    return items, file_t0, file_id


# ======================================================================================
# importing into the sidecar
# ======================================================================================
def import_labels(
    recording_path: str | os.PathLike,
    labels_path: str | os.PathLike,
    *,
    author: str,
    fmt: str | None = None,
    tier: str | None = None,
    annotation: int | str | None = None,
    t0: float | None = None,
    replace_all: bool = False,
) -> LabelState:
    """Read a labels file and save its segments as the recording's next label version.

    Example:
        >>> # import_labels("s01.mcap", "s01_ana.eaf", author="ana").version
        >>> # 4   (version 3 stays in the sidecar's history)

    The imported segments replace the current ones (a complete new state; every earlier state
    stays in the history and can be restored). Authors and creation times in the file are
    kept; a segment without an author gets ``"<author> (imported from <file name>)"``, one
    without a creation time the time of the import. The version is saved by ``author`` with
    the message ``"imported from <file name> (<format>)"``.

    A file with no segment would delete every label of the recording: that is refused
    unless ``replace_all`` (``--replace-all``), so an empty export never wipes labels by mistake.

    Raises:
        LabelFormatError: see :func:`read_labels`; or an empty file without ``replace_all``.
        LabelConflictError: someone saved the labels while importing (nothing was written).
    """
    from neme.io.mcap import read_recording

    recording_path, labels_path = Path(recording_path), Path(labels_path)
    f = detect_format(labels_path, fmt)
    rec = read_recording(recording_path, resample=False, fill_missing=True)
    segs = read_labels(labels_path, fmt=f, recording=rec, tier=tier, annotation=annotation, t0=t0)
    note = f"{author} (imported from {labels_path.name})"
    when = now_iso()
    segs = [replace(s, author=s.author or note, created=s.created or when) for s in segs]
    store = LabelStore(recording_path)
    current = store.load()
    if not segs and current.segments and not replace_all:
        raise _fail(
            labels_path,
            "",
            f"holds no segment: importing it would delete all {len(current.segments)} labels of "
            f"{recording_path.name} (version {current.version}); pass --replace-all "
            "(replace_all=True) to do that",
        )
    return store.save(
        segs,
        author=author,
        expected_version=current.version,
        message=f"imported from {labels_path.name} ({f})",
    )
