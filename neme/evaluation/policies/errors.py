"""The errors of the behaviour-cloning policies: one to catch them all, one for a taken folder.

Example:
    >>> from neme.evaluation.policies.errors import PolicyError, PolicyExistsError
    >>> from neme.io import rollouts
    >>> issubclass(PolicyError, rollouts.PolicyError), issubclass(PolicyExistsError, FileExistsError)
    (True, True)
"""

from __future__ import annotations

from neme.io import rollouts as _rollouts

__all__ = ["PolicyError", "PolicyExistsError"]


class PolicyError(_rollouts.PolicyError):
    """A policy that cannot be trained, loaded or rolled out as asked; the message says why.

    A subclass of :class:`neme.io.rollouts.PolicyError` (a malformed policy folder), so one
    ``except`` catches both."""


class PolicyExistsError(PolicyError, FileExistsError):
    """A policy folder already holds a policy and overwriting was not asked for."""
