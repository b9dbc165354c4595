"""The hyper-parameter sweep of the paper's table 1: grid, parallel resumable runs, selection.

Example:
    >>> from neme.classifier.sweep import GRIDS, SweepConfig, run_sweep
    >>> GRIDS["reduced"].size(seeds=3)
    45
    >>> SweepConfig(grid="reduced", seeds=(0, 1, 2)).resolved_grid().name
    'reduced'
    >>> result = run_sweep("data/demo", "runs/sweep", SweepConfig(workers=2))  # doctest: +SKIP
    >>> print(result.table_markdown)                                            # doctest: +SKIP

Protocol:

1. **Grid** (:class:`Grid`): architecture x layers x h x learning rate x sigma x L.
   ``paper`` is the paper's (layers {1, 3, 5}, h {16, 64, 128}, lr {1e-2, 1e-3, 1e-4},
   sigma {0, 0.1, 0.01}, L {16, 32, 64}; 30 epochs, patience 5, every window). ``reduced``
   fits this 2-core machine in under an hour for the 5 architectures x 3 L x 3 seeds on the
   default demo dataset (64 minutes, 8 subjects): layers {1}, h {64}, lr {1e-3}, sigma {0.01},
   at most 12 epochs, patience 3, training windows every 4 frames (0.4 s; validation and test
   windows still every frame), batch 256: measured 3,684 CPU-seconds for its 45 runs, about
   31 minutes with 2 workers (results/README.md).
2. **Selection seed**: every grid point is trained with the first seed; for each
   (architecture, L) the point with the best *validation accuracy* is selected (ties: lower
   validation loss, then grid order).
3. **Seeds**: the selected point is trained with the other seeds (3 seeds in all, different
   weight initialisations, shuffling and noise); table 1 reports mean +- sample std (ddof=1)
   over the seeds of test accuracy and test macro-F1, in percent.

Runs: each run lives in ``<out>/runs/<slug>/`` (slug = readable config + 8 hex digits of
the config's SHA-256) with ``checkpoint/`` (:func:`neme.classifier.train.train`) and ``done.json``
(written atomically after the checkpoint); a run with both is finished and is never redone,
so an interrupted sweep resumes where it stopped. Runs go to a pool of ``workers`` processes
(one torch thread each), or with ``engine="ray"`` to Ray Tune on a cluster
(:mod:`neme.classifier.ray_sweep`, docs/cluster.md): the same folders and rows either way. ``<out>/runs.csv`` lists every finished run (with its wall and
CPU seconds: on a shared machine the CPU seconds are the cost of the run itself); ``table1.md`` and
``table1.csv`` (in ``results_dir``, default ``<out>``) hold the table.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import os
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from neme.classifier.datasets import PreparedData, load_dataset
from neme.classifier.models import ARCHITECTURES, ModelConfig
from neme.classifier.models.checkpoint import CONFIG
from neme.classifier.train import TrainConfig, train
from neme.cluster import RayOptions, check_engine, ray_session
from neme.errors import NemeError
from neme.io.atomic import atomic_file

log = logging.getLogger(__name__)

DONE = "done.json"
RUN_COLUMNS = (
    "slug",
    "architecture",
    "window",
    "layers",
    "hidden",
    "lr",
    "sigma",
    "seed",
    "epochs_run",
    "best_epoch",
    "val_loss",
    "val_accuracy",
    "val_macro_f1",
    "test_accuracy",
    "test_macro_f1",
    "seconds",
    "cpu_seconds",
)


class SweepError(NemeError, ValueError):
    """A sweep that cannot run (unknown grid, bad seeds, no finished run to tabulate)."""


@dataclass(frozen=True)
class Grid:
    """The values swept over, plus the training settings shared by every run."""

    name: str
    architectures: tuple[str, ...] = ARCHITECTURES
    layers: tuple[int, ...] = (1, 3, 5)
    hidden: tuple[int, ...] = (16, 64, 128)
    lr: tuple[float, ...] = (1e-2, 1e-3, 1e-4)
    sigma: tuple[float, ...] = (0.0, 0.1, 0.01)
    windows: tuple[int, ...] = (16, 32, 64)
    epochs: int = 30
    patience: int = 5
    stride: int = 1
    eval_stride: int = 1
    batch_size: int = 256

    def points(self) -> list[dict]:
        """The (layers, hidden, lr, sigma) points, in grid order."""
        return [
            dict(layers=n, hidden=h, lr=lr, sigma=s)
            for n, h, lr, s in itertools.product(self.layers, self.hidden, self.lr, self.sigma)
        ]

    def config(
        self,
        architecture: str,
        window: int,
        point: dict,
        seed: int,
        features: Sequence[str] | None = None,
    ) -> TrainConfig:
        kw = {} if features is None else {"features": tuple(features)}
        return TrainConfig(
            ModelConfig(
                architecture, hidden=point["hidden"], layers=point["layers"], window=window
            ),
            lr=point["lr"],
            epochs=self.epochs,
            patience=self.patience,
            batch_size=self.batch_size,
            sigma=point["sigma"],
            stride=self.stride,
            eval_stride=self.eval_stride,
            seed=seed,
            **kw,
        )

    def size(self, seeds: int = 3) -> int:
        """Runs of a full sweep: every point once, then seeds - 1 more per (arch, L)."""
        cells = len(self.architectures) * len(self.windows)
        return cells * (len(self.points()) + seeds - 1)


GRIDS: dict[str, Grid] = {
    "paper": Grid("paper"),
    "reduced": Grid(
        "reduced",
        layers=(1,),
        hidden=(64,),
        lr=(1e-3,),
        sigma=(0.01,),
        epochs=12,
        patience=3,
        stride=4,
    ),
}


@dataclass(frozen=True)
class SweepConfig:
    """What a sweep runs (:func:`run_sweep`).

    Attributes:
        grid: the grid (a name of :data:`GRIDS`, or a :class:`Grid`); reduced or paper.
        seeds: the first selects the grid point, all are averaged.
        workers: parallel processes of the local engine (1 thread each; Ray: the cluster's CPUs).
        architectures: subset of architectures (default: the grid's).
        windows: subset of window lengths (default: the grid's).
    """

    grid: str | Grid = field(default="reduced", metadata={"choices": tuple(GRIDS)})
    seeds: tuple[int, ...] = (0, 1, 2)
    workers: int = 2
    architectures: tuple[str, ...] | None = field(default=None, metadata={"choices": ARCHITECTURES})
    windows: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if isinstance(self.grid, str) and self.grid not in GRIDS:
            raise SweepError(f"unknown grid {self.grid!r}; valid: {', '.join(GRIDS)}")
        seeds = tuple(int(x) for x in self.seeds)
        if not seeds or len(set(seeds)) != len(seeds):
            raise SweepError(f"seeds must be distinct and at least one, got {list(seeds)}")
        object.__setattr__(self, "seeds", seeds)
        if self.architectures is not None:
            archs = tuple(self.architectures)
            unknown = sorted(set(archs) - set(ARCHITECTURES))
            if unknown:
                raise SweepError(
                    f"unknown architecture(s) {unknown}; valid: {', '.join(ARCHITECTURES)}"
                )
            object.__setattr__(self, "architectures", archs)
        if self.windows is not None:
            object.__setattr__(self, "windows", tuple(int(w) for w in self.windows))
        if not isinstance(self.workers, int) or self.workers < 1:
            raise SweepError(f"SweepConfig.workers={self.workers!r} must be a positive int")

    def resolved_grid(self) -> Grid:
        """The :class:`Grid` (looked up in :data:`GRIDS` when given by name)."""
        return GRIDS[self.grid] if isinstance(self.grid, str) else self.grid


def run_slug(config: TrainConfig) -> str:
    """A folder name for a run: readable fields + 8 hex digits of the whole config's hash.

    The hash is that of the config with its window length also at the top level (the layout
    runs were first named with), so a sweep folder made before resumes with the same names.
    """
    d = {**config.to_dict(), "window": config.window}
    digest = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:8]
    m = config.model
    return (
        f"{m.architecture}-L{config.window}-n{m.layers}-h{m.hidden}-lr{config.lr:g}"
        f"-s{config.sigma:g}-seed{config.seed}-{digest}"
    )


def is_finished(run_dir: str | os.PathLike) -> bool:
    run_dir = Path(run_dir)
    return (run_dir / "checkpoint" / CONFIG).is_file() and (run_dir / DONE).is_file()


def _row(
    config: TrainConfig,
    slug: str,
    metrics: dict,
    best_epoch: int,
    epochs_run: int,
    seconds: float,
    val_loss: float,
    cpu_seconds: float = float("nan"),
) -> dict:
    m = config.model
    return {
        "slug": slug,
        "architecture": m.architecture,
        "window": config.window,
        "layers": m.layers,
        "hidden": m.hidden,
        "lr": config.lr,
        "sigma": config.sigma,
        "seed": config.seed,
        "epochs_run": epochs_run,
        "best_epoch": best_epoch,
        "val_loss": val_loss,
        "val_accuracy": metrics["validation"]["accuracy"],
        "val_macro_f1": metrics["validation"]["macro_f1"],
        "test_accuracy": metrics["test"]["accuracy"],
        "test_macro_f1": metrics["test"]["macro_f1"],
        "seconds": round(seconds, 3),
        "cpu_seconds": round(cpu_seconds, 3),
    }


# process-pool worker state: the prepared data, sent once per worker by the initializer
_WORKER_DATA: PreparedData | None = None


def _init_worker(data: PreparedData) -> None:
    import torch

    global _WORKER_DATA
    torch.set_num_threads(1)
    _WORKER_DATA = data


def run_one(config: TrainConfig, data: PreparedData, run_dir: str | os.PathLike) -> dict:
    """Train one run into ``run_dir`` (unless finished) and return its summary row."""
    run_dir = Path(run_dir)
    if is_finished(run_dir):
        return json.loads((run_dir / DONE).read_text())["row"]
    cpu0 = time.process_time()
    result = train(config, data, run_dir / "checkpoint", progress=False, threads=1)
    best = result.history[result.best_epoch - 1]
    row = _row(
        config,
        run_dir.name,
        result.metrics,
        result.best_epoch,
        result.epochs_run,
        result.seconds,
        best["val_loss"],
        time.process_time() - cpu0,
    )
    with atomic_file(run_dir / DONE, "w") as f:
        f.write(
            json.dumps(
                {"row": row, "config": config.to_dict(), "history": result.history}, indent=1
            )
            + "\n"
        )
    return row


def _worker(args: tuple[dict, str]) -> dict:
    config, run_dir = args
    return run_one(TrainConfig.from_dict(config), _WORKER_DATA, run_dir)


_COST = {"lstm": 1.0, "transformer": 2.5, "mamba2": 3.0, "xlstm": 4.0, "mamba": 5.0}


def _run_many(
    configs: list[TrainConfig],
    data: PreparedData,
    out: Path,
    workers: int,
    progress: bool,
    desc: str,
    engine: str = "local",
    retries: int = 2,
) -> tuple[list[dict], int]:
    """Run configs (finished ones are skipped); returns rows and the number trained. With
    ``engine="ray"`` the runs are a Tune grid in the open Ray session (``workers`` unused:
    as many at once as the cluster has CPUs)."""
    from tqdm.auto import tqdm

    (out / "runs").mkdir(parents=True, exist_ok=True)
    todo = [(c, out / "runs" / run_slug(c)) for c in configs]
    rows = [json.loads((d / DONE).read_text())["row"] for c, d in todo if is_finished(d)]
    todo = [(c, d) for c, d in todo if not is_finished(d)]
    # longest first, so the pool does not end on one slow run
    todo.sort(
        key=lambda cd: (
            -_COST.get(cd[0].model.architecture, 3.0)
            * cd[0].window
            * cd[0].model.layers
            * cd[0].model.hidden
        )
    )
    bar = tqdm(total=len(configs), initial=len(rows), desc=desc, unit="run", disable=not progress)
    try:
        if engine == "ray":
            from neme.classifier.ray_sweep import run_trials

            phase = "selection" if "selection" in desc else "seeds"
            rows += run_trials(todo, data, out, phase, retries, on_done=bar.update)
        elif workers <= 1 or len(todo) <= 1:
            import torch

            old = torch.get_num_threads()
            try:
                for c, d in todo:
                    rows.append(run_one(c, data, d))
                    bar.update()
            finally:
                torch.set_num_threads(old)
        elif todo:
            import multiprocessing as mp

            with ProcessPoolExecutor(
                max_workers=workers,
                mp_context=mp.get_context("spawn"),
                initializer=_init_worker,
                initargs=(data,),
            ) as pool:
                futures = [pool.submit(_worker, (c.to_dict(), str(d))) for c, d in todo]
                for fut in as_completed(futures):
                    rows.append(fut.result())
                    bar.update()
    finally:
        bar.close()
    return rows, len(todo)


def select(rows: Iterable[dict], seed: int | None = None) -> dict[tuple[str, int], dict]:
    """Per (architecture, window), the row with the best validation accuracy (among rows of
    ``seed`` if given); ties go to the lower validation loss, then the first row."""
    best: dict[tuple[str, int], dict] = {}
    for r in rows:
        if seed is not None and int(r["seed"]) != seed:
            continue
        key = (r["architecture"], int(r["window"]))
        cur = best.get(key)
        if cur is None or (float(r["val_accuracy"]), -float(r["val_loss"])) > (
            float(cur["val_accuracy"]),
            -float(cur["val_loss"]),
        ):
            best[key] = r
    return best


def _point_of(row: dict) -> dict:
    return {
        "layers": int(row["layers"]),
        "hidden": int(row["hidden"]),
        "lr": float(row["lr"]),
        "sigma": float(row["sigma"]),
    }


def table1(
    rows: Sequence[dict],
    selected: dict[tuple[str, int], dict],
    architectures: Sequence[str],
    windows: Sequence[int],
) -> list[dict]:
    """Mean and sample std over seeds of the selected points' test accuracy / macro-F1 (%)."""
    out = []
    for arch in architectures:
        for L in windows:
            sel = selected.get((arch, L))
            if sel is None:
                continue
            p = _point_of(sel)
            mine = [
                r
                for r in rows
                if r["architecture"] == arch and int(r["window"]) == L and _point_of(r) == p
            ]
            acc = np.array([float(r["test_accuracy"]) for r in mine]) * 100
            f1 = np.array([float(r["test_macro_f1"]) for r in mine]) * 100
            sd = lambda a: float(a.std(ddof=1)) if len(a) > 1 else None
            out.append(
                {
                    "architecture": arch,
                    "window": L,
                    **p,
                    "seeds": " ".join(
                        str(r["seed"]) for r in sorted(mine, key=lambda r: int(r["seed"]))
                    ),
                    "n_seeds": len(mine),
                    "val_accuracy_selection": float(sel["val_accuracy"]) * 100,
                    "test_accuracy_mean": float(acc.mean()),
                    "test_accuracy_std": sd(acc),
                    "test_macro_f1_mean": float(f1.mean()),
                    "test_macro_f1_std": sd(f1),
                }
            )
    return out


_DISPLAY = {
    "lstm": "LSTM",
    "transformer": "Transf.",
    "xlstm": "xLSTM",
    "mamba": "Mamba",
    "mamba2": "Mamba2",
}


def table1_markdown(table: Sequence[dict], windows: Sequence[int], title: str = "") -> str:
    """Table 1 as Markdown: one row per architecture, A and F1 (mean +- std, %) per L."""
    archs = list(dict.fromkeys(r["architecture"] for r in table))
    cell = {(r["architecture"], r["window"]): r for r in table}
    head = "| Model | " + " | ".join(f"L={L} A | L={L} F1" for L in windows) + " |"
    lines = [title, ""] if title else []
    lines += [head, "|---|" + "---|---|" * len(windows)]
    for a in archs:
        cells = []
        for L in windows:
            r = cell.get((a, L))
            if r is None:
                cells += ["-", "-"]
            else:
                for m in ("test_accuracy", "test_macro_f1"):
                    std = r[f"{m}_std"]
                    cells.append(f"{r[f'{m}_mean']:.1f}" + ("" if std is None else f" ± {std:.1f}"))
        lines.append(f"| {_DISPLAY.get(a, a)} | " + " | ".join(cells) + " |")
    lines += ["", "Selected points (best validation accuracy of the selection seed):", ""]
    lines += [
        f"- {_DISPLAY.get(r['architecture'], r['architecture'])} L={r['window']}: layers "
        f"{r['layers']}, h {r['hidden']}, lr {r['lr']:g}, sigma {r['sigma']:g} "
        f"(seeds {r['seeds']})"
        for r in table
    ]
    return "\n".join(lines) + "\n"


def _write_csv(path: Path, rows: Sequence[dict], columns: Sequence[str]) -> None:
    import csv
    import io

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    with atomic_file(path, "w") as f:
        f.write(buf.getvalue())


@dataclass
class SweepResult:
    """Every finished run's row, the selection, table 1, how many runs were trained now."""

    rows: list[dict]
    selected: dict[tuple[str, int], dict]
    table: list[dict]
    table_markdown: str
    trained: int
    seconds: float
    files: dict[str, Path] = field(default_factory=dict)


def run_sweep(
    data: PreparedData | str | os.PathLike,
    out_dir: str | os.PathLike,
    config: SweepConfig | None = None,
    progress: bool = True,
    results_dir: str | os.PathLike | None = None,
    engine: str = "local",
    ray: RayOptions | None = None,
) -> SweepResult:
    """Run (or resume) the sweep ``config`` (default :class:`SweepConfig`) and write
    ``runs.csv``, ``table1.md`` and ``table1.csv``.

    ``engine="ray"`` trains the runs through Ray Tune (:mod:`neme.classifier.ray_sweep`) on
    the cluster of ``ray`` (default: a private one on this machine, its files under
    ``<out_dir>/ray/``); the run folders, ``runs.csv`` and table 1 are the same as the local
    pool's, and either engine resumes a sweep the other started.
    """
    check_engine(engine)
    if engine == "ray":
        with ray_session(out_dir, ray) as _:
            retries = (ray or RayOptions()).retries
            return _sweep(data, out_dir, config, progress, results_dir, engine, retries)
    return _sweep(data, out_dir, config, progress, results_dir)


def _sweep(data, out_dir, config, progress, results_dir, engine="local", retries=2) -> SweepResult:
    t0 = time.perf_counter()
    config = SweepConfig() if config is None else config
    grid = config.resolved_grid()
    seeds = list(config.seeds)
    workers = config.workers
    archs = tuple(config.architectures or grid.architectures)
    wins = tuple(config.windows or grid.windows)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not isinstance(data, PreparedData):
        data = load_dataset(data, progress=progress)
    feats = data.features
    cells = [(a, L) for a in archs for L in wins]
    phase1 = [grid.config(a, L, p, seeds[0], feats) for a, L in cells for p in grid.points()]
    rows, trained = _run_many(phase1, data, out, workers, progress, "sweep (selection seed)",
                              engine, retries)  # fmt: skip
    selected = select(rows, seeds[0])
    phase2 = [
        grid.config(a, L, _point_of(selected[(a, L)]), s, feats)
        for a, L in cells
        for s in seeds[1:]
    ]
    rows2, trained2 = _run_many(phase2, data, out, workers, progress, "sweep (other seeds)",
                                engine, retries)  # fmt: skip
    all_rows = sorted(
        rows + rows2, key=lambda r: (archs.index(r["architecture"]), int(r["window"]), r["slug"])
    )
    table = table1(all_rows, selected, archs, wins)
    md = table1_markdown(
        table,
        wins,
        f"Table 1 ({grid.name} grid, dataset "
        f"{data.identity.get('name', '')}, seeds {seeds}): test accuracy A and "
        "macro-F1 (%), mean ± sample std over seeds",
    )
    res_dir = Path(results_dir) if results_dir else out
    files = {
        "runs": out / "runs.csv",
        "table_md": res_dir / "table1.md",
        "table_csv": res_dir / "table1.csv",
    }
    _write_csv(files["runs"], all_rows, RUN_COLUMNS)
    _write_csv(files["table_csv"], table, list(table[0]) if table else ["architecture"])
    with atomic_file(files["table_md"], "w") as f:
        f.write(md)
    return SweepResult(
        all_rows, selected, table, md, trained + trained2, time.perf_counter() - t0, files
    )
