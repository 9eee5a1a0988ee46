"""The ray executor, on one local cluster for the module (those tests skip without the extra)."""

import functools
import os
import socket
import struct
import sys
from pathlib import Path

import chunk_helpers
import pytest

from sevnav.costmap import GridSpec
from sevnav.executors.ray_backend import RayExecutor, _on_this_machine
from sevnav.executors.reaper import descendants
from sevnav.sim_env.benchmark import run_benchmark
from sevnav.sim_env.episode import EpisodeOptions
from sevnav.sim_env.replay_env import ReplayEnv
from sevnav.sim_env.synthetic import SyntheticFrames

CHUNKS = [[1, 2], [3], [4, 5, 6], [7], [8, 9]]
SQUARES = {i: [x * x for x in chunk] for i, chunk in enumerate(CHUNKS)}


@pytest.fixture(scope="module")
def cluster():
    ray = pytest.importorskip("ray", reason="the ray extra is not installed")
    ray.cloudpickle.register_pickle_by_value(chunk_helpers)  # the workers lack the tests folder
    executor = RayExecutor(2)
    yield executor
    executor.close()
    ray.cloudpickle.unregister_pickle_by_value(chunk_helpers)


@pytest.mark.parametrize(("address", "here"), [
    (None, True), ("127.0.0.1:6379", True), ("localhost:6379", True), ("[::1]:6379", True),
    ("ray://127.0.0.1:10001", True), ("10.0.0.5:6379", False), ("head.example:6379", False),
])  # fmt: skip
def test_which_addresses_keep_the_loopback_address(address, here):
    assert _on_this_machine(address) is here


def test_auto_is_local_when_the_cluster_made_here_is_on_loopback(monkeypatch, tmp_path):
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:6399")
    assert _on_this_machine("auto")
    monkeypatch.setenv("RAY_ADDRESS", "192.168.1.20:6379")
    assert not _on_this_machine("auto")
    monkeypatch.delenv("RAY_ADDRESS")
    monkeypatch.setattr("tempfile.gettempdir", lambda: str(tmp_path))  # no ray_current_cluster
    assert not _on_this_machine("auto")
    (tmp_path / "ray").mkdir()
    (tmp_path / "ray" / "ray_current_cluster").write_text("127.0.0.1:6399\n")
    assert _on_this_machine("auto")


def _values(results):
    return {i: [x for _, _, x in rows] for i, rows in results}


def test_every_chunk_comes_back_once_and_each_worker_builds_one_context(cluster):
    results = list(cluster.map_chunks(chunk_helpers.setup_pid, chunk_helpers.square, CHUNKS))
    assert sorted(i for i, _ in results) == list(range(len(CHUNKS)))
    assert _values(results) == SQUARES
    tokens = {}
    for _, rows in results:
        for pid, token, _ in rows:
            tokens.setdefault(pid, set()).add(token)
    assert os.getpid() not in tokens and all(len(t) == 1 for t in tokens.values())


def test_a_shipped_file_reaches_the_worker_as_a_local_copy(cluster, tmp_path):
    source = tmp_path / "weights.onnx"
    source.write_text("not really a model: ünïcode", encoding="utf-8")
    shipped = cluster.ship_file(source)
    source.unlink()  # the workers read the object store's copy, not the driver's file
    setup = functools.partial(shipped.local_path)
    [(_, [(path, text)])] = cluster.map_chunks(setup, chunk_helpers.read_text, [[0]])
    assert text == "not really a model: ünïcode"
    assert path.endswith(".onnx") and path != str(source)


def test_a_killed_worker_has_its_chunk_retried_and_no_chunk_comes_twice(cluster, tmp_path):
    marker = tmp_path / "killed"
    fn = functools.partial(chunk_helpers.kill_once, str(marker), 5)
    results = list(cluster.map_chunks(chunk_helpers.setup_pid, fn, CHUNKS))
    killed = int(marker.read_text())
    assert sorted(i for i, _ in results) == list(range(len(CHUNKS)))
    assert _values(results) == SQUARES
    assert killed not in {pid for pid, _, _ in dict(results)[2]}  # chunk 2 ran again, elsewhere


def test_an_exception_of_the_chunk_function_is_raised_as_is_and_not_retried(cluster, tmp_path):
    fn = functools.partial(chunk_helpers.fail_on, str(tmp_path), 7)
    with pytest.raises(ValueError, match="bad frame 7") as caught:
        list(cluster.map_chunks(chunk_helpers.setup_pid, fn, CHUNKS))
    assert type(caught.value) is ValueError
    assert len(list(tmp_path.glob("attempt_*"))) == 1


