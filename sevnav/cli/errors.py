"""Turn bad input into a one-line message and exit code 2, never a traceback."""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable

__all__ = ["EXIT_BAD_INPUT", "EXIT_NO_PATH", "EXIT_OK", "run_guarded"]

EXIT_OK = 0
EXIT_NO_PATH = 1
EXIT_BAD_INPUT = 2


def run_guarded(prog: str, fn: Callable[[], int]) -> int:
    """Run ``fn`` and map bad-input exceptions to exit code 2 with a one-line message on stderr.

    ``ValueError``, ``FileNotFoundError``, ``IsADirectoryError``, ``NotADirectoryError``,
    ``PermissionError`` and ``KeyError`` (unknown names) are bad input. Anything else is a bug
    and propagates.
    """
    try:
        return fn()
    except (
        ValueError,
        FileNotFoundError,
        IsADirectoryError,
        NotADirectoryError,
        PermissionError,
        KeyError,
    ) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        text = " ".join(str(message).split())
        print(f"{prog}: error: {text}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


def setup_logging(verbose: bool = False) -> None:
    """Log to stderr (results go to stdout or files)."""
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
