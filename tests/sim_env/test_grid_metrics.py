import math

import numpy as np
import pytest

from sevnav.costmap import Costmap, GroundProjector
from sevnav.sim_env.grid_metrics import (
    GRID_METRIC_KEYS,
    GridMetrics,
    ProjectedGridMetrics,
    class_grid_counts,
    grid_counts,
)

# 1 m cells, origin x = 1.5 m: column i has its centre at x = 2 + i m, so the band edges
# 3, 10 and 20 m are cell centres (columns 1, 8 and 18); three rows at y = -0.5, 0.5, 1.5 m.
NX, NY = 19, 3


def _col(x: float) -> int:
    return int(x - 2)


def _costmap(lethal: np.ndarray) -> Costmap:
    return Costmap(np.zeros((NY, NX), np.float32), lethal, 1.0, (1.5, -1.0))


def _scene() -> tuple[np.ndarray, np.ndarray]:
    gt = np.zeros((NY, NX), np.uint8)
    lethal = np.zeros((NY, NX), bool)
    # near band [3, 10): impossible cells at x = 3 (edge, in), 6 and 9.
    gt[0, _col(3)] = 1
    gt[2, _col(6)] = 1
    gt[1, _col(9)] = 1
    lethal[2, _col(6)] = True  # found; x = 3 and x = 9 are missed
    # outside the near band: x = 2 (below) and x = 10 (edge, out), both missed, never counted
    gt[1, _col(2)] = 1
    gt[0, _col(10)] = 1
    # far band [10, 20): free cells at x = 10 (edge, in), 13, 19; a free cell at 20 (edge, out)
    gt[1, _col(10)] = 3
    gt[2, _col(13)] = 2
    gt[1, _col(19)] = 2
    gt[0, _col(20)] = 2
    lethal[1, _col(10)] = True  # one far free cell made lethal
    lethal[0, _col(20)] = True  # outside the band: not counted
    lethal[0, _col(15)] = True  # unknown ground truth: not counted
    # free cells in the near band are not the near metric's business
    gt[2, _col(4)] = 3
    lethal[2, _col(4)] = True
    return gt, lethal


def test_grid_counts_band_edges_are_half_open():
    gt, lethal = _scene()
    assert grid_counts(gt, _costmap(lethal)) == (3, 1, 3, 2)


def test_grid_metrics_fractions_of_one_frame():
    gt, lethal = _scene()
    metrics = GridMetrics()
    metrics.update(gt, _costmap(lethal))
    result = metrics.compute()
    assert tuple(result) == GRID_METRIC_KEYS
    assert result["far_lethal"] == pytest.approx(1 / 3)
    assert result["near_missed"] == pytest.approx(2 / 3)


def test_grid_metrics_pool_cells_not_frame_shares():
    gt, lethal = _scene()
    second_gt = np.zeros((NY, NX), np.uint8)
    second_gt[:, _col(12)] = 2  # three far free cells, none lethal; no near impossible cell
    metrics = GridMetrics()
    metrics.update(gt, _costmap(lethal))
    metrics.update(second_gt, _costmap(np.zeros((NY, NX), bool)))
    result = metrics.compute()
    assert result["far_lethal"] == pytest.approx(1 / 6)  # not the mean of 1/3 and 0
    assert result["near_missed"] == pytest.approx(2 / 3)
    assert metrics.n_frames == 2


def test_grid_metrics_are_nan_when_a_band_is_empty():
    assert all(math.isnan(v) for v in GridMetrics().compute().values())
    gt = np.zeros((NY, NX), np.uint8)
    gt[0, _col(12)] = 1  # impossible, but in the far band: neither metric has a cell
    gt[0, _col(5)] = 2  # free, but in the near band
    metrics = GridMetrics()
    metrics.update(gt, _costmap(np.ones((NY, NX), bool)))
    assert all(math.isnan(v) for v in metrics.compute().values())


def test_grid_metrics_configurable_bands():
    gt, lethal = _scene()
    metrics = GridMetrics(far_band=(19.0, 21.0), near_band=(2.0, 3.0))
    metrics.update(gt, _costmap(lethal))
    assert metrics.compute() == {"far_lethal": 0.5, "near_missed": 1.0}


@pytest.mark.parametrize(
    ("gt", "message"),
    [
        (np.zeros((NY, NX + 1), np.uint8), "shape"),
        (np.zeros((NY, NX), np.int32), "uint8"),
    ],
)
def test_grid_counts_reject_mismatched_ground_truth(gt, message):
    with pytest.raises(ValueError, match=message):
        grid_counts(gt, _costmap(np.zeros((NY, NX), bool)))


def test_grid_metrics_reject_bad_bands():
    with pytest.raises(ValueError, match="far_band"):
        GridMetrics(far_band=(10.0, 10.0))


def test_projected_grid_metrics_project_labels_and_probabilities(small_frames):
    frame = small_frames[0]
    camera = small_frames.camera
    probs = np.stack([frame.levels == k for k in (1, 2, 3)]).astype(np.float32)
    probs[:, frame.levels == 0] = 1 / 3
    sizes = []

    def camera_for_size(size):
        sizes.append(size)
        return camera

    projected = ProjectedGridMetrics(camera_for_size, resolution=0.2, x_range=(0.0, 12.0))
    projected.update(frame.levels, probs)
    projected.update(frame.levels, probs)
    assert sizes == [frame.levels.shape]  # one projector per image size

    projector = GroundProjector(camera, 0.2, (0.0, 12.0), (-10.0, 10.0))
    expected = GridMetrics()
    for _ in range(2):
        expected.update(projector.project_labels(frame.levels), projector.costmap(probs))
    assert projected.compute() == expected.compute()
    assert projected.metrics.near_impossible > 0

    # a prediction that sees no obstacle misses every near impossible cell
    blind = np.zeros_like(probs)
    blind[2] = 1.0
    missed = ProjectedGridMetrics(lambda size: camera, resolution=0.2, x_range=(0.0, 12.0))
    missed.update(frame.levels, blind)
    assert missed.compute()["near_missed"] == 1.0


