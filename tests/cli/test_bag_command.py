"""``sevnav bag`` end to end on real bags (ROS 1, rosbag2 sqlite3 and mcap, bare mcap)."""

import importlib.util
import json
import logging
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

torch = pytest.importorskip("torch")
pytest.importorskip("rosbags")

from mcap.reader import make_reader  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.interfaces import QosDurability  # noqa: E402

from sevnav.cli.bag_command import FUSED, TOPICS  # noqa: E402
from sevnav.cli.main import main  # noqa: E402
from sevnav.costmap import (  # noqa: E402
    DEFAULT_GRID,
    CameraModel,
    CostModel,
    GroundProjector,
    RollingCostmap,
    mounting_transform,
    to_nav2_costmap,
    to_occupancy_grid,
)
from sevnav.perception import Segmenter  # noqa: E402
from sevnav.perception.checkpoint import save_model  # noqa: E402
from sevnav.perception.model import build_segnet  # noqa: E402
from sevnav.rosbag.reading import BagReader  # noqa: E402
from sevnav.rosbag.writing import ros2_typestore  # noqa: E402

_HELPER = Path(__file__).resolve().parents[1] / "rosbag" / "synthetic_bags.py"
_spec = importlib.util.spec_from_file_location("synthetic_bags", _HELPER)
sb = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("synthetic_bags", sb)
_spec.loader.exec_module(sb)

N = 2
_PROBS = {}  # (model file, frame index) -> probabilities: each frame is predicted once here


def _probs(model, frames, i):
    key = (str(model), i)
    if key not in _PROBS:
        _PROBS[key] = Segmenter.load(model).predict(frames[i]).probs
    return _PROBS[key]


def _model(path, logits=None):
    torch.manual_seed(0)
    model = build_segnet(3, width=0.125)
    if logits is not None:  # constant output: a predictable map
        with torch.no_grad():
            model.classifier.weight.zero_()
            model.classifier.bias.copy_(torch.tensor(logits))
    return save_model(path, model, input_size=(32, 64))


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    root = tmp_path_factory.mktemp("models")
    return {
        "random": _model(root / "random.pt"),
        "preferable": _model(root / "pref.pt", [-2.0, 0.0, 2.0]),
        "impossible": _model(root / "imp.pt", [3.0, 0.0, 0.0]),
    }


@pytest.fixture(scope="module")
def frames():
    return sb.render(3, sb.known_camera())


def _write_input(root, fmt, frames, n=N, **spec):
    if fmt == "ros1":
        return sb.write_bag(root / "in.bag", sb.BagSpec(n=n, ros=1, **spec), frames[:n])
    storage = fmt.removeprefix("bare_")
    path = sb.write_bag(root / fmt, sb.BagSpec(n=n, storage=storage, **spec), frames[:n])
    return path / f"{fmt}.mcap" if fmt == "bare_mcap" else path


def _run(bag, out, model, *extra):
    return main(["bag", str(bag), "--out", str(out), "--weights", str(model), *extra])


def _read(path):
    """``{topic: [(log_time, message), ...]}`` and ``{topic: type}`` of a bag, via rosbags."""
    with AnyReader([Path(path)]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        out = {}
        for c, t, raw in reader.messages():
            out.setdefault(c.topic, []).append((t, reader.deserialize(raw, c.msgtype)))
    return out, types


def _connections(path):
    """``{topic: connection}`` of a bag, via rosbags (QoS and latching in ``ext``)."""
    with AnyReader([Path(path)]) as reader:
        return {c.topic: c for c in reader.connections}


def _edge(tf):
    """``(parent, child, stamp, translation (3,), quaternion (x, y, z, w))`` of a transform."""
    t, q = tf.transform.translation, tf.transform.rotation
    stamp = (tf.header.stamp.sec, tf.header.stamp.nanosec)
    return (
        tf.header.frame_id,
        tf.child_frame_id,
        stamp,
        np.array([t.x, t.y, t.z]),
        (q.x, q.y, q.z, q.w),
    )


def _matrix(translation, quaternion):
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat(quaternion).as_matrix()
    out[:3, 3] = translation
    return out


def _same_rotation(quaternion, matrix):
    """The quaternion is the rotation of ``matrix`` (either sign), unit, with w >= 0."""
    ref = Rotation.from_matrix(matrix[:3, :3]).as_quat()
    q = np.asarray(quaternion)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12) and q[3] >= 0
    assert np.allclose(q, ref, atol=1e-9) or np.allclose(q, -ref, atol=1e-9)


