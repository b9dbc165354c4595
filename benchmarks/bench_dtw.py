"""Per-keypoint DTW (neme.evaluation.dtw.keypoint_dtw) against a bare dtaidistance loop, plus the FK it needs.

Usage::

    python benchmarks/bench_dtw.py [--chunks 200] [--min-frames 40] [--max-frames 120] [--band N]

Realistic chunks: joint trajectories are random walks within the joint limits (10 Hz, 40-120
frames per chunk); the teleoperated keypoints are their forward kinematics (21 keypoints x 3-D,
root_link) and the predicted ones those of a time-warped, noisy copy of the same joints, of the
same length, as a policy predicts one action per frame. Both sides compute the same numbers,
the sum of Euclidean distances along the optimal path, per keypoint and chunk:

- baseline: ``dtaidistance.dtw_ndim.distance(a, b, use_c=True, inner_dist="euclidean")`` on
  every (chunk, keypoint) pair, on series already laid out as C-contiguous (T, 3) arrays;
- neme.evaluation.dtw: ``keypoint_dtw(pred, ref)`` on each (T, 21, 3) chunk (layout included).

Prints cells/s (sum over pairs of T x T', per keypoint, divided by seconds) of both, their
ratio, the largest relative difference, and the FK time for the same frames.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from dtaidistance import dtw_ndim

from neme.evaluation.dtw import DTWConventions, implementation, keypoint_dtw
from robot_model import Kinematics, load_ergocub


def joint_chunks(
    kin: Kinematics, lengths: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Teleoperated and predicted joints (sum(lengths), 21): random walks, warped noisy copies."""
    model = kin.model
    idx = [model.joints[model.getJointId(n)].idx_q for n in kin.joint_names]
    lo, hi = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
    teleop, pred = [], []
    for T in lengths:
        start = rng.uniform(lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo))
        q = np.clip(start + rng.normal(scale=0.03, size=(T, len(idx))).cumsum(axis=0), lo, hi)
        lag = np.clip(
            np.arange(T) - rng.integers(0, 6) + np.round(2 * np.sin(np.arange(T) / 8)).astype(int),
            0,
            T - 1,
        )
        teleop.append(q)
        pred.append(np.clip(q[lag] + rng.normal(scale=0.01, size=q.shape), lo, hi))
    return np.concatenate(teleop), np.concatenate(pred)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chunks", type=int, default=200, help="number of chunks")
    parser.add_argument("--min-frames", type=int, default=40)
    parser.add_argument("--max-frames", type=int, default=120)
    parser.add_argument(
        "--band", type=int, default=None, help="Sakoe-Chiba radius in frames (default none)"
    )
    parser.add_argument("--repeat", type=int, default=3, help="best of N runs for each side")
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    kin = Kinematics(load_ergocub(visuals=False))
    lengths = rng.integers(args.min_frames, args.max_frames + 1, size=args.chunks)
    q_ref, q_pred = joint_chunks(kin, lengths, rng)
    frames = 2 * int(lengths.sum())

    kin.keypoints(q_ref[:100])  # warm up
    fk_s = np.inf
    for _ in range(args.repeat):
        start = time.perf_counter()
        kp = kin.keypoints(np.concatenate([q_pred, q_ref]))
        fk_s = min(fk_s, time.perf_counter() - start)
    bounds = np.concatenate([[0], np.cumsum(lengths)])
    kp_pred, kp_ref = kp[: bounds[-1]], kp[bounds[-1] :]
    pred = [kp_pred[a:b] for a, b in zip(bounds, bounds[1:])]
    ref = [kp_ref[a:b] for a, b in zip(bounds, bounds[1:])]
    K = kp.shape[1]
    cells = float(K * (lengths.astype(np.float64) ** 2).sum())

    conv = DTWConventions(band=args.band, unit="m", normalisation="none")
    window = conv.window or None
    pairs = [
        (np.ascontiguousarray(p[:, k]), np.ascontiguousarray(r[:, k]))
        for p, r in zip(pred, ref)
        for k in range(K)
    ]

    def baseline() -> np.ndarray:
        return np.array(
            [
                dtw_ndim.distance(a, b, window=window, use_c=True, inner_dist="euclidean")
                for a, b in pairs
            ]
        )

    def ours() -> np.ndarray:
        return np.concatenate([keypoint_dtw(p, r, conv) for p, r in zip(pred, ref)])

    timings = {}
    results = {}
    for name, fn in (("baseline", baseline), ("neme", ours)):
        fn()  # warm up
        best = np.inf
        for _ in range(args.repeat):
            start = time.perf_counter()
            results[name] = fn()
            best = min(best, time.perf_counter() - start)
        timings[name] = best

    rel = float(
        np.max(
            np.abs(results["neme"] - results["baseline"]) / np.maximum(results["baseline"], 1e-300)
        )
    )
    band = "none" if args.band is None else f"radius {args.band}"
    print(
        f"{args.chunks} chunks of {lengths.min()}-{lengths.max()} frames, {K} keypoints x 3-D, band {band}; "
        f"{implementation()}"
    )
    print(f"{len(pairs)} keypoint pairs, {cells:,.0f} cells")
    print(
        f"bare dtw_ndim.distance loop: {cells / timings['baseline']:14,.0f} cells/s  ({timings['baseline']:.3f} s)"
    )
    print(
        f"neme.evaluation.dtw.keypoint_dtw      : {cells / timings['neme']:14,.0f} cells/s  ({timings['neme']:.3f} s)"
    )
    print(f"ratio neme / baseline      : {timings['baseline'] / timings['neme']:14.2f} x")
    print(f"max relative difference    : {rel:.3e}")
    print(
        f"forward kinematics         : {frames / fk_s:14,.0f} frames/s  ({fk_s:.3f} s for {frames} frames, "
        f"{fk_s / (fk_s + timings['neme']):.0%} of FK + DTW)"
    )


if __name__ == "__main__":
    main()
