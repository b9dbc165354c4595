"""The closed-loop bench's speed: trials stepped together against the same trials one at a time,
and the demo's whole protocol.

Usage::

    python benchmarks/bench_bench.py [--subjects 3] [--trials 3] [--policy replay|rest]
    python benchmarks/bench_bench.py --data data/demo [--workers 2]

Without ``--data``: both runs take the same trials (every behaviour of the protocol with each
subject, ``--trials`` times) and the same reference policy; the baseline steps one world per
trial, the bench one world for all of them (numpy over trials, one MuJoCo model). Prints
simulated seconds per wall second and trials per second of both, their ratio, and whether both
gave the same verdicts.

With ``--data`` (a built demo data root, ``neme demo --no-bench``): benches every checkpoint of
the demo's two policies with the demo's protocol (30 trials of each of wave, shake, pick and
still per checkpoint, shared by the test subjects) into a temporary folder, episodes written
as by ``neme bench``, and reports the whole set's wall time against the target (10 minutes on 2
cores), simulated seconds per wall second and trials per second; the baseline, in the same run,
is one checkpoint's trials stepped one world per trial.

Both print the CPU's SIMD features (the timings depend on them).
"""

from __future__ import annotations

import argparse
import platform
import tempfile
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


def _simulated_s(episodes) -> float:
    return sum(float(e.t[-1] - e.t[0]) + 1.0 / e.rate_hz for e in episodes)


def _line(name: str, wall: float, sim: float, trials: int) -> str:
    return (f"{name:<28} {wall:7.1f} s  {sim / wall:7.1f} simulated s/s  "
            f"{trials / wall:6.2f} trials/s")  # fmt: skip


def reference(args) -> None:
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
    sim = _simulated_s(together)
    same = [v.success for v in judge_all(together)] == [v.success for v in judge_all(alone)]
    print(_line("one world per trial", t_single, sim, len(trials)))
    print(_line("trials together", t_batch, sim, len(trials)))
    print(f"ratio (together / one per trial): {t_single / t_batch:.2f}x; same verdicts: {same}")


def demo_protocol(args) -> None:
    import pandas as pd

    from neme.bench.deploy import BenchPlan, bench_policy
    from neme.bench.policy import XBGAdapter
    from neme.bench.world import BenchConfig, BenchWorld, dataset_subjects, make_trials
    from neme.evaluation.policies.modeling import CHECKPOINTS_DIR
    from neme.workspace import Workspace

    ws = Workspace(args.data)
    subjects = dataset_subjects(args.data, "test")
    plan = BenchPlan()
    plan = BenchPlan(trials=plan.trials_per_subject(len(subjects)))
    policies = [p for p in ws.policies() if p.checkpoint_names]
    n_ck = sum(len(p.checkpoint_names) for p in policies)
    per_ck = len(subjects) * len(plan.behaviours) * plan.trials
    print(f"{', '.join(p.name for p in policies)}: {n_ck} checkpoints x {per_ck} trials "
          f"({len(subjects)} test subjects x {len(plan.behaviours)} behaviours x {plan.trials}), "
          f"{args.workers} worker(s); CPU: {cpu_features()}")  # fmt: skip

    # baseline: one checkpoint's trials, one world per trial
    pol = policies[0]
    ck = pol.checkpoint_names[-1]
    trials = make_trials(subjects, plan.behaviours, plan.trials, plan.seed)
    adapter = XBGAdapter.from_checkpoint(pol.root / CHECKPOINTS_DIR / ck)
    t0 = time.perf_counter()
    alone = [BenchWorld([t], BenchConfig()).run(adapter)[0] for t in trials]
    t_single = time.perf_counter() - t0
    sim_ck = _simulated_s(alone)
    print(_line(f"one world per trial ({pol.name} {ck})", t_single, sim_ck, len(trials)))

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        logs = [
            bench_policy(
                ws,
                p.name,
                plan=plan,
                out=Path(tmp) / p.name / "bench" / "trials.csv",
                progress=True,
                workers=args.workers,
            )  # fmt: skip
            for p in policies
        ]
        wall = time.perf_counter() - t0
        size = sum(f.stat().st_size for f in Path(tmp).rglob("*.mcap"))
        n = sum(len(pd.read_csv(p)) for p in logs)
    sim = sim_ck * n / len(trials)  # every checkpoint runs the same trials
    print(_line("the whole set, batched", wall, sim, n))
    print(f"ratio (batched / one world per trial, per trial): "
          f"{(t_single / len(trials)) / (wall / n):.2f}x")  # fmt: skip
    print(f"whole set: {wall / 60:.1f} min for {n} trials (target: under 10 min on 2 cores); "
          f"episodes {size / 1e6:.0f} MB")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subjects", type=int, default=3)
    parser.add_argument("--trials", type=int, default=3, help="trials per behaviour and subject")
    parser.add_argument("--policy", choices=("replay", "rest"), default="replay")
    parser.add_argument("--data", help="a built demo data root: bench its whole protocol")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    demo_protocol(args) if args.data else reference(args)


if __name__ == "__main__":
    main()
