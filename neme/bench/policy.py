"""The policies the closed-loop bench runs: the protocol, the baseline adapter, two references.

Example:
    >>> import numpy as np
    >>> from neme.bench.policy import RestPolicy
    >>> policy = RestPolicy()
    >>> policy.reset(2, seed=0)
    >>> windows = np.zeros((2, policy.window, policy.observation.num_features))
    >>> policy.act(windows).shape
    (2, 24)

The protocol (:class:`BenchPolicy`), batched over trials:

- ``observation``: the :class:`~neme.evaluation.policies.observations.ObservationSpec` the
  policy reads (the world builds exactly that feature layout);
- ``window``: how many of the last observations it reads (the world keeps a rolling buffer,
  the first observation repeated before the trial's start, as offline rollouts pad);
- ``reset(n_trials, seed, trials=None)``: a new batch of trials; ``trials`` are the world's
  :class:`~neme.bench.world.TrialPlan` (only the reference policies should look at them);
- ``act(windows)``: ``(n, window, features)`` -> ``(n, 24)``: the 21 joint targets (rad, the
  order of :data:`neme.recording.JOINT_NAMES`) and the 3 walking commands (forward, lateral
  m/s, yaw rate rad/s).

A user's own policy plugs in through ``policy.json`` in its folder: ``"entry":
"package.module:factory"`` (and optional ``"entry_kwargs"``), ``factory(**kwargs)`` returning a
:class:`BenchPolicy` (:func:`load_bench_policy`). A folder of baseline checkpoints
(``checkpoints/epoch_NN``) loads as :class:`XBGAdapter`.
"""

from __future__ import annotations

import importlib
import json
import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from neme.errors import NemeError
from neme.evaluation.policies.observations import ObservationSpec

__all__ = [
    "BenchPolicy",
    "BenchPolicyError",
    "ReplayPolicy",
    "RestPolicy",
    "XBGAdapter",
    "load_bench_policy",
]

log = logging.getLogger(__name__)


class BenchPolicyError(NemeError, ValueError):
    """A policy that cannot run on the bench (the message says which and why)."""


@runtime_checkable
class BenchPolicy(Protocol):
    """What the bench needs of a policy (module docstring)."""

    window: int
    observation: ObservationSpec

    def reset(self, n_trials: int, seed: int, trials: Sequence | None = None) -> None: ...

    def act(self, windows: np.ndarray) -> np.ndarray: ...


def _joint_columns(spec: ObservationSpec) -> slice | None:
    names = spec.feature_names()
    if "joints.neck_pitch" not in names:
        return None
    a = names.index("joints.neck_pitch")
    return slice(a, a + 21)


class RestPolicy:
    """Never moves: holds the robot's initial pose and commands no walking.

    Example:
        >>> import numpy as np
        >>> p = RestPolicy(ObservationSpec("full"))
        >>> p.reset(1, seed=0)
        >>> w = np.zeros((1, 1, 74)); w[0, 0, 45:66] = 0.1      # the observed joints
        >>> p.act(w)[0, [0, 20, 21]].tolist()
        [0.1, 0.1, 0.0]

    The pose is the trials' planned initial pose when the world gives the plans, else the
    joints of the first observation.
    """

    def __init__(self, observation: ObservationSpec | None = None, window: int = 1) -> None:
        self.observation = observation or ObservationSpec("full")
        self.window = int(window)
        self._pose: np.ndarray | None = None

    def reset(self, n_trials: int, seed: int, trials: Sequence | None = None) -> None:
        self._pose = None
        if trials is not None:
            self._pose = np.stack([p.actions[0, :21] for p in trials])

    def act(self, windows: np.ndarray) -> np.ndarray:
        w = np.asarray(windows, dtype=float)
        if self._pose is None:
            cols = _joint_columns(self.observation)
            if cols is None:
                raise BenchPolicyError(
                    "RestPolicy needs the trials' plans or joints in its observation"
                )
            self._pose = w[:, -1, cols].copy()
        return np.concatenate([self._pose, np.zeros((len(self._pose), 3))], axis=1)


class ReplayPolicy:
    """Replays the synthetic teleoperator's own response to each trial's cue (a reference:
    it knows the cue and its timing, which no learned policy does).

    Example:
        >>> from neme.bench.world import TrialSpec, plan_trial
        >>> from neme.synth import draw_subject
        >>> plan = plan_trial(TrialSpec(draw_subject(1, seed=0), "wave"))
        >>> p = ReplayPolicy()
        >>> p.reset(1, seed=0, trials=[plan])
        >>> bool(np.allclose(p.act(np.zeros((1, 1, 74)))[0], plan.actions[0]))
        True
    """

    def __init__(self, observation: ObservationSpec | None = None) -> None:
        self.observation = observation or ObservationSpec("full")
        self.window = 1
        self._plans: list | None = None
        self._k = 0

    def reset(self, n_trials: int, seed: int, trials: Sequence | None = None) -> None:
        if trials is None or len(trials) != n_trials:
            raise BenchPolicyError(
                "ReplayPolicy replays the planned response: reset it with the world's trial "
                f"plans (trials=..., one per trial; got {None if trials is None else len(trials)})"
            )
        self._plans = list(trials)
        self._k = 0

    def act(self, windows: np.ndarray) -> np.ndarray:
        if self._plans is None:
            raise BenchPolicyError("ReplayPolicy.act before reset")
        k = self._k
        self._k += 1
        return np.stack([p.actions[min(k, p.frames - 1)] for p in self._plans])


