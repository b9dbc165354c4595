"""Success rates of policies measured on the real robot: trial logs, Wilson and bootstrap intervals.

Example:
    >>> from neme.evaluation.success import read_trials, success_rates   # doctest: +SKIP
    >>> trials = read_trials("trials.csv")                                  # doctest: +SKIP
    >>> rates = success_rates(trials, classes=["wave", "shake", "pick", "still"])  # doctest: +SKIP
    >>> rates[rates.behaviour == "overall"][["checkpoint", "sr", "boot_lo", "boot_hi"]]  # doctest: +SKIP

A trial log is a CSV with one row per trial and the header
``policy,checkpoint,subject,trial,behaviour,success`` (any extra columns are kept). ``success``
is ``1``/``0``, ``true``/``false`` or ``yes``/``no`` (any case); ``behaviour`` is a name of
:mod:`neme.behaviours` (``wave``, ``shake``, ``pick``, ``walk``, ``pick_walk``, ``still``,
``pick_still``) or a display name (``Handwave``, ``Payload reception``, ``Pick + walk``,
``Standstill``, the paper's ``walk with payload`` ...).

Definitions used by :func:`success_rates` (rates are percentages, 0-100):

- the SR of a behaviour is its successes over its trials, pooled over subjects;
- the *overall* SR of a (policy, checkpoint) is the mean of its per-behaviour SRs (macro
  average, the "Average" column of the paper's table 2); the pooled rate (all successes over
  all trials) is ``sr_pooled``; both agree when every behaviour has the same number of trials;
- ``subject_std`` is the standard deviation over subjects (``ddof=0``) of the per-subject SR
  (for the overall row, of each subject's macro SR over the behaviours that subject tried): the
  band SR +/- std the paper draws over its three subjects;
- ``wilson_lo``/``wilson_hi`` is the Wilson score interval of the pooled counts (for the overall
  row, of all its trials pooled);
- ``boot_lo``/``boot_hi`` is a subject-clustered percentile bootstrap: subjects are drawn with
  replacement, each drawn subject brings all its trials, and the SR (overall: the macro mean) is
  recomputed; trials of one subject are not treated as independent.
"""

from __future__ import annotations

import csv
import os
import re
import warnings
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.special import ndtri

from neme.behaviours import BEHAVIOURS, NAMES, UnknownBehaviourError
from neme.errors import ConfigError, NemeError

__all__ = [
    "COLUMNS",
    "SuccessReplicates",
    "TrialLogError",
    "canonical_behaviour",
    "read_trials",
    "success_rates",
    "sr_replicates",
    "subject_bootstrap",
    "wilson_interval",
]

COLUMNS: tuple[str, ...] = ("policy", "checkpoint", "subject", "trial", "behaviour", "success")
"""The required columns of a trial log, in their canonical order."""

_KEY = COLUMNS[:-1]
_TRUE = frozenset({"1", "true", "yes"})
_FALSE = frozenset({"0", "false", "no"})
_INT = re.compile(r"[+-]?\d+")
_MAX_LISTED = 10

# The paper's alternative names, besides each behaviour's name and display label.
_PAPER_ALIASES = {
    "handwave": "wave",
    "handshake": "shake",
    "payload reception": "pick",
    "receive payload": "pick",
    "walk with payload": "pick_walk",
    "still with payload": "pick_still",
    "standstill": "still",
}


def _alias_key(text: str) -> str:
    return re.sub(r"[\s_+]+", "", text.strip().lower())


_ALIASES: dict[str, str] = {}
for _b in BEHAVIOURS:
    _ALIASES[_alias_key(_b.name)] = _b.name
    _ALIASES[_alias_key(_b.label)] = _b.name
for _alias, _name in _PAPER_ALIASES.items():
    _ALIASES[_alias_key(_alias)] = _name
_ORDER = {name: i for i, name in enumerate(NAMES)}


class TrialLogError(NemeError, ValueError):
    """A trial log (CSV file or table) that cannot be read: ``path`` and ``lines`` say where."""

    def __init__(self, message: str, path: str | None = None, lines: Sequence[int] = ()):
        super().__init__(message)
        self.path = path
        self.lines = tuple(lines)


@dataclass(frozen=True)
class _Problem:
    line: int
    message: str
    also: tuple[int, ...] = ()


