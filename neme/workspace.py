"""The data root on disk, written down once: its manifest and splits, recordings, NeME
classifiers, policies and their rollouts and scores, trial logs, reports, and the robot each
recording was made on.

Example:
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from neme.workspace import Workspace
    >>> root = Path(tempfile.mkdtemp())
    >>> manifest = {
    ...     "splits": {"train": ["ana"], "validation": ["bo"], "test": ["cy"]},
    ...     "recordings": [
    ...         {"id": "ana_1", "path": "recordings/ana_1.mcap", "subject": "ana"},
    ...         {"id": "cy_1", "path": "recordings/cy_1.mcap", "subject": "cy", "split": "test"},
    ...     ],
    ... }
    >>> _ = (root / "dataset.json").write_text(json.dumps(manifest))
    >>> ws = Workspace(root)
    >>> [r.id for r in ws.recordings("test")], ws.split_of("ana_1")
    (['cy_1'], 'train')
    >>> ws.path("cy_1").relative_to(root).as_posix()
    'recordings/cy_1.mcap'
    >>> ws.classifiers(), ws.trial_logs()
    ([], [])

The layout (``data/README.md`` describes every file)::

    <root>/
      dataset.json                   the manifest (:class:`DatasetManifest`)
      recordings/<id>.mcap           the recordings (label sidecars beside them)
      neme/<name>/                   NeME classifier checkpoints, named <name>
      runs/**/                       training and sweep runs: every checkpoint folder below,
                                     named by its path from the root (runs/<slug>)
      policies/<name>/               policy folders (policy.json, rollouts/, scores/, trials.csv
                                     of real deployments, bench/trials.csv of the bench)
      trials.csv                     a trial log for every policy (optional)
      report/                        the report's files (``neme report --out``)

**The split rule** (one, everywhere): a recording belongs to the split that lists its subject
in ``splits``. An entry's own ``split`` is optional; when its subject is listed, the two must
agree (a disagreement is refused, naming the recording and both splits); when its subject is
in no split, the entry's ``split`` places it. A recording with neither is in no split (it can
still be read and annotated). Subjects are in one split at most.

Recordings are analysed with the kinematics of the robot they were recorded on
(:meth:`Workspace.kinematics`, after :func:`robot_model.robot_for_log`): installed
descriptions are searched once per workspace and each is loaded once.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import threading
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Any

from neme.errors import NemeError
from neme.fields import check_fields

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from neme.io.rollouts import Policy
    from neme.recording import Recording
    from robot_model import Kinematics, RobotChoice, RobotModel

log = logging.getLogger(__name__)

MANIFEST = "dataset.json"
RECORDINGS_DIR = "recordings"
CLASSIFIERS_DIR = "neme"
RUNS_DIR = "runs"
TRIALS = "trials.csv"
#: A policy's bench log in its folder (``neme.bench.deploy.BENCH_LOG``): simulated trials.
BENCH_TRIALS = Path("bench") / TRIALS
#: The sources of a success rate, as tables and figures name them.
ROBOT, BENCH = "robot", "bench"
SR_SOURCES = {ROBOT: "robot", BENCH: "bench, simulated"}
#: Columns only the bench's trial logs have (they mark a log as simulated).
_BENCH_COLUMNS = ("failed_rule", "wall_s")
_TRIAL_KEY = ("policy", "checkpoint", "subject", "trial", "behaviour", "success")
REPORT_DIR = "report"
#: The manifest's ``format``; files written by earlier versions of the synthetic world say
#: :data:`SYNTHETIC_FORMAT_V1` and hold the synthetic fields at the top level.
FORMAT = "neme-dataset/1"
SYNTHETIC_FORMAT_V1 = "neme-synth-dataset/1"
SPLITS: tuple[str, ...] = ("train", "validation", "test")
#: The NeME classifier used when none is named (``neme/lstm_L32``: the paper's best model).
DEFAULT_CLASSIFIER = "lstm_L32"

_StatKey = tuple[int, int, int]


class WorkspaceError(NemeError, ValueError):
    """A data root that is not laid out as it should be; the message names the file."""


class ManifestError(WorkspaceError):
    """A ``dataset.json`` that is missing, not JSON, or not a valid manifest (unknown key,
    wrong type, a subject in two splits, a recording whose split disagrees with its subject's)."""


class UnknownRecordingError(NemeError, LookupError):
    """A recording id that the manifest does not list (the known ids are named)."""


class UnknownClassifierError(NemeError, LookupError):
    """A NeME classifier that is not in the data root (the known ones are named)."""


def _stat_key(path: Path) -> _StatKey | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return (st.st_mtime_ns, st.st_size, st.st_ino)


# ---------------------------------------------------------------------------------------
# the manifest
# ---------------------------------------------------------------------------------------
def _expect(value: Any, kind: type | tuple[type, ...], what: str, where: str) -> Any:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        raise ManifestError(f"{where}: {what} must be {_kind_name(kind)}, got {value!r}")
    return value


def _kind_name(kind: type | tuple[type, ...]) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    names = {str: "a string", int: "an integer", float: "a number", dict: "an object",
             list: "a list", bool: "true or false"}  # fmt: skip
    return " or ".join(dict.fromkeys(names.get(k, k.__name__) for k in kinds))


@dataclass(frozen=True)
class DatasetRecording:
    """One recording listed by the manifest.

    Example:
        >>> DatasetRecording.from_dict({"id": "ana_1", "subject": "ana"}).path
        'recordings/ana_1.mcap'

    ``path`` is relative to the data root, in ``/`` form, inside it (default
    ``recordings/<id>.mcap``); ``split`` is optional (see the split rule in the module
    docstring). The synthetic world also writes ``session``, ``seed`` (the session's seed),
    ``frames``, ``rate_hz``, ``duration_s``, ``start_s`` and ``behaviours`` (``name: [events,
    seconds]``); a lab may give any of them.
    """

    id: str
    path: str
    subject: str
    session: int | None = None
    split: str | None = None
    seed: int | None = None
    frames: int | None = None
    rate_hz: float | None = None
    duration_s: float | None = None
    start_s: float | None = None
    behaviours: dict[str, list] | None = None

    def __post_init__(self) -> None:
        where = f"recording {self.id!r}"
        if not isinstance(self.id, str) or not self.id:
            raise ManifestError(f"a recording's id must be a non-empty string, got {self.id!r}")
        _expect(self.subject, str, "subject", where)
        _expect(self.path, str, "path", where)
        p = PurePosixPath(self.path)
        if not self.path or p.is_absolute() or ".." in p.parts or "\\" in self.path:
            raise ManifestError(
                f"{where}: path {self.path!r} must be relative to the data root, in '/' form, "
                "without '..' (e.g. 'recordings/<id>.mcap')"
            )
        if self.split is not None and self.split not in SPLITS:
            raise ManifestError(
                f"{where}: unknown split {self.split!r}; splits are {', '.join(SPLITS)}"
            )
        for name, kind in (("session", int), ("seed", int), ("frames", int)):
            if getattr(self, name) is not None:
                _expect(getattr(self, name), kind, name, where)
        for name in ("rate_hz", "duration_s", "start_s"):
            if getattr(self, name) is not None:
                _expect(getattr(self, name), (int, float), name, where)
        if self.behaviours is not None:
            _expect(self.behaviours, dict, "behaviours", where)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> DatasetRecording:
        """An entry from its JSON object; unknown keys are refused, naming them."""
        if not isinstance(d, Mapping):
            raise ManifestError(f"a recording entry must be an object, got {d!r}")
        where = f"recording {d.get('id')!r}"
        check_fields(cls, d, ManifestError, where=where)
        for key in ("id", "subject"):
            if key not in d:
                raise ManifestError(f"{where}: lacks {key!r} (every recording has id and subject)")
        d = dict(d)
        if "path" not in d and isinstance(d["id"], str):
            d["path"] = f"{RECORDINGS_DIR}/{d['id']}.mcap"
        return cls(**d)

    def to_dict(self) -> dict:
        """The JSON object (fields that are None are left out)."""
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


@dataclass(frozen=True)
class SyntheticSection:
    """What the synthetic world adds to the manifest (``"synthetic"``): how it was made.

    Example:
        >>> SyntheticSection(seed=0, minutes=64.0).seed
        0

    ``config`` is the ``SynthConfig`` as a dict, ``bounds`` the design bounds of the joint
    motion, ``subjects`` one object per subject (``id``, ``index``, the style fields and its
    ``split``), ``epoch`` the clock's origin.
    """

    seed: int
    minutes: float
    generator: str = "neme.synth"
    epoch: str = ""
    config: dict = field(default_factory=dict)
    bounds: dict = field(default_factory=dict)
    subjects: list[dict] = field(default_factory=list)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "synthetic") -> SyntheticSection:
        """The section from its JSON object; unknown keys are refused."""
        if not isinstance(d, Mapping):
            raise ManifestError(f"{where} must be an object, got {d!r}")
        check_fields(cls, d, ManifestError, where=where)
        for key in ("seed", "minutes"):
            if key not in d:
                raise ManifestError(f"{where} lacks {key!r}")
        out = cls(**d)
        _expect(out.seed, int, "seed", where)
        _expect(out.minutes, (int, float), "minutes", where)
        _expect(out.subjects, list, "subjects", where)
        return out

    def to_dict(self) -> dict:
        """The JSON object, in the order the synthetic world writes it."""
        return {
            "generator": self.generator,
            "seed": self.seed,
            "epoch": self.epoch,
            "minutes": self.minutes,
            "config": self.config,
            "bounds": self.bounds,
            "subjects": self.subjects,
        }


