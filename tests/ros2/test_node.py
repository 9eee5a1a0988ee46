"""``sevnav ros2 run`` and ``sevnav ros2 play`` as separate processes on real rclpy.

player (a synthetic recording) -> node (a tiny model) -> this test's receiver, on localhost
discovery and a random domain; the node's grids are compared cell for cell with what
``sevnav bag`` writes for the same frames.
"""

import importlib.util
import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy absent: the ros2 extra is not installed")
torch = pytest.importorskip("torch")

from rosbags.highlevel import AnyReader  # noqa: E402

from sevnav.cli.main import main  # noqa: E402
from sevnav.perception.checkpoint import save_model  # noqa: E402
from sevnav.perception.model import build_segnet  # noqa: E402

_HELPER = Path(__file__).resolve().parents[1] / "rosbag" / "synthetic_bags.py"
_spec = importlib.util.spec_from_file_location("synthetic_bags", _HELPER)
sb = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("synthetic_bags", sb)
_spec.loader.exec_module(sb)

N = 6
MOUNT = ["--height", "1.3", "--pitch", "8"]


@pytest.fixture(scope="module")
def env():
    """Localhost discovery on a random domain, for every process of this module."""
    out = dict(os.environ)
    out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    out["ROS_DOMAIN_ID"] = str(random.randint(1, 100))
    saved = {k: os.environ.get(k) for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")}
    os.environ.update({k: out[k] for k in saved})
    yield out
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("ros2")
    torch.manual_seed(0)
    model = save_model(root / "tiny.pt", build_segnet(3, width=0.125), input_size=(32, 64))
    preferable = build_segnet(3, width=0.125)
    with torch.no_grad():  # every pixel preferable: any goal on the grid is reachable
        preferable.classifier.weight.zero_()
        preferable.classifier.bias.copy_(torch.tensor([-2.0, 0.0, 2.0]))
    flat = save_model(root / "flat.pt", preferable, input_size=(32, 64))
    spec = sb.BagSpec(n=N, image_topic="/camera/image_raw", tf_static=False)
    bag = sb.write_bag(root / "in", spec)
    return {"root": root, "model": model, "flat": flat, "bag": bag}


@pytest.fixture(scope="module")
def expected(files):
    """``sevnav bag``'s costmaps, overlays and fused grids of the same frames, by stamp.

    Returns ``({stamp: (frame id, int8 cells)}, {stamp: uint8 overlay pixels},
    {stamp: fused OccupancyGrid})``.
    """
    out = files["root"] / "out"
    args = ["bag", str(files["bag"]), "--out", str(out), "--weights", str(files["model"])]
    code = main([*args, *MOUNT])
    assert code == 0
    grids, overlays, fused = {}, {}, {}
    with AnyReader([out]) as reader:
        topics = ("/sevnav/costmap", "/sevnav/overlay", "/sevnav/fused_costmap")
        conns = [c for c in reader.connections if c.topic in topics]
        for c, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, c.msgtype)
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            if c.topic == "/sevnav/overlay":
                overlays[key] = np.asarray(msg.data, np.uint8).copy()
            elif c.topic == "/sevnav/fused_costmap":
                fused[key] = msg
            else:
                grids[key] = (msg.header.frame_id, np.asarray(msg.data, np.int8).copy())
    assert len(grids) == len(overlays) == len(fused) == N
    return grids, overlays, fused


def _sevnav(*args, env):
    cmd = [sys.executable, "-m", "sevnav.cli.main", *args]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


