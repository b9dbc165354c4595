"""The ``neme`` command: thin wrappers over the library.

Example:
    $ neme app --data data/demo                         # the web app on http://127.0.0.1:7860
    $ neme import log.mat --out data/lab/recordings     # a robot-logger .mat as MCAP at 10 Hz
    $ neme robots                                       # installed robot descriptions
    $ neme export data/demo/recordings/s01_session1.mcap --out exported/
    $ neme import-labels data/demo/recordings/s01_session1.mcap exported/s01_session1.eaf --author ana
    $ neme demo                                         # build the demo data (data/demo)
    $ neme synth --out data/demo --minutes 64 --subjects 8 --seed 0
    $ neme info data/demo/recordings/s01_session1.mcap
    $ neme plot data/demo/recordings/s01_session1.mcap --out s01.html
    $ neme train --dataset data/demo --out runs/lstm_L32 --arch lstm --window 32
    $ neme sweep --dataset data/demo --out runs/sweep --grid reduced --results results
    $ neme evaluate runs/lstm_L32 --dataset data/demo --split test
    $ neme predict runs/lstm_L32 data/demo/recordings/s02_session1.mcap
    $ neme policy train --dataset data/demo            # baseline policies xbg, xbg_rgb + rollouts
    $ neme policy train --dataset data/demo --name tf_s1 --arch transformer --seed 1
    $ neme zoo --data data/demo --workers 2             # the policy zoo: trained, scored, benched
    $ neme score --data data/demo                       # mA, mF1, DTW of every checkpoint
    $ neme select --data data/demo --policy xbg --trials trials.csv
    $ neme report --data data/demo --out results/policies
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
import traceback
from collections.abc import Sequence
from pathlib import Path

from neme.errors import NemeError
from neme.io.interchange import FORMATS as LABEL_FORMATS

log = logging.getLogger("neme")


class UsageError(NemeError, ValueError):
    """Options that do not go together, or one that is missing; the message names the flags."""


#: Errors about the user's own files: their message names the file.
_FILE_ERRORS = (
    FileNotFoundError,
    FileExistsError,
    PermissionError,
    IsADirectoryError,
    NotADirectoryError,
)


def _cmd_synth(args: argparse.Namespace) -> int:
    from neme.synth import SynthConfig, generate_dataset

    config = SynthConfig(difficulty=args.difficulty)
    t0 = time.perf_counter()
    out = generate_dataset(
        Path(args.out),
        minutes=args.minutes,
        subjects=args.subjects,
        seed=args.seed,
        config=config,
        progress=not args.quiet,
        workers=args.workers,
        camera=args.camera,
    )
    print(f"wrote {out} in {time.perf_counter() - t0:.1f} s")
    print(_dataset_summary(Path(args.out)))
    return 0


def _segments_table(segments, duration_s: float) -> list[str]:
    from neme.behaviours import BEHAVIOURS

    lines = [f"  {'behaviour':<12} {'segments':>8} {'seconds':>9} {'share':>6}"]
    for b in BEHAVIOURS:
        mine = [s for s in segments if s.behaviour == b.name]
        secs = sum(s.duration_s for s in mine)
        share = secs / duration_s if duration_s > 0 else 0.0
        lines.append(f"  {b.name:<12} {len(mine):>8} {secs:>9.1f} {share:>6.1%}")
    return lines


def _recording_summary(path: Path, on_bad: str = "refuse") -> str:
    from neme.io.mcap import read_recording, recording_info

    info = recording_info(path)
    rec = read_recording(path, on_bad=on_bad)
    joint_msgs = info["topics"].get(info.get("joint_topic") or "", {}).get("messages", 0)
    native = joint_msgs / info["duration_s"] if info.get("duration_s") else float("nan")
    lines = [
        f"{path.name}: id {rec.meta.id!r}, robot {rec.meta.robot}, subject {rec.meta.subject or '-'}, "
        f"source {rec.meta.source or '-'}, {info['size_bytes'] / 1e6:.1f} MB",
        f"  duration {rec.duration_s:.1f} s; recorded at {native:.3g} Hz, read at {rec.rate_hz:g} Hz "
        f"({len(rec)} frames)",
        "  channels:",
    ]
    for bad in rec.meta.extra.get("bad_values", []):
        lines.insert(2, f"  bad values: {bad['channel']}.{bad['column']}: {bad['frames']} frames "
                        f"{bad['kind']} (first at frames {bad['first'][:5]})")  # fmt: skip
    for name, ch in rec.channels.items():
        lines.append(f"    {name:<16} {ch.data.shape[1]:>3} columns  [{ch.unit}]")
    lines.append("  joints: " + ", ".join(rec.channels["joints"].names))
    lines.append("  topics:")
    for topic, t in info["topics"].items():
        lines.append(f"    {topic:<26} {t['schema']:<32} {t['messages']:>8} messages")
    from neme.camera.sidecar import read_streams

    streams, broken = read_streams(path)
    for st in streams:
        problems = len(st.report.problems()) if st.report else 0
        lines.append(
            f"  camera {st.name}: {st.size[0]} x {st.size[1]}, {len(st.table)} frames"
            + (f" at {st.rate_hz:.3g} Hz" if st.rate_hz else "")
            + (f", {problems} import problem(s): neme camera {path}" if problems else "")
        )
    lines += [f"  camera: {b}" for b in broken]
    lines.append(f"  segments ({len(rec.segments)}):")
    lines += _segments_table(rec.segments, len(rec) / rec.rate_hz)
    return "\n".join(lines)


def _dataset_summary(root: Path) -> str:
    from neme.workspace import SPLITS, Workspace

    ws = Workspace(root)
    entries = ws.recordings()

    def minutes(recs) -> float:
        from neme.io.mcap import recording_info

        total = 0.0
        for r in recs:
            if r.duration_s is None:
                total += recording_info(root / r.path)["duration_s"]
            else:
                total += r.duration_s
        return total / 60

    synthetic = ws.manifest.synthetic
    lines = [
        f"dataset {root}: {len(entries)} recordings, {minutes(entries):.1f} minutes"
        + (f", seed {synthetic.seed}" if synthetic is not None else "")
    ]
    splits = ws.splits()
    for split in SPLITS:
        recs = ws.recordings(split)
        lines.append(
            f"  {split:<10} subjects {', '.join(splits[split]):<28} recordings {len(recs):>3}, "
            f"{minutes(recs):6.1f} min"
        )
    unsplit = [r for r in entries if ws.split_of(r) is None]
    if unsplit:
        lines.append(f"  {'no split':<10} {'':<37} recordings {len(unsplit):>3}")
    totals: dict[str, list[float]] = {}
    for r in entries:
        for name, (count, secs) in (r.behaviours or {}).items():
            c, s = totals.setdefault(name, [0, 0.0])
            totals[name] = [c + count, s + secs]
    if totals:
        all_s = sum(v[1] for v in totals.values())
        lines.append(f"  {'behaviour':<12} {'events':>7} {'minutes':>8} {'share':>6}")
        for name, (count, secs) in totals.items():
            lines.append(f"  {name:<12} {count:>7} {secs / 60:>8.1f} {secs / all_s:>6.1%}")
    return "\n".join(lines)


def _cmd_info(args: argparse.Namespace) -> int:
    path = Path(args.path)
    if path.is_dir():
        print(_dataset_summary(path))
    else:
        print(_recording_summary(path, args.on_bad))
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from neme.io.labels import LabelStore
    from neme.io.mcap import read_recording
    from neme.plot import recording_figure

    path = Path(args.path)
    rec = read_recording(path)
    segments = None
    if args.labels:
        segments = LabelStore(path).load().segments
    fig = recording_figure(rec, segments, max_points=args.max_points)
    out = Path(args.out) if args.out else Path(path.name + ".html")
    fig.write_html(out, include_plotlyjs=True, full_html=True)
    print(f"wrote {out}")
    return 0


def _attribute_docs(cls: type) -> dict[str, str]:
    """The ``Attributes:`` table of a class docstring: field name -> its text up to the first
    ``"; "`` (the rest is detail for the reference), with reST roles and literals unwrapped."""
    import inspect
    import re

    lines = (inspect.getdoc(cls) or "").splitlines()
    if "Attributes:" not in [line.strip() for line in lines]:
        return {}
    start = [line.strip() for line in lines].index("Attributes:") + 1
    entries: dict[str, list[str]] = {}
    indent, current = None, None
    for line in lines[start:]:
        if not line.strip():
            break
        depth = len(line) - len(line.lstrip())
        indent = depth if indent is None else indent
        if depth < indent:
            break
        match = re.match(r"(\w+(?:, \w+)*): (.*)", line.strip())
        if depth == indent and match:
            current = match.group(1).split(", ")
            for name in current:
                entries[name] = [match.group(2)]
        elif current:
            for name in current:
                entries[name].append(line.strip())
    out = {}
    for name, parts in entries.items():
        text = re.sub(r":\w+:`~?([^`]+)`", r"\1", " ".join(parts))
        out[name] = text.replace("``", "").split("; ")[0].rstrip(".")
    return out


def add_config_options(
    parser: argparse.ArgumentParser,
    cls: type,
    names: Sequence[str],
    flags: dict[str, str] | None = None,
) -> tuple[str, ...]:
    """Add an option per field ``names`` of the dataclass ``cls``; returns the names.

    The flag is ``--field-name`` (or ``flags[field]``), the destination the field's name, the
    default the field's, ``type`` from its annotation (``tuple[int, ...]`` takes one value or
    more; ``X | None`` defaults to None), ``choices`` from ``metadata["choices"]`` and the help
    from ``metadata["help"]`` or the class docstring's ``Attributes:`` table.

    Example:
        >>> import dataclasses
        >>> @dataclasses.dataclass
        ... class Config:
        ...     '''Attributes:
        ...         batch_size: windows per step.
        ...         mode: how; see the guide.
        ...     '''
        ...     batch_size: int = 256
        ...     mode: str = dataclasses.field(default="a", metadata={"choices": ("a", "b")})
        >>> p = argparse.ArgumentParser(prog="demo")
        >>> add_config_options(p, Config, ["batch_size", "mode"])
        ('batch_size', 'mode')
        >>> p.parse_args(["--batch-size", "8"])
        Namespace(batch_size=8, mode='a')
        >>> "windows per step" in p.format_help(), "{a,b}" in p.format_help()
        (True, True)
    """
    import dataclasses
    import types
    import typing

    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    docs = _attribute_docs(cls)
    for name in names:
        f = fields[name]
        kind = hints[name]
        if typing.get_origin(kind) in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(kind) if a is not type(None)]
            kind = next((a for a in args if a in (int, float, str) or typing.get_origin(a)), str)
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            raise TypeError(f"{cls.__name__}.{name} has no default; it cannot be an option")
        kw: dict = {"dest": name, "default": default}
        if typing.get_origin(kind) is tuple:
            kw.update(nargs="+", type=typing.get_args(kind)[0])
            kw["default"] = None if default is None else list(default)
        elif kind in (int, float, str):
            kw["type"] = kind
        else:
            raise TypeError(f"{cls.__name__}.{name}: {kind} cannot be an option")
        if "choices" in f.metadata:
            kw["choices"] = tuple(f.metadata["choices"])
        text = f.metadata.get("help", docs.get(name))
        if text:
            kw["help"] = text
        parser.add_argument((flags or {}).get(name, "--" + name.replace("_", "-")), **kw)
    return tuple(names)


class _DeferredOptions(argparse.ArgumentParser):
    """The subcommands' parser: one given ``add_options`` adds its options when first used
    (parsing or help), since they come from config dataclasses whose modules import PyTorch,
    which the other commands skip."""

    add_options = None

    def _ready(self) -> None:
        add, self.add_options = self.add_options, None
        if add is not None:
            add(self)

    def parse_known_args(self, args=None, namespace=None):
        self._ready()
        return super().parse_known_args(args, namespace)

    def format_usage(self) -> str:
        self._ready()
        return super().format_usage()

    def format_help(self) -> str:
        self._ready()
        return super().format_help()


#: ``neme policy train``'s options: PolicyConfig fields (all but the observation).
_POLICY_OPTIONS = (
    "variant",
    "architecture",
    "window",
    "horizon",
    "hidden",
    "layers",
    "epochs",
    "lr",
    "batch_size",
    "seed",
    "stride",
    "data_fraction",
)
#: The options the baselines take (the others need ``--name``).
_BASELINE_OPTIONS = ("epochs", "seed", "hidden", "layers")


def _policy_train_options(parser: argparse.ArgumentParser) -> None:
    from neme.evaluation.policies import PolicyConfig

    add_config_options(parser, PolicyConfig, _POLICY_OPTIONS, {"architecture": "--arch"})


#: ``neme train``'s options: ModelConfig fields, then TrainConfig fields.
_TRAIN_MODEL_OPTIONS = ("architecture", "layers", "hidden", "dropout", "window")
_TRAIN_OPTIONS = (
    "stride",
    "eval_stride",
    "boundary",
    "lr",
    "weight_decay",
    "sigma",
    "epochs",
    "patience",
    "batch_size",
    "seed",
)
#: ``neme sweep``'s options: SweepConfig fields.
_SWEEP_OPTIONS = ("grid", "seeds", "workers", "architectures", "windows")


def _train_options(s: argparse.ArgumentParser) -> None:
    from neme.classifier.models import ModelConfig
    from neme.classifier.train import TrainConfig

    s.add_argument("--dataset", required=True, help="dataset folder (dataset.json + recordings/)")
    s.add_argument("--out", required=True, help="checkpoint folder to write")
    add_config_options(s, ModelConfig, _TRAIN_MODEL_OPTIONS, {"architecture": "--arch"})
    add_config_options(s, TrainConfig, _TRAIN_OPTIONS)
    s.add_argument("--threads", type=int, default=2, help="torch threads (fixed, for determinism)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")


def _engine_options(s: argparse.ArgumentParser, what: str) -> None:
    """``--engine`` and where Ray runs (:mod:`neme.cluster`)."""
    g = s.add_argument_group("engine")
    g.add_argument(
        "--engine",
        choices=("local", "ray"),
        default="local",
        help=f"local: {what} in a pool of --workers processes on this machine; ray: on a Ray "
        "cluster, one CPU each, as many at once as it has CPUs (needs pip install -e '.[ray]')",
    )
    g.add_argument(
        "--address",
        default=None,
        help="with --engine ray: the cluster (HOST:PORT of `ray start --head`, auto, or "
        "ray://HOST:10001 with ray[client]); default: a private cluster on this machine for this run",
    )
    g.add_argument(
        "--ray-cpus", type=int, default=None, help="the private cluster's CPUs (default: all)"
    )


def _ray_options(args: argparse.Namespace):
    from neme.cluster import RayOptions

    if args.engine != "ray" and (args.address or args.ray_cpus):
        raise UsageError("--address and --ray-cpus go with --engine ray")
    return RayOptions(address=args.address, cpus=args.ray_cpus)


def _sweep_options(s: argparse.ArgumentParser) -> None:
    from neme.classifier.sweep import SweepConfig

    s.add_argument("--dataset", required=True)
    s.add_argument("--out", required=True, help="sweep folder (runs/<slug>/, runs.csv)")
    add_config_options(s, SweepConfig, _SWEEP_OPTIONS, {"architectures": "--arch"})
    s.add_argument("--results", default=None, help="folder for table1.md/.csv (default: --out)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    _engine_options(s, "runs train")


def _cmd_train(args: argparse.Namespace) -> int:
    from neme.classifier.models import ModelConfig
    from neme.classifier.train import TrainConfig, train

    model = ModelConfig(**{name: getattr(args, name) for name in _TRAIN_MODEL_OPTIONS})
    config = TrainConfig(model, **{name: getattr(args, name) for name in _TRAIN_OPTIONS})
    result = train(
        config, Path(args.dataset), Path(args.out), progress=not args.quiet, threads=args.threads
    )
    for split in ("validation", "test"):
        m = result.metrics[split]
        print(
            f"{split:<10} accuracy {m['accuracy']:.3f}  macro-F1 {m['macro_f1']:.3f}  "
            f"({m['n']} windows)"
        )
    print(
        f"best epoch {result.best_epoch} of {result.epochs_run}; checkpoint {result.checkpoint} "
        f"({result.seconds:.1f} s)"
    )
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from neme.classifier.sweep import SweepConfig, run_sweep

    result = run_sweep(
        Path(args.dataset),
        Path(args.out),
        SweepConfig(**{name: getattr(args, name) for name in _SWEEP_OPTIONS}),
        progress=not args.quiet,
        results_dir=Path(args.results) if args.results else None,
        engine=args.engine,
        ray=_ray_options(args),
    )
    print(result.table_markdown)
    print(
        f"{len(result.rows)} finished runs ({result.trained} trained now) in "
        f"{result.seconds:.0f} s; wrote " + ", ".join(str(p) for p in result.files.values())
    )
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from neme.classifier.evaluate import EvaluationError, evaluate_checkpoint
    from neme.workspace import Workspace

    paths = [Path(p) for p in args.recordings]
    if args.dataset:
        ws = Workspace(Path(args.dataset))
        paths += [ws.path(r.id) for r in ws.recordings(args.split)]
    if not paths:
        raise EvaluationError("give recordings, or --dataset DIR [--split test]")
    result = evaluate_checkpoint(
        Path(args.checkpoint),
        paths,
        labels="sidecar" if args.labels else "ground_truth",
        stride=args.stride,
    )
    print(json.dumps(result.to_dict(), indent=2) if args.json else result.format())
    return 0


def _cmd_predict(args: argparse.Namespace) -> int:
    from neme.classifier.predict import predict_file

    t0 = time.perf_counter()
    preds, path = predict_file(
        Path(args.checkpoint),
        Path(args.recording),
        Path(args.out) if args.out else None,
        precision=args.precision,
    )
    counts = {c: int((preds.predicted == i).sum()) for i, c in enumerate(preds.classes)}
    print(
        f"wrote {path}: {len(preds.timestamps)} frames in {time.perf_counter() - t0:.1f} s; "
        "frames per predicted behaviour: " + ", ".join(f"{c} {n}" for c, n in counts.items())
    )
    return 0


def _neme_checkpoint(args: argparse.Namespace) -> Path:
    from neme.classifier.evaluate import EvaluationError
    from neme.classifier.models.checkpoint import CONFIG
    from neme.workspace import UnknownClassifierError, Workspace

    if not args.neme:
        try:
            return Workspace(Path(args.data)).default_classifier().path
        except UnknownClassifierError as exc:
            raise EvaluationError(str(exc)) from None
    path = Path(args.neme)
    if not (path / CONFIG).is_file():
        raise EvaluationError(
            f"no NeME checkpoint at {path} (no {CONFIG}); train one with `neme train "
            f"--dataset {args.data} --out {path} --arch lstm --window 32` or pass another --neme DIR"
        )
    return path


def _policies(args: argparse.Namespace):
    from neme.io.rollouts import PolicyError
    from neme.workspace import Workspace

    ws = Workspace(Path(args.data))
    wanted = getattr(args, "policy", None) or []
    if isinstance(wanted, str):
        wanted = [wanted]
    if not ws.policies():
        raise PolicyError(
            f"no policies in {ws.policies_dir}; make the baselines "
            f"with `neme policy train --dataset {args.data}` or add a policy folder "
            "(see data/README.md)"
        )
    return ws.policies(wanted or None)


def _scores(args: argparse.Namespace, policies):
    from neme.evaluation.scoring import score_policies
    from neme.workspace import Workspace

    ws = Workspace(Path(args.data))
    return score_policies(
        policies,
        ws.read_split(args.split),
        _neme_checkpoint(args),
        kinematics=ws.kinematics,
        stride=args.stride,
        cache=not args.no_cache,
        progress=not args.quiet,
    )


def _trials(args: argparse.Namespace, policies):
    """Every trial log that applies: --trials files, each policy's trials.csv, <data>/trials.csv."""
    from neme.workspace import Workspace

    return Workspace(Path(args.data)).success_rates(policies, args.trials or ())