def _scene_classes(gt: np.ndarray) -> np.ndarray:
    """Classes of the scene's cells: 5 = wall (near x = 3 and 9, missed), 8 = car (near x = 6,
    found; far x = 10, made lethal), 2 = road (the other far cells), 255 void elsewhere."""
    classes = np.full(gt.shape, 255, np.uint8)
    classes[gt == 1] = 5
    classes[2, _col(6)] = 8
    classes[(gt == 2) | (gt == 3)] = 2
    classes[1, _col(10)] = 8
    return classes


def test_class_grid_counts_split_the_frame_counts_by_class():
    gt, lethal = _scene()
    counts = class_grid_counts(gt, _scene_classes(gt), _costmap(lethal))
    assert counts == {2: (2, 0, 0, 0), 5: (0, 0, 2, 2), 8: (1, 1, 1, 0)}
    total = tuple(sum(c[i] for c in counts.values()) for i in range(4))
    assert total == grid_counts(gt, _costmap(lethal))


def test_class_grid_counts_leave_out_void_classes_and_check_shapes():
    gt, lethal = _scene()
    classes = _scene_classes(gt)
    classes[1, _col(9)] = 255  # a missed wall cell without a class
    counts = class_grid_counts(gt, classes, _costmap(lethal))
    assert counts[5] == (0, 0, 1, 1)
    with pytest.raises(ValueError, match="class grid has shape"):
        class_grid_counts(gt, classes[:, :-1], _costmap(lethal))
    with pytest.raises(ValueError, match="classes must be uint8"):
        class_grid_counts(gt, classes.astype(np.int32), _costmap(lethal))


def test_projected_grid_metrics_per_class(small_frames):
    frame = small_frames[0]
    camera = small_frames.camera
    blind = np.zeros((3, *frame.levels.shape), np.float32)
    blind[2] = 1.0  # everything preferable: every near impossible cell is missed
    classes = np.where(frame.levels == 1, 1, 0).astype(np.uint8)  # 1 obstacle, 0 ground
    classes[frame.levels == 0] = 255
    projected = ProjectedGridMetrics(lambda size: camera, resolution=0.2, x_range=(0.0, 12.0))
    projected.update(frame.levels, blind, classes)
    projected.update(frame.levels, blind)  # no class map: in the totals only
    per_class = projected.compute_per_class(["ground", "obstacle"])
    assert list(per_class) == ["ground", "obstacle"]
    obstacle, ground = per_class["obstacle"], per_class["ground"]
    assert obstacle["near_impossible_cells"] * 2 == projected.metrics.near_impossible > 0
    assert obstacle["near_missed"] == 1.0 and math.isnan(obstacle["far_lethal"])
    assert ground["near_impossible_cells"] == 0 and math.isnan(ground["near_missed"])
    assert ground["far_free_cells"] * 2 == projected.metrics.far_free
    with pytest.raises(ValueError, match="class index 1 on the grid, but only 1 names"):
        projected.compute_per_class(["ground"])


def _fixed_camera(camera, size):
    return camera


def test_merged_chunks_equal_one_accumulator_and_pickles_drop_the_projectors(small_frames):
    import functools
    import pickle

    camera_for_size = functools.partial(_fixed_camera, small_frames.camera)  # picklable
    frames = [small_frames[i] for i in range(3)]
    blind = [np.stack([np.zeros_like(f.levels), f.levels == 2, f.levels != 2]).astype(np.float32)
             for f in frames]  # fmt: skip
    classes = [np.where(f.levels == 1, 1, 0).astype(np.uint8) for f in frames]
    whole = ProjectedGridMetrics(camera_for_size, resolution=0.2, x_range=(0.0, 12.0))
    for f, p, c in zip(frames, blind, classes, strict=True):
        whole.update(f.levels, p, c)
    first = whole.empty_like()
    assert first.metrics.n_frames == 0 and first._projectors is whole._projectors
    first.update(frames[0].levels, blind[0], classes[0])
    second = pickle.loads(pickle.dumps(whole.empty_like(), protocol=5))  # as sent to a worker
    assert second._projectors == {} and second.camera_for_size is not None
    for f, p, c in zip(frames[1:], blind[1:], classes[1:], strict=True):
        second.update(f.levels, p, c)
    merged = ProjectedGridMetrics(camera_for_size, resolution=0.2, x_range=(0.0, 12.0))
    merged.merge(second)  # in any order
    merged.merge(first)
    assert merged.compute() == whole.compute()
    assert vars(merged.metrics) == vars(whole.metrics)
    names = ["ground", "obstacle"]
    assert merged.compute_per_class(names) == whole.compute_per_class(names)


def test_merging_grid_metrics_of_other_bands_is_refused():
    with pytest.raises(ValueError, match="cannot merge grid metrics of bands"):
        GridMetrics().merge(GridMetrics(far_band=(5.0, 20.0)))
