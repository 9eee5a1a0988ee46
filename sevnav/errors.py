"""The one input-error type of sevnav (imports nothing of ours, so every part may use it).

Bad input — a value, option or file content that does not meet what sevnav expects — raises
:class:`InputError` with a message that says what was expected and what came. Missing or
unreadable files raise the builtin file errors (``FileNotFoundError``, ``PermissionError``, ...).
The command line turns both into one line on stderr and exit code 2; anything else reaching it is
a bug (exit code 3).
"""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad input: the message names the input and says what was expected and what came.

    A subclass of ``ValueError``, so ``except ValueError`` keeps catching it.

    Example:
        >>> try:
        ...     raise InputError("--seed must be an integer in [0, 4294967295], got -1")
        ... except ValueError as exc:
        ...     print(exc)
        --seed must be an integer in [0, 4294967295], got -1
    """
