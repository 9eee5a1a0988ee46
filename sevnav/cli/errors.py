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
143     terminated (SIGTERM): partial outputs are removed as on Ctrl-C
======  ==========================================================================================

A run that fails on bad input prints exactly its one error line: log records (and the Python
warnings numpy or torch raise, routed into the log) are held back for the first
:data:`HOLD_S` seconds of a command and dropped when it exits 2; they are written when it ends
otherwise, or as soon as it has run longer. ``-v`` writes every record at once.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from typing import NoReturn

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_TERMINATED",
    "EXIT_NO_PATH",
    "EXIT_NO_RESULT",
    "EXIT_OK",
    "HOLD_S",
    "OneLineParser",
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
EXIT_TERMINATED = 128 + signal.SIGTERM

HOLD_S = 10.0
"""Seconds a command's log records are held back (module docstring)."""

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


class OneLineParser(argparse.ArgumentParser):
    """argparse whose errors are one line on stderr (no usage block) and exit code 2.

    Subcommand parsers made by ``add_subparsers`` are of the same class, so they inherit it.
    """

    def error(self, message: str) -> NoReturn:
        """Print ``PROG: error: MESSAGE (see PROG --help)`` and exit 2."""
        text = " ".join(message.split())
        print(f"{self.prog}: error: {text} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


class _HeldHandler(logging.Handler):
    """Writes records to the current ``sys.stderr``; holds them while a command is young."""

    def __init__(self) -> None:
        super().__init__()
        self.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        self.held: list[logging.LogRecord] = []
        self.hold_until = 0.0  # monotonic time; 0: not holding

    def emit(self, record: logging.LogRecord) -> None:
        if self.hold_until and not _verbose_requested and time.monotonic() < self.hold_until:
            self.held.append(record)
            return
        self.let_go(keep=True)
        self._write(record)

    def _write(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(self.format(record) + "\n")
            sys.stderr.flush()
        except Exception:  # noqa: BLE001 - logging must never raise
            self.handleError(record)

    def let_go(self, *, keep: bool) -> None:
        """Stop holding; write the held records (``keep``) or drop them."""
        with self.lock or contextlib.nullcontext():  # records may come from other threads
            held, self.held, self.hold_until = self.held, [], 0.0
            for record in held if keep else ():
                self._write(record)


_handler = _HeldHandler()


class _Terminated(BaseException):
    """Raised in the main thread on SIGTERM, so cleanups run as on Ctrl-C."""


_sigterm_owner = 0
"""Process that installed :func:`_terminate` (a forked child inherits the handler)."""


def _terminate(signum: int, frame: object) -> None:
    if os.getpid() != _sigterm_owner:  # a forked child (a data-loader worker): die as usual
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
        return
    raise _Terminated


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While the block runs (in the main thread), SIGTERM raises :class:`_Terminated`."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    global _sigterm_owner
    _sigterm_owner = os.getpid()
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_guarded(prog: str, fn: Callable[[], int], *, verbose: bool = False) -> int:
    """Run ``fn`` and map what it raises to the exit codes of the module docstring.

    Args:
        prog: Program name for the messages (``"sevnav train"``).
        fn: The command; returns its exit code (0 or 1).
        verbose: Print the traceback of an internal error.

    Returns:
        ``fn``'s exit code, 2 for :data:`BAD_INPUT_ERRORS`, 3 for any other exception, 130 on
        Ctrl-C, 143 on SIGTERM (which raises in ``fn`` like Ctrl-C, so its cleanups run).
        Every message is one line on stderr (an internal error's traceback follows it with
        ``verbose``).
    """
    _handler.hold_until = time.monotonic() + HOLD_S
    try:
        with _sigterm_raises():
            code = fn()
        _handler.let_go(keep=True)
        return code
    except KeyboardInterrupt:
        _handler.let_go(keep=True)
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except _Terminated:
        _handler.let_go(keep=True)
        print(f"{prog}: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except BAD_INPUT_ERRORS as exc:
        _handler.let_go(keep=False)  # the one line, not what led to it
        print(f"{prog}: error: {error_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # noqa: BLE001 - the last resort: a bug
        _handler.let_go(keep=True)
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
    (``sevnav.planning.ompl_messages``): at DEBUG, so ``verbose`` shows them. Python warnings
    (numpy's, torch's) go into the log as ``py.warnings``, shown only with ``verbose``. Records
    are written to stderr by a handler that holds them back while a command is young (module
    docstring); a root logger that already has handlers (an embedding program's, pytest's)
    keeps them and gets none.

    Args:
        verbose: Debug logging and the libraries' messages; ``None`` keeps what the last call
            with a value chose (a subcommand's own call keeps the command line's ``-v``).
    """
    global _verbose_requested
    if verbose is not None:
        _verbose_requested = bool(verbose)
    verbose = _verbose_requested
    root = logging.getLogger()
    if not root.handlers:
        root.addHandler(_handler)
        root.setLevel(logging.INFO)
    logging.getLogger("sevnav").setLevel(logging.DEBUG if verbose else logging.INFO)
    logging.captureWarnings(True)
    logging.getLogger("py.warnings").setLevel(logging.WARNING if verbose else logging.CRITICAL)
    try:
        import cv2
    except ImportError:  # pragma: no cover - a dependency; only the grid planner needs none
        return
    levels = cv2.utils.logging  # OpenCV prints INFO and DEBUG on stdout: never those
    levels.setLogLevel(levels.LOG_LEVEL_WARNING if verbose else levels.LOG_LEVEL_ERROR)
