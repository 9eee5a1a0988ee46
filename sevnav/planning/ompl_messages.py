"""OMPL's own messages during a solve, routed into Python logging.

OMPL prints its messages itself: informational ones on stdout (where a command's results go),
errors on stderr, none of it through Python. While :func:`ompl_messages` is active they go to a
temporary file instead (the bindings offer no Python handler), and afterwards into the given
logger: with the logger enabled for DEBUG (the command line's ``-v``) OMPL logs everything and
each message becomes a DEBUG record; otherwise OMPL logs errors only, which become WARNING
records. The previous OMPL log level and output handler are restored, so the process is left as
it was.
"""

from __future__ import annotations

import contextlib
import logging
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from ompl import util as ou

__all__ = ["ompl_messages", "parse_messages", "quiet_level"]

_KINDS = ("Debug:", "Info:", "Warning:", "Error:")


def quiet_level(logger: logging.Logger) -> bool:
    """Whether OMPL runs quietly (errors only) for ``logger``: it is not enabled for DEBUG."""
    return not logger.isEnabledFor(logging.DEBUG)


def parse_messages(text: str) -> list[tuple[str, str]]:
    r"""``(kind, message)`` pairs of OMPL's log text; indented lines continue a message.

    Example:
        >>> parse_messages("Info:    RRTstar: Started\nError:   bad\n         at line 79\n")
        [('Info', 'RRTstar: Started'), ('Error', 'bad (at line 79)')]
    """
    out: list[tuple[str, str]] = []
    for line in text.splitlines():
        kind = next((k for k in _KINDS if line.startswith(k)), None)
        if kind is not None:
            out.append((kind[:-1], line[len(kind) :].strip()))
        elif line.strip() and out:
            out[-1] = (out[-1][0], f"{out[-1][1]} ({line.strip()})")
    return out


@contextlib.contextmanager
def ompl_messages(logger: logging.Logger) -> Iterator[None]:
    """Collect OMPL's messages while the block runs and log them to ``logger`` after it.

    Args:
        logger: Where the messages go: all of them at DEBUG when it is enabled for DEBUG,
            else OMPL's errors at WARNING.
    """
    quiet = quiet_level(logger)
    level = ou.getLogLevel()
    fd, name = tempfile.mkstemp(prefix="sevnav-ompl-", suffix=".log")
    os.close(fd)
    handler = ou.OutputHandlerFile(name)
    ou.useOutputHandler(handler)
    ou.setLogLevel(ou.LOG_ERROR if quiet else ou.LOG_DEBUG)
    try:
        yield
    finally:
        ou.setLogLevel(level)
        ou.restorePreviousOutputHandler()
        del handler  # closes the file, flushing OMPL's buffer
        path = Path(name)
        try:
            text = path.read_text(encoding="utf-8", errors="replace")
        finally:
            path.unlink(missing_ok=True)
        for kind, message in parse_messages(text):
            logger.log(logging.WARNING if quiet else logging.DEBUG, "OMPL %s: %s", kind, message)
