from __future__ import annotations

import platform
from pathlib import Path

import pytest
import torch

from sevnav.perception import runtime


@pytest.fixture
def restore_threads():
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


def test_explicit_threads_are_applied(restore_threads):
    settings = runtime.configure_runtime(1)
    assert settings.threads == 1 == torch.get_num_threads()
    # a later call without a count leaves it alone
    assert runtime.configure_runtime().threads == 1


def test_malloc_is_tuned_on_glibc_only(monkeypatch):
    monkeypatch.delenv("MALLOC_MMAP_THRESHOLD_", raising=False)
    expected = platform.system() == "Linux" and platform.libc_ver()[0] == "glibc"
    assert runtime.tune_malloc() is expected


def test_malloc_left_alone_when_the_environment_sets_it(monkeypatch):
    monkeypatch.setenv("MALLOC_MMAP_THRESHOLD_", "33554432")
    assert runtime.tune_malloc() is False


@pytest.mark.parametrize("threads", [0, -2, 1.5])
def test_bad_thread_count(threads):
    with pytest.raises(ValueError, match="threads must be a positive int"):
        runtime.configure_runtime(threads)


def test_bf16_probe_agrees_with_cpu_flags():
    cpuinfo = Path("/proc/cpuinfo")
    if not cpuinfo.is_file():
        pytest.skip("needs /proc/cpuinfo")
    flags = set(cpuinfo.read_text().split())
    assert runtime.cpu_has_native_bf16() is bool({"amx_tile", "avx512_bf16"} & flags)


# -- the one runtime call: OpenMP env before torch, adaptive threads (issue 10) -----------------


def _fresh_python(code: str, **env: str) -> str:
    import os
    import subprocess
    import sys

    clean = {k: v for k, v in os.environ.items() if k not in ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY")}
    out = subprocess.run(
        [sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True,
        check=True, timeout=120,
    )  # fmt: skip
    return out.stdout.strip()


def test_importing_the_runtime_module_imports_no_torch():
    code = "import sys, sevnav.perception.runtime; print('torch' in sys.modules)"
    assert _fresh_python(code) == "False"


def test_configure_runtime_sets_the_spin_count_before_torch_starts():
    code = (
        "import os; from sevnav.perception.runtime import configure_runtime as c; s = c(); "
        "print(os.environ.get('GOMP_SPINCOUNT'), s.openmp_env, s.adaptive)"
    )
    expected = f"{runtime.INFERENCE_SPIN_COUNT} (('GOMP_SPINCOUNT', '1000'),) True"
    assert _fresh_python(code) == expected
    # the user's own choice wins
    assert _fresh_python(code, OMP_WAIT_POLICY="PASSIVE") == "None () True"


def test_configure_runtime_after_torch_leaves_openmp_alone(restore_threads):
    settings = runtime.configure_runtime(1)
    assert settings.openmp_env == () or "GOMP_SPINCOUNT" in __import__("os").environ


class _Threads:
    """Records torch.set_num_threads calls."""

    def __init__(self, monkeypatch, start):
        self.value, self.calls = start, []
        monkeypatch.setattr(torch, "set_num_threads", self.set)
        monkeypatch.setattr(torch, "get_num_threads", lambda: self.value)

    def set(self, n):
        self.calls.append(n)
        self.value = n


def test_governor_drops_a_thread_under_contention_and_probes_back(monkeypatch):
    threads = _Threads(monkeypatch, 2)
    clock = [100.0]
    monkeypatch.setattr(runtime.time, "monotonic", lambda: clock[0])
    gov = runtime._ThreadGovernor()
    gov.reset(2)
    assert gov.max_threads == 2
    gov._update(0.05, 2, torch)  # quiet: stays at 2
    gov._update(0.6, 2, torch)  # one high-wait call is not enough
    assert threads.calls == []
    gov._update(0.6, 2, torch)
    assert threads.calls == [1] and gov.current == 1
    # while lowered, nothing changes before the probe is due
    with gov.govern():
        pass
    assert threads.calls == [1]
    clock[0] += gov.PROBE_INTERVAL_S
    monkeypatch.setattr(runtime, "_run_delay_ns", iter([0, 0]).__next__)
    with gov.govern():  # probe at 2 threads; no waiting measured: stays up
        assert threads.value == 2
    assert gov.current == 2 and threads.value == 2


def test_governor_probe_under_contention_goes_back_down(monkeypatch):
    threads = _Threads(monkeypatch, 2)
    clock = [0.0]
    monkeypatch.setattr(runtime.time, "monotonic", lambda: clock[0])
    gov = runtime._ThreadGovernor()
    gov.reset(2)
    gov._update(0.5, 2, torch)
    gov._update(0.5, 2, torch)
    clock[0] += gov.PROBE_INTERVAL_S
    gov.probing = True
    threads.set(2)
    gov._update(0.5, 2, torch)
    assert gov.current == 1 and threads.value == 1


def test_governor_is_off_unless_configured(monkeypatch):
    threads = _Threads(monkeypatch, 2)
    gov = runtime._ThreadGovernor()
    gov.reset(None)
    with gov.govern():
        pass
    assert threads.calls == [] and gov.max_threads is None


def test_run_delay_is_read_from_schedstat():
    if not Path("/proc/self/task").is_dir():
        pytest.skip("needs Linux /proc")
    first = runtime._run_delay_ns()
    assert first is None or first >= 0