#: The top-level keys of a :data:`SYNTHETIC_FORMAT_V1` file that are now the synthetic section.
_V1_SYNTHETIC_KEYS = ("generator", "seed", "epoch", "minutes", "config", "bounds", "subjects")


@dataclass(frozen=True)
class DatasetManifest:
    """``dataset.json``: subjects by split, the recordings, and how the data was made.

    Example:
        >>> m = DatasetManifest.from_dict({
        ...     "splits": {"train": ["ana"], "test": ["cy"]},
        ...     "recordings": [{"id": "cy_1", "subject": "cy"}, {"id": "x", "subject": "zed"}]})
        >>> m.split_of(m.recordings[0]), m.split_of(m.recordings[1])
        ('test', None)
        >>> DatasetManifest.from_dict({"splits": {}, "seed": 3})
        Traceback (most recent call last):
        ...
        neme.workspace.ManifestError: dataset.json: unknown DatasetManifest field(s) ['seed']; valid fields: ['description', 'format', 'recordings', 'splits', 'synthetic']

    ``splits`` maps ``train``/``validation``/``test`` to subject ids (a split may be absent:
    it is then empty); ``recordings`` lists the recordings (None: every ``recordings/*.mcap``,
    its id and subject from the file's metadata); ``synthetic`` is set by the synthetic world
    only. The split rule is in the module docstring and is checked here.
    """

    splits: dict[str, list[str]]
    recordings: list[DatasetRecording] | None = None
    synthetic: SyntheticSection | None = None
    description: str = ""
    format: str = FORMAT

    def __post_init__(self) -> None:
        where = MANIFEST
        _expect(self.splits, dict, "splits", where)
        owner: dict[str, str] = {}
        for split, subjects in self.splits.items():
            if split not in SPLITS:
                raise ManifestError(
                    f"{where}: unknown split {split!r} in 'splits'; splits are {', '.join(SPLITS)}"
                )
            _expect(subjects, list, f"splits[{split!r}]", where)
            for s in subjects:
                _expect(s, str, f"a subject of split {split!r}", where)
                if s in owner and owner[s] != split:
                    raise ManifestError(
                        f"{where}: subject {s!r} is in splits {owner[s]!r} and {split!r}; "
                        "a subject belongs to one split"
                    )
                owner[s] = split
        if self.recordings is None:
            return
        seen: set[str] = set()
        for r in self.recordings:
            if r.id in seen:
                raise ManifestError(f"{where}: recording {r.id!r} is listed twice")
            seen.add(r.id)
            mine = owner.get(r.subject)
            if r.split is not None and mine is not None and r.split != mine:
                raise ManifestError(
                    f"{where}: recording {r.id!r} says split {r.split!r} but its subject "
                    f"{r.subject!r} is in split {mine!r} ('splits'); correct the recording's "
                    "split or remove it (the subject's split applies)"
                )

    def split_of(self, recording: DatasetRecording) -> str | None:
        """The recording's split by the rule: its subject's split, else its own, else None."""
        for split, subjects in self.splits.items():
            if recording.subject in subjects:
                return split
        return recording.split

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> DatasetManifest:
        """The manifest from its JSON object (this version's, or a synthetic v1 file)."""
        where = MANIFEST
        if not isinstance(d, Mapping):
            raise ManifestError(f"{where} must hold a JSON object, got {type(d).__name__}")
        d = dict(d)
        if d.get("format") == SYNTHETIC_FORMAT_V1:
            if "synthetic" in d:
                raise ManifestError(
                    f"{where}: unknown key 'synthetic' in a {SYNTHETIC_FORMAT_V1} file"
                )
            legacy = {k: d.pop(k) for k in _V1_SYNTHETIC_KEYS if k in d}
            d["synthetic"] = legacy
        elif d.get("format", FORMAT) != FORMAT:
            raise ManifestError(
                f"{where}: unknown format {d['format']!r}; this version reads {FORMAT!r} "
                f"and {SYNTHETIC_FORMAT_V1!r}"
            )
        check_fields(cls, d, ManifestError, where=where)
        if "splits" not in d:
            raise ManifestError(
                f"{where} lacks 'splits' (subjects by split: "
                '{"train": [...], "validation": [...], "test": [...]})'
            )
        recs = d.get("recordings")
        if recs is not None:
            _expect(recs, list, "recordings", where)
            recs = [DatasetRecording.from_dict(r) for r in recs]
        synthetic = d.get("synthetic")
        if synthetic is not None:
            synthetic = SyntheticSection.from_dict(synthetic, f"{where}: synthetic")
        return cls(
            splits=d["splits"],
            recordings=recs,
            synthetic=synthetic,
            description=_expect(d.get("description", ""), str, "description", where),
            format=FORMAT,
        )

    def to_dict(self) -> dict:
        """The JSON object of this version's format."""
        out: dict[str, Any] = {"format": FORMAT}
        if self.description:
            out["description"] = self.description
        out["splits"] = self.splits
        if self.recordings is not None:
            out["recordings"] = [r.to_dict() for r in self.recordings]
        if self.synthetic is not None:
            out["synthetic"] = self.synthetic.to_dict()
        return out

    @classmethod
    def read(cls, path: str | os.PathLike) -> DatasetManifest:
        """Read and check a ``dataset.json`` file."""
        path = Path(path)
        if not path.is_file():
            raise ManifestError(
                f"no {MANIFEST} in {path.parent}: write one (subjects by split, see "
                f"data/README.md) or generate a synthetic dataset with `neme synth --out "
                f"{path.parent}`"
            )
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise ManifestError(f"{path} is not valid JSON ({e})") from None
        try:
            return cls.from_dict(doc)
        except ManifestError as e:
            raise ManifestError(str(e).replace(MANIFEST, str(path), 1)) from None

    def write(self, path: str | os.PathLike) -> Path:
        """Write the manifest atomically (2-space JSON, keys in order); returns the path."""
        from neme.io.atomic import atomic_file

        path = Path(path)
        with atomic_file(path, "w") as f:
            f.write(json.dumps(self.to_dict(), indent=2, sort_keys=False) + "\n")
        return path


