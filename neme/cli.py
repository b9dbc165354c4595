"""The ``neme`` command: thin wrappers over the library.

Example:
    $ neme synth --out data/demo --minutes 64 --subjects 8 --seed 0
    $ neme info data/demo/recordings/s01_session1.mcap
    $ neme plot data/demo/recordings/s01_session1.mcap --out s01.html
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path
from typing import Sequence

log = logging.getLogger("neme")


def _cmd_synth(args: argparse.Namespace) -> int:
    from neme.synth import SynthConfig, generate_dataset

    config = SynthConfig(difficulty=args.difficulty) if args.difficulty is not None else SynthConfig()
    t0 = time.perf_counter()
    out = generate_dataset(Path(args.out), minutes=args.minutes, subjects=args.subjects,
                           seed=args.seed, config=config, progress=not args.quiet,
                           workers=args.workers)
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


def _recording_summary(path: Path) -> str:
    from neme.io.mcap import read_recording, recording_info

    info = recording_info(path)
    rec = read_recording(path)
    joint_msgs = info["topics"].get(info.get("joint_topic") or "", {}).get("messages", 0)
    native = joint_msgs / info["duration_s"] if info.get("duration_s") else float("nan")
    lines = [f"{path.name}: id {rec.meta.id!r}, robot {rec.meta.robot}, subject {rec.meta.subject or '-'}, "
             f"source {rec.meta.source or '-'}, {info['size_bytes'] / 1e6:.1f} MB",
             f"  duration {rec.duration_s:.1f} s; recorded at {native:.3g} Hz, read at {rec.rate_hz:g} Hz "
             f"({len(rec)} frames)",
             "  channels:"]
    for name, ch in rec.channels.items():
        lines.append(f"    {name:<16} {ch.data.shape[1]:>3} columns  [{ch.unit}]")
    lines.append("  joints: " + ", ".join(rec.channels["joints"].names))
    lines.append("  topics:")
    for topic, t in info["topics"].items():
        lines.append(f"    {topic:<26} {t['schema']:<32} {t['messages']:>8} messages")
    lines.append(f"  segments ({len(rec.segments)}):")
    lines += _segments_table(rec.segments, len(rec) / rec.rate_hz)
    return "\n".join(lines)


def _dataset_summary(root: Path) -> str:
    from neme.synth import load_manifest

    manifest = load_manifest(root)
    lines = [f"dataset {root}: {len(manifest['recordings'])} recordings, "
             f"{sum(r['duration_s'] for r in manifest['recordings']) / 60:.1f} minutes, "
             f"seed {manifest['seed']}"]
    for split in ("train", "validation", "test"):
        subjects = manifest["splits"].get(split, [])
        recs = [r for r in manifest["recordings"] if r["subject"] in subjects]
        lines.append(f"  {split:<10} subjects {', '.join(subjects):<28} recordings {len(recs):>3}, "
                     f"{sum(r['duration_s'] for r in recs) / 60:6.1f} min")
    totals: dict[str, list[float]] = {}
    for r in manifest["recordings"]:
        for name, (count, secs) in r.get("behaviours", {}).items():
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
        print(_recording_summary(path))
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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="neme", description="NeME workbench: recordings, training, "
                                "meta-evaluation of humanoid policies.")
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("synth", help="generate the synthetic HRI dataset (MCAP recordings + splits)")
    s.add_argument("--out", required=True, help="output folder (recordings/ and dataset.json)")
    s.add_argument("--minutes", type=float, default=64.0, help="total minutes over all subjects")
    s.add_argument("--subjects", type=int, default=8, help="number of subjects (>= 3)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--difficulty", type=float, default=None, help="0 (easy) .. 1 (hard)")
    s.add_argument("--workers", type=int, default=2, help="parallel processes")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_synth)

    s = sub.add_parser("info", help="summarise a recording (channels, rate, joints, segments) or a dataset folder")
    s.add_argument("path")
    s.set_defaults(func=_cmd_info)

    s = sub.add_parser("plot", help="interactive HTML plot of a recording (joint groups, segment bands)")
    s.add_argument("path")
    s.add_argument("--out", help="HTML file (default: <recording>.html in the current folder)")
    s.add_argument("--labels", action="store_true", help="draw the sidecar labels instead of the ground truth")
    s.add_argument("--max-points", type=int, default=4000, help="points per trace (min/max decimation)")
    s.set_defaults(func=_cmd_plot)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s")
    from neme.io import NemeIOError
    from robot_model import RobotModelError

    try:
        return int(args.func(args) or 0)
    except (NemeIOError, RobotModelError, OSError, ValueError) as exc:
        # Library errors carry messages meant for users: show them without a traceback.
        print(f"neme {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
