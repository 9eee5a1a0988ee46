"""Chunk functions for the executor tests (module level: workers import or unpickle them).

The Ray tests send this module by value (``cloudpickle.register_pickle_by_value``): Ray's
workers do not have the tests folder on their path.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path


def setup_pid() -> dict:
    """A context that says which process built it, and a token unique to that build."""
    return {"pid": os.getpid(), "token": os.urandom(8).hex()}


def failing_setup(marker_dir: str) -> dict:
    """A setup that fails as bad input does, recording each attempt."""
    (Path(marker_dir) / f"setup_{os.getpid()}_{os.urandom(4).hex()}").write_text("")
    raise ValueError("the model file is corrupt")


def sigint_disposition(ctx: dict, chunk: list[int]) -> list[tuple[int, bool]]:
    """``(worker pid, whether SIGINT is ignored there)`` once a chunk."""
    return [(os.getpid(), signal.getsignal(signal.SIGINT) is signal.SIG_IGN)]


def square(ctx: dict, chunk: list[int]) -> list[tuple[int, str, int]]:
    """``(worker pid, context token, x²)`` of each ``x``."""
    return [(os.getpid(), ctx["token"], x * x) for x in chunk]


def kill_once(marker: str, target: int, ctx: dict, chunk: list[int]) -> list[tuple[int, str, int]]:
    """:func:`square`, but the first chunk holding ``target`` kills its own worker process.

    ``marker`` (a file) records the kill, so the chunk's second run goes through.
    """
    if target in chunk and not Path(marker).exists():
        Path(marker).write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return square(ctx, chunk)


def kill_always(target: int, ctx: dict, chunk: list[int]) -> list[tuple[int, str, int]]:
    """:func:`square`, but every run of the chunk holding ``target`` kills its worker."""
    if target in chunk:
        os.kill(os.getpid(), signal.SIGKILL)
    return square(ctx, chunk)


def fail_on(marker_dir: str, target: int, ctx: dict, chunk: list[int]) -> list:
    """Raise ``ValueError`` on the chunk holding ``target``, recording each attempt."""
    if target in chunk:
        attempt = Path(marker_dir) / f"attempt_{os.urandom(4).hex()}"
        attempt.write_text("")
        raise ValueError(f"bad frame {target}")
    return square(ctx, chunk)


def read_text(ctx: str, chunk: list[int]) -> list[tuple[str, str]]:
    """``(path, its text)`` of the shipped file ``ctx``'s local copy."""
    return [(ctx, Path(ctx).read_text(encoding="utf-8"))]


def killing_env(make_env, marker: str, seed: int):
    """``make_env()``, whose ``reset(seed=seed)`` kills its worker once (``marker`` records it)."""
    env = make_env()
    reset = env.reset

    def reset_or_die(*args, **kwargs):
        if kwargs.get("seed") == seed and not Path(marker).exists():
            Path(marker).write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
        return reset(*args, **kwargs)

    env.reset = reset_or_die
    return env
