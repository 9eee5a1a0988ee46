from __future__ import annotations

import subprocess
import sys

import pytest

from sevnav.perception.datasets import DATASETS, open_dataset

from .fixtures import pattern, write_ids, write_photo

# The names DESIGN.md promises.
DESIGN_NAMES = {
    "camvid",
    "idd-lite",
    "ycor",
    "rugd",
    "cityscapes",
    "kitti",
    "acdc",
    "bdd",
    "mapillary",
    "idd",
    "tas500",
    "freiburg",
    "wilddash",
    "rellis",
    "folder",
}


def test_every_design_name_is_readable():
    assert set(DATASETS) == DESIGN_NAMES
    assert all(spec.name == name for name, spec in DATASETS.items())


def test_unknown_name_lists_valid_names(tmp_path):
    with pytest.raises(
        ValueError, match=r"unknown dataset 'camvid2'; valid names: camvid, idd-lite"
    ):
        open_dataset("camvid2", tmp_path, "train")


def test_missing_root(tmp_path):
    with pytest.raises(
        FileNotFoundError, match=r"camvid: expected the dataset root folder at .*nowhere"
    ):
        open_dataset("camvid", tmp_path / "nowhere", "train")


def test_mapping_only_for_folder(tmp_path):
    with pytest.raises(ValueError, match="'folder' dataset only"):
        open_dataset("camvid", tmp_path, "train", mapping=tmp_path / "m.yaml")


def test_empty_split_is_an_error(tmp_path):
    (tmp_path / "train").mkdir()
    (tmp_path / "trainannot").mkdir()
    with pytest.raises(ValueError, match=r"camvid: no label files match .*trainannot"):
        open_dataset("camvid", tmp_path, "train")


def test_root_accepts_str_and_sorts_deterministically(tmp_path):
    for stem in ["b", "a", "c"]:
        write_ids(tmp_path / "valannot" / f"{stem}.png", pattern([3]))
        write_photo(tmp_path / "val" / f"{stem}.png")
    ds = open_dataset("camvid", str(tmp_path), "val")
    assert ds.names == ("a", "b", "c") and ds.root == tmp_path and ds.split == "val"


def test_readers_import_without_torch():
    code = (
        "import sys; import sevnav.perception.datasets; "
        "from sevnav.perception import open_dataset, Frame; "
        "assert 'torch' not in sys.modules, 'torch imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
