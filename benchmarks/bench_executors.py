"""``--executor ray`` against ``local`` on this machine, and a scaling model for a cluster.

Three parts:

* **wall**: ``sevnav benchmark --perception model --planners grid`` on ``--episodes`` frames
  of a labelled split (default CamVid val from ``$SEVNAV_DATA``), ``--workers`` processes,
  once with ``--executor local`` and once with ``--executor ray`` (a local cluster started and
  shut down by the command: start-up included), each in a fresh process, interleaved over
  ``--repeats`` rounds; medians and their ratio.
* **chunks**: ``sevnav evaluate`` and ``sevnav predict`` (the bundled model) on the whole
  split with ``--workers`` local processes, per ``--chunk-sizes`` (frames per task), each a
  fresh process, interleaved over ``--repeats`` rounds; medians against the default chunk
  (16): what a chunk costs the driver and the workers, and the tail a large chunk leaves.
* **parts**: what a cluster run is made of, measured here: an episode's compute (the model,
  the grid planner, the scoring) in one worker process on one thread; a frame's read; the
  driver's cost per row (CSV formatting) and per chunk (flush + fsync); Ray's start-up, its
  driver-side cost per task (no-op tasks), the weights' trip through the object store; the
  bytes of one episode's result. From these, a model of a 40,000-frame × 4-planner benchmark
  (the grid planner and three OMPL planners at their 0.5 s budget) on ``N`` nodes of
  ``--cores`` workers each, per chunk size: where the driver's serial work, the tail of the
  last chunks and the shared file system's reads stop the time falling as ``1/N``.

Usage: ``python benchmarks/bench_executors.py [--root DATA/camvid] [--split val]
[--episodes 60] [--workers 2] [--repeats 2] [--chunk-size 2] [--chunk-sizes 1,4,16,64]
[--cores 16] [--skip wall,chunks]``;
prints plain-text tables (docs/benchmarks.md quotes them).
"""

from __future__ import annotations

import argparse
import csv
import functools
import io
import math
import os
import pickle
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("SEVNAV_DATA", REPO.parent / "shared" / "data"))
WEIGHTS = REPO / "sevnav" / "perception" / "weights" / "default.onnx"
CODE = "import sys; from sevnav.cli.main import main; sys.exit(main(sys.argv[1:]))"

FRAMES, PLANNERS, OMPL_BUDGET = 40_000, 4, 0.5
"""The modelled benchmark: frames, planners (grid + 3 OMPL at their budget [s])."""
FS_BANDWIDTH = 1e9
"""Assumed read bandwidth of the shared file system all nodes read frames from [B/s]."""
NET_BANDWIDTH = 125e6
"""Assumed network bandwidth to each node for the weights (1 Gbit/s) [B/s]."""


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def wall(args: argparse.Namespace) -> None:
    """Interleaved local / ray runs of ``sevnav benchmark``; medians and ratio."""
    base = [
        "benchmark", "--dataset", "camvid", "--root", str(args.root), "--split", args.split,
        "--planners", "grid", "--perception", "model", "--episodes", str(args.episodes),
        "--workers", str(args.workers), "--chunk-size", str(args.chunk_size), "--no-progress",
    ]  # fmt: skip
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    times: dict[str, list[float]] = {"local": [], "ray": []}
    print(f"load before: {_load()}")
    for _ in range(args.repeats):
        for name in times:
            out = Path(tempfile.mkdtemp(prefix="bench_exec_"))
            argv = [*base, "--out", str(out / "run"), "--executor", name]
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", CODE, *argv], env=env, check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
            times[name].append(time.perf_counter() - t0)
            shutil.rmtree(out)
    print(f"load after:  {_load()}")
    local, ray = (statistics.median(times[n]) for n in ("local", "ray"))
    print(
        f"\nsevnav benchmark, {args.episodes} episodes, model perception, grid planner, "
        f"{args.workers} workers, chunk size {args.chunk_size}, {args.repeats} rounds"
    )
    print(f"{'executor':<10}{'median [s]':>12}{'runs [s]':>30}")
    for name in times:
        runs = " ".join(f"{t:.1f}" for t in times[name])
        print(f"{name:<10}{statistics.median(times[name]):>12.1f}{runs:>30}")
    print(f"ray / local: {ray / local:.2f}")


