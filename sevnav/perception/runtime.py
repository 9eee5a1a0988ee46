"""Process-wide CPU settings for torch inference and training: allocator and thread count.

Two settings matter on the project's CPU machines (measured on them):

* **glibc malloc.** By default every forward pass re-``mmap``s its large activation buffers and
  page-faults them in again (tens of thousands of minor faults per forward). Raising
  ``M_MMAP_THRESHOLD`` to its 32 MiB maximum and ``M_TRIM_THRESHOLD`` keeps the buffers on the
  heap; that was measured at 10–35 % faster. The call is skipped where the C library is not
  glibc, or where the user already set ``MALLOC_MMAP_THRESHOLD_`` in the environment.
* **Threads.** One intra-op thread per CPU this process may run on, unless ``OMP_NUM_THREADS``
  says otherwise. On a machine shared with other CPU-heavy processes, fewer threads can be much
  faster: torch's worker threads spin-wait and oversubscribed cores stall them.

:func:`configure_runtime` applies both once per process; later calls only change the thread
count when one is given explicitly.
"""

from __future__ import annotations

import ctypes
import logging
import os
import platform
from dataclasses import dataclass

import torch

__all__ = ["RuntimeSettings", "configure_runtime", "cpu_has_native_bf16", "tune_malloc"]

_log = logging.getLogger(__name__)

_M_TRIM_THRESHOLD = -1  # glibc <malloc.h>
_M_MMAP_THRESHOLD = -3
_MMAP_THRESHOLD = 32 << 20  # [bytes]; glibc's maximum on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX)
_TRIM_THRESHOLD = 2**31 - 1  # [bytes]; mallopt takes a C int

_state: dict[str, RuntimeSettings] = {}


@dataclass(frozen=True)
class RuntimeSettings:
    """What :func:`configure_runtime` set.

    Attributes:
        threads: torch intra-op threads now in effect.
        malloc_tuned: Whether the glibc thresholds were set by this process.
    """

    threads: int
    malloc_tuned: bool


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


def configure_runtime(threads: int | None = None) -> RuntimeSettings:
    """Apply the malloc fix (once per process) and set torch's intra-op thread count.

    Args:
        threads: Intra-op threads. None: on the first call, one per CPU available to this
            process (unless ``OMP_NUM_THREADS`` is set, which torch already honours); on
            later calls, leave the count as it is.

    Returns:
        The settings now in effect.

    Raises:
        ValueError: ``threads`` is not a positive int.
    """
    if threads is not None and (not isinstance(threads, int) or threads < 1):
        raise ValueError(f"threads must be a positive int or None, got {threads!r}")
    first = "settings" not in _state
    malloc_tuned = tune_malloc() if first else _state["settings"].malloc_tuned
    if threads is None and first and "OMP_NUM_THREADS" not in os.environ:
        threads = _available_cpus()
    if threads is not None and threads != torch.get_num_threads():
        torch.set_num_threads(threads)
    settings = RuntimeSettings(threads=torch.get_num_threads(), malloc_tuned=malloc_tuned)
    if first:
        _log.debug("torch runtime: %s", settings)
    _state["settings"] = settings
    return settings


def cpu_has_native_bf16() -> bool:
    """Whether this CPU computes bf16 natively (AVX512-BF16 or AMX), so bf16 autocast pays.

    Without native support torch emulates bf16, which is slower than fp32.
    """
    probes = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")
    for name in probes:
        probe = getattr(torch.cpu, name, None)  # private probes; absent in some torch builds
        try:
            if probe is not None and probe():
                return True
        except RuntimeError:  # pragma: no cover - depends on the torch build
            continue
    return False
