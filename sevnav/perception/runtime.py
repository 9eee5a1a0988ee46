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
* **glibc malloc.** By default every forward pass re-``mmap``s its large activation buffers and
  page-faults them in again. Raising ``M_MMAP_THRESHOLD`` to its 32 MiB maximum and
  ``M_TRIM_THRESHOLD`` keeps the buffers on the heap (measured 10–35 % faster). Skipped where
  the C library is not glibc, or where the user set ``MALLOC_MMAP_THRESHOLD_``.

This module imports torch only inside its functions, so importing it sets nothing in motion.
"""

from __future__ import annotations

import ctypes
import logging
import os
import platform
import sys
from dataclasses import dataclass

__all__ = [
    "INFERENCE_SPIN_COUNT",
    "RuntimeSettings",
    "configure_runtime",
    "cpu_has_native_bf16",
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
        threads: torch intra-op threads now in effect.
        malloc_tuned: Whether the glibc thresholds were set by this process.
        openmp_env: The OpenMP variables set by this process, as ``(name, value)`` pairs
            (empty when the environment already chose, or torch was imported first).
    """

    threads: int
    malloc_tuned: bool
    openmp_env: tuple[tuple[str, str], ...] = ()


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


def configure_runtime(threads: int | None = None) -> RuntimeSettings:
    """Set this process up for torch on the CPU: OpenMP waiting, threads, malloc (see above).

    Call it once, early, before torch is imported (later calls only change the thread count
    when one is given). The command line calls it for every command that runs the model;
    scripts and benchmarks may.

    Args:
        threads: Intra-op threads. None: on the first call, one per CPU available to this
            process (unless ``OMP_NUM_THREADS`` is set, which torch already honours); on later
            calls, leave the count as it is.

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
    if threads is None and first and "OMP_NUM_THREADS" not in os.environ:
        threads = _available_cpus()
    if threads is not None and threads != torch.get_num_threads():
        torch.set_num_threads(threads)
    settings = RuntimeSettings(
        threads=torch.get_num_threads(), malloc_tuned=malloc_tuned, openmp_env=openmp_env
    )
    if first:
        _log.debug("torch runtime: %s", settings)
    _state["settings"] = settings
    return settings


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
