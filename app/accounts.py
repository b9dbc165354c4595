"""Who may log in, with which role, and how fast wrong passwords are let through.

Example:
    >>> from app.accounts import Accounts, hash_password
    >>> line = "eve:" + hash_password("s3cret", n=2**10) + ":viewer"
    >>> accounts = Accounts.parse(lines=[("--auth", "ana:secret"), ("users.txt:1", line)])
    >>> accounts.check("eve", "s3cret"), accounts.check("eve", "guess"), accounts.role("eve")
    (True, False, 'viewer')
    >>> accounts.role("ana")
    'annotator'

**Accounts** come from ``--auth USER:PASS`` and ``--auth-file FILE`` lines (``#`` comments):
``USER:SECRET`` or ``USER:SECRET:ROLE``, where SECRET is a password as typed or, better, a
hash made by ``neme app-user`` (:func:`hash_password`: scrypt, ``scrypt$N$r$p$salt$hash``,
the salt and hash in base64), and ROLE is ``annotator`` (the default: edits labels) or
``viewer`` (sees everything, edits nothing: for demos to stakeholders). A plain password that
itself ends with ``:annotator`` or ``:viewer`` must be given with its role.

**Throttling** (:class:`LoginThrottle`): after :data:`FREE_FAILURES` wrong logins from one
client or for one user name within :data:`WINDOW_S`, each further attempt waits twice as long
as the last (1 s, 2 s, 4 s ... at most :data:`MAX_WAIT_S`), answered 429 with ``Retry-After``
before the password is even checked; every refusal is logged. A right login clears its user's
failures (not the client's).
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import logging
import os
import secrets
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from neme.errors import NemeError

log = logging.getLogger(__name__)

ROLES = ("annotator", "viewer")
FREE_FAILURES = 5
WINDOW_S = 600.0
MAX_WAIT_S = 900.0


class AccountError(NemeError, ValueError):
    """A bad ``--auth`` / ``--auth-file`` line (its place is named), or a bad hash."""


def hash_password(password: str, *, n: int = 2**14, r: int = 8, p: int = 1) -> str:
    """``scrypt$N$r$p$salt$hash`` of ``password`` with a fresh random salt."""
    salt = secrets.token_bytes(16)
    digest = hashlib.scrypt(password.encode(), salt=salt, n=n, r=r, p=p, maxmem=2**26, dklen=32)
    b64 = base64.b64encode
    return f"scrypt${n}${r}${p}${b64(salt).decode()}${b64(digest).decode()}"


def _verify(secret: str, password: str) -> bool:
    if not secret.startswith("scrypt$"):
        return hmac.compare_digest(secret.encode(), password.encode())
    try:
        _, n, r, p, salt, digest = secret.split("$")
        want = base64.b64decode(digest, validate=True)
        got = hashlib.scrypt(password.encode(), salt=base64.b64decode(salt, validate=True),
                             n=int(n), r=int(r), p=int(p), maxmem=2**26, dklen=len(want))  # fmt: skip
    except (ValueError, TypeError):
        return False
    return hmac.compare_digest(got, want)


@dataclass(frozen=True)
class Account:
    user: str
    secret: str = field(repr=False)
    role: str = "annotator"


class Accounts:
    """The users who may log in (see the module docstring)."""

    def __init__(self, accounts: Iterable[Account]) -> None:
        self._by_user = {a.user: a for a in accounts}
        self._dummy: str | None = None  # a hash to check unknown users against

    @classmethod
    def parse(
        cls,
        spec: str | None = None,
        file: str | os.PathLike | None = None,
        *,
        lines: Iterable[tuple[str, str]] = (),
    ) -> Accounts | None:
        """From ``--auth`` (``spec``), ``--auth-file`` and/or ``(place, line)`` pairs; None
        when there is no account (no login)."""
        todo = list(lines)
        if spec:
            todo.append(("--auth", spec))
        if file:
            path = Path(file)
            if not path.is_file():
                raise AccountError(f"auth file {path} does not exist")
            for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if line.strip() and not line.lstrip().startswith("#"):
                    todo.append((f"{path}:{k}", line.strip()))
        out = []
        for where, text in todo:
            user, sep, rest = text.partition(":")
            role = "annotator"
            head, colon, last = rest.rpartition(":")
            if colon and last in ROLES:
                rest, role = head, last
            if not sep or not user.strip() or not rest:
                raise AccountError(f"{where}: expected USER:PASSWORD[:ROLE], got {text[:40]!r}")
            if rest.startswith("scrypt$") and rest.count("$") != 5:
                raise AccountError(f"{where}: a scrypt hash has 6 fields: scrypt$N$r$p$salt$hash")
            out.append(Account(user.strip(), rest, role))
        return cls(out) if out else None

    def __len__(self) -> int:
        return len(self._by_user)

    def check(self, user: str, password: str) -> bool:
        """Whether ``password`` is ``user``'s (time does not tell unknown users apart)."""
        account = self._by_user.get(user)
        if account is None:
            if self._dummy is None:
                self._dummy = hash_password(secrets.token_hex(8))
            _verify(self._dummy, password)  # as slow as a hashed user's check
            return False
        return _verify(account.secret, password)

    def role(self, user: str | None) -> str:
        """``annotator`` or ``viewer``; an unknown (or no) user is a viewer."""
        account = self._by_user.get(user or "")
        return account.role if account is not None else "viewer"


class LoginThrottle:
    """Backs off repeated wrong logins per client and per user name (module docstring)."""

    def __init__(self, free: int = FREE_FAILURES, window_s: float = WINDOW_S,
                 max_wait_s: float = MAX_WAIT_S, clock=time.monotonic) -> None:  # fmt: skip
        self.free, self.window_s, self.max_wait_s, self.clock = free, window_s, max_wait_s, clock
        self._failures: dict[str, list[float]] = {}
        self._lock = threading.Lock()

    def _recent(self, key: str, now: float) -> list[float]:
        times = [t for t in self._failures.get(key, []) if now - t < self.window_s]
        self._failures[key] = times
        return times

    def wait_s(self, client: str, user: str) -> float:
        """Seconds before another attempt from ``client`` for ``user`` is let through (0: now)."""
        now = self.clock()
        with self._lock:
            wait = 0.0
            for key in (f"client:{client}", f"user:{user}"):
                times = self._recent(key, now)
                extra = len(times) - self.free
                if extra >= 0:
                    wait = max(wait, times[-1] + min(2.0**extra, self.max_wait_s) - now)
            return max(wait, 0.0)

    def record(self, client: str, user: str, ok: bool) -> None:
        now = self.clock()
        with self._lock:
            if ok:
                self._failures.pop(f"user:{user}", None)
                return
            for key in (f"client:{client}", f"user:{user}"):
                self._recent(key, now).append(now)
