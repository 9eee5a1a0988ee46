import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from sevnav.costmap import (
    DEFAULT_CAUTION,
    DEFAULT_SAMPLING,
    MAX_SAMPLES,
    CameraModel,
    GroundProjector,
    Sampling,
    cautious_probs,
    severity_cost,
)


def _samples(seed: int, n: int = 16, shape=(4, 5)) -> np.ndarray:
    """``(n, 3, *shape)`` random probability samples (Dirichlet, skewed per channel)."""
    rng = np.random.default_rng(seed)
    return rng.dirichlet([1.0, 2.0, 3.0], size=(n, *shape)).transpose(0, 3, 1, 2)


def test_golden_pixel():
    mean = np.array([0.3, 0.3, 0.4], np.float32).reshape(3, 1, 1)
    std = np.array([0.25, 0.1, 0.2], np.float32).reshape(3, 1, 1)
    q = cautious_probs(mean, std, k=1.0)[:, 0, 0]
    # F1* = 0.3 + 0.25 = 0.55; F2* = 0.6 + σ3 (0.2) = 0.8
    np.testing.assert_allclose(q, [0.55, 0.25, 0.2], atol=1e-6)
    np.testing.assert_allclose(
        cautious_probs(mean, std, k=2.0)[:, 0, 0], [0.8, 0.2, 0.0], atol=1e-6
    )


def test_no_uncertainty_is_the_mean():
    mean = _samples(0).mean(axis=0)
    np.testing.assert_allclose(cautious_probs(mean, np.zeros_like(mean)), mean, atol=1e-6)
    np.testing.assert_allclose(cautious_probs(mean, mean, k=0.0), mean, atol=1e-6)


def test_a_distribution_that_bounds_impossible_and_severity_from_above():
    draws = _samples(1)
    mean, std = draws.mean(axis=0), draws.std(axis=0)
    for k in (0.5, 1.0, 3.0):
        q = cautious_probs(mean, std, k=k)
        assert q.dtype == np.float32 and q.shape == mean.shape
        assert q.min() >= 0.0
        np.testing.assert_allclose(q.sum(axis=0), 1.0, atol=1e-6)
        np.testing.assert_allclose(q[0], np.minimum(mean[0] + k * std[0], 1.0), atol=1e-6)
        # unclipped, the cost is at least the mean severity plus k MC standard deviations of
        # the severity; clipped (a bound past 1), at least the mean severity
        severity = severity_cost(draws.transpose(1, 0, 2, 3))  # (n, H, W)
        cost = severity_cost(q)
        unclipped = (mean[0] + k * std[0] <= 1.0) & (mean[0] + mean[1] + k * std[2] <= 1.0)
        bound = severity.mean(axis=0) + k * severity.std(axis=0)
        assert unclipped.any()
        assert (cost[unclipped] >= bound[unclipped] - 1e-6).all()
        assert (cost >= severity.mean(axis=0) - 1e-6).all()


def test_more_caution_never_lowers_cost_or_p_impossible():
    draws = _samples(2)
    mean, std = draws.mean(axis=0), draws.std(axis=0)
    low, high = cautious_probs(mean, std, k=0.5), cautious_probs(mean, std, k=2.0)
    assert (high[0] >= low[0]).all()
    assert (severity_cost(high) >= severity_cost(low) - 1e-7).all()


def test_uncertain_pixels_become_lethal_in_the_projected_costmap():
    cam = CameraModel.from_fov((60, 80), hfov_deg=60.0, height=1.2, pitch_deg=20.0)
    proj = GroundProjector(cam, resolution=0.2, x_range=(0.0, 6.0), y_range=(-3.0, 3.0))
    mean = np.zeros((3, 60, 80), np.float32)
    mean[0], mean[2] = 0.4, 0.6  # below the lethal probability 0.5 everywhere
    std = np.zeros_like(mean)
    std[0, :, 40:] = std[2, :, 40:] = 0.2  # unsure on the right half of the image (y < 0)
    plain = proj.costmap(mean)
    cautious = proj.costmap(cautious_probs(mean, std))
    assert not plain.lethal.any()
    ys = proj.spec.cell_centres()[1]
    right, left = proj.known & (ys < -0.5), proj.known & (ys > 0.5)
    assert cautious.lethal[right].all() and not cautious.lethal[left].any()
    assert (cautious.cost[right] > plain.cost[right]).all()
    np.testing.assert_allclose(cautious.cost[left], plain.cost[left], atol=1e-6)


