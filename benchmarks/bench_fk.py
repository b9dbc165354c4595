"""Batched forward kinematics (Kinematics.keypoints) against a per-frame Pinocchio loop.

Usage::

    python benchmarks/bench_fk.py [--frames 20000] [--urdf PATH]

Both compute the 21 default keypoints (relative to root_link) of the same random configurations
within the joint limits; the baseline is pin.forwardKinematics + pin.updateFramePlacements and
reading the K frame translations, frame by frame. Prints frames/s of both, the ratio and the
largest difference.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robot_model import Kinematics, embedded_urdf, load_urdf


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20000, help="number of random configurations")
    parser.add_argument("--urdf", default=None, help="URDF to use (default: the embedded ergoCub)")
    parser.add_argument(
        "--repeat", type=int, default=3, help="best of N runs for the batched version"
    )
    args = parser.parse_args()

    robot = load_urdf(args.urdf or embedded_urdf(), visuals=False)
    kin = Kinematics(robot)
    model = kin.model
    idx = [model.joints[model.getJointId(n)].idx_q for n in kin.joint_names]
    rng = np.random.default_rng(0)
    q = rng.uniform(
        model.lowerPositionLimit[idx], model.upperPositionLimit[idx], (args.frames, len(idx))
    )

    kin.keypoints(q[:100])  # warm up
    batched_s = np.inf
    for _ in range(args.repeat):
        start = time.perf_counter()
        batched = kin.keypoints(q)
        batched_s = min(batched_s, time.perf_counter() - start)

    start = time.perf_counter()
    looped = kin.reference_keypoints(q)
    loop_s = time.perf_counter() - start

    error = float(np.abs(batched - looped).max())
    print(
        f"model: {robot.name} ({robot.urdf.name}), {args.frames} frames, {len(kin.keypoint_frames)} keypoints"
    )
    print(f"pinocchio per-frame loop: {args.frames / loop_s:12,.0f} frames/s  ({loop_s:.3f} s)")
    print(
        f"batched numpy keypoints : {args.frames / batched_s:12,.0f} frames/s  ({batched_s:.3f} s)"
    )
    print(f"ratio batched / loop    : {loop_s / batched_s:12.1f} x")
    print(f"max |difference|        : {error:.3e} m")


if __name__ == "__main__":
    main()