def chunks(args: argparse.Namespace) -> None:
    """Interleaved ``evaluate`` / ``predict`` runs per chunk size on local processes."""
    sizes = [int(k) for k in args.chunk_sizes.split(",")]
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    times: dict[tuple[str, int], list[float]] = {(c, k): [] for c in ("evaluate", "predict")
                                                 for k in sizes}  # fmt: skip
    print(f"load before: {_load()}")
    for _ in range(args.repeats):
        for command, k in times:
            out = Path(tempfile.mkdtemp(prefix="bench_chunks_"))
            argv = [
                command, "--dataset", "camvid", "--root", str(args.root), "--split", args.split,
                "--workers", str(args.workers), "--chunk-size", str(k), "--no-progress",
            ]  # fmt: skip
            argv += ["--out", str(out / "pred")] if command == "predict" else []
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", CODE, *argv], env=env, check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
            times[command, k].append(time.perf_counter() - t0)
            shutil.rmtree(out)
    print(f"load after:  {_load()}")
    frames = sum(1 for p in (args.root / args.split).iterdir() if p.is_file())
    print(f"\nchunk sizes, {args.split} split ({frames} files), bundled model, "
          f"{args.workers} local workers, {args.repeats} rounds, whole process")  # fmt: skip
    print(f"{'command':<10}{'chunk':>6}{'median [s]':>12}{'vs 16':>8}{'runs [s]':>24}")
    for (command, k), runs in times.items():
        ref = statistics.median(times[command, 16]) if (command, 16) in times else math.nan
        med = statistics.median(runs)
        line = " ".join(f"{t:.1f}" for t in runs)
        print(f"{command:<10}{k:>6}{med:>12.1f}{med / ref:>8.2f}{line:>24}")


def _median_time(fn, n: int) -> float:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def parts(args: argparse.Namespace) -> dict[str, float]:
    """Measure the parts of the scaling model here; print and return them."""
    from sevnav.executors.ray_backend import RayExecutor
    from sevnav.perception import open_dataset
    from sevnav.perception.runtime import configure_runtime
    from sevnav.sim_env.benchmark import COLUMNS, _format, run_chunk
    from sevnav.sim_env.replay_env import ReplayEnv

    configure_runtime(1)  # a worker's share when every core runs one
    frames = open_dataset("camvid", args.root, args.split)
    n = min(args.parts_episodes, len(frames))
    read = _median_time(lambda: frames[int(time.perf_counter_ns()) % len(frames)], 20)
    files = [p for p in Path(args.root, args.split).iterdir()][:20]
    frame_bytes = 2 * statistics.median(p.stat().st_size for p in files)  # image + label
    env = ReplayEnv(frames, dataset="camvid", root=args.root, split=args.split, perception="model")
    tasks = [(e, e % len(frames), e, [("grid", 0.5)]) for e in range(n)]
    run_chunk((env, False), tasks[:1])  # warm-up
    t0 = time.perf_counter()
    rows = run_chunk((env, False), tasks)
    episode = (time.perf_counter() - t0) / n
    result_bytes = len(pickle.dumps(rows)) / n

    row = rows[0][0]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    per_row = _median_time(lambda: writer.writerow([_format(row[k]) for k in COLUMNS]), 200)
    with tempfile.NamedTemporaryFile("w") as fh:

        def sync() -> None:
            fh.write("x" * 400 + "\n")
            fh.flush()
            os.fsync(fh.fileno())

        per_sync = _median_time(sync, 50)

    t0 = time.perf_counter()
    ray = RayExecutor(args.workers)
    start = time.perf_counter() - t0
    noop = [[i] for i in range(400)]
    t0 = time.perf_counter()
    for _ in ray.map_chunks(functools.partial(int), _noop, noop):
        pass
    per_task = (time.perf_counter() - t0) / len(noop)
    t0 = time.perf_counter()
    shipped = ray.ship_file(WEIGHTS)
    list(ray.map_chunks(functools.partial(shipped.local_path), _noop, [[0]]))
    weights = time.perf_counter() - t0
    t0 = time.perf_counter()
    ray.close()
    stop = time.perf_counter() - t0
    measured = {
        "episode_s": episode, "frame_read_s": read, "frame_bytes": frame_bytes,
        "result_bytes": result_bytes, "row_s": per_row, "sync_s": per_sync,
        "ray_start_s": start, "ray_stop_s": stop, "task_s": per_task, "weights_s": weights,
        "weights_bytes": WEIGHTS.stat().st_size,
    }  # fmt: skip
    print(f"\nparts, measured here (load {_load()}; {n} episodes, 1 thread):")
    for key, value in measured.items():
        print(f"  {key:<14}{value:>14.6g}")
    return measured


