import struct
import zlib

import cv2
import numpy as np
import pytest

from sevnav.errors import InputError
from sevnav.perception import image_files
from sevnav.perception.image_files import (
    MAX_DECODED_PIXELS,
    MAX_FRAME_SIDE,
    decode_frame,
    frame_size,
    read_frame,
)


def _gradient(h, w):
    """An asymmetric RGB test image: red grows with the column, green with the row."""
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 0] = np.linspace(0, 255, w, dtype=np.uint8)[None, :]
    img[..., 1] = np.linspace(0, 255, h, dtype=np.uint8)[:, None]
    img[..., 2] = 40
    return img


def _write(path, rgb, *params):
    assert cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), list(params))
    return path


def _png_header_only(path, w, h):
    def chunk(kind, data):
        crc = struct.pack(">I", zlib.crc32(kind + data))
        return struct.pack(">I", len(data)) + kind + data + crc

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b""))
    return path


def test_a_small_frame_is_read_unchanged_as_rgb(tmp_path):
    rgb = _gradient(60, 90)
    out = read_frame(_write(tmp_path / "f.png", rgb))
    assert out.dtype == np.uint8 and out.shape == (60, 90, 3)
    np.testing.assert_array_equal(out, rgb)  # RGB order, not OpenCV's BGR
    assert frame_size(tmp_path / "f.png") == (60, 90)


@pytest.mark.parametrize("suffix", [".png", ".jpg", ".bmp"])
def test_a_large_frame_is_shrunk_keeping_its_aspect_ratio(tmp_path, suffix):
    rgb = _gradient(900, 1600)
    out = read_frame(_write(tmp_path / f"f{suffix}", rgb), max_side=400)
    assert out.shape == (225, 400, 3)
    reference = cv2.resize(rgb, (400, 225), interpolation=cv2.INTER_AREA)
    assert np.abs(out.astype(int) - reference).mean() < 3.0  # JPEG: lossy, still the image


def test_jpeg_is_decoded_at_a_reduced_size_by_the_decoder(tmp_path, monkeypatch):
    path = _write(tmp_path / "f.jpg", _gradient(1000, 1800), cv2.IMWRITE_JPEG_QUALITY, 95)
    flags = []
    real = cv2.imdecode
    monkeypatch.setattr(cv2, "imdecode", lambda data, flag: flags.append(flag) or real(data, flag))
    assert read_frame(path, max_side=400).shape == (222, 400, 3)
    assert flags == [cv2.IMREAD_REDUCED_COLOR_4]  # 1800 / 4 = 450 ≥ 400 > 1800 / 8
    assert read_frame(path, max_side=MAX_FRAME_SIDE).shape == (1000, 1800, 3)
    assert flags[-1] == cv2.IMREAD_COLOR


def test_decode_frame_reads_encoded_bytes(tmp_path):
    ok, png = cv2.imencode(".png", cv2.cvtColor(_gradient(40, 50), cv2.COLOR_RGB2BGR))
    out = decode_frame(png.tobytes(), max_side=25, name="image 3 of /cam/compressed")
    assert out.shape == (20, 25, 3)
    with pytest.raises(InputError, match="cannot decode image 3 of /cam/compressed"):
        decode_frame(b"\xff\xd8\xff not a jpeg", name="image 3 of /cam/compressed")


def test_a_png_header_claiming_400_mp_is_refused_before_decoding(tmp_path, monkeypatch):
    path = _png_header_only(tmp_path / "bomb.png", 20000, 20000)
    monkeypatch.setattr(cv2, "imdecode", lambda *a: pytest.fail("decoded a refused frame"))
    with pytest.raises(InputError) as info:
        read_frame(path)
    assert str(path) in str(info.value)
    assert "20000x20000 px (400 MP); sevnav reads PNG frames up to 100 MP" in str(info.value)
    assert frame_size(path) == (20000, 20000)
    assert MAX_DECODED_PIXELS == 100_000_000


