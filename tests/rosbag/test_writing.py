import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from sevnav.costmap import Costmap
from sevnav.rosbag.messages import (
    COSTMAP,
    OCCUPANCY_GRID,
    PATH,
    TF_MESSAGE,
    nav2_costmap_message,
    occupancy_grid_message,
    path_message,
    tf_message,
    transform_stamped,
)
from sevnav.rosbag.writing import BagWriter, ros1_typestore, ros2_typestore


@pytest.fixture
def costmap():
    cost = np.linspace(0.0, 1.0, 12, dtype=np.float32).reshape(3, 4)
    cost[1, 2] = np.nan
    return Costmap(cost, cost > 0.95, 0.5, origin=(-1.0, 2.0), frame_id="base_link")


def _write(path, costmap):
    with BagWriter(path) as out:
        out.write("/grid", OCCUPANCY_GRID, occupancy_grid_message(costmap, (3, 4)), 3_000_000_004)
        out.write("/grid", OCCUPANCY_GRID, occupancy_grid_message(costmap, (5, 0)), 5_000_000_000)
        out.write("/path", PATH, path_message([[0, 0], [1, 1]], (3, 4), "base_link"), 3_000_000_004)
        out.write("/note", "std_msgs/msg/String", {"data": "héllo"}, 3_000_000_004)
        if out.supports(COSTMAP):
            out.write("/raw", COSTMAP, nav2_costmap_message(costmap, (3, 4)), 3_000_000_004)
        out.set_metadata("sevnav", '{"smooth": true}')
    return path


def _read(path):
    with AnyReader([path]) as reader:
        return [
            (c.topic, c.msgtype, t, reader.deserialize(raw, c.msgtype))
            for c, t, raw in reader.messages()
        ]


@pytest.mark.parametrize("name", ["out", "out.bag"])
def test_round_trip_through_rosbags(tmp_path, costmap, name):
    msgs = _read(_write(tmp_path / name, costmap))
    topics = [(topic, t) for topic, _, t, _ in msgs]
    expected = [("/grid", 3_000_000_004), ("/path", 3_000_000_004), ("/note", 3_000_000_004)]
    if name == "out":
        expected.append(("/raw", 3_000_000_004))
    assert sorted(topics) == sorted([*expected, ("/grid", 5_000_000_000)])
    grid = next(m for topic, _, t, m in msgs if topic == "/grid" and t == 3_000_000_004)
    ref = occupancy_grid_message(costmap, (3, 4))
    assert (grid.header.stamp.sec, grid.header.stamp.nanosec) == (3, 4)
    assert grid.header.frame_id == "base_link"
    assert (grid.info.width, grid.info.height, grid.info.resolution) == (4, 3, 0.5)
    assert (grid.info.origin.position.x, grid.info.origin.position.y) == (-1.0, 2.0)
    assert grid.info.origin.orientation.w == 1.0
    assert grid.data.tolist() == ref["data"].tolist()
    path = next(m for topic, _, _, m in msgs if topic == "/path")
    assert [(p.pose.position.x, p.pose.position.y) for p in path.poses] == [(0, 0), (1, 1)]
    assert next(m for topic, _, _, m in msgs if topic == "/note").data == "héllo"
    if name == "out":
        raw = next(m for topic, _, _, m in msgs if topic == "/raw")
        assert raw.data.tolist() == nav2_costmap_message(costmap, (0, 0))["data"].tolist()
        assert (raw.metadata.size_x, raw.metadata.size_y, raw.metadata.layer) == (4, 3, "sevnav")