class Receiver:
    """Subscriptions to the node's outputs in this process (its own rclpy context)."""

    def __init__(self, domain=None):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from sevnav.ros2.convert import grid_qos, message_class

        self.context = Context()
        rclpy.init(context=self.context, domain_id=None if domain is None else int(domain))
        self.node = rclpy.create_node("receiver", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.got = {}
        self.subscribe("/sevnav/costmap", "nav_msgs/msg/OccupancyGrid")
        self.subscribe("/sevnav/fused_costmap", "nav_msgs/msg/OccupancyGrid")
        self.subscribe("/sevnav/info", "std_msgs/msg/String")
        self.subscribe("/sevnav/overlay", "sensor_msgs/msg/Image")
        self._classes = message_class
        self._qos = grid_qos

    def subscribe(self, topic, msgtype):
        from sevnav.ros2.convert import grid_qos, message_class

        self.got.setdefault(topic, [])
        cb = self.got[topic].append
        self.node.create_subscription(message_class(msgtype), topic, cb, grid_qos())

    def spin(self, seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until and until()):
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def _info(receiver):
    return json.loads(receiver.got["/sevnav/info"][-1].data)


@pytest.fixture(scope="module")
def live(files, env):
    """A running node and a receiver; the node is stopped with SIGINT at the end.

    The pitch comes from a ROS parameters file (an integer for a float parameter, as users
    write it), the height from the command line: the grids equal ``sevnav bag``'s with both.
    """
    params = files["root"] / "params.yaml"
    params.write_text("sevnav:\n  ros__parameters:\n    pitch_deg: 8\n")
    ros_args = ["--ros-args", "--params-file", str(params)]
    node = _sevnav(
        "ros2", "run", "--weights", str(files["model"]), "--height", "1.3", *ros_args, env=env
    )
    try:
        receiver = Receiver()
        receiver.spin(30, until=lambda: receiver.got["/sevnav/info"])
        assert receiver.got["/sevnav/info"], "the node published no /sevnav/info"
        yield node, receiver
        receiver.close()
    finally:
        if node.poll() is None:
            node.send_signal(signal.SIGINT)
            try:
                node.wait(10)
            except subprocess.TimeoutExpired:
                node.kill()
                node.wait()
        node.stdout.close()
        node.stderr.close()


def _own_domain(env):
    """``env`` with a domain of its own: a test's node unseen by the module's running node."""
    taken = int(env["ROS_DOMAIN_ID"])
    return {**env, "ROS_DOMAIN_ID": str(random.choice([d for d in range(1, 101) if d != taken]))}


def _play(files, env, *extra):
    player = _sevnav("ros2", "play", str(files["bag"]), *extra, env=env)
    return player


def test_player_node_receiver_equal_to_sevnav_bag(live, files, env, expected):
    node, receiver = live
    player = _play(files, env, "--rate", "0.3")  # 3 Hz: no frame replaced on a loaded machine
    got = receiver.got
    topics = ("/sevnav/costmap", "/sevnav/overlay", "/sevnav/fused_costmap")
    receiver.spin(40, until=lambda: all(len(got[t]) == N for t in topics))
    _, err = player.communicate(timeout=20)
    assert player.returncode == 0, err
    expected_grids, expected_overlays, expected_fused = expected
    grids = receiver.got["/sevnav/costmap"]
    stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in grids]
    assert stamps == sorted(expected_grids)  # every frame, in order, with its image's stamp
    for msg, stamp in zip(grids, stamps, strict=True):
        frame_id, cells = expected_grids[stamp]
        assert type(msg).__name__ == "OccupancyGrid"
        assert msg.header.frame_id == frame_id == "base_link"
        np.testing.assert_array_equal(np.asarray(msg.data, np.int8), cells)
    # the fused grid, with the player's odometry: sevnav bag's, frame for frame, cell for cell
    fused = receiver.got["/sevnav/fused_costmap"]
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for m in fused] == sorted(expected_fused)
    for msg in fused:
        want = expected_fused[(msg.header.stamp.sec, msg.header.stamp.nanosec)]
        assert msg.header.frame_id == want.header.frame_id == "odom"
        assert (msg.info.width, msg.info.height) == (want.info.width, want.info.height)
        assert msg.info.resolution == pytest.approx(want.info.resolution, abs=1e-6)  # float32
        origin, want_origin = msg.info.origin.position, want.info.origin.position
        assert (origin.x, origin.y) == (want_origin.x, want_origin.y)
        np.testing.assert_array_equal(np.asarray(msg.data, np.int8), want.data)
    assert len({bytes(np.asarray(m.data, np.int8)) for m in fused}) == N  # the window moves
    overlays = receiver.got["/sevnav/overlay"]
    assert len(overlays) == N
    for msg in overlays:
        assert (msg.header.frame_id, msg.encoding, msg.width, msg.height) == (
            "cam_optical",
            "rgb8",
            sb.SIZE[1],
            sb.SIZE[0],
        )
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        np.testing.assert_array_equal(np.asarray(msg.data, np.uint8), expected_overlays[stamp])


def test_grids_are_reliable_transient_local_depth_1_and_late_joiners_get_them(live, expected):
    expected, _, _ = expected
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    _, receiver = live
    infos = receiver.node.get_publishers_info_by_topic("/sevnav/costmap")
    assert len(infos) == 1
    qos = infos[0].qos_profile
    assert qos.reliability == ReliabilityPolicy.RELIABLE
    assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.depth == 1 or qos.history.name == "UNKNOWN"  # depth is not always discovered
    late = Receiver()  # joins after the frames: gets the last grid and the settings
    try:
        late.spin(10, until=lambda: late.got["/sevnav/costmap"] and late.got["/sevnav/info"])
        (msg,) = late.got["/sevnav/costmap"]
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == max(expected)
        settings = _info(late)
        assert settings["parameters"]["height_m"] == 1.3
        assert settings["parameters"]["pitch_deg"] == 8.0
    finally:
        late.close()


