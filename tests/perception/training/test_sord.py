from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from sevnav.perception.training.sord import (
    driveability_loss,
    levels_to_target,
    sord_soft_labels,
    sord_table,
)

# reference paper-method.md §2, soft labels per true rank 1, 2, 3 (4 decimals)
REFERENCE = {
    "logl2": [[0.5215, 0.3225, 0.1560], [0.2507, 0.4054, 0.3439], [0.1393, 0.3951, 0.4657]],
    "l1": [[0.6652, 0.2447, 0.0900], [0.2119, 0.5761, 0.2119], [0.0900, 0.2447, 0.6652]],
    "l2": [[0.7214, 0.2654, 0.0132], [0.2119, 0.5761, 0.2119], [0.0132, 0.2654, 0.7214]],
}


@pytest.mark.parametrize("distance", sorted(REFERENCE))
def test_soft_labels_match_reference_table(distance):
    target = torch.tensor([[[0, 1, 2, -1]]])
    q = sord_soft_labels(target, distance=distance)
    assert q.shape == (1, 3, 1, 4) and q.dtype == torch.float32
    got = q[0, :, 0, :3].T.numpy()
    np.testing.assert_allclose(got, REFERENCE[distance], atol=5e-5)
    np.testing.assert_allclose(sord_table(distance=distance).numpy(), got, atol=1e-6)


def test_logl2_labels_are_asymmetric_for_possible():
    q = sord_table()[1]
    assert q[2] > q[0]  # preferable 0.344 > impossible 0.251


def test_void_rows_are_zero_and_valid_rows_sum_to_one():
    torch.manual_seed(0)
    target = torch.randint(-1, 3, (2, 5, 7))
    q = sord_soft_labels(target)
    assert torch.isfinite(q).all()
    sums = q.sum(dim=1)
    void = target < 0
    assert void.any() and (~void).any()
    assert torch.all(sums[void] == 0)
    torch.testing.assert_close(sums[~void], torch.ones(int((~void).sum())))


def test_alpha_sharpens_labels():
    assert sord_table(alpha=2.0)[0, 0] > sord_table(alpha=1.0)[0, 0]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"distance": "logl1"}, "distance must be one of"),
        ({"ranks": (0.0, 1.0, 2.0)}, "positive ranks"),
        ({"ranks": (1.0,)}, "at least 2"),
        ({"alpha": float("nan")}, "alpha must be finite"),
    ],
)
def test_bad_sord_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sord_table(**kwargs)


@pytest.mark.parametrize(
    ("target", "match"),
    [
        (torch.zeros(2, 3, 4, dtype=torch.float32), "integer class indices"),
        (torch.zeros(3, 4, dtype=torch.int64), r"\(B, H, W\)"),
        (torch.full((1, 2, 2), 3), "got range"),
        (torch.full((1, 2, 2), -2), "got range"),
    ],
)
def test_bad_targets(target, match):
    with pytest.raises(ValueError, match=match):
        sord_soft_labels(target)


def _f(t: torch.Tensor) -> float:
    return t.detach().item()


