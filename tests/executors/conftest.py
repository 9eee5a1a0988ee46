"""Fixtures of the executor tests: a tiny replay benchmark that plans in milliseconds."""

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
    """A 12 m × 12 m grid of 0.2 m cells."""
    return {
        "camera": small_frames.camera,
        "grid": GridSpec.from_ranges(0.2, (0.0, 12.0), (-6.0, 6.0)),
        "episode_options": EpisodeOptions(goal_range=(4.0, 10.0), max_waypoints=256),
    }
