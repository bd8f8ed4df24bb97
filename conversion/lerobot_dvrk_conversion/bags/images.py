"""Image and CompressedImage messages -> PyAV frames, and their frame size read without decoding.

Raw images become a frame of the matching FFmpeg pixel format, copied row by row (a message's `step`
may pad its rows); compressed ones (JPEG or PNG, told from their first bytes, as image_transport's
`format` string is free text) are decoded by FFmpeg. The encoder converts whatever format arrives to
its own, so no frame goes through RGB unless it was recorded so.
"""

from __future__ import annotations

import struct

import av
import numpy as np

from lerobot_dvrk_conversion.bags.message_kinds import Kind

RAW_FORMATS: dict[str, tuple[str, int]] = {
    # ROS encoding -> (FFmpeg pixel format, bytes per pixel); 8UC3 is OpenCV's BGR.
    "rgb8": ("rgb24", 3),
    "bgr8": ("bgr24", 3),
    "8UC3": ("bgr24", 3),
    "rgba8": ("rgba", 4),
    "bgra8": ("bgra", 4),
    "8UC4": ("bgra", 4),
    "mono8": ("gray", 1),
    "8UC1": ("gray", 1),
    "mono16": ("gray16", 2),
    "16UC1": ("gray16", 2),
    "yuv422": ("uyvy422", 2),
    "uyvy": ("uyvy422", 2),
    "yuv422_yuy2": ("yuyv422", 2),
    "yuyv": ("yuyv422", 2),
    "bayer_rggb8": ("bayer_rggb8", 1),
    "bayer_bggr8": ("bayer_bggr8", 1),
    "bayer_gbrg8": ("bayer_gbrg8", 1),
    "bayer_grbg8": ("bayer_grbg8", 1),
}

JPEG_MAGIC = b"\xff\xd8\xff"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


class ImageProblem(ValueError):
    """A message that is not a usable image; the text says why (the caller names bag and topic)."""


def image_size(message, kind: Kind) -> tuple[int, int]:
    """(width, height) of an image message, from its fields or its compressed header; checks that it
    can be decoded as far as that is knowable without decoding."""
    if kind is Kind.IMAGE:
        _raw_layout(message)
        return int(message.width), int(message.height)
    data = message.data
    head = bytes(data[:8])
    if head.startswith(JPEG_MAGIC):
        return _jpeg_size(data)
    if head.startswith(PNG_MAGIC):
        if len(data) < 24:
            raise ImageProblem("PNG data shorter than its header")
        width, height = struct.unpack(">II", bytes(data[16:24]))
        return int(width), int(height)
    raise ImageProblem(f"compressed data is neither JPEG nor PNG (format {message.format!r})")


def _raw_layout(message) -> tuple[str, int]:
    encoding = str(message.encoding)
    if encoding not in RAW_FORMATS:
        raise ImageProblem(
            f"image encoding {encoding!r} is not supported (use one of {', '.join(RAW_FORMATS)})"
        )
    pix_fmt, bpp = RAW_FORMATS[encoding]
    width, height, step = int(message.width), int(message.height), int(message.step)
    if width <= 0 or height <= 0:
        raise ImageProblem(f"empty image ({width}x{height})")
    if step < width * bpp:
        raise ImageProblem(f"row step {step} is shorter than {width} pixels of {encoding}")
    if len(message.data) < step * height:
        raise ImageProblem(f"{len(message.data)} bytes of data for {height} rows of {step}")
    if pix_fmt == "gray16":
        pix_fmt = "gray16be" if message.is_bigendian else "gray16le"
    return pix_fmt, bpp


def _jpeg_size(data) -> tuple[int, int]:
    """Walk the JPEG markers to the start-of-frame segment, which holds the frame size."""
    view = memoryview(data).cast("B") if not isinstance(data, np.ndarray) else data
    pos, end = 2, len(view)
    while pos + 4 <= end:
        if view[pos] != 0xFF:
            raise ImageProblem(f"JPEG marker expected at byte {pos}")
        marker = int(view[pos + 1])
        if marker == 0xFF:  # fill byte
            pos += 1
            continue
        length = (int(view[pos + 2]) << 8) | int(view[pos + 3])
        if marker in _JPEG_SOF:
            if pos + 9 > end:
                break
            height = (int(view[pos + 5]) << 8) | int(view[pos + 6])
            width = (int(view[pos + 7]) << 8) | int(view[pos + 8])
            return width, height
        if marker == 0xDA or length < 2:  # start of scan before any frame header
            break
        pos += 2 + length
    raise ImageProblem("JPEG data without a frame header (truncated?)")


class ImageDecoder:
    """Decodes one camera's messages into frames; keeps FFmpeg's decoders between messages."""

    def __init__(self) -> None:
        self._decoders: dict[str, av.CodecContext] = {}

    def decode(self, message, kind: Kind) -> av.VideoFrame:
        if kind is Kind.IMAGE:
            return _raw_frame(message)
        data = bytes(message.data)
        codec = "mjpeg" if data.startswith(JPEG_MAGIC) else "png" if data.startswith(PNG_MAGIC) else None
        if codec is None:
            raise ImageProblem(f"compressed data is neither JPEG nor PNG (format {message.format!r})")
        decoder = self._decoders.get(codec)
        if decoder is None:
            decoder = self._decoders[codec] = av.CodecContext.create(codec, "r")
        try:
            frames = decoder.decode(av.Packet(data))
        except av.error.FFmpegError as err:
            raise ImageProblem(f"{codec} data cannot be decoded ({err})") from err
        if len(frames) != 1:
            raise ImageProblem(f"{codec} data decoded to {len(frames)} frames")
        return frames[0]


def _raw_frame(message) -> av.VideoFrame:
    pix_fmt, bpp = _raw_layout(message)
    width, height, step = int(message.width), int(message.height), int(message.step)
    rows = np.asarray(message.data[: step * height], dtype=np.uint8).reshape(height, step)[:, : width * bpp]
    frame = av.VideoFrame(width, height, pix_fmt)
    plane = frame.planes[0]
    target = np.frombuffer(plane, dtype=np.uint8).reshape(height, plane.line_size)
    target[:, : width * bpp] = rows
    return frame
