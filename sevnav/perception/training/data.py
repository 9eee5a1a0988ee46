"""Training data: dataset specs, a deterministic validation hold-out, samples and balanced batches.

Cross-dataset batches follow the paper: every batch holds the same number of samples from
every training dataset (or fixed, unequal numbers: the run's ``draws``), and an epoch is as long
as the scarcest dataset allows (``min(size // per_source)`` batches); each epoch draws a fresh
random subset of the larger datasets. Under data-parallel training the batches of an epoch are
dealt out to the ranks in turn (like ``DistributedSampler``), each rank getting the same number,
so every rank's batch is balanced too.

Every sample key carries its own augmentation seed, derived from the run seed and the epoch, so
a run is reproducible whatever the number of loader workers, and a resumed run sees exactly the
samples and augmentations an uninterrupted one would have seen.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
import torch
from numpy.typing import NDArray
from torch.utils.data import Dataset

from sevnav.errors import InputError
from sevnav.perception.datasets import Frame
from sevnav.perception.loss_weights import loss_weight_map
from sevnav.perception.training.augment import apply_transform, train_transform, val_transform
from sevnav.perception.training.sord import levels_to_target
from sevnav.perception.training.teacher_targets import TeacherTargets, dequantize

__all__ = [
    "BalancedBatchSampler",
    "SplitSpec",
    "SampleKey",
    "SegmentationSamples",
    "holdout_frames",
    "trained_frames",
    "holdout_mask",
    "parse_dataset_specs",
    "sequential_batches",
]

Target = Literal["levels", "classes"]
SampleKey = tuple[int, int, int]
"""``(source, position in that source, augmentation seed)``; seed −1 = no augmentation."""

_CLASS_VOID = 255


@dataclass(frozen=True)
class SplitSpec:
    """One dataset split: ``NAME:ROOT:SPLIT`` on the command line.

    Attributes:
        name: Dataset name as ``open_dataset`` knows it (``camvid``, ``idd-lite``, ...).
        root: Dataset root folder.
        split: Split name (the dataset's own folder name).
    """

    name: str
    root: str
    split: str

    def __str__(self) -> str:
        return f"{self.name}:{self.root}:{self.split}"

    @classmethod
    def parse(cls, text: str) -> SplitSpec:
        """Parse ``NAME:ROOT:SPLIT`` (the root may itself contain ``:``).

        Raises:
            ValueError: Fewer than three non-empty fields.
        """
        name, sep1, rest = text.strip().partition(":")
        root, sep2, split = rest.rpartition(":")
        if not (sep1 and sep2 and name and root and split):
            raise InputError(f"a dataset must be given as NAME:ROOT:SPLIT, got {text!r}")
        return cls(name=name, root=root, split=split)


def parse_dataset_specs(texts: Iterable[str]) -> tuple[SplitSpec, ...]:
    """Parse comma-separated ``NAME:ROOT:SPLIT`` lists (several lists may be given).

    Raises:
        ValueError: A malformed entry, or the same split given twice.
    """
    specs = tuple(SplitSpec.parse(t) for text in texts for t in text.split(",") if t.strip())
    seen = [str(s) for s in specs]
    dup = sorted({s for s in seen if seen.count(s) > 1})
    if dup:
        raise InputError(f"each dataset split may be given once, got {dup} more than once")
    return specs


def holdout_mask(names: Sequence[str], fraction: float, *, salt: str) -> NDArray[np.bool_]:
    """Pick a validation hold-out by a stable hash of each frame's name.

    A frame is held out when ``sha256(salt/name)`` read as a number in [0, 1) is below
    ``fraction``: independent of frame order, Python's hash seed and the machine, so the same
    frames are held out in every run and every rank.

    Args:
        names: Frame names (unique within the split).
        fraction: Expected share of frames held out, in [0, 1).
        salt: Mixed into the hash (the dataset and split), so datasets are split independently.

    Returns:
        ``(len(names),)`` bool, True = validation.

    Raises:
        ValueError: ``fraction`` outside [0, 1).
    """
    if not 0.0 <= fraction < 1.0:
        raise InputError(f"validation fraction must be in [0, 1), got {fraction!r}")
    u = [
        int.from_bytes(hashlib.sha256(f"{salt}/{n}".encode()).digest()[:8], "big") / 2.0**64
        for n in names
    ]
    return np.asarray(u, dtype=np.float64) < fraction


class FrameSubset(Sequence[Frame]):
    """The frames of ``frames`` at ``positions``, read lazily.

    Args:
        frames: The full split.
        positions: ``(n,)`` indices into ``frames``.
    """

    def __init__(self, frames: Sequence[Frame], positions: NDArray[np.int64]) -> None:
        self.frames = frames
        self.positions = np.asarray(positions, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.positions)

    def __getitem__(self, index: int) -> Frame:  # type: ignore[override]
        if not -len(self) <= index < len(self):
            raise IndexError(f"frame {index} out of range for {len(self)} frames")
        return self.frames[int(self.positions[index])]


def holdout_frames(
    frames: Sequence[Frame], fraction: float, *, dataset: str, split: str
) -> FrameSubset:
    """The validation hold-out that ``sevnav train --val-fraction`` takes from a split.

    Args:
        frames: The split as ``open_dataset(dataset, root, split)`` returns it.
        fraction: The training run's ``--val-fraction``, in (0, 1).
        dataset: Dataset name as given to training (``camvid``, ``idd-lite``, ...).
        split: Split name as given to training.

    Returns:
        The held-out frames, in split order.
    """
    return FrameSubset(frames, np.flatnonzero(_split_holdout(frames, fraction, dataset, split)))


def trained_frames(
    frames: Sequence[Frame], fraction: float, *, dataset: str, split: str
) -> FrameSubset:
    """The frames ``sevnav train --val-fraction fraction`` trains on: all but the hold-out.

    The complement of :func:`holdout_frames` with the same arguments (same errors).
    """
    return FrameSubset(frames, np.flatnonzero(~_split_holdout(frames, fraction, dataset, split)))


def _split_holdout(
    frames: Sequence[Frame], fraction: float, dataset: str, split: str
) -> NDArray[np.bool_]:
    """:func:`holdout_mask` of a split's frame names, salted as training salts them."""
    if not 0.0 < fraction < 1.0:
        raise InputError(f"hold-out fraction (--holdout) must be in (0, 1), got {fraction!r}")
    names = getattr(frames, "names", None)
    names = names if names is not None else [f.name for f in frames]
    return holdout_mask(names, fraction, salt=f"{dataset}:{split}")


class SegmentationSamples(Dataset):
    """Frames of several datasets as model inputs, targets and (optionally) loss weights.

    Items are looked up by :data:`SampleKey`. Each item is a dict of

    * ``"image"``: ``(C, h, w)`` float32 raw 0..255 pixel values (C = 1 gray or 3 RGB);
    * ``"target"``: ``(h, w)`` int64 class indices, −1 void (``level − 1`` for levels);
    * ``"weights"``: ``(h, w)`` float32 LW map in ``lw_range`` (only when ``lw_range`` is set);
    * ``"head"``: ``(2,)`` int64 output channels ``[start, stop)`` of the source's class head
      (only with ``heads``); the class indices of ``"target"`` are then offset by ``start``;
    * ``"teacher"``: ``(3, h, w)`` float32 a teacher's probabilities, warped with the level
      map (only with ``teacher``); each pixel sums to 1, pixels brought in from outside the
      image are 0 (they are void in ``"target"``).
    """

    def __init__(
        self,
        sources: Sequence[Sequence[Frame]],
        positions: Sequence[Sequence[int] | NDArray[np.integer]],
        *,
        target: Target,
        input_size: tuple[int, int],
        rgb: bool,
        lw_range: tuple[float, float] | None = None,
        heads: Sequence[tuple[int, int]] | None = None,
        teacher: Sequence[TeacherTargets] | None = None,
    ) -> None:
        """Wrap frame sequences.

        Args:
            sources: One frame sequence per dataset split.
            positions: Per source, the frame indices this object serves (position ``p`` of a
                key is ``positions[source][p]``).
            target: ``"levels"`` (driveability) or ``"classes"`` (the dataset's own classes).
            input_size: Model input ``(h, w)`` [px].
            rgb: 3 colour channels instead of 1 gray channel.
            lw_range: ``out_range`` of the LW map returned as ``"weights"``; None for none.
            heads: Per source, the output channels ``[start, stop)`` of its class head
                (``target="classes"`` with one head per class list); None for one shared list.
            teacher: Per source, a teacher's probabilities on its frames
                (:func:`~sevnav.perception.training.teacher_targets.teacher_targets`), in the
                source's frame order; None for none.

        Raises:
            ValueError: ``sources`` and ``positions`` (or ``heads``, ``teacher``) differ in
                length, heads are given for levels or a teacher for classes, a teacher has
                another number of frames than its source, or ``target`` is unknown.
        """
        if len(sources) != len(positions):
            raise InputError(f"{len(sources)} sources but {len(positions)} position lists")
        if heads is not None and len(heads) != len(sources):
            raise InputError(f"{len(sources)} sources but {len(heads)} class heads")
        if heads is not None and target != "classes":
            raise InputError("class heads are for class targets, not levels")
        if target not in ("levels", "classes"):
            raise InputError(f"target must be 'levels' or 'classes', got {target!r}")
        if teacher is not None:
            if target != "levels":
                raise InputError("a teacher gives driveability levels, not class targets")
            if len(teacher) != len(sources):
                raise InputError(f"{len(sources)} sources but {len(teacher)} teacher targets")
            for frames, probs in zip(sources, teacher, strict=True):
                if len(probs) != len(frames):
                    raise InputError(
                        f"teacher targets of {len(probs)} frames for a split of {len(frames)}"
                    )
        self.teacher = None if teacher is None else list(teacher)
        self.sources = list(sources)
        self.positions = [np.asarray(p, dtype=np.int64) for p in positions]
        self.target: Target = target
        self.lw_range = lw_range
        self.heads = None if heads is None else [(int(a), int(b)) for a, b in heads]
        void = 0 if target == "levels" else _CLASS_VOID
        self._train = train_transform(input_size=input_size, rgb=rgb, void=void)
        self._val = val_transform(input_size=input_size, rgb=rgb)

    def sizes(self) -> list[int]:
        """Number of frames served per source."""
        return [len(p) for p in self.positions]

    def __len__(self) -> int:
        return sum(self.sizes())

    def __getitem__(self, key: SampleKey) -> dict[str, torch.Tensor]:
        source, position, seed = key
        frame = self.sources[source][int(self.positions[source][position])]
        if self.target == "levels":
            mask = frame.levels
        elif frame.classes is None:
            raise InputError(f"frame {frame.name!r} has no class map; pretraining needs one")
        else:
            mask = frame.classes
        if self.teacher is not None:
            # warped with the levels as extra channels: the same geometry, nearest-neighbour
            mask = np.dstack([mask, self._teacher_at(source, position, mask.shape)])
        if seed >= 0:
            image, mask = apply_transform(self._train, frame.image, mask, seed=seed)
        else:
            image, mask = apply_transform(self._val, frame.image, mask)
        chw = image[None] if image.ndim == 2 else image.transpose(2, 0, 1)
        item = {"image": torch.from_numpy(np.ascontiguousarray(chw, dtype=np.float32))}
        if self.teacher is not None:
            probs = dequantize(mask[:, :, 1:]).transpose(2, 0, 1)
            item["teacher"] = torch.from_numpy(np.ascontiguousarray(probs))
            mask = np.ascontiguousarray(mask[:, :, 0])
        if self.target == "levels":
            item["target"] = levels_to_target(mask)
        else:
            target = mask.astype(np.int64)
            if self.heads is not None:
                start, stop = self.heads[source]
                top = int(target[mask != _CLASS_VOID].max(initial=-1))
                if top >= stop - start:
                    raise InputError(
                        f"frame {frame.name!r} has class {top}, "
                        f"beyond its dataset's {stop - start} classes"
                    )
                target += start
                item["head"] = torch.tensor([start, stop], dtype=torch.int64)
            target[mask == _CLASS_VOID] = -1
            item["target"] = torch.from_numpy(target)
        if self.lw_range is not None:
            if self.target != "levels":
                raise InputError("loss weights are computed from level maps, not class maps")
            item["weights"] = torch.from_numpy(loss_weight_map(mask, self.lw_range))
        return item

    def _teacher_at(self, source: int, position: int, shape: tuple[int, ...]) -> NDArray[np.uint8]:
        """The source frame's quantized teacher probabilities at the frame's size."""
        assert self.teacher is not None
        q = self.teacher[source].quantized(int(self.positions[source][position]))
        if q.shape[:2] == shape[:2]:
            return q
        return np.asarray(
            cv2.resize(q, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR), np.uint8
        )


class BalancedBatchSampler:
    """Batches with a fixed number of samples of every source; one epoch = the scarcest source.

    Source ``s`` gives ``k_s`` samples to every batch (``per_source``, the same for all sources
    in the paper), and an epoch has ``min_s(size_s // k_s)`` batches. Epoch ``e`` shuffles every
    source with a generator seeded by ``(seed, e)``; batch ``b`` takes positions
    ``b·k_s … b·k_s + k_s − 1`` of each shuffled source. Batches are dealt to ranks round-robin
    and cut to the same count on every rank.
    """

    def __init__(
        self,
        sizes: Sequence[int],
        *,
        per_source: int | Sequence[int],
        seed: int,
        rank: int = 0,
        world_size: int = 1,
        max_steps: int | None = None,
        augment: bool = True,
    ) -> None:
        """Set up the sampler.

        Args:
            sizes: Number of frames of each source.
            per_source: Samples of every source in each batch, or one count per source.
            seed: Run seed.
            rank: This process's rank.
            world_size: Number of processes.
            max_steps: Cap on batches per epoch and rank (None: no cap).
            augment: Give every sample an augmentation seed (else seed −1: no augmentation).

        Raises:
            ValueError: A source too small for one batch on every rank, or bad counts.
        """
        self.sizes = [int(s) for s in sizes]
        counts = (
            [int(per_source)] * len(self.sizes)
            if isinstance(per_source, int)
            else [int(k) for k in per_source]
        )
        if (
            len(counts) != len(self.sizes)
            or (counts and min(counts) < 1)
            or world_size < 1
            or not 0 <= rank < world_size
        ):
            raise InputError(
                f"need a count >= 1 per source and 0 <= rank < world_size, got per_source="
                f"{per_source} for {len(self.sizes)} sources, rank={rank} world_size={world_size}"
            )
        if max_steps is not None and max_steps < 1:
            raise InputError(f"max_steps must be >= 1 or None, got {max_steps}")
        if not self.sizes or any(
            n < k * world_size for n, k in zip(self.sizes, counts, strict=True)
        ):
            need = [k * world_size for k in counts]
            raise InputError(
                f"every training dataset needs at least its samples per batch x world_size = "
                f"{need} frames for one batch per rank, got sizes {self.sizes}"
            )
        self.per_source = counts
        self.seed = int(seed)
        self.rank = rank
        self.world_size = world_size
        self.max_steps = max_steps
        self.augment = augment
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        """Select the epoch whose batches :meth:`__iter__` yields."""
        self.epoch = int(epoch)

    def _batches_per_epoch(self) -> int:
        return min(n // k for n, k in zip(self.sizes, self.per_source, strict=True))

    def __len__(self) -> int:
        n = self._batches_per_epoch() // self.world_size
        return n if self.max_steps is None else min(n, self.max_steps)

    def __iter__(self) -> Iterator[list[SampleKey]]:
        rng = np.random.default_rng([self.seed, self.epoch])
        orders = [rng.permutation(size) for size in self.sizes]
        n_batches = self._batches_per_epoch()
        aug = rng.integers(0, 2**31 - 1, size=(n_batches, len(self.sizes), max(self.per_source)))
        mine = list(range(self.rank, n_batches, self.world_size))[: len(self)]
        for b in mine:
            yield [
                (s, int(order[b * k + j]), int(aug[b, s, j]) if self.augment else -1)
                for s, (order, k) in enumerate(zip(orders, self.per_source, strict=True))
                for j in range(k)
            ]


def sequential_batches(
    size: int, source: int, batch_size: int, *, limit: int | None = None
) -> list[list[SampleKey]]:
    """Unaugmented batches over one source in order (validation).

    Args:
        size: Number of frames of the source.
        source: Source index in the sample keys.
        batch_size: Samples per batch (the last batch may be smaller).
        limit: Use only the first ``limit`` frames (None: all).

    Returns:
        Batches of sample keys.
    """
    n = size if limit is None else min(size, limit)
    return [
        [(source, p, -1) for p in range(start, min(start + batch_size, n))]
        for start in range(0, n, batch_size)
    ]
