"""Inputs of plan-from-image: image files, folders (sorted, own outputs skipped), videos."""

import cv2
import numpy as np
import pytest

from sevnav.cli.frame_sources import check_output_names, expand_inputs, read_image


def _image(path, value, size=(24, 40)):
    img = np.zeros((*size, 3), np.uint8)
    img[..., 0] = value  # red channel: RGB order is checked
    cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return path


def _video(path, n, size=(48, 64), fourcc="mp4v"):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 10.0, size[::-1])
    assert writer.isOpened()
    for i in range(n):
        writer.write(np.full((*size, 3), 20 * i, np.uint8))
    writer.release()
    return path


def test_image_file_is_one_rgb_frame(tmp_path):
    path = _image(tmp_path / "shot.png", 200)
    (source,) = expand_inputs([path])
    (frame,) = list(source.frames())
    assert (frame.name, frame.index, frame.video, frame.source) == ("shot", 0, False, path)
    assert frame.image.shape == (24, 40, 3) and frame.image[0, 0].tolist() == [200, 0, 0]
    assert source.expected_count() == 1


def test_folder_is_sorted_skips_own_outputs_and_keeps_every_nth(tmp_path):
    for name, value in [("b", 2), ("a", 1), ("c", 3), ("d", 4), ("a_plan", 9), ("e_costmap", 9)]:
        _image(tmp_path / f"{name}.png", value)
    (tmp_path / "notes.txt").write_text("not an image")
    (tmp_path / "sub").mkdir()
    names = [s.path.stem for s in expand_inputs([tmp_path])]
    assert names == ["a", "b", "c", "d"]
    kept = expand_inputs([tmp_path], every=3)
    assert [(s.path.stem, s.index) for s in kept] == [("a", 0), ("d", 3)]


def test_video_frames_every_n_named_by_index(tmp_path):
    source = expand_inputs([_video(tmp_path / "clip.mp4", 7)], every=3)[0]
    assert source.video and source.expected_count() == 3
    frames = list(source.frames())
    assert [(f.name, f.index) for f in frames] == [
        ("clip_000000", 0),
        ("clip_000003", 3),
        ("clip_000006", 6),
    ]
    assert all(f.video and f.image.shape == (48, 64, 3) for f in frames)
    means = [float(f.image.mean()) for f in frames]
    assert means == pytest.approx([0, 60, 120], abs=6)  # the frames asked for, in order


def test_avi_and_order_of_mixed_inputs(tmp_path):
    clip = _video(tmp_path / "drive.avi", 2, fourcc="MJPG")
    shot = _image(tmp_path / "shot.jpg", 50)
    sources = expand_inputs([shot, clip])
    frames = [f for s in sources for f in s.frames()]
    assert [f.name for f in frames] == ["shot", "drive_000000", "drive_000001"]


def test_bad_inputs(tmp_path):
    with pytest.raises(FileNotFoundError, match="frame not found"):
        expand_inputs([tmp_path / "missing.png"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="holds no image files"):
        expand_inputs([tmp_path / "empty"])
    with pytest.raises(ValueError, match="--every must be >= 1"):
        expand_inputs([tmp_path], every=0)
    broken = tmp_path / "broken.mp4"
    broken.write_bytes(b"\x00not a video" * 10)
    with pytest.raises(ValueError, match="broken.mp4"):
        list(expand_inputs([broken])[0].frames())
    corrupt = tmp_path / "corrupt.png"
    corrupt.write_bytes(b"\x89PNG nope")
    with pytest.raises(ValueError, match="cannot decode"):
        read_image(corrupt)


def test_output_names_must_not_collide(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    one, two = _image(tmp_path / "a" / "x.png", 1), _image(tmp_path / "b" / "x.png", 2)
    sources = expand_inputs([one, two])
    check_output_names(sources, None)  # beside each input: different folders
    with pytest.raises(ValueError, match="would write the same output files"):
        check_output_names(sources, tmp_path / "out")
    clip = _video(tmp_path / "a" / "x.mp4", 1)
    check_output_names(expand_inputs([one, clip]), tmp_path)  # x_plan vs x_000000_plan


def test_a_jpeg_bomb_exits_2_in_a_bounded_address_space(tmp_path, run_plan_from_image):
    # A 50 KB progressive JPEG declaring 32000² px took 3.9 GB before it was refused from its
    # header. Refusing it maps 3.7 GB of address space (torch's CUDA build; one CPU), within
    # 6 GiB; decoding it would not fit.
    import io
    import struct

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.zeros((64, 64, 3), np.uint8)).save(buf, "JPEG", progressive=True)
    data = bytearray(buf.getvalue())
    struct.pack_into(">HH", data, data.index(b"\xff\xc2") + 5, 32000, 32000)
    (tmp_path / "bomb.jpg").write_bytes(bytes(data))
    run = run_plan_from_image(tmp_path / "bomb.jpg", "--out", tmp_path, limit_bytes=6 << 30)
    assert run.returncode == 2, run.stderr
    (line,) = run.stderr.decode().splitlines()
    assert "bomb.jpg is 32000x32000 px (1024 MP)" in line


def test_in_a_sequence_a_damaged_frame_is_skipped_and_counted(tmp_path):
    from sevnav.cli.frame_sources import FrameReader

    for name, value in [("a", 1), ("c", 3)]:
        _image(tmp_path / f"{name}.png", value)
    (tmp_path / "b.png").write_bytes(_image(tmp_path / "x.png", 2).read_bytes()[:60])
    (tmp_path / "x.png").unlink()
    reader = FrameReader(expand_inputs([tmp_path]))
    assert [f.name for f in reader] == ["a", "c"]
    assert [p.name for p, _ in reader.skipped] == ["b.png"]
    assert reader.report().startswith("1 of 3 inputs skipped as unreadable (first: cannot decode")
    alone = FrameReader(expand_inputs([tmp_path / "b.png"]))  # one input: its error is the result
    with pytest.raises(ValueError, match=r"b\.png"):
        list(alone)
    assert FrameReader(expand_inputs([tmp_path / "a.png"])).report() is None


def test_fps_of_a_video_and_none_for_an_image(tmp_path, capfd):
    (clip,) = expand_inputs([_video(tmp_path / "clip.mp4", 2)])
    (shot,) = expand_inputs([_image(tmp_path / "shot.png", 1)])
    assert clip.fps() == pytest.approx(10.0) and shot.fps() is None
    cut = tmp_path / "cut.mp4"
    cut.write_bytes((tmp_path / "clip.mp4").read_bytes()[:300])
    capfd.readouterr()
    with pytest.raises(ValueError, match=r"cannot open .*cut\.mp4 as a video"):
        expand_inputs([cut])[0].fps()
    assert capfd.readouterr().err == ""


def test_non_utf8_image_names_are_planned_under_utf8_frame_names(tmp_path, run_plan_from_image):
    import os

    (tmp_path / "in").mkdir()
    _image(tmp_path / "in" / "b.png", 50)
    os.rename(_image(tmp_path / "in" / "x.png", 60), tmp_path / "in" / os.fsdecode(b"a\xff.png"))
    (one, two) = expand_inputs([tmp_path / "in"])
    assert [f.name for s in (one, two) for f in s.frames()] == ["a%FF", "b"]
    run = run_plan_from_image(tmp_path / "in", "--planner", "grid", "--out", tmp_path / "out")
    assert run.returncode in (0, 1), run.stderr  # a crash would be negative
    assert (tmp_path / "out" / "a%FF_plan.png").is_file()
    assert b"/a\xff.png," in (tmp_path / "out" / "summary.csv").read_bytes()  # its own bytes