def _check_static_tf(message, mounting_edges, stamp, base="base_link", camera="cam_optical"):
    """One ``/tf_static`` message: the given edges in order, composing to ``base_from_camera``."""
    edges = [_edge(tf) for tf in message.transforms]
    assert [(p, c) for p, c, *_ in edges] == [(p, c) for p, c, _ in mounting_edges]
    composed = np.eye(4)
    for (_, _, s, t, q), (_, _, matrix) in zip(edges, mounting_edges, strict=True):
        assert s == stamp
        assert np.allclose(t, matrix[:3, 3], atol=1e-12)
        _same_rotation(q, matrix)
        composed = composed @ _matrix(t, q)
    assert (edges[0][0], edges[-1][1]) == (base, camera)  # the grids' and the overlay's frames
    return composed


def _check_odom_tf(message, pose, stamp):
    """One ``/tf`` message: odom -> base_link at ``stamp``, the planar ``pose`` (x, y, yaw)."""
    ((parent, child, s, t, q),) = [_edge(tf) for tf in message.transforms]
    x, y, yaw = pose
    assert (parent, child, s) == ("odom", "base_link", stamp)
    assert np.allclose(t, (x, y, 0.0), atol=1e-9)
    assert np.allclose(q, (0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)), atol=1e-9)


def _input_mounting():
    """The input bags' /tf_static edges: base_link -> cam_link -> cam_optical."""
    base_from_optical = sb.known_camera().base_from_camera
    link_from_optical = np.linalg.inv(sb.BASE_FROM_LINK) @ base_from_optical
    edges = [
        ("base_link", "cam_link", sb.BASE_FROM_LINK),
        ("cam_link", "cam_optical", link_from_optical),
    ]
    return edges, base_from_optical


def _expected(bag, frames, model, camera=None, every=1, n=N, cost_model=None):
    """Costmaps and fused windows computed here from the same frames, camera and poses."""
    with BagReader(bag) as reader:
        mount = reader.static_transforms().lookup("base_link", "cam_optical")
        odom = reader.odometry("/odom") if "/odom" in reader.topics else None
    if camera is None:
        k = sb.known_camera()
        camera = CameraModel(k.image_size, k.fx, k.fy, k.cx, k.cy, mount)
    g = DEFAULT_GRID
    projector = GroundProjector(camera, g.resolution, g.x_range, g.y_range, cost_model=cost_model)
    rolling = RollingCostmap(
        FUSED.size_m, FUSED.resolution, decay=FUSED.decay, cost_model=cost_model, frame_id="odom"
    )
    grids, fused = [], []
    for i in range(0, n, every):
        probs = _probs(model, frames, i)
        grids.append(projector.costmap(probs, frame_id="base_link"))
        if odom is not None:
            rolling.update_from_image(probs, projector, odom.track.at(sb.stamp_ns(sb.stamp(i))))
            fused.append(rolling.window())
    return grids, fused


def _check_grid(msg, costmap, stamp):
    ref = to_occupancy_grid(costmap)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == stamp
    assert msg.header.frame_id == costmap.frame_id
    assert (msg.info.width, msg.info.height) == (ref["info"]["width"], ref["info"]["height"])
    assert msg.info.resolution == pytest.approx(ref["info"]["resolution"])
    assert (msg.info.origin.position.x, msg.info.origin.position.y) == costmap.origin
    assert msg.data.tolist() == ref["data"]


@pytest.fixture(scope="module", params=["ros1", "sqlite3", "mcap", "bare_mcap"])
def converted(request, tmp_path_factory, frames, models):
    root = tmp_path_factory.mktemp(request.param)
    bag = _write_input(root, request.param, frames)
    out = root / ("out.bag" if request.param == "ros1" else "out")
    assert _run(bag, out, models["random"]) == 0
    return bag, out