def _case(seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    logits = torch.randn(2, 3, 4, 5, generator=g, requires_grad=True)
    target = torch.randint(0, 3, (2, 4, 5), generator=g)
    target[0, 0, :] = -1
    target[1, :2, 1] = -1
    return logits, target


def _manual_loss(logits, target, weights=None):
    """Σ_valid w·KL(q‖p) / N_valid, one pixel at a time in numpy (float64)."""
    z = logits.detach().double().numpy()
    t = target.numpy()
    w = np.ones(t.shape) if weights is None else weights.numpy()
    table = sord_table().numpy()
    total, n = 0.0, 0
    for b, i, j in np.ndindex(t.shape):
        if t[b, i, j] < 0:
            continue
        logp = z[b, :, i, j] - np.log(np.exp(z[b, :, i, j]).sum())
        q = table[t[b, i, j]]
        total += w[b, i, j] * float(np.sum(q * (np.log(q) - logp)))
        n += 1
    return total / n


def test_loss_is_weighted_kl_over_valid_pixel_count():
    logits, target = _case()
    weights = torch.rand(target.shape, generator=torch.Generator().manual_seed(1)) * 10
    loss = driveability_loss(logits, target, weights=weights)
    assert _f(loss) == pytest.approx(_manual_loss(logits, target, weights), rel=1e-5)
    unweighted = driveability_loss(logits, target)
    assert _f(unweighted) == pytest.approx(_manual_loss(logits, target), rel=1e-5)
    # normalised by the valid-pixel count, not by the weight sum: doubling weights doubles loss
    doubled = driveability_loss(logits, target, weights=2 * weights)
    assert _f(doubled) == pytest.approx(2 * _f(loss), rel=1e-6)


def test_loss_normalises_over_the_whole_batch_not_per_image():
    logits, target = _case()
    target[0, 2:, :] = -1  # image 0 keeps 5 valid pixels (row 1), image 1 keeps 18
    per_image = [driveability_loss(logits[i : i + 1], target[i : i + 1]) for i in range(2)]
    n = [int((target[i] >= 0).sum()) for i in range(2)]
    batch = driveability_loss(logits, target)
    expected = (per_image[0] * n[0] + per_image[1] * n[1]) / (n[0] + n[1])
    assert _f(batch) == pytest.approx(_f(expected), rel=1e-6)
    assert _f(batch) != pytest.approx(_f(sum(per_image)) / 2, rel=1e-3)


def test_void_pixels_contribute_nothing():
    logits, target = _case()
    void = target < 0
    weights = torch.ones(target.shape)
    weights[void] = float("nan")  # ignored on void pixels
    loss = driveability_loss(logits, target, weights=weights)
    loss.backward()
    grad = logits.grad.permute(0, 2, 3, 1)
    assert torch.isfinite(logits.grad).all()
    assert torch.all(grad[void] == 0)
    assert torch.all(grad[~void].abs().sum(-1) > 0)
    changed = logits.detach().clone()
    changed.permute(0, 2, 3, 1)[void] = 100.0
    assert _f(driveability_loss(changed, target)) == pytest.approx(_f(loss), rel=1e-6)


def test_loss_is_zero_when_prediction_equals_soft_labels():
    target = torch.tensor([[[0, 1], [2, -1]]])
    q = sord_soft_labels(target)
    logits = torch.where(q > 0, q, 1.0).log()  # softmax(log q) = q
    assert _f(driveability_loss(logits, target)) == pytest.approx(0.0, abs=1e-6)


def test_one_hot_equals_cross_entropy_on_valid_pixels():
    logits, target = _case()
    ours = driveability_loss(logits, target, soft=False)
    ref = F.cross_entropy(logits, target, ignore_index=-1)
    torch.testing.assert_close(ours, ref)


def test_one_hot_works_for_object_classes():
    logits = torch.randn(1, 30, 4, 4)
    target = torch.randint(-1, 30, (1, 4, 4))
    ref = F.cross_entropy(logits, target, ignore_index=-1)
    torch.testing.assert_close(driveability_loss(logits, target, soft=False), ref)


def test_no_valid_pixel_gives_zero_with_grad():
    logits = torch.randn(1, 3, 2, 2, requires_grad=True)
    loss = driveability_loss(logits, torch.full((1, 2, 2), -1))
    assert _f(loss) == 0.0 and loss.requires_grad
    loss.backward()
    assert torch.all(logits.grad == 0)


@pytest.mark.parametrize(
    ("logits", "target", "weights", "match"),
    [
        (torch.zeros(1, 3, 2, 2), torch.zeros(1, 2, 3, dtype=torch.int64), None, "does not match"),
        (torch.zeros(1, 3, 2, 2), torch.zeros(1, 2, 2, dtype=torch.int64), torch.ones(2, 2), "w"),
        (torch.zeros(1, 4, 2, 2), torch.zeros(1, 2, 2, dtype=torch.int64), None, "one rank per"),
        (torch.zeros(3, 2, 2), torch.zeros(1, 2, 2, dtype=torch.int64), None, r"\(B, C, H, W\)"),
    ],
)
def test_loss_rejects_mismatched_inputs(logits, target, weights, match):
    with pytest.raises(ValueError, match=match):
        driveability_loss(logits, target, weights=weights)


def test_levels_to_target():
    levels = np.array([[0, 1], [2, 3]], dtype=np.uint8)
    levels.setflags(write=False)
    t = levels_to_target(levels)
    assert t.dtype == torch.int64
    assert t.tolist() == [[-1, 0], [1, 2]]
    assert levels_to_target(torch.from_numpy(levels.copy())[None]).tolist() == [t.tolist()]


@pytest.mark.parametrize(
    ("levels", "match"),
    [
        (np.array([[4]], np.uint8), "got range"),
        (np.array([[1.0]]), "integer"),
        (torch.tensor([[1.0]]), "integer"),
        ([[1, 2]], "numpy array or a tensor"),
    ],
)
def test_levels_to_target_rejects(levels, match):
    with pytest.raises(ValueError, match=match):
        levels_to_target(levels)


def _teacher_probs(shape, seed=3):
    g = torch.Generator().manual_seed(seed)
    return torch.softmax(torch.randn(shape, generator=g) * 2, dim=1)


@pytest.mark.parametrize("soft", [True, False])
def test_teacher_mixes_into_the_target(soft):
    logits, target = _case()
    teacher = _teacher_probs(logits.shape)
    plain = driveability_loss(logits, target, soft=soft)
    assert _f(
        driveability_loss(logits, target, soft=soft, teacher=teacher, teacher_weight=0.0)
    ) == (pytest.approx(_f(plain), rel=1e-6))
    lam = 0.3
    mixed = driveability_loss(logits, target, soft=soft, teacher=teacher, teacher_weight=lam)
    # by hand: q = (1 − λ)·q_label + λ·teacher, KL(q ‖ p) over the valid pixels
    label = (
        sord_soft_labels(target) if soft else F.one_hot(target.clamp(min=0), 3).permute(0, 3, 1, 2)
    )
    q = (1 - lam) * label.float() + lam * teacher
    log_p = F.log_softmax(logits, dim=1)
    per_pixel = (torch.xlogy(q, q) - q * log_p).sum(1)
    valid = target >= 0
    assert _f(mixed) == pytest.approx(_f(per_pixel[valid].mean()), rel=1e-5)


def test_teacher_alone_is_minimal_at_the_teachers_probabilities():
    _, target = _case()
    teacher = _teacher_probs((2, 3, *target.shape[1:]))
    at_teacher = teacher.log().requires_grad_(True)
    loss = driveability_loss(at_teacher, target, teacher=teacher, teacher_weight=1.0)
    assert _f(loss) == pytest.approx(0.0, abs=1e-6)
    loss.backward()
    assert float(at_teacher.grad.abs().max()) < 1e-6  # a minimum: no gradient
    elsewhere = driveability_loss(
        torch.zeros_like(teacher), target, teacher=teacher, teacher_weight=1.0
    )
    assert _f(elsewhere) > 0.01


def test_teacher_on_void_pixels_reaches_neither_loss_nor_gradient():
    logits, target = _case()
    void = target < 0
    teacher = _teacher_probs(logits.shape)
    dirty = teacher.clone()
    dirty.permute(0, 2, 3, 1)[void] = float("nan")
    loss = driveability_loss(logits, target, teacher=dirty, teacher_weight=0.5)
    loss.backward()
    assert torch.isfinite(logits.grad).all()
    assert torch.all(logits.grad.permute(0, 2, 3, 1)[void] == 0)
    clean = driveability_loss(logits.detach(), target, teacher=teacher, teacher_weight=0.5)
    assert _f(loss) == pytest.approx(_f(clean), rel=1e-6)


@pytest.mark.parametrize(
    ("teacher", "weight", "match"),
    [
        (torch.full((2, 3, 2, 2), 1 / 3), 0.5, "logits' shape"),
        (torch.ones(2, 3, 4, 5, dtype=torch.int64), 0.5, "float tensor"),
        (None, 1.5, r"\[0, 1\]"),
    ],
)
def test_bad_teacher_inputs_are_refused(teacher, weight, match):
    logits, target = _case()
    if teacher is None:
        teacher = _teacher_probs(logits.shape)
    with pytest.raises(ValueError, match=match):
        driveability_loss(logits, target, teacher=teacher, teacher_weight=weight)
