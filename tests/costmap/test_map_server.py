from __future__ import annotations

import errno
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import yaml
from nav2_costmaps import asym_costmap, random_costmap
from PIL import Image

from sevnav.costmap.grid import Costmap
from sevnav.costmap.map_server import (
    MAP_SAVER_THRESHOLDS,
    MAP_THRESHOLDS,
    load_map_server,
    save_map_server,
)
from sevnav.costmap.nav2_io import occupancy_grid_to_costmap, to_occupancy_grid

NAN = np.nan


def _trinary(values):
    free, occupied = (round(t * 100) for t in MAP_SAVER_THRESHOLDS)
    out = np.full(values.shape, -1)
    known = values >= 0
    out[known & (values <= free)] = 0
    out[known & (values > free) & (values >= occupied)] = 100
    return out


def test_save_map_server_trinary_writes_p5_pgm_flipped(tmp_path):
    cm = asym_costmap()
    path = save_map_server(cm, tmp_path / "site.yaml")
    assert path == tmp_path / "site.yaml"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["site.pgm", "site.yaml"]
    raw = (tmp_path / "site.pgm").read_bytes()
    assert raw[:2] == b"P5"
    img = np.asarray(Image.open(tmp_path / "site.pgm"))
    assert img.shape == (3, 4)
    # image row 0 = grid row iy = 2 (max y): lethal at ix=3, unknown at ix=2
    assert img[0].tolist() == [205, 205, 205, 0]
    # iy = 0: costs 0, 0.25, 0.5, 0.75 publish as 0, 24, 49, 73: map_saver's free_thresh 0.25
    # makes 24 free (254), 49 stays unknown, 73 >= 65 is occupied
    assert img[2].tolist() == [254, 254, 205, 0]
    assert set(np.unique(img).tolist()) <= {0, 205, 254}


def test_save_map_server_yaml_fields(tmp_path):
    path = save_map_server(asym_costmap(), tmp_path / "m.yml", mode="scale")
    doc = yaml.safe_load(path.read_text())
    assert doc == {
        "image": "m.png",
        "mode": "scale",
        "resolution": pytest.approx(0.2),
        "origin": [-1.5, 4.0, 0.0],
        "negate": 0,
        "occupied_thresh": MAP_THRESHOLDS["scale"][1],
        "free_thresh": MAP_THRESHOLDS["scale"][0],
    }


def _occupancy(path):
    return np.asarray(load_map_server(path)["data"]).tolist()


def test_two_writers_into_one_folder_never_share_a_temporary_file(tmp_path, monkeypatch):
    # a second writer saves into the same folder (same targets) while the first is mid-image
    first, second = asym_costmap(), random_costmap(np.random.default_rng(0), (3, 4))
    target = tmp_path / "site.yaml"
    save = Image.Image.save
    written = []

    def save_with_a_second_writer_inside(image, fp, *args, **kwargs):
        written.append(Path(fp))
        if len(written) == 1:
            save_map_server(second, target)
        return save(image, fp, *args, **kwargs)

    monkeypatch.setattr(Image.Image, "save", save_with_a_second_writer_inside)
    save_map_server(first, target)
    assert len(written) == 2 and written[0] != written[1]
    assert all(p.parent == tmp_path and p.name.startswith(".site.pgm.") for p in written)
    # both writes completed; the first writer, replacing last, wins with a whole map
    assert sorted(p.name for p in tmp_path.iterdir()) == ["site.pgm", "site.yaml"]
    assert _occupancy(target) == _trinary(np.asarray(to_occupancy_grid(first)["data"])).tolist()


