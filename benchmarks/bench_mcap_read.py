"""Benchmark: reading a NeME MCAP recording vs bare ``mcap`` iteration and ``mcap_ros2`` decoding.

Run:
    .venv/bin/python benchmarks/bench_mcap_read.py                  # 30 min at 100 Hz
    .venv/bin/python benchmarks/bench_mcap_read.py --minutes 5
    .venv/bin/python benchmarks/bench_mcap_read.py --file some.mcap --ros2-limit 0

Writes (or takes) a file, then times, on the same file:
  * ``read_recording(resample=False)``: NeME's reader (numpy fast path), all topics decoded;
  * bare ``mcap``: ``make_reader(f).iter_messages()`` touching every message, no decoding;
  * ``mcap_ros2``: ``iter_decoded_messages()`` with its dynamic CDR decoder (on the first
    ``--ros2-limit`` messages by default, extrapolated, since the full run takes minutes).
Prints frames/s (joint-state messages per second) and the ratios.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np


def make_recording(minutes: float, rate_hz: float = 100.0, seed: int = 0):
    from neme.recording import LEG_JOINT_NAMES, Channel, Recording, Segment

    n = int(minutes * 60 * rate_hz)
    rng = np.random.default_rng(seed)
    t = 1.7e9 + np.arange(n) / rate_hz
    ph = rng.uniform(0, 2 * np.pi, 21)
    joints = 0.3 * np.sin(2 * np.pi * 0.2 * (t - t[0])[:, None] + ph) + 0.01 * rng.normal(
        size=(n, 21)
    )
    walking = np.repeat(rng.normal(size=(n // 500 + 1, 3)), 500, axis=0)[:n]
    currents = rng.normal(size=(n, 8))
    legs = Channel("legs", LEG_JOINT_NAMES, 0.1 * rng.normal(size=(n, 12)), "rad")
    segs, s = [], 0.0
    names = ["wave", "shake", "pick", "walk", "still"]
    while s < minutes * 60 - 10:
        segs.append(Segment(t[0] + s, t[0] + s + 8.0, names[len(segs) % len(names)]))
        s += 10.0
    return Recording.from_arrays(
        t,
        joints=joints,
        walking=walking,
        currents=currents,
        extra={"legs": legs},
        segments=segs,
        id="bench",
        subject="s00",
    )


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--file", help="an existing MCAP file to read (otherwise one is written)")
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument(
        "--ros2-limit", type=int, default=100_000, help="messages decoded by mcap_ros2 (0 = all)"
    )
    args = ap.parse_args()

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from neme.io.mcap import read_recording, recording_info, write_recording

    tmpdir = None
    if args.file:
        path = args.file
    else:
        rec = make_recording(args.minutes)
        tmpdir = tempfile.TemporaryDirectory()
        path = os.path.join(tmpdir.name, "bench.mcap")
        t0 = time.perf_counter()
        write_recording(path, rec)
        tw = time.perf_counter() - t0
        info = recording_info(path)
        print(
            f"write_recording: {len(rec)} frames ({args.minutes:g} min at 100 Hz), "
            f"{info['message_count']} messages, {info['size_bytes'] / 1e6:.1f} MB in {tw:.2f} s "
            f"({info['message_count'] / tw:,.0f} msg/s)"
        )
    info = recording_info(path)
    n_frames = info["topics"][info["joint_topic"]]["messages"]
    n_msgs = info["message_count"]

    t0 = time.perf_counter()
    out = read_recording(path, resample=False)
    t_neme = time.perf_counter() - t0
    assert len(out) == n_frames

    t0 = time.perf_counter()
    count = 0
    with open(path, "rb") as f:
        for _schema, _channel, message in make_reader(f).iter_messages():
            count += len(message.data) > 0
    t_bare = time.perf_counter() - t0
    assert count == n_msgs

    limit = args.ros2_limit or n_msgs
    t0 = time.perf_counter()
    k = 0
    with open(path, "rb") as f:
        for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            k += 1
            if k >= limit:
                break
    t_ros2 = (time.perf_counter() - t0) * n_msgs / k

    fps = lambda t: n_frames / t
    print(f"file: {n_frames} frames, {n_msgs} messages")
    print(f"  neme read_recording(resample=False): {t_neme:8.2f} s  {fps(t_neme):12,.0f} frames/s")
    print(f"  bare mcap iter_messages            : {t_bare:8.2f} s  {fps(t_bare):12,.0f} frames/s")
    print(
        f"  mcap_ros2 decoding{' (extrapolated)' if k < n_msgs else '               '}: "
        f"{t_ros2:8.2f} s  {fps(t_ros2):12,.0f} frames/s"
    )
    print(f"  ratio neme / bare mcap : {t_bare / t_neme:6.1f}x faster")
    print(f"  ratio neme / mcap_ros2 : {t_ros2 / t_neme:6.1f}x faster")
    if tmpdir is not None:
        tmpdir.cleanup()


if __name__ == "__main__":
    main()
