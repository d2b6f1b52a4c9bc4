"""Image files: lossless round trips of every stored layout, 16-bit colour read as written by an
independent codec (OpenCV's libpng/libtiff), decompression bombs refused from the header,
atomic writes, and typed errors."""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np
import pytest
from camgeom.errors import FileAccessError, InvalidArgumentError
from camgeom.imageio import DEFAULT_MAX_IMAGE_PIXELS, check_image_writable, read_image, write_image


@pytest.mark.parametrize(
    "name, dtype, shape",
    [
        ("a.png", np.uint8, (5, 7)),
        ("a.png", np.uint8, (5, 7, 2)),
        ("a.png", np.uint8, (5, 7, 3)),
        ("a.png", np.uint8, (5, 7, 4)),
        ("a.png", np.uint16, (5, 7)),
        ("a.png", np.uint16, (5, 7, 3)),
        ("a.png", np.uint16, (5, 7, 4)),
        ("a.tif", np.uint16, (5, 7)),
        ("a.tif", np.uint16, (5, 7, 3)),
        ("a.tif", np.uint8, (5, 7, 3)),
        ("a.tif", np.float32, (5, 7)),
        ("a.tif", np.float32, (5, 7, 3)),
        ("a.ppm", np.uint16, (5, 7, 3)),
        ("a.pgm", np.uint8, (5, 7)),
        ("a.bmp", np.uint8, (5, 7, 3)),
    ],
)
def test_lossless_round_trip(tmp_path, rng, name, dtype, shape):
    a = rng.random(shape, dtype=np.float32) if dtype == np.float32 else rng.integers(0, np.iinfo(dtype).max + 1, shape, dtype=dtype)
    write_image(tmp_path / name, a)
    b = read_image(tmp_path / name)
    assert b.dtype == dtype
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("ext", [".png", ".tif"])
def test_sixteen_bit_colour_as_opencv_writes_and_reads_it(tmp_path, rng, ext):
    rgb = rng.integers(0, 65536, (9, 11, 3), dtype=np.uint16)
    theirs = tmp_path / f"cv{ext}"
    assert cv2.imwrite(str(theirs), rgb[..., ::-1])  # OpenCV stores BGR arrays as RGB files
    np.testing.assert_array_equal(read_image(theirs), rgb)
    ours = tmp_path / f"ours{ext}"
    write_image(ours, rgb)
    back = cv2.imread(str(ours), cv2.IMREAD_UNCHANGED)
    assert back.dtype == np.uint16
    np.testing.assert_array_equal(back[..., ::-1], rgb)


def test_any_byte_order_and_layout_is_written_the_same(tmp_path, rng):
    a = rng.integers(0, 65536, (6, 8, 3), dtype=np.uint16)
    write_image(tmp_path / "native.png", a)
    write_image(tmp_path / "big.png", a.astype(">u2"))
    write_image(tmp_path / "flipped.png", np.ascontiguousarray(a[:, ::-1])[:, ::-1])
    want = read_image(tmp_path / "native.png")
    for name in ["big.png", "flipped.png"]:
        np.testing.assert_array_equal(read_image(tmp_path / name), want)


def test_jpeg_reads_back_close(tmp_path, rng):
    a = np.tile(np.linspace(0, 255, 32, dtype=np.uint8)[None, :, None], (16, 1, 3))
    write_image(tmp_path / "a.jpg", a)
    b = read_image(tmp_path / "a.jpg")
    assert b.shape == a.shape and b.dtype == np.uint8
    # quality 95 on a smooth ramp: a few levels at most
    assert np.abs(b.astype(int) - a).max() <= 4


def test_refusals_before_writing(tmp_path):
    cases = [
        ("b.png", np.zeros((4, 4), np.float64)),
        ("b.png", np.zeros((4, 4), np.float32)),
        ("b.jpg", np.zeros((4, 4, 4), np.uint8)),
        ("b.jpg", np.zeros((4, 4, 3), np.uint16)),
        ("b.gif", np.zeros((4, 4, 3), np.uint8)),
        ("b.tif", np.zeros((4, 4, 2), np.uint8)),
    ]
    for name, img in cases:
        with pytest.raises(InvalidArgumentError):
            write_image(tmp_path / name, img)
        assert not (tmp_path / name).exists()
    with pytest.raises(FileAccessError):
        write_image(tmp_path / "missing-folder" / "a.png", np.zeros((4, 4), np.uint8))
    with pytest.raises(InvalidArgumentError):
        check_image_writable(tmp_path / "m.jpg", "uint8", 4)
    check_image_writable(tmp_path / "m.png", "uint8", 4)


def test_a_failed_write_keeps_the_previous_file(tmp_path):
    p = tmp_path / "keep.png"
    write_image(p, np.full((3, 3), 7, np.uint8))
    before = p.read_bytes()
    with pytest.raises(InvalidArgumentError):
        write_image(p, np.zeros((3, 3, 4), np.float64))
    assert p.read_bytes() == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["keep.png"]


def _one_bit_png(width: int, height: int) -> bytes:
    """A 1-bit gray PNG of zeros: tiny on disk, width x height decoded."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    row = b"\0" + b"\0" * ((width + 7) // 8)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 1, 0, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(row * height, 9))
        + chunk(b"IEND", b"")
    )


def test_decompression_bomb_is_refused_from_its_header(tmp_path):
    p = tmp_path / "bomb.png"
    p.write_bytes(_one_bit_png(13000, 13000))
    assert p.stat().st_size < 100_000
    with pytest.raises(InvalidArgumentError, match="max_pixels.*169000000 pixels.*limit of 100000000"):
        read_image(p)
    assert DEFAULT_MAX_IMAGE_PIXELS == 100_000_000
    small = tmp_path / "small.png"
    small.write_bytes(_one_bit_png(300, 200))
    assert read_image(small).shape == (200, 300)
    with pytest.raises(InvalidArgumentError, match="max_pixels"):
        read_image(small, max_pixels=1000)
    with pytest.raises(InvalidArgumentError, match="max_pixels"):
        read_image(small, max_pixels=-1)


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(FileAccessError):
        read_image(tmp_path / "none.png")
    with pytest.raises(FileAccessError):
        read_image(tmp_path)
    text = tmp_path / "pairs.jpg"
    text.write_text("x_src,y_src,x_dst,y_dst\n1,2,3,4\n")
    with pytest.raises(InvalidArgumentError, match="pairs.jpg"):
        read_image(text)
    truncated = tmp_path / "t.png"
    write_image(truncated, np.zeros((50, 50, 3), np.uint8) + 90)
    truncated.write_bytes(truncated.read_bytes()[:60])
    with pytest.raises(InvalidArgumentError):
        read_image(truncated)