def canonical_behaviour(name: str) -> str:
    """The behaviour name (``"pick_walk"``) for a name or display name (``"Pick + walk"``).

    Example:
        >>> canonical_behaviour("Payload reception"), canonical_behaviour("pick + still")
        ('pick', 'pick_still')

    Matching ignores case, spaces, underscores and ``+``.

    Raises:
        UnknownBehaviourError: naming the known behaviours.
    """
    try:
        return _ALIASES[_alias_key(str(name))]
    except KeyError:
        raise UnknownBehaviourError(
            f"unknown behaviour {name!r}; known behaviours: {', '.join(NAMES)} "
            "(or their display names)"
        ) from None


def _raise(path: str, problems: list[_Problem], what: str) -> None:
    listed = "\n".join(f"  {path}:{p.line}: {p.message}" for p in problems[:_MAX_LISTED])
    more = len(problems) - _MAX_LISTED
    tail = f"\n  ... and {more} more" if more > 0 else ""
    lines = sorted({ln for p in problems for ln in (p.line, *p.also)})
    raise TrialLogError(
        f"{path}: {what} on line(s) {', '.join(map(str, lines[:_MAX_LISTED]))}"
        f"{', ...' if len(lines) > _MAX_LISTED else ''}:\n{listed}{tail}",
        path,
        lines,
    )


def _maybe_int(column: pd.Series) -> pd.Series:
    """Integer dtype when every value is an integer literal, else the strings unchanged."""
    if len(column) and column.map(lambda v: bool(_INT.fullmatch(v))).all():
        return column.astype(np.int64)
    return column


def read_trials(path: str | os.PathLike) -> pd.DataFrame:
    """Read a trial log CSV into a table with one row per trial.

    Example:
        >>> trials = read_trials("trials.csv")    # doctest: +SKIP
        >>> trials.columns[:6].tolist()           # doctest: +SKIP
        ['policy', 'checkpoint', 'subject', 'trial', 'behaviour', 'success']

    Columns: the required ones in canonical order (``behaviour`` as the behaviour's name,
    ``success`` as bool; ``checkpoint``, ``subject`` and ``trial`` as integers when every value
    is one, else strings), then the extra columns as read (strings). Cells are stripped of
    surrounding spaces; blank lines are skipped. ``result.attrs["source"]`` is the file.

    Raises:
        TrialLogError: on missing or repeated columns, rows with the wrong number of fields,
            empty key cells, unknown behaviours, success values other than 1/0, true/false,
            yes/no, or repeated (policy, checkpoint, subject, trial, behaviour) rows; the
            message names the file, the line numbers and the offending values.
    """
    source = os.fspath(path)
    try:
        handle = open(source, newline="", encoding="utf-8-sig")
    except OSError as exc:
        raise TrialLogError(
            f"{source}: cannot open the trial log ({exc.strerror})", source
        ) from exc
    with handle:
        reader = csv.reader(handle)
        header: list[str] | None = None
        header_line = 0
        rows: list[list[str]] = []
        lines: list[int] = []
        problems: list[_Problem] = []
        previous = 0
        try:
            for record in reader:
                start, previous = previous + 1, reader.line_num
                if not any(cell.strip() for cell in record):
                    continue
                if header is None:
                    header, header_line = [c.strip() for c in record], start
                    continue
                if len(record) != len(header):
                    problems.append(
                        _Problem(start, f"{len(record)} fields, the header has {len(header)}")
                    )
                    continue
                rows.append([c.strip() for c in record])
                lines.append(start)
        except csv.Error as exc:
            raise TrialLogError(
                f"{source}:{reader.line_num}: malformed CSV ({exc})", source, [reader.line_num]
            ) from exc
    if header is None:
        raise TrialLogError(
            f"{source}: empty trial log; expected the header {','.join(COLUMNS)}", source
        )
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise TrialLogError(
            f"{source}:{header_line}: header lacks column(s) "
            f"{', '.join(missing)} (header: {','.join(header)}; expected "
            f"{','.join(COLUMNS)} plus any extra columns)",
            source,
            [header_line],
        )
    repeated = sorted({c for c in header if header.count(c) > 1})
    if repeated:
        raise TrialLogError(
            f"{source}:{header_line}: repeated column(s) {', '.join(repeated)}",
            source,
            [header_line],
        )
    if problems:
        _raise(source, problems, "wrong number of fields")

    frame = pd.DataFrame(rows, columns=header)
    line_of = np.asarray(lines, dtype=np.int64)

    for column in _KEY:
        empty = (frame[column] == "").to_numpy()
        problems += [_Problem(int(ln), f"empty {column}") for ln in line_of[empty]]

    behaviour = frame["behaviour"]
    resolved: dict[str, str] = {}
    for value in pd.unique(behaviour):
        if value == "":
            continue
        try:
            resolved[value] = canonical_behaviour(value)
        except UnknownBehaviourError:
            bad = (behaviour == value).to_numpy()
            problems += [
                _Problem(
                    int(ln),
                    f"unknown behaviour {value!r} (known: "
                    f"{', '.join(NAMES)} or their display names)",
                )
                for ln in line_of[bad]
            ]

    lowered = frame["success"].str.lower()
    bad = ~lowered.isin(_TRUE | _FALSE).to_numpy()
    problems += [
        _Problem(int(ln), f"success is {value!r}, expected 1/0, true/false or yes/no")
        for ln, value in zip(line_of[bad], frame["success"].to_numpy()[bad])
    ]
    if problems:
        problems.sort(key=lambda p: p.line)
        _raise(source, problems, "bad values")

    frame["behaviour"] = behaviour.map(resolved)
    frame["success"] = lowered.isin(_TRUE).astype(bool)
    for column in ("checkpoint", "subject", "trial"):
        frame[column] = _maybe_int(frame[column])

    dup = frame.duplicated(list(_KEY), keep=False).to_numpy()
    if dup.any():
        groups = frame.loc[dup, list(_KEY)].assign(_line=line_of[dup])
        for key, group in groups.groupby(list(_KEY), sort=False):
            described = " ".join(f"{c}={v}" for c, v in zip(_KEY, key))
            group_lines = group["_line"].tolist()
            problems.append(
                _Problem(
                    group_lines[0],
                    f"the same trial on lines {', '.join(map(str, group_lines))}: {described}",
                    tuple(group_lines[1:]),
                )
            )
        problems.sort(key=lambda p: p.line)
        _raise(source, problems, "repeated trials")

    extras = [c for c in header if c not in COLUMNS]
    frame = frame[list(COLUMNS) + extras].reset_index(drop=True)
    frame.attrs["source"] = source
    return frame


