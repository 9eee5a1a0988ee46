import pytest

from sevnav.costmap import GridSpec
from sevnav.sim_env.episode import EpisodeOptions
from sevnav.sim_env.synthetic import SyntheticFrames


@pytest.fixture(scope="session")
def small_frames() -> SyntheticFrames:
    """60×120 frames of seeded random scenes, rendered with the 'synthetic' camera."""
    return SyntheticFrames(4, image_size=(60, 120), seed=10)


@pytest.fixture
def small_env_kwargs(small_frames) -> dict:
    """A 12 m × 12 m grid of 0.2 m cells: every episode plans in milliseconds."""
    return {
        "camera": small_frames.camera,
        "grid": GridSpec.from_ranges(0.2, (0.0, 12.0), (-6.0, 6.0)),
        "episode_options": EpisodeOptions(goal_range=(4.0, 10.0), max_waypoints=256),
    }


@pytest.fixture(scope="session")
def tiny_segmenter():
    """A real ``Segmenter`` on an untrained width-0.125 SegNet at 32×64, fast on a CPU.

    Its P(impossible) is spread around 0.5, so a frame's costmap has lethal cells and free
    ones (neither all nor none).
    """
    torch = pytest.importorskip("torch")
    from sevnav.perception.model import build_segnet
    from sevnav.perception.segmenter import Segmenter

    torch.manual_seed(3)
    model = build_segnet(3, width=0.125).eval()
    with torch.no_grad():  # an untrained net answers about 1/3 everywhere: spread it around 0.5
        model.classifier.bias[0] -= 0.052
    return Segmenter(model, input_size=(32, 64), temperature=0.01)