def _trial_table(args: argparse.Namespace, policies):
    """The trials behind :func:`_trials`' success rates (one source per policy)."""
    from neme.workspace import Workspace

    return Workspace(Path(args.data)).trials(policies, args.trials or ())


def _cmd_demo(args: argparse.Namespace) -> int:
    from neme.demo import build_demo

    t0 = time.perf_counter()
    demo = build_demo(Path(args.data), progress=not args.quiet, bench=not args.no_bench)
    steps = ", ".join(f"{k} {v:.0f} s" for k, v in demo.built.items())
    print(f"demo data ready in {demo.root} ({time.perf_counter() - t0:.0f} s: {steps})")
    print(f"  NeME {demo.neme}; policies " + ", ".join(demo.policies))
    return 0


def _cmd_import(args: argparse.Namespace) -> int:
    import dataclasses

    from neme.io.robometry import ImportConfig, import_mat, list_channels
    from robot_model import robot_for_log

    if args.channels:
        print("\n".join(list_channels(args.file)))
        return 0
    config = ImportConfig()
    changes = {
        k: v
        for k, v in (
            ("joints", args.joints_channel),
            ("currents", args.currents_channel),
            ("walking", args.walking_channel),
            ("camera", args.camera_channel),
        )
        if v
    }
    if changes:
        config = dataclasses.replace(config, **changes)
    t0 = time.perf_counter()
    out = import_mat(
        args.file, Path(args.out), config, overwrite=args.overwrite, progress=not args.quiet
    )
    from neme.io.mcap import read_recording

    rec = read_recording(out)
    choice = robot_for_log(rec.meta.robot or None)
    print(
        f"wrote {out}: {len(rec)} frames at {rec.rate_hz:g} Hz ({rec.duration_s:.1f} s) in "
        f"{time.perf_counter() - t0:.1f} s; robot {rec.meta.robot or '?'}: {choice.reason}"
    )
    if not args.no_camera:
        _import_cameras(args.file, out, args, sources=None, fresh=True)
    return 0


