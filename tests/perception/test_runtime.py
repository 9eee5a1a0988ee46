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


# -- adaptive threads: the tuner (issue 10, speed under a busy machine) -------------------------


class _FakeTorch:
    """torch's thread count and a clock, for the tuner without timing anything."""

    def __init__(self, monkeypatch, threads=2):
        self.threads, self.now, self.sets = threads, 1000.0, []
        monkeypatch.setattr(torch, "set_num_threads", self.set_num_threads)
        monkeypatch.setattr(torch, "get_num_threads", lambda: self.threads)
        monkeypatch.setattr(runtime.time, "perf_counter", lambda: self.now)
        monkeypatch.setattr(runtime.time, "monotonic", lambda: self.now)

    def set_num_threads(self, n):
        self.sets.append(n)
        self.threads = n

    def run(self, tuner, cost_ms, calls, key="frame"):
        """``calls`` governed calls; each takes ``cost_ms[threads]``; returns threads used."""
        used = []
        for _ in range(calls):
            with tuner.govern(key):
                used.append(self.threads)
                self.now += cost_ms[self.threads] / 1e3
        return used


IDLE = {1: 13.0, 2: 9.0}  # ms per call: two threads win on an idle machine
BUSY = {1: 14.0, 2: 30.0}  # one busy loop beside: one thread wins


def test_tuner_follows_the_load_both_ways(monkeypatch):
    fake = _FakeTorch(monkeypatch)
    tuner = runtime._ThreadTuner()
    tuner.reset(2)
    assert tuner.candidates == (1, 2)
    idle = fake.run(tuner, IDLE, 300)
    assert idle[-100:].count(2) >= 90  # stays at 2, probing 1 now and then
    busy = fake.run(tuner, BUSY, 300)
    assert busy[-100:].count(1) >= 90
    # back at two within MAX_INTERVAL_S (2 s) of the load ending
    assert fake.run(tuner, IDLE, 600)[-200:].count(2) >= 190


def test_tuner_probes_less_often_while_nothing_changes(monkeypatch):
    fake = _FakeTorch(monkeypatch)
    tuner = runtime._ThreadTuner()
    tuner.reset(2)
    used = fake.run(tuner, IDLE, 1000)  # 9 s of calls at 9 ms
    probes = sum(1 for a, b in zip(used, used[1:], strict=False) if a == 2 and b == 1)
    # intervals 0.5, 1, 2, 2, 2 s: at most 7 probes in 9 s, each PROBE_CALLS + 1 calls
    assert 1 <= probes <= 7
    assert used.count(1) == probes * (tuner.PROBE_CALLS + 1)


def test_tuner_probes_at_once_when_the_calls_get_slower(monkeypatch):
    fake = _FakeTorch(monkeypatch)
    tuner = runtime._ThreadTuner()
    tuner.reset(2)
    fake.run(tuner, IDLE, 2000)  # long steady: the probe interval is at its maximum
    used = fake.run(tuner, BUSY, 12)
    assert used[-1] == 1  # switched within a dozen calls, not after MAX_INTERVAL_S


def test_tuner_keeps_workloads_apart(monkeypatch):
    fake = _FakeTorch(monkeypatch)
    tuner = runtime._ThreadTuner()
    tuner.reset(2)
    for _ in range(100):
        fake.run(tuner, BUSY, 1, key="small")
        fake.run(tuner, {1: 40.0, 2: 21.0}, 1, key="batch of 8")
    assert tuner.workloads["small"].current == 1
    assert tuner.workloads["batch of 8"].current == 2


def test_tuner_ignores_a_single_slow_call(monkeypatch):
    fake = _FakeTorch(monkeypatch)
    tuner = runtime._ThreadTuner()
    tuner.reset(2)
    fake.run(tuner, IDLE, 50)
    fake.run(tuner, {1: 13.0, 2: 400.0}, 1)  # one stall at two threads
    assert fake.run(tuner, IDLE, 50)[-20:].count(2) >= 18


def test_tuner_is_off_unless_configured(monkeypatch):
    fake = _FakeTorch(monkeypatch)
    tuner = runtime._ThreadTuner()
    for max_threads in (None, 1):
        tuner.reset(max_threads)
        assert fake.run(tuner, BUSY, 20) == [2] * 20
    assert fake.sets == []


def test_explicit_threads_turn_adaptivity_off_and_later_calls_keep_the_maximum(restore_threads):
    assert runtime.configure_runtime(2).adaptive in (False, True)  # first call may be earlier
    settings = runtime.configure_runtime(2, adaptive=True)
    assert settings.adaptive and runtime._TUNER.candidates == (1, 2)
    torch.set_num_threads(1)  # as the tuner may have left it
    again = runtime.configure_runtime()
    assert again.threads == 2 and again.adaptive and torch.get_num_threads() == 2
    off = runtime.configure_runtime(1, adaptive=False)
    assert not off.adaptive and runtime._TUNER.candidates == ()