@pytest.mark.parametrize("failing", ["image", "yaml"])
def test_a_failed_write_keeps_the_old_map_and_leaves_no_temporary_file(
    tmp_path, monkeypatch, failing
):
    from sevnav import files

    target = tmp_path / "site.yaml"
    old = asym_costmap()
    save_map_server(old, target, mode="scale")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def full_disk(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    if failing == "image":

        def half_an_image(image, fp, *args, **kwargs):
            Path(fp).write_bytes(b"\x89PNG half")
            full_disk()

        monkeypatch.setattr(Image.Image, "save", half_an_image)
    else:
        monkeypatch.setattr(files, "open", full_disk, raising=False)
    new = random_costmap(np.random.default_rng(1), (3, 4))
    with pytest.raises(OSError) as info:
        save_map_server(new, target, mode="scale")
    assert info.value.errno == errno.ENOSPC
    assert sorted(p.name for p in tmp_path.iterdir()) == ["site.png", "site.yaml"]
    assert (tmp_path / "site.yaml").read_bytes() == before["site.yaml"]
    if failing == "image":
        assert (tmp_path / "site.png").read_bytes() == before["site.png"]


def test_trinary_round_trip_reads_back_map_saver_values(tmp_path):
    cm = random_costmap(np.random.default_rng(5))
    written = np.asarray(to_occupancy_grid(cm)["data"]).reshape(cm.shape)
    msg = load_map_server(save_map_server(cm, tmp_path / "t.yaml", mode="trinary"))
    got = np.asarray(msg["data"]).reshape(msg["info"]["height"], msg["info"]["width"])
    np.testing.assert_array_equal(got, _trinary(written))
    assert (got == 100).any() and (got == 0).any() and (got == -1).any()
    back = occupancy_grid_to_costmap(msg)
    np.testing.assert_array_equal(back.lethal[cm.lethal], True)
    assert back.origin == cm.origin and back.frame_id == "map"


def test_scale_round_trip_reads_back_every_occupancy_value(tmp_path):
    cm = random_costmap(np.random.default_rng(7))
    written = to_occupancy_grid(cm)["data"]
    path = save_map_server(cm, tmp_path / "s.yaml", mode="scale")
    with Image.open(tmp_path / "s.png") as im:
        assert im.mode == "RGBA"
        rgba = np.asarray(im)
    assert (rgba[..., 3] == 0).sum() == written.count(-1)
    assert load_map_server(path)["data"] == written
    back = occupancy_grid_to_costmap(load_map_server(path))
    np.testing.assert_array_equal(back.lethal, cm.lethal)
    np.testing.assert_array_equal(np.isnan(back.cost), np.isnan(cm.cost) & ~cm.lethal)


def _grey(v):
    """map_saver's scale grey of occupancy v: (100 - v) / 100 · 255, rounded half up."""
    return math.floor(Fraction(255 * (100 - v), 100) + Fraction(1, 2))


def test_scale_grey_levels_follow_map_saver_formula(tmp_path):
    # graded levels 0..252 publish as 0..98; add an inscribed (99) and a lethal (100) cell
    n = 255
    cost = np.concatenate([np.arange(253) / 252.0, [0.0, 0.0]]).reshape(1, n)
    lethal = np.zeros((1, n), bool)
    lethal[0, -1] = True
    inscribed = np.zeros((1, n), bool)
    inscribed[0, -2] = True
    cm = Costmap(cost, lethal, 0.1)
    written = to_occupancy_grid(cm, inscribed=inscribed)["data"]
    assert sorted(set(written)) == list(range(101))
    path = save_map_server(cm, tmp_path / "g.yaml", mode="scale", inscribed=inscribed)
    rgba = np.asarray(Image.open(tmp_path / "g.png"))
    assert rgba[0, :, 0].tolist() == [_grey(v) for v in written]
    assert (rgba[0, :, 0] == rgba[0, :, 2]).all() and (rgba[0, :, 3] == 255).all()
    assert load_map_server(path)["data"] == written


def _load(tmp_path, pixels, semantics="jazzy", **fields):
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(tmp_path / "x.png")
    doc = {"image": "x.png", "resolution": 0.5, "origin": [1.0, 2.0, 0.0], "negate": 0}
    doc.update({"occupied_thresh": 0.65, "free_thresh": 0.196})
    doc.update(fields)
    (tmp_path / "x.yaml").write_text(yaml.safe_dump(doc))
    msg = load_map_server(tmp_path / "x.yaml", semantics=semantics)
    return np.asarray(msg["data"]).reshape(msg["info"]["height"], msg["info"]["width"])


@pytest.mark.parametrize("semantics", ["jazzy", "humble"])
def test_load_map_server_trinary_rule_and_flip(tmp_path, semantics):
    got = _load(tmp_path, [[0, 254], [205, 100]], semantics, mode="trinary")
    # bottom image row is grid row 0
    assert got.tolist() == [[-1, -1], [100, 0]]
    assert _load(tmp_path, [[0, 254]], semantics, negate=1).tolist() == [[0, 100]]


def test_load_map_server_thresholds_are_inclusive_in_jazzy_strict_in_humble(tmp_path):
    # p = 1 exactly at occupied_thresh = 1 and p = 0 exactly at free_thresh = 0: jazzy's
    # "p >= occupied" / "p <= free" classify both; humble's "p > occupied" / "p < free" neither
    kw = {"mode": "trinary", "free_thresh": 0.0, "occupied_thresh": 1.0}
    assert _load(tmp_path, [[0, 255]], "jazzy", **kw).tolist() == [[100, 0]]
    assert _load(tmp_path, [[0, 255]], "humble", **kw).tolist() == [[-1, -1]]
    # grey 89: p = 1 - 89/255 = 0.65098 > 0.65 in both; grey 204 at free 0.2: p = 0.2 (float)
    kw = {"mode": "trinary", "free_thresh": 0.2}
    assert _load(tmp_path, [[89, 204]], "jazzy", **kw).tolist() == [[100, 0]]
    assert _load(tmp_path, [[89, 204]], "humble", **kw).tolist() == [[100, 0]]


def test_load_map_server_grey_is_luminance_in_jazzy_and_the_mean_in_humble(tmp_path):
    # yellow (255, 255, 0): luminance 226 -> p = 0.114 -> free; mean 170 -> p = 0.333 -> unknown
    # green (0, 255, 0): luminance 150 -> p = 0.412 -> unknown; mean 85 -> p = 0.667 -> occupied
    rgb = [[[255, 255, 0], [0, 255, 0], [40, 40, 40]]]
    assert _load(tmp_path, rgb, "jazzy", mode="trinary").tolist() == [[0, -1, 100]]
    assert _load(tmp_path, rgb, "humble", mode="trinary").tolist() == [[-1, 100, 100]]


@pytest.mark.parametrize(("semantics", "grey"), [("jazzy", 151), ("humble", 140)])
def test_load_map_server_scale_rule_with_alpha_and_colour(tmp_path, semantics, grey):
    # (200, 140, 80): luminance 0.299·200 + 0.587·140 + 0.114·80 = 151.1; mean 140
    rgba = [[[128, 128, 128, 255], [200, 140, 80, 255], [0, 0, 0, 254], [255, 255, 255, 255]]]
    got = _load(tmp_path, rgba, semantics, mode="scale", free_thresh=0.2, occupied_thresh=0.8)
    p = [1 - 128 / 255, 1 - grey / 255]
    expected = [round((x - 0.2) / 0.6 * 100) for x in p] + [-1, 0]
    assert got.tolist() == [expected]


def test_load_map_server_trinary_alpha_is_unknown_in_jazzy_averaged_in_humble(tmp_path):
    # grey 0 fully transparent, grey 200 opaque. jazzy: alpha < 255 -> unknown; 200 -> p = 0.216
    # -> unknown at free 0.196. humble: (0 + 0 + 0 + 0) / 4 -> p = 1 -> occupied; (600 + 255) / 4
    # = 213.75 -> p = 0.162 -> free
    la = [[[0, 0], [200, 255]]]
    assert _load(tmp_path, la, "jazzy", mode="trinary").tolist() == [[-1, -1]]
    assert _load(tmp_path, la, "humble", mode="trinary").tolist() == [[100, 0]]
    assert _load(tmp_path, [[[0, 0], [250, 255]]], "jazzy", mode="trinary").tolist() == [[-1, 0]]


@pytest.mark.parametrize("semantics", ["jazzy", "humble"])
def test_load_map_server_raw_mode(tmp_path, semantics):
    got = _load(tmp_path, [[0, 37, 100, 101, 250]], semantics, mode="raw")
    assert got.tolist() == [[0, 37, 100, -1, -1]]


@pytest.mark.parametrize("semantics", ["jazzy", "humble"])
@pytest.mark.parametrize("mode", ["trinary", "scale"])
def test_both_semantics_read_back_what_save_writes(tmp_path, semantics, mode):
    cm = random_costmap(np.random.default_rng(11))
    written = np.asarray(to_occupancy_grid(cm)["data"])
    msg = load_map_server(save_map_server(cm, tmp_path / "m.yaml", mode=mode), semantics)
    expected = _trinary(written) if mode == "trinary" else written
    np.testing.assert_array_equal(np.asarray(msg["data"]), expected)


def test_trinary_file_keeps_unknown_unknown_where_map_savers_yaml_would_not(tmp_path):
    cm = asym_costmap()
    path = save_map_server(cm, tmp_path / "u.yaml")
    doc = yaml.safe_load(path.read_text())
    assert doc["free_thresh"] == 0.196 and doc["occupied_thresh"] == 0.65
    assert -1 in load_map_server(path)["data"]
    # with map_saver's own record (free_thresh 0.25), grey 205 (p = 0.196) would load as free
    doc["free_thresh"] = MAP_SAVER_THRESHOLDS[0]
    path.write_text(yaml.safe_dump(doc))
    assert -1 not in load_map_server(path)["data"]


def test_load_map_server_rejects_unknown_semantics(tmp_path):
    path = save_map_server(asym_costmap(), tmp_path / "s.yaml")
    with pytest.raises(ValueError, match="semantics"):
        load_map_server(path, semantics="iron")


def test_load_map_server_rotated_origin(tmp_path):
    Image.fromarray(np.zeros((2, 2), np.uint8)).save(tmp_path / "r.pgm")
    doc = {
        "image": "r.pgm",
        "resolution": 0.1,
        "origin": [0.0, 0.0, math.pi / 2],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(doc))
    msg = load_map_server(tmp_path / "r.yaml")
    assert msg["info"]["origin"]["orientation"]["z"] == pytest.approx(math.sqrt(0.5))
    with pytest.raises(ValueError, match="unrotated"):
        occupancy_grid_to_costmap(msg)


def test_save_map_server_rejects_bad_mode_and_paths(tmp_path):
    cm = asym_costmap()
    with pytest.raises(ValueError, match="mode"):
        save_map_server(cm, tmp_path / "a.yaml", mode="raw")
    with pytest.raises(ValueError, match=".yaml"):
        save_map_server(cm, tmp_path / "a.png")
    with pytest.raises(FileNotFoundError, match="folder"):
        save_map_server(cm, tmp_path / "missing" / "a.yaml")
    assert list(tmp_path.iterdir()) == []


def test_load_map_server_rejects_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_map_server(tmp_path / "none.yaml")
    (tmp_path / "bad.yaml").write_text("image: x.pgm\nresolution: 0.1\n")
    with pytest.raises(ValueError, match="lacks fields"):
        load_map_server(tmp_path / "bad.yaml")
    doc = {
        "image": "x.pgm",
        "resolution": 0.1,
        "origin": [0.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    (tmp_path / "o.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match="origin"):
        load_map_server(tmp_path / "o.yaml")
    doc["origin"] = [0.0, 0.0, 0.0]
    (tmp_path / "o.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(FileNotFoundError, match="image"):
        load_map_server(tmp_path / "o.yaml")
    doc.update(free_thresh=0.7)
    (tmp_path / "o.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match="free_thresh < occupied_thresh"):
        load_map_server(tmp_path / "o.yaml")


def test_load_map_server_rejects_unreadable_or_16_bit_images(tmp_path):
    doc = {
        "image": "x.pgm",
        "resolution": 0.1,
        "origin": [0.0, 0.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    (tmp_path / "x.yaml").write_text(yaml.safe_dump(doc))
    (tmp_path / "x.pgm").write_bytes(b"not an image")
    with pytest.raises(ValueError, match="readable"):
        load_map_server(tmp_path / "x.yaml")
    Image.fromarray(np.zeros((2, 2), np.uint16)).save(tmp_path / "x.png")
    doc["image"] = "x.png"
    (tmp_path / "x.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match="8-bit"):
        load_map_server(tmp_path / "x.yaml")
    doc["resolution"] = "fine"
    (tmp_path / "x.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match="numbers"):
        load_map_server(tmp_path / "x.yaml")