def test_a_jpeg_of_20000_px_is_allowed_as_it_decodes_at_one_eighth():
    assert image_files._reduction((20000, 20000), MAX_FRAME_SIDE) == 8
    assert (20000 // 8) ** 2 <= MAX_DECODED_PIXELS


@pytest.mark.slow
def test_a_20000_px_jpeg_reads_at_the_frame_side(tmp_path):
    rgb = np.zeros((20000, 20000, 3), np.uint8)
    rgb[:, 10000:] = 200
    path = _write(tmp_path / "huge.jpg", rgb, cv2.IMWRITE_JPEG_QUALITY, 80)
    del rgb
    out = read_frame(path)
    assert out.shape == (MAX_FRAME_SIDE, MAX_FRAME_SIDE, 3)
    half = MAX_FRAME_SIDE // 2
    assert out[:, : half - 8].max() < 10 and out[:, half + 8 :].min() > 190


@pytest.mark.parametrize("keep", [100, 1000, -20, -1])
def test_a_truncated_png_is_an_input_error_without_libpng_output(tmp_path, capfd, keep):
    rng = np.random.default_rng(0)
    noisy = rng.integers(0, 256, (200, 300, 3), dtype=np.uint8)  # does not compress: long IDAT
    data = _write(tmp_path / "f.png", noisy).read_bytes()
    (tmp_path / "cut.png").write_bytes(data[:keep])
    capfd.readouterr()
    with pytest.raises(InputError, match="truncated or corrupt PNG"):
        read_frame(tmp_path / "cut.png")
    assert capfd.readouterr().err == ""  # libpng's "PNG input buffer is incomplete" never runs


@pytest.mark.parametrize("data", [b"", b"not an image at all", b"\x89PNG\r\n\x1a\n garbage"])
def test_not_an_image_is_an_input_error(tmp_path, data):
    (tmp_path / "x.png").write_bytes(data)
    with pytest.raises(InputError, match="cannot decode"):
        read_frame(tmp_path / "x.png")


def test_a_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="frame not found"):
        read_frame(tmp_path / "none.png")
    with pytest.raises(InputError, match="max_side"):
        read_frame(_write(tmp_path / "f.png", _gradient(10, 10)), max_side=0)


def _jpeg(rgb, **options):
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, "JPEG", quality=90, **options)
    return buf.getvalue()


def _declaring(data, h, w):
    """The JPEG with its frame header (SOF0 or SOF2) claiming ``h × w`` px."""
    data = bytearray(data)
    at = max(data.find(b"\xff\xc0"), data.find(b"\xff\xc2"))
    struct.pack_into(">HH", data, at + 5, h, w)
    return bytes(data)


