from __future__ import annotations

import math

import numpy as np
import pytest

from sevnav.perception.loss_weights import loss_weight_map
from sevnav.perception.metrics import DriveabilityMetrics

GT = np.array([[1, 1, 2, 3], [3, 0, 1, 3]], np.uint8)
PRED = np.array([[1, 3, 2, 3], [2, 2, 3, 3]], np.uint8)
W = np.array([[1.0, 0.5, 1.0, 2.0], [1.0, 9.0, 0.25, 4.0]])


def test_hand_computed_example():
    m = DriveabilityMetrics()
    m.update(PRED, GT, weights=W)
    r = m.compute()
    # 7 valid pixels ((1, 1) is void). Red gt at (0,0) (0,1) (1,2); only (0,0) predicted red.
    assert r["R"] == pytest.approx(1 / 3)
    assert r["Rw"] == pytest.approx(1.0 / (1.0 + 0.5 + 0.25))
    # predicted green at (0,1) (0,3) (1,2) (1,3); green gt at (0,3) (1,3)
    assert r["P"] == pytest.approx(2 / 4)
    assert r["Pw"] == pytest.approx((2.0 + 4.0) / (0.5 + 2.0 + 0.25 + 4.0))
    # errors: (0,1) 1↔3, (1,0) 3→2, (1,2) 1↔3 → two of three are 2-level confusions
    assert r["MS"] == pytest.approx(2 / 3)
    assert r["RMSE"] == pytest.approx(math.sqrt((4 + 1 + 4) / 7))
    assert (r["n_images"], r["n_pixels"]) == (1, 7)
    assert isinstance(r["n_pixels"], int)


def test_void_pixels_are_ignored_whatever_is_predicted():
    a, b = DriveabilityMetrics(), DriveabilityMetrics()
    other = PRED.copy()
    other[1, 1] = 1
    a.update(PRED, GT, weights=W)
    b.update(other, GT, weights=np.where(GT == 0, 123.0, W))
    assert a.compute() == b.compute()


def test_sums_are_global_not_a_mean_of_images():
    m = DriveabilityMetrics()
    m.update(PRED, GT, weights=W)
    ones = np.ones((2, 2), np.uint8)
    m.update(ones, ones, weights=np.ones((2, 2)))
    r = m.compute()
    assert r["R"] == pytest.approx((1 + 4) / (3 + 4))
    assert r["R"] != pytest.approx((1 / 3 + 1) / 2)
    assert r["RMSE"] == pytest.approx(math.sqrt(9 / 11))
    assert (r["n_images"], r["n_pixels"]) == (2, 11)


def test_default_weights_are_the_evaluation_lw_map():
    rng = np.random.default_rng(0)
    gt = np.kron(rng.integers(0, 4, (4, 5)), np.ones((8, 8), int)).astype(np.uint8)
    pred = rng.integers(1, 4, gt.shape).astype(np.uint8)
    a, b = DriveabilityMetrics(), DriveabilityMetrics()
    a.update(pred, gt)
    b.update(pred, gt, weights=loss_weight_map(gt, (0.1, 1.0)))
    assert a.compute() == b.compute()
    assert a.compute()["Rw"] != pytest.approx(a.compute()["R"])


def test_undefined_ratios_are_nan():
    empty = DriveabilityMetrics().compute()
    assert all(math.isnan(empty[k]) for k in ("R", "Rw", "P", "Pw", "MS", "RMSE"))
    assert (empty["n_images"], empty["n_pixels"]) == (0, 0)
    m = DriveabilityMetrics()
    twos = np.full((3, 3), 2, np.uint8)
    m.update(twos, twos, weights=np.ones((3, 3)))
    r = m.compute()
    assert math.isnan(r["R"]) and math.isnan(r["P"]) and math.isnan(r["MS"])
    assert r["RMSE"] == 0.0


@pytest.mark.parametrize(
    ("pred", "gt", "weights", "match"),
    [
        (np.zeros((2, 2), np.uint8), np.ones((2, 2), np.uint8), None, "pred_levels must hold 1..3"),
        (np.ones((2, 2), np.uint8), np.full((2, 2), 4, np.uint8), None, "gt_levels must hold"),
        (np.ones((2, 2), np.uint8), np.ones((2, 3), np.uint8), None, "differ in shape"),
        (np.ones((2, 2)), np.ones((2, 2), np.uint8), None, "integer"),
        (np.ones((2, 2), np.uint8), np.ones((2, 2), np.uint8), np.ones((3, 3)), "weights must"),
        (np.ones((2, 2), np.uint8), np.ones((2, 2), np.uint8), np.full((2, 2), np.nan), "finite"),
    ],
)
def test_bad_inputs(pred, gt, weights, match):
    with pytest.raises(ValueError, match=match):
        DriveabilityMetrics().update(pred, gt, weights=weights)


def test_merged_accumulators_equal_one_fed_every_image():
    rng = np.random.default_rng(7)
    images = [
        (rng.integers(1, 4, (6, 9), dtype=np.uint8), rng.integers(0, 4, (6, 9), dtype=np.uint8))
        for _ in range(5)
    ]
    whole, parts = DriveabilityMetrics(), [DriveabilityMetrics(), DriveabilityMetrics()]
    for i, (pred, gt) in enumerate(images):
        whole.update(pred, gt)
        parts[i % 2].update(pred, gt)  # interleaved chunks
    merged = DriveabilityMetrics()
    for part in reversed(parts):
        merged.merge(part)
    a, b = whole.compute(), merged.compute()
    assert a["n_images"] == b["n_images"] == 5 and a["n_pixels"] == b["n_pixels"]
    for key in ("R", "P", "MS", "RMSE"):  # integer counts: exact
        assert b[key] == a[key]
    for key in ("Rw", "Pw"):  # float sums in another order
        assert b[key] == pytest.approx(a[key], rel=1e-12)
