"""Many annotators on one server: recording switches under load, against one user in the same run.

Usage::

    python benchmarks/bench_load.py [--clients 20] [--switches 6] [--data DIR]

The app is served on a loopback port; each client is a page as the browser makes it, speaking
Gradio's queue protocol (``/gradio_api/queue/join`` and the ``/queue/data`` event stream): it
loads the page (the page's load event: its 3D scene and first recording), then follows its
scene as the page does (``/scene-state/<key>``, 4 times a second for the ``--playing``
clients, twice for the others) and switches recordings ``--switches`` times, a few seconds
apart. A switch is timed from the join request
to the completion message. First one client alone, then ``--clients`` at once; prints p50 and
p95 of the switches and of the ticks in each case, the ratio to one user, how many 3D scenes
the server created and holds, and how many pages were left without a 3D view or with an error.

Bounded and on loopback only: one server process (the app, as ``neme app`` serves it; the
clients run in this one), ``--clients`` x 2 connections.

Example output (2 CPUs, AMD EPYC, AVX2)::

    clients  switch p50     p95  x one  poll p50     p95  load p95  scenes made  no view  errors
          1       0.09s   0.19s   1.0x    0.005s  0.006s     1.03s            1        0       0
         20       0.28s   0.53s   2.7x    0.013s  0.035s     6.86s           20        0       0
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import random
import socket
import statistics
import tempfile
import threading
import time
import uuid
from pathlib import Path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Page:
    """One browser tab, as the queue sees it."""

    def __init__(self, base: str, fns: dict, ids: list[str], name: str) -> None:
        import httpx

        self.base, self.fns, self.ids, self.name = base, fns, ids, name
        self.session = uuid.uuid4().hex[:11]
        self.client = httpx.Client(base_url=base, timeout=60)
        self.done: dict[str, dict] = {}
        self.events: dict[str, threading.Event] = {}
        self.lock = threading.Lock()
        self.errors: list[str] = []
        self.pending: set[str] = set()
        self.wanted = threading.Event()
        self.stop = threading.Event()
        self.stream = threading.Thread(target=self._listen, daemon=True)
        self.stream.start()

    def _listen(self) -> None:
        """Read the session's event stream while events are pending (the page's client opens
        it after a join and Gradio closes it when nothing is pending)."""
        import httpx

        with httpx.Client(base_url=self.base, timeout=None) as c:
            while not self.stop.is_set():
                if not self.wanted.wait(0.5):
                    continue
                try:
                    with c.stream("GET", "/gradio_api/queue/data",
                                  params={"session_hash": self.session}) as r:  # fmt: skip
                        for line in r.iter_lines():
                            if line.startswith("data:"):
                                self._message(json.loads(line[5:]))
                except httpx.HTTPError as e:
                    self.errors.append(f"stream: {e}")
                with self.lock:
                    if not self.pending:
                        self.wanted.clear()

    def _message(self, msg: dict) -> None:
        if msg.get("msg") != "process_completed":
            return
        eid = msg.get("event_id")
        with self.lock:
            self.done[eid] = msg
            self.pending.discard(eid)
            ev = self.events.setdefault(eid, threading.Event())
        ev.set()
        if not msg.get("success", True):
            self.errors.append(str(msg.get("output", {}).get("error")))

    def call(self, fn: str, data: list, trigger=None) -> tuple[float, dict]:
        t0 = time.perf_counter()
        r = self.client.post("/gradio_api/queue/join", json={
            "data": data, "event_data": None, "fn_index": self.fns[fn], "trigger_id": trigger,
            "session_hash": self.session})  # fmt: skip
        r.raise_for_status()
        eid = r.json()["event_id"]
        with self.lock:
            ev = self.events.setdefault(eid, threading.Event())
            if eid not in self.done:
                self.pending.add(eid)
        self.wanted.set()
        if not ev.wait(120):
            raise TimeoutError(f"{fn} did not complete in 120 s")
        return time.perf_counter() - t0, self.done[eid]

    def load(self) -> dict:
        import re

        _, msg = self.call("on_load", [self.ids[0], self.name, False, False, None, None])
        found = re.search(r"/scene-cursor/([A-Za-z0-9_-]+)", json.dumps(msg))
        self.key = found.group(1) if found else None
        return msg

    def follow_loop(self, out: list, period_s: float) -> None:
        """The page following its scene: ``/scene-state/<key>`` every ``period_s``."""
        while not self.stop.is_set() and self.key:
            t0 = time.perf_counter()
            self.client.get(f"/scene-state/{self.key}")
            dt = time.perf_counter() - t0
            out.append(dt)
            self.stop.wait(max(period_s - dt, 0.0))


def run(base: str, fns: dict, ids: list[str], clients: int, switches: int, seed: int,
        playing: int) -> dict:  # fmt: skip
    rng = random.Random(seed)
    pages = [Page(base, fns, ids, f"annotator{k}") for k in range(clients)]
    time.sleep(0.5)
    loads, no_view = [], 0
    lock = threading.Lock()

    def start(p: Page) -> None:
        t0 = time.perf_counter()
        msg = p.load()
        with lock:
            loads.append(time.perf_counter() - t0)
        html = json.dumps(msg.get("output", {}).get("data", [""])[0])
        nonlocal no_view
        if "neme-no-scene" in html:
            with lock:
                no_view += 1

    threads = [threading.Thread(target=start, args=(p,)) for p in pages]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    ticks: list[float] = []
    tickers = [threading.Thread(target=p.follow_loop, args=(ticks, 0.25 if k < playing else 0.5),
                                daemon=True) for k, p in enumerate(pages)]  # fmt: skip
    for t in tickers:
        t.start()
    switch_times: list[float] = []

    def switcher(p: Page) -> None:
        for _ in range(switches):
            time.sleep(rng.uniform(1.0, 3.0))
            rid = rng.choice(p.ids)
            dt, _ = p.call("on_open", [rid, p.name, False, False, None, None])
            with lock:
                switch_times.append(dt)

    workers = [threading.Thread(target=switcher, args=(p,)) for p in pages]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    for p in pages:
        p.stop.set()
    for t in tickers:
        t.join(10)
    errors = sum(len(p.errors) for p in pages)
    for p in pages:
        p.client.close()
    return {"loads": loads, "switches": switch_times, "ticks": ticks, "no_view": no_view,
            "errors": errors}  # fmt: skip


def _serve(root: str, max_scenes: int, conn) -> None:
    """The server's process: the app on a free loopback port; answers the benchmark's requests
    on ``conn`` (its port, handlers and recordings first; then ``reset``, ``stats``, ``stop``)."""
    import uvicorn

    from app.main import _gradio_app, create_app

    api = create_app(root, max_scenes=max_scenes)
    port = _free_port()
    srv = uvicorn.Server(uvicorn.Config(api, host="127.0.0.1", port=port, log_level="warning"))
    threading.Thread(target=srv.run, daemon=True).start()
    while not srv.started:
        time.sleep(0.1)
    fns: dict[str, int] = {}
    for k, f in _gradio_app(api).get_blocks().fns.items():
        if f.fn is not None:
            fns.setdefault(f.fn.__name__, k)
    scenes = api.state.scenes
    made = [0]
    original = scenes._new_scene

    def counted():
        made[0] += 1
        return original()

    scenes._new_scene = counted
    conn.send((port, fns, api.state.data.ids(), scenes.max_scenes))
    while (request := conn.recv()) != "stop":
        if request == "reset":
            made[0] = 0
            conn.send(None)
        elif request == "stats":
            conn.send((made[0], len(scenes)))
            scenes.close_all()
    srv.should_exit = True


def pct(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(int(q * len(v)), len(v) - 1)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=20)
    parser.add_argument("--switches", type=int, default=6)
    parser.add_argument("--data", help="a data root (default: a small synthetic one, made here)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-scenes", type=int, default=24, help="the server's 3D views")
    parser.add_argument(
        "--playing",
        type=int,
        default=None,
        help="clients that play (their page polls its scene 4 times a second, the others "
        "twice; default: all)",
    )
    args = parser.parse_args()

    if args.data:
        root = Path(args.data)
    else:
        from neme.synth import generate_dataset

        root = Path(tempfile.mkdtemp(prefix="neme-load-")) / "data"
        generate_dataset(root, minutes=3, subjects=3, seed=0, progress=False, workers=1)
    ctx = multiprocessing.get_context("spawn")
    conn, child_conn = ctx.Pipe()
    server = ctx.Process(target=_serve, args=(str(root), args.max_scenes, child_conn))
    server.start()
    port, fns, ids, max_scenes = conn.recv()
    base = f"http://127.0.0.1:{port}"
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; "
          f"{len(ids)} recordings; max 3D scenes {max_scenes}; the server in its own process")  # fmt: skip
    results = {}
    try:
        for n in (1, args.clients):
            conn.send("reset")
            conn.recv()
            playing = n if args.playing is None else min(args.playing, n)
            results[n] = run(base, fns, ids, n, args.switches, args.seed, playing)
            conn.send("stats")
            results[n]["made"], results[n]["open"] = conn.recv()
    finally:
        conn.send("stop")
        server.join(30)
    one = results[1]
    print(f"{'clients':>7} {'switch p50':>11} {'p95':>7} {'x one':>6} {'poll p50':>9} {'p95':>7} "
          f"{'load p95':>9} {'scenes made':>12} {'no view':>8} {'errors':>7}")  # fmt: skip
    for n, r in results.items():
        print(f"{n:>7} {pct(r['switches'], .5):>10.2f}s {pct(r['switches'], .95):>6.2f}s "
              f"{pct(r['switches'], .95) / pct(one['switches'], .95):>5.1f}x "
              f"{pct(r['ticks'], .5):>8.3f}s {pct(r['ticks'], .95):>6.3f}s "
              f"{pct(r['loads'], .95):>8.2f}s {r['made']:>12} {r['no_view']:>8} {r['errors']:>7}")  # fmt: skip
    print(
        f"(switch: from the join request to its completion; {args.switches} per client; "
        "target: p95 under 1 s with 20 clients)"
    )
    print(
        f"median switch, {args.clients} clients: {statistics.median(results[args.clients]['switches']):.2f} s"
    )


if __name__ == "__main__":
    main()