def test_grids_stamps_and_frame_ids(converted, frames, models):
    bag, out = converted
    msgs, types = _read(out)
    ros2 = out.suffix != ".bag"
    assert types == {
        TOPICS["info"]: "std_msgs/msg/String",
        TOPICS["costmap"]: "nav_msgs/msg/OccupancyGrid",
        **({TOPICS["costmap_raw"]: "nav2_msgs/msg/Costmap"} if ros2 else {}),
        TOPICS["fused"]: "nav_msgs/msg/OccupancyGrid",
        TOPICS["overlay"]: "sensor_msgs/msg/Image",
        TOPICS["tf"]: "tf2_msgs/msg/TFMessage",
        TOPICS["tf_static"]: "tf2_msgs/msg/TFMessage",
    }
    grids, fused = _expected(bag, frames, models["random"])
    assert len(msgs[TOPICS["costmap"]]) == len(msgs[TOPICS["fused"]]) == N
    for i in range(N):
        log_time = sb.stamp_ns(sb.stamp(i)) + 1_000_000  # the image's recording time
        t, grid = msgs[TOPICS["costmap"]][i]
        assert t == log_time
        _check_grid(grid, grids[i], sb.stamp(i))
        t, window = msgs[TOPICS["fused"]][i]
        assert t == log_time and window.header.frame_id == "odom"
        _check_grid(window, fused[i], sb.stamp(i))
        _, overlay = msgs[TOPICS["overlay"]][i]
        assert overlay.header.frame_id == "cam_optical" and overlay.encoding == "rgb8"
        assert (overlay.height, overlay.width) == sb.SIZE
        if ros2:
            _, raw = msgs[TOPICS["costmap_raw"]][i]
            assert raw.data.tolist() == to_nav2_costmap(grids[i]).ravel().tolist()
    # the fused window holds more known cells than one frame and it moves with the robot
    assert (np.asarray(msgs[TOPICS["fused"]][-1][1].data) >= 0).sum() > (
        np.asarray(msgs[TOPICS["fused"]][0][1].data) >= 0
    ).sum()
    info = json.loads(msgs[TOPICS["info"]][0][1].data)
    assert info["smooth"] is True and info["samples"] == 1 and info["every"] == 1
    assert info["sources"]["mounting"] == "/tf_static base_link -> cam_optical"
    assert info["sources"]["calibration"] == "CameraInfo on /cam/camera_info"


@pytest.mark.parametrize("converted", ["sqlite3", "mcap", "bare_mcap"], indirect=True)
def test_ros2_output_read_with_the_mcap_reader(converted, frames, models):
    bag, out = converted
    grids, _ = _expected(bag, frames, models["random"])
    store = ros2_typestore()
    with open(out / "out.mcap", "rb") as f:
        reader = make_reader(f)
        counts, costmaps, tfs = {}, [], {TOPICS["tf"]: [], TOPICS["tf_static"]: []}
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == TOPICS["costmap"]:
                assert schema.name == "nav_msgs/msg/OccupancyGrid" and schema.encoding == "ros2msg"
                costmaps.append(
                    (message.log_time, store.deserialize_cdr(message.data, schema.name))
                )
            if channel.topic in tfs:
                assert schema.name == "tf2_msgs/msg/TFMessage"
                tfs[channel.topic].append(
                    (message.log_time, store.deserialize_cdr(message.data, schema.name))
                )
        channels = {c.topic: c for c in reader.get_summary().channels.values()}
    assert counts == {
        TOPICS["info"]: 1,
        TOPICS["costmap"]: N,
        TOPICS["costmap_raw"]: N,
        TOPICS["fused"]: N,
        TOPICS["overlay"]: N,
        TOPICS["tf"]: N,
        TOPICS["tf_static"]: 1,
    }
    for i, (log_time, msg) in enumerate(costmaps):
        assert log_time == sb.stamp_ns(sb.stamp(i)) + 1_000_000
        _check_grid(msg, grids[i], sb.stamp(i))
    # the static TF: latched as tf2's static broadcaster offers it, the mounting as used
    (qos,) = yaml.safe_load(channels[TOPICS["tf_static"]].metadata["offered_qos_profiles"])
    assert (qos["durability"], qos["reliability"], qos["history"], qos["depth"]) == (
        "transient_local",
        "reliable",
        "keep_last",
        1,
    )
    (tf_qos,) = yaml.safe_load(channels[TOPICS["tf"]].metadata["offered_qos_profiles"])
    assert (tf_qos["durability"], tf_qos["reliability"], tf_qos["depth"]) == (
        "volatile",
        "reliable",
        100,
    )
    # the grids: as Nav2 publishes its costmaps, so that a replay feeds its static layer
    for role in ("costmap", "costmap_raw", "fused", "overlay", "info"):
        (qos,) = yaml.safe_load(channels[TOPICS[role]].metadata["offered_qos_profiles"])
        assert (qos["durability"], qos["reliability"], qos["depth"]) == (
            "transient_local",
            "reliable",
            1,
        ), role
    # rosbag2 metadata version 9, every topic with its type hash
    info = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    for entry in info["topics_with_message_count"]:
        assert entry["topic_metadata"]["type_description_hash"].startswith("RIHS01_"), entry
    edges, base_from_optical = _input_mounting()
    ((log_time, static),) = tfs[TOPICS["tf_static"]]
    assert log_time == sb.stamp_ns(sb.stamp(0)) + 1_000_000
    composed = _check_static_tf(static, edges, sb.stamp(0))
    assert np.allclose(composed, base_from_optical, atol=1e-9)
    poses = sb.poses(N)
    for i, (log_time, msg) in enumerate(tfs[TOPICS["tf"]]):
        assert log_time == sb.stamp_ns(sb.stamp(i)) + 1_000_000
        _check_odom_tf(msg, poses[i], sb.stamp(i))


