"""The ``local`` executor: this process for one worker, else a pool of spawned processes.

Worker processes are started with ``spawn`` (OMPL holds the GIL during a solve, so threads
would not help) and end when the driver does, even after ``kill -9`` (Linux: the kernel's
parent-death signal; elsewhere a thread that polls the parent process id). Each worker builds
its context at its first chunk, so a failing ``setup`` (bad input, out of memory) is raised
as it is, as a chunk's own exception would be. Workers ignore SIGINT (Ctrl-C reaches the
whole process group): the driver alone stops, and ends the workers it leaves. When a worker
dies, Python's pool is broken as a whole: a new pool is started and every chunk that has not
yet delivered its result is submitted again (at most ``retries`` pool restarts in a run).
"""

from __future__ import annotations

import ctypes
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from sevnav.executors import DEFAULT_RETRIES, Executor

__all__ = ["LocalExecutor"]

T = TypeVar("T")
R = TypeVar("R")

_log = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>

_WORKER_SETUP: Callable[[], Any] | None = None
_WORKER_CONTEXT: Any = None
_WORKER_SETUP_ERROR: Exception | None = None


def exit_with_parent(parent_pid: int) -> None:
    """End this process when ``parent_pid`` ends, even by ``kill -9``.

    On Linux the kernel sends SIGKILL at the parent's death (``prctl(PR_SET_PDEATHSIG)``), also
    in the middle of an OMPL solve; everywhere a daemon thread polls the parent id once a second.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no libc symbol: poll only
            pass
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="sevnav-parent-watch", daemon=True).start()


def _init_worker(setup: Callable[[], Any], parent_pid: int) -> None:
    global _WORKER_SETUP
    exit_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER_SETUP = setup


def _run_chunk(fn: Callable[[Any, T], R], chunk: T) -> R:
    global _WORKER_CONTEXT, _WORKER_SETUP, _WORKER_SETUP_ERROR
    if _WORKER_SETUP is not None:  # the first chunk of this worker: build its context once
        setup, _WORKER_SETUP = _WORKER_SETUP, None
        try:
            _WORKER_CONTEXT = setup()
        except Exception as exc:
            _WORKER_SETUP_ERROR = exc
    if _WORKER_SETUP_ERROR is not None:  # every chunk of this worker fails as its setup did
        raise _WORKER_SETUP_ERROR
    return fn(_WORKER_CONTEXT, chunk)


class LocalExecutor(Executor):
    """Chunks run in this process (``workers == 1``) or in ``workers`` spawned processes.

    Args:
        workers: Worker processes; 1 runs every chunk in the calling process.
        retries: Times the pool is restarted after a worker died.
    """

    name = "local"

    def __init__(self, workers: int = 1, *, retries: int = DEFAULT_RETRIES) -> None:
        self.workers = int(workers)
        self.retries = int(retries)

    def map_chunks(
        self,
        setup: Callable[[], Any],
        fn: Callable[[Any, T], R],
        chunks: Sequence[T],
    ) -> Iterator[tuple[int, R]]:
        """See :meth:`Executor.map_chunks`."""
        if self.workers <= 1 or len(chunks) <= 1:
            context = setup()
            for i, chunk in enumerate(chunks):
                yield i, fn(context, chunk)
            return
        pending = set(range(len(chunks)))
        for attempt in range(self.retries + 1):
            try:
                yield from self._pool_run(setup, fn, chunks, pending)
                return
            except BrokenProcessPool:
                if attempt == self.retries:
                    raise
                _log.warning(
                    "a worker process died; %d chunks run again (retry %d of %d)",
                    len(pending),
                    attempt + 1,
                    self.retries,
                )

    def _pool_run(
        self,
        setup: Callable[[], Any],
        fn: Callable[[Any, T], R],
        chunks: Sequence[T],
        pending: set[int],
    ) -> Iterator[tuple[int, R]]:
        """Run the ``pending`` chunks on a new pool, removing each from ``pending`` as it ends."""
        pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(pending)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(setup, os.getpid()),
        )
        done = False
        try:
            futures: dict[Future[R], int] = {
                pool.submit(_run_chunk, fn, chunks[i]): i for i in sorted(pending)
            }
            while futures:
                finished, _ = wait(futures, return_when=FIRST_COMPLETED)
                for future in finished:
                    i = futures.pop(future)
                    result = future.result()  # BrokenProcessPool when a worker died
                    pending.discard(i)
                    yield i, result
            done = True
        finally:
            if not done:  # an error, Ctrl-C or the caller stopped early: end the workers now
                # (the pool offers no public way before Python 3.14's terminate_workers)
                for process in list((getattr(pool, "_processes", None) or {}).values()):
                    if process.is_alive():
                        process.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
