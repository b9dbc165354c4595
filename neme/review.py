"""Review of blind passes: each proposed segment accepted, fixed or rejected into the labels.

Example:
    >>> import tempfile, os
    >>> from neme.recording import Segment
    >>> from neme.io.labels import LabelStore
    >>> from neme.review import candidates, decide, decisions, passes_of, pending
    >>> rec = os.path.join(tempfile.mkdtemp(), "s01.mcap"); _ = open(rec, "wb").write(b"x")
    >>> for who, start in (("ana", 10.0), ("bob", 10.4)):
    ...     _ = LabelStore(rec, annotator=who).save([Segment(start, 15.0, "wave")],
    ...                                              author=who, expected_version=0)
    >>> (c,) = candidates(passes_of(rec))
    >>> c.behaviour, c.start_s, c.annotators, c.agreed
    ('wave', 10.2, ('ana', 'bob'), True)
    >>> labels = LabelStore(rec)
    >>> decide(labels, c, "accept", reviewer="eve", expected_version=0).message
    'review: accept wave 10.20-15.00 s (ana, bob agree)'
    >>> pending([c], decisions(labels))
    []

**Blind passes.** Each annotator labels a recording in a pass of their own
(``LabelStore(recording, annotator=name)``, a sidecar under ``<recording file>.passes/``), not
seeing the others'. :func:`candidates` groups the passes' segments: segments of different
annotators that name the same behaviour with onsets within ``onset_tolerance_s`` of each other
(the optimal matching of :func:`neme.agreement.match_segments`) make one candidate; a segment
no one else drew is a candidate of its own (``agreed`` is False). A candidate's bounds are the
median of its segments' onsets and offsets (the mean, for two).

**Decisions.** A reviewer takes each candidate in turn: ``accept`` adds it to the recording's
labels with its bounds, ``fix`` adds the segment the reviewer gives instead (other bounds or
behaviour), ``reject`` adds nothing. Every decision is saved as a new version of the labels,
with a message and a ``review`` record (action, candidate key, annotators, proposed and saved
segment) in the sidecar, so the history says who decided what. A candidate's ``key`` hashes
its segments: when an annotator changes their pass, the changed candidate is pending again.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from neme.agreement import ONSET_TOLERANCE_S, match_segments
from neme.errors import NemeError
from neme.io.labels import LabelState, LabelStore, pass_annotators
from neme.recording import Segment, now_iso

ACTIONS = ("accept", "fix", "reject")


class ReviewError(NemeError, ValueError):
    """A review decision that cannot be taken (unknown action, decided already, no segment)."""


@dataclass(frozen=True)
class Candidate:
    """A segment proposed by one or more blind passes, to be accepted, fixed or rejected."""

    key: str
    behaviour: str
    start_s: float
    end_s: float
    proposals: tuple[tuple[str, Segment], ...]
    passes: int

    @property
    def annotators(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.proposals)

    @property
    def agreed(self) -> bool:
        """Every pass drew it (matched within the tolerance)."""
        return len(self.proposals) == self.passes and self.passes > 1

    @property
    def segment(self) -> Segment:
        return Segment(self.start_s, self.end_s, self.behaviour)


def passes_of(recording_path) -> dict[str, tuple[Segment, ...]]:
    """Every blind pass of a recording file: ``{annotator: segments}``."""
    return {
        name: LabelStore(recording_path, annotator=name, verify=False).load().segments
        for name in pass_annotators(recording_path)
    }


def _key(proposals: Sequence[tuple[str, Segment]]) -> str:
    text = "\n".join(sorted(f"{n}|{s.behaviour}|{s.start_s!r}|{s.end_s!r}" for n, s in proposals))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def candidates(
    passes: Mapping[str, Sequence[Segment]], *, onset_tolerance_s: float = ONSET_TOLERANCE_S
) -> list[Candidate]:
    """The candidates of blind passes ``{annotator: segments}``, sorted by start (module doc)."""
    groups: list[list[tuple[str, Segment]]] = []
    for name in sorted(passes):
        segs = sorted(passes[name], key=lambda s: (s.start_s, s.end_s))
        anchors = [_median(g) for g in groups]
        found = match_segments(anchors, segs, onset_tolerance_s=onset_tolerance_s)
        taken = set()
        for m in found:
            groups[m.a].append((name, segs[m.b]))
            taken.add(m.b)
        groups += [[(name, s)] for i, s in enumerate(segs) if i not in taken]
    out = []
    for g in groups:
        med = _median(g)
        out.append(Candidate(_key(g), med.behaviour, med.start_s, med.end_s, tuple(g), len(passes)))
    return sorted(out, key=lambda c: (c.start_s, c.end_s, c.behaviour))


def _median(group: Sequence[tuple[str, Segment]]) -> Segment:
    starts = [s.start_s for _, s in group]
    ends = [s.end_s for _, s in group]
    return Segment(float(np.median(starts)), float(np.median(ends)), group[0][1].behaviour)


def decisions(store: LabelStore) -> dict[str, LabelState]:
    """The review decisions recorded in a recording's labels: ``{candidate key: version}``."""
    return {
        st.review["candidate"]: st
        for st in store.history()
        if st.review and isinstance(st.review.get("candidate"), str)
    }