def test_ros2_output_is_mcap_that_the_mcap_reader_reads(tmp_path, costmap):
    path = _write(tmp_path / "out", costmap)
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap"
    assert meta["custom_data"] == {"sevnav": '{"smooth": true}'}
    store = ros2_typestore()
    with open(path / "out.mcap", "rb") as f:
        reader = make_reader(f)
        seen = {}
        for schema, channel, message in reader.iter_messages():
            assert (channel.message_encoding, schema.encoding) == ("cdr", "ros2msg")
            seen.setdefault(channel.topic, []).append(message.log_time)
            if channel.topic == "/grid" and message.log_time == 3_000_000_004:
                grid = store.deserialize_cdr(message.data, schema.name)
        schemas = {s.name for s in reader.get_summary().schemas.values()}
    assert schemas == {
        "nav_msgs/msg/OccupancyGrid",
        "nav_msgs/msg/Path",
        "std_msgs/msg/String",
        "nav2_msgs/msg/Costmap",
    }
    assert seen["/grid"] == [3_000_000_004, 5_000_000_000]
    assert grid.data.tolist() == occupancy_grid_message(costmap, (3, 4))["data"].tolist()


def test_nav2_costmap_is_ros2_only(tmp_path):
    with BagWriter(tmp_path / "a.bag") as ros1, BagWriter(tmp_path / "b") as ros2:
        assert not ros1.supports(COSTMAP) and ros2.supports(COSTMAP)
        assert ros1.supports(OCCUPANCY_GRID)


def test_existing_output_is_refused(tmp_path):
    (tmp_path / "taken").mkdir()
    with pytest.raises(ValueError, match="exists already"):
        BagWriter(tmp_path / "taken")


@pytest.mark.parametrize("name", ["out", "out.bag"])
def test_a_failure_while_writing_removes_the_output(tmp_path, costmap, name):
    with pytest.raises(RuntimeError, match="boom"), BagWriter(tmp_path / name) as out:
        out.write("/grid", OCCUPANCY_GRID, occupancy_grid_message(costmap, (1, 0)), 1)
        raise RuntimeError("boom")
    assert not (tmp_path / name).exists()


def test_a_topic_keeps_its_type(tmp_path, costmap):
    with pytest.raises(ValueError, match="holds nav_msgs/msg/OccupancyGrid"):
        with BagWriter(tmp_path / "out") as out:
            out.write("/grid", OCCUPANCY_GRID, occupancy_grid_message(costmap, (1, 0)), 1)
            out.write("/grid", PATH, path_message(None, (1, 0), "b"), 2)
    assert not (tmp_path / "out").exists()


def test_write_needs_an_open_bag(tmp_path):
    with pytest.raises(ValueError, match="not open"):
        BagWriter(tmp_path / "out").write("/a", "std_msgs/msg/String", {"data": ""}, 0)


@pytest.mark.parametrize("name", ["out", "out.bag"])
def test_a_latched_topic_is_recorded_latched(tmp_path, name):
    from rosbags.interfaces import QosDurability, QosReliability

    m = np.eye(4)
    m[:3, 3] = (0.1, 0.2, 1.3)
    with BagWriter(tmp_path / name) as out:
        tf = tf_message([transform_stamped(m, (1, 2), "base_link", "cam")])
        out.write("/tf_static", TF_MESSAGE, tf, 10, latched=True)
        out.write("/tf", TF_MESSAGE, tf, 11)
    with AnyReader([tmp_path / name]) as reader:
        ext = {c.topic: c.ext for c in reader.connections}
        (msg,) = [
            reader.deserialize(raw, c.msgtype)
            for c, _, raw in reader.messages()
            if c.topic == "/tf_static"
        ]
    if name == "out.bag":
        assert ext["/tf_static"].latching == 1 and not ext["/tf"].latching
    else:
        (qos,) = ext["/tf_static"].offered_qos_profiles
        assert qos.durability == QosDurability.TRANSIENT_LOCAL
        assert qos.reliability == QosReliability.RELIABLE and qos.depth == 1
        (tf_qos,) = ext["/tf"].offered_qos_profiles
        assert tf_qos.durability == QosDurability.VOLATILE and tf_qos.depth == 100
        assert tf_qos.reliability == QosReliability.RELIABLE
    (edge,) = msg.transforms
    assert (edge.header.frame_id, edge.child_frame_id) == ("base_link", "cam")
    assert edge.transform.translation.z == 1.3 and edge.transform.rotation.w == 1.0


