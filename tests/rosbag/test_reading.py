import numpy as np
import pytest
from synthetic_bags import BagSpec, known_camera, poses, render, stamp, write_bag

from sevnav.rosbag.reading import BagReader

N = 3
FORMATS = ["ros1", "sqlite3", "mcap", "bare_mcap"]


@pytest.fixture(scope="module")
def frames():
    return render(N, known_camera())


def _write(root, fmt, frames, **spec):
    if fmt == "ros1":
        return write_bag(root / "in.bag", BagSpec(n=N, ros=1, **spec), frames)
    path = write_bag(root / fmt, BagSpec(n=N, storage=fmt.removeprefix("bare_"), **spec), frames)
    return path / f"{fmt}.mcap" if fmt == "bare_mcap" else path


@pytest.fixture(scope="module", params=FORMATS)
def bag(request, tmp_path_factory, frames):
    return _write(tmp_path_factory.mktemp(request.param), request.param, frames)


def test_topics_and_types(bag):
    with BagReader(bag) as reader:
        assert reader.topics == {
            "/cam/camera_info": "sensor_msgs/msg/CameraInfo",
            "/cam/image_raw": "sensor_msgs/msg/Image",
            "/odom": "nav_msgs/msg/Odometry",
            "/tf_static": "tf2_msgs/msg/TFMessage",
        }
        assert reader.count("/cam/image_raw") == N
        assert reader.count("/cam/camera_info") == 2 * N


def test_frames_stamps_and_frame_ids_are_exact(bag, frames):
    with BagReader(bag) as reader:
        got = list(reader.frames("/cam/image_raw"))
    assert [f.index for f in got] == list(range(N))
    assert [f.stamp for f in got] == [stamp(i) for i in range(N)]
    assert [f.log_time_ns for f in got] == [f.stamp_ns + 1_000_000 for f in got]
    assert {f.frame_id for f in got} == {"cam_optical"}
    for f, image in zip(got, frames, strict=True):
        assert np.array_equal(f.image, image)


def test_every_n_takes_frames_0_n_2n(bag):
    with BagReader(bag) as reader:
        assert [f.index for f in reader.frames("/cam/image_raw", every=2)] == [0, 2]


def test_static_chain_recovers_the_mounting(bag):
    with BagReader(bag) as reader:
        tree = reader.static_transforms()
    mount = tree.lookup("base_link", "cam_optical")
    assert np.allclose(mount, known_camera().base_from_camera, atol=1e-12)
    assert tree.root("cam_optical") == "base_link"


def test_odometry_poses_at_the_frame_stamps(bag):
    with BagReader(bag) as reader:
        odom = reader.odometry("/odom")
    assert (odom.odom_frame, odom.base_frame) == ("odom", "base_link")
    for i, pose in enumerate(poses(N)):
        t = stamp(i)[0] * 1_000_000_000 + stamp(i)[1]
        assert odom.track.at(t) == pytest.approx(pose, abs=1e-12)


def test_dynamic_tf_edges(tmp_path, frames):
    path = _write(tmp_path, "mcap", frames, motion="tf")
    with BagReader(path) as reader:
        edges = {(e.parent, e.child): e for e in reader.dynamic_transforms()}
    assert set(edges) == {("map", "odom"), ("odom", "base_link")}
    t = stamp(1)[0] * 1_000_000_000 + stamp(1)[1]
    assert edges["odom", "base_link"].track.at(t) == pytest.approx(poses(N)[1], abs=1e-12)


def test_missing_and_unreadable_bags(tmp_path):
    with pytest.raises(FileNotFoundError, match="bag not found"):
        BagReader(tmp_path / "nope.bag")
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"not a bag at all")
    with pytest.raises(ValueError, match="cannot read the bag .*junk.bag"), BagReader(junk):
        pass
    folder = tmp_path / "folder"
    folder.mkdir()
    with pytest.raises(FileNotFoundError, match="metadata"), BagReader(folder):
        pass


def test_reader_must_be_open(tmp_path, frames):
    reader = BagReader(_write(tmp_path, "mcap", frames))
    with pytest.raises(RuntimeError, match="context manager"):
        reader.topics  # noqa: B018


def test_a_damaged_frame_is_skipped_counted_and_reported(tmp_path, frames, monkeypatch, caplog):
    from sevnav.errors import InputError
    from sevnav.rosbag import reading

    bag = _write(tmp_path, "mcap", frames)
    real = reading.decode_image
    calls = iter(range(100))

    def damaged_second(msg):
        if next(calls) == 1:
            raise InputError("cannot decode the image (damaged)")
        return real(msg)

    monkeypatch.setattr(reading, "decode_image", damaged_second)
    with BagReader(bag) as reader:
        got = [f.index for f in reader.frames("/cam/image_raw")]
    assert got == [0, 2]
    (note,) = [r.getMessage() for r in caplog.records if "skipped" in r.getMessage()]
    assert note == (
        "1 of 3 frames skipped as unreadable (first: /cam/image_raw message 1: cannot decode the "
        "image (damaged))"
    )

    def unsupported(msg):
        raise InputError("image encoding '32FC1' is not supported")

    monkeypatch.setattr(reading, "decode_image", unsupported)
    with BagReader(bag) as reader, pytest.raises(ValueError, match="/cam/image_raw message 0"):
        list(reader.frames("/cam/image_raw"))  # nothing decodes: the first reason is the error


# -- damaged bags: one InputError naming the bag ------------------------------------------------


def _read_all(path):
    with BagReader(path) as reader:
        for topic in reader.topics:
            list(reader.messages(topic))


@pytest.mark.parametrize("keep", [0.5, 0.97])
def test_a_truncated_mcap_is_an_input_error_naming_it(tmp_path, frames, keep):
    data = (_write(tmp_path, "bare_mcap", frames)).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(ValueError, match=r"cannot read the bag .*cut\.mcap \(damaged"):
        _read_all(cut)


def test_an_altered_chunk_is_an_input_error_naming_the_bag(tmp_path, frames):
    path = _write(tmp_path, "bare_mcap", frames)
    data = bytearray(path.read_bytes())
    pos = 8  # mcap: magic, then records of opcode (1 byte) + length (uint64 LE) + content
    while data[pos] != 0x06:  # the first chunk of messages
        pos += 9 + int.from_bytes(data[pos + 1 : pos + 9], "little")
    data[pos + 9 + 24] ^= 0x10  # one bit of its CRC (after start, end and size: 3 × uint64)
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"cannot read the bag .*flipped\.mcap"):
        _read_all(bad)


@pytest.mark.parametrize(
    "definition",
    [b"pkg/Rec child\n", b"pkg/Rec[] children\n" + b"=" * 80 + b"\nMSG: pkg/Rec\npkg/Rec[] c\n"],
)
def test_a_message_definition_that_contains_itself_is_an_input_error(tmp_path, definition):
    from mcap.writer import Writer

    path = tmp_path / "recursive.mcap"
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema("pkg/msg/Rec", "ros2msg", definition)
        channel = writer.register_channel("/cam/image_raw", "cdr", schema)
        writer.add_message(channel, 1, b"\x00\x01\x00\x00" + bytes(8), 1)
        writer.finish()
    with pytest.raises(ValueError, match=r"recursive\.mcap .*contains itself"):
        _read_all(path)
