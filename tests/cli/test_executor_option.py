"""``--executor local|ray`` on benchmark, evaluate and predict: same answers, faults survived.

The Ray tests share one local cluster (started by the module's fixture; the commands run in this
process join it) except the one that kills a command's process, which starts its own.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from sevnav.cli.main import main
from sevnav.sim_env.benchmark import read_rows
from sevnav.sim_env.synthetic import SyntheticFrames

MAPPING = "classes:\n" + "".join(f"  - {{value: {v}, level: {v}}}\n" for v in range(4))
COMMANDS = ("benchmark", "evaluate", "predict")


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A 'folder' dataset of 4 synthetic frames (its default camera is the frames' own)."""
    root = tmp_path_factory.mktemp("folder")
    (root / "images" / "val").mkdir(parents=True)
    (root / "labels" / "val").mkdir(parents=True)
    (root / "mapping.yaml").write_text(MAPPING)
    for f in SyntheticFrames(4, image_size=(60, 120), seed=20):
        Image.fromarray(f.image).save(root / "images" / "val" / f"{f.name}.png")
        Image.fromarray(f.levels).save(root / "labels" / "val" / f"{f.name}.png")
    return root


@pytest.fixture(scope="module")
def camvid(tmp_path_factory, write_camvid):
    return write_camvid(tmp_path_factory.mktemp("camvid"), "val", 7, seed=4, size=(45, 70))


@pytest.fixture(scope="module")
def weights(tmp_path_factory):
    torch = pytest.importorskip("torch")
    from sevnav.perception.checkpoint import save_model
    from sevnav.perception.model import build_segnet

    torch.manual_seed(2)
    path = tmp_path_factory.mktemp("model") / "model.pt"
    return save_model(path, build_segnet(3, width=0.125), input_size=(32, 64))


def _benchmark(root, out, *extra, planners="grid", episodes=6):
    return [
        "benchmark", "--dataset", "folder", "--root", str(root), "--split", "val",
        "--planners", planners, "--perception", "oracle", "--episodes", str(episodes),
        "--out", str(out), "--time-limit", "0.1", "--no-progress", *extra,
    ]  # fmt: skip


def _split(command, camvid, weights, *extra):
    return [
        command, "--dataset", "camvid", "--root", str(camvid), "--split", "val",
        "--weights", str(weights), "--no-progress", "--batch-size", "2", *extra,
    ]  # fmt: skip


@pytest.mark.parametrize("command", COMMANDS)
def test_ray_without_the_extra_exits_2_naming_the_pip_command(
    command, folder, camvid, tmp_path, capsys, monkeypatch
):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    if command == "benchmark":
        argv = _benchmark(folder, tmp_path / "out", "--executor", "ray")
    else:
        out = ["--out", str(tmp_path / "out")] if command == "predict" else []
        argv = [
            command, "--dataset", "camvid", "--root", str(camvid), "--split", "val",
            "--executor", "ray", *out,
        ]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'pip install -e ".[ray]"' in err[0], err


