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


class _NoisySegmenter:
    """Stands in for a Segmenter: MC samples from torch's generator around a fixed mean."""

    def __init__(self, shape):
        h, w = shape
        self.mean = np.zeros((3, h, w), np.float32)
        self.mean[0, :, : w // 2] = 0.4  # left half: unsure between impossible and preferable
        self.mean[2] = 1.0 - self.mean[0]
        self.calls = []

    def predict(self, image, samples=0):
        import torch

        self.calls.append(samples)
        spread = 0.0 if samples == 0 else 0.1 + 0.1 * torch.rand(1).item()
        std = np.zeros_like(self.mean)
        std[0] = std[2] = np.where(self.mean[0] > 0, spread, 0.0)
        return type("D", (), {"probs": self.mean, "std": std})()


def test_model_with_samples_plans_on_the_cautious_costmap(small_frames, projector):
    torch = pytest.importorskip("torch")
    from sevnav.costmap import cautious_probs

    frame = small_frames[0]
    gt = ground_truth_costmap(projector.project_labels(frame.levels), projector.spec)
    fake = _NoisySegmenter(frame.levels.shape)
    plain = make_predictor("model", segmenter=fake)(frame, projector, gt)
    torch.manual_seed(0)
    state = torch.random.get_rng_state()
    predict = make_predictor("model", segmenter=fake, samples=8, caution=2.0)
    first, again = predict(frame, projector, gt), predict(frame, projector, gt)
    assert fake.calls == [0, 8, 8]
    assert torch.equal(torch.random.get_rng_state(), state)  # the generator is left alone
    np.testing.assert_array_equal(first.cost, again.cost)  # seeded by the frame's name
    assert first.lethal.sum() > plain.lethal.sum()  # 0.4 + 2 × (≥ 0.1) passes 0.5
    d = fake.predict(frame.image, samples=8)  # any spread ≥ 0.1 gives the same lethal cells
    expected = projector.costmap(cautious_probs(d.probs, d.std, 2.0))
    np.testing.assert_array_equal(first.lethal, expected.lethal)


@pytest.mark.parametrize(
    ("mode", "samples", "message"),
    [("oracle", 4, "needs perception 'model'"), ("model", 0, "samples must be an int >= 1")],
)
def test_bad_samples(mode, samples, message):
    with pytest.raises(ValueError, match=message):
        make_predictor(mode, samples=samples, segmenter=object())
