import numpy as np
import pytest
from PIL import Image

from sevnav.costmap import GroundProjector
from sevnav.sim_env.predictors import make_predictor
from sevnav.sim_env.replay_env import ReplayEnv
from sevnav.sim_env.scoring import ground_truth_costmap


def _write_prediction(folder, frame, levels, expected):
    Image.fromarray(levels).save(folder / f"{frame.name}_levels.png")
    np.save(folder / f"{frame.name}_expected.npy", expected)


@pytest.fixture
def projector(small_frames, small_env_kwargs):
    kw = {k: small_env_kwargs[k] for k in ("resolution", "x_range", "y_range")}
    return GroundProjector(small_frames.camera, **kw)


def test_cached_prediction_equal_to_ground_truth_gives_its_costmap(
    tmp_path, small_frames, projector
):
    frame = small_frames[0]
    gt = ground_truth_costmap(projector.project_labels(frame.levels), projector.spec)
    levels = np.where(frame.levels == 0, 1, frame.levels).astype(np.uint8)
    expected = levels.astype(np.float32)  # a certain prediction: E = level
    _write_prediction(tmp_path, frame, levels, expected)
    cm = make_predictor("cached", predictions=tmp_path)(frame, projector, gt)
    assert np.array_equal(cm.known, projector.known)
    both = gt.known & projector.aggregated  # cells averaged over their pixels
    agree = np.abs(cm.cost - gt.cost) < 1e-5
    assert both.sum() > 300 and agree[both].mean() > 0.8  # mixed cells at level borders differ
    assert cm.lethal[gt.lethal & both].mean() > 0.9
    assert not cm.lethal[gt.known & (gt.cost == 0.0) & agree].any()


def test_cached_prediction_is_used_by_the_env(tmp_path, small_frames, small_env_kwargs):
    for frame in small_frames:
        ones = np.full(frame.levels.shape, 3, np.uint8)  # says: all preferable
        _write_prediction(tmp_path, frame, ones, np.full(ones.shape, 3.0, np.float32))
    env = ReplayEnv(small_frames, perception="cached", predictions=tmp_path, **small_env_kwargs)
    env.reset(seed=0)
    assert not env.predicted_costmap.lethal.any()
    assert np.nanmax(env.predicted_costmap.cost) < 1e-6
    assert env.ground_truth_costmap.lethal.any()


def test_cached_prediction_errors(tmp_path, small_frames, projector):
    frame = small_frames[0]
    gt = ground_truth_costmap(projector.project_labels(frame.levels), projector.spec)
    predict = make_predictor("cached", predictions=tmp_path)
    with pytest.raises(FileNotFoundError, match="sevnav predict"):
        predict(frame, projector, gt)
    _write_prediction(tmp_path, frame, np.ones((10, 10), np.uint8), np.ones((10, 10), np.float32))
    with pytest.raises(ValueError, match="expected the frame's"):
        predict(frame, projector, gt)
    bad = np.full(frame.levels.shape, 5.0, np.float32)
    _write_prediction(tmp_path, frame, np.ones(frame.levels.shape, np.uint8), bad)
    with pytest.raises(ValueError, match=r"\[1, 3\]"):
        predict(frame, projector, gt)
    with pytest.raises(FileNotFoundError):
        make_predictor("cached", predictions=tmp_path / "missing")
    with pytest.raises(ValueError, match="needs the folder"):
        make_predictor("cached")
