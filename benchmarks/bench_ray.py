"""The sweep on Ray against the local process pool: per-run overhead, and a whole grid.

Usage::

    python benchmarks/bench_ray.py [--runs 24] [--workers 2]
    python benchmarks/bench_ray.py --data data/demo --grid reduced [--arch lstm ...] [--keep DIR]

Without ``--data``: a grid of ``--runs`` very short runs (an LSTM of width 8, one epoch, on a
3-subject, 3-minute synthetic dataset made here) through both engines with ``--workers``
CPUs each: the local pool (``spawn`` processes), and Ray Tune on a private single-node cluster
(:mod:`neme.cluster`). The cluster's start and stop are timed apart from the grid. Prints each
engine's wall time, the runs' own training time, and the overhead per run (wall x workers /
runs - mean training time), and the ratio of the two.

With ``--data``: the sweep ``--grid`` (default reduced: 45 runs on the demo dataset) on both
engines, one after the other in this run, into two temporary folders; prints each engine's wall
time and CPU seconds, the ratio, and whether both gave the same table 1 (same seeds: same
metrics). The data are prepared once, before either engine starts.

Both print the CPU's SIMD features (the timings depend on them).
"""

from __future__ import annotations

import argparse
import csv
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from bench_bench import cpu_features


def _engine(name, data, out: Path, config, workers: int) -> dict:
    from neme.classifier.sweep import run_sweep
    from neme.cluster import RayOptions, ray_session

    t0 = time.perf_counter()
    if name == "local":
        result = run_sweep(data, out, config, progress=False)
        start = stop = 0.0
    else:
        with ray_session(out, RayOptions(cpus=workers)):
            start = time.perf_counter() - t0
            t1 = time.perf_counter()
            result = run_sweep(data, out, config, progress=False, engine="ray")
            grid = time.perf_counter() - t1
            t2 = time.perf_counter()
        stop = time.perf_counter() - t2
        return dict(result=result, grid=grid, start=start, stop=stop, out=out)
    return dict(result=result, grid=time.perf_counter() - t0, start=start, stop=stop, out=out)


def _rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return [{k: v for k, v in r.items() if k not in ("seconds", "cpu_seconds")}
                for r in csv.DictReader(f)]  # fmt: skip


def _report(runs: dict[str, dict], workers: int) -> None:
    print(f"{'engine':<8} {'runs':>5} {'grid wall':>10} {'train/run':>10} {'CPU s':>8} "
          f"{'overhead/run':>13} {'start':>7} {'stop':>6}")  # fmt: skip
    for name, r in runs.items():
        rows = r["result"].rows
        train = sum(float(x["seconds"]) for x in rows) / len(rows)
        cpu = sum(float(x["cpu_seconds"]) for x in rows)
        over = r["grid"] * workers / len(rows) - train
        print(f"{name:<8} {len(rows):>5} {r['grid']:>9.1f}s {train:>9.2f}s {cpu:>8.0f} "
              f"{over:>12.2f}s {r['start']:>6.1f}s {r['stop']:>5.1f}s")  # fmt: skip
    local, ray = runs["local"], runs["ray"]
    same = _rows(local["out"] / "runs.csv") == _rows(ray["out"] / "runs.csv")
    print(f"ratio (ray / local grid wall time): {ray['grid'] / local['grid']:.2f}x; "
          f"with Ray's start and stop: {(ray['grid'] + ray['start'] + ray['stop']) / local['grid']:.2f}x; "
          f"same runs.csv metrics: {same}")  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=24, help="short runs in the overhead grid")
    p.add_argument("--workers", type=int, default=2, help="CPUs of each engine")
    p.add_argument("--data", help="a data root: time the sweep --grid on it")
    p.add_argument("--grid", default="reduced")
    p.add_argument("--arch", nargs="+", default=None, help="a subset of architectures")
    p.add_argument("--keep", help="keep the sweeps in this folder (default: a temporary one)")
    args = p.parse_args()

    import ray

    from neme.classifier.datasets import load_dataset
    from neme.classifier.sweep import Grid, SweepConfig

    print(f"CPU: {cpu_features()}; {args.workers} CPUs per engine; Ray {ray.__version__}")
    base = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-ray-"))
    try:
        if args.data:
            data = load_dataset(args.data)
            config = SweepConfig(grid=args.grid, workers=args.workers, architectures=args.arch)
            print(f"grid {args.grid} on {args.data} ({config.resolved_grid().size()} runs "
                  "when every architecture and window is swept)")  # fmt: skip
        else:
            from neme.synth import generate_dataset

            generate_dataset(base / "data", minutes=3, subjects=3, seed=11, progress=False)
            data = load_dataset(base / "data")
            sigmas = tuple(round(0.001 * k, 3) for k in range(args.runs))
            grid = Grid("short", architectures=("lstm",), layers=(1,), hidden=(8,), lr=(1e-3,),
                        sigma=sigmas, windows=(8,), epochs=1, patience=1, stride=16)  # fmt: skip
            config = SweepConfig(grid=grid, seeds=(0,), workers=args.workers)
            print(f"{args.runs} short runs (LSTM h 8, 1 epoch, L 8, one per sigma) on a "
                  "3-subject, 3-minute synthetic dataset")  # fmt: skip
        runs = {}
        for name in ("local", "ray"):
            out = base / name
            shutil.rmtree(out, ignore_errors=True)
            runs[name] = _engine(name, data, out, config, args.workers)
            print(f"  {name}: {len(runs[name]['result'].rows)} runs in "
                  f"{runs[name]['grid']:.1f} s", flush=True)  # fmt: skip
        _report(runs, args.workers)
        if args.data:
            same = runs["local"]["result"].table_markdown == runs["ray"]["result"].table_markdown
            print(f"same table 1: {same}")
    finally:
        if not args.keep:
            shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
