"""Label saves killed mid-way: is any version that was reported saved ever lost?

Usage::

    python benchmarks/bench_label_kills.py [--kills 200] [--seed 0]

A child process saves the labels of one recording again and again (``LabelStore.save``, a
new segment each time) and, after each save returns, appends the version to a log (flushed and
fsynced). The parent SIGKILLs it at a random moment (0 to 60 ms after it started), ``--kills``
times, a new child each time. After each kill it checks that the sidecar still parses, that
every version the children logged is in the sidecar's history with its segments, and counts
the temporary files a kill left (``.<sidecar>.*.tmp``), which the next save removes.
Prints the totals; "lost" must be 0.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r"""
import os, sys
from neme.io.labels import LabelStore
from neme.recording import Segment
store = LabelStore(sys.argv[1])
log = open(sys.argv[2], "a")
while True:
    st = store.load()
    v = st.version
    segs = list(st.segments) + [Segment(10.0 * v + 1, 10.0 * v + 2, "wave", author="kill")]
    new = store.save(segs, author="kill", expected_version=v)
    log.write(f"{new.version}\n"); log.flush(); os.fsync(log.fileno())
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    from neme.io.labels import LabelStore

    rng = random.Random(args.seed)
    work = Path(tempfile.mkdtemp(prefix="neme-kills-"))
    rec = work / "s01.mcap"
    rec.write_bytes(b"a recording")
    log = work / "saved.log"
    log.touch()
    store = LabelStore(rec)
    leftovers_seen = corrupt = lost = 0
    t0 = time.perf_counter()
    for _ in range(args.kills):
        child = subprocess.Popen([sys.executable, "-c", CHILD, str(rec), str(log)])
        time.sleep(0.35 + rng.uniform(0.0, 0.06))  # past the interpreter's start, then anywhere
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
        leftovers_seen += len(store.leftovers())
        try:
            history = {s.version: s for s in store.history()}
        except Exception as e:
            corrupt += 1
            print(f"unreadable after a kill: {e}")
            continue
        logged = [int(x) for x in log.read_text().split()]
        lost += sum(1 for v in logged if v not in history or len(history[v].segments) != v)
    after = len(store.leftovers())
    store.save(store.load().segments, author="check", expected_version=store.load().version)
    print(f"{args.kills} kills in {time.perf_counter() - t0:.0f} s; versions saved and logged: "
          f"{len(log.read_text().split())}, in the sidecar: {store.load().version - 1}")  # fmt: skip
    print(f"lost: {lost}; unreadable sidecars: {corrupt}; kills that left a temporary file: "
          f"{leftovers_seen} (left at the end: {after}, after one more save: "
          f"{len(store.leftovers())})")  # fmt: skip


if __name__ == "__main__":
    main()