# ---------------------------------------------------------------------------------------
# robots
# ---------------------------------------------------------------------------------------
class RobotKinematics:
    """The forward kinematics of each recording's own robot, found once and loaded once.

    Example:
        >>> kin = RobotKinematics({})                 # an environment with no description
        >>> kin.choice("ergoCubSN001").source
        'embedded'
        >>> kin.for_robot("ergoCubSN001") is kin.for_robot(None)   # one model per description
        True

    The description of a robot name is :func:`robot_model.robot_for_log`'s choice (that
    robot if installed, else the closest ergoCub, else the embedded one), among the
    descriptions found through ``environ`` (default ``os.environ``) on first use. Calling the
    object with a recording gives the kinematics of ``recording.meta.robot``.
    """

    def __init__(self, environ: Mapping[str, str] | None = None) -> None:
        self._environ = environ
        self._found: list | None = None
        self._choices: dict[str, RobotChoice] = {}
        self._robots: dict[str, RobotModel] = {}
        self._kinematics: dict[str, Kinematics] = {}
        self._lock = threading.RLock()

    def choice(self, robot_name: str | None) -> RobotChoice:
        """The description chosen for ``robot_name`` and why (:class:`robot_model.RobotChoice`)."""
        from robot_model import discover_robots, robot_for_log

        key = (robot_name or "").strip()
        with self._lock:
            if key not in self._choices:
                if self._found is None:
                    self._found = discover_robots(self._environ)
                self._choices[key] = robot_for_log(key or None, found=self._found)
            return self._choices[key]

    def robot(self, robot_name: str | None) -> RobotModel:
        """The loaded description (without visuals) for ``robot_name``."""
        choice = self.choice(robot_name)
        key = str(choice.urdf)
        with self._lock:
            if key not in self._robots:
                self._robots[key] = choice.load(visuals=False)
            return self._robots[key]

    def for_robot(self, robot_name: str | None) -> Kinematics:
        """The :class:`robot_model.Kinematics` of ``robot_name``'s description."""
        from robot_model import Kinematics

        key = str(self.choice(robot_name).urdf)
        with self._lock:
            if key not in self._kinematics:
                self._kinematics[key] = Kinematics(self.robot(robot_name))
            return self._kinematics[key]

    def __call__(self, recording: Recording) -> Kinematics:
        return self.for_robot(recording.meta.robot or None)


