"""Process-group set-up for data-parallel training under ``torchrun``.

``torchrun --nproc_per_node=N`` (or ``python -m torch.distributed.run``) starts N copies of the
same command and sets ``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK``, ``MASTER_ADDR`` and
``MASTER_PORT`` in each one's environment. :func:`init_distributed` reads them; without them the
process is a world of one and nothing is initialised. The backend is NCCL on CUDA and gloo on
the CPU. Rank 0 is the only one that writes files.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

import torch
import torch.distributed as dist

from sevnav.errors import InputError

__all__ = ["DistContext", "init_distributed", "shutdown_distributed"]

_log = logging.getLogger(__name__)

#: Ranks wait this long for each other (rank 0 validates alone while the others wait).
PROCESS_GROUP_TIMEOUT = timedelta(hours=2)


@dataclass(frozen=True)
class DistContext:
    """Where this process sits in the training job.

    Attributes:
        rank: Global rank in ``0..world_size-1``.
        world_size: Number of processes.
        local_rank: Rank on this machine (selects the CUDA device).
        device: Device this process computes on.
    """

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")

    @property
    def distributed(self) -> bool:
        """Whether a process group of more than one process is running."""
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        """Whether this process is rank 0 (the one that writes files and logs progress)."""
        return self.rank == 0

    def barrier(self) -> None:
        """Wait for all ranks (no-op in a world of one)."""
        if self.distributed:
            dist.barrier()

    def broadcast_buffers(self, module: torch.nn.Module) -> None:
        """Copy rank 0's buffers (BatchNorm running statistics) to every rank.

        ``DistributedDataParallel`` broadcasts them at the start of each forward pass, so
        after the last step of an epoch every rank holds its own; this makes them equal.
        """
        if self.distributed:
            for buffer in module.buffers():
                dist.broadcast(buffer, src=0)

    def all_gather_object(self, obj: Any) -> list[Any]:
        """Collect one picklable object from every rank, in rank order, on every rank."""
        if not self.distributed:
            return [obj]
        gathered: list[Any] = [None] * self.world_size
        dist.all_gather_object(gathered, obj)
        return gathered

    def broadcast_object(self, obj: Any) -> Any:
        """Return rank 0's ``obj`` on every rank."""
        if not self.distributed:
            return obj
        box = [obj]
        dist.broadcast_object_list(box, src=0)
        return box[0]


def _env_int(name: str, default: int) -> int:
    text = os.environ.get(name)
    if text is None:
        return default
    try:
        return int(text)
    except ValueError:
        raise InputError(f"environment variable {name} must be an integer, got {text!r}") from None


def _pick_device(device: str, local_rank: int) -> torch.device:
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    if device == "cuda":
        if not torch.cuda.is_available():
            raise InputError("device 'cuda' was asked for, but torch sees no CUDA device")
        return torch.device("cuda", local_rank % torch.cuda.device_count())
    if device == "cpu":
        return torch.device("cpu")
    raise InputError(f"device must be 'auto', 'cpu' or 'cuda', got {device!r}")


def init_distributed(device: str = "auto") -> DistContext:
    """Join the process group that ``torchrun`` set up, or return a world of one.

    Args:
        device: ``"auto"`` (CUDA when available), ``"cpu"`` or ``"cuda"``. With CUDA each process
            uses device ``LOCAL_RANK``.

    Returns:
        This process's context.

    Raises:
        ValueError: ``device`` is unknown or unavailable, or the environment variables are not
            integers / inconsistent.
    """
    world_size = _env_int("WORLD_SIZE", 1)
    rank = _env_int("RANK", 0)
    local_rank = _env_int("LOCAL_RANK", 0)
    if world_size < 1 or not 0 <= rank < world_size:
        raise InputError(f"need 0 <= RANK < WORLD_SIZE, got RANK={rank} WORLD_SIZE={world_size}")
    torch_device = _pick_device(device, local_rank)
    if torch_device.type == "cuda":
        torch.cuda.set_device(torch_device)
    if world_size > 1 and not dist.is_initialized():
        backend = "nccl" if torch_device.type == "cuda" else "gloo"
        dist.init_process_group(backend=backend, timeout=PROCESS_GROUP_TIMEOUT)
        _log.info("rank %d/%d joined the %s process group", rank, world_size, backend)
    return DistContext(rank=rank, world_size=world_size, local_rank=local_rank, device=torch_device)


def shutdown_distributed(ctx: DistContext) -> None:
    """Leave the process group (no-op in a world of one)."""
    if ctx.distributed and dist.is_initialized():
        dist.destroy_process_group()
