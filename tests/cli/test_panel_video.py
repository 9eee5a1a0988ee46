"""The panel video of plan-from-image: temporary name, even size, frame rate."""

import cv2
import numpy as np
import pytest

from sevnav.cli.panel_video import PANEL_FPS_OF_IMAGES, PanelVideo, panel_fps


def test_panel_video_resizes_to_the_first_even_size(tmp_path):
    target = tmp_path / "panels.mp4"
    video = PanelVideo(target, fps=4.0)
    rng = np.random.default_rng(0)
    video.write(rng.integers(0, 255, (51, 81, 3), dtype=np.uint8))  # odd: trimmed to 50 × 80
    video.write(np.zeros((30, 40, 3), np.uint8))  # another size: resized
    assert not target.exists()  # written under a temporary name until closed
    assert video.close() == target
    capture = cv2.VideoCapture(str(target))
    assert capture.get(cv2.CAP_PROP_FRAME_COUNT) == 2
    assert (capture.get(cv2.CAP_PROP_FRAME_WIDTH), capture.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (
        80,
        50,
    )
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(4.0)
    capture.release()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["panels.mp4"]


def test_panel_video_discard_and_bad_arguments(tmp_path):
    video = PanelVideo(tmp_path / "p.avi", fps=10.0)
    video.write(np.zeros((20, 20, 3), np.uint8))
    video.discard()
    assert list(tmp_path.iterdir()) == []
    assert PanelVideo(tmp_path / "q.mp4", 1.0).close() is None  # nothing written: no file
    with pytest.raises(ValueError, match="must end in .mp4 or .avi"):
        PanelVideo(tmp_path / "p.gif", 10.0)
    with pytest.raises(ValueError, match="frame rate"):
        PanelVideo(tmp_path / "p.mp4", 0.0)


def _Source(path, video):  # noqa: N802 - reads as the source it builds
    from sevnav.cli.frame_sources import FrameSource

    return FrameSource(path, video)


def test_panel_fps_follows_the_first_video_over_every(tmp_path):
    clip = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(clip), cv2.VideoWriter.fourcc(*"MJPG"), 12.0, (32, 24))
    for _ in range(3):
        writer.write(np.zeros((24, 32, 3), np.uint8))
    writer.release()
    assert panel_fps([_Source(clip, True)], 3) == pytest.approx(4.0)
    assert panel_fps([_Source(tmp_path / "a.png", False), _Source(clip, True)], 3) == (
        PANEL_FPS_OF_IMAGES
    )


def _panels(video, n=6):
    rng = np.random.default_rng(1)
    for _ in range(n):
        video.write(rng.integers(0, 255, (90, 160, 3), dtype=np.uint8))


@pytest.mark.parametrize("suffix", [".mp4", ".avi"])
def test_a_video_cut_short_is_an_error_naming_it_and_is_not_kept(tmp_path, suffix):
    from sevnav.cli import panel_video

    whole = PanelVideo(tmp_path / f"whole{suffix}", 5.0)
    _panels(whole)
    data = whole.close().read_bytes()
    assert panel_video._video_is_whole(tmp_path / f"whole{suffix}")
    for keep in (len(data) // 3, len(data) - 7):
        cut = tmp_path / f"cut{suffix}"
        cut.write_bytes(data[:keep])
        assert not panel_video._video_is_whole(cut)
    video = PanelVideo(tmp_path / f"full{suffix}", 5.0)
    _panels(video)
    tmp = video._tmp

    def full_disk_release(real=video._writer.release):
        real()
        with tmp.open("r+b") as f:  # what a full disk leaves: the end never written
            f.truncate(tmp.stat().st_size // 2)

    video._writer = type("W", (), {"release": staticmethod(full_disk_release)})()
    with pytest.raises(OSError, match="could not be written whole") as info:
        video.close()
    assert info.value.filename == str(tmp_path / f"full{suffix}")
    assert not (tmp_path / f"full{suffix}").exists() and not tmp.exists()


def test_a_full_disk_under_the_video_exits_with_an_error_in_a_subprocess(tmp_path):
    import subprocess
    import sys
    import textwrap
    from pathlib import Path

    code = textwrap.dedent(
        f"""
        import resource, signal
        from pathlib import Path
        import numpy as np
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit: EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (30_000, resource.RLIM_INFINITY))
        from sevnav.cli.panel_video import PanelVideo
        video = PanelVideo(Path({str(tmp_path / "v.mp4")!r}), 5.0)
        rng = np.random.default_rng(1)
        for _ in range(20):
            video.write(rng.integers(0, 255, (90, 160, 3), dtype=np.uint8))
        try:
            print("closed", video.close().stat().st_size)
        except OSError as exc:
            print("error", exc.filename)
        """
    )
    repo = Path(__file__).resolve().parents[2]
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=repo, capture_output=True, text=True, check=False
    )
    assert proc.stdout.strip() == f"error {tmp_path / 'v.mp4'}", proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_temporary_video_of_a_killed_run_is_removed_by_the_next(tmp_path):
    import subprocess
    import sys

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    left = tmp_path / f".panels.{dead.pid}.partial.mp4"
    left.write_bytes(b"cut short by kill -9")
    video = PanelVideo(tmp_path / "panels.mp4", 5.0)
    _panels(video, 2)
    assert not left.exists()
    assert video.close() == tmp_path / "panels.mp4"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["panels.mp4"]


def test_a_video_name_that_is_not_utf8_is_refused_before_opencv_sees_it(tmp_path):
    import os

    with pytest.raises(ValueError, match=r"^--video-out .*v\\xff\.mp4: OpenCV reads and writes"):
        PanelVideo(tmp_path / os.fsdecode(b"v\xff.mp4"), 5.0)  # OpenCV would crash on it