def test_a_burst_drops_waiting_frames_and_counts_them(live, files, env):
    node, receiver = live
    before = len(receiver.got["/sevnav/costmap"])
    player = _play(files, env, "--rate", "40", "--restamp", "--loop")
    receiver.spin(6)
    player.send_signal(signal.SIGTERM)
    player.communicate(timeout=5)
    assert player.returncode == 0
    receiver.spin(7, until=lambda: _info(receiver)["frames"]["dropped"] > 0)
    frames = _info(receiver)["frames"]
    assert frames["dropped"] > 0
    assert frames["processed"] + frames["dropped"] + frames["bad"] <= frames["received"]
    new = receiver.got["/sevnav/costmap"][before:]
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in new]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)


def test_sigint_and_sigterm_exit_0_within_2_s(files, env):
    env = _own_domain(env)
    for sig in (signal.SIGINT, signal.SIGTERM):
        node = _sevnav("ros2", "run", "--weights", str(files["model"]), *MOUNT, env=env)
        deadline = time.monotonic() + 30
        line = ""
        while "node up" not in line and time.monotonic() < deadline:
            line = node.stderr.readline()
        node.send_signal(sig)
        t0 = time.monotonic()
        _, err = node.communicate(timeout=10)
        assert node.returncode == 0, err
        assert time.monotonic() - t0 < 2.0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--ros-args", "-p", "time_limit:=abc"], "time_limit must be a number"),
        (["--ros-args", "-p", "nonsense:=1"], "unknown ROS parameter nonsense"),
        (["--ros-args", "-p", "planner:=nope"], "unknown planner"),
        (["--ros-args", "--params-file", "missing.yaml"], "--params-file not found: missing.yaml"),
        (["--ros-args", "-p", "pitch_deg"], "needs NAME:=VALUE"),
        (["--ros-args", "-p", "robot_radius:=-1"], "--robot-radius must be >= 0 m"),
        (["--ros-args", "-p", "odom_topic:=/a b"], "--odom-topic: '/a b' is not a valid ROS"),
        (["--ros-args", "-p", "height_m:=0"], "--height: camera height must be > 0 m"),
        (["--ros-args", "-p", "pitch_deg:=120"], "--pitch must be in"),
    ],
)
def test_bad_parameters_are_exit_2_with_one_line(files, env, args, message):
    env = _own_domain(env)
    mount = MOUNT if args else []
    node = _sevnav("ros2", "run", "--weights", str(files["model"]), *mount, *args, env=env)
    _, err = node.communicate(timeout=60)
    assert node.returncode == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], err


def test_plan_reaches_the_goal_sent_as_a_pose_stamped(files, env):
    env = _own_domain(env)
    node = _sevnav(
        "ros2",
        "run",
        "--weights",
        str(files["flat"]),
        *MOUNT,
        "--plan",
        "--planner",
        "grid",
        "--odom-topic",
        "",
        env=env,
    )
    receiver = Receiver(env["ROS_DOMAIN_ID"])
    try:
        receiver.subscribe("/sevnav/plan", "nav_msgs/msg/Path")
        goal_type = receiver._classes("geometry_msgs/msg/PoseStamped")
        goals = receiver.node.create_publisher(goal_type, "/goal_pose", 1)
        receiver.spin(30, until=lambda: goals.get_subscription_count() > 0)
        goal = goal_type()
        goal.header.frame_id = "base_link"
        goal.pose.position.x, goal.pose.position.y = 7.05, -1.25
        goal.pose.orientation.w = 1.0
        goals.publish(goal)
        receiver.spin(1.0)
        plans = receiver.got["/sevnav/plan"]
        _play(files, env, "--rate", "0.3").communicate(timeout=30)  # CameraInfo and warm-up
        receiver.spin(2.0)
        plans.clear()
        player = _play(files, env, "--rate", "0.3")
        receiver.spin(40, until=lambda: len(plans) >= N)
        _, err = player.communicate(timeout=20)
        assert player.returncode == 0, err
        assert len(plans) == N
        for path in plans:
            assert path.header.frame_id == "base_link" and path.poses
            end = path.poses[-1].pose.position
            assert math.hypot(end.x - 7.05, end.y + 1.25) < 0.1
        goal.pose.position.x = 50.0  # outside the grid: dropped, the default goal rule plans
        goals.publish(goal)
        receiver.spin(1.0)
        plans.clear()
        player = _play(files, env, "--rate", "0.3")
        receiver.spin(40, until=lambda: len(plans) >= N)
        _, err = player.communicate(timeout=20)
        assert player.returncode == 0, err
        assert len(plans) == N
        for path in plans:  # the default goal rule: a path on the grid (x < 20 m)
            assert path.header.frame_id == "base_link" and path.poses
            assert path.poses[-1].pose.position.x < 20.0
    finally:
        receiver.close()
        node.send_signal(signal.SIGINT)
        node.communicate(timeout=10)