def wilson_interval(successes, n, confidence: float = 0.95):
    """Wilson score interval of binomial proportions, element-wise (fractions, 0-1).

    Example:
        >>> lo, hi = wilson_interval(7, 10)
        >>> round(float(lo), 4), round(float(hi), 4)
        (0.3968, 0.8922)

    With ``z`` the two-sided normal quantile of ``confidence`` and ``p = successes / n``, the
    bounds are ``(p + z^2/2n -/+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` (no continuity
    correction; the interval of ``scipy.stats.binomtest(...).proportion_ci(method="wilson")``).
    ``successes`` and ``n`` broadcast; where ``n == 0`` both bounds are NaN. Scalars in give
    floats out, arrays give arrays.

    Raises:
        ValueError: for a confidence outside (0, 1), negative counts or ``successes > n``.
    """
    if not 0.0 < confidence < 1.0:
        raise ConfigError(f"confidence must be in (0, 1), got {confidence}")
    k = np.asarray(successes, dtype=np.float64)
    m = np.asarray(n, dtype=np.float64)
    k, m = np.broadcast_arrays(k, m)
    if np.any(m < 0) or np.any(k < 0) or np.any(k > m):
        bad = np.flatnonzero(((m < 0) | (k < 0) | (k > m)).ravel())[0]
        raise ConfigError(
            f"wilson_interval needs 0 <= successes <= n; element {bad} has "
            f"successes={k.ravel()[bad]:g}, n={m.ravel()[bad]:g}"
        )
    z = ndtri(0.5 + confidence / 2.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / m
        denom = 1.0 + z * z / m
        centre = (p + z * z / (2.0 * m)) / denom
        half = z / denom * np.sqrt(p * (1.0 - p) / m + z * z / (4.0 * m * m))
    lo = np.where(m > 0, np.clip(centre - half, 0.0, 1.0), np.nan)
    hi = np.where(m > 0, np.clip(centre + half, 0.0, 1.0), np.nan)
    if lo.ndim == 0:
        return float(lo), float(hi)
    return lo, hi


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, 100.0 * num / np.where(den > 0, den, 1.0), np.nan)


