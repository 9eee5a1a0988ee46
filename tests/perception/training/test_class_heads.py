from __future__ import annotations

import pytest
import torch

from sevnav.perception.training.class_heads import group_class_heads, restrict_to_head
from sevnav.perception.training.sord import driveability_loss


def test_one_class_list_keeps_the_plain_names():
    heads, head_of = group_class_heads(
        [("camvid:train", "camvid", ["sky", "road"]), ("camvid:val", "camvid", ["sky", "road"])]
    )
    assert heads.names == ("sky", "road")
    assert heads.slices == ((0, 2),)
    assert head_of == [0, 0]


def test_several_class_lists_lay_heads_end_to_end_and_share_equal_lists():
    heads, head_of = group_class_heads(
        [
            ("camvid:train", "camvid", ["sky", "road", "car"]),
            ("ycor:train", "ycor", ["trail", "grass"]),
            ("camvid:val", "camvid", ["sky", "road", "car"]),
            ("mine:all", "folder", ["trail", "grass"]),  # another dataset with YCOR's list
        ]
    )
    assert heads.names == ("camvid/sky", "camvid/road", "camvid/car", "ycor/trail", "ycor/grass")
    assert heads.slices == ((0, 3), (3, 5))
    assert head_of == [0, 1, 0, 1]


def test_a_split_without_classes_is_refused():
    with pytest.raises(ValueError, match="ycor:train has no class list"):
        group_class_heads([("camvid:train", "camvid", ["sky"]), ("ycor:train", "ycor", [])])


def test_restricted_softmax_is_each_samples_own_heads_softmax():
    torch.manual_seed(0)
    logits = torch.randn(2, 5, 3, 4)
    head = torch.tensor([[0, 3], [3, 5]])  # sample 0: channels 0-2, sample 1: channels 3-4
    prob = restrict_to_head(logits, head).softmax(dim=1)
    torch.testing.assert_close(prob[0, :3], logits[0, :3].softmax(dim=0))
    torch.testing.assert_close(prob[1, 3:], logits[1, 3:].softmax(dim=0))
    assert float(prob[0, 3:].abs().max()) == 0.0 and float(prob[1, :3].abs().max()) == 0.0


def test_the_one_hot_loss_on_a_head_is_that_heads_cross_entropy_and_spares_other_heads():
    torch.manual_seed(1)
    logits = torch.randn(2, 5, 3, 4, requires_grad=True)
    target = torch.stack([torch.randint(0, 3, (3, 4)), torch.randint(3, 5, (3, 4))])
    target[0, 0, 0] = -1  # void
    head = torch.tensor([[0, 3], [3, 5]])
    loss = driveability_loss(restrict_to_head(logits, head), target, soft=False)
    ce0 = torch.nn.functional.cross_entropy(
        logits[:1, :3], target[:1], ignore_index=-1, reduction="sum"
    )
    ce1 = torch.nn.functional.cross_entropy(logits[1:, 3:], target[1:] - 3, reduction="sum")
    assert torch.isfinite(loss)
    torch.testing.assert_close(loss * (target >= 0).sum(), ce0 + ce1)
    loss.backward()
    assert logits.grad is not None
    assert float(logits.grad[0, 3:].abs().max()) == 0.0  # sample 0 never touches head 1
    assert float(logits.grad[1, :3].abs().max()) == 0.0
    assert float(logits.grad[0, :3].abs().max()) > 0.0
