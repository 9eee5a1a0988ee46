"""The ``ray`` executor: chunks as Ray tasks, contexts built once per worker process.

* Without ``address`` a local cluster of ``workers`` CPUs is started for the executor's
  lifetime, every server bound to 127.0.0.1 and usage statistics off, and shut down by
  :meth:`RayExecutor.close`; on Linux a reaper process (:mod:`sevnav.executors.reaper`) ends
  it also when the driver is killed. With ``address`` (``"auto"``: the cluster ``ray start``
  made here) the executor joins that cluster and leaves it running.
* ``setup`` is put once into the object store; each worker process builds its context from it
  at its first chunk and keeps it for the run's later chunks.
* :meth:`RayExecutor.ship_file` puts a file's bytes into the object store once; a worker writes
  them to a private temporary file at first use (model weights). Dataset frames are not
  shipped: workers read them from their paths, which must be the same on every node (a shared
  file system).
* A task whose worker process dies is retried by Ray (``max_retries``); exceptions raised by
  the chunk's function are not retried and reach the driver as raised.
"""

from __future__ import annotations

import atexit
import errno
import logging
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

from sevnav.errors import InputError
from sevnav.executors import DEFAULT_RETRIES, RAY_INSTALL_HINT, Executor, ShippedFile

__all__ = ["RayExecutor", "import_ray"]

T = TypeVar("T")
R = TypeVar("R")

_log = logging.getLogger(__name__)

LOCAL_ENVIRONMENT = {
    "RAY_USAGE_STATS_ENABLED": "0",
    # Ray turns a 127.0.0.1 node address into the machine's outward address unless clusters
    # are "disabled" (its switch for the one-machine case): then every server binds 127.0.0.1.
    "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",
    "RAY_NODE_IP_ADDRESS": "127.0.0.1",
}
"""Environment of a local cluster (set before Ray is imported; inherited by its processes)."""

_CONTEXTS: dict[str, Any] = {}  # in a worker: setup's object id -> context
_FILES: dict[str, str] = {}  # in a worker: shipped file's object id -> local path


def import_ray(local: bool = True) -> Any:
    """Import Ray (with the local-cluster environment when ``local``).

    Raises:
        InputError: Ray is not installed; the message names the pip command.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    # Every result the executor keeps it fetches, and the first failure it raises; the tasks it
    # abandons then (cancelled, or failing the same way) would each log a traceback of their own.
    os.environ.setdefault("RAY_IGNORE_UNHANDLED_ERRORS", "1")
    if local:
        for key, value in LOCAL_ENVIRONMENT.items():
            os.environ.setdefault(key, value)
    try:
        import ray
    except ImportError:
        raise InputError(
            f"--executor ray needs Ray, which is not installed: {RAY_INSTALL_HINT}"
        ) from None
    if local:  # Ray imported before the environment was set reads it at import: tell it too
        try:
            from ray._private import ray_constants

            ray_constants.ENABLE_RAY_CLUSTER = False
        except ImportError:  # pragma: no cover - a Ray without the switch
            pass
    return ray


class ObjectStoreFile(ShippedFile):
    """A file's bytes in Ray's object store, written to a local file once per worker."""

    def __init__(self, ref: Any, suffix: str) -> None:
        self.ref = ref
        self.suffix = suffix

    def local_path(self) -> str:
        """The file's bytes, fetched and written here at the first call of this process.

        The copy is ``sevnav-shipped-<pid>-*`` in the temporary folder, removed when this
        process exits; copies of processes that ended without removing theirs (killed) are
        removed by the next process that writes one.
        """
        key = self.ref.hex()
        if key not in _FILES:
            import ray

            _remove_orphan_copies()
            data = ray.get(self.ref)
            prefix = f"{_SHIPPED_PREFIX}{os.getpid()}-"
            fd, path = tempfile.mkstemp(prefix=prefix, suffix=self.suffix)
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            atexit.register(_remove, path)
            _FILES[key] = path
        return _FILES[key]


_SHIPPED_PREFIX = "sevnav-shipped-"


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _remove_orphan_copies() -> None:
    """Remove shipped copies whose process (the id in the name) is gone (Linux)."""
    if not sys.platform.startswith("linux"):  # pragma: no cover - /proc only
        return
    from sevnav.executors.reaper import alive

    for path in Path(tempfile.gettempdir()).glob(f"{_SHIPPED_PREFIX}*-*"):
        pid = path.name[len(_SHIPPED_PREFIX) :].split("-", 1)[0]
        if pid.isdigit() and not alive(int(pid)):
            _remove(str(path))


def _ray_chunk(setup_box: list[Any], fn: Callable[[Any, T], R], chunk: T) -> R:
    """The task body: the worker's context (built at its first chunk), then ``fn``."""
    import ray

    ref = setup_box[0]  # in a list, so Ray hands over the reference, not the value
    key = ref.hex()
    if key not in _CONTEXTS:
        _CONTEXTS.clear()  # one run's context at a time in a worker
        _CONTEXTS[key] = ray.get(ref)()
    return fn(_CONTEXTS[key], chunk)


