"""Process-wide CPU settings for torch: OpenMP waiting, thread count, allocator.

The library never changes these by itself: importing sevnav or loading a model leaves the
process alone. A program that runs the model makes one call, :func:`configure_runtime`, as
early as it can: before torch is imported, because OpenMP reads its environment once, when
torch loads it. The command line does this for every command that runs the model.

What it sets (reference ``machine-measurements.md`` §4; ``docs/benchmarks.md``):

* **OpenMP waiting.** Between two parallel regions torch's OpenMP worker threads spin before
  they sleep; GNU OpenMP's default is about 3 ms of spinning (``GOMP_SPINCOUNT`` 300000). On a
  machine where another process wants a core, the spinning and preempted threads hold each
  other up: ``Segmenter.predict`` took 3.5× longer with one busy-loop process beside it.
  :func:`configure_runtime` sets ``GOMP_SPINCOUNT`` to :data:`INFERENCE_SPIN_COUNT`
  (about 10 µs of spinning), long enough to bridge the gaps between the small parallel regions
  of one forward pass, short enough not to fight another process for a core. It is set only
  when torch is not imported yet and the environment sets neither ``GOMP_SPINCOUNT`` nor
  ``OMP_WAIT_POLICY`` (the user's choice wins).
* **Threads.** One intra-op thread per CPU this process may run on (``os.sched_getaffinity``),
  unless ``OMP_NUM_THREADS`` says otherwise, or the number given.
* **Adaptive threads** (on unless a thread count is given). Work is split evenly between the
  threads, so one thread that shares its core with another process holds up every parallel
  region. :func:`inference_threads` (the segmenter enters it around each forward pass) watches
  how long this process's threads waited for a CPU (``/proc/self/task/*/schedstat``) and drops
  to fewer threads while that share is high, probing the full count again every second.
* **glibc malloc.** By default every forward pass re-``mmap``s its large activation buffers and
  page-faults them in again. Raising ``M_MMAP_THRESHOLD`` to its 32 MiB maximum and
  ``M_TRIM_THRESHOLD`` keeps the buffers on the heap (measured 10–35 % faster). Skipped where
  the C library is not glibc, or where the user set ``MALLOC_MMAP_THRESHOLD_``.

This module imports torch only inside its functions, so importing it sets nothing in motion.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import platform
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from types import ModuleType

__all__ = [
    "INFERENCE_SPIN_COUNT",
    "RuntimeSettings",
    "configure_runtime",
    "cpu_has_native_bf16",
    "inference_threads",
    "tune_malloc",
]

_log = logging.getLogger(__name__)

INFERENCE_SPIN_COUNT = 1000
"""``GOMP_SPINCOUNT`` :func:`configure_runtime` sets: spins (about 10 µs) before a waiting
OpenMP thread sleeps; GNU OpenMP's own default is 300000."""

_OPENMP_WAIT_VARIABLES = ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY")

_M_TRIM_THRESHOLD = -1  # glibc <malloc.h>
_M_MMAP_THRESHOLD = -3
_MMAP_THRESHOLD = 32 << 20  # [bytes]; glibc's maximum on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX)
_TRIM_THRESHOLD = 2**31 - 1  # [bytes]; mallopt takes a C int


@dataclass(frozen=True)
class RuntimeSettings:
    """What :func:`configure_runtime` set.

    Attributes:
        threads: torch intra-op threads now in effect (the most, when adaptive).
        malloc_tuned: Whether the glibc thresholds were set by this process.
        openmp_env: The OpenMP variables set by this process, as ``(name, value)`` pairs
            (empty when the environment already chose, or torch was imported first).
        adaptive: Whether :func:`inference_threads` adapts the thread count to the load.
    """

    threads: int
    malloc_tuned: bool
    openmp_env: tuple[tuple[str, str], ...] = ()
    adaptive: bool = False


_state: dict[str, RuntimeSettings] = {}


def tune_malloc() -> bool:
    """Raise glibc's mmap and trim thresholds so activation buffers stay on the heap.

    Returns:
        True when both ``mallopt`` calls succeeded; False on a non-glibc C library, when
        ``MALLOC_MMAP_THRESHOLD_`` is already set in the environment, or when glibc refused.
    """
    if "MALLOC_MMAP_THRESHOLD_" in os.environ:
        _log.debug("MALLOC_MMAP_THRESHOLD_ is set in the environment; leaving malloc alone")
        return False
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        _log.debug("C library is not glibc (%s); malloc tuning skipped", platform.libc_ver())
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError) as exc:
        _log.debug("mallopt unavailable (%s); malloc tuning skipped", exc)
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    ok = mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD) == 1
    ok = mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD) == 1 and ok
    if not ok:
        _log.warning("glibc mallopt refused the mmap/trim thresholds; inference may be slower")
    return ok


def _available_cpus() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _set_openmp_env() -> tuple[tuple[str, str], ...]:
    """``GOMP_SPINCOUNT`` for inference, when it can still act and nobody chose."""
    if "torch" in sys.modules:
        _log.debug("torch is already imported: OpenMP's wait policy stays as it started")
        return ()
    if any(name in os.environ for name in _OPENMP_WAIT_VARIABLES):
        _log.debug("the environment sets OpenMP's wait policy; leaving it")
        return ()
    os.environ["GOMP_SPINCOUNT"] = str(INFERENCE_SPIN_COUNT)
    return (("GOMP_SPINCOUNT", str(INFERENCE_SPIN_COUNT)),)


