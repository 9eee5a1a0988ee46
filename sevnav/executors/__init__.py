"""Executors: one way to run chunks of independent work, on local processes or a Ray cluster.

``sevnav benchmark``, ``sevnav evaluate`` and ``sevnav predict`` cut their work into chunks
(episodes or frames), hand them to an :class:`Executor` and consume the results as they come
back, on the driver, which alone writes the outputs. Two backends share the interface:

* ``local`` (:class:`~sevnav.executors.local.LocalExecutor`): in this process for one worker,
  else a pool of spawned worker processes that end with the driver, even after ``kill -9``;
* ``ray`` (:class:`~sevnav.executors.ray_backend.RayExecutor`): Ray tasks on a cluster (the
  optional extra ``ray``): a local one bound to 127.0.0.1 started and shut down with the
  command, or an existing one (``address``, ``"auto"`` for the one ``ray start`` made).

Each worker process builds its context (an environment, a model) once per run by calling the
picklable ``setup``; files the workers need (model weights) travel once per worker through
:meth:`Executor.ship_file`. A chunk whose worker dies is run again, whole: its results are
never half-delivered, so no row is lost or written twice.

This package imports nothing of sevnav but the error type, so every part may use it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

from sevnav.errors import InputError

__all__ = [
    "EXECUTORS",
    "Executor",
    "ShippedFile",
    "chunked",
    "open_executor",
]

EXECUTORS = ("local", "ray")
"""Backend names of ``--executor``."""

RAY_INSTALL_HINT = 'pip install -e ".[ray]" (or pip install "sevnav[ray]")'
"""The command that installs the ``ray`` extra."""

DEFAULT_RETRIES = 3
"""Retries after a worker died before the run fails: Ray's per task (``max_retries``), the
local pool's per run (a dead worker breaks the whole pool, which is restarted)."""

T = TypeVar("T")
R = TypeVar("R")


class ShippedFile:
    """A file the workers read, at a path valid in the worker's process (:meth:`local_path`)."""

    def local_path(self) -> str:
        """The file's path on the worker's machine."""
        raise NotImplementedError


class LocalFile(ShippedFile):
    """A file every worker reads where it lies (same machine, or a path every node sees)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = os.fspath(path)

    def local_path(self) -> str:
        """The path as given."""
        return self.path


class Executor:
    """Runs ``fn(context, chunk)`` for chunks of work, results streamed back as they finish.

    ``context`` is ``setup()``, built once in each worker process. ``setup``, ``fn`` and the
    chunks must be picklable (module-level functions, ``functools.partial`` of them, plain
    data). Use as a context manager, or call :meth:`close`.
    """

    name = "executor"
    workers = 1

    def ship_file(self, path: str | os.PathLike[str]) -> ShippedFile:
        """Make a driver-side file available to every worker (sent once per worker)."""
        return LocalFile(path)

    def map_chunks(
        self,
        setup: Callable[[], Any],
        fn: Callable[[Any, T], R],
        chunks: Sequence[T],
    ) -> Iterator[tuple[int, R]]:
        """Run ``fn(setup(), chunk)`` for every chunk; yield ``(chunk index, result)``.

        Results come in completion order; each chunk's result comes exactly once. A chunk whose
        worker process died is retried (up to :data:`DEFAULT_RETRIES` times); an exception
        raised by ``fn`` is not retried: it reaches the caller as raised.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers (and a cluster this executor started)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def chunked(items: Sequence[T], size: int) -> list[list[T]]:
    """``items`` cut into consecutive lists of ``size`` (the last one shorter).

    Example:
        >>> chunked([1, 2, 3, 4, 5], 2)
        [[1, 2], [3, 4], [5]]
    """
    if int(size) != size or size < 1:
        raise InputError(f"chunk size must be an integer >= 1, got {size!r}")
    return [list(items[i : i + size]) for i in range(0, len(items), size)]


def open_executor(
    kind: str,
    workers: int = 1,
    *,
    address: str | None = None,
    retries: int = DEFAULT_RETRIES,
) -> Executor:
    """The executor named by ``--executor``.

    Args:
        kind: ``"local"`` or ``"ray"``.
        workers: Worker processes (``local``), or CPUs of the local Ray cluster (``ray``
            without ``address``); with ``address`` the cluster's own CPUs count.
        address: Ray cluster to join (``"auto"``: the one ``ray start`` made on this machine);
            None starts a local cluster bound to 127.0.0.1 for the executor's lifetime.
        retries: Times a chunk whose worker died is run again.

    Raises:
        InputError: Unknown ``kind``, ``workers`` below 1, ``address`` with ``local``, or
            ``ray`` asked for without the extra installed (the message names the pip command).
    """
    if kind not in EXECUTORS:
        raise InputError(f"unknown executor {kind!r}; valid names: {', '.join(EXECUTORS)}")
    if int(workers) != workers or workers < 1:
        raise InputError(f"workers must be an integer >= 1, got {workers!r}")
    if kind == "local":
        if address is not None:
            raise InputError("--address joins a Ray cluster: it needs --executor ray")
        from sevnav.executors.local import LocalExecutor

        return LocalExecutor(int(workers), retries=retries)
    from sevnav.executors.ray_backend import RayExecutor

    return RayExecutor(int(workers), address=address, retries=retries)
