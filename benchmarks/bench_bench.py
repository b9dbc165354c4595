"""The closed-loop bench's speed: trials stepped together against the same trials one at a time.

Usage::

    python benchmarks/bench_bench.py [--subjects 3] [--trials 3] [--policy replay|rest]

Both run the same trials (every behaviour of the protocol with each subject, ``--trials``
times) with the same policy; the baseline steps one world per trial, the bench one world for
all of them (numpy over trials, one MuJoCo model). Prints simulated seconds per wall second and
trials per second of both, their ratio, that both gave the same verdicts, the CPU's SIMD
features, and what the paper's protocol for the demo's two policies x 12 checkpoints would
take at the measured rate (the target: under 10 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path


def cpu_features() -> str:
    """The SIMD features this CPU reports (the timings depend on them)."""
    try:
        flags = next(
            line.split(":", 1)[1].split()
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("flags")
        )
    except (OSError, StopIteration):
        return platform.processor() or "unknown"
    wanted = ("avx2", "avx512f", "avx512_bf16", "amx_bf16", "amx_tile")
    return ", ".join(f for f in wanted if f in flags) or "none of avx2/avx512/amx"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subjects", type=int, default=3)
    parser.add_argument("--trials", type=int, default=3, help="trials per behaviour and subject")
    parser.add_argument("--policy", choices=("replay", "rest"), default="replay")
    args = parser.parse_args()

    from neme.bench import BenchWorld, ReplayPolicy, RestPolicy, judge_all, make_trials
    from neme.synth import draw_subjects

    behaviours = ("wave", "shake", "pick", "still")
    subjects = draw_subjects(8, seed=0)[-args.subjects :]
    trials = make_trials(subjects, behaviours, args.trials, seed=0)
    make = ReplayPolicy if args.policy == "replay" else RestPolicy
    print(f"{len(trials)} trials ({args.subjects} subjects x {len(behaviours)} behaviours x "
          f"{args.trials}), policy {args.policy}; CPU: {cpu_features()}")  # fmt: skip

    t0 = time.perf_counter()
    together = BenchWorld(trials).run(make())
    t_batch = time.perf_counter() - t0
    t0 = time.perf_counter()
    alone = [BenchWorld([t]).run(make())[0] for t in trials]
    t_single = time.perf_counter() - t0

    sim = sum(float(e.t[-1] - e.t[0]) + 1.0 / e.rate_hz for e in together)
    same = [v.success for v in judge_all(together)] == [v.success for v in judge_all(alone)]
    for name, wall in (("one world per trial", t_single), ("trials together", t_batch)):
        print(f"{name:<20} {wall:7.1f} s  {sim / wall:7.1f} simulated s/s  "
              f"{len(trials) / wall:6.2f} trials/s")  # fmt: skip
    print(f"ratio (together / one per trial): {t_single / t_batch:.2f}x; same verdicts: {same}")
    protocol = 2 * 12 * 2 * len(behaviours) * 10  # 2 policies x 12 checkpoints x 2 test
    print(f"the demo's protocol ({protocol} trials: 2 policies x 12 checkpoints x 2 test "
          f"subjects x 4 behaviours x 10) at this rate: "
          f"{protocol / (len(trials) / t_batch) / 60:.1f} min")  # fmt: skip


if __name__ == "__main__":
    main()
