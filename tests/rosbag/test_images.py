from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from sevnav.rosbag.images import (
    IMAGE_ENCODINGS,
    decode_compressed_image,
    decode_image,
    encode_rgb8,
)


def _rgb(h=6, w=8):
    """Asymmetric RGB test image: every pixel and channel differs."""
    rng = np.random.default_rng(3)
    return rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)


def _msg(pixels, encoding, *, pad=0, bigendian=False):
    h, w = pixels.shape[:2]
    raw = pixels.astype(pixels.dtype.newbyteorder(">" if bigendian else "<"))
    rows = np.ascontiguousarray(raw).view(np.uint8).reshape(h, -1)
    rows = np.hstack([rows, np.full((h, pad), 77, np.uint8)])
    return SimpleNamespace(
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=int(bigendian),
        step=rows.shape[1],
        data=rows.ravel(),
    )


def test_rgb8_and_bgr8_give_the_same_rgb_frame():
    rgb = _rgb()
    assert np.array_equal(decode_image(_msg(rgb, "rgb8")), rgb)
    assert np.array_equal(decode_image(_msg(rgb[..., ::-1], "bgr8")), rgb)
    rgba = np.dstack([rgb, np.full(rgb.shape[:2], 9, np.uint8)])
    assert np.array_equal(decode_image(_msg(rgba, "rgba8")), rgb)
    assert np.array_equal(decode_image(_msg(rgba[..., [2, 1, 0, 3]], "bgra8")), rgb)


def test_row_padding_is_dropped():
    rgb = _rgb(5, 7)
    assert np.array_equal(decode_image(_msg(rgb, "rgb8", pad=11)), rgb)


def test_mono8_is_replicated_to_three_channels():
    gray = _rgb()[..., 0]
    out = decode_image(_msg(gray[..., None], "mono8"))
    assert out.shape == (*gray.shape, 3)
    assert all(np.array_equal(out[..., c], gray) for c in range(3))


@pytest.mark.parametrize("bigendian", [False, True])
def test_mono16_keeps_the_full_range(bigendian):
    values = np.array([[0, 257, 32896, 65535], [128, 383, 1000, 65000]], np.uint16)
    out = decode_image(_msg(values[..., None], "mono16", bigendian=bigendian))
    assert out[..., 0].tolist() == [[0, 1, 128, 255], [0, 1, 4, 253]]