def test_ros1_tf_message_has_the_ros1_md5():
    store = ros1_typestore()
    assert store.generate_msgdef(TF_MESSAGE, ros_version=1)[1] == "94810edda583a504dfda3829e70d7eec"


def test_a_topic_keeps_its_latching(tmp_path):
    tf = tf_message([])
    with pytest.raises(ValueError, match="first written latched"):
        with BagWriter(tmp_path / "out") as out:
            out.write("/tf_static", TF_MESSAGE, tf, 1, latched=True)
            out.write("/tf_static", TF_MESSAGE, tf, 2)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name", ["out", "out.bag"])
def test_a_bag_appears_only_when_whole_and_a_second_writer_fails_at_once(tmp_path, costmap, name):
    import os

    target = tmp_path / name
    with BagWriter(target) as first:
        first.write("/grid", OCCUPANCY_GRID, occupancy_grid_message(costmap, (1, 0)), 1)
        assert not target.exists()  # written under a temporary sibling name
        with pytest.raises(FileExistsError, match=rf"another run \(process {os.getpid()}\)"):
            BagWriter(target).__enter__()
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    with AnyReader([target]) as reader:
        assert sum(1 for _ in reader.messages()) == 1


@pytest.mark.parametrize("name", ["out", "out.bag"])
def test_a_bag_killed_midway_leaves_no_output_and_the_rerun_succeeds(tmp_path, costmap, name):
    import signal
    import subprocess
    import sys
    import textwrap
    from pathlib import Path

    target = tmp_path / name
    code = textwrap.dedent(
        f"""
        import os, signal
        from sevnav.rosbag.writing import BagWriter
        with BagWriter({str(target)!r}) as out:
            out.write("/note", "std_msgs/msg/String", {{"data": "half"}}, 1)
            os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    repo = Path(__file__).resolve().parents[2]
    proc = subprocess.run([sys.executable, "-c", code], cwd=repo, check=False)
    assert proc.returncode == -signal.SIGKILL
    assert not target.exists()  # never an unreadable bag at the output path
    _write(target, costmap)  # the rerun is not refused: it takes the killed run's folder over
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    with AnyReader([target]) as reader:
        assert {c.topic for c in reader.connections} >= {"/grid", "/path", "/note"}


def test_a_full_disk_names_the_output_and_leaves_nothing(tmp_path):
    import subprocess
    import sys
    import textwrap
    from pathlib import Path

    target = tmp_path / "out"
    code = textwrap.dedent(
        f"""
        import resource, signal
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit: EFBIG
        from sevnav.rosbag.writing import BagWriter
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, resource.RLIM_INFINITY))
        try:
            with BagWriter({str(target)!r}) as out:
                for i in range(100):
                    out.write("/note", "std_msgs/msg/String", {{"data": "x" * 1000}}, i)
        except OSError as exc:
            print("error", exc.filename)
        """
    )
    repo = Path(__file__).resolve().parents[2]
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=repo, capture_output=True, text=True, check=False
    )
    assert proc.stdout.strip() == f"error {target}", proc.stderr
    assert list(tmp_path.iterdir()) == []


def _installed_share(package):
    """The ``share/<package>`` folder of an installed ROS message wheel, or None."""
    import sysconfig
    from pathlib import Path

    share = Path(sysconfig.get_path("data")) / "share" / package
    return share if share.is_dir() else None


def _rosidl_hashes(package, definitions, root):
    """RIHS01 hashes rosidl's own generator gives ``{name: .msg text}`` of ``package``.

    The definitions are converted to IDL (``rosidl_adapter``) and hashed by
    ``rosidl_generator_type_description`` against the installed Kilted type descriptions of
    the packages they use (geometry_msgs, std_msgs, builtin_interfaces).
    """
    import contextlib
    import io
    import json
    from pathlib import Path

    adapter = pytest.importorskip("rosidl_adapter.msg", reason="the ros2 extra is not installed")
    generator = pytest.importorskip(
        "rosidl_generator_type_description", reason="the ros2 extra is not installed"
    )
    source, idl = root / package, root / "idl" / package
    (source / "msg").mkdir(parents=True)
    (idl / "msg").mkdir(parents=True)
    tuples = []
    for name, text in definitions.items():
        (source / "msg" / f"{name}.msg").write_text(text)
        with contextlib.redirect_stdout(io.StringIO()):  # it prints the files it converts
            adapter.convert_msg_to_idl(source, package, Path("msg", f"{name}.msg"), idl / "msg")
        tuples.append(f"{idl}:msg/{name}.idl")
    depends = ("geometry_msgs", "std_msgs", "builtin_interfaces")
    arguments = {
        "package_name": package,
        "output_dir": str(root / "out" / package),
        "idl_tuples": tuples,
        "include_paths": [f"{d}:{_installed_share(d)}" for d in depends],
    }
    (root / f"{package}.json").write_text(json.dumps(arguments))
    out = {}
    for path in generator.generate_type_hash(str(root / f"{package}.json")):
        top = json.loads(path.read_text())["type_hashes"][0]
        out[top["type_name"]] = top["hash_string"]
    return out


def test_ros2_type_hashes_are_the_real_ros_packages(tmp_path, costmap):
    """The metadata's RIHS01 hashes: those of the installed Kilted message packages.

    Types with a wheel: the hash in the package's own type description
    (``share/<pkg>/msg/<Name>.json``, what rclpy advertises). ``tf2_msgs`` and ``nav2_msgs``
    have no wheel: the hash rosidl's generator computes from their definitions on the
    installed Kilted packages, and for ``tf2_msgs/msg/TFMessage`` also the hash tf2's
    broadcasters advertise on Jazzy and Kilted.
    """
    import json

    from sevnav.rosbag.messages import COSTMAP_METADATA_MSG, COSTMAP_MSG, IMAGE, image_message
    from sevnav.rosbag.writing import TF_MESSAGE_MSG

    if _installed_share("nav_msgs") is None:
        pytest.skip("the ros2 extra is not installed (no nav_msgs type descriptions)")
    image = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    with BagWriter(tmp_path / "out") as out:
        out.write("/grid", OCCUPANCY_GRID, occupancy_grid_message(costmap, (3, 4)), 1)
        out.write("/raw", COSTMAP, nav2_costmap_message(costmap, (3, 4)), 1)
        out.write("/path", PATH, path_message([[0, 0], [1, 1]], (3, 4), "base_link"), 1)
        out.write("/overlay", IMAGE, image_message(image, (3, 4), "cam"), 1)
        out.write("/info", "std_msgs/msg/String", {"data": "{}"}, 1, latched=True)
        out.write(
            "/tf", TF_MESSAGE, tf_message([transform_stamped(np.eye(4), (3, 4), "a", "b")]), 1
        )
    meta = yaml.safe_load((tmp_path / "out" / "metadata.yaml").read_text())
    recorded = {
        t["topic_metadata"]["type"]: t["topic_metadata"]["type_description_hash"]
        for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]
    }
    assert len(recorded) == 6
    installed = {}
    for msgtype in recorded:
        package, _, name = msgtype.split("/")
        share = _installed_share(package)
        if share is not None:
            description = json.loads((share / "msg" / f"{name}.json").read_text())
            installed[msgtype] = description["type_hashes"][0]["hash_string"]
    assert set(installed) == {OCCUPANCY_GRID, PATH, IMAGE, "std_msgs/msg/String"}
    generated = _rosidl_hashes("tf2_msgs", {"TFMessage": TF_MESSAGE_MSG}, tmp_path / "gen")
    definitions = {"CostmapMetaData": COSTMAP_METADATA_MSG, "Costmap": COSTMAP_MSG}
    generated.update(_rosidl_hashes("nav2_msgs", definitions, tmp_path / "gen"))
    assert set(generated) == {TF_MESSAGE, COSTMAP, "nav2_msgs/msg/CostmapMetaData"}
    for msgtype, value in recorded.items():
        assert value == installed.get(msgtype, generated.get(msgtype)), msgtype
    tf2 = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
    assert recorded[TF_MESSAGE] == tf2
