"""SORD soft ordinal labels and the driveability KL loss (the paper's).

For a pixel of true rank ``r_t`` the soft label is ``q_k = softmax_k(−φ(r_t, r_k))`` over the
ranks ``r_k`` = (1, 2, 3); the paper uses ``φ = (α·(ln r_t − ln r_k))²`` with α = 1. The loss is
``KL(q ‖ softmax(z))`` summed over classes, times an optional per-pixel weight (the LW map), summed
over the valid pixels of the batch and divided by their number — not by the weight sum.

Convention:
    Targets are class indices: ``level − 1`` (0 impossible, 1 possible, 2 preferable) and −1 for
    void. Soft labels are computed from a finite rank table, so void pixels never produce NaN
    (the original code relied on torch 1.7 discarding NaN soft labels).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray
from torch import Tensor

from sevnav.errors import InputError
from sevnav.levels import LEVEL_RANKS

__all__ = ["DISTANCES", "RANKS", "driveability_loss", "levels_to_target", "sord_soft_labels"]

RANKS: tuple[float, ...] = tuple(float(r) for r in LEVEL_RANKS)
"""Rank of each class index: impossible 1, possible 2, preferable 3."""

DISTANCES = ("logl2", "l1", "l2")
"""Supported φ: ``(α(ln r_t − ln r_k))²``, ``|α r_t − α r_k|``, ``(α r_t − α r_k)²``."""


def _phi(ranks: Tensor, alpha: float, distance: str) -> Tensor:
    t, k = ranks[:, None], ranks[None, :]
    if distance == "logl2":
        return (alpha * (torch.log(t) - torch.log(k))) ** 2
    if distance == "l1":
        return (alpha * t - alpha * k).abs()
    if distance == "l2":
        return (alpha * t - alpha * k) ** 2
    raise InputError(f"distance must be one of {DISTANCES}, got {distance!r}")


def sord_table(
    ranks: Sequence[float] = RANKS, alpha: float = 1.0, distance: str = "logl2"
) -> Tensor:
    """Soft label of every true class: row ``t`` is ``softmax_k(−φ(r_t, r_k))``.

    Args:
        ranks: Rank of each class index (positive for ``logl2``).
        alpha: Scale inside φ; for the squared distances it acts as an inverse temperature.
        distance: One of :data:`DISTANCES`.

    Returns:
        ``(K, K)`` float64 table, rows sum to 1.

    Raises:
        ValueError: Fewer than 2 ranks, a non-positive rank with ``logl2``, a non-finite
            ``alpha``, or an unknown distance.

    Example:
        >>> [round(v, 4) for v in sord_table()[0].tolist()]
        [0.5215, 0.3225, 0.156]
    """
    r = torch.as_tensor([float(v) for v in ranks], dtype=torch.float64)
    if r.numel() < 2 or not torch.isfinite(r).all():
        raise InputError(f"ranks must be at least 2 finite numbers, got {tuple(ranks)}")
    if distance == "logl2" and (r <= 0).any():
        raise InputError(f"logl2 needs positive ranks, got {tuple(ranks)}")
    if not math.isfinite(alpha):
        raise InputError(f"alpha must be finite, got {alpha!r}")
    return torch.softmax(-_phi(r, float(alpha), distance), dim=1)


def _check_target(target: Tensor, num_classes: int) -> None:
    if not isinstance(target, Tensor) or target.ndim != 3:
        shape = tuple(target.shape) if isinstance(target, Tensor) else type(target).__name__
        raise InputError(f"target must be a (B, H, W) integer tensor, got {shape}")
    if target.dtype.is_floating_point or target.dtype.is_complex or target.dtype == torch.bool:
        raise InputError(f"target must hold integer class indices, got dtype {target.dtype}")
    if target.numel() and (int(target.min()) < -1 or int(target.max()) >= num_classes):
        raise InputError(
            f"target values must be -1 (void) or 0..{num_classes - 1}, "
            f"got range [{int(target.min())}, {int(target.max())}]"
        )


def sord_soft_labels(
    target: Tensor,
    ranks: Sequence[float] = RANKS,
    alpha: float = 1.0,
    distance: str = "logl2",
) -> Tensor:
    """SORD soft labels of a class-index map.

    Args:
        target: ``(B, H, W)`` integer class indices 0..K−1, −1 = void.
        ranks: Rank of each class index.
        alpha: Scale inside φ.
        distance: One of :data:`DISTANCES` (``logl2`` in the paper).

    Returns:
        ``(B, K, H, W)`` float32 on ``target``'s device; each valid pixel sums to 1, void
        pixels are all 0 (never NaN).

    Raises:
        ValueError: Bad target shape, dtype or values, or bad SORD parameters.
    """
    table = sord_table(ranks, alpha, distance).to(device=target.device, dtype=torch.float32)
    _check_target(target, table.shape[0])
    valid = target >= 0
    q = table[target.clamp(min=0)]  # (B, H, W, K)
    q = q * valid.unsqueeze(-1)
    return q.permute(0, 3, 1, 2).contiguous()


def driveability_loss(
    logits: Tensor,
    target: Tensor,
    *,
    soft: bool = True,
    weights: Tensor | None = None,
    alpha: float = 1.0,
    ranks: Sequence[float] = RANKS,
    distance: str = "logl2",
    teacher: Tensor | None = None,
    teacher_weight: float = 0.5,
) -> Tensor:
    """KL loss against SORD soft labels (or one-hot labels), void excluded.

    ``loss = Σ_valid w_i · Σ_k q_ik (ln q_ik − ln p_ik) / N_valid`` with ``p = softmax(logits)``
    and ``N_valid`` the number of non-void pixels in the whole batch (reference §2).
    With a ``teacher`` (distillation), the target is the mixture
    ``q = (1 − λ)·q_label + λ·q_teacher`` with ``λ = teacher_weight``.

    Args:
        logits: ``(B, C, H, W)`` float network output. With ``soft=True``, ``C = len(ranks)``.
        target: ``(B, H, W)`` integer class indices 0..C−1, −1 = void.
        soft: True: SORD soft labels. False: one-hot labels, which makes the loss the
            cross-entropy (any number of classes, e.g. 30 for object pretraining).
        weights: ``(B, H, W)`` per-pixel weights (the LW map), None = 1. Values on void
            pixels are ignored (NaN allowed there).
        alpha: SORD scale inside φ.
        ranks: Rank of each class index.
        distance: SORD distance, one of :data:`DISTANCES`.
        teacher: ``(B, C, H, W)`` a teacher's probabilities (each valid pixel sums to 1;
            values on void pixels are ignored), None for labels alone.
        teacher_weight: λ in [0, 1], the teacher's share of the target.

    Returns:
        Scalar float32 loss, differentiable w.r.t. ``logits``; 0 (still attached to the
        graph) when the batch has no valid pixel.

    Raises:
        ValueError: Shapes, dtypes or values that do not fit together.
    """
    if logits.ndim != 4:
        raise InputError(f"logits must be (B, C, H, W), got shape {tuple(logits.shape)}")
    num_classes = logits.shape[1]
    _check_target(target, num_classes)
    if target.shape != logits.shape[:1] + logits.shape[2:]:
        raise InputError(
            f"target shape {tuple(target.shape)} does not match logits (B, H, W) = "
            f"{(logits.shape[0], *logits.shape[2:])}"
        )
    if weights is not None and not isinstance(weights, Tensor):
        raise InputError(f"weights must be a tensor or None, got {type(weights).__name__}")
    if weights is not None and weights.shape != target.shape:
        raise InputError(
            f"weights must have the target's shape {tuple(target.shape)}, "
            f"got {tuple(weights.shape)}"
        )
    if teacher is not None:
        _check_teacher(teacher, logits.shape, teacher_weight)
    valid = target >= 0
    log_p = F.log_softmax(logits.float(), dim=1)
    if soft:
        if len(ranks) != num_classes:
            raise InputError(
                f"soft labels need one rank per class: {num_classes} classes, ranks {tuple(ranks)}"
            )
        q = sord_soft_labels(target, ranks, alpha, distance)
    elif teacher is not None:
        q = F.one_hot(target.clamp(min=0), num_classes).permute(0, 3, 1, 2).to(log_p.dtype)
    if teacher is not None:
        # zeroed on void first: whatever is there must not reach the gradients (as for weights)
        t = torch.where(valid.unsqueeze(1), teacher.to(log_p.dtype), 0.0)
        q = (1.0 - teacher_weight) * q + teacher_weight * t
    if soft or teacher is not None:
        per_pixel = (torch.xlogy(q, q) - q * log_p).sum(dim=1)
    else:
        per_pixel = -log_p.gather(1, target.clamp(min=0).unsqueeze(1)).squeeze(1)
    if weights is not None:
        # Zero the weights first: NaN × 0 inside torch.where would still give NaN gradients.
        w = torch.where(valid, weights.to(per_pixel.device, per_pixel.dtype), 0.0)
        per_pixel = per_pixel * w
    per_pixel = torch.where(valid, per_pixel, 0.0)
    n_valid = valid.sum()
    return per_pixel.sum() / n_valid.clamp(min=1)


def _check_teacher(teacher: Tensor, logits_shape: torch.Size, weight: float) -> None:
    """Refuse teacher probabilities of another shape, or a weight outside [0, 1]."""
    if not isinstance(teacher, Tensor) or not teacher.is_floating_point():
        raise InputError("teacher must be a float tensor of probabilities")
    if teacher.shape != logits_shape:
        raise InputError(
            f"teacher probabilities must have the logits' shape {tuple(logits_shape)}, "
            f"got {tuple(teacher.shape)}"
        )
    if not (math.isfinite(weight) and 0.0 <= weight <= 1.0):
        raise InputError(f"teacher_weight must be in [0, 1], got {weight}")


def levels_to_target(levels: Tensor | NDArray[np.integer]) -> Tensor:
    """Level maps (0 void, 1..3) to class-index targets (−1 void, 0..2).

    Args:
        levels: uint8 (or other integer) array or tensor of any shape, values 0..3.

    Returns:
        int64 tensor of the same shape (on the input tensor's device; CPU for arrays).

    Raises:
        ValueError: Non-integer dtype or a value outside 0..3.

    Example:
        >>> levels_to_target(np.array([[0, 1, 2, 3]], dtype=np.uint8)).tolist()
        [[-1, 0, 1, 2]]
    """
    if isinstance(levels, np.ndarray):
        if levels.dtype.kind not in "iu":
            raise InputError(f"levels must be an integer (uint8) map, got dtype {levels.dtype}")
        t = torch.from_numpy(levels.astype(np.int64))  # a copy: also fine for read-only arrays
    elif isinstance(levels, Tensor):
        if levels.dtype.is_floating_point or levels.dtype.is_complex or levels.dtype == torch.bool:
            raise InputError(f"levels must be an integer (uint8) map, got dtype {levels.dtype}")
        t = levels.to(torch.int64)
    else:
        raise InputError(f"levels must be a numpy array or a tensor, got {type(levels).__name__}")
    if t.numel() and (int(t.min()) < 0 or int(t.max()) > 3):
        raise InputError(
            f"levels must hold 0 (void) .. 3, got range [{int(t.min())}, {int(t.max())}]"
        )
    return t - 1