@pytest.mark.parametrize(
    ("damage", "why"),
    [("truncated", "corrupt or not an image file"), ("bit-flipped", "damaged JPEG: Corrupt JPEG")],
)
def test_a_damaged_jpeg_is_an_input_error_and_libjpeg_prints_nothing(tmp_path, capfd, damage, why):
    rng = np.random.default_rng(1)
    data = _jpeg(rng.integers(0, 256, (120, 160, 3), dtype=np.uint8))
    if damage == "truncated":
        data = data[: len(data) // 2]
    else:  # decodes, with libjpeg's "Corrupt JPEG data: … extraneous bytes" on stderr
        flipped = bytearray(data)
        for i in range(len(data) // 2, len(data) // 2 + 40, 7):
            flipped[i] ^= 0x5A
        data = bytes(flipped)
    path = tmp_path / "cam.jpg"
    path.write_bytes(data)
    capfd.readouterr()
    with pytest.raises(InputError, match=rf"cannot decode .*cam\.jpg as an image \({why}"):
        read_frame(path)
    assert capfd.readouterr().err == ""  # libjpeg's warning is caught, not printed


def test_a_png_with_valid_crcs_but_no_image_data_is_an_input_error(tmp_path):
    path = _png_header_only(tmp_path / "empty.png", 30, 20)  # IHDR + IEND, no IDAT
    with pytest.raises(InputError, match="empty.png as an image"):
        read_frame(path)


def test_a_progressive_jpeg_counts_at_its_full_size(monkeypatch):
    # libjpeg holds every coefficient of a progressive JPEG at full size, whatever the scaling:
    # 16 KB declaring 32000² took 6.2 GB, so it is refused from the header alone.
    small = _jpeg(np.zeros((64, 64, 3), np.uint8), progressive=True)
    bomb = _declaring(small, 32000, 32000)
    assert image_files.image_header(bomb, "x").progressive
    monkeypatch.setattr(cv2, "imdecode", lambda *a: pytest.fail("decoded a refused frame"))
    with pytest.raises(InputError, match="32000x32000 px .* progressive JPEG frames up to 100 MP"):
        decode_frame(bomb, name="bomb.jpg")
    baseline = _declaring(_jpeg(np.zeros((64, 64, 3), np.uint8)), 32000, 32000)
    assert not image_files.image_header(baseline, "x").progressive  # decodable at 1/8


def test_a_bomb_is_refused_within_a_small_address_space(tmp_path):
    import subprocess
    import sys

    bomb = _declaring(_jpeg(np.zeros((64, 64, 3), np.uint8), progressive=True), 32000, 32000)
    (tmp_path / "bomb.jpg").write_bytes(bomb)
    code = (
        "import resource, sys\n"
        "resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))\n"
        "from sevnav.perception.image_files import read_frame\n"
        "try:\n"
        "    read_frame(sys.argv[1])\n"
        "except ValueError as exc:\n"
        "    print(exc)\n"
        "    raise SystemExit(2)\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "bomb.jpg")], capture_output=True, text=True
    )
    assert run.returncode == 2, run.stderr
    assert "progressive JPEG frames up to 100 MP" in run.stdout and run.stderr == ""


def test_a_16_bit_png_is_reduced_as_v_over_257():
    gray = np.array([[0, 65535, 257], [32896, 1000, 128]], np.uint16)
    ok, data = cv2.imencode(".png", gray)
    out = decode_frame(data.tobytes())
    assert out.shape == (2, 3, 3)
    assert out[..., 0].tolist() == [[0, 255, 1], [128, 4, 0]]


def test_a_given_size_decodes_a_jpeg_reduced_then_resizes(tmp_path, monkeypatch):
    path = _write(tmp_path / "f.jpg", _gradient(800, 1200), cv2.IMWRITE_JPEG_QUALITY, 95)
    flags = []
    real = cv2.imdecode
    monkeypatch.setattr(cv2, "imdecode", lambda data, flag: flags.append(flag) or real(data, flag))
    out = read_frame(path, size=(300, 250))  # 800/2 ≥ 300 and 1200/4 ≥ 250 → 1/2
    assert out.shape == (300, 250, 3) and flags == [cv2.IMREAD_REDUCED_COLOR_2]
    assert out[0, -1, 0] > out[0, 0, 0] and out[-1, 0, 1] > out[0, 0, 1]  # not transposed
    assert read_frame(path, size=(900, 1300)).shape == (900, 1300, 3)  # enlarged: full decode
    assert flags[-1] == cv2.IMREAD_COLOR


def test_fit_frame_keeps_small_frames_and_shrinks_large_ones():
    small = _gradient(10, 20)
    assert image_files.fit_frame(small, 20) is small
    assert image_files.fit_frame(_gradient(100, 4000), 2000).shape == (50, 2000, 3)


def test_a_format_whose_size_pillow_cannot_read_is_never_decoded(monkeypatch):
    ok, hdr = cv2.imencode(".hdr", np.ones((4, 6, 3), np.float32))  # Radiance: OpenCV reads it
    assert ok and cv2.imdecode(hdr, cv2.IMREAD_UNCHANGED).shape == (4, 6, 3)
    monkeypatch.setattr(cv2, "imdecode", lambda *a: pytest.fail("decoded without a size"))
    with pytest.raises(InputError, match="cannot decode sky.hdr as an image .*size cannot be read"):
        decode_frame(hdr.tobytes(), name="sky.hdr")


def test_to_8bit_is_round_of_v_over_257_for_every_16_bit_value():
    values = np.arange(65536, dtype=np.uint16).reshape(256, 256)
    expected = np.rint(values.astype(np.float64) / 257.0).astype(np.uint8)
    out = image_files.to_8bit(values)
    assert out.dtype == np.uint8 and np.array_equal(out, expected)
    small = np.array([[3, 250]], np.uint8)
    assert np.array_equal(image_files.to_8bit(small), small)
