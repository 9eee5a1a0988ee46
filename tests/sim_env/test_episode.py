"""EpisodeOptions: the replay environment's episode settings as one validated value."""

import dataclasses
import math

import gymnasium
import numpy as np
import pytest

import sevnav.sim_env  # noqa: F401  (registers sevnav/Replay-v0)
from sevnav.sim_env.episode import EpisodeOptions
from sevnav.sim_env.scoring import START_TOLERANCE


def test_defaults_and_normalisation():
    o = EpisodeOptions()
    assert (o.start, o.goal_range, o.goal_tolerance) == ((0.0, 0.0), (4.0, 15.0), 0.3)
    assert (o.start_tolerance, o.max_waypoints, o.failure_penalty) == (START_TOLERANCE, 1024, 10.0)
    n = EpisodeOptions(start=np.array([1, -2]), goal_range=[3, 9], max_waypoints=np.int64(16))
    assert n.start == (1.0, -2.0) and n.goal_range == (3.0, 9.0) and type(n.max_waypoints) is int
    assert n == EpisodeOptions(start=(1.0, -2.0), goal_range=(3.0, 9.0), max_waypoints=16)
    with pytest.raises(dataclasses.FrozenInstanceError):
        n.goal_tolerance = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"start": (0.0, math.nan)}, "start must be a finite"),
        ({"start": (1.0, 2.0, 3.0)}, "start must be a finite"),
        ({"goal_range": (5.0, 2.0)}, "goal_range"),
        ({"goal_range": (-1.0, 2.0)}, "goal_range"),
        ({"goal_tolerance": -0.1}, "goal_tolerance must be a finite distance"),
        ({"start_tolerance": math.inf}, "start_tolerance must be a finite distance"),
        ({"max_waypoints": 1}, "max_waypoints must be >= 2"),
        ({"failure_penalty": 0.0}, "failure_penalty must be > 0"),
    ],
)
def test_bad_values_are_refused_on_construction(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        EpisodeOptions(**kwargs)


def test_the_options_reach_the_environment_through_gymnasium_make(small_frames, small_env_kwargs):
    options = EpisodeOptions(start=(0.5, 0.0), goal_range=(5.0, 9.0), max_waypoints=64)
    env = gymnasium.make(
        "sevnav/Replay-v0", frames=small_frames, **{**small_env_kwargs, "episode_options": options}
    ).unwrapped
    assert env.episode_options is options and env.start == (0.5, 0.0)
    assert env.action_space["waypoints"].shape == (64, 2)
    _, info = env.reset(seed=2)
    assert 5.0 <= math.dist(env.goal, env.start) <= 9.0 and info["optimal_cost"] > 0
