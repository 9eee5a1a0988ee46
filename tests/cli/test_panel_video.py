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


class _Source:
    def __init__(self, path, video):
        self.path, self.video = path, video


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