def pending(cands: Sequence[Candidate], decided: Mapping[str, LabelState]) -> list[Candidate]:
    """The candidates no decision was recorded for."""
    return [c for c in cands if c.key not in decided]


def _span(s: Segment, t0: float = 0.0) -> str:
    return f"{s.behaviour} {s.start_s - t0:.2f}-{s.end_s - t0:.2f} s"


def decide(
    store: LabelStore,
    candidate: Candidate,
    action: str,
    *,
    reviewer: str,
    expected_version: int,
    segment: Segment | None = None,
    t0: float = 0.0,
) -> LabelState:
    """Record ``action`` on ``candidate`` in the recording's labels (a new version).

    Args:
        store: the recording's labels (not a pass).
        action: ``accept``, ``fix`` (with ``segment``) or ``reject``.
        reviewer: who decides; the author of the version and of the added segment.
        expected_version: the labels' version the reviewer sees (a conflict otherwise).
        segment: the reviewer's segment for ``fix``.
        t0: the message gives times in seconds from ``t0`` (e.g. the recording's first frame,
            as the app shows them); the segments stay on the recording's clock.

    Raises:
        ReviewError: an unknown action, a fix without a segment, a candidate decided already.
        LabelConflictError, OverlapError: as :meth:`LabelStore.save`; nothing is saved.
    """
    if action not in ACTIONS:
        raise ReviewError(f"unknown review action {action!r}; choose one of {', '.join(ACTIONS)}")
    if store.annotator is not None:
        raise ReviewError(
            f"a review saves into the recording's labels, not into {store.annotator}'s pass"
        )
    if not reviewer or not reviewer.strip():
        raise ReviewError("a review decision needs the reviewer's name")
    if action == "fix" and segment is None:
        raise ReviewError("'fix' needs the segment as the reviewer corrected it")
    done = decisions(store).get(candidate.key)
    if done is not None:
        raise ReviewError(
            f"candidate {_span(candidate.segment, t0)} was decided already "
            f"({done.review['action']}, version {done.version} by {done.author})"
        )
    current = store.load()
    added = None
    if action != "reject":
        base = segment if action == "fix" else candidate.segment
        added = replace(base, source="human", author=reviewer.strip(), created=now_iso())
    who = ", ".join(candidate.annotators)
    why = f"{who} agree" if candidate.agreed else f"only {who}"
    message = f"review: {action} {_span(candidate.segment, t0)} ({why})"
    if action == "fix":
        message += f" as {_span(added, t0)}"
    record = {
        "action": action,
        "candidate": candidate.key,
        "from": list(candidate.annotators),
        "agreed": candidate.agreed,
        "proposed": candidate.segment.to_dict(),
        **({"segment": added.to_dict()} if added is not None else {}),
    }
    segs = list(current.segments) + ([added] if added is not None else [])
    return store.save(
        segs,
        author=reviewer.strip(),
        expected_version=expected_version,
        message=message,
        review=record,
    )
