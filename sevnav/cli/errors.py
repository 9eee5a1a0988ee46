"""Exit codes of every command, and the guard that maps exceptions to them.

======  ==========================================================================================
code    meaning
======  ==========================================================================================
0       success
1       the job ran but has no result (no path found; training diverged); its files are written
2       bad input or a failing environment: a bad option or value, an unreadable, oversized or
        missing file, a full disk, no permission, out of memory — one line on stderr naming the
        input or path, never a traceback
3       an internal error (a bug): a one-line summary; ``-v`` adds the traceback
130     interrupted (Ctrl-C)
======  ==========================================================================================
"""

from __future__ import annotations

import logging
import sys
import traceback
from collections.abc import Callable

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_NO_PATH",
    "EXIT_NO_RESULT",
    "EXIT_OK",
    "error_line",
    "run_guarded",
    "setup_logging",
    "setup_output",
]

EXIT_OK = 0
EXIT_NO_RESULT = 1
EXIT_NO_PATH = EXIT_NO_RESULT
"""No path found: the planning case of :data:`EXIT_NO_RESULT`."""
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130

_verbose_requested = False

BAD_INPUT_ERRORS: tuple[type[BaseException], ...] = (
    ValueError,  # sevnav.errors.InputError and the builtin parsers' errors
    KeyError,  # unknown names (dataset, planner, ...)
    OSError,  # missing, unreadable or unwritable files, full disk, permission, a file as folder
    OverflowError,  # a value too large to represent (e.g. an infinite size in a file)
    MemoryError,  # an input too large for this machine
)
"""Exceptions that mean bad input or a failing environment (exit code 2)."""


def error_line(exc: BaseException) -> str:
    """One line describing a bad-input exception, naming the file for OS errors."""
    if isinstance(exc, OSError) and exc.strerror and exc.filename is not None:
        where = str(exc.filename)
        if exc.filename2 is not None:
            where += f" -> {exc.filename2}"
        text = f"{where}: {exc.strerror}"
    elif isinstance(exc, KeyError) and exc.args:
        text = str(exc.args[0])
    elif isinstance(exc, MemoryError):
        detail = str(exc)
        text = "out of memory" + (f" ({detail})" if detail else "") + ": the input is too large"
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def run_guarded(prog: str, fn: Callable[[], int], *, verbose: bool = False) -> int:
    """Run ``fn`` and map what it raises to the exit codes of the module docstring.

    Args:
        prog: Program name for the messages (``"sevnav train"``).
        fn: The command; returns its exit code (0 or 1).
        verbose: Print the traceback of an internal error.

    Returns:
        ``fn``'s exit code, 2 for :data:`BAD_INPUT_ERRORS`, 3 for any other exception, 130 on
        Ctrl-C. Every message is one line on stderr (an internal error's traceback follows it
        with ``verbose``).
    """
    try:
        return fn()
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BAD_INPUT_ERRORS as exc:
        print(f"{prog}: error: {error_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # noqa: BLE001 - the last resort: a bug
        summary = " ".join(str(exc).split())
        hint = "" if verbose else " (run with -v for the traceback)"
        print(
            f"{prog}: internal error (a bug): {type(exc).__name__}: {summary}{hint}",
            file=sys.stderr,
        )
        if verbose:
            traceback.print_exception(exc, file=sys.stderr)
        return EXIT_INTERNAL


def setup_output() -> None:
    r"""Let stdout and stderr print any character, whatever the locale's encoding.

    Files are always written in UTF-8 (``sevnav.files``); a terminal whose encoding lacks a
    character (an ASCII or cp1252 locale) shows it as a ``\u`` escape instead of failing.
    """
    for stream in (sys.stdout, sys.stderr):
        encoding = (getattr(stream, "encoding", None) or "").lower().replace("-", "")
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None and encoding != "utf8":
            reconfigure(errors="backslashreplace")


def setup_logging(verbose: bool | None = None) -> None:
    """Log to stderr (results go to stdout or files); quiet the libraries unless ``verbose``.

    The command line's one runtime-wide logging setup: the root logger at INFO, sevnav's own
    loggers at DEBUG with ``verbose``; OpenCV's own log at ERROR (WARNING with ``verbose``), so
    its known benign warnings stay hidden. OMPL's messages go into ``sevnav.planning``'s log
    (``sevnav.planning.ompl_messages``): at DEBUG, so ``verbose`` shows them.

    Args:
        verbose: Debug logging and the libraries' messages; ``None`` keeps what the last call
            with a value chose (a subcommand's own call keeps the command line's ``-v``).
    """
    global _verbose_requested
    if verbose is not None:
        _verbose_requested = bool(verbose)
    verbose = _verbose_requested
    logging.basicConfig(
        level=logging.INFO, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr
    )
    logging.getLogger("sevnav").setLevel(logging.DEBUG if verbose else logging.INFO)
    try:
        import cv2
    except ImportError:  # pragma: no cover - a dependency; only the grid planner needs none
        return
    levels = cv2.utils.logging  # OpenCV prints INFO and DEBUG on stdout: never those
    levels.setLogLevel(levels.LOG_LEVEL_WARNING if verbose else levels.LOG_LEVEL_ERROR)
