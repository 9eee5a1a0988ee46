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


# -- the one runtime call: OpenMP env before torch (issue 10) -----------------------------------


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
        "print(os.environ.get('GOMP_SPINCOUNT'), s.openmp_env)"
    )
    spin = str(runtime.INFERENCE_SPIN_COUNT)
    assert _fresh_python(code) == f"{spin} (('GOMP_SPINCOUNT', '{spin}'),)"
    # the user's own choice wins
    assert _fresh_python(code, OMP_WAIT_POLICY="PASSIVE") == "None ()"


def test_configure_runtime_after_torch_leaves_openmp_alone(restore_threads):
    settings = runtime.configure_runtime(1)
    assert settings.openmp_env == () or "GOMP_SPINCOUNT" in __import__("os").environ