def test_tf_places_the_grids_in_ros1_and_rosbag2_outputs(converted):
    """/tf_static once and first (latched), /tf odom -> base per frame, the grids' frame ids."""
    _, out = converted
    msgs, _ = _read(out)
    connection = _connections(out)[TOPICS["tf_static"]]
    if out.suffix == ".bag":
        assert connection.ext.latching == 1
    else:
        (qos,) = connection.ext.offered_qos_profiles
        assert qos.durability == QosDurability.TRANSIENT_LOCAL and qos.depth == 1
    assert len(msgs[TOPICS["tf_static"]]) == 1
    first_log_time = min(t for topic in msgs.values() for t, _ in topic)
    log_time, static = msgs[TOPICS["tf_static"]][0]
    assert log_time == first_log_time
    edges, base_from_optical = _input_mounting()
    composed = _check_static_tf(static, edges, sb.stamp(0))
    assert np.allclose(composed, base_from_optical, atol=1e-9)  # the known camera mounting
    frame_ids = {m.header.frame_id for _, m in msgs[TOPICS["costmap"]]}
    assert frame_ids == {static.transforms[0].header.frame_id}
    assert {m.header.frame_id for _, m in msgs[TOPICS["overlay"]]} == {
        static.transforms[-1].child_frame_id
    }
    poses = sb.poses(N)
    assert len(msgs[TOPICS["tf"]]) == N
    for i, (log_time, msg) in enumerate(msgs[TOPICS["tf"]]):
        assert log_time == msgs[TOPICS["costmap"]][i][0]  # beside the frame's grids
        _check_odom_tf(msg, poses[i], sb.stamp(i))
        assert msg.transforms[0].header.frame_id == msgs[TOPICS["fused"]][i][1].header.frame_id
        assert msg.transforms[0].child_frame_id == msgs[TOPICS["costmap"]][i][1].header.frame_id


def test_every_n_and_sources_logged(tmp_path, frames, models, caplog):
    bag = _write_input(tmp_path, "mcap", frames, n=3, motion="tf")
    with caplog.at_level(logging.INFO, logger="sevnav"):
        assert _run(bag, tmp_path / "out", models["random"], "--every", "2") == 0
    assert "mounting: /tf_static base_link -> cam_optical" in caplog.text
    assert "motion: /tf odom -> base_link" in caplog.text
    msgs, _ = _read(tmp_path / "out")
    stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in msgs[TOPICS["costmap"]]]
    assert stamps == [sb.stamp(0), sb.stamp(2)]  # frames 0 and 2 of 3
    grids, fused = _expected(bag, frames, models["random"], every=2, n=3)
    for msg, grid in zip(msgs[TOPICS["costmap"]], grids, strict=True):
        _check_grid(msg[1], grid, (msg[1].header.stamp.sec, msg[1].header.stamp.nanosec))
    # motion from /tf: only odom -> base_link is written back (the input's map -> odom is not)
    poses = sb.poses(3)
    assert len(msgs[TOPICS["tf"]]) == 2
    for (_, msg), i in zip(msgs[TOPICS["tf"]], (0, 2), strict=True):
        _check_odom_tf(msg, poses[i], sb.stamp(i))