def _import_cameras(
    log: str, recording: Path, args: argparse.Namespace, sources, *, fresh: bool = False
) -> None:
    """Import the log's camera streams into ``recording`` and print each stream's report."""
    from neme.camera.importer import CameraSource, import_log_cameras

    if sources is not None:
        sources = [CameraSource(c, k, Path(p)) for c, k, p in sources]
    try:
        reports = import_log_cameras(
            log, recording, sources=sources, mapping=args.camera_frames,
            overwrite=args.overwrite, progress=not args.quiet,
        )  # fmt: skip
    except NemeError as e:
        from neme.camera.sidecar import CameraError

        if not fresh:  # neme camera --import: nothing else was written
            raise
        raise CameraError(
            f"{e} (the recording {recording.name} was written; its camera was not: "
            "neme camera --import imports it again)"
        ) from e
    if not reports:
        print(f"  no camera video or frame folder beside {Path(log).name} (data/README.md)")
    for r in reports:
        print("  camera " + r.summary())
        for line in r.problems():
            print("    " + line)


def _cmd_camera(args: argparse.Namespace) -> int:
    from neme.camera.sidecar import read_streams

    rec = Path(args.recording)
    if not rec.is_file():
        raise FileNotFoundError(f"no recording {rec}")
    if args.import_log:
        sources = None
        if args.source:
            cam, kind = (args.stream or "camera_rgb").rsplit("_", 1)
            sources = [(cam, kind, args.source)]
        _import_cameras(args.import_log, rec, args, sources)
        return 0
    streams, bad = read_streams(rec)
    if not streams and not bad:
        print(f"{rec.name} has no camera stream")
    for st in streams:
        t = st.table.t_s
        print(
            f"{st.name} ({st.kind}, {st.size[0]} x {st.size[1]}): {len(st.table)} frames, "
            f"{t[-1] - t[0]:.1f} s" + (f" at {st.rate_hz:.3g} Hz" if st.rate_hz else "")
        )
        for line in st.report.problems() if st.report else ():
            print("  " + line)
    for line in bad:
        print(f"unreadable stream: {line}")
    return 1 if bad else 0


