"""``sevnav benchmark``: planners on replayed frames of a labelled dataset, scored on ground truth.

Writes to ``--out``: ``episodes.csv`` (one row per episode, planner and time budget, appended as
episodes finish; a rerun with the same ``--out`` resumes), ``summary.json`` and ``summary.md``
(per planner and budget: success rate, regret median and quartiles, impossible length, time),
``regret.png`` and ``budget.png``, ``config.json`` (the run's data and perception settings,
checked on resume) and, with ``--ompl-log``, OMPL benchmark logs. Episodes run in chunks of
``--chunk-size`` on ``--executor local`` (``--workers`` processes) or ``ray``
(:mod:`sevnav.cli.executor_option`); the rows are the same either way. The summary table also goes
to stdout; progress and logs go to stderr.

Exit codes: 0 done; 2 bad input — unknown planner, an empty or wrong-layout dataset folder,
missing weights, a foreign ``--out``, an ``--out`` another run is using (the folder is locked
while a run writes to it), or no episode with a goal (the summary still lists them); 3 an internal
error. Every file is written atomically in UTF-8.
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sevnav.cli.backend_option import add_backend_argument, backend_from_args
from sevnav.cli.executor_option import (
    absolute_paths,
    add_executor_arguments,
    executor_from_args,
)
from sevnav.cli.sampling import add_sampling_arguments, sampling_from_args
from sevnav.errors import InputError
from sevnav.files import lock_folder, write_atomic
from sevnav.planning import MAX_TIME_LIMIT

if TYPE_CHECKING:
    from sevnav.costmap import Sampling
    from sevnav.executors import Executor

__all__ = ["add_arguments", "run"]

MAX_EPISODES = 100_000
"""Most episodes of one run (days of planning; each costs memory before the first one runs)."""

_log = logging.getLogger(__name__)


def _csv(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _budgets(text: str) -> list[float]:
    try:
        values = [float(t) for t in _csv(text)]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected seconds like 0.5 or 0.1,0.5, got {text!r}"
        ) from None
    if not values or not all(0 < v <= MAX_TIME_LIMIT for v in values):
        raise argparse.ArgumentTypeError(
            f"time limits must be positive seconds, at most {MAX_TIME_LIMIT:g}, got {text!r}"
        )
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``benchmark`` options to ``parser``."""
    parser.add_argument("--dataset", required=True, help="dataset name (camvid, idd-lite, ...)")
    parser.add_argument("--root", required=True, type=Path, help="the dataset's root folder")
    parser.add_argument("--split", required=True, help="split (the dataset's folder name)")
    parser.add_argument("--mapping", type=Path, help="mapping file of a 'folder' dataset")
    parser.add_argument(
        "--holdout",
        type=float,
        default=None,
        metavar="F",
        help="replay only the frames that `sevnav train --val-fraction F` held out of this split",
    )
    parser.add_argument(
        "--planners",
        required=True,
        type=_csv,
        help="comma-separated PLANNERS keys, e.g. grid,rrtstar",
    )
    parser.add_argument(
        "--perception",
        choices=("model", "oracle", "cached"),
        default="oracle",
        help="what the planner sees: a model's prediction, the ground truth (oracle), or "
        "`sevnav predict` outputs (cached, with --predictions)",
    )
    parser.add_argument(
        "--episodes",
        required=True,
        type=int,
        help=f"number of episodes, 1..{MAX_EPISODES} (episode e replays frame e mod n)",
    )
    parser.add_argument("--out", required=True, type=Path, help="output folder (resumed)")
    parser.add_argument(
        "--time-limit",
        type=_budgets,
        default=[0.5],
        help="planner time budget [s], or a comma-separated list of budgets (default 0.5)",
    )
    parser.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    add_executor_arguments(parser, unit="episodes", chunk_size=2, workers=False)
    parser.add_argument("--weights", type=Path, help="model weights (model mode; default bundled)")
    add_backend_argument(parser)
    parser.add_argument("--predictions", type=Path, help="`sevnav predict` folder (cached mode)")
    parser.add_argument("--camera", type=Path, help="sevnav camera YAML (default: the dataset's)")
    parser.add_argument("--seed", type=int, default=0, help="seed of frames and goals (default 0)")
    add_sampling_arguments(parser, model_mode_note=" (model mode)")
    parser.add_argument(
        "--smooth",
        action="store_true",
        help="smooth the planned paths (cost-aware, never raises J; regret stays against the "
        "unsmoothed grid optimum)",
    )
    parser.add_argument("--ompl-log", action="store_true", help="also write OMPL benchmark logs")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _check_config(out: Path, config: dict[str, Any]) -> None:
    """Write ``config.json``, or check that a resumed run used the same data and perception."""
    path = out / "config.json"
    if path.is_file():
        try:
            previous = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
            raise InputError(f"{path} is not a sevnav benchmark config ({exc})") from None
        if not isinstance(previous, dict):
            raise InputError(
                f"{path} is not a sevnav benchmark config (a JSON object), got "
                f"{type(previous).__name__}; use another --out to start a new run"
            )
        if previous != config:
            diff = sorted(
                k for k in config.keys() | previous.keys() if config.get(k) != previous.get(k)
            )
            raise InputError(
                f"{out} holds a benchmark run with other settings ({', '.join(diff)}); "
                "use another --out to start a new run"
            )
        return
    write_atomic(path, json.dumps(config, indent=2) + "\n")


def _configured_env(make_env: Any, threads: int) -> Any:
    """In a worker process: the runtime call (threads shared out), then the environment."""
    from sevnav.perception.runtime import configure_runtime

    configure_runtime(threads)
    return make_env()