def _listening(pids):
    """``(address, port)`` of every TCP socket in LISTEN state owned by ``pids``."""
    inodes = set()
    for pid in pids:
        try:
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        except OSError:
            continue
    found = []
    for table, family in (("tcp", socket.AF_INET), ("tcp6", socket.AF_INET6)):
        for line in Path(f"/proc/net/{table}").read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if state != "0A" or inode not in inodes:  # 0A: LISTEN
                continue
            host, port = local.split(":")
            raw = bytes.fromhex(host)
            words = struct.unpack(f"<{len(raw) // 4}I", raw)  # the kernel's byte order
            address = socket.inet_ntop(family, struct.pack(f">{len(words)}I", *words))
            found.append((address, int(port, 16)))
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_local_cluster_listens_on_127_0_0_1_only(cluster):
    sockets = _listening([os.getpid(), *descendants(os.getpid())])
    assert len(sockets) >= 3  # the GCS, the raylet, this driver's core worker at least
    loopback = {"127.0.0.1", "::ffff:127.0.0.1", "::1"}
    assert [s for s in sockets if s[0] not in loopback] == []


@pytest.fixture(scope="module")
def small_frames():
    """60×120 frames of seeded random scenes, rendered with the 'synthetic' camera."""
    return SyntheticFrames(4, image_size=(60, 120), seed=10)


@pytest.fixture
def small_env_kwargs(small_frames):
    """A 12 m × 12 m grid of 0.2 m cells: every episode plans in milliseconds."""
    return {
        "camera": small_frames.camera,
        "grid": GridSpec.from_ranges(0.2, (0.0, 12.0), (-6.0, 6.0)),
        "episode_options": EpisodeOptions(goal_range=(4.0, 10.0), max_waypoints=256),
    }


def _keys(rows):
    return [(r["episode"], r["planner"], r["time_limit"]) for r in rows]


def test_benchmark_rows_on_ray_equal_the_local_ones_even_with_a_worker_killed(
    cluster, tmp_path, small_frames, small_env_kwargs
):
    make_env = functools.partial(ReplayEnv, small_frames, **small_env_kwargs)
    local = run_benchmark(make_env, ["grid"], 9, tmp_path / "local", progress=False)
    marker = tmp_path / "killed"
    killing = functools.partial(chunk_helpers.killing_env, make_env, str(marker), 5)
    remote = run_benchmark(
        killing, ["grid"], 9, tmp_path / "ray", progress=False, executor=cluster, chunk_size=2
    )
    assert marker.is_file()
    assert _keys(remote) == _keys(local) == [(e, "grid", 0.5) for e in range(9)]
    text = (tmp_path / "ray" / "episodes.csv").read_text().splitlines()
    assert len(text) == 1 + 9  # header + each row once
    for a, b in zip(local, remote, strict=True):
        assert (a["frame"], a["seed"], a["success"]) == (b["frame"], b["seed"], b["success"])
        assert b["gt_cost"] == pytest.approx(a["gt_cost"], abs=1e-6)
        assert b["optimal_cost"] == pytest.approx(a["optimal_cost"], abs=1e-6)


def test_ray_s_resource_errors_become_the_one_line_errors_of_exit_2():
    ray = pytest.importorskip("ray", reason="the ray extra is not installed")
    from sevnav.cli.errors import BAD_INPUT_ERRORS, error_line
    from sevnav.executors.ray_backend import _resource_error, _resource_error_types

    oom = ray.exceptions.OutOfMemoryError("Task was killed due to the node running low on memory.\n"
                                          "Memory on the node was 7.9GB / 8GB")  # fmt: skip
    disk = ray.exceptions.OutOfDiskError("x")
    assert all(isinstance(e, _resource_error_types(ray)) for e in (oom, disk))
    memory, full = _resource_error(ray, oom), _resource_error(ray, disk)
    assert isinstance(memory, BAD_INPUT_ERRORS) and isinstance(full, BAD_INPUT_ERRORS)
    assert (
        "the Ray cluster ran out of memory: Task was killed due to the node running low on "
        "memory" in error_line(memory)
    )
    assert error_line(full).startswith("Ray object store: No space left on device (")
