"""The camera panel's frames: random seeks and a 20 updates/s scrub, against PyAV used directly.

Usage::

    python benchmarks/bench_camera.py [--minutes 30] [--seeks 100] [--scrub-s 10] [--work DIR]

Builds a logger's video of ``--minutes`` (640 x 480, 30 Hz, libx264's defaults: a key frame
every 250 frames, B-frames; a textured scene panning, with a moving block, so that frames differ
as a camera's do), imports it into a recording as ``neme import`` does (timed by a jittered
30 Hz frame table; re-encoded with a key frame every 15 frames, no B-frames), then:

- **seek**: ``--seeks`` random frames, each the frame the panel serves for a random cursor
  (``app.camera.CameraFrames.frame``: the frame table, the reader, the JPEG the page gets),
  against the same frames decoded directly with PyAV (the file opened once; for each frame
  ``container.seek`` to its time, then decode until it), on the imported video and on the
  logger's: p50, p95 and the ratio to PyAV on the imported video;
- **scrub**: a cursor dragged at 20 updates a second for ``--scrub-s`` seconds (steps of
  0.05-0.3 s, now and then a jump back), served the way the page asks (one request in flight,
  the latest cursor next): frames shown per second (at most 20), for each of the three.

The videos are built once per ``--work`` folder (about 10 minutes for 30 minutes of video on
2 cores) and reused. Every frame served is checked to be the one asked for (the block's
position encodes the frame number).

Example output (2 CPUs, AVX2; a run of about 12 minutes, most of it building the videos)::

    CPU: avx2 · 30 min of 640x480 at 30 Hz (54000 frames; the logger's video 102 MB, imported 335 MB, imported at 173 frames/s)
    seek (100 random frames)       p50       p95   x PyAV
      panel (frame + JPEG)           9.7 ms   12.4 ms   1.48x
      PyAV, the imported video       6.6 ms    9.4 ms   1.00x
      PyAV, the logger's video      40.7 ms   83.5 ms   6.20x
    scrub (20 updates/s, 10 s)     frames shown/s   x PyAV
      panel                        20.1             1.00x
      PyAV, the imported video     20.1             1.00x
      PyAV, the logger's video     17.7             0.88x

The panel costs the JPEG it sends (about 3 ms a frame) over decoding the imported video
directly; the import's short key-frame interval is what makes seeking 4-6 times faster than on
the logger's own video, for a file about 3 times larger.
"""

from __future__ import annotations

import argparse
import io
import random
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_bench import cpu_features

W, H, RATE = 640, 480, 30.0
T0 = 1_750_000_000.0
BLOCK = 32


