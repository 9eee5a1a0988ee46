import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sevnav.rosbag.transforms import (
    PoseTrack,
    TransformTree,
    frame_name,
    matrix_from_planar_pose,
    matrix_from_transform,
    planar_pose,
    quaternion_from_rotation,
    rotation_from_quaternion,
    stamp_ns,
)


def _rigid(euler_deg, t):
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("zyx", euler_deg, degrees=True).as_matrix()
    out[:3, 3] = t
    return out


def test_quaternion_matches_scipy_and_is_normalised():
    rot = Rotation.from_euler("zyx", [30.0, -20.0, 75.0], degrees=True)
    x, y, z, w = rot.as_quat()
    assert np.allclose(rotation_from_quaternion(x, y, z, w), rot.as_matrix(), atol=1e-12)
    assert np.allclose(rotation_from_quaternion(2 * x, 2 * y, 2 * z, 2 * w), rot.as_matrix())
    with pytest.raises(ValueError, match="not a rotation"):
        rotation_from_quaternion(0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "euler_deg",
    [[30.0, -20.0, 75.0], [0.0, 0.0, 0.0], [180.0, 0.0, 0.0], [0.0, 179.9, 0.0], [-90, 0, -90]],
)
def test_quaternion_from_rotation_inverts_rotation_from_quaternion(euler_deg):
    rot = Rotation.from_euler("zyx", euler_deg, degrees=True)
    q = quaternion_from_rotation(rot.as_matrix())
    ref = rot.as_quat()
    ref = ref if ref[3] >= 0 else -ref
    assert q[3] >= 0 and np.allclose(q, ref, atol=1e-12)
    assert np.allclose(rotation_from_quaternion(*q), rot.as_matrix(), atol=1e-12)


def test_quaternion_from_rotation_refuses_a_non_rotation():
    with pytest.raises(ValueError, match="3x3 rotation"):
        quaternion_from_rotation(np.diag([1.0, 2.0, 1.0]))
    with pytest.raises(ValueError, match="3x3 rotation"):
        quaternion_from_rotation(np.eye(4))


def test_matrix_from_planar_pose_inverts_planar_pose():
    m = matrix_from_planar_pose((1.5, -2.0, 2.5))
    assert planar_pose(m) == pytest.approx((1.5, -2.0, 2.5))
    assert m[2, 3] == 0.0 and m[2, 2] == 1.0
    assert np.allclose(m[:3, :3] @ [1.0, 0.0, 0.0], [math.cos(2.5), math.sin(2.5), 0.0])


def test_matrix_from_transform_and_planar_pose():
    qz, qw = math.sin(0.3), math.cos(0.3)  # yaw 0.6 rad
    m = matrix_from_transform(
        SimpleNamespace(x=1.5, y=-2.0, z=0.25), SimpleNamespace(x=0.0, y=0.0, z=qz, w=qw)
    )
    assert m[:3, 3].tolist() == [1.5, -2.0, 0.25]
    assert planar_pose(m) == pytest.approx((1.5, -2.0, 0.6))


def test_stamps_and_frame_names():
    assert stamp_ns(SimpleNamespace(sec=3, nanosec=7)) == 3_000_000_007
    assert frame_name("/base_link") == "base_link"


def test_lookup_composes_the_chain_in_either_direction():
    a = _rigid([10, 5, -3], (0.3, -0.2, 0.9))  # base_from_link
    b = _rigid([-90, 0, -90], (0.05, 0.01, 0.02))  # link_from_optical
    c = _rigid([0, 0, 40], (1.0, 0.0, 0.0))  # base_from_wheel
    tree = TransformTree([("base", "link", a), ("/link", "optical", b), ("base", "wheel", c)])
    assert np.allclose(tree.lookup("base", "optical"), a @ b)
    assert np.allclose(tree.lookup("optical", "base"), np.linalg.inv(a @ b))
    assert np.allclose(tree.lookup("wheel", "optical"), np.linalg.inv(c) @ a @ b)
    assert np.array_equal(tree.lookup("link", "link"), np.eye(4))
    assert tree.lookup("base", "elsewhere") is None
    assert tree.root("optical") == "base"
    assert tree.connected("wheel") == {"base", "link", "optical", "wheel"}


def test_chain_lists_the_edges_as_added_in_order_from_the_target():
    a = _rigid([10, 5, -3], (0.3, -0.2, 0.9))  # base_from_link
    b = _rigid([-90, 0, -90], (0.05, 0.01, 0.02))  # link_from_optical
    c = _rigid([0, 0, 40], (1.0, 0.0, 0.0))  # base_from_wheel
    tree = TransformTree([("base", "link", a), ("link", "optical", b), ("base", "wheel", c)])
    chain = tree.chain("base", "/optical")
    assert [(p, ch) for p, ch, _ in chain] == [("base", "link"), ("link", "optical")]
    assert np.array_equal(chain[0][2], a) and np.array_equal(chain[1][2], b)
    up = tree.chain("wheel", "optical")  # up to base, then down: edges never inverted
    assert [(p, ch) for p, ch, _ in up] == [
        ("base", "wheel"),
        ("base", "link"),
        ("link", "optical"),
    ]
    assert tree.chain("optical", "optical") == []
    assert tree.chain("base", "elsewhere") is None


def test_a_later_static_edge_replaces_the_earlier_one():
    tree = TransformTree([("base", "cam", _rigid([0, 0, 0], (0, 0, 1.0)))])
    tree.add("base", "cam", _rigid([0, 0, 0], (0, 0, 2.0)))
    assert tree.lookup("base", "cam")[2, 3] == 2.0
    with pytest.raises(ValueError, match="to itself"):
        tree.add("cam", "/cam", np.eye(4))


def test_pose_track_interpolates_and_holds_the_ends():
    track = PoseTrack([300, 100, 200], [(3.0, 1.0, 0.3), (1.0, 0.0, 0.1), (2.0, 0.5, 0.2)])
    assert track.at(150) == pytest.approx((1.5, 0.25, 0.15))
    assert track.at(200) == pytest.approx((2.0, 0.5, 0.2))
    assert track.at(0) == pytest.approx((1.0, 0.0, 0.1))
    assert track.at(999) == pytest.approx((3.0, 1.0, 0.3))
    assert track.covers(100) and track.covers(300) and not track.covers(301)


def test_pose_track_yaw_takes_the_short_way_across_pi():
    track = PoseTrack([0, 10], [(0.0, 0.0, math.pi - 0.1), (0.0, 0.0, -math.pi + 0.1)])
    x, y, yaw = track.at(5)
    assert abs(abs(yaw) - math.pi) < 1e-9
    assert track.at(9)[2] == pytest.approx(-math.pi + 0.08)  # π − 0.1 + 0.18, wrapped


def test_pose_track_keeps_the_last_of_equal_stamps_and_refuses_empty():
    track = PoseTrack([5, 5, 9], [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (3.0, 0.0, 0.0)])
    assert len(track) == 2
    assert track.at(5)[0] == 1.0
    with pytest.raises(ValueError, match="N >= 1"):
        PoseTrack([], [])