def test_compressed_images_without_motion(tmp_path, frames, models):
    bag = _write_input(
        tmp_path,
        "mcap",
        frames,
        encoding="png",
        image_topic="/cam/image_raw/compressed",
        motion=None,
    )
    assert _run(bag, tmp_path / "out", models["random"]) == 0
    msgs, types = _read(tmp_path / "out")
    assert TOPICS["fused"] not in types and TOPICS["tf"] not in types  # no motion
    edges, base_from_optical = _input_mounting()
    _check_static_tf(msgs[TOPICS["tf_static"]][0][1], edges, sb.stamp(0))
    grids, _ = _expected(bag, frames, models["random"])  # PNG is lossless: the same frames
    for i, (_, msg) in enumerate(msgs[TOPICS["costmap"]]):
        _check_grid(msg, grids[i], sb.stamp(i))


def test_mounting_and_calibration_from_the_options(tmp_path, frames, models, caplog):
    bag = _write_input(tmp_path, "mcap", frames, tf_static=False, motion=None)
    # no mounting anywhere: the pitch is estimated; ground up to the top of every frame is no
    # horizon evidence, so the default 5 deg at the assumed 1.2 m is used, and said
    assert _run(bag, tmp_path / "estimated", models["preferable"]) == 0
    msgs, _ = _read(tmp_path / "estimated")
    info = json.loads(msgs[TOPICS["info"]][0][1].data)
    assert info["sources"]["camera"]["source"] == "default pitch (no horizon evidence)"
    assert info["sources"]["camera"]["pitch_frames"] == N
    default = [("base_link", "cam_optical", mounting_transform(1.2, 5.0))]
    _check_static_tf(msgs[TOPICS["tf_static"]][0][1], default, sb.stamp(0))
    with caplog.at_level(logging.INFO, logger="sevnav"):
        args = ["--height", "1.3", "--pitch", "8"]
        assert _run(bag, tmp_path / "out", models["random"], *args) == 0
    assert "mounting: --height 1.3 --pitch 8.0" in caplog.text
    k = sb.known_camera()
    camera = CameraModel.from_intrinsics(
        k.image_size, k.fx, k.fy, k.cx, k.cy, height=1.3, pitch_deg=8.0
    )
    projector = GroundProjector(camera)
    msgs, types = _read(tmp_path / "out")
    for i, (_, msg) in enumerate(msgs[TOPICS["costmap"]]):
        ref = projector.costmap(_probs(models["random"], frames, i), frame_id="base_link")
        _check_grid(msg, ref, sb.stamp(i))
    # no /tf_static in the input: the one edge of the options' mounting, no /tf without motion
    assert TOPICS["tf"] not in types
    mounting = mounting_transform(1.3, 8.0)
    ((_, static),) = msgs[TOPICS["tf_static"]]
    edges = [("base_link", "cam_optical", mounting)]
    assert np.allclose(_check_static_tf(static, edges, sb.stamp(0)), mounting, atol=1e-12)


def test_camera_file_without_camera_info(tmp_path, frames, models):
    bag = _write_input(tmp_path, "ros1", frames, camera_info=False, tf_static=False)
    assert _run(bag, tmp_path / "none", models["random"]) == 2
    camera = sb.known_camera()
    camera.save(tmp_path / "cam.yaml")
    out = tmp_path / "out.bag"
    assert _run(bag, out, models["random"], "--camera", str(tmp_path / "cam.yaml")) == 0
    msgs, _ = _read(out)
    loaded = CameraModel.load(tmp_path / "cam.yaml")
    projector = GroundProjector(loaded)
    for i, (_, msg) in enumerate(msgs[TOPICS["costmap"]]):
        ref = projector.costmap(_probs(models["random"], frames, i), frame_id="base_link")
        _check_grid(msg, ref, sb.stamp(i))
    # ROS 1 output: the --camera file's mounting as /tf_static, latched
    assert _connections(out)[TOPICS["tf_static"]].ext.latching == 1
    edges = [("base_link", "cam_optical", loaded.base_from_camera)]
    _check_static_tf(msgs[TOPICS["tf_static"]][0][1], edges, sb.stamp(0))
    for i, (_, msg) in enumerate(msgs[TOPICS["tf"]]):
        _check_odom_tf(msg, sb.poses(N)[i], sb.stamp(i))
    info = json.loads(msgs[TOPICS["info"]][0][1].data)
    assert info["sources"]["calibration"] == f"--camera {tmp_path / 'cam.yaml'}"


