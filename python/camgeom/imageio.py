"""Read and write images as numpy arrays (the Rust core's codecs: PNG, JPEG, TIFF, PNM, BMP).

Arrays are (H, W) for one channel and (H, W, C) otherwise, of dtype uint8, uint16 or float32:
exactly what the warp functions take. 16-bit colour is read and written in PNG, TIFF and PNM;
float32 in TIFF. Images declaring more than ``max_pixels`` pixels (default
``DEFAULT_MAX_IMAGE_PIXELS``, 100 megapixels) are refused from their header, before decoding.
Writing is atomic (a temporary file in the same folder, renamed into place).
"""

from __future__ import annotations

from ._camgeom import DEFAULT_MAX_IMAGE_PIXELS, check_image_writable, read_image, write_image

__all__ = ["read_image", "write_image", "check_image_writable", "DEFAULT_MAX_IMAGE_PIXELS"]
