"""Benchmark: importing a 30-minute robot-logger .mat vs reading the same datasets whole with h5py.

Run:
    .venv/bin/python benchmarks/bench_robometry.py                     # 30 min at 100 Hz
    .venv/bin/python benchmarks/bench_robometry.py --minutes 5 --compression gzip
    .venv/bin/python benchmarks/bench_robometry.py --file robot_logger_device_....mat

Writes (or takes) a log in the logger's layout (``tests/robometry_writer.py``: joints, joint
velocities and motor currents of 35 joints at 100 Hz, a walking command at 100 Hz, 8 FT sensors,
RGB frame times at 30 Hz), then, on the same file:
  * ``read_mat``: NeME's import to a 10 Hz Recording (streamed by blocks of rows);
  * ``import_mat``: the same plus writing the MCAP (to a temporary folder);
  * baseline: plain h5py reading every dataset the import reads, whole (``ds[()]``), nothing
    else (no names, no filtering, no resampling).
Prints the times and their ratio, and the peak memory of the import: numpy's peak (tracemalloc,
in this process) and the peak resident size of a fresh process that only imports, both against
the file size and the size of the datasets read.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

T0 = 1_715_000_000.0


def write_log(path: Path, minutes: float, compression: str | None, seed: int = 0) -> None:
    from robometry_writer import LogChannel, write_robot_log

    from neme.recording import JOINT_NAMES, LEG_JOINT_NAMES

    rng = np.random.default_rng(seed)
    names = [
        *JOINT_NAMES,
        *LEG_JOINT_NAMES,
        "l_thumb_add",
        "l_index_add",
        "r_thumb_add",
        "r_index_add",
        "l_hand_fingers",
        "r_hand_fingers",
    ]
    names = [names[i] for i in rng.permutation(len(names))]
    n = int(minutes * 60 * 100)
    tj = T0 + np.arange(n) / 100.0 + rng.uniform(-3e-4, 3e-4, n)
    ph = rng.uniform(0, 2 * np.pi, len(names))
    q = 0.4 * np.sin(0.5 * (tj - T0)[:, None] + ph)
    cur = 0.8 * np.sin(2 * np.pi * 0.4 * (tj - T0)[:, None] + ph) + 0.2 * rng.normal(size=q.shape)
    walk = np.repeat(rng.normal(size=(n // 300 + 1, 3)), 300, axis=0)[:n]
    nc = int(minutes * 60 * 30)
    tc = T0 + 0.011 + np.arange(nc) / 30.0 + rng.uniform(-2e-3, 2e-3, nc)
    chans = [
        LogChannel("joints_state::positions", tj, q, names),
        LogChannel("joints_state::velocities", tj, np.gradient(q, axis=0) * 100.0, names),
        LogChannel("motors_state::currents", tj, cur, names),
        LogChannel("walking::command", tj, walk, ("vx", "vy", "wz")),
        LogChannel("camera::realsense::rgb", tc, np.arange(nc), ("frame_index",), mclass="uint32"),
    ]
    for s in (
        "l_arm_ft",
        "r_arm_ft",
        "l_leg_ft",
        "r_leg_ft",
        "l_foot_front_ft",
        "l_foot_rear_ft",
        "r_foot_front_ft",
        "r_foot_rear_ft",
    ):
        chans.append(
            LogChannel(
                f"FTs::{s}",
                tj,
                rng.normal(size=(n, 6)),
                ("f_x", "f_y", "f_z", "mu_x", "mu_y", "mu_z"),
            )
        )
    write_robot_log(path, chans, description_list=names, compression=compression)


READ = (
    "joints_state/positions",
    "joints_state/velocities",
    "motors_state/currents",
    "walking/command",
    "camera/realsense/rgb",
)


def baseline(path: Path) -> tuple[float, int]:
    """Plain h5py: every dataset the import reads, whole."""
    import h5py

    t0 = time.perf_counter()
    nbytes = 0
    with h5py.File(path, "r") as f:
        root = f["robot_logger_device"]
        for ch in READ:
            for ds in ("data", "timestamps"):
                a = root[ch][ds][()]
                nbytes += a.nbytes
    return time.perf_counter() - t0, nbytes


_CHILD = """
import sys
from neme.io.robometry import import_mat, read_mat
from neme.io.mcap import write_recording