def _cmd_export(args: argparse.Namespace) -> int:
    from neme.io.export import export_labels, export_recording

    rec = Path(args.recording)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    if not args.labels_only:
        written.append(
            export_recording(
                rec,
                out / f"{rec.stem}.labelled.mcap",
                overwrite=args.overwrite,
                camera=None if args.camera == "none" else args.camera,
                progress=not args.quiet,
            )
        )
    written += export_labels(
        rec,
        out,
        formats=tuple(args.formats),
        overwrite=args.overwrite,
        labelstudio_url=args.labelstudio_url,
    ).values()
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _cmd_import_labels(args: argparse.Namespace) -> int:
    from neme.io.interchange import import_labels

    state = import_labels(
        Path(args.recording),
        Path(args.labels),
        author=args.author,
        fmt=args.format,
        tier=args.tier,
        annotation=args.annotation,
        t0=args.t0,
        replace_all=args.replace_all,
    )
    print(
        f"{args.recording}: labels version {state.version} ({len(state.segments)} segments) "
        f"from {args.labels}"
    )
    return 0


def _cmd_robots(args: argparse.Namespace) -> int:
    from robot_model import discover_robots, robots_table

    print(robots_table(discover_robots()))
    return 0


def _cmd_app_user(args: argparse.Namespace) -> int:
    """A line for ``--auth-file``: the user, the scrypt hash of the password, the role."""
    import getpass

    from app.accounts import ROLES, hash_password

    if ":" in args.user or not args.user.strip():
        raise UsageError(f"a user name must be non-empty and without ':', got {args.user!r}")
    if sys.stdin.isatty():
        password = getpass.getpass(f"password for {args.user}: ")
        if password != getpass.getpass("again: "):
            raise UsageError("the two passwords differ")
    else:
        password = sys.stdin.readline().rstrip("\n")
    if len(password) < 8:
        raise UsageError("a password needs at least 8 characters")
    assert args.role in ROLES
    print(f"{args.user}:{hash_password(password)}" + (":viewer" if args.role == "viewer" else ""))
    return 0


def _cmd_app(args: argparse.Namespace) -> int:
    from app.main import parse_auth, serve

    serve(
        Path(args.data),
        host=args.host,
        port=args.port,
        auth=parse_auth(args.auth, args.auth_file),
        progress=not args.quiet,
        scene_host=args.scene_host,
        bench=args.bench,
    )
    return 0


def _cmd_policy_train(args: argparse.Namespace) -> int:
    from neme.evaluation.policies import PolicyConfig, build_baselines

    t0 = time.perf_counter()
    if args.name is not None:
        return _train_named_policy(args, t0)
    default = PolicyConfig()
    custom = [o for o in _POLICY_OPTIONS
              if o not in _BASELINE_OPTIONS and getattr(args, o) != getattr(default, o)]  # fmt: skip
    if custom:
        flags = ", ".join("--arch" if o == "architecture" else "--" + o.replace("_", "-")
                          for o in custom)  # fmt: skip
        raise UsageError(
            f"{flags}: the baselines xbg and xbg_rgb take only --epochs, --seed, --hidden and "
            "--layers; name the policy with --name NAME to train it with these options"
        )
    out = build_baselines(
        Path(args.dataset),
        Path(args.out or args.dataset),
        progress=not args.quiet,
        epochs=args.epochs,
        hidden=args.hidden,
        layers=args.layers,
        seed=args.seed,
        names=tuple(args.names or ("xbg", "xbg_rgb")),
        overwrite=args.overwrite,
    )
    print(
        "baseline policies: "
        + ", ".join(f"{n} ({p})" for n, p in out.items())
        + f" in {time.perf_counter() - t0:.0f} s"
    )
    return 0


def _train_named_policy(args: argparse.Namespace, t0: float) -> int:
    """``neme policy train --name NAME``: one policy from the options, then its rollouts."""
    from neme.evaluation.policies import PolicyConfig, ensure_policy, rollout_policy
    from neme.evaluation.zoo import ZooMember
    from neme.io.rollouts import POLICIES_DIR

    if args.names:
        raise UsageError("--names picks baselines and --name names one policy: give one of them")
    config = PolicyConfig(**{o: getattr(args, o) for o in _POLICY_OPTIONS})
    member = ZooMember(args.name, config)  # checks the name
    dataset = Path(args.dataset)
    pdir = Path(args.out or args.dataset) / POLICIES_DIR / member.name
    trained = ensure_policy(
        dataset, pdir, config, not args.quiet, name=member.name, overwrite=args.overwrite
    )
    rollout_policy(pdir, dataset, "test", not args.quiet)
    state = "trained" if trained else "already trained with this config"
    print(f"policy {member.name} ({pdir}): {state}; {time.perf_counter() - t0:.0f} s")
    return 0