def subject_bootstrap(
    successes, trials, *, n_boot: int = 2000, seed: int | Sequence[int] | np.random.SeedSequence = 0
) -> np.ndarray:
    """Subject-clustered bootstrap replicates of per-class success rates (percent).

    Example:
        >>> s = [[10, 9], [0, 8], [10, 10]]     # successes of 3 subjects (rows) in 2 classes
        >>> n = [[10, 10], [10, 10], [10, 10]]
        >>> subject_bootstrap(s, n, n_boot=4, seed=1).shape
        (4, 2)

    ``successes`` and ``trials`` are (subjects, classes) counts. Each replicate draws as many
    subjects as there are, with replacement, and returns for every class the drawn subjects'
    successes over their trials (NaN when the drawn subjects have no trial of that class). All
    replicates are drawn at once as an (n_boot, subjects) index matrix.

    Raises:
        ValueError: for mismatched or non-2-D counts, no subject, or ``n_boot < 1``.
    """
    s = np.asarray(successes, dtype=np.float64)
    n = np.asarray(trials, dtype=np.float64)
    if s.ndim != 2 or s.shape != n.shape:
        raise ConfigError(
            f"successes and trials must be (subjects, classes) arrays of one shape, "
            f"got {s.shape} and {n.shape}"
        )
    if s.shape[0] == 0:
        raise ConfigError("subject_bootstrap needs at least one subject")
    if int(n_boot) != n_boot or n_boot < 1:
        raise ConfigError(f"n_boot must be a positive integer, got {n_boot}")
    n_boot = int(n_boot)
    n_subjects = s.shape[0]
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n_subjects, size=(n_boot, n_subjects))
    flat = idx + (np.arange(n_boot)[:, None] * n_subjects)
    draws = np.bincount(flat.ravel(), minlength=n_boot * n_subjects)
    draws = draws.reshape(n_boot, n_subjects).astype(np.float64)
    return _ratio(draws @ s, draws @ n)


def _group_seed(seed: int, policy, checkpoint) -> list[int]:
    # One stream per (policy, checkpoint): adding a policy to the log leaves the others alone.
    return [int(seed), zlib.crc32(f"{policy}\x1f{checkpoint}".encode())]


def _resolve_classes(classes: Iterable[str] | None) -> list[str] | None:
    if classes is None:
        return None
    if isinstance(classes, str):
        classes = [classes]
    names = [canonical_behaviour(c) for c in classes]
    if not names:
        raise ConfigError("classes is empty; pass None for every behaviour in the log")
    repeated = sorted({c for c in names if names.count(c) > 1})
    if repeated:
        raise ConfigError(f"classes names {', '.join(repeated)} more than once")
    return sorted(names, key=_ORDER.__getitem__)


def _success_column(trials: pd.DataFrame) -> np.ndarray:
    column = trials["success"]
    if column.dtype == bool:
        return column.to_numpy()
    lowered = column.astype(str).str.strip().str.lower()
    ok = lowered.isin(_TRUE | _FALSE).to_numpy()
    if not ok.all():
        rows = np.flatnonzero(~ok)
        raise TrialLogError(
            f"trials table: success values {column.iloc[rows[:5]].tolist()!r} "
            f"in row(s) {rows[:_MAX_LISTED].tolist()} are not 1/0, true/false "
            "or yes/no",
            trials.attrs.get("source"),
        )
    return lowered.isin(_TRUE).to_numpy()


