import numpy as np
import pytest

from sevnav.perception.datasets import Frame
from sevnav.perception.training.frame_cache import cache_frames, cache_size_for


def _frames(shift=0):
    out = []
    for i in range(3):
        image = np.zeros((40, 80, 3), np.uint8)
        image[:, : 20 + 10 * i] = (200, 100 + shift, 50)  # a left block, wider per frame
        levels = np.full((40, 80), 3, np.uint8)
        levels[:10] = 1  # the top rows impossible: an asymmetric label
        out.append(Frame(image, levels, f"f{i}"))
    return out


def test_cache_size_never_upsamples_the_smallest_crop():
    assert cache_size_for((120, 240)) == (150, 300)
    assert cache_size_for((100, 100), min_crop=0.9) == (112, 112)


def test_cached_frames_are_the_frames_resized(tmp_path):
    frames = _frames()
    cached = cache_frames(frames, tmp_path, size=(20, 40), progress=False)
    assert len(cached) == 3 and cached.names == ("f0", "f1", "f2") and cached.size == (20, 40)
    got = cached[2]
    assert got.name == "f2" and got.image.shape == (20, 40, 3) and got.classes is None
    assert (got.levels[:5] == 1).all() and (got.levels[5:] == 3).all()  # nearest, not blended
    assert (got.image[:, :20, 0] == 200).all() and (got.image[:, 21:, 0] == 0).all()
    assert [f.name for f in cached[1:]] == ["f1", "f2"]


def test_a_cache_is_reused_and_rebuilt_when_the_content_changes(tmp_path):
    cache_frames(_frames(), tmp_path, size=(20, 40), progress=False)
    cache_frames(_frames(), tmp_path, size=(20, 40), progress=False)
    assert len(list(tmp_path.iterdir())) == 1  # the same fingerprint: reused
    changed = _frames()
    changed[0].levels[:] = 2
    cache_frames(changed, tmp_path, size=(20, 40), progress=False)
    cache_frames(_frames(), tmp_path, size=(10, 20), progress=False)
    assert len(list(tmp_path.iterdir())) == 3  # new labels, new size: new caches
    assert not list(tmp_path.rglob("*.tmp"))


def test_empty_or_bad_size_is_refused(tmp_path):
    with pytest.raises(ValueError, match="empty"):
        cache_frames([], tmp_path, size=(10, 10))
    with pytest.raises(ValueError, match="positive"):
        cache_frames(_frames(), tmp_path, size=(0, 10))
