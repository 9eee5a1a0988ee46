"""The panel video of plan-from-image: browser codecs read back by OpenCV, whole or refused."""

import cv2
import numpy as np
import pytest

from sevnav.cli.panel_video import PANEL_FPS_OF_IMAGES, PanelVideo, panel_fps


def _drawn_panel(h=90, w=160, shift=0):
    """A panel with what a real one has: flat colours, a gradient, sharp edges and a mark."""
    panel = np.zeros((h, w, 3), np.uint8)
    panel[:, :, 0] = np.linspace(0, 255, w, dtype=np.uint8)[None]
    panel[:, :, 1] = np.linspace(255, 0, h, dtype=np.uint8)[:, None]
    panel[h // 3 : h // 2, 10 + shift : 40 + shift] = (40, 180, 60)
    cv2.circle(panel, (w - 30, h // 2), 8, (255, 0, 255), -1)
    return panel


@pytest.mark.parametrize(("suffix", "fourcc"), [(".mp4", "h264"), (".webm", "VP90")])
def test_a_browser_codec_that_an_independent_decoder_reads_back(tmp_path, suffix, fourcc):
    """Encoded by PyAV, decoded by OpenCV's own FFmpeg: codec, yuv420p, count, size, pixels."""
    target = tmp_path / f"panels{suffix}"
    video = PanelVideo(target, fps=4.0)
    panels = [_drawn_panel(shift=25 * i) for i in range(5)]
    for panel in panels:
        video.write(panel)
    assert not target.exists()  # written under a temporary name until closed
    assert video.close() == target
    capture = cv2.VideoCapture(str(target), cv2.CAP_FFMPEG)
    tag = int(capture.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little").decode()
    pix = int(capture.get(cv2.CAP_PROP_CODEC_PIXEL_FORMAT)).to_bytes(4, "little").decode()
    assert (tag.lower(), pix) == (fourcc.lower(), "I420")  # I420 = yuv420p
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(4.0)
    decoded = []
    while True:
        ok, bgr = capture.read()
        if not ok:
            break
        decoded.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    capture.release()
    assert len(decoded) == 5 and decoded[0].shape == (90, 160, 3)
    for panel, frame in zip(panels, decoded, strict=True):
        error = np.abs(frame.astype(int) - panel.astype(int))
        assert error.mean() < 4 and np.percentile(error, 99) < 40  # lossy, chroma halved
    band = slice(30, 45)  # the rows of the moving box: each frame is its own panel, in order

    def gap(a, b):
        return np.abs(a[band].astype(int) - b[band]).mean()

    own = max(gap(d, p) for d, p in zip(decoded, panels, strict=True))
    assert min(gap(decoded[i], panels[i + 1]) for i in range(4)) > 2 * own
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]


def test_the_mp4_has_its_index_first_for_streaming_and_says_its_colours(tmp_path):
    import av

    video = PanelVideo(tmp_path / "panels.mp4", fps=5.0)
    video.write(_drawn_panel())
    data = video.close().read_bytes()
    assert data[4:8] == b"ftyp" and data.index(b"moov") < data.index(b"mdat")  # faststart
    with av.open(str(tmp_path / "panels.mp4")) as container:
        ctx = container.streams.video[0].codec_context
        # BT.601 matrix, limited range (how FFmpeg converted the RGB), BT.709 primaries, sRGB
        tags = (ctx.colorspace, ctx.color_range, ctx.color_primaries, ctx.color_trc)
    assert tags == (6, 1, 1, 13)


@pytest.mark.parametrize("suffix", [".mp4", ".webm"])
def test_the_legend_colours_come_back_within_a_few_levels(tmp_path, suffix):
    from sevnav.cli.viz import LEVEL_COLOURS

    colours = [*LEVEL_COLOURS.values(), (30, 110, 255), (20, 20, 20), (128, 128, 128)]
    panel = np.zeros((64, 32 * len(colours), 3), np.uint8)
    for k, rgb in enumerate(colours):
        panel[:, 32 * k : 32 * (k + 1)] = rgb
    video = PanelVideo(tmp_path / f"flat{suffix}", fps=5.0)
    for _ in range(3):
        video.write(panel)
    capture = cv2.VideoCapture(str(video.close()), cv2.CAP_FFMPEG)
    ok, bgr = capture.read()
    capture.release()
    assert ok
    back = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)[32, 16::32].astype(int)  # each patch's centre
    assert np.abs(back - np.array(colours)).max() <= 4  # the player's matrix is the encoder's


def test_panel_video_resizes_to_the_first_even_size(tmp_path):
    target = tmp_path / "panels.mp4"
    video = PanelVideo(target, fps=4.0)
    video.write(_drawn_panel(51, 81))  # odd: trimmed to 50 × 80
    video.write(np.zeros((30, 40, 3), np.uint8))  # another size: resized
    assert video.close() == target
    capture = cv2.VideoCapture(str(target))
    assert capture.get(cv2.CAP_PROP_FRAME_COUNT) == 2
    assert (capture.get(cv2.CAP_PROP_FRAME_WIDTH), capture.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (
        80,
        50,
    )
    capture.release()


def test_panel_video_discard_and_bad_arguments(tmp_path):
    video = PanelVideo(tmp_path / "p.webm", fps=10.0)
    video.write(np.zeros((20, 20, 3), np.uint8))
    video.discard()
    assert list(tmp_path.iterdir()) == []
    assert PanelVideo(tmp_path / "q.mp4", 1.0).close() is None  # nothing written: no file
    for name in ("p.gif", "p.avi"):  # MPEG-4 Part 2 and MJPG: no browser plays them
        with pytest.raises(ValueError, match="must end in .mp4 or .webm"):
            PanelVideo(tmp_path / name, 10.0)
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
    for i in range(n):
        video.write(_drawn_panel(shift=4 * i))


@pytest.mark.parametrize("suffix", [".mp4", ".webm"])
def test_a_video_cut_short_is_an_error_naming_it_and_is_not_kept(tmp_path, suffix):
    from sevnav.cli import panel_video

    whole = PanelVideo(tmp_path / f"whole{suffix}", 5.0)
    _panels(whole)
    data = whole.close().read_bytes()
    assert panel_video._top_level_whole(tmp_path / f"whole{suffix}")
    for keep in (len(data) // 3, len(data) - 7):
        cut = tmp_path / f"cut{suffix}"
        cut.write_bytes(data[:keep])
        assert not panel_video._top_level_whole(cut)
    video = PanelVideo(tmp_path / f"full{suffix}", 5.0)
    _panels(video)
    tmp = video._tmp

    def full_disk_finish(real=video._finish):
        real()
        with tmp.open("r+b") as f:  # what a full disk leaves: the end never written
            f.truncate(tmp.stat().st_size // 2)

    video._finish = full_disk_finish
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


def test_a_video_name_that_is_not_utf8_is_refused(tmp_path):
    import os

    with pytest.raises(ValueError, match=r"^--video-out .*v\\xff\.mp4: sevnav writes videos only"):
        PanelVideo(tmp_path / os.fsdecode(b"v\xff.mp4"), 5.0)  # it could not be printed
