"""The sweep's runs through Ray Tune: the same run folders and rows as the local pool.

Example:
    >>> from neme.classifier.ray_sweep import TUNE_DIR, run_trials
    >>> TUNE_DIR
    'ray_tune'
    >>> # with neme.cluster.ray_session(out): rows = run_trials(todo, data, out, "selection")

:func:`run_trials` gives Tune one ``tune.grid_search`` over the runs not finished yet (each a
:class:`neme.classifier.train.TrainConfig` and its run folder), a function trainable of one CPU
(:func:`neme.classifier.sweep.run_one`, one torch thread), ``reuse_actors`` and as many trials
at once as the cluster has CPUs (``max_concurrent_trials``). The prepared data goes to the
object store once (``tune.with_parameters``). A trial whose worker process dies is run again
(``FailureConfig(max_failures=retries)``); a run folder is finished only once its ``done.json``
is written (atomically, after the checkpoint), so an interrupted sweep resumes by skipping the
finished runs, on either engine, and trains nothing twice. Tune's own state goes to
``<out>/ray_tune/<phase>`` (``storage_path``); the results are read from the run folders.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence
from pathlib import Path

from neme.classifier.datasets import PreparedData
from neme.classifier.train import TrainConfig
from neme.cluster import EngineError, check_visible

log = logging.getLogger(__name__)

TUNE_DIR = "ray_tune"


def _trainable(config: dict, data: PreparedData | None = None) -> None:
    """One run in a Tune trial: train it into its folder (unless finished) and report its row."""
    import torch
    from ray import tune

    from neme.classifier.sweep import run_one

    run = config["run"]
    run_dir = Path(run["dir"])
    check_visible(run_dir.parent)
    torch.set_num_threads(1)
    row = run_one(TrainConfig.from_dict(run["config"]), data, run_dir)
    tune.report({k: v for k, v in row.items() if isinstance(v, (int, float))})


def run_trials(
    configs: Sequence[tuple[TrainConfig, Path]],
    data: PreparedData,
    out: Path,
    phase: str,
    retries: int = 2,
    on_done: Callable[[], None] | None = None,
) -> list[dict]:
    """Train ``configs`` (config, run folder) as one Tune grid in the open Ray session; returns
    their rows (from their ``done.json``). ``on_done()`` is called as each run finishes.

    Raises:
        EngineError: a run failed after its retries (the first error is chained), or a run
            finished on a node whose folder the driver does not see.
    """
    import ray
    from ray import tune
    from ray.tune.logger import JsonLoggerCallback

    from neme.classifier.sweep import DONE, is_finished

    if not configs:
        return []
    folders = [d for _, d in configs]
    name = lambda trial: Path(trial.config["run"]["dir"]).name  # the run's folder name

    class _Progress(tune.Callback):
        def on_trial_complete(self, iteration, trials, trial, **info):
            if on_done is not None:
                on_done()

    cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))

    def fit(todo, label: str):
        space = [{"config": c.to_dict(), "dir": str(d)} for c, d in todo]
        tuner = tune.Tuner(
            tune.with_resources(tune.with_parameters(_trainable, data=data), {"cpu": 1}),
            param_space={"run": tune.grid_search(space)},
            tune_config=tune.TuneConfig(
                reuse_actors=True,
                max_concurrent_trials=min(cpus, len(todo)),
                trial_name_creator=name,
                trial_dirname_creator=name,
            ),
            run_config=tune.RunConfig(
                name=label,
                storage_path=str((out / TUNE_DIR).resolve()),
                failure_config=tune.FailureConfig(max_failures=retries),
                callbacks=[_Progress(), JsonLoggerCallback()],  # no CSV, no TensorBoard files
                verbose=0,
                log_to_file=False,
            ),
        )
        return [(r.path, r.error) for r in tuner.fit() if r.error is not None]

    # Tune restarts a trial whose worker died; when it gives up (a death while the trial
    # starts is not always restarted), the unfinished runs go again as a grid of their own
    todo, attempt = list(configs), 0
    while True:
        failed = fit(todo, phase if attempt == 0 else f"{phase}-again{attempt}")
        if not failed:
            break
        todo = [(c, d) for c, d in todo if not is_finished(d)]
        if not todo:  # every run finished (a trial failed after writing its results)
            break
        if attempt >= retries:
            path, error = failed[0]
            raise EngineError(
                f"{len(failed)} of {len(configs)} runs failed after {retries} retries; the "
                f"first ({Path(path).name}): {error}"
            ) from error
        attempt += 1
        log.warning("%d run(s) failed (%s); running them again (%d of %d)", len(todo),
                    failed[0][1].__class__.__name__, attempt, retries)  # fmt: skip
    rows = []
    for d in folders:
        if not is_finished(d):
            raise EngineError(
                f"run {d.name} finished on the cluster but {d} is not here: put the sweep folder "
                "on a filesystem that every node mounts"
            )
        rows.append(json.loads((d / DONE).read_text())["row"])
    log.info("Tune phase %s: %d runs on %d CPUs", phase, len(rows), cpus)
    return rows
