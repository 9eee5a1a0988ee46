import functools
import os
import signal
import subprocess
import sys
import time
from concurrent.futures.process import BrokenProcessPool

import chunk_helpers
import pytest

from sevnav.errors import InputError
from sevnav.executors import chunked, open_executor
from sevnav.executors.local import LocalExecutor

CHUNKS = [[1, 2], [3], [4, 5, 6], [7]]
SQUARES = {i: [x * x for x in chunk] for i, chunk in enumerate(CHUNKS)}


def _values(results):
    return {i: [x for _, _, x in rows] for i, rows in results}


def test_one_worker_runs_in_this_process_with_one_context():
    results = list(
        LocalExecutor(1).map_chunks(chunk_helpers.setup_pid, chunk_helpers.square, CHUNKS)
    )
    assert [i for i, _ in results] == [0, 1, 2, 3]  # in order
    assert _values(results) == SQUARES
    assert {(pid, token) for _, rows in results for pid, token, _ in rows} == {
        (os.getpid(), results[0][1][0][1])
    }


def test_a_pool_builds_one_context_per_worker_and_returns_each_chunk_once():
    with open_executor("local", 2) as pool:
        results = list(pool.map_chunks(chunk_helpers.setup_pid, chunk_helpers.square, CHUNKS))
    assert sorted(i for i, _ in results) == [0, 1, 2, 3]
    assert _values(results) == SQUARES
    tokens = {}
    for _, rows in results:
        for pid, token, _ in rows:
            tokens.setdefault(pid, set()).add(token)
    assert os.getpid() not in tokens and 1 <= len(tokens) <= 2
    assert all(len(t) == 1 for t in tokens.values())  # one setup per worker process


def test_a_killed_worker_has_its_chunk_run_again_and_no_chunk_comes_twice(tmp_path):
    marker = tmp_path / "killed"
    fn = functools.partial(chunk_helpers.kill_once, str(marker), 5)
    with LocalExecutor(2) as pool:
        results = list(pool.map_chunks(chunk_helpers.setup_pid, fn, CHUNKS))
    assert marker.is_file()  # a worker did die
    assert sorted(i for i, _ in results) == [0, 1, 2, 3]
    assert _values(results) == SQUARES


def test_a_worker_that_dies_every_time_fails_the_run_after_the_retries():
    fn = functools.partial(chunk_helpers.kill_always, 1)
    with pytest.raises(BrokenProcessPool), LocalExecutor(2, retries=1) as pool:
        list(pool.map_chunks(chunk_helpers.setup_pid, fn, CHUNKS))


def test_an_exception_of_the_chunk_function_is_raised_as_is_and_not_retried(tmp_path):
    fn = functools.partial(chunk_helpers.fail_on, str(tmp_path), 4)
    with pytest.raises(ValueError, match="bad frame 4"), LocalExecutor(2) as pool:
        list(pool.map_chunks(chunk_helpers.setup_pid, fn, CHUNKS))
    assert len(list(tmp_path.glob("attempt_*"))) == 1


def test_a_failing_setup_is_raised_as_is_and_not_retried(tmp_path):
    setup = functools.partial(chunk_helpers.failing_setup, str(tmp_path))
    with pytest.raises(ValueError, match="the model file is corrupt"), LocalExecutor(2) as pool:
        list(pool.map_chunks(setup, chunk_helpers.square, CHUNKS))
    assert 1 <= len(list(tmp_path.glob("setup_*"))) <= 2  # once per worker at most, no new pool


def test_workers_ignore_sigint_so_ctrl_c_stops_the_driver_alone():
    with LocalExecutor(2) as pool:
        results = list(pool.map_chunks(chunk_helpers.setup_pid, chunk_helpers.sigint_disposition,
                                       CHUNKS))  # fmt: skip
    assert [ignored for _, rows in results for _, ignored in rows] == [True] * len(CHUNKS)
    assert signal.getsignal(signal.SIGINT) is not signal.SIG_IGN  # the driver's own is kept


def test_chunked_and_open_executor_refuse_bad_values():
    assert chunked(list(range(5)), 5) == [[0, 1, 2, 3, 4]] and chunked([], 3) == []
    for size in (0, 1.5, -2):
        with pytest.raises(InputError, match="chunk size"):
            chunked([1], size)
    with pytest.raises(InputError, match="unknown executor 'dask'; valid names: local, ray"):
        open_executor("dask")
    with pytest.raises(InputError, match="workers must be"):
        open_executor("local", 0)
    with pytest.raises(InputError, match="--address joins a Ray cluster"):
        open_executor("local", address="auto")


def test_ray_asked_for_without_ray_installed_names_the_pip_command(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(InputError) as caught:
        open_executor("ray")
    message = str(caught.value)
    assert "\n" not in message and 'pip install -e ".[ray]"' in message and "sevnav[ray]" in message


_PARENT_OF_WORKERS = """
import multiprocessing, os, time
from concurrent.futures import ProcessPoolExecutor
from sevnav.executors.local import _init_worker
pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"),
                           initializer=_init_worker, initargs=(os.getpid, os.getpid()))
busy = [pool.submit(time.sleep, 120) for _ in range(2)]
while len(pool._processes) < 2:
    time.sleep(0.05)
time.sleep(1.0)  # both workers initialised and sleeping in their task
print(" ".join(str(pid) for pid in pool._processes), flush=True)
time.sleep(120)
"""


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has ended
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_exit_when_the_benchmark_process_is_killed():
    proc = subprocess.Popen(
        [sys.executable, "-c", _PARENT_OF_WORKERS], stdout=subprocess.PIPE, text=True
    )
    try:
        workers = [int(pid) for pid in proc.stdout.readline().split()]
        assert len(workers) == 2 and all(_alive(pid) for pid in workers)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    deadline = time.monotonic() + 30  # waits for an event: the tasks would sleep 120 s
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    lingering = [pid for pid in workers if _alive(pid)]
    for pid in lingering:
        os.kill(pid, signal.SIGKILL)
    assert lingering == []
