"""Damaged MCAP recordings read back: how many are refused clearly, crash, or read as if good.

Usage::

    python benchmarks/fuzz_readers.py [--per-kind 10] [--seed 0]

For each chunk compression (zstd, lz4, none), a synthetic recording is written by NeME, then
``--per-kind`` copies per mutation kind (a flipped bit or byte, a truncation, a run of zeros or
random bytes, a deleted or inserted run; ``tests/fuzzing.py``) are read with
``read_recording(resample=False)``. Each outcome is one of: *clear* (a NeME error naming the
file, on one line), *unclear* (a NeME error that does not name it), *traceback* (any other
exception), *wrong data* (read as if good, with changed values) or *same data* (read, equal to
the original). Prints the counts per compression and mutation kind, and a few messages.

Example output::

    compression  files  clear  unclear  traceback  wrong data  same data
    zstd            70     70        0          0           0          0
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from fuzzing import KINDS, mutate, outcome, same_recording

OUTCOMES = ("clear", "unclear", "traceback", "wrong data", "same data")


def _zero_data_crc(path: Path) -> None:
    """Set the Data End record's CRC to 0 ("not computed") in place."""
    import struct

    b = bytearray(path.read_bytes())
    summary_start = struct.unpack_from("<Q", b, len(b) - 8 - 29 + 9)[0]
    end = (summary_start or len(b) - 8 - 29) - 13
    assert b[end] == 0x0F
    b[end + 9 : end + 13] = bytes(4)
    path.write_bytes(bytes(b))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-kind", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--no-data-crc",
        action="store_true",
        help="zero the files' data-section CRC first, as writers that compute none leave it "
        "(the chunk and summary CRCs remain)",
    )
    args = parser.parse_args()

    from neme.io.mcap import read_recording, write_recording
    from neme.synth import generate_dataset

    work = Path(tempfile.mkdtemp(prefix="neme-fuzz-"))
    generate_dataset(work / "data", minutes=1, subjects=3, seed=args.seed, progress=False,
                     workers=1)  # fmt: skip
    source = sorted((work / "data" / "recordings").glob("*.mcap"))[0]
    rec = read_recording(source, resample=False)
    rng = np.random.default_rng(args.seed)
    rows, examples = [], {}
    for comp in ("zstd", "lz4", "none"):
        clean = write_recording(work / f"clean_{comp}.mcap", rec, compression=comp)
        if args.no_data_crc:
            _zero_data_crc(clean)
        original = read_recording(clean, resample=False)
        data = clean.read_bytes()
        counts: Counter = Counter()
        by_kind: dict[str, Counter] = {k: Counter() for k in KINDS}
        for kind in KINDS:
            for k in range(args.per_kind):
                path = work / f"{comp}_{kind}_{k:03d}.mcap"
                path.write_bytes(mutate(data, rng, kind))
                cls, text = outcome(path, lambda p: read_recording(p, resample=False),
                                    lambda r, o=original: same_recording(r, o))  # fmt: skip
                counts[cls] += 1
                by_kind[kind][cls] += 1
                examples.setdefault(cls, text)
                path.unlink()
        rows.append((comp, len(data), counts, by_kind))
    print(f"source: {rec.meta.id}, {len(rec)} frames; file sizes: "
          + ", ".join(f"{c} {n / 1e3:.0f} kB" for c, n, _, _ in rows))  # fmt: skip
    head = f"{'compression':<12} {'files':>5} " + " ".join(f"{o:>10}" for o in OUTCOMES)
    print(head)
    for comp, _, counts, _ in rows:
        total = sum(counts.values())
        print(f"{comp:<12} {total:>5} " + " ".join(f"{counts[o]:>10}" for o in OUTCOMES))
    print("\nper mutation kind (all compressions):")
    print(f"{'kind':<12} " + " ".join(f"{o:>10}" for o in OUTCOMES))
    for kind in KINDS:
        c = sum((r[3][kind] for r in rows), Counter())
        print(f"{kind:<12} " + " ".join(f"{c[o]:>10}" for o in OUTCOMES))
    print("\nan example of each outcome:")
    for cls, text in examples.items():
        print(f"  {cls}: {text[:200]}")


if __name__ == "__main__":
    main()