def test_ros_camera_info_file_with_the_mounting_from_tf_static(tmp_path, frames, models, caplog):
    bag = _write_input(tmp_path, "sqlite3", frames, camera_info=False)
    k = sb.known_camera()
    h, w = k.image_size
    info = {"image_width": w, "image_height": h, "camera_matrix": {"data": k.K.ravel().tolist()}}
    (tmp_path / "info.yaml").write_text(json.dumps(info))  # JSON is YAML
    with caplog.at_level(logging.INFO, logger="sevnav"):
        assert (
            _run(bag, tmp_path / "out", models["random"], "--camera", str(tmp_path / "info.yaml"))
            == 0
        )
    assert "mounting: /tf_static base_link -> cam_optical" in caplog.text
    msgs, _ = _read(tmp_path / "out")
    grids, _ = _expected(bag, frames, models["random"])
    for i, (_, msg) in enumerate(msgs[TOPICS["costmap"]]):
        _check_grid(msg, grids[i], sb.stamp(i))


def test_plan_writes_a_path_per_frame(tmp_path, frames, models):
    bag = _write_input(tmp_path, "mcap", frames)
    assert _run(bag, tmp_path / "out", models["preferable"], "--plan") == 0
    msgs, types = _read(tmp_path / "out")
    assert types[TOPICS["plan"]] == "nav_msgs/msg/Path"
    for i, (_, path) in enumerate(msgs[TOPICS["plan"]]):
        assert path.header.frame_id == "base_link"
        assert (path.header.stamp.sec, path.header.stamp.nanosec) == sb.stamp(i)
        xy = np.array([(p.pose.position.x, p.pose.position.y) for p in path.poses])
        assert len(xy) >= 2 and np.allclose(xy[0], (0.0, 0.0), atol=0.1) and xy[-1, 0] > 5.0
    info = json.loads(msgs[TOPICS["info"]][0][1].data)
    assert info["smooth"] is True and info["planner"]["planner"] == "bitstar"


def test_plan_with_the_grid_planner_and_a_budget(tmp_path, frames, models):
    bag = _write_input(tmp_path, "mcap", frames)
    argv = ["--plan", "--planner", "grid", "--time-limit", "0.5", "--seed", "3"]
    assert _run(bag, tmp_path / "out", models["preferable"], *argv) == 0
    msgs, _ = _read(tmp_path / "out")
    assert all(len(p.poses) >= 2 for _, p in msgs[TOPICS["plan"]])
    info = json.loads(msgs[TOPICS["info"]][0][1].data)
    assert info["planner"] == {"planner": "grid", "time_limit": 0.5, "seed": 3}


def test_no_path_is_exit_1_with_the_bag_written(tmp_path, frames, models):
    bag = _write_input(tmp_path, "mcap", frames)
    out = tmp_path / "out"
    assert _run(bag, out, models["impossible"], "--plan", "--no-smooth", "--samples", "3") == 1
    msgs, _ = _read(out)
    assert [len(p.poses) for _, p in msgs[TOPICS["plan"]]] == [0] * N
    info = json.loads(msgs[TOPICS["info"]][0][1].data)
    assert info["smooth"] is False and info["samples"] == 3 and info["caution"] == 1.0