@pytest.mark.parametrize(("extra", "message"), [
    (("--address", "auto"), "--address joins a Ray cluster: it needs --executor ray"),
    (("--chunk-size", "0"), "expected an integer >= 1, got '0'"),
    (("--executor", "dask"), "invalid choice: 'dask'"),
])  # fmt: skip
def test_bad_executor_options_exit_2_with_one_line(folder, tmp_path, capsys, extra, message):
    assert main(_benchmark(folder, tmp_path / "out", *extra)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_path_options_are_made_absolute_as_the_command_s_folder_resolves_them(tmp_path):
    import argparse

    from sevnav.cli.executor_option import absolute_paths

    args = argparse.Namespace(root=Path("data/camvid"), out=tmp_path, weights=None, split="val")
    absolute_paths(args)
    assert args.root == Path.cwd() / "data" / "camvid" and args.root.is_absolute()
    assert (args.out, args.weights, args.split) == (tmp_path, None, "val")


def test_evaluate_of_no_frames_exits_2(camvid, capsys):
    argv = ["evaluate", "--dataset", "camvid", "--root", str(camvid), "--split", "val",
            "--holdout", "0.000001"]  # none of the 7 frames' hashes is that small  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "camvid:val+holdout1e-06: no frames to evaluate" in err[0], err


def test_cuda_with_ray_exits_2_with_one_line(camvid, capsys):
    argv = ["evaluate", "--dataset", "camvid", "--root", str(camvid), "--split", "val",
            "--executor", "ray", "--device", "cuda"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "sevnav evaluate: error: --device cuda runs locally: --executor ray uses CPUs only"
    ]


def test_evaluate_on_local_workers_gives_the_one_process_metrics(camvid, weights, tmp_path):
    metrics = {}
    for name, extra in {"one": (), "two": ("--workers", "2", "--chunk-size", "3")}.items():
        out = tmp_path / f"{name}.json"
        assert main(_split("evaluate", camvid, weights, "--json", str(out), *extra)) == 0
        metrics[name] = json.loads(out.read_text())
    assert metrics["one"]["n_images"] == 7
    _same_metrics(metrics["one"], metrics["two"])


def _same_metrics(local, other):
    """The same keys; counts and their ratios equal, float-sum metrics within 1e-9."""
    assert list(other) == list(local)
    for key, value in local.items():
        if key == "grid_per_class":
            assert other[key] == value  # integer counts and their ratios
        elif value is None:
            assert other[key] is None, key
        else:
            assert other[key] == pytest.approx(value, rel=1e-9, abs=1e-9), key


def test_local_chunks_and_workers_give_the_rows_of_one_process(folder, tmp_path):
    assert main(_benchmark(folder, tmp_path / "one")) == 0
    assert main(_benchmark(folder, tmp_path / "two", "--workers", "2", "--chunk-size", "4")) == 0
    one, two = (read_rows(tmp_path / n / "episodes.csv") for n in ("one", "two"))
    assert _same_rows(one, two)


def _same_rows(a, b):
    """Same rows, in (episode, planner, budget) order (a file holds them as chunks finished)."""
    a, b = ([*sorted(rows, key=lambda r: (r["episode"], r["planner"], r["time_limit"]))]
            for rows in (a, b))  # fmt: skip
    key = ("episode", "seed", "frame", "planner", "time_limit", "status", "solved", "success")
    assert [[r[k] for k in key] for r in a] == [[r[k] for k in key] for r in b]
    for ra, rb in zip(a, b, strict=True):
        for k in ("gt_cost", "optimal_cost", "regret", "length"):
            assert math.isclose(ra[k], rb[k], abs_tol=1e-6) or (
                math.isnan(ra[k]) and math.isnan(rb[k])
            ), (k, ra[k], rb[k])
    return True


@pytest.fixture(scope="module")
def cluster():
    pytest.importorskip("ray", reason="the ray extra is not installed")
    from sevnav.executors.ray_backend import RayExecutor

    executor = RayExecutor(2)  # the commands below join it
    yield executor
    executor.close()


def test_benchmark_on_ray_writes_the_local_rows_and_keeps_ompl_seeds(cluster, folder, tmp_path):
    planners = "grid,rrtstar"
    assert main(_benchmark(folder, tmp_path / "local", planners=planners)) == 0
    ray_args = ("--executor", "ray", "--chunk-size", "2")
    assert main(_benchmark(folder, tmp_path / "ray", *ray_args, planners=planners)) == 0
    local, remote = (read_rows(tmp_path / n / "episodes.csv") for n in ("local", "ray"))
    local, remote = (
        sorted(rows, key=lambda r: (r["episode"], r["planner"])) for rows in (local, remote)
    )
    grid = [[r for r in rows if r["planner"] == "grid"] for rows in (local, remote)]
    assert len(grid[0]) == 6 and _same_rows(*grid)
    ompl = [[(r["episode"], r["seed"], r["frame"]) for r in rows if r["planner"] == "rrtstar"]
            for rows in (local, remote)]  # fmt: skip
    assert ompl[0] == ompl[1] == [(e, e, r["frame"]) for e, r in enumerate(grid[0])]
    summary = json.loads((tmp_path / "ray" / "summary.json").read_text())
    assert summary["episodes"] == 6


def test_evaluate_on_ray_gives_the_local_metrics(cluster, camvid, weights, tmp_path):
    runs = {
        "local": (),
        "ray": ("--executor", "ray", "--chunk-size", "3"),
    }
    metrics = {}
    for name, extra in runs.items():
        out = tmp_path / f"{name}.json"
        assert (
            main(_split("evaluate", camvid, weights, "--json", str(out), "--per-class", *extra))
            == 0
        )
        metrics[name] = json.loads(out.read_text())
    assert metrics["local"]["n_images"] == 7 and "grid_per_class" in metrics["ray"]
    _same_metrics(metrics["local"], metrics["ray"])


def test_predict_on_ray_writes_the_local_files(cluster, camvid, weights, tmp_path):
    assert main(_split("predict", camvid, weights, "--out", str(tmp_path / "local"))) == 0
    ray_args = ("--executor", "ray", "--chunk-size", "2", "--limit", "5")
    assert main(_split("predict", camvid, weights, "--out", str(tmp_path / "ray"), *ray_args)) == 0
    names = sorted(p.name for p in (tmp_path / "ray").iterdir())
    assert len(names) == 5 * 3
    for name in names:
        a, b = tmp_path / "local" / name, tmp_path / "ray" / name
        if name.endswith(".npy"):
            np.testing.assert_allclose(np.load(b), np.load(a), atol=1e-5)
        else:  # levels: argmax of the same probabilities, ties aside
            la, lb = (np.asarray(Image.open(p)) for p in (a, b))
            assert la.shape == lb.shape and (la == lb).mean() > 0.999


def _nan_safe(row):
    return {k: "nan" if isinstance(v, float) and math.isnan(v) else v for k, v in row.items()}


def _processes_with(marker):
    """Ids of processes whose environment holds ``marker`` (this one's descendants inherit it)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if marker.encode() in (entry / "environ").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_killed_driver_leaves_no_ray_process_and_a_rerun_resumes(folder, tmp_path):
    pytest.importorskip("ray", reason="the ray extra is not installed")
    out, marker = tmp_path / "out", f"SEVNAV_TEST_RUN={uuid.uuid4().hex}"
    code = "import sys; from sevnav.cli.main import main; sys.exit(main(sys.argv[1:]))"
    argv = _benchmark(folder, out, "--executor", "ray", "--chunk-size", "1", episodes=3000)
    env = {**os.environ, marker.split("=")[0]: marker.split("=")[1]}
    proc = subprocess.Popen([sys.executable, "-c", code, *argv[0:]], env=env)
    csv_path = out / "episodes.csv"
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if csv_path.is_file() and csv_path.read_text().count("\n") >= 6:
                break
            time.sleep(0.1)
        assert len(_processes_with(marker)) >= 4  # the driver and its cluster
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    deadline = time.monotonic() + 30
    while _processes_with(marker) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = _processes_with(marker)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == []
    before = read_rows(csv_path)
    assert 5 <= len(before) < 3000
    n = len(before) + 3
    assert main(_benchmark(folder, out, episodes=n)) == 0  # resumes, here on local processes
    rows = read_rows(csv_path)
    assert sorted(r["episode"] for r in rows) == list(range(n))  # each once
    assert [_nan_safe(r) for r in rows[: len(before)]] == [_nan_safe(r) for r in before]  # kept


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_listener(port, head, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert head.poll() is None, "ray start exited"
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            time.sleep(0.3)
    raise AssertionError(f"no Ray head on 127.0.0.1:{port} after {timeout} s")


@contextlib.contextmanager
def _ray_head(**extra_env):
    """A cluster as ``ray start --head`` makes it, on 127.0.0.1 with 2 CPUs.

    Yields ``(head process, address, its session's log folder, the environment to join it
    with)``; afterwards the head and every process it started are gone.
    """
    marker = f"SEVNAV_TEST_RUN={uuid.uuid4().hex}"
    port = _free_port()
    temp_dir = tempfile.mkdtemp(prefix="ray-")  # short: Ray's socket paths have a length limit
    env = {
        **os.environ, marker.split("=")[0]: marker.split("=")[1], "RAY_USAGE_STATS_ENABLED": "0",
        "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_NODE_IP_ADDRESS": "127.0.0.1",
    }  # fmt: skip
    head = subprocess.Popen(
        [str(Path(sys.executable).with_name("ray")), "start", "--head", "--block",
         "--node-ip-address", "127.0.0.1", "--port", str(port), "--num-cpus", "2",
         "--include-dashboard", "false", "--disable-usage-stats", "--temp-dir", temp_dir],
        env={**env, **extra_env}, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True, cwd=temp_dir,  # its workers run there, not in the command's
    )  # fmt: skip
    try:
        _wait_for_listener(port, head)
        logs = Path(temp_dir, "session_latest", "logs")
        yield head, f"127.0.0.1:{port}", logs, {**env, "RAY_ADDRESS": f"127.0.0.1:{port}"}
    finally:
        head.send_signal(signal.SIGTERM)
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            head.kill()
        for pid in _processes_with(marker):  # whatever the head left behind
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
        shutil.rmtree(temp_dir, ignore_errors=True)


def _run_command(argv, env, cwd):
    """Run ``sevnav ARGV`` in a process of its own, in ``cwd``; ``(process, its stderr)``.

    Not in the repository: Ray puts the driver's folder on its workers' path.
    """
    code = "import sys; from sevnav.cli.main import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen([sys.executable, "-c", code, *argv], env=env, cwd=cwd,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    _, err = proc.communicate(timeout=300)
    return proc, err


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_command_joins_the_cluster_ray_start_made_and_leaves_it_running(folder, tmp_path):
    """README's scale-out commands: ``ray start --head``, then ``--address auto`` joins it."""
    pytest.importorskip("ray", reason="the ray extra is not installed")
    with _ray_head() as (head, address, logs, env):
        assert main(_benchmark(folder, tmp_path / "local")) == 0
        relative = os.path.relpath(folder, tmp_path)  # as the command's folder resolves it
        argv = _benchmark(relative, tmp_path / "ray", "--executor", "ray", "--address", "auto")
        joined, err = _run_command(argv, env, tmp_path)
        assert joined.returncode == 0, err[-2000:]
        # the head's session logged the command as one of its drivers (it started no cluster)
        assert list(logs.glob(f"python-core-driver-*_{joined.pid}.log")), sorted(logs.iterdir())
        local, remote = (read_rows(tmp_path / n / "episodes.csv") for n in ("local", "ray"))
        assert len(local) == 6 and _same_rows(local, remote)
        time.sleep(1.0)
        assert head.poll() is None  # a cluster the command joined is not the command's to stop
        socket.create_connection(tuple(address.split(":")), timeout=5).close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_cluster_whose_workers_lack_sevnav_exits_2_saying_so(folder, tmp_path):
    pytest.importorskip("ray", reason="the ray extra is not installed")
    hidden = tmp_path / "no_sevnav" / "sevnav"  # shadows sevnav in the cluster's processes only
    hidden.mkdir(parents=True)
    (hidden / "__init__.py").write_text(
        "raise ModuleNotFoundError(\"No module named 'sevnav'\", name='sevnav')\n"
    )
    with _ray_head(PYTHONPATH=str(hidden.parent)) as (_, address, _, env):
        out = tmp_path / "out"
        argv = _benchmark(folder, out, "--executor", "ray", "--address", address)
        proc, err = _run_command(argv, env, tmp_path)
        assert proc.returncode == 2, err[-2000:]
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "a Ray worker cannot import sevnav" in lines[0], lines
        assert "every node" in lines[0]
        assert read_rows(out / "episodes.csv") == []  # the header, no half rows