def _image(receiver, stamp_sec, encoding="rgb8", size=sb.SIZE, data=None):
    msg = receiver._classes("sensor_msgs/msg/Image")()
    msg.header.stamp.sec, msg.header.frame_id = stamp_sec, "cam_optical"
    msg.height, msg.width, msg.encoding = size[0], size[1], encoding
    msg.step = size[1] * 3
    msg.data = bytes(size[0] * size[1] * 3) if data is None else data
    return msg


def test_waits_for_camera_info_then_skips_and_counts_bad_frames(files, env):
    env = _own_domain(env)
    node = _sevnav(
        "ros2",
        "run",
        "--weights",
        str(files["model"]),
        *MOUNT,
        "--status-period",
        "0.5",
        "--odom-topic",
        "",
        env=env,
    )
    receiver = Receiver(env["ROS_DOMAIN_ID"])
    try:
        images = receiver.node.create_publisher(
            receiver._classes("sensor_msgs/msg/Image"), "/camera/image_raw", 1
        )
        receiver.spin(30, until=lambda: images.get_subscription_count() > 0)
        for _ in range(20):  # no CameraInfo yet: waits, says so, skips (until matched)
            images.publish(_image(receiver, 1))
            receiver.spin(0.6)
            if _info(receiver)["frames"]["waiting"]:
                break
        waiting = _info(receiver)["frames"]["waiting"]
        assert waiting >= 1
        infos = receiver.node.create_publisher(
            receiver._classes("sensor_msgs/msg/CameraInfo"), "/camera/camera_info", 1
        )
        cam = sb.known_camera()
        info = receiver._classes("sensor_msgs/msg/CameraInfo")()
        info.height, info.width, info.distortion_model = *cam.image_size, "plumb_bob"
        info.k = cam.K.ravel()
        info.p = np.hstack([cam.K, np.zeros((3, 1))]).ravel()
        receiver.spin(5, until=lambda: infos.get_subscription_count() > 0)
        infos.publish(info)
        receiver.spin(0.5)
        bad = [
            _image(receiver, 2, encoding="32FC1"),  # no camera frame
            _image(receiver, 3, data=bytes(10)),  # corrupt: too short
            _image(receiver, 4, size=(24, 60)),  # not the calibration's aspect ratio
        ]
        for msg in bad:
            images.publish(msg)
            receiver.spin(0.5)
        got = receiver.got["/sevnav/costmap"]
        images.publish(_image(receiver, 5))  # a good frame still goes through
        receiver.spin(10, until=lambda: got)
        images.publish(_image(receiver, 6, size=(24, 40)))  # shrunk uniformly: calibration scaled
        receiver.spin(10, until=lambda: got and got[-1].header.stamp.sec == 6)
        receiver.spin(1.5)
        frames = _info(receiver)["frames"]
        assert (frames["bad"], frames["processed"], frames["waiting"]) == (3, 2, waiting)
        assert [m.header.stamp.sec for m in got] == [5, 6]
    finally:
        receiver.close()
        node.send_signal(signal.SIGINT)
        _, err = node.communicate(timeout=10)
    assert node.returncode == 0
    assert "waiting for sensor_msgs/CameraInfo on /camera/camera_info" in err
    assert "32FC1" in err


def test_a_raw_image_topic_takes_its_compressed_beside_it_when_only_that_is_published(files, env):
    """The demo recording publishes ``/camera/image_raw/compressed``: the default topic finds it."""
    env = _own_domain(env)
    spec = sb.BagSpec(
        n=3, image_topic="/camera/image_raw/compressed", encoding="png", tf_static=False
    )
    bag = sb.write_bag(files["root"] / "compressed", spec)
    node = _sevnav(
        "ros2", "run", "--weights", str(files["model"]), *MOUNT, "--odom-topic", "", env=env
    )
    receiver = Receiver(env["ROS_DOMAIN_ID"])
    try:
        receiver.spin(30, until=lambda: receiver.got["/sevnav/info"])
        player = _sevnav("ros2", "play", str(bag), "--rate", "0.3", env=env)
        got = receiver.got["/sevnav/costmap"]
        receiver.spin(40, until=lambda: len(got) == 3)
        _, err = player.communicate(timeout=20)
        assert player.returncode == 0, err
        # every frame: the player waits until the image and CameraInfo topics are matched
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
        assert stamps == [sb.stamp_ns(sb.stamp(i)) for i in range(3)]
    finally:
        receiver.close()
        node.send_signal(signal.SIGINT)
        _, err = node.communicate(timeout=10)
    assert node.returncode == 0
    assert "images on /camera/image_raw/compressed" in err