class RayExecutor(Executor):
    """Chunks as Ray tasks on a local cluster (started here) or an existing one.

    Args:
        workers: CPUs of the local cluster (ignored with ``address``).
        address: Cluster to join, ``"auto"`` for the one ``ray start`` made; None starts a
            local one bound to 127.0.0.1. When Ray is already initialised in this process
            (a test's shared cluster), that one is used and left running.
        retries: Times a task whose worker died is run again.
    """

    name = "ray"

    def __init__(
        self, workers: int = 1, *, address: str | None = None, retries: int = DEFAULT_RETRIES
    ) -> None:
        self.ray = import_ray(local=_on_this_machine(address))
        self.retries = int(retries)
        self._owned = False
        self._reaper: subprocess.Popen[bytes] | None = None
        self._told: set[int] = set()  # process ids the reaper knows of (or must never kill)
        self._told_at = -math.inf
        if self.ray.is_initialized():
            pass
        elif address is None:
            before = set(_children())
            os.environ["PYTHONPATH"] = _python_path()  # the cluster's workers import this sevnav
            self.ray.init(
                address="local",
                num_cpus=int(workers),
                _node_ip_address="127.0.0.1",
                include_dashboard=False,
                logging_level=logging.WARNING,
                log_to_driver=False,  # stdout stays the command's; task errors come back
            )
            self._owned = True
            self._start_reaper(before)
        else:
            try:
                self.ray.init(address=address, logging_level=logging.WARNING, log_to_driver=False)
            except ConnectionError as exc:
                raise InputError(f"--address {address}: no Ray cluster there ({exc})") from None
        self.workers = max(1, int(self.ray.cluster_resources().get("CPU", workers)))
        self._remote = self.ray.remote(max_retries=self.retries, retry_exceptions=False)(_ray_chunk)

    def _start_reaper(self, before: set[int]) -> None:
        """Start the reaper; it is told the cluster processes started since ``before``."""
        if not sys.platform.startswith("linux"):  # pragma: no cover - /proc only
            return
        self._reaper = subprocess.Popen(
            [sys.executable, "-m", "sevnav.executors.reaper"],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            start_new_session=True,  # not in the driver's process group: outlives a Ctrl-C
        )
        self._told = {*before, self._reaper.pid}
        self._tell_reaper()

    def _tell_reaper(self) -> None:
        """Hand the reaper the cluster processes it has not been told of yet.

        At most every 2 s: the raylet starts agents and workers after the cluster is up.
        """
        from sevnav.executors.reaper import start_time

        if self._reaper is None or time.monotonic() - self._told_at < 2.0:
            return
        self._told_at = time.monotonic()
        lines = []
        for pid in _children():
            started = start_time(pid)
            if pid not in self._told and started is not None:
                lines.append(f"{pid} {started}\n")
                self._told.add(pid)
        assert self._reaper.stdin is not None
        self._reaper.stdin.write("".join(lines).encode("ascii"))
        self._reaper.stdin.flush()

    def ship_file(self, path: str | os.PathLike[str]) -> ShippedFile:
        """Put the file's bytes into the object store once (see the module docstring)."""
        data = Path(path).read_bytes()
        return ObjectStoreFile(self.ray.put(data), "".join(Path(path).suffixes))

    def map_chunks(
        self,
        setup: Callable[[], Any],
        fn: Callable[[Any, T], R],
        chunks: Sequence[T],
    ) -> Iterator[tuple[int, R]]:
        """See :meth:`Executor.map_chunks`; at most twice the cluster's CPUs in flight."""
        ray = self.ray
        setup_box = [ray.put(setup)]
        fn_ref = ray.put(fn)
        todo = list(range(len(chunks)))[::-1]
        running: dict[Any, int] = {}
        limit = 2 * self.workers
        try:
            while todo or running:
                while todo and len(running) < limit:
                    i = todo.pop()
                    running[self._remote.remote(setup_box, fn_ref, chunks[i])] = i
                # at most 2 s between looks: the reaper hears of processes started meanwhile
                done, _ = ray.wait(list(running), num_returns=1, timeout=2.0)
                for ref in done:
                    i = running.pop(ref)
                    try:
                        result = ray.get(ref)
                    except _resource_error_types(ray) as exc:
                        raise _resource_error(ray, exc) from None
                    except (ray.exceptions.RayTaskError, ray.exceptions.RaySystemError) as exc:
                        if "No module named 'sevnav" in str(exc):
                            raise InputError(
                                "a Ray worker cannot import sevnav: install it (and the "
                                "extras the run needs) on every node of the cluster"
                            ) from None
                        cause = getattr(exc, "cause", None)
                        raise (cause if isinstance(cause, BaseException) else exc) from None
                    yield i, result
                self._tell_reaper()
        finally:
            for ref in running:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        """Shut down a cluster this executor started (and its reaper)."""
        if self._owned and self.ray.is_initialized():
            self.ray.shutdown()
        self._owned = False
        if self._reaper is not None:
            assert self._reaper.stdin is not None
            self._reaper.stdin.close()  # end of input: the reaper ends what is left
            try:
                self._reaper.wait(timeout=30)
            except subprocess.TimeoutExpired:  # pragma: no cover - /proc scan stuck
                self._reaper.kill()
            self._reaper = None
            _remove_orphan_copies()  # the local cluster's workers are gone, and their copies