def _noop(ctx: object, chunk: list[int]) -> int:
    return len(chunk)


CHUNKS = (1, 2, 4, 8, 16, 32, 64)
NODES = (1, 2, 4, 8, 16, 32, 64, 128, 256)


def cluster_time(m: dict[str, float], nodes: int, cores: int, chunk: int) -> tuple[float, str]:
    """Modelled wall time [s] of the benchmark, and what bounds it.

    ``max(compute waves, driver, reads)`` plus the start-up and the weights' trip: chunks run in
    waves of ``nodes * cores`` (the last one partly idle); the driver's serial work per
    episode is its rows plus a share of the per-chunk sync and task cost; every frame is read
    once from the shared file system.
    """
    compute = m["episode_s"] + m["frame_read_s"] + (PLANNERS - 1) * OMPL_BUDGET
    waves = math.ceil(math.ceil(FRAMES / chunk) / (nodes * cores))
    spread = waves * chunk * compute
    driver = FRAMES * (PLANNERS * m["row_s"] + (m["sync_s"] + m["task_s"]) / chunk)
    reads = FRAMES * m["frame_bytes"] / FS_BANDWIDTH
    weights = m["weights_s"] + m["weights_bytes"] / NET_BANDWIDTH
    bound = max(spread, driver, reads)
    limit = ("compute", "driver", "reads")[[spread, driver, reads].index(bound)]
    return m["ray_start_s"] + weights + bound, limit


def model(m: dict[str, float], cores: int) -> None:
    """The 40,000-frame × 4-planner benchmark's time on N nodes, per chunk size."""
    compute = m["episode_s"] + m["frame_read_s"] + (PLANNERS - 1) * OMPL_BUDGET
    print(
        f"\nmodel: {FRAMES} frames x {PLANNERS} planners (grid + {PLANNERS - 1} OMPL at "
        f"{OMPL_BUDGET} s), {cores} workers a node; an episode {compute:.2f} CPU s, "
        f"{FRAMES * compute / 3600:.1f} CPU h in all; frames from a shared file system at "
        f"{FS_BANDWIDTH / 1e9:g} GB/s, weights at {NET_BANDWIDTH * 8 / 1e9:g} Gbit/s (assumed)"
    )
    print("efficiency = T(1 node) / (N * T(N)) per chunk size; best = the chunk size of least time")
    print(
        f"{'nodes':>6}"
        + "".join(f"{'k=' + str(k):>8}" for k in CHUNKS)
        + f"{'best k':>8}{'time [min]':>12}{'limit':>9}"
    )
    base = {k: cluster_time(m, 1, cores, k)[0] for k in CHUNKS}
    for nodes in NODES:
        times = {k: cluster_time(m, nodes, cores, k) for k in CHUNKS}
        cells = "".join(f"{base[k] / (nodes * times[k][0]):>8.0%}" for k in CHUNKS)
        best = min(CHUNKS, key=lambda k: times[k][0])
        total, limit = times[best]
        print(f"{nodes:>6}{cells}{best:>8}{total / 60:>12.1f}{limit:>9}")


def main() -> int:
    """Run the parts named on the command line; see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=DATA / "camvid")
    parser.add_argument("--split", default="val")
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--parts-episodes", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--chunk-size", type=int, default=2)
    parser.add_argument("--chunk-sizes", default="1,4,16,64", help="frames per task, for chunks")
    parser.add_argument("--cores", type=int, default=16, help="workers a node in the model")
    parser.add_argument(
        "--skip", default="", help="comma-separated parts to skip: wall,chunks,parts"
    )
    args = parser.parse_args()
    skip = set(args.skip.split(","))
    if not (args.root / args.split).is_dir():
        print(f"no dataset at {args.root / args.split} (set SEVNAV_DATA)", file=sys.stderr)
        return 2
    if "wall" not in skip:
        wall(args)
    if "chunks" not in skip:
        chunks(args)
    if "parts" not in skip:
        model(parts(args), args.cores)
    return 0


if __name__ == "__main__":
    sys.exit(main())