def test_bgr16_is_reduced_to_8_bits_and_reordered():
    rgb = _rgb().astype(np.uint16) * 257
    out = decode_image(_msg(np.ascontiguousarray(rgb[..., ::-1]), "bgr16"))
    assert np.array_equal(out, (rgb // 257).astype(np.uint8))


@pytest.mark.parametrize(
    ("pattern", "offsets"),
    # where R and B sit in the 2×2 block (row, column); green fills the other two
    [
        ("rggb", ((0, 0), (1, 1))),
        ("bggr", ((1, 1), (0, 0))),
        ("gbrg", ((1, 0), (0, 1))),
        ("grbg", ((0, 1), (1, 0))),
    ],
)
def test_bayer_mosaics_of_a_flat_colour_demosaic_to_that_colour(pattern, offsets):
    (rr, rc), (br, bc) = offsets
    mosaic = np.full((8, 10), 100, np.uint8)  # green
    mosaic[rr::2, rc::2] = 200
    mosaic[br::2, bc::2] = 30
    out = decode_image(_msg(mosaic[..., None], f"bayer_{pattern}8"))
    assert out[3:5, 3:7].reshape(-1, 3).tolist() == [[200, 100, 30]] * 8


def test_bayer16_is_demosaiced_then_reduced():
    mosaic = np.full((8, 10), 100 * 257, np.uint16)
    mosaic[0::2, 0::2] = 200 * 257
    mosaic[1::2, 1::2] = 30 * 257
    out = decode_image(_msg(mosaic[..., None], "bayer_rggb16"))
    assert out[4, 4].tolist() == [200, 100, 30]


def test_yuv422_uyvy_of_a_gray_frame():
    uyvy = np.zeros((2, 4, 2), np.uint8)
    uyvy[..., 0] = 128  # U and V at the neutral value
    uyvy[..., 1] = [[16, 60, 120, 235], [235, 120, 60, 16]]  # Y
    out = decode_image(_msg(uyvy, "yuv422"))
    assert out.shape == (2, 4, 3)
    assert (out[..., 0] == out[..., 2]).all()
    assert out[0, :, 0].tolist() == sorted(out[0, :, 0].tolist())  # brighter to the right


@pytest.mark.parametrize("encoding", ["16UC1", "32FC1", "nv12", "weird"])
def test_other_encodings_are_refused_by_name(encoding):
    with pytest.raises(ValueError, match=f"'{encoding}' is not supported"):
        decode_image(_msg(np.zeros((2, 2, 1), np.uint8), encoding))
    assert encoding not in IMAGE_ENCODINGS


def test_short_data_is_an_error():
    msg = _msg(_rgb(4, 4), "rgb8")
    msg.data = msg.data[:-1]
    with pytest.raises(ValueError, match="needs a row step"):
        decode_image(msg)


@pytest.mark.parametrize("ext", [".jpg", ".png"])
def test_compressed_jpeg_and_png(ext):
    rgb = np.zeros((16, 24, 3), np.uint8)
    rgb[:, :12] = (250, 10, 10)  # red left, blue right
    rgb[:, 12:] = (10, 10, 250)
    ok, data = cv2.imencode(ext, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    msg = SimpleNamespace(format="bgr8; jpeg compressed bgr8", data=data.ravel())
    out = decode_compressed_image(msg)
    assert out.shape == rgb.shape
    error = np.abs(out.astype(int) - rgb)
    if ext == ".png":
        assert error.max() == 0
    else:  # JPEG: lossy, worst at the colour edge (chroma subsampling)
        assert error[:, :8].max() <= 12 and error[:, 16:].max() <= 12


def test_compressed_16bit_png_is_reduced_to_8_bits():
    gray = np.array([[0, 65535], [257, 32896]], np.uint16)
    ok, data = cv2.imencode(".png", gray)
    out = decode_compressed_image(SimpleNamespace(format="png", data=data.ravel()))
    assert out[..., 1].tolist() == [[0, 255], [1, 128]]


@pytest.mark.parametrize(
    ("fmt", "data", "match"),
    [
        ("16UC1; compressedDepth png", b"\x89PNG\r\n\x1a\n", "depth image"),
        ("h264", b"\x00\x00\x00\x01gd", "neither JPEG nor PNG"),
        ("jpeg", b"\xff\xd8\xff\xe0 broken", "cannot decode compressed image"),
    ],
)
def test_compressed_refusals(fmt, data, match):
    msg = SimpleNamespace(format=fmt, data=np.frombuffer(data, np.uint8))
    with pytest.raises(ValueError, match=match):
        decode_compressed_image(msg)


def test_encode_rgb8_round_trips():
    rgb = _rgb(3, 5)
    fields = encode_rgb8(rgb)
    assert (fields["height"], fields["width"], fields["step"]) == (3, 5, 15)
    assert np.array_equal(decode_image(SimpleNamespace(**fields)), rgb)


def test_a_raw_image_beyond_the_pixel_limit_is_refused_before_any_conversion():
    msg = SimpleNamespace(
        height=20000, width=20000, encoding="rgb8", is_bigendian=0, step=60000, data=b"\0" * 16
    )
    with pytest.raises(ValueError, match=r"20000x20000 px \(400 MP\); sevnav reads frames up to"):
        decode_image(msg)


def test_raw_and_compressed_frames_are_fitted_to_the_frame_side():
    from sevnav.perception.image_files import MAX_FRAME_SIDE

    wide = np.zeros((100, 4200, 3), np.uint8)
    wide[:, 2100:] = (200, 0, 0)  # red right half
    out = decode_image(_msg(wide, "rgb8"))
    assert out.shape == (49, MAX_FRAME_SIDE, 3)
    assert out[:, -10:, 0].min() == 200 and out[:, :10].max() == 0
    ok, png = cv2.imencode(".png", cv2.cvtColor(wide, cv2.COLOR_RGB2BGR))
    out = decode_compressed_image(SimpleNamespace(format="png", data=png.ravel()))
    assert out.shape == (49, MAX_FRAME_SIDE, 3) and out[:, -10:, 0].min() == 200


def test_a_compressed_png_bomb_is_refused_from_its_header(monkeypatch):
    import struct
    import zlib

    def chunk(kind, data):
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", 20000, 20000, 8, 0, 0, 0, 0)
    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b"")
    monkeypatch.setattr(cv2, "imdecode", lambda *a: pytest.fail("decoded a refused frame"))
    msg = SimpleNamespace(format="png", data=np.frombuffer(data, np.uint8))
    with pytest.raises(ValueError, match="format 'png'.* 20000x20000 px .* up to 100 MP"):
        decode_compressed_image(msg)