def _env_with_weights(make_env: Any, weights: Any) -> Any:
    """In a worker: the environment with the weights the executor shipped (a local path)."""
    return make_env(weights=Path(weights.local_path()))


def _check_sampling(args: argparse.Namespace) -> Sampling:
    """Validate ``--samples`` and ``--caution``; return the sampling of model mode."""
    sampling = sampling_from_args(args)
    if args.samples > 1 and args.perception != "model":
        raise InputError(f"--samples {args.samples} needs --perception model")
    return sampling


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; see the module docstring."""
    from sevnav.cli.errors import setup_logging
    from sevnav.costmap import CameraModel
    from sevnav.perception import Frame, open_dataset
    from sevnav.planning import PLANNERS
    from sevnav.sim_env.replay_env import ReplayEnv

    setup_logging()
    absolute_paths(args)  # a Ray worker's folder is not this one
    unknown = [p for p in args.planners if p not in PLANNERS]
    if unknown or not args.planners:
        raise InputError(
            f"unknown planner {', '.join(map(repr, unknown)) or '(none given)'}; "
            f"valid names: {', '.join(PLANNERS)}"
        )
    if args.episodes < 1 or args.workers < 1:
        raise InputError(
            f"--episodes and --workers must be >= 1, got {args.episodes}, {args.workers}"
        )
    if args.episodes > MAX_EPISODES:  # the episode list is built up front: bounded memory
        raise InputError(f"--episodes must be at most {MAX_EPISODES}, got {args.episodes}")
    sampling = _check_sampling(args)
    if args.weights is not None and not args.weights.is_file():
        raise FileNotFoundError(f"weights file not found: {args.weights}")
    kwargs = {"mapping": args.mapping} if args.mapping is not None else {}
    frames: Sequence[Frame] = open_dataset(args.dataset, args.root, args.split, **kwargs)
    if args.holdout is not None:
        from sevnav.perception.training.data import holdout_frames

        frames = holdout_frames(frames, args.holdout, dataset=args.dataset, split=args.split)
    if len(frames) == 0:
        raise InputError(f"{args.dataset} split {args.split!r} in {args.root} has no frames")
    camera = CameraModel.load(args.camera) if args.camera is not None else None
    make_env = functools.partial(
        ReplayEnv,
        frames,
        dataset=args.dataset,
        root=args.root,
        split=args.split,
        camera=camera,
        perception=args.perception,
        weights=args.weights,
        predictions=args.predictions,
        sampling=sampling,
        backend=backend_from_args(args) if args.perception == "model" else None,
    )
    make_env()  # fails early on bad weights or predictions, before the run is recorded
    with lock_folder(args.out, what="sevnav benchmark run"):  # one run per folder at a time
        with executor_from_args(args) as executor:
            if args.perception == "model" and (args.workers > 1 or args.executor == "ray"):
                if args.weights is not None and args.executor == "ray":  # once per worker
                    shipped = executor.ship_file(args.weights)
                    make_env = functools.partial(_env_with_weights, make_env, shipped)
                threads = max(1, len(os.sched_getaffinity(0)) // args.workers)
                threads = 1 if args.executor == "ray" else threads  # a Ray task holds 1 CPU
                make_env = functools.partial(_configured_env, make_env, threads)
            return _run_locked(args, make_env, sampling, executor)


def _run_locked(
    args: argparse.Namespace, make_env: Any, sampling: Sampling, executor: Executor
) -> int:
    """Record the run's config, run the episodes, write the reports (``--out`` locked)."""
    from sevnav.sim_env import report
    from sevnav.sim_env.benchmark import run_benchmark

    _check_config(
        args.out,
        {
            "dataset": args.dataset,
            "root": str(args.root.resolve()),
            "split": args.split,
            "perception": args.perception,
            "weights": None if args.weights is None else str(args.weights.resolve()),
            "predictions": None if args.predictions is None else str(args.predictions.resolve()),
            "camera": None if args.camera is None else str(args.camera.resolve()),
            "seed": args.seed,
            **({} if args.holdout is None else {"holdout": args.holdout}),
            # only when set, so that runs from before these options still resume
            **(sampling.to_json() if sampling.samples > 1 else {}),
            **({"smooth": True} if args.smooth else {}),
        },
    )
    rows = run_benchmark(
        make_env,
        args.planners,
        args.episodes,
        args.out,
        time_limits=args.time_limit,
        workers=args.workers,
        seed=args.seed,
        progress=not args.no_progress,
        smooth=args.smooth,
        executor=executor,
        chunk_size=args.chunk_size,
    )
    summary = report.summarize(rows)
    report.write_summary(summary, args.out / "summary.json")
    report.write_markdown(summary, args.out / "summary.md")
    report.write_plots(rows, args.out)
    if args.ompl_log:
        report.write_ompl_logs(rows, args.out, experiment=f"sevnav_{args.dataset}_{args.split}")
    sys.stdout.write(report.markdown_table(summary))
    if summary["no_goal_episodes"]:
        _log.warning(
            "%d of %d episodes had no goal to sample (listed in summary.json)",
            summary["no_goal_episodes"],
            summary["episodes"],
        )
    if summary["no_goal_episodes"] == summary["episodes"]:
        raise InputError(
            f"no goal can be sampled in any of the {summary['episodes']} episodes: no reachable "
            "ground-truth level 2/3 cell in the goal distance range (check the dataset's labels "
            "and camera)"
        )
    return 0