@pytest.mark.parametrize(
    ("spec", "args", "message"),
    [
        ({}, ["--image-topic", "/nope"], "no topic /nope; image topics: /cam/image_raw"),
        ({}, ["--camera-info-topic", "/nope"], "no topic /nope; CameraInfo topics"),
        ({}, ["--odom-topic", "/nope"], "no topic /nope; Odometry topics: /odom"),
        ({}, ["--every", "0"], "--every must be a positive"),
        ({}, ["--caution", "2"], "--caution applies with --samples N > 1 only"),
        ({}, ["--planner", "astar"], "unknown planner 'astar'; valid names:"),
        ({}, ["--time-limit", "0"], "--time-limit must be a positive number of seconds"),
        ({}, ["--seed", "-1"], "--seed must be an integer in"),
        ({}, ["--samples", "2", "--caution", "nan"], "--caution must be a finite number >= 0"),
        ({"encoding": "16UC1"}, [], "image encoding '16UC1' is not supported"),
        ({"camera_info": False}, [], "no camera: .* no sensor_msgs/CameraInfo on /cam/camera_info"),
        ({"n": 0, "extra_topics": {"/note": "std_msgs/msg/String"}}, [], "holds no images"),
    ],
)
def test_bad_input_is_exit_2_with_one_line(tmp_path, frames, models, capsys, spec, args, message):
    n = spec.pop("n", N)
    bag = sb.write_bag(tmp_path / "in", sb.BagSpec(n=n, **spec), frames[:n])
    out = tmp_path / "out"
    assert _run(bag, out, models["random"], *args) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("sevnav bag: error: ")
    assert re.search(message, err), err
    assert "Traceback" not in capsys.readouterr().err
    assert not out.exists()


def test_existing_output_and_missing_input(tmp_path, models, capsys):
    (tmp_path / "out").mkdir()
    (tmp_path / "in.bag").write_bytes(b"")
    assert _run(tmp_path / "in.bag", tmp_path / "out", models["random"]) == 2
    assert "exists already" in capsys.readouterr().err
    assert _run(tmp_path / "nope.bag", tmp_path / "new", models["random"]) == 2
    assert "bag not found" in capsys.readouterr().err
    assert _run(tmp_path / "in.bag", tmp_path / "new", models["random"]) == 2
    assert "cannot read the bag" in capsys.readouterr().err


def test_the_shipped_example_recording(tmp_path, models, caplog):
    """`sevnav bag examples/demo_drive.mcap` (see examples/make_bag_example.py)."""
    example = Path(__file__).resolve().parents[2] / "examples" / "demo_drive.mcap"
    assert example.stat().st_size < 2_000_000
    with BagReader(example) as reader:
        assert reader.count("/camera/image_raw/compressed") == 8
        mount = reader.static_transforms().lookup("base_footprint", "camera_optical_frame")
    demo = CameraModel.load(example.parent / "demo_camera.yaml")
    assert np.allclose(mount, demo.base_from_camera, atol=1e-9)
    with caplog.at_level(logging.INFO, logger="sevnav"):
        assert _run(example, tmp_path / "out", models["random"], "--every", "4") == 0
    assert "motion: nav_msgs/Odometry on /odom" in caplog.text
    msgs, _ = _read(tmp_path / "out")
    assert [m.header.frame_id for _, m in msgs[TOPICS["costmap"]]] == ["base_footprint"] * 2
    assert [m.header.frame_id for _, m in msgs[TOPICS["fused"]]] == ["odom"] * 2
    assert msgs[TOPICS["overlay"]][0][1].width == 640
    static = msgs[TOPICS["tf_static"]][0][1]
    assert [(tf.header.frame_id, tf.child_frame_id) for tf in static.transforms] == [
        ("base_footprint", "camera_link"),
        ("camera_link", "camera_optical_frame"),
    ]
    frames = [
        (m.transforms[0].header.frame_id, m.transforms[0].child_frame_id)
        for _, m in msgs[TOPICS["tf"]]
    ]
    assert frames == [("odom", "base_footprint")] * 2


