from __future__ import annotations

import cv2
import numpy as np
import pytest
from PIL import Image

from sevnav.perception.datasets.reading import read_image, read_label

from .fixtures import colour_pattern, pattern, photo, write_ids, write_palette, write_rgb


def test_read_image_returns_rgb_not_bgr(tmp_path):
    rgb = np.zeros((4, 6, 3), np.uint8)
    rgb[..., 0] = 200  # pure red
    out = read_image(write_rgb(tmp_path / "red.png", rgb))
    assert out.shape == (4, 6, 3) and out.dtype == np.uint8
    assert (out[..., 0] == 200).all() and (out[..., 1:] == 0).all()


@pytest.mark.parametrize("size", [(4, 6), (16, 24), (8, 30)])
def test_read_image_resizes_to_height_width(tmp_path, size):
    path = write_rgb(tmp_path / "a.png", photo(8, 12))
    out = read_image(path, size=size)
    assert out.shape == (*size, 3)
    # red grows with the column, green with the row: the resize keeps the orientation
    assert out[0, -1, 0] > out[0, 0, 0] and out[-1, 0, 1] > out[0, 0, 1]


def test_read_image_gray_file_gives_three_channels(tmp_path):
    path = tmp_path / "g.png"
    cv2.imwrite(str(path), np.full((3, 5), 77, np.uint8))
    out = read_image(path)
    assert out.shape == (3, 5, 3) and (out == 77).all()


def test_read_image_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.png"):
        read_image(tmp_path / "nope.png")
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(ValueError, match="bad.png"):
        read_image(tmp_path / "bad.png")


def test_read_label_id_png(tmp_path):
    ids = pattern([0, 3, 255, 7])
    np.testing.assert_array_equal(read_label(write_ids(tmp_path / "l.png", ids), "id"), ids)


def test_read_label_id_coding_reads_palette_indices(tmp_path):
    # OpenCV expands palette PNGs to colour; the indices must come back, not the colours.
    idx = pattern([0, 1, 2, 5])
    path = write_palette(tmp_path / "p.png", idx, [(9, 9, 9), (200, 0, 0), (0, 200, 0)])
    np.testing.assert_array_equal(read_label(path, "id"), idx)


def test_read_label_16bit(tmp_path):
    ids = pattern([0, 34, 2]).astype(np.uint16)
    out = read_label(write_ids(tmp_path / "a.png", ids), "id")
    assert out.dtype == np.uint8
    np.testing.assert_array_equal(out, ids)
    ids[0, 0] = 300
    with pytest.raises(ValueError, match="id 300"):
        read_label(write_ids(tmp_path / "b.png", ids), "id")


def test_read_label_id_rejects_rgb(tmp_path):
    path = write_rgb(tmp_path / "c.png", colour_pattern([(1, 2, 3), (4, 5, 6)]))
    with pytest.raises(ValueError, match="'RGB'"):
        read_label(path, "id")


def test_read_label_palette_indices_or_rgb(tmp_path):
    idx = pattern([1, 0, 4])
    palette = [(255, 255, 255), (178, 176, 153), (0, 0, 0), (0, 0, 0), (255, 0, 128)]
    np.testing.assert_array_equal(
        read_label(write_palette(tmp_path / "p.png", idx, palette), "palette"), idx
    )
    rgb = colour_pattern([(178, 176, 153), (255, 0, 128)])
    np.testing.assert_array_equal(read_label(write_rgb(tmp_path / "r.png", rgb), "palette"), rgb)
    Image.fromarray(np.zeros((2, 2), np.int32)).save(tmp_path / "i.tif")
    with pytest.raises(ValueError, match="mode 'I'"):
        read_label(tmp_path / "i.tif", "palette")


def test_read_label_colour_is_rgb(tmp_path):
    rgb = colour_pattern([(108, 64, 20), (0, 0, 255), (255, 0, 0)])
    np.testing.assert_array_equal(read_label(write_rgb(tmp_path / "c.png", rgb), "colour"), rgb)


def test_read_label_errors(tmp_path):
    with pytest.raises(ValueError, match="coding"):
        read_label(tmp_path / "x.png", "rgb")  # type: ignore[arg-type]
    with pytest.raises(FileNotFoundError, match="x.png"):
        read_label(tmp_path / "x.png", "id")
    (tmp_path / "bad.png").write_bytes(b"\x89PNG broken")
    for coding in ("id", "palette", "colour"):
        with pytest.raises(ValueError, match="bad.png"):
            read_label(tmp_path / "bad.png", coding)


def _png_chunks(path, w, h, *, mode=(8, 0), with_idat=True):
    """A PNG with valid CRCs: IHDR, optionally one IDAT of zero rows, IEND."""
    import struct
    import zlib

    def chunk(kind, data):
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", w, h, mode[0], mode[1], 0, 0, 0)
    body = chunk(b"IHDR", ihdr)
    if with_idat:
        body += chunk(b"IDAT", zlib.compress(b"\x00" * (w + 1) * h))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + body + chunk(b"IEND", b""))
    return path


def test_a_label_beyond_the_pixel_limit_is_refused_from_its_header(tmp_path, monkeypatch):
    from sevnav.perception.datasets import reading

    path = _png_chunks(tmp_path / "big.png", 8000, 6000, with_idat=False)
    monkeypatch.setattr(cv2, "imdecode", lambda *a: pytest.fail("decoded a refused label"))
    for coding in ("id", "palette", "colour"):
        with pytest.raises(ValueError, match=r"big.png: label of 8000x6000 px \(48 MP\)") as info:
            read_label(path, coding)
        assert "never resizes" in str(info.value)
    assert reading.MAX_LABEL_PIXELS == 25_000_000


def test_a_label_with_valid_crcs_but_no_image_data_is_an_input_error(tmp_path):
    path = _png_chunks(tmp_path / "l.png", 12, 8, with_idat=False)
    for coding in ("id", "palette", "colour"):
        with pytest.raises(ValueError, match="l.png"):
            read_label(path, coding)
    ok = _png_chunks(tmp_path / "ok.png", 12, 8)  # the same with its zero rows: readable
    assert read_label(ok, "id").shape == (8, 12)


def test_a_large_jpeg_image_is_decoded_reduced_to_its_label_size(tmp_path, monkeypatch):
    path = tmp_path / "big.jpg"
    cv2.imwrite(str(path), cv2.cvtColor(photo(400, 600), cv2.COLOR_RGB2BGR))
    flags = []
    real = cv2.imdecode
    monkeypatch.setattr(cv2, "imdecode", lambda data, flag: flags.append(flag) or real(data, flag))
    out = read_image(path, size=(50, 75))
    assert out.shape == (50, 75, 3) and flags == [cv2.IMREAD_REDUCED_COLOR_8]
    assert out[0, -1, 0] > out[0, 0, 0] and out[-1, 0, 1] > out[0, 0, 1]


def test_a_damaged_image_names_its_file(tmp_path):
    data = write_rgb(tmp_path / "ok.png", photo(40, 60)).read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="cut.png"):
        read_image(tmp_path / "cut.png", size=(40, 60))