def hwm():  # this process's peak resident size in bytes (VmHWM: reset by exec, unlike ru_maxrss)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

base = hwm()
import_mat(sys.argv[1], sys.argv[2], overwrite=True)
print(base, hwm())
"""


def child_rss(path: Path, out: Path) -> tuple[int, int]:
    """(peak RSS after the imports, peak RSS after import_mat) of a fresh process, bytes."""
    r = subprocess.run(
        [sys.executable, "-c", _CHILD, str(path), str(out)],
        check=True,
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    base, peak = (int(x) for x in r.stdout.split())
    return base, peak


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--file", help="an existing robot-logger .mat to import (otherwise one is written)"
    )
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument(
        "--compression",
        choices=("none", "gzip"),
        default="none",
        help="how the written log stores its datasets (the logger's enable_compression)",
    )
    args = ap.parse_args()

    from neme.io.robometry import import_mat, read_mat

    tmp = tempfile.TemporaryDirectory()
    tdir = Path(tmp.name)
    if args.file:
        path = Path(args.file)
    else:
        path = tdir / "robot_logger_device_2024_05_02_10_31_07.mat"
        t0 = time.perf_counter()
        write_log(path, args.minutes, None if args.compression == "none" else args.compression)
        tw = time.perf_counter() - t0
        print(
            f"fixture writer: {args.minutes:g} min log ({int(args.minutes * 6000):,} joint samples, "
            f"{int(args.minutes * 1800):,} camera frames, {args.compression}) "
            f"{path.stat().st_size / 1e6:.0f} MB in {tw:.2f} s"
        )
    size = path.stat().st_size

    baseline(path)  # warm the page cache for both
    t_base, nbytes = baseline(path)

    t0 = time.perf_counter()
    rec = read_mat(path)
    t_read = time.perf_counter() - t0

    out = tdir / "out"
    t0 = time.perf_counter()
    mcap = import_mat(path, out, overwrite=True)
    t_import = time.perf_counter() - t0

    tracemalloc.start()
    read_mat(path)
    _, peak_np = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss_base, rss_peak = child_rss(path, tdir / "out2")

    print(
        f"file: {size / 1e6:.0f} MB; datasets the import reads: {nbytes / 1e6:.0f} MB; "
        f"-> {len(rec):,} frames at {rec.rate_hz:g} Hz ({rec.meta.extra['import']['time_base']} "
        f"time base), MCAP {mcap.stat().st_size / 1e6:.1f} MB"
    )
    print(f"  baseline h5py ds[()] of those datasets : {t_base:7.3f} s")
    print(
        f"  neme read_mat                          : {t_read:7.3f} s   ratio read_mat / baseline "
        f"= {t_read / t_base:5.2f}x"
    )
    print(
        f"  neme import_mat (read + MCAP write)    : {t_import:7.3f} s   ratio import_mat / baseline "
        f"= {t_import / t_base:5.2f}x"
    )
    print(
        f"  peak numpy memory of read_mat (tracemalloc): {peak_np / 1e6:6.1f} MB "
        f"= {peak_np / size:.2f} x file, {peak_np / nbytes:.2f} x datasets read"
    )
    print(
        f"  peak RSS of a fresh import_mat process : {rss_peak / 1e6:6.1f} MB "
        f"(+{(rss_peak - rss_base) / 1e6:.1f} MB over the imports alone) "
        f"= {(rss_peak - rss_base) / size:.2f} x file"
    )
    print(
        f"  this process's max RSS (writer included): "
        f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB"
    )
    tmp.cleanup()


if __name__ == "__main__":
    main()
