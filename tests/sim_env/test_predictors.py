from types import SimpleNamespace

import numpy as np
import pytest

from sevnav.costmap import GroundProjector, Sampling
from sevnav.sim_env.predictors import (
    CachedPredictor,
    ModelPredictor,
    OraclePredictor,
    Predictor,
    make_predictor,
    probabilities_path,
    save_probabilities,
)
from sevnav.sim_env.replay_env import ReplayEnv
from sevnav.sim_env.scoring import ground_truth_costmap


class FixedSegmenter:
    """A stand-in Segmenter that answers the probabilities it was given, per frame size."""

    def __init__(self, probs):
        self.probs = probs
        self.calls = 0

    def predict(self, image):
        self.calls += 1
        assert image.shape[:2] == self.probs.shape[1:]
        return SimpleNamespace(probs=self.probs)


def _soft(frame, seed=0):
    """Asymmetric soft probabilities: many pixels near the lethal threshold P(impossible) 0.5."""
    rng = np.random.default_rng(seed)
    h, w = frame.levels.shape
    p0 = np.clip(0.5 + 0.3 * rng.standard_normal((h, w)) * np.linspace(0, 1, w), 0, 1)
    p0 = np.where(frame.levels == 1, np.maximum(p0, 0.45), p0 * 0.8).astype(np.float32)
    rest = 1.0 - p0
    return np.stack([p0, 0.3 * rest, rest - 0.3 * rest]).astype(np.float32)


@pytest.fixture
def projector(small_frames, small_env_kwargs):
    spec = small_env_kwargs["grid"]
    x = (spec.origin[0], spec.origin[0] + spec.shape[1] * spec.resolution)
    y = (spec.origin[1], spec.origin[1] + spec.shape[0] * spec.resolution)
    return GroundProjector(small_frames.camera, spec.resolution, x, y)


def _gt(frame, projector):
    return ground_truth_costmap(projector.project_labels(frame.levels), projector.spec)


def test_the_three_predictors_share_one_interface():
    for predictor in (OraclePredictor(), ModelPredictor(object()), CachedPredictor(".")):
        assert isinstance(predictor, Predictor)
    assert not isinstance(lambda frame, projector, gt: gt, Predictor)


def test_oracle_returns_the_ground_truth_itself(small_frames, projector):
    frame = small_frames[0]
    gt = _gt(frame, projector)
    assert OraclePredictor().costmap(frame, projector, gt) is gt


def test_model_costmap_is_the_projected_probabilities(small_frames, projector):
    frame = small_frames[1]
    probs = _soft(frame)
    gt = _gt(frame, projector)
    cm = ModelPredictor(FixedSegmenter(probs)).costmap(frame, projector, gt)
    expected = projector.costmap(probs)
    assert np.array_equal(cm.lethal, expected.lethal)
    assert np.array_equal(cm.cost, expected.cost, equal_nan=True)
    assert 0 < cm.lethal.sum() < cm.known.sum()


def test_model_and_cached_give_the_same_costmap(tmp_path, small_frames, projector):
    for i, frame in enumerate(small_frames):
        probs = _soft(frame, seed=i)
        gt = _gt(frame, projector)
        model = ModelPredictor(FixedSegmenter(probs)).costmap(frame, projector, gt)
        save_probabilities(tmp_path, frame.name, probs)
        cached = CachedPredictor(tmp_path).costmap(frame, projector, gt)
        assert np.array_equal(model.lethal, cached.lethal)
        assert np.array_equal(model.cost, cached.cost, equal_nan=True)


def test_a_real_segmenter_gives_the_same_lethal_cells_model_and_cached(
    tmp_path, small_frames, small_env_kwargs, tiny_segmenter
):
    segmenter = tiny_segmenter
    for frame in small_frames:
        save_probabilities(tmp_path, frame.name, segmenter.predict(frame.image).probs)
    from_model = ReplayEnv(small_frames, ModelPredictor(segmenter), **small_env_kwargs)
    cached = ReplayEnv(small_frames, perception="cached", predictions=tmp_path, **small_env_kwargs)
    for i in range(len(small_frames)):
        a, b = from_model.costmaps(i)[1], cached.costmaps(i)[1]
        assert 0 < a.lethal.sum() < a.known.sum()  # not trivially all or nothing
        assert np.array_equal(a.lethal, b.lethal)
        assert np.array_equal(a.cost, b.cost, equal_nan=True)


def test_cached_prediction_is_used_by_the_env(tmp_path, small_frames, small_env_kwargs):
    for frame in small_frames:
        road = np.zeros((3, *frame.levels.shape), np.float32)
        road[2] = 1.0  # says: all preferable
        save_probabilities(tmp_path, frame.name, road)
    env = ReplayEnv(small_frames, perception="cached", predictions=tmp_path, **small_env_kwargs)
    env.reset(seed=0)
    assert not env.predicted_costmap.lethal.any()
    assert np.nanmax(env.predicted_costmap.cost) < 1e-6
    assert env.ground_truth_costmap.lethal.any()


