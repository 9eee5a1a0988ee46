"""What C libraries print while they decode: caught, so it becomes our error or a debug line.

libjpeg reports a damaged JPEG ("Corrupt JPEG data: 12 extraneous bytes before marker 0xd9",
"Premature end of JPEG file") only as a warning printed on the process's standard error, and then
returns an image that is partly garbage; libpng, OpenCV's own log and FFmpeg ("moov atom not
found") print there too. :func:`native_messages` points file descriptor 2 at a temporary file for
the duration of one native call and hands back the lines written meanwhile, so the caller can turn
a damaged frame into an :class:`~sevnav.errors.InputError` and log the rest at debug level (shown
with ``-v``); nothing reaches the user's terminal beside the one line of the error.

The redirection is scoped to the ``with`` block and serialised by a lock; the process's standard
error is restored before the block returns, also on an exception. A line another thread writes
to standard error during the block is caught with the rest and logged at debug level.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import tempfile
import threading
from collections.abc import Iterator

__all__ = ["JPEG_DAMAGE", "native_messages"]

JPEG_DAMAGE = (
    "Corrupt JPEG data",
    "Premature end of JPEG file",
    "Inconsistent progression sequence",
    "Invalid SOS parameters",
    "JPEG datastream contains no image",
)
"""Beginnings of libjpeg's warnings that mean the decoded pixels are not (all) the file's."""

_LOCK = threading.RLock()  # re-entrant: a nested block catches into the outer one's file
_log = logging.getLogger(__name__)


@contextlib.contextmanager
def native_messages(what: str = "native code") -> Iterator[list[str]]:
    """Catch what is written on file descriptor 2 inside the block.

    Args:
        what: What runs in the block, for the debug log (``"decoding frame.jpg"``).

    Yields:
        A list that holds the caught lines (stripped, empty ones dropped) once the block ends.

    Example:
        >>> with native_messages("decoding a frame") as lines:
        ...     pass
        >>> lines
        []
    """
    lines: list[str] = []
    with _LOCK, contextlib.ExitStack() as stack:
        try:
            saved = os.dup(2)
        except OSError:  # no standard error to redirect: nothing can reach the user either
            yield lines
            return
        stack.callback(os.close, saved)
        sink = stack.enter_context(tempfile.TemporaryFile())
        with contextlib.suppress(ValueError, OSError):
            sys.stderr.flush()
        os.dup2(sink.fileno(), 2)
        try:
            yield lines
        finally:
            with contextlib.suppress(ValueError, OSError):
                sys.stderr.flush()
            os.dup2(saved, 2)
            sink.seek(0)
            text = sink.read().decode("utf-8", errors="replace")
            lines.extend(line.strip() for line in text.splitlines() if line.strip())
            for line in lines:
                _log.debug("%s: %s", what, line)