def _resource_error_types(ray: Any) -> tuple[type[BaseException], ...]:
    """Ray's errors of a cluster out of memory or disk (Ray is imported late)."""
    e = ray.exceptions
    return (e.OutOfMemoryError, e.ObjectStoreFullError, e.OutOfDiskError)


def _resource_error(ray: Any, exc: BaseException) -> BaseException:
    """The builtin error a command reports in one line (exit 2) for Ray's resource error."""
    first = " ".join(str(exc).split(".")[0].split())
    if isinstance(exc, ray.exceptions.OutOfDiskError):
        return OSError(errno.ENOSPC, f"No space left on device ({first})", "Ray object store")
    return MemoryError(f"the Ray cluster ran out of memory: {first}")


def _on_this_machine(address: str | None) -> bool:
    """Whether ``address`` names a cluster bound to this machine's loopback address.

    True for None (a local cluster started here), a loopback host, or ``auto`` when the cluster
    ``ray start`` made here (``RAY_ADDRESS``, or Ray's ``ray_current_cluster`` file) is on a
    loopback host: Ray must then keep 127.0.0.1 as it is instead of the machine's address.
    """
    if address == "auto":
        address = os.environ.get("RAY_ADDRESS")
        if not address:
            current = Path(tempfile.gettempdir(), "ray", "ray_current_cluster")
            try:
                address = current.read_text(encoding="utf-8").strip()
            except (OSError, UnicodeDecodeError):
                return False
    if address is None:
        return True
    host = address.split("://")[-1].rsplit(":", 1)[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1")


def _children() -> list[int]:
    from sevnav.executors.reaper import descendants

    return descendants(os.getpid()) if sys.platform.startswith("linux") else []


def _python_path() -> str:
    """``PYTHONPATH`` that makes workers import this sevnav (the driver's, first)."""
    here = str(Path(__file__).resolve().parents[2])
    rest = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != here]
    return os.pathsep.join([here, *rest])