@pytest.mark.parametrize(
    ("probs", "std", "k", "message"),
    [
        (np.zeros((2, 3, 3)), np.zeros((2, 3, 3)), 1.0, "probs must be"),
        (np.zeros((3, 3, 3)), np.zeros((3, 3, 4)), 1.0, "must match"),
        (np.zeros((3, 3, 3)), np.full((3, 3, 3), -1.0), 1.0, "std must be finite and >= 0"),
        (np.full((3, 3, 3), np.nan), np.zeros((3, 3, 3)), 1.0, "probs must be finite"),
        (np.zeros((3, 3, 3)), np.zeros((3, 3, 3)), -1.0, "k must be"),
        (np.zeros((3, 3, 3)), np.zeros((3, 3, 3)), float("inf"), "k must be"),
    ],
)
def test_bad_input(probs, std, k, message):
    with pytest.raises(ValueError, match=message):
        cautious_probs(probs, std, k=k)


# -- Sampling: one frozen value for MC-dropout samples and the caution rule ------------------


def _prediction(spread=True):
    rng = np.random.default_rng(4)
    p = rng.dirichlet((1.0, 2.0, 3.0), size=(5, 7)).transpose(2, 0, 1).astype(np.float32)
    std = rng.uniform(0.0, 0.2, p.shape).astype(np.float32) if spread else None
    return SimpleNamespace(probs=p, std=std)


def test_defaults_are_one_pass_and_the_documented_caution():
    assert DEFAULT_SAMPLING == Sampling() == Sampling(1, DEFAULT_CAUTION)
    assert (Sampling().samples, Sampling().caution, DEFAULT_CAUTION) == (1, 1.0, 1.0)
    assert Sampling().applied_caution is None  # one pass has no spread
    assert Sampling(8).applied_caution == 1.0 and Sampling(8, None).applied_caution is None
    assert Sampling(8, 2).to_json() == {"samples": 8, "caution": 2.0}
    assert Sampling(1, 2.0).to_json() == {"samples": 1, "caution": None}


def test_frozen_hashable_and_normalised():
    s = Sampling(np.int64(4), np.float32(0.5))
    assert type(s.samples) is int and type(s.caution) is float
    assert s == Sampling(4, 0.5) and hash(s) == hash(Sampling(4, 0.5))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.samples = 2  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"samples": 0}, "samples must be an int in \\[1, 64\\]"),
        ({"samples": MAX_SAMPLES + 1}, "got 65"),
        ({"samples": 100000}, "samples must be an int"),
        ({"samples": 2.0}, "samples must be an int"),
        ({"samples": True}, "samples must be an int"),
        ({"samples": "8"}, "samples must be an int"),
        ({"caution": -0.1}, "caution must be a finite number >= 0 or None"),
        ({"caution": math.inf}, "caution must be a finite number"),
        ({"caution": math.nan}, "caution must be a finite number"),
        ({"caution": True}, "caution must be a finite number"),
        ({"caution": "1"}, "caution must be a finite number"),
    ],
)
def test_bad_values_are_refused_on_construction(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        Sampling(**kwargs)


def test_probabilities_apply_the_caution_only_to_samples():
    d = _prediction()
    np.testing.assert_array_equal(Sampling().probabilities(d), d.probs)  # one pass: as given
    np.testing.assert_array_equal(Sampling(8, None).probabilities(d), d.probs)  # the mean
    cautious = Sampling(8, 1.5).probabilities(d)
    np.testing.assert_array_equal(cautious, cautious_probs(d.probs, d.std, 1.5))
    assert (cautious[0] >= d.probs[0]).all() and (cautious[0] > d.probs[0]).any()
    with pytest.raises(ValueError, match="needs the MC-dropout spread"):
        Sampling(8).probabilities(_prediction(spread=False))
    assert Sampling(1).probabilities(_prediction(spread=False)).dtype == np.float32
