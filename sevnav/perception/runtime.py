"""Process-wide CPU settings for inference: OpenMP waiting, thread count, allocator.

The library never changes these by itself: importing sevnav or loading a model leaves the
process alone. A program that runs the model makes one call, :func:`configure_runtime`, as
early as it can: before torch is imported, because OpenMP reads its environment once, when
torch loads it. The command line does this for every command that runs the model.

What it sets (measured: ``docs/benchmarks.md``):

* **OpenMP waiting.** Between two parallel regions torch's OpenMP worker threads spin before
  they sleep: GNU OpenMP's default is ``GOMP_SPINCOUNT`` 300000 spins (a few ms). While another
  process wants a core, a spinning thread holds a core the preempted one could use, and the
  preempted one holds up the whole parallel region: ``Segmenter.predict`` took 2–3.5× longer
  with one busy-loop process beside it, with stalls of 0.7 s in the slowest tenth of calls.
  :func:`configure_runtime` sets ``GOMP_SPINCOUNT`` to :data:`INFERENCE_SPIN_COUNT`
  (30× fewer spins): still enough to bridge the gaps between the small parallel regions of one
  forward pass (fewer, such as 1000, or ``OMP_WAIT_POLICY=PASSIVE``, made the idle forward up
  to 2× slower). It is set only while torch is not imported yet and the environment sets
  neither ``GOMP_SPINCOUNT`` nor ``OMP_WAIT_POLICY`` (the user's choice wins); child processes
  inherit it.
* **Threads.** One intra-op thread per CPU this process may run on (``os.sched_getaffinity``),
  unless ``OMP_NUM_THREADS`` says otherwise, or the number given.
* **Adaptive threads** (on unless a thread count is given). Work is split evenly between the
  threads, so a thread that shares its core with another process holds up every parallel
  region, and one thread can then be faster than two; on an idle machine two are faster.
  :func:`inference_threads`, which the segmenter enters around each forward pass, times the
  calls of each workload (input shape) and now and then (every 0.5–2 s, and at once when its
  calls get slower) tries 1, half or all of the threads for three calls, keeping the count
  that was clearly faster (:class:`_ThreadTuner`).
* **glibc malloc.** By default every forward pass re-``mmap``s its large activation buffers and
  page-faults them in again. Raising ``M_MMAP_THRESHOLD`` to its 32 MiB maximum and
  ``M_TRIM_THRESHOLD`` keeps the buffers on the heap (measured 10–35 % faster). Skipped where
  the C library is not glibc, or where the user set ``MALLOC_MMAP_THRESHOLD_``.

The thread count also sizes the ONNX Runtime sessions created after the call
(:func:`configured_threads`); the OpenMP and adaptive-thread settings concern torch only.

This module imports torch only inside its functions, and :func:`configure_runtime` only when
torch is already imported, so importing it or configuring a process that runs only ONNX
Runtime sets nothing of torch's in motion.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import logging
import math
import os
import platform
import sys
import time
from collections.abc import Hashable, Iterator
from dataclasses import dataclass

from sevnav.errors import InputError

__all__ = [
    "INFERENCE_SPIN_COUNT",
    "RuntimeSettings",
    "apply_pending_torch_threads",
    "configure_runtime",
    "configured_threads",
    "cpu_has_native_bf16",
    "inference_threads",
    "tune_malloc",
]

_log = logging.getLogger(__name__)

INFERENCE_SPIN_COUNT = 10000
"""``GOMP_SPINCOUNT`` :func:`configure_runtime` sets: spins before a waiting OpenMP thread
sleeps (GNU OpenMP's own default is 300000)."""

_OPENMP_WAIT_VARIABLES = ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY")

_M_TRIM_THRESHOLD = -1  # glibc <malloc.h>
_M_MMAP_THRESHOLD = -3
_MMAP_THRESHOLD = 32 << 20  # [bytes]; glibc's maximum on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX)
_TRIM_THRESHOLD = 2**31 - 1  # [bytes]; mallopt takes a C int


@dataclass(frozen=True)
class RuntimeSettings:
    """What :func:`configure_runtime` set.

    Attributes:
        threads: torch intra-op threads configured (when adaptive, the most a call uses).
        malloc_tuned: Whether the glibc thresholds were set by this process.
        openmp_env: The OpenMP variables set by this process, as ``(name, value)`` pairs
            (empty when the environment already chose, or torch was imported first).
        adaptive: Whether :func:`inference_threads` picks each call's thread count.
    """

    threads: int
    malloc_tuned: bool
    openmp_env: tuple[tuple[str, str], ...] = ()
    adaptive: bool = False


_state: dict[str, RuntimeSettings] = {}
"""``settings``: what configure_runtime set; ``applied``: present once torch got them."""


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


def _omp_num_threads() -> int | None:
    """``OMP_NUM_THREADS`` as a positive int (its first entry), or None when unset or not one."""
    value = os.environ.get("OMP_NUM_THREADS", "").split(",")[0].strip()
    return int(value) if value.isdigit() and int(value) > 0 else None


def configure_runtime(
    threads: int | None = None, *, adaptive: bool | None = None
) -> RuntimeSettings:
    """Set this process up for inference on the CPU: OpenMP waiting, threads, malloc (above).

    Call it once, early, before torch is imported (later calls only change the thread count
    when one is given). The command line calls it for every command that runs the model;
    scripts and benchmarks may. It imports no torch: while torch is not imported, the thread
    count is applied when a torch model is first wrapped for inference
    (:func:`apply_pending_torch_threads`), and ONNX Runtime sessions created afterwards use it
    (:func:`configured_threads`), so a process that runs only ONNX Runtime never loads torch.

    Args:
        threads: Intra-op threads. None: on the first call, one per CPU available to this
            process (``OMP_NUM_THREADS`` when it is set); on later calls, the count configured
            before.
        adaptive: Let :func:`inference_threads` run each torch inference call at the fastest of
            1, half and all of ``threads`` (module docstring). None: on when the first call
            gives no ``threads``; later calls keep the setting.

    Returns:
        The settings now in effect.

    Raises:
        ValueError: ``threads`` is not a positive int.

    Example:
        >>> settings = configure_runtime()  # doctest: +SKIP
    """
    if threads is not None and (not isinstance(threads, int) or threads < 1):
        raise InputError(f"threads must be a positive int or None, got {threads!r}")
    first = "settings" not in _state
    openmp_env = _set_openmp_env() if first else _state["settings"].openmp_env
    malloc_tuned = tune_malloc() if first else _state["settings"].malloc_tuned
    if adaptive is None:
        adaptive = threads is None if first else _state["settings"].adaptive
    if threads is None and not first:
        threads = _state["settings"].threads
    elif threads is None:
        threads = _omp_num_threads() or _available_cpus()
    settings = RuntimeSettings(
        threads=threads,
        malloc_tuned=malloc_tuned,
        openmp_env=openmp_env,
        adaptive=bool(adaptive),
    )
    _state["settings"] = settings
    _state.pop("applied", None)
    if "torch" in sys.modules:
        apply_pending_torch_threads()
    _TUNER.reset(settings.threads if settings.adaptive else None)
    if first:
        _log.debug("inference runtime: %s", settings)
    return settings


def configured_threads() -> int | None:
    """The thread count :func:`configure_runtime` set, or None when it was not called."""
    settings = _state.get("settings")
    return None if settings is None else settings.threads


def apply_pending_torch_threads() -> None:
    """Give torch the thread count :func:`configure_runtime` set, if it has not got it yet.

    A no-op when :func:`configure_runtime` was not called (the library changes no process-wide
    state by itself) or its count was already applied. The torch backend calls it when it
    wraps a model, so a process that configured the runtime before importing torch runs torch
    with that count.
    """
    settings = _state.get("settings")
    if settings is None or "applied" in _state:
        return
    import torch

    if settings.threads != torch.get_num_threads():
        torch.set_num_threads(settings.threads)
    _state["applied"] = settings


class _ThreadTuner:
    """Picks, per workload, the intra-op thread count that is fastest now.

    Each workload (e.g. one input shape) runs at its current count and keeps the times of its
    last :attr:`WINDOW` calls. Now and then it probes another candidate count (1, half and all
    of the configured threads, the one probed longest ago) with :attr:`PROBE_CALLS` timed
    calls, and takes that count when their fastest beat the fastest of the current count's last
    :attr:`JUMP_CALLS` calls by the factor :attr:`MARGIN` (other processes only ever add time,
    so minima are the least noisy).
    Probes come :attr:`MIN_INTERVAL_S` apart, the interval doubling after each probe that
    changed nothing up to :attr:`MAX_INTERVAL_S`, and at once when the current count's last
    :attr:`JUMP_CALLS` calls all took :attr:`JUMP` times its fastest (the load changed). The
    first call after a change of count is never timed: it wakes or parks OpenMP's threads.
    """

    WINDOW = 8
    PROBE_CALLS = 2
    MIN_INTERVAL_S = 0.5
    MAX_INTERVAL_S = 2.0
    MARGIN = 0.9
    JUMP = 1.5
    JUMP_CALLS = 3

    def __init__(self) -> None:
        self.candidates: tuple[int, ...] = ()
        self.workloads: dict[Hashable, _Workload] = {}
        self.last_threads = 0

    def reset(self, max_threads: int | None) -> None:
        n = max_threads or 1
        self.candidates = tuple(sorted({1, max(1, n // 2), n})) if n > 1 else ()
        self.workloads.clear()
        self.last_threads = 0

    @contextlib.contextmanager
    def govern(self, key: Hashable) -> Iterator[None]:
        if not self.candidates:
            yield
            return
        import torch

        work = self.workloads.get(key)
        if work is None:
            work = self.workloads[key] = _Workload(self.candidates)
        threads = work.choose(time.monotonic())
        if threads != torch.get_num_threads():
            torch.set_num_threads(threads)
        timed = threads == self.last_threads
        self.last_threads = threads
        t0 = time.perf_counter()
        try:
            yield
        finally:
            if timed:
                work.record(threads, time.perf_counter() - t0)


class _Workload:
    """Recent call times [s] of one workload at its current count, and the probe schedule."""

    def __init__(self, candidates: tuple[int, ...]) -> None:
        self.current = max(candidates)
        self.samples: collections.deque[float] = collections.deque(maxlen=_ThreadTuner.WINDOW)
        self.last_probed = {n: -math.inf for n in candidates if n != self.current}
        self.interval = _ThreadTuner.MIN_INTERVAL_S
        self.next_probe = -math.inf
        self.probe: int | None = None
        self.probe_times: list[float] = []

    def _load_changed(self) -> bool:
        recent = list(self.samples)[-_ThreadTuner.JUMP_CALLS :]
        return len(self.samples) > len(recent) and min(recent) > _ThreadTuner.JUMP * min(
            self.samples
        )

    def choose(self, now: float) -> int:
        if self.probe is not None:
            return self.probe
        if len(self.samples) >= 3 and (now >= self.next_probe or self._load_changed()):
            self.probe = min(self.last_probed, key=self.last_probed.__getitem__)
            self.last_probed[self.probe] = now
            return self.probe
        return self.current

    def record(self, threads: int, seconds: float) -> None:
        if threads == self.current:
            self.samples.append(seconds)
            return
        self.probe_times.append(seconds)
        if len(self.probe_times) < _ThreadTuner.PROBE_CALLS:
            return
        recent = list(self.samples)[-_ThreadTuner.JUMP_CALLS :]  # the load as it is now
        faster = min(self.probe_times) < _ThreadTuner.MARGIN * min(recent)
        self.probe, self.probe_times = None, []
        if faster:
            self.last_probed[self.current] = -math.inf
            del self.last_probed[threads]
            self.current = threads
            self.samples.clear()
            self.interval = _ThreadTuner.MIN_INTERVAL_S
        else:
            self.samples = collections.deque(recent, maxlen=_ThreadTuner.WINDOW)
            self.interval = min(2 * self.interval, _ThreadTuner.MAX_INTERVAL_S)
        self.next_probe = time.monotonic() + self.interval


_TUNER = _ThreadTuner()


def inference_threads(key: Hashable = None) -> contextlib.AbstractContextManager[None]:
    """Context for one inference call of workload ``key``; picks its thread count when adaptive.

    A no-op unless :func:`configure_runtime` turned adaptive threads on. The segmenter enters it
    around each forward pass with the batch's shape as the key.

    Args:
        key: Identifies calls of equal work (e.g. ``(input shape, MC samples)``).
    """
    return _TUNER.govern(key)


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