def configure_runtime(
    threads: int | None = None, *, adaptive: bool | None = None
) -> RuntimeSettings:
    """Set this process up for torch on the CPU: OpenMP waiting, threads, malloc (see above).

    Call it once, early, before torch is imported (later calls only change the thread count
    when one is given). The command line calls it for every command that runs the model;
    scripts and benchmarks may.

    Args:
        threads: Intra-op threads. None: on the first call, one per CPU available to this
            process (unless ``OMP_NUM_THREADS`` is set, which torch already honours); on later
            calls, leave the count as it is.
        adaptive: Let :func:`inference_threads` lower the count while other processes keep
            this one waiting for a CPU. None: on when ``threads`` is None.

    Returns:
        The settings now in effect.

    Raises:
        ValueError: ``threads`` is not a positive int.

    Example:
        >>> settings = configure_runtime()  # doctest: +SKIP
    """
    if threads is not None and (not isinstance(threads, int) or threads < 1):
        raise ValueError(f"threads must be a positive int or None, got {threads!r}")
    first = "settings" not in _state
    openmp_env = _set_openmp_env() if first else _state["settings"].openmp_env
    import torch

    malloc_tuned = tune_malloc() if first else _state["settings"].malloc_tuned
    if adaptive is None:
        adaptive = threads is None if first else _state["settings"].adaptive
    if threads is None and first and "OMP_NUM_THREADS" not in os.environ:
        threads = _available_cpus()
    if threads is not None and threads != torch.get_num_threads():
        torch.set_num_threads(threads)
    settings = RuntimeSettings(
        threads=torch.get_num_threads(),
        malloc_tuned=malloc_tuned,
        openmp_env=openmp_env,
        adaptive=bool(adaptive),
    )
    _GOVERNOR.reset(settings.threads if settings.adaptive else None)
    if first:
        _log.debug("torch runtime: %s", settings)
    _state["settings"] = settings
    return settings


class _ThreadGovernor:
    """Lowers torch's thread count while this process waits for CPUs; probes back up.

    After each governed call, ``share`` = (time this process's threads spent runnable but
    waiting for a CPU) / (wall time of the call). Two calls in a row above
    :attr:`HIGH_SHARE` at the full count drop to one thread fewer; while lowered, one call
    every :attr:`PROBE_INTERVAL_S` runs at the full count and stays there if its share is
    below :attr:`LOW_SHARE`.
    """

    HIGH_SHARE = 0.2
    LOW_SHARE = 0.1
    PROBE_INTERVAL_S = 1.0

    def __init__(self) -> None:
        self.max_threads: int | None = None
        self.current = 0
        self.strikes = 0
        self.next_probe = 0.0
        self.probing = False

    def reset(self, max_threads: int | None) -> None:
        self.max_threads = max_threads if max_threads and max_threads > 1 else None
        if self.max_threads is not None and _run_delay_ns() is None:
            _log.debug("no /proc/self/task/*/schedstat: adaptive threads off")
            self.max_threads = None
        self.current = max_threads or 0
        self.strikes = 0
        self.probing = False

    @contextlib.contextmanager
    def govern(self) -> Iterator[None]:
        if self.max_threads is None:
            yield
            return
        import torch

        now = time.monotonic()
        if self.current < self.max_threads and now >= self.next_probe:
            self.probing = True
            torch.set_num_threads(self.max_threads)
        threads = torch.get_num_threads()
        delay0, wall0 = _run_delay_ns(), time.perf_counter_ns()
        try:
            yield
        finally:
            delay1, wall1 = _run_delay_ns(), time.perf_counter_ns()
            if delay0 is not None and delay1 is not None and wall1 > wall0:
                self._update((delay1 - delay0) / (wall1 - wall0), threads, torch)

    def _update(self, share: float, threads: int, torch: ModuleType) -> None:
        assert self.max_threads is not None
        if self.probing:
            self.probing = False
            if share < self.LOW_SHARE:
                self.current, self.strikes = self.max_threads, 0
                _log.debug("adaptive threads: back to %d (wait share %.2f)", self.current, share)
            else:
                torch.set_num_threads(self.current)
                self.next_probe = time.monotonic() + self.PROBE_INTERVAL_S
            return
        if threads == self.current and share > self.HIGH_SHARE and self.current > 1:
            self.strikes += 1
            if self.strikes >= 2:
                self.current, self.strikes = self.current - 1, 0
                torch.set_num_threads(self.current)
                self.next_probe = time.monotonic() + self.PROBE_INTERVAL_S
                _log.debug("adaptive threads: down to %d (wait share %.2f)", self.current, share)
        else:
            self.strikes = 0


def _run_delay_ns() -> int | None:
    """Total time [ns] this process's threads spent runnable but waiting for a CPU."""
    try:
        tids = os.listdir("/proc/self/task")
    except OSError:
        return None
    total, seen = 0, False
    for tid in tids:
        try:
            with open(f"/proc/self/task/{tid}/schedstat", "rb") as f:
                total += int(f.read().split()[1])
            seen = True
        except (OSError, ValueError, IndexError):
            continue
    return total if seen else None


_GOVERNOR = _ThreadGovernor()


def inference_threads() -> contextlib.AbstractContextManager[None]:
    """Context for one inference call: adapts the thread count when the runtime is adaptive.

    A no-op unless :func:`configure_runtime` turned adaptive threads on; the segmenter enters
    it around each forward pass.
    """
    return _GOVERNOR.govern()


def cpu_has_native_bf16() -> bool:
    """Whether this CPU computes bf16 natively (AVX512-BF16 or AMX), so bf16 autocast pays.

    Without native support torch emulates bf16, which is slower than fp32.
    """
    import torch

    probes = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")
    for name in probes:
        probe = getattr(torch.cpu, name, None)  # private probes; absent in some torch builds
        try:
            if probe is not None and probe():
                return True
        except RuntimeError:  # pragma: no cover - depends on the torch build
            continue
    return False