class XBGAdapter:
    """A baseline XBG checkpoint (:class:`~neme.evaluation.policies.XBGPolicy`) on the bench.

    Example:
        >>> # policy = XBGAdapter.from_checkpoint("data/demo/policies/xbg/checkpoints/epoch_08")
        >>> # BenchWorld(trials).run(policy)

    The network maps the normalised window to the normalised action the teleoperator took
    ``horizon`` frames after the window's end; on the bench that prediction is commanded at
    once (``delay_steps=0``, as on the robot), or held back ``delay_steps`` frames (``horizon``
    reproduces the offline rollouts' alignment).
    """

    def __init__(self, policy, delay_steps: int = 0) -> None:
        self.policy = policy
        self.observation = policy.observation
        self.window = int(policy.window)
        self.delay_steps = int(delay_steps)
        self._queue: list[np.ndarray] = []

    @classmethod
    def from_checkpoint(cls, directory: str | os.PathLike, delay_steps: int = 0) -> XBGAdapter:
        from neme.evaluation.policies import XBGPolicy

        return cls(XBGPolicy.from_checkpoint(directory), delay_steps)

    def reset(self, n_trials: int, seed: int, trials: Sequence | None = None) -> None:
        self._queue = []

    def act(self, windows: np.ndarray) -> np.ndarray:
        import torch

        from neme.evaluation.policies.processing import unnormalise

        w = np.asarray(windows, dtype=float)
        n, L, F = w.shape
        if L != self.window or F != self.observation.num_features:
            raise BenchPolicyError(
                f"XBGAdapter needs windows (n, {self.window}, {self.observation.num_features}), "
                f"got {w.shape}"
            )
        x = self.policy.observation_norm(w.reshape(-1, F)).reshape(n, L, F)
        self.policy.model.eval()
        with torch.no_grad():
            y = self.policy.model(torch.from_numpy(x)).numpy()
        action = unnormalise(self.policy.action_norm, y)
        self._queue.append(action)
        if len(self._queue) > self.delay_steps + 1:
            self._queue.pop(0)
        return self._queue[0]


def _factory(entry: str, kwargs: dict, where: str):
    module, _, name = entry.partition(":")
    if not module or not name:
        raise BenchPolicyError(f"{where}: entry {entry!r} must be 'package.module:factory'")
    try:
        obj = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise BenchPolicyError(f"{where}: cannot load {entry!r} ({exc})") from None
    policy = obj(**kwargs)
    missing = [a for a in ("window", "observation", "reset", "act") if not hasattr(policy, a)]
    if missing:
        raise BenchPolicyError(f"{where}: {entry!r} made a policy without {', '.join(missing)}")
    return policy


def load_bench_policy(path: str | os.PathLike, checkpoint: str | None = None) -> BenchPolicy:
    """A policy for the bench from a policy folder, or from ``"module:factory"`` itself.

    Example:
        >>> load_bench_policy("neme.bench.policy:RestPolicy").window
        1

    A folder whose ``policy.json`` has ``"entry"`` builds the user's policy with
    ``factory(**entry_kwargs)``; otherwise its ``checkpoints/<checkpoint>`` (default the last
    one) loads as :class:`XBGAdapter`.

    Raises:
        BenchPolicyError: no such folder or entry, or a policy that lacks the protocol.
    """
    text = str(path)
    if ":" in text and not Path(text).exists() and "/" not in text.split(":")[0]:
        return _factory(text, {}, "policy")
    root = Path(path)
    manifest = root / "policy.json"
    if manifest.is_file():
        try:
            doc = json.loads(manifest.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise BenchPolicyError(f"{manifest}: not JSON ({exc})") from None
        if isinstance(doc, dict) and doc.get("entry"):
            return _factory(str(doc["entry"]), dict(doc.get("entry_kwargs") or {}), str(manifest))
    folder = root / "checkpoints"
    if not folder.is_dir():
        raise BenchPolicyError(
            f"{root}: no policy.json 'entry' and no checkpoints/ folder: nothing to run"
        )
    names = sorted(p.name for p in folder.iterdir() if p.is_dir())
    if not names:
        raise BenchPolicyError(f"{folder}: no checkpoint")
    name = checkpoint or names[-1]
    if name not in names:
        raise BenchPolicyError(f"{folder}: no checkpoint {name!r} (have {', '.join(names)})")
    return XBGAdapter.from_checkpoint(folder / name)