def _cmd_policy_rollout(args: argparse.Namespace) -> int:
    from neme.evaluation.policies.rollout import rollout_policy
    from neme.workspace import Workspace

    ws = Workspace(Path(args.data))
    for p in ws.policies(args.policy):
        paths = rollout_policy(p.root, ws.root, args.split, not args.quiet,
                               autoregressive=args.autoregressive)  # fmt: skip
        print(f"{p.name}: {len(paths)} {'autoregressive ' * args.autoregressive}rollouts")
    return 0


def _cmd_zoo(args: argparse.Namespace) -> int:
    from neme.evaluation.zoo import STAGES, ZooConfig, build_zoo, default_zoo
    from neme.workspace import Workspace

    config = ZooConfig.read(args.config) if args.config else default_zoo()
    if args.print_config:
        print(json.dumps(config.to_dict(), indent=2))
        return 0
    if not args.data:
        raise UsageError("--data DIR is required (the data root that receives policies/)")
    t0 = time.perf_counter()
    if args.neme_seeds:
        from neme.evaluation.ensemble import train_seeds

        base = Workspace(Path(args.data)).default_classifier().path.name
        seeds = range(1, args.neme_seeds + 1)
        made = train_seeds(Path(args.data), seeds, base=base, progress=not args.quiet)
        print("NeME seeds: " + ", ".join(p.name for p in made))
    result = build_zoo(
        Path(args.data),
        config,
        bench=not args.no_bench,
        workers=args.workers,
        progress=not args.quiet,
        engine=args.engine,
        ray=_ray_options(args),
    )
    for m in result.members:
        did = [("trained" if m.trained else "kept")]
        did += [f"{n} {what}" for n, what in ((m.rollouts, "rollouts"), (m.scored, "scored"),
                                              (m.trials, "trials")) if n]  # fmt: skip
        times = ", ".join(f"{s} {v:.1f} s" for s, v in m.seconds.items())
        print(f"{m.name:<14} {', '.join(did):<44} {times}")
    totals = result.stage_seconds()
    shown = [s for s in STAGES if s != "bench" or not args.no_bench]
    print("wall time per stage: " + ", ".join(f"{s} {totals[s]:.0f} s" for s in shown)
          + f"; total {time.perf_counter() - t0:.0f} s for {len(result.members)} policies, "
          f"{config.checkpoints} checkpoints")  # fmt: skip
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from neme.bench.deploy import BenchPlan, bench_policy
    from neme.evaluation.success import read_trials, success_rates
    from neme.workspace import Workspace

    plan = BenchPlan(tuple(args.behaviours.split(",")), args.trials, args.seed)
    path = bench_policy(Workspace(args.data), args.policy, args.checkpoints, plan,
                        out=args.out, progress=not args.quiet, episodes=not args.no_episodes,
                        subjects=args.subjects, workers=args.workers, engine=args.engine,
                        ray=_ray_options(args))  # fmt: skip
    sr = success_rates(read_trials(path))
    print(f"trial log: {path}")
    cols = ["checkpoint", "behaviour", "successes", "trials", "sr", "wilson_lo", "wilson_hi"]
    print(sr[cols].round(1).to_string(index=False))
    return 0


def _cmd_policy_list(args: argparse.Namespace) -> int:
    for p in _policies(args):
        cks = p.checkpoints
        rolled = sum(1 for c in cks if p.rollout_paths(c.name))
        print(
            f"{p.name:<16} {len(cks):>3} checkpoints ({cks[0].name if cks else '-'} .. "
            f"{cks[-1].name if cks else '-'}), rollouts for {rolled}; "
            f"trial log: {p.trials_path() or 'none'}"
        )
    return 0


def _format_scores(scores) -> str:
    cols = [c for c in ("checkpoint", "val_loss", "mA", "mF1", "dtw") if c in scores.rows.columns]
    table = scores.per_checkpoint()[cols]
    lines = [
        f"{scores.policy}: {len(table)} checkpoints on {len(scores.recordings)} recordings "
        "(table-2 average of wave, shake, pick, still; mA, mF1 in %, DTW in "
        f"{scores.dtw_conventions.get('unit', '')})"
    ]
    lines += [
        "  " + line
        for line in table.to_string(index=False, float_format=lambda v: f"{v:.3f}").splitlines()
    ]
    t = scores.timing
    lines.append(
        f"  scored {t['scored']}, from cache {t['cached']}; time: read {t['read_s']:.1f} s, "
        f"NeME {t['neme_s']:.1f} s, FK {t['fk_s']:.1f} s, DTW {t['dtw_s']:.1f} s"
    )
    return "\n".join(lines)


