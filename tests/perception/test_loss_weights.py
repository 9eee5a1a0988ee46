from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from sevnav.perception.loss_weights import loss_weight_map


def _two_regions(h: int = 60, w: int = 80, split: int = 20) -> np.ndarray:
    """Impossible on the left, preferable on the right of column ``split``."""
    levels = np.full((h, w), 3, np.uint8)
    levels[:, :split] = 1
    return levels


def _loop_reference(levels: np.ndarray, out_range, beta: float = 30.0) -> np.ndarray:
    """The paper's recipe pixel by pixel (edges from explicit 2×2 Roberts differences)."""
    lv = levels.astype(np.float64)
    h, w = lv.shape
    edge = np.zeros((h, w), bool)
    for i in range(1, h - 1):  # the 1-px border stays edge-free
        for j in range(1, w - 1):
            pos = lv[i, j] - lv[i + 1, j + 1]
            neg = lv[i, j + 1] - lv[i + 1, j]
            edge[i, j] = pos != 0 or neg != 0
    dist = cv2.distanceTransform(np.where(edge, 0, 255).astype(np.uint8), cv2.DIST_L2, 5)
    out = np.zeros((h, w))
    for i in range(h):
        hh = i / h
        for j in range(w):
            wd = 1.0 - math.exp(-float(dist[i, j]) / (1.0 + beta * (1.0 - hh * hh) ** 2))
            out[i, j] = wd * hh
    lo, hi = out_range
    return lo + (out - out.min()) * (hi - lo) / (out.max() - out.min())


def test_two_region_map():
    levels = _two_regions()
    w = loss_weight_map(levels, (0.0, 10.0))
    assert w.shape == levels.shape and w.dtype == np.float32
    assert w.min() == pytest.approx(0.0) and w.max() == pytest.approx(10.0)
    np.testing.assert_allclose(w[0], 0.0, atol=1e-6)  # top row: h = 0
    edge_col = 19  # Roberts marks the pixel left of the change at column 20
    np.testing.assert_allclose(w[1:-1, edge_col], 0.0, atol=1e-6)
    row, col = np.unravel_index(np.argmax(w), w.shape)
    assert row == levels.shape[0] - 1
    assert abs(col - edge_col) >= 10  # far from the edge
    # the weight grows with the distance to the edge on the bottom row and with the row
    assert w[-2, edge_col + 1] < w[-2, edge_col + 5]
    assert np.all(np.diff(w[:, 60]) > 0)


@pytest.mark.parametrize("out_range", [(0.0, 10.0), (0.1, 1.0)])
def test_matches_pixel_loop_reference(out_range):
    rng = np.random.default_rng(0)
    levels = np.kron(rng.integers(0, 4, (5, 6)), np.ones((6, 6), int)).astype(np.uint8)
    np.testing.assert_allclose(
        loss_weight_map(levels, out_range), _loop_reference(levels, out_range), atol=1e-5
    )


def test_range_endpoints_for_evaluation_weights():
    w = loss_weight_map(_two_regions(), (0.1, 1.0))
    assert w.min() == pytest.approx(0.1) and w.max() == pytest.approx(1.0)


def test_void_boundaries_count_as_edges():
    levels = np.full((40, 40), 3, np.uint8)
    levels[:, 25:] = 0
    w = loss_weight_map(levels, (0.0, 1.0))
    np.testing.assert_allclose(w[1:-1, 24], 0.0, atol=1e-6)


def test_no_edges_gives_the_height_ramp():
    w = loss_weight_map(np.full((5, 3), 2, np.uint8), (0.0, 1.0))
    np.testing.assert_allclose(w, np.repeat([[0.0], [0.25], [0.5], [0.75], [1.0]], 3, axis=1))


def test_edges_on_the_image_border_are_dropped():
    # a change between columns 0 and 1 marks column 0 only: the zeroed border removes it
    levels = np.full((6, 8), 3, np.uint8)
    levels[:, 0] = 1
    np.testing.assert_allclose(
        loss_weight_map(levels), loss_weight_map(np.full((6, 8), 3, np.uint8))
    )


@pytest.mark.parametrize("levels", [np.full((1, 9), 2, np.uint8), np.ones((1, 1), np.uint8)])
def test_constant_map_gets_the_upper_end(levels):
    np.testing.assert_array_equal(loss_weight_map(levels, (0.1, 1.0)), 1.0)


def test_beta_slows_growth_near_the_top():
    levels = _two_regions()
    mid = levels.shape[0] // 3
    assert loss_weight_map(levels, beta=0.0)[mid, 25] > loss_weight_map(levels, beta=30.0)[mid, 25]


@pytest.mark.parametrize(
    ("levels", "kwargs", "match"),
    [
        (np.zeros((2, 2, 3), np.uint8), {}, r"non-empty \(H, W\)"),
        (np.zeros((0, 4), np.uint8), {}, r"non-empty \(H, W\)"),
        (np.zeros((4, 4)), {}, "integer"),
        (np.zeros((4, 4), np.uint8), {"out_range": (1.0, 1.0)}, "low < high"),
        (np.zeros((4, 4), np.uint8), {"beta": -1.0}, "beta"),
    ],
)
def test_bad_inputs(levels, kwargs, match):
    with pytest.raises(ValueError, match=match):
        loss_weight_map(levels, **kwargs)