def test_the_cost_models_lethal_rule_reaches_both_grids(tmp_path, frames, models):
    """``--cost-model``: the per-frame and the fused grids both follow its lethal rule."""
    bag = _write_input(tmp_path, "mcap", frames)
    model = CostModel(lethal_probability=0.3, lethal_share=0.1, level_costs=(1.0, 0.7, 0.1))
    (tmp_path / "model.json").write_text(json.dumps(model.to_json()))
    argv = ["--cost-model", str(tmp_path / "model.json")]
    assert _run(bag, tmp_path / "out", models["random"], *argv) == 0
    assert _run(bag, tmp_path / "default", models["random"]) == 0
    msgs, _ = _read(tmp_path / "out")
    plain, _ = _read(tmp_path / "default")
    grids, fused = _expected(bag, frames, models["random"], cost_model=model)
    for i in range(N):
        _check_grid(msgs[TOPICS["costmap"]][i][1], grids[i], sb.stamp(i))
        _check_grid(msgs[TOPICS["fused"]][i][1], fused[i], sb.stamp(i))
    lethal = [
        [int((np.asarray(m[TOPICS[t]][-1][1].data) == 100).sum()) for m in (plain, msgs)]
        for t in ("costmap", "fused")
    ]
    assert lethal[0][1] > lethal[0][0] and lethal[1][1] > lethal[1][0]  # looser in both
    info = json.loads(msgs[TOPICS["info"]][0][1].data)
    assert CostModel.from_json(info["cost_model"]) == model


def test_cautious_samples_are_what_the_fused_grid_fuses(tmp_path, frames, models, monkeypatch):
    """``--samples N --caution k``: the fused grid fuses the probabilities the costmap used."""
    from sevnav.costmap import projection, rolling

    projected, fused = [], []
    costmap, update = projection.GroundProjector.costmap, rolling.RollingCostmap.update_from_image

    def spy_costmap(self, probs, *a, **kw):
        projected.append(np.array(probs))
        return costmap(self, probs, *a, **kw)

    def spy_update(self, probs, *a, **kw):
        fused.append(np.array(probs))
        return update(self, probs, *a, **kw)

    monkeypatch.setattr(projection.GroundProjector, "costmap", spy_costmap)
    monkeypatch.setattr(rolling.RollingCostmap, "update_from_image", spy_update)
    bag = _write_input(tmp_path, "mcap", frames)
    argv = ["--samples", "3", "--caution", "2", "--plan", "--planner", "grid"]
    assert _run(bag, tmp_path / "out", models["random"], *argv) == 0
    assert len(projected) == len(fused) == N
    for p, f, i in zip(projected, fused, range(N), strict=True):
        np.testing.assert_array_equal(f, p)
        # cautious: more impossible than the mean of the samples predicts
        assert p[0].mean() > _probs(models["random"], frames, i)[0].mean()


@pytest.mark.parametrize(
    ("text", "extra", "message"),
    [
        ('{"lethal_share": 2}', [], r"--cost-model .*model.json: lethal_share must be in \(0, 1\]"),
        ('{"speed": 1}', [], r"unknown cost model key\(s\) 'speed'"),
        ("[" * 100_000, [], "--cost-model .*model.json: "),
        ("{}", ["--unknown-cost", "lots"], "--unknown-cost must be a number or 'forbid'"),
        ("{}", ["--length-weight", "-1"], "length_weight must be >= 0"),
    ],
)
def test_a_bad_cost_model_is_exit_2_before_the_bag_is_read(
    tmp_path, models, capsys, text, extra, message
):
    (tmp_path / "model.json").write_text(text)
    argv = ["--cost-model", str(tmp_path / "model.json"), *extra]
    assert _run(tmp_path / "missing.bag", tmp_path / "out", models["random"], *argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(message, err[0]), err


def test_a_truncated_input_exits_2_with_one_line_and_writes_nothing(
    models, frames, tmp_path, capsys
):
    bag = _write_input(tmp_path, "bare_mcap", frames)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    out = tmp_path / "out"
    assert _run(cut, out, models["preferable"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"sevnav bag: error: cannot read the bag {cut}")
    assert not out.exists() and not list(tmp_path.glob(".out*"))


def test_a_fisheye_camera_info_is_taken(models, frames, tmp_path, monkeypatch, capsys):
    original = sb._camera_info_msg

    def fisheye(out, s, spec):
        import dataclasses

        msg = original(out, s, spec)
        d = np.array([0.01, 0.0, 0.0, 0.0])
        return dataclasses.replace(
            msg, distortion_model="equidistant", **{"D" if out.ros1 else "d": d}
        )

    monkeypatch.setattr(sb, "_camera_info_msg", fisheye)
    bag = _write_input(tmp_path, "mcap", frames)
    assert _run(bag, tmp_path / "out", models["preferable"]) == 0
    assert len(_read(tmp_path / "out")[0][TOPICS["costmap"]]) == N
