"""Benchmark: scoring every checkpoint of both baseline policies (NeME + DTW), and where the time goes.

Run: .venv/bin/python benchmarks/bench_policy_eval.py [--data data/demo] [--repeat 3] [--json]

Example output (data/demo, 2 CPU threads)::

    data/demo: xbg 12 + xbg_rgb 12 checkpoints x 2 test recordings (9,600 frames per checkpoint)
    NeME lstm_L32 (lstm h=64 L=32), 2 torch threads, dtaidistance 2.5.1 C (dtw_cc); imports 1.8 s (not timed)
    score_policies: 24 checkpoints x 2 recordings = 48 rollouts, 230,400 frames; median of 3 (9.42, 9.66, 9.54 s)
      part                   s  share  ms/ckpt  throughput
      read recordings    0.463   4.9%     19.3
      read rollouts      0.309   3.2%     12.9
      NeME               4.376  45.9%    182.3         52,656 frames/s
      FK                 0.920   9.6%     38.3        501,119 frames/s
      DTW                3.356  35.2%    139.8    212,919,099 cells/s
      other              0.113   1.2%      4.7
      total              9.536 100.0%    397.3         24,162 frames/s
    NeME baseline, the teleoperated actions of the 2 recordings (9,600 frames), median of 3:
      predict_proba               153.6 ms       62,490 frames/s
      evaluate_recordings         167.3 ms  (neme evaluate, files already read)
      meta-evaluation / ckpt      182.3 ms  = 1.09 x evaluate_recordings
    DTW baseline, the chunks of xbg epoch_12 and xbg_rgb epoch_12, median of 3:
      196 chunks of 37-545 frames, 21 keypoints x 3-D: 4116 pairs, 59,539,200 cells
      bare dtw_ndim.distance      184,776,848 cells/s  (0.322 s)
      neme.evaluation.dtw.keypoint_dtw       222,865,759 cells/s  (0.267 s)
      ratio neme / bare                  1.21 x  (cells/s)
      max relative difference       2.812e-16  (bare x 100 / reference frames)
      against class_dtw             0.000e+00  (same chunks, per keypoint)

What is timed is ``score_policies(list_policies(root), Workspace(root).read_split("test"),
root / "neme" / "lstm_L32", cache=False, progress=False)``: every checkpoint of ``xbg`` and
``xbg_rgb`` on the test recordings, NeME meta-evaluation (mA, mF1) and per-class DTW. The
total is split into reading the recordings, reading the rollouts, NeME, forward kinematics
and DTW (``PolicyScores.timing``, summed over the policies); "other" is the rest (aligning
rollouts for the DTW, fingerprints, building the rows). The median of ``--repeat`` runs is
reported; the parts come from the median run.

Two plain baselines, in the same run:

- NeME: ``Predictor.predict_proba`` on the teleoperated actions of the same recordings, and
  ``evaluate_recordings`` on them (what ``neme evaluate`` costs, without reading files),
  against the meta-evaluation time per checkpoint;
- DTW: the chunk pairs ``class_dtw`` scores for the last checkpoint of each policy (the
  forward kinematics of the rollout's and the recording's joints, one chunk per ground-truth
  segment, frames with start_s <= t < end_s), scored with ``neme.evaluation.dtw.keypoint_dtw`` and with
  a bare loop of ``dtaidistance.dtw_ndim.distance(a_k, b_k, use_c=True,
  inner_dist="euclidean")`` per keypoint per chunk (series already laid out as C-contiguous
  (T, 3) arrays). Cells are the sum of T x T' over keypoint pairs. keypoint_dtw divides the
  cost by the reference chunk's frame count and scales metres to centimetres; the bare values
  are normalised the same way before they are compared. The chunks are also checked against
  the per-keypoint values of ``class_dtw`` itself.

If the data root lacks the dataset, the two policies (12 checkpoints each, rollouts on the
test split) or the NeME checkpoint ``neme/lstm_L32``, they are built into a temporary folder
first (synthetic dataset of 64 minutes, 8 subjects, seed 0; not part of the timings).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from neme.workspace import DEFAULT_CLASSIFIER as NEME_NAME

POLICIES = ("xbg", "xbg_rgb")
CHECKPOINTS = 12


def data_complete(root: Path) -> str | None:
    """None if ``root`` holds everything the benchmark scores, else what is missing."""
    from neme.classifier.models.checkpoint import CONFIG, WEIGHTS
    from neme.io.rollouts import PolicyError, load_policy

    if not (root / "dataset.json").is_file():
        return "dataset.json"
    if not (root / "recordings").is_dir():
        return "recordings/"
    neme = root / "neme" / NEME_NAME
    if not ((neme / CONFIG).is_file() and (neme / WEIGHTS).is_file()):
        return f"neme/{NEME_NAME}"
    for name in POLICIES:
        try:
            policy = load_policy(root / "policies" / name)
        except PolicyError:
            return f"policies/{name}"
        if len(policy.checkpoints) != CHECKPOINTS or not all(
            policy.rollout_paths(ck.name) for ck in policy.checkpoints
        ):
            return f"policies/{name} with {CHECKPOINTS} checkpoints and their rollouts"
    return None


def build_data(root: Path, say) -> None:
    """The synthetic dataset, both baseline policies and the NeME checkpoint, in ``root``."""
    from neme.classifier.models import ModelConfig
    from neme.classifier.train import TrainConfig, train
    from neme.evaluation.policies import build_baselines
    from neme.synth import generate_dataset

    start = time.perf_counter()
    generate_dataset(root, minutes=64, subjects=8, seed=0, progress=False)
    say(f"  dataset                  {time.perf_counter() - start:7.1f} s")
    t = time.perf_counter()
    build_baselines(root, root, progress=False)
    say(f"  policies xbg, xbg_rgb    {time.perf_counter() - t:7.1f} s")
    t = time.perf_counter()
    config = TrainConfig(
        ModelConfig("lstm", hidden=64, layers=1, window=32),
        lr=1e-3,
        sigma=0.01,
        stride=2,
        eval_stride=4,
    )
    train(config, root, root / "neme" / NEME_NAME, progress=False)
    say(f"  NeME {NEME_NAME}            {time.perf_counter() - t:7.1f} s")
    say(f"  built in {time.perf_counter() - start:.1f} s (not part of the timings)")


def score_once(root: Path) -> dict:
    """One timed run of the whole scoring, with its parts."""
    from neme.evaluation.scoring import score_policies
    from neme.io.rollouts import list_policies
    from neme.workspace import Workspace

    start = time.perf_counter()
    policies = list_policies(root)
    recordings = Workspace(root).read_split("test")
    read_recordings = time.perf_counter() - start
    scores = score_policies(
        policies, recordings, root / "neme" / NEME_NAME, cache=False, progress=False
    )
    total = time.perf_counter() - start
    parts = {"recordings_s": read_recordings}
    for key in ("read_s", "neme_s", "fk_s", "dtw_s"):
        parts[key] = float(sum(s.timing[key] for s in scores))
    parts["other_s"] = total - sum(parts.values())
    return {
        "total_s": total,
        **parts,
        "scored": int(sum(s.timing["scored"] for s in scores)),
        "policies": {s.policy: int(s.timing["scored"]) for s in scores},
        "recordings": {s.policy: list(s.recordings) for s in scores},
    }


def median_of(fn, repeat: int):
    """(median seconds, times, last result) of ``fn()`` run ``repeat`` times."""
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times, result


def collect_chunks(policy, checkpoint: str, recordings: dict, kin) -> tuple[list, int]:
    """The (predicted, teleoperated) keypoint chunks class_dtw scores for one checkpoint, and
    the frames its forward kinematics covers (both trajectories)."""
    from neme.evaluation.dtw import MIN_CHUNK_FRAMES

    chunks, fk_frames = [], 0
    for rid in sorted(policy.rollout_paths(checkpoint)):
        rec = recordings[rid]
        q_pred = policy.load_rollout(checkpoint, rid).to_recording(rec).joints
        kp_pred, kp_ref = kin.keypoints(q_pred), kin.keypoints(rec.joints)
        mask = np.zeros(len(rec), dtype=bool)
        for seg in rec.segments:
            lo, hi = (
                int(x)
                for x in np.searchsorted(rec.timestamps, [seg.start_s, seg.end_s], side="left")
            )
            if hi - lo < MIN_CHUNK_FRAMES:
                continue
            chunks.append((kp_pred[lo:hi], kp_ref[lo:hi]))
            mask[lo:hi] = True
        fk_frames += 2 * int(mask.sum())
    return chunks, fk_frames


def class_dtw_values(policy, checkpoint: str, recordings: dict, kin) -> np.ndarray:
    """class_dtw's own per-keypoint values for the checkpoint's chunks, in the same order."""
    from neme.evaluation.dtw import class_dtw

    out = []
    for rid in sorted(policy.rollout_paths(checkpoint)):
        rec = recordings[rid]
        result = class_dtw(policy.load_rollout(checkpoint, rid).to_recording(rec).joints, rec, kin)
        out += [np.array(c.per_keypoint) for c in result.chunks]
    return np.concatenate(out)


def dtw_baseline(root: Path, repeat: int) -> dict:
    """keypoint_dtw against a bare dtaidistance loop on the chunks of one checkpoint per policy."""
    from dtaidistance import dtw_ndim

    from neme.evaluation.dtw import DTWConventions, implementation, keypoint_dtw
    from neme.io.rollouts import load_policy
    from neme.workspace import Workspace
    from robot_model import Kinematics, load_ergocub

    kin = Kinematics(load_ergocub(visuals=False))
    recordings = {r.meta.id: r for r in Workspace(root).read_split("test")}
    conv = DTWConventions()
    chunks, used, per_policy = [], [], {}
    reference = []
    for name in POLICIES:
        policy = load_policy(root / "policies" / name)
        checkpoint = policy.checkpoints[-1].name
        mine, fk_frames = collect_chunks(policy, checkpoint, recordings, kin)
        per_policy[name] = {
            "checkpoint": checkpoint,
            "chunks": len(mine),
            "fk_frames": fk_frames,
            "cells": float(sum(len(p) * len(r) * p.shape[1] for p, r in mine)),
        }
        chunks += mine
        used.append(f"{name} {checkpoint}")
        reference.append(class_dtw_values(policy, checkpoint, recordings, kin))
    K = chunks[0][0].shape[1]
    cells = float(K * sum(len(p) * len(r) for p, r in chunks))
    pairs = [
        (np.ascontiguousarray(p[:, k]), np.ascontiguousarray(r[:, k]))
        for p, r in chunks
        for k in range(K)
    ]
    ref_frames = np.repeat([len(r) for _, r in chunks], K).astype(np.float64)

    def bare() -> np.ndarray:
        return np.array(
            [dtw_ndim.distance(a, b, use_c=True, inner_dist="euclidean") for a, b in pairs]
        )

    def ours() -> np.ndarray:
        return np.concatenate([keypoint_dtw(p, r, conv) for p, r in chunks])

    bare(), ours()  # warm up
    t_bare, _, raw = median_of(bare, repeat)
    t_neme, _, values = median_of(ours, repeat)
    expected = raw * conv.scale / ref_frames  # the bare cost [m], normalised as keypoint_dtw does
    rel = float(np.max(np.abs(values - expected) / np.maximum(np.abs(expected), 1e-300)))
    class_values = np.concatenate(reference)
    same = class_values.shape == values.shape
    rel_class = (
        float(np.max(np.abs(values - class_values) / np.maximum(np.abs(class_values), 1e-300)))
        if same
        else float("inf")
    )
    lengths = [len(r) for _, r in chunks]
    return {
        "checkpoints": used,
        "chunks": len(chunks),
        "keypoints": K,
        "pairs": len(pairs),
        "frames_min": int(min(lengths)),
        "frames_max": int(max(lengths)),
        "cells": cells,
        "bare_s": t_bare,
        "neme_s": t_neme,
        "bare_cells_per_s": cells / t_bare,
        "neme_cells_per_s": cells / t_neme,
        "speed_ratio_neme_over_bare": t_bare / t_neme,
        "max_rel_diff": rel,
        "max_rel_diff_class_dtw": rel_class,
        "per_policy": per_policy,
        "scale": conv.scale,
        "implementation": implementation(),
    }


def neme_baseline(root: Path, repeat: int) -> dict:
    """predict_proba and evaluate_recordings on the teleoperated actions of the test recordings."""
    from neme.classifier.evaluate import evaluate_recordings
    from neme.classifier.predict import Predictor
    from neme.workspace import Workspace

    predictor = Predictor.from_checkpoint(root / "neme" / NEME_NAME)
    recordings = Workspace(root).read_split("test")
    features = [r.features(list(predictor.features)) for r in recordings]
    predictor.predict_proba(features[0][: predictor.batch_size])  # warm up
    t_proba, _, _ = median_of(lambda: [predictor.predict_proba(x) for x in features], repeat)
    t_eval, _, _ = median_of(lambda: evaluate_recordings(predictor, recordings), repeat)
    frames = int(sum(len(r) for r in recordings))
    return {
        "recordings": len(recordings),
        "frames": frames,
        "predict_proba_s": t_proba,
        "evaluate_s": t_eval,
        "predict_frames_per_s": frames / t_proba,
        "architecture": predictor.config.architecture,
        "hidden": predictor.config.hidden,
        "window": predictor.window,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--data", default="data/demo", help="data root (dataset, policies/, neme/lstm_L32)"
    )
    p.add_argument(
        "--repeat", type=int, default=3, help="runs of each timing; the median is reported"
    )
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    p.add_argument("--json", action="store_true", help="print one JSON dict instead of the table")
    args = p.parse_args()

    start = time.perf_counter()
    import torch

    import neme.evaluation.dtw
    import neme.evaluation.scoring
    import neme.io.mcap
    import neme.workspace  # noqa: F401  (reads dataset.json)
    import robot_model  # noqa: F401

    imports_s = time.perf_counter() - start

    if args.threads:
        torch.set_num_threads(args.threads)
    say = (lambda s: print(s, file=sys.stderr)) if args.json else print
    root = Path(args.data)
    missing = data_complete(root)
    tmp = None
    if missing is not None:
        tmp = tempfile.TemporaryDirectory(prefix="neme-bench-")
        say(f"{root} lacks {missing}: building the demo data into a temporary folder")
        root = Path(tmp.name)
        build_data(root, say)

    try:
        runs = [score_once(root) for _ in range(args.repeat)]
        order = sorted(range(len(runs)), key=lambda i: runs[i]["total_s"])
        run = runs[order[len(order) // 2]]
        dtw = dtw_baseline(root, args.repeat)
        nb = neme_baseline(root, args.repeat)
    finally:
        if tmp is not None:
            tmp.cleanup()

    n_ck = run["scored"]
    n_rec = {name: len(ids) for name, ids in run["recordings"].items()}
    rollouts = sum(run["policies"][name] * n_rec[name] for name in run["policies"])
    frames_ck = {name: dtw["per_policy"][name]["fk_frames"] for name in POLICIES}
    rec_frames = nb["frames"]  # every checkpoint has rollouts for all test recordings
    frames = n_ck * rec_frames
    pipe_cells = sum(run["policies"][n] * dtw["per_policy"][n]["cells"] for n in POLICIES)
    pipe_fk = sum(run["policies"][n] * frames_ck[n] for n in POLICIES)
    total = run["total_s"]
    result = {
        "data": str(args.data) if tmp is None else "built (temporary)",
        "torch_threads": torch.get_num_threads(),
        "imports_s": imports_s,
        "repeat": args.repeat,
        "total_s": total,
        "total_s_runs": [r["total_s"] for r in runs],
        "parts_s": {
            k: run[k] for k in ("recordings_s", "read_s", "neme_s", "fk_s", "dtw_s", "other_s")
        },
        "checkpoints": n_ck,
        "rollouts": rollouts,
        "frames": frames,
        "frames_per_s": frames / total,
        "per_checkpoint_s": total / n_ck,
        "neme_frames_per_s": frames / run["neme_s"],
        "fk_frames": pipe_fk,
        "fk_frames_per_s": pipe_fk / run["fk_s"],
        "dtw_cells": pipe_cells,
        "dtw_cells_per_s": pipe_cells / run["dtw_s"],
        "neme_baseline": {
            **nb,
            "meta_evaluation_per_checkpoint_s": run["neme_s"] / n_ck,
            "ratio_meta_over_evaluate": run["neme_s"] / n_ck / nb["evaluate_s"],
        },
        "dtw_baseline": dtw,
    }
    if args.json:
        print(json.dumps(result, indent=1))
        return

    pols = " + ".join(f"{n} {c}" for n, c in run["policies"].items())
    print(
        f"{result['data']}: {pols} checkpoints x {nb['recordings']} test recordings "
        f"({rec_frames:,} frames per checkpoint)"
    )
    print(
        f"NeME {NEME_NAME} ({nb['architecture']} h={nb['hidden']} L={nb['window']}), "
        f"{torch.get_num_threads()} torch threads, {dtw['implementation']}; imports {imports_s:.1f} s "
        "(not timed)"
    )
    print(
        f"score_policies: {n_ck} checkpoints x {nb['recordings']} recordings = {rollouts} rollouts, "
        f"{frames:,} frames; median of {args.repeat} "
        f"({', '.join(f'{r:.2f}' for r in result['total_s_runs'])} s)"
    )
    rows = [
        ("read recordings", run["recordings_s"], ""),
        ("read rollouts", run["read_s"], ""),
        ("NeME", run["neme_s"], f"{frames / run['neme_s']:>13,.0f} frames/s"),
        ("FK", run["fk_s"], f"{pipe_fk / run['fk_s']:>13,.0f} frames/s"),
        ("DTW", run["dtw_s"], f"{pipe_cells / run['dtw_s']:>13,.0f} cells/s"),
        ("other", run["other_s"], ""),
        ("total", total, f"{frames / total:>13,.0f} frames/s"),
    ]
    print(f"  {'part':<16} {'s':>7} {'share':>6} {'ms/ckpt':>8}  throughput")
    for name, sec, rate in rows:
        print(
            f"  {name:<16} {sec:7.3f} {sec / total:6.1%} {1e3 * sec / n_ck:8.1f}  {rate}".rstrip()
        )
    per_meta = result["neme_baseline"]["meta_evaluation_per_checkpoint_s"]
    print(
        f"NeME baseline, the teleoperated actions of the {nb['recordings']} recordings "
        f"({nb['frames']:,} frames), median of {args.repeat}:"
    )
    print(
        f"  predict_proba            {1e3 * nb['predict_proba_s']:8.1f} ms  "
        f"{nb['predict_frames_per_s']:>11,.0f} frames/s"
    )
    print(
        f"  evaluate_recordings      {1e3 * nb['evaluate_s']:8.1f} ms  (neme evaluate, files already read)"
    )
    print(
        f"  meta-evaluation / ckpt   {1e3 * per_meta:8.1f} ms  "
        f"= {result['neme_baseline']['ratio_meta_over_evaluate']:.2f} x evaluate_recordings"
    )
    print(
        f"DTW baseline, the chunks of {' and '.join(dtw['checkpoints'])}, median of {args.repeat}:"
    )
    print(
        f"  {dtw['chunks']} chunks of {dtw['frames_min']}-{dtw['frames_max']} frames, {dtw['keypoints']} "
        f"keypoints x 3-D: {dtw['pairs']} pairs, {dtw['cells']:,.0f} cells"
    )
    print(
        f"  bare dtw_ndim.distance   {dtw['bare_cells_per_s']:>14,.0f} cells/s  ({dtw['bare_s']:.3f} s)"
    )
    print(
        f"  neme.evaluation.dtw.keypoint_dtw    {dtw['neme_cells_per_s']:>14,.0f} cells/s  ({dtw['neme_s']:.3f} s)"
    )
    print(f"  ratio neme / bare        {dtw['speed_ratio_neme_over_bare']:14.2f} x  (cells/s)")
    print(
        f"  max relative difference  {dtw['max_rel_diff']:14.3e}  (bare x {dtw['scale']:g} / reference frames)"
    )
    print(
        f"  against class_dtw        {dtw['max_rel_diff_class_dtw']:14.3e}  (same chunks, per keypoint)"
    )


if __name__ == "__main__":
    main()
