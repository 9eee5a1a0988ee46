"""Videos under the one decode rule: names OpenCV cannot take, sizes, damage, quiet FFmpeg."""

import os

import cv2
import numpy as np
import pytest

from sevnav.cli import video_files
from sevnav.cli.video_files import opencv_path, read_video, video_fps, video_frame_count
from sevnav.perception.image_files import MAX_FRAME_SIDE


def _video(path, n, size=(48, 64), fourcc="mp4v"):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 10.0, size[::-1])
    assert writer.isOpened()
    for i in range(n):
        writer.write(np.full((*size, 3), 20 * i, np.uint8))
    writer.release()
    return path


def test_frames_every_n_with_their_numbers_fps_and_count(tmp_path):
    clip = _video(tmp_path / "clip.mp4", 7)
    frames = list(read_video(clip, every=3))
    assert [i for i, _ in frames] == [0, 3, 6]
    assert [f.shape for _, f in frames] == [(48, 64, 3)] * 3
    assert [float(f.mean()) for _, f in frames] == pytest.approx([0, 60, 120], abs=6)
    assert video_fps(clip) == pytest.approx(10.0) and video_frame_count(clip) == 7


def test_timed_frames_carry_the_containers_time(tmp_path):
    clip = _video(tmp_path / "clip.mp4", 7)  # 10 fps
    timed = list(video_files.read_video_timed(clip, every=3))
    assert [i for i, _, _ in timed] == [0, 3, 6]
    assert [t for _, t, _ in timed] == pytest.approx([0.0, 0.3, 0.6], abs=1e-6)
    for (_, _, frame), (_, plain) in zip(timed, read_video(clip, every=3), strict=True):
        np.testing.assert_array_equal(frame, plain)


def test_a_name_that_is_not_utf8_is_refused_before_opencv_sees_it(tmp_path):
    odd = tmp_path / os.fsdecode(b"clip\xff.mp4")
    assert opencv_path(tmp_path / "clip.mp4") == str(tmp_path / "clip.mp4")
    with pytest.raises(ValueError, match=r"^--video-out .*/clip\\xff\.mp4: OpenCV reads and"):
        opencv_path(odd, "--video-out")
    with pytest.raises(ValueError, match=r"the video .*clip\\xff\.mp4"):
        list(read_video(odd))  # refused by name: OpenCV would crash (signal 11) on it


def test_non_utf8_video_names_exit_2_in_the_command(tmp_path, run_plan_from_image):
    odd = tmp_path / os.fsdecode(b"clip\xff.mp4")
    os.rename(_video(tmp_path / "clip.mp4", 2), odd)
    run = run_plan_from_image(odd, "--out", tmp_path / "out")
    assert run.returncode == 2
    assert run.stderr.decode().splitlines() == [
        r"plan-from-image: error: the video " + str(tmp_path) + r"/clip\xff.mp4: OpenCV reads "
        "and writes videos only under UTF-8 file names; rename it"
    ]
    shot = tmp_path / "shot.png"
    cv2.imwrite(str(shot), np.zeros((24, 40, 3), np.uint8))
    run = run_plan_from_image(shot, "--video-out", tmp_path / os.fsdecode(b"v\xfe.mp4"))
    assert run.returncode == 2 and b"--video-out" in run.stderr
    assert len(run.stderr.splitlines()) == 1


@pytest.mark.parametrize("keep", ["head", "tail"])
def test_a_cut_video_is_an_input_error_naming_it_with_nothing_of_ffmpeg_on_stderr(
    tmp_path, capfd, keep
):
    data = _video(tmp_path / "full.mp4", 12).read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) // 2] if keep == "head" else data[len(data) // 2 :])
    capfd.readouterr()
    with pytest.raises(ValueError, match=r"cut\.mp4"):
        list(read_video(cut))
    with pytest.raises(ValueError, match=r"cut\.mp4"):
        video_fps(cut) if keep == "head" else list(read_video(cut, every=2))
    assert capfd.readouterr().err == ""  # "moov atom not found", "header damaged": caught


def test_frames_are_fitted_to_the_frame_side(tmp_path):
    clip = _video(tmp_path / "wide.avi", 2, size=(64, 2100), fourcc="MJPG")
    assert [f.shape for _, f in read_video(clip)] == [(62, MAX_FRAME_SIDE, 3)] * 2


def test_a_video_beyond_the_pixel_limit_is_refused_from_its_container(tmp_path, monkeypatch):
    monkeypatch.setattr(video_files, "MAX_DECODED_PIXELS", 3000)  # 48 × 64 = 3072 px
    with pytest.raises(ValueError, match=r"clip\.mp4 is a video of 64x48 px \(0 MP\) frames"):
        next(read_video(_video(tmp_path / "clip.mp4", 2)))
