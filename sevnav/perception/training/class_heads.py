"""One classification head per class list, for object-class pretraining on several datasets.

The datasets of this field label different classes (CamVid's 11, IDD-Lite's 7, YCOR's 8), so a
pretraining run over several of them cannot use one class list. It gets one head per distinct
class list instead: the model's output channels are the lists laid end to end, and a sample is
scored only on the channels of its own list (:func:`restrict_to_head`). A softmax over one
block of channels is exactly a separate head: the final convolution's output channels do not
share weights, and the other blocks' channels get no gradient from that sample.

Splits with the same class list (CamVid ``train`` and ``val``, or two folders with one mapping)
share a head. With a single list the output names are the plain class names, as before; with
several they are ``"<dataset>/<class>"``, the dataset being the first split with that list.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from sevnav.errors import InputError

__all__ = ["ClassHeads", "group_class_heads", "restrict_to_head"]

# Logit given to the channels of other heads: exp(-1e4) is 0 in float32, and unlike -inf it
# keeps 0 * logit finite in the one-hot KL loss.
_OTHER_HEAD_LOGIT = -1.0e4


@dataclass(frozen=True)
class ClassHeads:
    """Output channels of a pretraining model, grouped into heads.

    Attributes:
        names: Name of every output channel, head after head.
        slices: Per head, its channels ``[start, stop)``.
    """

    names: tuple[str, ...]
    slices: tuple[tuple[int, int], ...]


def group_class_heads(
    splits: Sequence[tuple[str, str, Sequence[str]]],
) -> tuple[ClassHeads, list[int]]:
    """Group splits by class list into heads.

    Args:
        splits: Per split, ``(label for messages, dataset name, class names)``, training splits
            first: a head is created by the first split with its list.

    Returns:
        The heads, and per split the index of its head.

    Raises:
        ValueError: A split has no class list.
    """
    lists: list[tuple[str, ...]] = []
    owners: list[str] = []
    head_of: list[int] = []
    for label, dataset, names in splits:
        key = tuple(names)
        if not key:
            raise InputError(f"{label} has no class list to pretrain on")
        if key not in lists:
            lists.append(key)
            owners.append(dataset)
        head_of.append(lists.index(key))
    if len(lists) == 1:
        return ClassHeads(lists[0], ((0, len(lists[0])),)), head_of
    names_out: list[str] = []
    slices: list[tuple[int, int]] = []
    for owner, key in zip(owners, lists, strict=True):
        slices.append((len(names_out), len(names_out) + len(key)))
        names_out.extend(f"{owner}/{name}" for name in key)
    return ClassHeads(tuple(names_out), tuple(slices)), head_of


def restrict_to_head(logits: torch.Tensor, head_slice: torch.Tensor) -> torch.Tensor:
    """Logits with every channel outside each sample's head pushed to a very low value.

    Args:
        logits: ``(B, K, H, W)`` float logits over all heads' channels.
        head_slice: ``(B, 2)`` int64, per sample its head's channels ``[start, stop)``.

    Returns:
        ``(B, K, H, W)`` logits whose softmax over ``K`` is each sample's head's softmax, zero
        on the other heads' channels.
    """
    channel = torch.arange(logits.shape[1], device=logits.device)
    start, stop = head_slice[:, :1], head_slice[:, 1:]
    inside = (channel[None] >= start) & (channel[None] < stop)  # (B, K)
    return logits.masked_fill(~inside[:, :, None, None], _OTHER_HEAD_LOGIT)
