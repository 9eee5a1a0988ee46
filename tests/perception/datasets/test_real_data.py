"""Checks on the real datasets; skipped where the data folder is absent.

The location is ``$SEVNAV_DATA``, default ``../shared/data`` from the repository root.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from sevnav.perception.datasets import open_dataset

REPO = Path(__file__).resolve().parents[3]
DATA = Path(os.environ.get("SEVNAV_DATA", REPO.parent / "shared" / "data"))

CASES = [
    # name, folder, split, frames, name pattern
    ("camvid", "camvid", "train", 367, r"\d{4}TP_\d{6}|0006R0_f\d{5}|0016E5_\d{5}|Seq05VD_f\d{5}"),
    ("camvid", "camvid", "val", 101, r"\d{4}TP_\d{6}|0006R0_f\d{5}|0016E5_\d{5}|Seq05VD_f\d{5}"),
    ("idd-lite", "idd20k_lite", "train", 1403, r"\d+_\w+"),
    ("ycor", "yamaha_v0", "train", 931, r"iid\d{6}"),
]


def _open(name, folder, split):
    root = DATA / folder
    if not root.is_dir():
        pytest.skip(f"real data not found at {root} (set SEVNAV_DATA)")
    return open_dataset(name, root, split)


@pytest.mark.parametrize(("name", "folder", "split", "frames", "pattern"), CASES)
def test_frame_counts_names_and_first_frames(name, folder, split, frames, pattern):
    ds = _open(name, folder, split)
    assert len(ds) == frames
    assert all(re.fullmatch(pattern, n) for n in ds.names), ds.names[:5]
    for i in range(3):  # every label value of the first frames is known (no ValueError)
        f = ds[i]
        assert f.image.shape == (*f.levels.shape, 3)
        assert set(np.unique(f.levels)) <= {0, 1, 2, 3}
        assert f.classes is not None
        assert set(np.unique(f.classes)) <= {*range(ds.num_classes), 255}
        np.testing.assert_array_equal(f.levels == 0, f.classes == 255)


@pytest.mark.parametrize(
    ("name", "folder", "split", "pref_or_poss_min", "imp_min"),
    [
        ("camvid", "camvid", "train", 0.20, 0.3),
        ("idd-lite", "idd20k_lite", "train", 0.20, 0.3),
        ("ycor", "yamaha_v0", "train", 0.20, 0.3),
    ],
)
def test_level_shares_are_plausible(name, folder, split, pref_or_poss_min, imp_min):
    ds = _open(name, folder, split)
    counts = np.zeros(4, np.int64)
    for i in range(0, len(ds), max(1, len(ds) // 20)):
        levels, _ = ds.read_labels(i)
        counts += np.bincount(levels.ravel(), minlength=4)
    share = counts / counts.sum()
    assert share[2] + share[3] > pref_or_poss_min  # camvid: road + pavement
    assert share[1] > imp_min
    assert share[0] < 0.1