def _cmd_score(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    all_scores = _scores(args, _policies(args))
    if args.json:
        print(
            json.dumps(
                [
                    {
                        "policy": s.policy,
                        "neme": s.neme,
                        "dtw": s.dtw_conventions,
                        "timing": s.timing,
                        "rows": json.loads(s.rows.to_json(orient="records")),
                    }
                    for s in all_scores
                ],
                indent=1,
            )
        )
        return 0
    for s in all_scores:
        print(_format_scores(s))
    print(f"total {time.perf_counter() - t0:.1f} s")
    return 0


def _cmd_select(args: argparse.Namespace) -> int:
    import pandas as pd

    from neme.evaluation.report import selection_table
    from neme.evaluation.selection import rank_policies, select

    if args.table:
        table = pd.read_csv(args.table)
        table.columns = [{"mf1": "mF1", "ma": "mA"}.get(c.lower(), c) for c in table.columns]
        if "checkpoint" not in table.columns and "epoch" in table.columns:
            table["checkpoint"] = "epoch_" + table["epoch"].astype(str).str.zfill(2)
        print(select(table).format())
        if args.plot:
            from neme.evaluation.report import criteria_figure

            criteria_figure(table, Path(args.table).stem).write_html(
                args.plot, include_plotlyjs=True
            )
            print(f"wrote {args.plot}")
        return 0
    if not args.data:
        raise UsageError("give --data DIR (policies scored by NeME) or --table CSV")
    policies = _policies(args)
    all_scores = _scores(args, policies)
    success = _trials(args, policies)
    rows = []
    for s in all_scores:
        table = selection_table(s, success)
        print(f"## {s.policy}")
        print(select(table).format())
        rows.append(table.assign(policy=s.policy))
    if len(rows) > 1:
        print("## policies ranked by mF1 at their mF1-selected checkpoint")
        print(rank_policies(pd.concat(rows, ignore_index=True), by="mF1").to_string(index=False))
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from neme.evaluation.report import markdown_table, write_report

    policies = _policies(args)
    all_scores = _scores(args, policies)
    result = write_report(
        Path(args.out),
        all_scores,
        _trials(args, policies),
        checkpoint=args.checkpoint,
        trials=_trial_table(args, policies),
    )
    print(markdown_table(result.table2))
    for n in result.notes:
        print(n)
    page = _stakeholder(args, policies, all_scores)
    print(page[0].headline)
    print("wrote " + ", ".join(str(p) for p in [*result.files.values(), page[1]]))
    return 0


def _stakeholder(args: argparse.Namespace, policies, all_scores):
    """``stakeholder.html`` in the report's folder: the winner by the report's criterion (mF1
    unless ``--checkpoint`` names another criterion), why, figure 1, table 2, bench replays."""
    from neme.evaluation.selection import STUDY_CRITERIA
    from neme.evaluation.stakeholder import stakeholder_page, write_stakeholder
    from neme.evaluation.study import StudyError, study_policies
    from neme.workspace import Workspace

    trials = _trial_table(args, policies)
    study = None
    if trials is not None:
        try:
            study = study_policies(all_scores, trials, n_boot=args.n_boot, seed=0)
        except StudyError:
            study = None
    criterion = args.checkpoint if args.checkpoint in STUDY_CRITERIA else "mF1"
    neme = all_scores[0].neme if all_scores else {}
    page = stakeholder_page(
        Workspace(Path(args.data)),
        all_scores,
        success=_trials(args, policies),
        study=study,
        criterion=criterion,
        provenance={"data": Path(args.data).name, "split": args.split,
                    "NeME": str(neme.get("name", "")),
                    "NeME weights": str(neme.get("weights_sha256", ""))[:12]},
    )  # fmt: skip
    return page.decision, write_stakeholder(Path(args.out) / "stakeholder.html", page.html)


def _cmd_study(args: argparse.Namespace) -> int:
    from neme.evaluation.selection import STUDY_CRITERIA
    from neme.evaluation.study import display_table, study_policies, summary_lines, write_study

    criteria = dict(STUDY_CRITERIA)
    if args.criteria:
        unknown = [c for c in args.criteria if c not in STUDY_CRITERIA]
        if unknown:
            raise UsageError(
                f"unknown criteria {', '.join(unknown)}; known: {', '.join(STUDY_CRITERIA)}"
            )
        criteria = {c: STUDY_CRITERIA[c] for c in args.criteria}
    policies = _policies(args)
    all_scores = _scores(args, policies)
    study = study_policies(
        all_scores,
        _trial_table(args, policies),
        criteria=criteria,
        n_boot=args.n_boot,
        seed=args.seed,
    )
    neme = all_scores[0].neme
    files = write_study(
        Path(args.out),
        study,
        extra={
            "split": args.split,
            "neme": {k: neme.get(k) for k in ("name", "weights_sha256") if k in neme},
            "criteria_asked": list(criteria),
        },
    )
    shown = display_table(study.agreement)
    for scope in study.meta["scopes"]:
        print(f"## {scope}")
        print(shown[shown["scope"] == scope].drop(columns="scope").to_string(index=False))
    if study.missing:
        print(f"criteria without a column (not judged): {', '.join(study.missing)}")
    if study.meta.get("without_trials"):
        print(f"policies without trials (left out): {', '.join(study.meta['without_trials'])}")
    print("\n".join(summary_lines(study)))
    print(f"wrote {len(files)} files to {args.out}")
    return 0


def _scoring_args(s: argparse.ArgumentParser, data_required: bool = True) -> None:
    s.add_argument(
        "--data",
        required=data_required,
        help="data root: dataset.json, recordings/, policies/, neme/",
    )
    s.add_argument(
        "--policy", "--policies", dest="policy", nargs="+", help="policies to use (default: all)"
    )
    s.add_argument(
        "--neme",
        help="NeME checkpoint (default: <data>/neme/lstm_L32, else the first in <data>/neme)",
    )
    s.add_argument("--split", default="test", choices=("train", "validation", "test"))
    s.add_argument("--stride", type=int, default=1, help="frames between scored windows")
    s.add_argument("--no-cache", action="store_true", help="score again, ignoring <policy>/scores/")
    s.add_argument("--quiet", action="store_true", help="no progress bar")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="neme",
        description="NeME workbench: recordings, training, meta-evaluation of humanoid policies.",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")
    p.add_argument(
        "--debug",
        action="store_true",
        help="show the traceback of an error too (a user error is one line otherwise)",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_DeferredOptions)

    s = sub.add_parser(
        "synth", help="generate the synthetic HRI dataset (MCAP recordings + splits)"
    )
    s.add_argument("--out", required=True, help="output folder (recordings/ and dataset.json)")
    s.add_argument("--minutes", type=float, default=64.0, help="total minutes over all subjects")
    s.add_argument("--subjects", type=int, default=8, help="number of subjects (>= 3)")
    s.add_argument("--seed", type=int, default=0)
    from neme.synth.config import SynthConfig

    add_config_options(s, SynthConfig, ["difficulty"])
    s.add_argument("--workers", type=int, default=2, help="parallel processes")
    s.add_argument(
        "--camera",
        action="store_true",
        help="also render each recording's head camera (the stream head_rgb, 10 Hz)",
    )
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_synth)

    s = sub.add_parser(
        "import",
        help="import a YARP robot-logger (robometry) .mat log as an MCAP recording at 10 Hz",
    )
    s.add_argument("file", help="the .mat file (MATLAB v7.3 / HDF5); it is only read")
    s.add_argument(
        "--out",
        default="data/imported/recordings",
        help="folder (or .mcap file) to write (default data/imported/recordings)",
    )
    s.add_argument("--overwrite", action="store_true", help="replace an existing recording file")
    s.add_argument("--channels", action="store_true", help="list the log's channels and exit")
    s.add_argument(
        "--joints-channel", help="joint positions channel (default joints_state::positions)"
    )
    s.add_argument(
        "--currents-channel", help="motor currents channel (default motors_state::currents)"
    )
    s.add_argument("--walking-channel", help="walking command channel (default walking::command)")
    s.add_argument("--camera-channel", help="camera frames channel (default camera::*::rgb)")
    s.add_argument(
        "--no-camera",
        action="store_true",
        help="do not import the camera videos or frame folders beside the log",
    )
    _camera_frames_option(s)
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_import)

    s = sub.add_parser(
        "camera",
        help="a recording's camera streams (frames, rate, problems), or import them from its log",
    )
    s.add_argument("recording", help="the recording (.mcap)")
    s.add_argument(
        "--import",
        dest="import_log",
        metavar="LOG",
        help="import the camera streams beside this robot log (.mat) into the recording",
    )
    s.add_argument(
        "--source",
        metavar="PATH",
        help="with --import: this video or frame folder instead of the ones found beside the log",
    )
    s.add_argument(
        "--stream",
        metavar="CAMERA_KIND",
        help="with --source: its stream, e.g. realsense_rgb (the log's camera and rgb/depth)",
    )
    _camera_frames_option(s)
    s.add_argument("--overwrite", action="store_true", help="replace existing streams")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_camera)

    s = sub.add_parser(
        "export",
        help="a labelled recording as a new MCAP (labels as a topic "
        "and metadata) and its labels as CSV, JSON, Label Studio and ELAN files",
    )
    s.add_argument("recording", help="the recording (.mcap); it is only read")
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument(
        "--formats",
        nargs="+",
        default=list(LABEL_FORMATS),
        choices=LABEL_FORMATS,
    )
    s.add_argument("--labels-only", action="store_true", help="only the label files, no MCAP")
    s.add_argument(
        "--camera",
        choices=("native", "10hz", "none"),
        default="native",
        help="the recording's camera streams in the MCAP as sensor_msgs/msg/CompressedImage "
        "(JPEG; Foxglove's Image panel): every frame (native, default), the frame shown at "
        "each 10 Hz frame of the recording (10hz), or none",
    )
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument("--overwrite", action="store_true", help="replace existing output files")
    s.add_argument(
        "--labelstudio-url",
        default=None,
        metavar="PREFIX",
        help="Label Studio: the URL prefix of the exported time-series CSV in the tasks' "
        "data.csv (default: /data/local-files/?d=<out folder name>/, Label Studio's local "
        "files storage with the out folder's parent as its document root; data/README.md)",
    )
    s.set_defaults(func=_cmd_export)

    s = sub.add_parser(
        "import-labels",
        help="read labels (CSV, JSON, Label Studio, ELAN) into "
        "a recording's sidecar as a new version",
    )
    s.add_argument("recording", help="the recording (.mcap)")
    s.add_argument(
        "labels",
        help="the labels file (.csv, .json, .eaf, or a Label Studio export: JSON, JSON_MIN, CSV)",
    )
    s.add_argument("--author", required=True, help="who imports (kept in the provenance)")
    s.add_argument("--format", choices=LABEL_FORMATS, help="default: from the file")
    s.add_argument(
        "--annotation",
        metavar="ID|latest",
        help="Label Studio: the annotation (or prediction) id to read when a task has several, "
        "or latest: the one saved last",
    )
    s.add_argument("--tier", metavar="NAME", help="ELAN: the tier to read (default: behaviour)")
    s.add_argument(
        "--t0",
        type=float,
        metavar="SECONDS",
        help="Label Studio, ELAN: the origin of the file's times on the recording's clock "
        "(default: the recording's first frame; needed for labels made for another recording)",
    )
    s.add_argument(
        "--replace-all",
        action="store_true",
        help="let a file with no segment delete every label (refused otherwise)",
    )
    s.set_defaults(func=_cmd_import_labels)

    s = sub.add_parser(
        "robots",
        help="the robot descriptions found through the model path variables, and which one is used",
    )
    s.set_defaults(func=_cmd_robots)

    s = sub.add_parser(
        "app",
        help="the web app: annotate, 3D view, NeME overlay, compare "
        "policies (builds the demo data first if the data root is empty)",
    )
    s.add_argument("--data", default="data/demo", help="data root (default data/demo)")
    s.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1)")
    s.add_argument("--port", type=int, default=7860)
    s.add_argument("--auth", help="USER:PASSWORD required to log in")
    s.add_argument(
        "--auth-file",
        help="file of USER:SECRET[:ROLE] lines: SECRET a password or a hash from "
        "`neme app-user`, ROLE annotator (default) or viewer (looks, edits nothing)",
    )
    s.add_argument(
        "--scene-host",
        default=None,
        help="another name of this server to load the 3D view from, so the browser "
        "draws it in its own process (default: localhost for a page on 127.0.0.1 "
        "and back; 'same' for the page's own name)",
    )
    s.add_argument(
        "--bench",
        action="store_true",
        help="finish the demo data in the background once the page is up (`neme demo`: the "
        "bench of the demo policies, then the report); the page shows its progress and the "
        "success rates as checkpoints land",
    )
    s.add_argument("--quiet", action="store_true", help="no progress bars")
    s.set_defaults(func=_cmd_app)

    s = sub.add_parser(
        "demo",
        help="build what the demo data lacks: dataset, NeME, baseline "
        "policies, their scores, their bench trials (about 10 minutes), the report (each step "
        "skipped or resumed when done)",
    )
    s.add_argument("--data", default="data/demo", help="demo data root (default data/demo)")
    s.add_argument(
        "--no-bench",
        action="store_true",
        help="skip the bench (the report then has no success rate); `neme app --bench` "
        "runs it in the background",
    )
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_demo)

    s = sub.add_parser(
        "app-user",
        help="print an --auth-file line for a user: the scrypt hash of a password read from "
        "the terminal (or stdin) and the role",
    )
    s.add_argument("user")
    s.add_argument("--role", choices=("annotator", "viewer"), default="annotator")
    s.set_defaults(func=_cmd_app_user)

    s = sub.add_parser(
        "info", help="summarise a recording (channels, rate, joints, segments) or a dataset folder"
    )
    s.add_argument("path")
    s.add_argument(
        "--on-bad",
        choices=("refuse", "report"),
        default="refuse",
        help="NaN, infinite or impossible values: refuse the recording (default), or read it "
        "and list them",
    )
    s.set_defaults(func=_cmd_info)

    s = sub.add_parser(
        "plot", help="interactive HTML plot of a recording (joint groups, segment bands)"
    )
    s.add_argument("path")
    s.add_argument("--out", help="HTML file (default: <recording>.html in the current folder)")
    s.add_argument(
        "--labels", action="store_true", help="draw the sidecar labels instead of the ground truth"
    )
    s.add_argument(
        "--max-points", type=int, default=4000, help="points per trace (min/max decimation)"
    )
    s.set_defaults(func=_cmd_plot)

    s = sub.add_parser(
        "train", help="train one NeME classifier on a dataset folder (checkpoint folder out)"
    )
    s.add_options = _train_options
    s.set_defaults(func=_cmd_train)

    s = sub.add_parser("sweep", help="the table-1 grid: parallel, resumable runs, selection, table")
    s.add_options = _sweep_options
    s.set_defaults(func=_cmd_sweep)

    s = sub.add_parser(
        "evaluate", help="accuracy, macro-F1, per-class F1, confusion of a checkpoint"
    )
    s.add_argument("checkpoint")
    s.add_argument("recordings", nargs="*", help="labelled recordings (.mcap)")
    s.add_argument("--dataset", help="evaluate the recordings of one split of this dataset")
    s.add_argument("--split", default="test", choices=("train", "validation", "test"))
    s.add_argument(
        "--labels", action="store_true", help="use the sidecar labels, not the ground truth"
    )
    s.add_argument("--stride", type=int, default=1, help="frames between evaluated windows")
    s.add_argument("--json", action="store_true", help="JSON output")
    s.set_defaults(func=_cmd_evaluate)

    s = sub.add_parser(
        "predict", help="per-frame behaviour probabilities of a recording (CSV the app overlays)"
    )
    s.add_argument("checkpoint")
    s.add_argument("recording")
    s.add_argument(
        "--out", help="output file (default: <recording>.<checkpoint>.predictions.csv beside it)"
    )
    s.add_argument(
        "--precision",
        default="auto",
        choices=("auto", "float32", "bfloat16"),
        help="auto (default): bfloat16 where the CPU has it natively (3-4x faster, "
        "probabilities within ~1e-2 of float32), else float32",
    )
    s.set_defaults(func=_cmd_predict)

    s = sub.add_parser(
        "policy", help="baseline policies (XBG-like behaviour cloning) and policy folders"
    )
    psub = s.add_subparsers(dest="policy_command", required=True, parser_class=_DeferredOptions)
    t = psub.add_parser(
        "train",
        help="train xbg (full observation) and xbg_rgb (2D image keypoints), "
        "a checkpoint per epoch, and roll them out on the test split",
    )
    t.add_argument("--dataset", required=True, help="dataset folder (dataset.json + recordings/)")
    t.add_argument("--out", help="data root that receives policies/ (default: the dataset folder)")
    t.add_argument(
        "--names",
        nargs="+",
        choices=("xbg", "xbg_rgb"),
        help="baselines to train (default both); xbg: full observation (3D keypoints); "
        "xbg_rgb: 2D image keypoints only",
    )
    t.add_argument(
        "--name",
        help="train one policy, policies/<NAME>/, with the options below (PolicyConfig "
        "fields) instead of the baselines; kept when trained so before",
    )
    t.add_argument("--overwrite", action="store_true", help="retrain policies that exist")
    t.add_options = _policy_train_options
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=_cmd_policy_train)
    t = psub.add_parser(
        "rollout",
        help="write a policy's rollouts on a split (rollouts/), or its autoregressive offline "
        "rollouts (rollouts_ar/: its own joints and currents fed back); existing ones kept",
    )
    t.add_argument("--data", required=True, help="data root (dataset.json, policies/)")
    t.add_argument("--policy", nargs="+", required=True, help="policies (policies/<name>/)")
    t.add_argument("--split", default="test", choices=("train", "validation", "test"))
    t.add_argument("--autoregressive", action="store_true",
                   help="rollouts_ar/: the recorded human, the policy's own joints and currents")  # fmt: skip
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=_cmd_policy_rollout)
    t = psub.add_parser("list", help="the policies of a data root, their checkpoints and rollouts")
    t.add_argument("--data", required=True)
    t.set_defaults(func=_cmd_policy_list)

    s = sub.add_parser(
        "zoo",
        help="a policy zoo (default: XBG and XBG-RGB, 3 seeds each, a Transformer and XBG on "
        "25%% of the data, 2 seeds each; 12 epochs each): trained, rolled out, scored and benched; "
        "resumable",
    )
    s.add_argument("--data", help="data root (a synthetic dataset with a NeME under neme/)")
    s.add_argument(
        "--config", help="zoo file (JSON, see neme.evaluation.zoo; default: the default zoo)"
    )
    s.add_argument("--workers", type=int, default=1,
                   help="checkpoints benched at once, one process each")  # fmt: skip
    s.add_argument("--no-bench", action="store_true", help="train, roll out and score only")
    s.add_argument("--neme-seeds", type=int, default=0,
                   help="first train this many more seeds of the NeME (neme/<name>_s1 ...): "
                   "the ensemble criterion mF1_ens")  # fmt: skip
    s.add_argument("--print-config", action="store_true",
                   help="print the zoo as JSON (a start for a zoo file) and exit")  # fmt: skip
    s.add_argument("--quiet", action="store_true", help="no progress bars")
    _engine_options(s, "policies are built and checkpoints benched")
    s.set_defaults(func=_cmd_zoo)

    s = sub.add_parser(
        "bench",
        help="deploy a policy's checkpoints in the closed-loop bench (simulated HRI world, "
        "MuJoCo payload), refereed by the paper's success protocol: a trial log",
    )
    s.add_argument(
        "--data", required=True, help="data root (a synthetic dataset: its test subjects)"
    )
    s.add_argument("--policy", required=True, help="the policy (policies/<name>/)")
    s.add_argument("--checkpoints", nargs="+", help="default: every checkpoint")
    s.add_argument("--trials", type=int, default=None,
                   help="trials per behaviour and subject (default: the protocol's 30 per "
                   "behaviour shared by the subjects: 10 each for 3, 15 for 2)")  # fmt: skip
    s.add_argument("--behaviours", default="wave,shake,pick,still",
                   help="comma-separated (also walk, pick_walk, pick_still)")  # fmt: skip
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--subjects", default="test",
                   help="who gives the cues: split names and/or subject ids, comma-separated "
                   "(default: the test split, unseen in training)")  # fmt: skip
    s.add_argument("--workers", type=int, default=1,
                   help="checkpoints benched at once, one process each")  # fmt: skip
    s.add_argument("--out", default=None,
                   help="the trial log to write or extend (default: "
                   "policies/<policy>/bench/trials.csv; one log per seed)")  # fmt: skip
    s.add_argument(
        "--no-episodes",
        action="store_true",
        help="write only the trial log, not each trial as an MCAP recording "
        "(bench/episodes/<checkpoint>/, replayed by `neme app`)",
    )
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    _engine_options(s, "checkpoints are benched")
    s.set_defaults(func=_cmd_bench)

    s = sub.add_parser(
        "score", help="NeME mA/mF1 and per-class DTW of every checkpoint of the policies"
    )
    _scoring_args(s)
    s.add_argument("--json", action="store_true", help="JSON output")
    s.set_defaults(func=_cmd_score)

    s = sub.add_parser(
        "select",
        help="checkpoint picked by each criterion, regret@1, Spearman, "
        "Kendall, Pearson, MMRV against success rate; policy ranking",
    )
    _scoring_args(s, data_required=False)
    s.add_argument(
        "--trials", nargs="+", help="trial logs (CSV); each policy's trials.csv is read too"
    )
    s.add_argument(
        "--table",
        help="a per-checkpoint CSV (checkpoint or epoch, sr, val_loss, dtw, "
        "mA, mF1) instead of scoring policies",
    )
    s.add_argument("--plot", help="with --table: write the criteria-over-checkpoints figure (HTML)")
    s.set_defaults(func=_cmd_select)

    s = sub.add_parser(
        "report",
        help="table 2 (md, csv, html), figure 1 per policy, selection, and stakeholder.html "
        "(the winning checkpoint, why, and bench replays, in one self-contained page)",
    )
    _scoring_args(s)
    s.add_argument("--out", required=True, help="folder for the report files")
    s.add_argument(
        "--trials", nargs="+", help="trial logs (CSV); each policy's trials.csv is read too"
    )
    s.add_argument(
        "--checkpoint",
        default="mF1",
        help="checkpoint shown per policy: a criterion (mF1, mA, dtw, val_loss), last, or a name",
    )
    s.add_argument(
        "--n-boot",
        type=int,
        default=1000,
        help="bootstrap replicates of the agreement study on stakeholder.html",
    )
    s.set_defaults(func=_cmd_report)

    s = sub.add_parser(
        "study",
        help="which offline criterion predicts SR: agreement with 95%% bootstrap intervals "
        "(trials and checkpoints resampled) within each policy and across the zoo",
    )
    _scoring_args(s)
    s.add_argument("--out", required=True, help="folder for the study's files")
    s.add_argument(
        "--trials", nargs="+", help="trial logs (CSV); each policy's trials.csv is read too"
    )
    s.add_argument(
        "--criteria", nargs="+", help="criteria to judge (default: every study criterion)"
    )
    s.add_argument("--n-boot", type=int, default=2000, help="bootstrap replicates")
    s.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    s.set_defaults(func=_cmd_study)
    return p


def _camera_frames_option(s) -> None:
    s.add_argument(
        "--camera-frames",
        choices=("index", "rank"),
        default="index",
        help="which video frame a logged frame number is: index = the video's k-th frame is "
        "frame k (the logger's numbering, default); rank = the video holds only the logged "
        "frames, in order",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``neme`` command; returns its exit code.

    A :class:`NemeError` (or a robot description's :class:`RobotModelError`, or an error about
    a file that names it) is the user's to fix: one line on stderr, exit code 2. Anything else
    is a bug: its traceback shows. ``--debug`` shows the traceback in both cases.
    """
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    from robot_model import RobotModelError

    try:
        return int(args.func(args) or 0)
    except (NemeError, RobotModelError, *_FILE_ERRORS) as exc:
        if args.debug:
            traceback.print_exc()
        print(f"neme {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