def success_rates(
    trials: pd.DataFrame,
    *,
    n_boot: int = 2000,
    seed: int = 0,
    confidence: float = 0.95,
    classes: Iterable[str] | None = None,
) -> pd.DataFrame:
    """Success rates per (policy, checkpoint, behaviour) and overall, with intervals.

    Example:
        >>> trials = pd.DataFrame({"policy": "xbg", "checkpoint": 8, "trial": [1, 2, 1, 2],
        ...                        "subject": ["s1", "s1", "s2", "s2"], "behaviour": "wave",
        ...                        "success": [True, True, True, False]})
        >>> rates = success_rates(trials, n_boot=200)
        >>> rates[["behaviour", "successes", "trials", "sr", "subject_std"]].values.tolist()
        [['wave', 3, 4, 75.0, 25.0], ['overall', 3, 4, 75.0, 25.0]]

    One row per behaviour of each (policy, checkpoint), in vocabulary order, then a row with
    ``behaviour == "overall"``; (policy, checkpoint) groups are sorted. Columns:

    - ``successes``, ``trials``: counts (overall: all trials of the included behaviours);
    - ``sr``: percent; overall = mean of the behaviours' SRs (macro); ``sr_pooled``: all
      successes over all trials (equal to ``sr`` on behaviour rows);
    - ``wilson_lo``, ``wilson_hi``: Wilson interval of the pooled counts, percent;
    - ``subjects``: subjects with trials; ``subject_std``: std over those subjects of their own
      SR (overall: of their macro SR over the behaviours they tried), ddof=0, percent;
    - ``boot_lo``, ``boot_hi``: percentile interval of ``n_boot`` subject-clustered bootstrap
      replicates (:func:`subject_bootstrap`); one set of subject draws per (policy, checkpoint)
      is shared by its behaviour rows and its overall row, whose replicate is the macro mean of
      the replicate's behaviour SRs (over the behaviours the drawn subjects tried).

    ``classes`` restricts the behaviours (names or display names) and fixes the macro average
    to exactly them: a listed behaviour without trials in a group gets a row with 0 trials and
    NaN rates, and that group's overall ``sr`` is NaN. Without ``classes``, each group averages
    the behaviours it has trials of. Deterministic for a given ``seed``; each (policy,
    checkpoint) has its own random stream, so its intervals do not depend on the other groups.

    Raises:
        TrialLogError: for a table without the required columns or with bad success values.
        UnknownBehaviourError: for a behaviour (in the table or in ``classes``) not in the
            vocabulary.
        ValueError: for ``n_boot < 1`` or a confidence outside (0, 1).
    """
    needed = ["policy", "checkpoint", "subject", "behaviour", "success"]
    missing = [c for c in needed if c not in trials.columns]
    if missing:
        raise TrialLogError(
            f"trials table lacks column(s) {', '.join(missing)} "
            f"(has {', '.join(map(str, trials.columns))})",
            trials.attrs.get("source"),
        )
    if not 0.0 < confidence < 1.0:
        raise ConfigError(f"confidence must be in (0, 1), got {confidence}")
    if int(n_boot) != n_boot or n_boot < 1:
        raise ConfigError(f"n_boot must be a positive integer, got {n_boot}")
    wanted = _resolve_classes(classes)

    success = _success_column(trials)
    behaviour = trials["behaviour"].map(
        {v: canonical_behaviour(v) for v in pd.unique(trials["behaviour"])}
    )
    data = pd.DataFrame(
        {
            "policy": trials["policy"].to_numpy(),
            "checkpoint": trials["checkpoint"].to_numpy(),
            "subject": trials["subject"].to_numpy(),
            "behaviour": behaviour.to_numpy(),
            "success": success.astype(np.float64),
        }
    )
    alpha = 100.0 * (1.0 - confidence) / 2.0
    out: list[dict] = []
    for (policy, checkpoint), group in data.groupby(["policy", "checkpoint"], sort=True):
        if wanted is None:
            names = sorted(pd.unique(group["behaviour"]), key=_ORDER.__getitem__)
        else:
            names = wanted
            group = group[group["behaviour"].isin(names)]
        subject_codes, subjects = pd.factorize(group["subject"], sort=True)
        class_codes = group["behaviour"].map({c: i for i, c in enumerate(names)}).to_numpy()
        n_subjects, n_classes = max(len(subjects), 1), len(names)
        s = np.zeros((n_subjects, n_classes))
        n = np.zeros((n_subjects, n_classes))
        np.add.at(s, (subject_codes, class_codes), group["success"].to_numpy())
        np.add.at(n, (subject_codes, class_codes), 1.0)

        k_c, n_c = s.sum(axis=0), n.sum(axis=0)
        sr_c = _ratio(k_c, n_c)
        per_subject = _ratio(s, n)  # (subjects, classes)
        boot = subject_bootstrap(s, n, n_boot=n_boot, seed=_group_seed(seed, policy, checkpoint))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices -> NaN
            std_c = np.nanstd(per_subject, axis=0)
            lo_c, hi_c = np.nanpercentile(boot, [alpha, 100.0 - alpha], axis=0)
            complete = bool(np.all(n_c > 0))
            macro = float(np.mean(sr_c)) if complete else np.nan
            subject_macro = np.nanmean(per_subject, axis=1)
            overall_std = float(np.nanstd(subject_macro)) if complete else np.nan
            if complete:
                boot_overall = np.nanmean(boot, axis=1)
                overall_lo, overall_hi = np.nanpercentile(boot_overall, [alpha, 100.0 - alpha])
            else:
                overall_lo = overall_hi = np.nan
        w_lo, w_hi = wilson_interval(k_c, n_c, confidence)
        for i, name in enumerate(names):
            out.append(
                {
                    "policy": policy,
                    "checkpoint": checkpoint,
                    "behaviour": name,
                    "successes": int(k_c[i]),
                    "trials": int(n_c[i]),
                    "sr": sr_c[i],
                    "sr_pooled": sr_c[i],
                    "wilson_lo": 100.0 * w_lo[i],
                    "wilson_hi": 100.0 * w_hi[i],
                    "subjects": int((n[:, i] > 0).sum()),
                    "subject_std": std_c[i],
                    "boot_lo": lo_c[i],
                    "boot_hi": hi_c[i],
                }
            )
        k_all, n_all = float(k_c.sum()), float(n_c.sum())
        pooled_lo, pooled_hi = wilson_interval(k_all, n_all, confidence)
        out.append(
            {
                "policy": policy,
                "checkpoint": checkpoint,
                "behaviour": "overall",
                "successes": int(k_all),
                "trials": int(n_all),
                "sr": macro,
                "sr_pooled": float(_ratio(np.array(k_all), np.array(n_all))),
                "wilson_lo": 100.0 * pooled_lo,
                "wilson_hi": 100.0 * pooled_hi,
                "subjects": int((n.sum(axis=1) > 0).sum()),
                "subject_std": overall_std,
                "boot_lo": float(overall_lo),
                "boot_hi": float(overall_hi),
            }
        )
    columns = [
        "policy",
        "checkpoint",
        "behaviour",
        "successes",
        "trials",
        "sr",
        "sr_pooled",
        "wilson_lo",
        "wilson_hi",
        "subjects",
        "subject_std",
        "boot_lo",
        "boot_hi",
    ]
    result = pd.DataFrame(out, columns=columns)
    for column in columns[3:]:
        dtype = np.int64 if column in ("successes", "trials", "subjects") else np.float64
        result[column] = result[column].astype(dtype)
    return result


