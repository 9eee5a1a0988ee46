"""``--executor local|ray``, ``--address``, ``--chunk-size``: where benchmark/evaluate/predict run.

``local`` (the default) runs in this process, or in ``--workers N`` local processes. ``ray``
runs the same chunks as Ray tasks (the optional extra: ``pip install -e ".[ray]"``): without
``--address`` on a local cluster of ``--workers`` CPUs bound to 127.0.0.1, started and shut
down with the command; with ``--address ADDR`` (``auto``: the cluster ``ray start`` made on
this machine) on that cluster, whose nodes must have sevnav installed and see the dataset at
the same path. The driver alone writes every output file.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sevnav.errors import InputError
from sevnav.executors import EXECUTORS, Executor, open_executor

__all__ = ["absolute_paths", "add_executor_arguments", "executor_from_args"]


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


def add_executor_arguments(
    parser: argparse.ArgumentParser, *, unit: str, chunk_size: int, workers: bool = True
) -> None:
    """Add ``--executor``, ``--address``, ``--chunk-size`` (and ``--workers``) to ``parser``.

    Args:
        parser: The command's parser.
        unit: What a chunk counts ("episodes", "frames"), for the help.
        chunk_size: Default ``--chunk-size``.
        workers: Also add ``--workers`` (a command that has its own leaves it out).
    """
    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="local processes (default) or a Ray cluster (the optional extra 'ray')",
    )
    parser.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="Ray cluster to join ('auto': the one `ray start` made here; default: start a "
        "local one on 127.0.0.1 for this command)",
    )
    parser.add_argument(
        "--chunk-size",
        type=_positive,
        default=chunk_size,
        metavar="N",
        help=f"{unit} per task sent to a worker (default {chunk_size})",
    )
    if workers:
        parser.add_argument(
            "--workers",
            type=_positive,
            default=1,
            help="worker processes, or CPUs of the local Ray cluster (default 1)",
        )


def absolute_paths(args: argparse.Namespace) -> None:
    """Make every path option absolute, as the command's folder resolves it.

    A Ray worker does not run in the command's folder (a ``ray start`` node runs where it was
    started), so a relative ``--root`` or ``--predictions`` would name another folder there.
    """
    for name, value in vars(args).items():
        if isinstance(value, Path) and not value.is_absolute():
            setattr(args, name, Path.cwd() / value)


def executor_from_args(args: argparse.Namespace) -> Executor:
    """Open the executor the options name (close it, or use it as a context manager).

    Raises:
        InputError: ``--address`` without ``--executor ray``, or Ray not installed.
    """
    if args.address is not None and args.executor != "ray":
        raise InputError("--address joins a Ray cluster: it needs --executor ray")
    return open_executor(args.executor, args.workers, address=args.address)