def test_cached_prediction_errors(tmp_path, small_frames, projector):
    frame = small_frames[0]
    gt = _gt(frame, projector)
    cached = CachedPredictor(tmp_path)
    with pytest.raises(FileNotFoundError, match="sevnav predict"):
        cached.costmap(frame, projector, gt)
    path = probabilities_path(tmp_path, frame.name)
    h, w = frame.levels.shape
    good = _soft(frame)
    for bad, message in [
        (good[:, :10], "expected \\(3, 60, 120\\)"),
        (good.astype(np.float64), "float32"),
        (good * 2.0, r"\[0, 1\]"),
        (np.full((3, h, w), 0.2, np.float32), "sum to 1"),
    ]:
        np.save(path, bad)
        with pytest.raises(ValueError, match=message):
            cached.costmap(frame, projector, gt)
    with pytest.raises(ValueError, match="path separator"):
        save_probabilities(tmp_path, "a/b", good)
    with pytest.raises(ValueError, match=r"\(3, H, W\)"):
        save_probabilities(tmp_path, "x", good[0])


def test_make_predictor_shorthand(tmp_path):
    assert isinstance(make_predictor("oracle"), OraclePredictor)
    assert isinstance(make_predictor("cached", predictions=tmp_path), CachedPredictor)
    with pytest.raises(FileNotFoundError, match="predictions folder not found"):
        make_predictor("cached", predictions=tmp_path / "missing")
    with pytest.raises(ValueError, match="needs the folder"):
        make_predictor("cached")
    with pytest.raises(ValueError, match="perception must be one of oracle, model, cached"):
        make_predictor("psychic")


def test_env_takes_a_predictor_or_the_shorthand_not_both(tmp_path, small_frames, small_env_kwargs):
    with pytest.raises(ValueError, match="not both"):
        ReplayEnv(small_frames, OraclePredictor(), perception="oracle", **small_env_kwargs)
    with pytest.raises(ValueError, match="costmap\\(frame, projector, ground_truth\\)"):
        ReplayEnv(small_frames, lambda *a: None, **small_env_kwargs)
    env = ReplayEnv(small_frames, **small_env_kwargs)
    assert isinstance(env.predictor, OraclePredictor)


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
    plain = ModelPredictor(fake).costmap(frame, projector, gt)
    torch.manual_seed(0)
    state = torch.random.get_rng_state()
    predict = ModelPredictor(fake, Sampling(8, caution=2.0))
    first, again = predict.costmap(frame, projector, gt), predict.costmap(frame, projector, gt)
    assert fake.calls == [0, 8, 8]
    assert torch.equal(torch.random.get_rng_state(), state)  # the generator is left alone
    np.testing.assert_array_equal(first.cost, again.cost)  # seeded by the frame's name
    assert first.lethal.sum() > plain.lethal.sum()  # 0.4 + 2 × (≥ 0.1) passes 0.5
    d = fake.predict(frame.image, samples=8)  # any spread ≥ 0.1 gives the same lethal cells
    expected = projector.costmap(cautious_probs(d.probs, d.std, 2.0))
    np.testing.assert_array_equal(first.lethal, expected.lethal)


@pytest.mark.parametrize(
    ("mode", "sampling", "message"),
    [("oracle", Sampling(4), "needs perception 'model'"), ("model", 4, "must be a Sampling")],
)
def test_bad_samples(mode, sampling, message):
    with pytest.raises(ValueError, match=message):
        make_predictor(mode, sampling=sampling)


@pytest.mark.parametrize("caution", [-1.0, float("nan"), float("inf")])
def test_bad_caution_is_refused_when_the_sampling_is_made(caution):
    with pytest.raises(ValueError, match="caution must be a finite number >= 0"):
        ModelPredictor(object(), Sampling(4, caution=caution))
    with pytest.raises(ValueError, match="must be a Sampling"):
        ModelPredictor(object(), 4)  # type: ignore[arg-type]


@pytest.mark.parametrize("keep", [0, 60, None])
def test_an_empty_or_damaged_probabilities_file_is_an_input_error_naming_it(
    tmp_path, small_frames, projector, keep
):
    frame = small_frames[0]
    path = probabilities_path(tmp_path, frame.name)
    np.save(path, _soft(frame))
    data = path.read_bytes()
    # empty (EOFError in numpy), a header cut short, or not an .npy file at all
    path.write_bytes(b"not an npy file at all" if keep is None else data[:keep])
    with pytest.raises(ValueError, match="is not a probabilities file") as info:
        CachedPredictor(tmp_path).costmap(frame, projector, _gt(frame, projector))
    assert str(path) in str(info.value) and "sevnav predict" in str(info.value)


def test_saved_probabilities_replace_a_planted_link_not_its_target(tmp_path, small_frames):
    frame = small_frames[0]
    victim = tmp_path / "victim.npy"
    victim.write_bytes(b"precious")
    out = tmp_path / "preds"
    out.mkdir()
    probabilities_path(out, frame.name).symlink_to(victim)
    path = save_probabilities(out, frame.name, _soft(frame))
    assert not path.is_symlink() and np.array_equal(np.load(path), _soft(frame))
    assert victim.read_bytes() == b"precious"
    assert sorted(p.name for p in out.iterdir()) == [path.name]  # no temporary file left


def test_model_predictor_backend_follows_samples_unless_given():
    import importlib.resources

    weights = importlib.resources.files("sevnav.perception") / "weights"
    if not ((weights / "default.onnx").is_file() and (weights / "default.pt").is_file()):
        pytest.skip("the bundled model is not installed")
    assert make_predictor("model").segmenter.backend == "onnxruntime"
    assert make_predictor("model", sampling=Sampling(2)).segmenter.backend == "torch"  # MC
    assert make_predictor("model", backend="torch").segmenter.backend == "torch"