# ---------------------------------------------------------------------------------------
# the data root
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Classifier:
    """A NeME classifier checkpoint of the data root: its name and folder."""

    name: str
    path: Path


class Workspace:
    """One data root (see the module docstring for the layout and the split rule).

    Example:
        >>> # ws = Workspace("data/demo")
        >>> # recs = ws.read_split("test"); ws.default_classifier().path
        >>> # ws.kinematics(recs[0]).keypoints(recs[0].joints)

    Args:
        root: the data root folder.
        environ: where robot descriptions are searched (default ``os.environ``).

    Reads are cached by file identity (modification time, size, inode), so the listings are
    cheap to call again and follow the files.
    """

    def __init__(self, root: str | os.PathLike, *, environ: Mapping[str, str] | None = None):
        self.root = Path(root)
        self.robots = RobotKinematics(environ)
        self._lock = threading.RLock()
        self._manifest: tuple[_StatKey, DatasetManifest] | None = None
        self._configs: dict[Path, tuple[_StatKey, dict | None]] = {}
        self._infos: dict[Path, tuple[_StatKey, DatasetRecording]] = {}

    def __repr__(self) -> str:
        return f"Workspace({str(self.root)!r})"

    # ------------------------------------------------------------------ layout
    @property
    def manifest_path(self) -> Path:
        """``<root>/dataset.json``."""
        return self.root / MANIFEST

    @property
    def recordings_dir(self) -> Path:
        """``<root>/recordings``."""
        return self.root / RECORDINGS_DIR

    @property
    def classifiers_dir(self) -> Path:
        """``<root>/neme``: NeME classifier checkpoints by name."""
        return self.root / CLASSIFIERS_DIR

    @property
    def runs_dir(self) -> Path:
        """``<root>/runs``: training and sweep runs."""
        return self.root / RUNS_DIR

    @property
    def policies_dir(self) -> Path:
        """``<root>/policies``."""
        from neme.io.rollouts import POLICIES_DIR

        return self.root / POLICIES_DIR

    @property
    def trials_path(self) -> Path:
        """``<root>/trials.csv``: a trial log for every policy (may not exist)."""
        return self.root / TRIALS

    @property
    def report_dir(self) -> Path:
        """``<root>/report``: where the demo writes its report."""
        return self.root / REPORT_DIR

    def classifier_dir(self, name: str) -> Path:
        """``<root>/neme/<name>``, where a classifier called ``name`` is trained to."""
        return self.classifiers_dir / name

    # ------------------------------------------------------------------ manifest
    def has_manifest(self) -> bool:
        """Whether ``dataset.json`` exists."""
        return self.manifest_path.is_file()

    @property
    def manifest(self) -> DatasetManifest:
        """The checked manifest (read again when the file changes).

        Raises:
            ManifestError: no manifest, not JSON, or not valid (the message says why).
        """
        key = _stat_key(self.manifest_path)
        with self._lock:
            if self._manifest is not None and self._manifest[0] == key:
                return self._manifest[1]
        manifest = DatasetManifest.read(self.manifest_path)
        with self._lock:
            if key is not None:
                self._manifest = (key, manifest)
        return manifest

    def manifest_sha256(self) -> str:
        """SHA-256 of ``dataset.json`` (the data's identity in checkpoints)."""
        return hashlib.sha256(self.manifest_path.read_bytes()).hexdigest()

    def recording_files(self) -> list[Path]:
        """Every ``recordings/*.mcap`` file, sorted by name."""
        folder = self.recordings_dir
        if not folder.is_dir():
            return []
        return sorted(p for p in folder.glob("*.mcap") if p.is_file())

    def _discovered(self) -> list[DatasetRecording]:
        """The recordings of a manifest without ``recordings``: the files, by their metadata."""
        from neme.io import NemeIOError
        from neme.io.mcap import recording_info

        out = []
        for p in self.recording_files():
            key = _stat_key(p)
            with self._lock:
                hit = self._infos.get(p)
            if hit is not None and hit[0] == key:
                out.append(hit[1])
                continue
            try:
                meta = recording_info(p).get("metadata") or {}
            except (NemeIOError, OSError) as e:
                raise WorkspaceError(
                    f"{p}: cannot read its summary ({e}); list it in {self.manifest_path} "
                    "'recordings' with its id and subject, or remove the file"
                ) from None
            rel = p.relative_to(self.root).as_posix()
            entry = DatasetRecording(
                str(meta.get("id") or p.stem), rel, str(meta.get("subject") or "")
            )
            with self._lock:
                if key is not None:
                    self._infos[p] = (key, entry)
            out.append(entry)
        return out

    def recordings(self, split: str | None = None) -> list[DatasetRecording]:
        """The manifest's recordings (all, or those of ``split`` by the split rule), by id.

        Raises:
            ManifestError: no valid manifest, or ``split`` is not a split name.
        """
        manifest = self.manifest
        if split is not None and split not in SPLITS:
            raise ManifestError(f"unknown split {split!r}; splits are {', '.join(SPLITS)}")
        entries = manifest.recordings if manifest.recordings is not None else self._discovered()
        if manifest.recordings is None:
            counts: dict[str, list[str]] = {}
            for e in entries:
                counts.setdefault(e.id, []).append(e.path)
            twice = {k: v for k, v in counts.items() if len(v) > 1}
            if twice:
                rid, paths = next(iter(twice.items()))
                raise WorkspaceError(
                    f"{self.recordings_dir}: id {rid!r} is used by {', '.join(paths)}; list the "
                    f"recordings in {self.manifest_path} 'recordings' with distinct ids"
                )
        entries = sorted(entries, key=lambda e: e.id)
        if split is None:
            return entries
        return [e for e in entries if manifest.split_of(e) == split]

    def entry(self, recording_id: str) -> DatasetRecording:
        """The manifest's entry of ``recording_id``.

        Raises:
            UnknownRecordingError: naming the known ids.
        """
        entries = self.recordings()
        for e in entries:
            if e.id == recording_id:
                return e
        known = [e.id for e in entries]
        shown = ", ".join(known[:20]) + (f", ... ({len(known)} in all)" if len(known) > 20 else "")
        raise UnknownRecordingError(
            f"no recording {recording_id!r} in {self.manifest_path}; known: {shown or 'none'}"
        )

    def split_of(self, recording: str | DatasetRecording) -> str | None:
        """The split of a recording (an id or an entry) by the split rule; None: in none."""
        entry = recording if isinstance(recording, DatasetRecording) else self.entry(recording)
        return self.manifest.split_of(entry)

    def splits(self) -> dict[str, list[str]]:
        """Subject ids by split, every split named (empty when the manifest has none)."""
        return {s: list(self.manifest.splits.get(s, [])) for s in SPLITS}

    def path(self, recording_id: str) -> Path:
        """The file of recording ``recording_id`` (always inside the data root)."""
        return self.root / self.entry(recording_id).path

    def read(self, recording_id: str) -> Recording:
        """Recording ``recording_id`` at the canonical 10 Hz, with the manifest's id and subject.

        Raises:
            UnknownRecordingError: not in the manifest.
            WorkspaceError: the manifest lists a file that does not exist.
        """
        from neme.io.mcap import read_recording

        entry = self.entry(recording_id)
        path = self.root / entry.path
        if not path.is_file():
            raise WorkspaceError(
                f"{self.manifest_path} lists recording {entry.id!r} at {entry.path}, which "
                f"does not exist in {self.root}; add the file or correct its path"
            )
        rec = read_recording(path)
        meta = rec.meta
        if meta.id != entry.id or (entry.subject and meta.subject != entry.subject):
            meta = dataclasses.replace(meta, id=entry.id, subject=entry.subject or meta.subject)
            rec = dataclasses.replace(rec, meta=meta)
        return rec

    def read_split(self, split: str, *, progress: bool = False) -> list[Recording]:
        """Every recording of ``split``, read at 10 Hz, sorted by id."""
        from tqdm.auto import tqdm

        entries = self.recordings(split)
        bar = tqdm(entries, desc=f"reading {split}", unit="rec", disable=not progress)
        return [self.read(e.id) for e in bar]

    # ------------------------------------------------------------------ classifiers
    def _classifier_config(self, path: Path) -> dict | None:
        from neme.classifier.models.checkpoint import CLASSIFIER_KIND
        from neme.classifier.models.checkpoint import FORMAT as CHECKPOINT_FORMAT

        key = _stat_key(path)
        with self._lock:
            hit = self._configs.get(path)
            if hit is not None and hit[0] == key:
                return hit[1]
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            doc = None
        ok = (
            isinstance(doc, dict)
            and doc.get("format") == CHECKPOINT_FORMAT
            # the kind: at the top (version 2), else in version 1's "extra"
            and doc.get("kind", (doc.get("extra") or {}).get("kind", CLASSIFIER_KIND))
            == CLASSIFIER_KIND
        )
        out = doc if ok else None
        if key is not None:
            with self._lock:
                self._configs[path] = (key, out)
        return out

    def classifier_config(self, folder: str | os.PathLike) -> dict:
        """The ``config.json`` of the classifier checkpoint in ``folder`` (cached by file
        identity); empty when it is not a NeME classifier's."""
        from neme.classifier.models.checkpoint import CONFIG

        return self._classifier_config(Path(folder) / CONFIG) or {}

    def classifiers(self) -> list[Classifier]:
        """The NeME classifiers: ``neme/<name>/`` (named ``<name>``, sorted), then every
        checkpoint folder under ``runs/`` (named by its path from the root, without a trailing
        ``/checkpoint``: ``runs/<slug>``). A folder counts when its ``config.json`` is a NeME
        classifier checkpoint's (policies' weights are not classifiers)."""
        from neme.classifier.models.checkpoint import CONFIG

        out: list[Classifier] = []
        for cfg in sorted(self.classifiers_dir.glob(f"*/{CONFIG}")):
            if self._classifier_config(cfg) is not None:
                out.append(Classifier(cfg.parent.name, cfg.parent))
        for cfg in sorted(self.runs_dir.glob(f"**/{CONFIG}")):
            if self._classifier_config(cfg) is not None:
                name = cfg.parent.relative_to(self.root).as_posix()
                name = name[: -len("/checkpoint")] if name.endswith("/checkpoint") else name
                out.append(Classifier(name, cfg.parent))
        return out

    def classifier(self, name: str) -> Classifier:
        """The classifier called ``name`` in :meth:`classifiers`.

        Raises:
            UnknownClassifierError: naming the known classifiers.
        """
        found = self.classifiers()
        for c in found:
            if c.name == name:
                return c
        raise UnknownClassifierError(
            f"no NeME checkpoint {name!r} in {self.root}; known: "
            f"{', '.join(c.name for c in found) or 'none (train one with neme train)'}"
        )

    def default_classifier(self) -> Classifier:
        """The classifier used when none is named: ``neme/lstm_L32``, else the first under
        ``neme/`` by name.

        Raises:
            UnknownClassifierError: ``neme/`` holds none (the message says how to train one).
        """
        mine = [c for c in self.classifiers() if c.path.parent == self.classifiers_dir]
        for c in mine:
            if c.name == DEFAULT_CLASSIFIER:
                return c
        if mine:
            return mine[0]
        raise UnknownClassifierError(
            f"no NeME checkpoint in {self.classifiers_dir}; train one with `neme train "
            f"--dataset {self.root} --out {self.classifier_dir(DEFAULT_CLASSIFIER)} --arch lstm "
            "--window 32` or pass --neme DIR"
        )

    # ------------------------------------------------------------------ policies
    def policies(self, names: Iterable[str] | None = None) -> list[Policy]:
        """The policies under ``policies/`` (sorted by name), or the ones ``names`` asks for,
        in that order.

        Raises:
            PolicyError: a name that is not a policy (the known ones are named), or a
                malformed policy folder.
        """
        from neme.io.rollouts import PolicyError, list_policies

        found = list_policies(self.root)
        if names is None:
            return found
        by_name = {p.name: p for p in found}
        wanted = list(names)
        missing = [w for w in wanted if w not in by_name]
        if missing:
            raise PolicyError(
                f"no policy {', '.join(missing)} in {self.policies_dir}; "
                f"policies: {', '.join(by_name) or 'none'}"
            )
        return [by_name[w] for w in wanted]

    def policy(self, name: str) -> Policy:
        """The policy called ``name``."""
        return self.policies([name])[0]

    def rollouts(self, policy: str, checkpoint: str) -> dict[str, Path]:
        """Recording id -> rollout file of one checkpoint of a policy."""
        return self.policy(policy).rollout_paths(checkpoint)

    def scores_dir(self, policy: str) -> Path:
        """``policies/<policy>/scores``: the score caches of a policy (one file per NeME)."""
        from neme.evaluation.scoring import SCORES_DIR

        return self.policy(policy).root / SCORES_DIR

    # ------------------------------------------------------------------ trial logs
    def trial_logs(
        self, policies: Sequence[Policy] | None = None, extra: Iterable[str | os.PathLike] = ()
    ) -> list[Path]:
        """Every trial log that applies, each once: ``extra`` files first, then for each policy
        (default: every policy) its ``trials.csv`` (real deployments) or, without one, its
        bench log ``bench/trials.csv`` (simulated trials), then ``<root>/trials.csv``.

        Which trials a rate is made of is :meth:`success_rates`' rule (robot first)."""
        pols = self.policies() if policies is None else policies
        paths = [Path(p) for p in extra]
        for pol in pols:
            robot, bench = pol.trials_path(), pol.root / BENCH_TRIALS
            if robot is not None:
                paths.append(robot)
            elif bench.is_file():
                paths.append(bench)
        if self.trials_path.is_file():
            paths.append(self.trials_path)
        return list(dict.fromkeys(paths))

    def trials(
        self, policies: Sequence[Policy] | None = None, extra: Iterable[str | os.PathLike] = ()
    ) -> pd.DataFrame | None:
        """The trials each policy is rated on, from :meth:`trial_logs` (None: no log), with a
        ``source`` column: ``"robot"`` or ``"bench"`` (:data:`SR_SOURCES` names them).

        Example:
            >>> import tempfile
            >>> Workspace(tempfile.mkdtemp()).trials() is None    # no trial log
            True

        **One source per policy, robot first.** A log is the bench's (simulated trials) when
        its header has the bench's own columns (``failed_rule`` and ``wall_s``, as
        ``policies/<name>/bench/trials.csv``); any other log holds real deployments. A policy
        with any robot trial (in its ``trials.csv``, ``<root>/trials.csv`` or an ``extra`` file)
        is rated on its robot trials only; a policy with none, on its bench trials. Robot and
        simulated trials are never pooled in one rate.
        """
        import pandas as pd

        from neme.evaluation.success import read_trials

        frames = []
        for p in self.trial_logs(policies, extra):
            frame = read_trials(p)
            bench = all(c in frame.columns for c in _BENCH_COLUMNS)
            frames.append(frame[list(_TRIAL_KEY)].assign(source=BENCH if bench else ROBOT))
        if not frames:
            return None
        trials = pd.concat(frames, ignore_index=True)
        robot = set(trials.loc[trials["source"] == ROBOT, "policy"])
        keep = (trials["source"] == ROBOT) | ~trials["policy"].isin(robot)
        return trials[keep].reset_index(drop=True)

    def success_rates(
        self, policies: Sequence[Policy] | None = None, extra: Iterable[str | os.PathLike] = ()
    ) -> pd.DataFrame | None:
        """:func:`neme.evaluation.success.success_rates` of :meth:`trials` (None: no log), with
        their ``source`` column."""
        from neme.evaluation.success import success_rates

        trials = self.trials(policies, extra)
        if trials is None:
            return None
        source = dict(zip(trials["policy"], trials["source"]))
        rates = success_rates(trials.drop(columns="source"))
        rates["source"] = rates["policy"].map(source)
        return rates

    # ------------------------------------------------------------------ robots
    def robot_choice(self, robot_name: str | None) -> RobotChoice:
        """The description chosen for recordings made on ``robot_name``, and why."""
        return self.robots.choice(robot_name)

    def kinematics_for(self, robot_name: str | None) -> Kinematics:
        """The kinematics of ``robot_name``'s description (each loaded once per workspace)."""
        return self.robots.for_robot(robot_name)

    def kinematics(self, recording: Recording) -> Kinematics:
        """The kinematics of the robot ``recording`` was recorded on (``meta.robot``)."""
        return self.robots(recording)


__all__ = [
    "DEFAULT_CLASSIFIER",
    "FORMAT",
    "MANIFEST",
    "SPLITS",
    "SR_SOURCES",
    "Classifier",
    "DatasetManifest",
    "DatasetRecording",
    "ManifestError",
    "RobotKinematics",
    "SyntheticSection",
    "UnknownClassifierError",
    "UnknownRecordingError",
    "Workspace",
    "WorkspaceError",
]