@dataclass(frozen=True)
class SuccessReplicates:
    """Bootstrap replicates of one policy's overall SR per checkpoint (:func:`sr_replicates`).

    Attributes:
        checkpoints: the checkpoints, in the log's sorted order.
        sr: (C,) the overall SR of each (the macro mean of its behaviours' pooled rates, percent:
            ``success_rates``' ``sr`` of the overall row).
        replicates: (n_boot, C) the same SR recomputed on each bootstrap replicate.
        paired: the checkpoints share their trial draws (every checkpoint has the same trials of
            every subject and behaviour, as on the bench, where trial ``k`` of a subject is the
            same scenario for every checkpoint).
    """

    checkpoints: tuple
    sr: np.ndarray
    replicates: np.ndarray
    paired: bool


def sr_replicates(
    trials: pd.DataFrame,
    *,
    classes: Iterable[str] | None = None,
    n_boot: int = 2000,
    seed: int = 0,
) -> SuccessReplicates:
    """Replicates of every checkpoint's overall SR that resample subjects and trials together.

    Example:
        >>> t = pd.DataFrame({"policy": "p", "checkpoint": [1, 1, 2, 2], "subject": ["a", "b"] * 2,
        ...                   "trial": 1, "behaviour": "wave", "success": [1, 0, 1, 1]})
        >>> r = sr_replicates(t, n_boot=500)
        >>> r.sr.tolist(), r.replicates.shape, r.paired
        ([50.0, 100.0], (500, 2), True)

    Each replicate draws the subjects with replacement, once for all checkpoints (the same people
    tried every checkpoint), and, within every drawn subject and behaviour, that subject's trials
    with replacement (the trial-to-trial noise of a success rate); a subject drawn twice brings two
    independent trial draws. Checkpoints with the same trials of a (subject, behaviour) share the
    trial draws (paired: on the bench the same trial is the same scenario); otherwise each
    checkpoint draws its own. The SR of a replicate is recomputed as :func:`success_rates` does
    (pooled per behaviour, macro over behaviours; behaviours the drawn subjects never tried are
    left out of the mean). ``trials`` holds one policy (:func:`read_trials`'s columns).

    Raises:
        TrialLogError: missing columns or more than one policy. ConfigError: bad ``n_boot``.
    """
    needed = ["policy", "checkpoint", "subject", "trial", "behaviour", "success"]
    missing = [c for c in needed if c not in trials.columns]
    if missing:
        raise TrialLogError(f"trials table lacks column(s) {', '.join(missing)}")
    policies = pd.unique(trials["policy"])
    if len(policies) != 1:
        raise TrialLogError(
            f"sr_replicates takes the trials of one policy, got {len(policies)}: "
            f"{', '.join(map(str, policies[:5]))}"
        )
    if int(n_boot) != n_boot or n_boot < 1:
        raise ConfigError(f"n_boot must be a positive integer, got {n_boot}")
    n_boot = int(n_boot)
    behaviour = trials["behaviour"].map(
        {v: canonical_behaviour(v) for v in pd.unique(trials["behaviour"])}
    )
    data = trials.assign(behaviour=behaviour, success=_success_column(trials).astype(float))
    wanted = _resolve_classes(classes)
    if wanted is not None:
        data = data[data["behaviour"].isin(wanted)]
    names = wanted or sorted(pd.unique(data["behaviour"]), key=_ORDER.__getitem__)
    checkpoints = tuple(sorted(pd.unique(data["checkpoint"])))
    subjects = sorted(pd.unique(data["subject"]), key=str)
    c_of = {c: i for i, c in enumerate(checkpoints)}
    s_of = {s: i for i, s in enumerate(subjects)}
    b_of = {b: i for i, b in enumerate(names)}
    n_c, n_s, n_b = len(checkpoints), len(subjects), len(names)

    rng = np.random.default_rng(seed)
    draws = rng.integers(0, max(n_s, 1), size=(n_boot, n_s))
    times = np.stack([np.bincount(d, minlength=n_s) for d in draws]) if n_s else draws
    # weighted successes and trials per (replicate, checkpoint, behaviour)
    k = np.zeros((n_boot, n_c, n_b))
    n = np.zeros((n_boot, n_c, n_b))
    k0 = np.zeros((n_c, n_b))
    n0 = np.zeros((n_c, n_b))
    shared: dict[tuple, np.ndarray] = {}
    paired = True
    cells = data.groupby(["subject", "behaviour", "checkpoint"], sort=True)
    keys_of = {g: tuple(map(str, df["trial"])) for g, df in cells}
    for (subject, b, ck), df in cells:
        s, c, j = s_of[subject], c_of[ck], b_of[b]
        x = df["success"].to_numpy()
        trial_keys = keys_of[(subject, b, ck)]
        same = all(keys_of.get((subject, b, o)) == trial_keys for o in checkpoints)
        paired &= same
        cache = (subject, b, trial_keys) if same else (subject, b, trial_keys, ck)
        if cache not in shared:
            m = len(x)
            shared[cache] = rng.multinomial(times[:, s] * m, np.full(m, 1.0 / m))
        w = shared[cache]  # (n_boot, trials) how often each trial is drawn
        k[:, c, j] += w @ x
        n[:, c, j] += w.sum(axis=1)
        k0[c, j] += x.sum()
        n0[c, j] += len(x)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        point = np.nanmean(_ratio(k0, n0), axis=-1)
        reps = np.nanmean(_ratio(k, n), axis=-1)
    return SuccessReplicates(checkpoints, point, reps, bool(paired))
