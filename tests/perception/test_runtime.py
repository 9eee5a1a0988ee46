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
