import numpy as np
import pytest

from sevnav.sim_env.ground import GroundScene, Obstacle


def test_box_entry_distance_and_normal_from_the_front():
    box = Obstacle(5.0, 1.0, height=1.0, half_size=(0.5, 2.0))
    origin = np.array([0.0, 1.2, 0.5])
    rays = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    t, normal = box.ray_entry(origin, rays)
    assert t[0] == pytest.approx(4.5)  # front face at x = 4.5 m
    assert normal[0].tolist() == [-1.0, 0.0, 0.0]
    assert np.isinf(t[1:]).all()  # passes beside it (y up to 3 m is only at x ≈ 0) and behind
    assert (normal[1:] == 0).all()


def test_box_side_face_normal_points_left_for_a_ray_from_the_left():
    box = Obstacle(5.0, 0.0, height=1.0, half_size=(0.5, 0.5))
    t, normal = box.ray_entry(np.array([5.0, 3.0, 0.5]), np.array([[0.0, -1.0, 0.0]]))
    assert t[0] == pytest.approx(2.5)
    assert normal[0].tolist() == [0.0, 1.0, 0.0]


def test_ray_over_a_low_obstacle_misses_it():
    low = Obstacle(5.0, 0.0, height=0.3, radius=0.5)
    t, _ = low.ray_entry(np.array([0.0, 0.0, 1.0]), np.array([[1.0, 0.0, 0.0]]))
    assert np.isinf(t[0])


def test_cylinder_side_normal_is_radial():
    post = Obstacle(4.0, 0.0, height=2.0, radius=0.5)
    t, normal = post.ray_entry(np.array([0.0, 0.0, 1.0]), np.array([[1.0, 0.0, 0.0]]))
    assert t[0] == pytest.approx(3.5)
    assert normal[0] == pytest.approx([-1.0, 0.0, 0.0])


def test_footprints_and_levels_with_obstacles():
    levels = np.full((10, 20), 3, np.uint8)  # 0.5 m cells, x ∈ [0, 10), y ∈ [−2.5, 2.5)
    box = Obstacle(2.25, 1.75, height=1.0, half_size=(0.3, 0.3))
    post = Obstacle(7.25, -1.75, height=1.0, radius=0.2)
    scene = GroundScene(levels, 0.5, (0.0, -2.5), obstacles=(box, post))
    burned = scene.levels_with_obstacles()
    assert burned[8, 4] == 1 and burned[1, 14] == 1  # rows are y, columns are x
    assert (burned == 1).sum() == 2
    assert (scene.levels == 3).all()  # the scene itself is unchanged


def test_level_at_uses_floor_and_zero_outside():
    levels = np.array([[1, 2], [3, 2]], np.uint8)
    scene = GroundScene(levels, 1.0, (0.0, -1.0))
    got = scene.level_at(np.array([[0.9, -0.1], [0.1, 0.1], [1.5, 0.5], [2.1, 0.0], [np.nan, 0]]))
    assert got.tolist() == [1, 3, 2, 0, 0]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"height": 1.0}, "exactly one"),
        ({"height": 1.0, "radius": 0.5, "half_size": (1, 1)}, "exactly one"),
        ({"height": 0.0, "radius": 0.5}, "height"),
        ({"height": 1.0, "radius": -1.0}, "radius"),
        ({"height": 1.0, "half_size": (1.0, 0.0)}, "half_size"),
        ({"height": 1.0, "radius": 0.5, "colour": (0, 0, 300)}, "colour"),
    ],
)
def test_obstacle_rejects_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Obstacle(1.0, 0.0, **kwargs)


def test_scene_rejects_bad_levels_and_marking():
    with pytest.raises(ValueError, match="1, 2 or 3"):
        GroundScene(np.zeros((3, 3), np.uint8), 0.1)
    with pytest.raises(ValueError, match="marking shape"):
        GroundScene(np.ones((3, 3), np.uint8), 0.1, marking=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="resolution"):
        GroundScene(np.ones((3, 3), np.uint8), 0.0)