def _scene() -> np.ndarray:
    """A textured background wider and taller than a frame (the camera pans over it)."""
    rng = np.random.default_rng(0)
    base = rng.integers(40, 200, (H // 8 + 40, W // 8 + 80, 3), dtype=np.uint8)
    big = np.kron(base, np.ones((8, 8, 1), dtype=np.uint8))
    yy, xx = np.mgrid[: big.shape[0], : big.shape[1]]
    big[..., 0] = (big[..., 0] * 0.6 + 90 * (np.sin(xx / 37.0) + 1)).astype(np.uint8)
    return big


def _frame(scene: np.ndarray, k: int) -> np.ndarray:
    x = int(160 + 150 * np.sin(k / 300.0))
    y = int(80 + 70 * np.sin(k / 470.0))
    img = scene[y : y + H, x : x + W].copy()
    bx, by = _block_at(k)
    img[by : by + BLOCK, bx : bx + BLOCK] = 255
    return img


def _block_at(k: int) -> tuple[int, int]:
    """Where frame ``k``'s white block is: its number, in base (W/BLOCK, H/BLOCK) digits."""
    cols, rows = W // BLOCK, H // BLOCK
    return (k % cols) * BLOCK, ((k // cols) % rows) * BLOCK


def _check(img: np.ndarray, k: int) -> None:
    bx, by = _block_at(k)
    if img[by + 8 : by + BLOCK - 8, bx + 8 : bx + BLOCK - 8].mean() < 235:
        raise AssertionError(f"frame {k}: the image shown is not frame {k}")


def _logger_video(path: Path, n: int) -> None:
    """A video as a logger writes one: libx264's defaults (a key frame every 250 frames,
    B-frames), 30 Hz."""
    import av
    from tqdm.auto import tqdm

    scene = _scene()
    tmp = path.with_suffix(".part.mp4")
    with (
        av.open(str(tmp), "w") as c,
        tqdm(total=n, unit="frames", desc="the logger's video") as bar,
    ):
        st = c.add_stream("libx264", rate=int(RATE))
        st.width, st.height, st.pix_fmt = W, H, "yuv420p"
        st.options = {"preset": "veryfast"}
        for k in range(n):
            f = av.VideoFrame.from_ndarray(_frame(scene, k), format="rgb24")
            f.pts = k
            for p in st.encode(f):
                c.mux(p)
            bar.update()
        for p in st.encode():
            c.mux(p)
    tmp.replace(path)


def build(work: Path, minutes: float) -> tuple[Path, str, Path, float | None]:
    """The data root with one recording and its camera imported from a logger's video
    (reused when it exists): (root, recording id, the logger's video, import frames/s)."""
    from neme.camera.importer import CameraSource, import_source
    from neme.camera.sidecar import list_streams
    from neme.io.mcap import write_recording
    from neme.recording import Recording

    root = work / f"camera_{minutes:g}min"
    rec_path = root / "recordings" / "cam.mcap"
    source = root / "cam_realsense_rgb.mp4"
    n = int(minutes * 60 * RATE)
    if not source.is_file():
        root.mkdir(parents=True, exist_ok=True)
        _logger_video(source, n)
    if rec_path.is_file() and list_streams(rec_path):
        return root, "cam", source, None
    n10 = int(minutes * 60 * 10)
    t = T0 + np.arange(n10) / 10.0
    rec = Recording.from_arrays(
        t, joints=np.zeros((n10, 21)), walking=np.zeros((n10, 3)), currents=np.zeros((n10, 8)),
        id="cam", subject="bench",
    )  # fmt: skip
    rec_path.parent.mkdir(parents=True, exist_ok=True)
    if not rec_path.is_file():
        write_recording(rec_path, rec)
    jitter = np.random.default_rng(1).uniform(-4e-3, 4e-3, n)
    times = T0 + 0.01 + np.arange(n) / RATE + jitter
    a = time.perf_counter()
    import_source(
        rec_path, CameraSource("realsense", "rgb", source), np.arange(n), times,
        overwrite=True, progress=True,
    )  # fmt: skip
    return root, "cam", source, n / (time.perf_counter() - a)


class DirectPyAV:
    """What a user of PyAV writes for frame k: seek to its time, decode until it."""

    def __init__(self, path: Path) -> None:
        import av

        self.c = av.open(str(path))
        self.s = self.c.streams.video[0]
        self.s.thread_type = "SLICE"
        pts = sorted(p.pts for p in self.c.demux(self.s) if p.pts is not None)
        self.pts = np.asarray(pts)
        self.lock = threading.Lock()

    def frame(self, k: int) -> np.ndarray:
        with self.lock:
            target = int(self.pts[k])
            self.c.seek(target, stream=self.s, backward=True)
            for f in self.c.decode(self.s):
                if f.pts is not None and f.pts >= target:
                    return f.to_ndarray(format="rgb24")
        raise AssertionError(f"frame {k} not decoded")


def _pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q))


def seek_bench(
    frames, direct: DirectPyAV, logger: DirectPyAV, table, t0: float, n_seeks: int
) -> dict:
    from PIL import Image

    rng = random.Random(0)
    cursors = [rng.uniform(0.0, float(table.t_s[-1] - t0)) for _ in range(n_seeks)]
    panel, lib, raw = [], [], []
    for c in cursors:
        a = time.perf_counter()
        shot = frames.frame("cam", "realsense_rgb", t_s=c)
        panel.append(time.perf_counter() - a)
        a = time.perf_counter()
        img = direct.frame(shot.frame)
        lib.append(time.perf_counter() - a)
        _check(img, int(shot.source_index))
        a = time.perf_counter()
        img = logger.frame(int(shot.source_index))
        raw.append(time.perf_counter() - a)
        _check(img, int(shot.source_index))
        _check(np.asarray(Image.open(io.BytesIO(shot.jpeg))), int(shot.source_index))
    return {"panel": panel, "pyav": lib, "logger": raw}


def scrub_bench(serve, seconds: float, seed: int = 0) -> float:
    """Frames shown per second while a cursor moves at 20 updates/s; ``serve(t)`` shows the
    frame at ``t`` (one at a time: the latest cursor is served next, older ones are dropped)."""
    rng = random.Random(seed)
    latest = {"t": 5.0, "seq": 0}
    shown = {"n": 0, "served": -1}
    stop = threading.Event()
    cv = threading.Condition()

    def worker():
        while not stop.is_set():
            with cv:
                while latest["seq"] == shown["served"] and not stop.is_set():
                    cv.wait(0.1)
                seq, t = latest["seq"], latest["t"]
            if stop.is_set():
                break
            serve(t)
            shown["served"] = seq
            shown["n"] += 1

    th = threading.Thread(target=worker, daemon=True)
    th.start()
    t_cursor = 5.0
    start = time.perf_counter()
    k = 0
    while time.perf_counter() - start < seconds:
        k += 1
        t_cursor += -rng.uniform(2.0, 6.0) if rng.random() < 0.05 else rng.uniform(0.05, 0.3)
        t_cursor = max(0.0, t_cursor)
        with cv:
            latest["t"], latest["seq"] = t_cursor, k
            cv.notify()
        time.sleep(max(0.0, start + k * 0.05 - time.perf_counter()))
    stop.set()
    with cv:
        cv.notify()
    th.join(5)
    return shown["n"] / (time.perf_counter() - start)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--seeks", type=int, default=100)
    ap.add_argument("--scrub-s", type=float, default=10.0)
    ap.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "neme-bench-camera")
    args = ap.parse_args()

    from app.camera import CameraFrames
    from app.catalog import DataRoot
    from neme.camera.sidecar import read_stream

    root, rid, source, import_fps = build(args.work, args.minutes)
    data = DataRoot(root)
    stream = read_stream(data.path_of(rid), "realsense_rgb")
    t0 = float(data.read(rid).timestamps[0])
    size_mb = stream.video_path.stat().st_size / 1e6
    print(
        f"CPU: {cpu_features()} · {args.minutes:g} min of {W}x{H} at {RATE:g} Hz "
        f"({len(stream.table)} frames; the logger's video {source.stat().st_size / 1e6:.0f} MB, "
        f"imported {size_mb:.0f} MB"
        + (f", imported at {import_fps:.0f} frames/s)" if import_fps else ")")
    )
    frames = CameraFrames(data)
    direct = DirectPyAV(stream.video_path)
    logger = DirectPyAV(source)
    frames.frame(rid, "realsense_rgb", t_s=0.0)  # open the reader (the index) before timing
    s = seek_bench(frames, direct, logger, stream.table, t0, args.seeks)
    base = statistics.median(s["pyav"])
    rows = (
        ("panel (frame + JPEG)", s["panel"]),
        ("PyAV, the imported video", s["pyav"]),
        ("PyAV, the logger's video", s["logger"]),
    )
    print(f"seek ({args.seeks} random frames)       p50       p95   x PyAV")
    for name, xs in rows:
        print(
            f"  {name:<28}{1e3 * _pct(xs, 50):6.1f} ms {1e3 * _pct(xs, 95):6.1f} ms  "
            f"{statistics.median(xs) / base:5.2f}x"
        )

    def panel(t: float) -> None:
        frames.frame(rid, "realsense_rgb", t_s=t)

    def on(video: DirectPyAV):
        def serve(t: float) -> None:
            video.frame(max(0, int(stream.table.frame_at(t0 + t))))

        return serve

    print(f"scrub (20 updates/s, {args.scrub_s:g} s)     frames shown/s   x PyAV")
    shown = [
        (name, scrub_bench(fn, args.scrub_s))
        for name, fn in (
            ("panel", panel),
            ("PyAV, the imported video", on(direct)),
            ("PyAV, the logger's video", on(logger)),
        )
    ]
    for name, fps in shown:
        print(f"  {name:<28}{fps:5.1f}            {fps / shown[1][1]:5.2f}x")
    frames.close()


if __name__ == "__main__":
    main()
