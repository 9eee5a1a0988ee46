import numpy as np
import pytest

from sevnav.costmap import CameraModel, GroundProjector, cautious_probs, severity_cost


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
