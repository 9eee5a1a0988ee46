from __future__ import annotations

from pathlib import PurePath

import pytest

from sevnav.perception.datasets.pairing import (
    available_splits,
    label_name,
    pair_labels,
    require_dir,
    require_split,
    strip_end,
)

from .fixtures import pattern, write_ids, write_photo


def test_label_name_joins_parts_and_drops_suffix():
    assert label_name(PurePath("472/frame34862_label.png")) == "472_frame34862_label"
    assert label_name(PurePath("a.b/c.d.png")) == "a.b_c.d"


def test_strip_end():
    assert strip_end("x_label", "_label") == "x"
    assert strip_end("x_image", "_label") == "x_image"
    assert strip_end("x", "") == "x"


def test_require_split_lists_available(tmp_path):
    (tmp_path / "train").mkdir()
    (tmp_path / "valid").mkdir()
    assert require_split(tmp_path, "train", "ds") == tmp_path / "train"
    with pytest.raises(FileNotFoundError, match=r"'val'.*available: \['train', 'valid'\]"):
        require_split(tmp_path, "val", "ds")
    assert available_splits(tmp_path / "none") == []
    with pytest.raises(FileNotFoundError, match="ds: expected label folder"):
        require_dir(tmp_path / "gt", "ds", "label folder")


def test_pair_labels_sorted_by_relative_path_and_named(tmp_path):
    for rel in ["b/2.png", "a/10.png", "a/9.png"]:
        write_ids(tmp_path / "lab" / rel, pattern([0]))
        write_photo(tmp_path / "img" / rel.replace(".png", ".jpg"))
    samples = pair_labels(
        "ds", tmp_path / "lab", "*/*.png", lambda p: [tmp_path / "img" / p.parent.name / p.stem]
    )
    assert [s.name for s in samples] == ["a_10", "a_9", "b_2"]
    assert samples[0].image == tmp_path / "img" / "a" / "10.jpg"


def test_pair_labels_tries_bases_in_order(tmp_path):
    write_ids(tmp_path / "l" / "x_mask.png", pattern([0]))
    write_photo(tmp_path / "i" / "x_Clipped.jpg")
    samples = pair_labels(
        "ds",
        tmp_path / "l",
        "*.png",
        lambda p: [tmp_path / "i" / p.stem, tmp_path / "i" / "x_Clipped"],
    )
    assert samples[0].image.name == "x_Clipped.jpg"


def test_pair_labels_errors(tmp_path):
    (tmp_path / "l").mkdir()
    with pytest.raises(ValueError, match=r"no label files match .*\*\.png"):
        pair_labels("ds", tmp_path / "l", "*.png", lambda p: [p])
    write_ids(tmp_path / "l" / "a.png", pattern([0]))
    with pytest.raises(FileNotFoundError, match=r"ds: no image for label .*a\.png.*img.*a\{\.png"):
        pair_labels("ds", tmp_path / "l", "*.png", lambda p: [tmp_path / "img" / p.stem])


def test_a_label_that_is_a_folder_or_a_dangling_link_is_named_never_skipped(tmp_path):
    for stem in ("a", "c"):
        write_ids(tmp_path / "lab" / f"{stem}.png", pattern([0]))
        write_photo(tmp_path / "img" / f"{stem}.jpg")
    write_photo(tmp_path / "img" / "b.jpg")
    (tmp_path / "lab" / "b.png").mkdir()

    def pair():
        return pair_labels("ds", tmp_path / "lab", "*.png", lambda p: [tmp_path / "img" / p.stem])

    with pytest.raises(IsADirectoryError, match="ds: a label must be an image file") as info:
        pair()
    assert info.value.filename == str(tmp_path / "lab" / "b.png")
    (tmp_path / "lab" / "b.png").rmdir()
    (tmp_path / "lab" / "b.png").symlink_to(tmp_path / "gone.png")
    with pytest.raises(FileNotFoundError, match="link to nothing") as info:
        pair()
    assert info.value.filename == str(tmp_path / "lab" / "b.png")
    (tmp_path / "lab" / "b.png").unlink()
    assert [s.name for s in pair()] == ["a", "c"]
