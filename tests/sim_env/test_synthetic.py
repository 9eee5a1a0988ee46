import numpy as np
import pytest

from sevnav.sim_env.scene import random_scene, render_scene
from sevnav.sim_env.synthetic import SyntheticFrames


def test_frames_are_the_rendered_random_scenes():
    frames = SyntheticFrames(3, image_size=(40, 80), seed=5)
    assert len(frames) == 3
    expected = render_scene(random_scene(6), frames.camera, seed=6)
    assert frames[1].name == "scene_000006"
    assert np.array_equal(frames[1].image, expected.image)
    assert np.array_equal(frames[-2].levels, expected.levels)
    assert [f.name for f in frames[0:2]] == ["scene_000005", "scene_000006"]


def test_index_out_of_range():
    with pytest.raises(IndexError):
        SyntheticFrames(2)[2]
    with pytest.raises(ValueError, match="count"):
        SyntheticFrames(-1)
