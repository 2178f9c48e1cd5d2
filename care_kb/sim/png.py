"""PNG files with the standard library only (zlib + struct): 8-bit RGB or RGBA.

:func:`write_png` writes atomically (a temporary file in the same directory, then a
rename), so a snapshot is never half-written. :func:`read_png` reads what it writes (and any
non-interlaced 8-bit RGB/RGBA PNG), for tests and tools.
"""

from __future__ import annotations

import os
import struct
import tempfile
import zlib
from pathlib import Path

import numpy as np
import numpy.typing as npt

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_CHANNELS = {2: 3, 6: 4}  # PNG colour type → channels


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def encode_png(pixels: npt.ArrayLike) -> bytes:
    """The PNG bytes of an H×W×3 (RGB) or H×W×4 (RGBA) uint8 image."""
    img = np.asarray(pixels)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or img.shape[0] < 1 or img.shape[1] < 1:
        raise ValueError(f"expected an H×W×3 or H×W×4 image, got shape {img.shape}")
    img = np.ascontiguousarray(np.clip(img, 0, 255).astype(np.uint8))
    height, width, channels = img.shape
    colour = 2 if channels == 3 else 6
    rows = np.zeros((height, 1 + width * channels), dtype=np.uint8)  # filter byte 0: None
    rows[:, 1:] = img.reshape(height, width * channels)
    header = struct.pack(">IIBBBBB", width, height, 8, colour, 0, 0, 0)
    return (_SIGNATURE + _chunk(b"IHDR", header)
            + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + _chunk(b"IEND", b""))


def write_png(path: str | Path, pixels: npt.ArrayLike) -> Path:
    """Write an image as PNG at ``path`` (atomically); the resolved path."""
    data = encode_png(pixels)
    target = Path(path).resolve()
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return target


def decode_png(data: bytes) -> np.ndarray:
    """An H×W×C uint8 array from PNG bytes (8-bit RGB/RGBA, not interlaced)."""
    if not data.startswith(_SIGNATURE):
        raise ValueError("not a PNG file")
    pos = len(_SIGNATURE)
    idat = b""
    width = height = colour = 0
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        if zlib.crc32(kind + body) != crc:
            raise ValueError(f"PNG chunk {kind!r} has a bad CRC")
        if kind == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 8 or colour not in _CHANNELS or interlace:
                raise ValueError("only 8-bit, non-interlaced RGB/RGBA PNGs are supported")
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
        pos += 12 + length
    channels = _CHANNELS.get(colour, 0)
    if not width or not channels:
        raise ValueError("PNG without an IHDR chunk")
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(height, 1 + width * channels)
    out = np.zeros((height, width * channels), dtype=np.int32)
    bpp = channels
    for r in range(height):
        kind, line = raw[r, 0], raw[r, 1:].astype(np.int32)
        prev = out[r - 1] if r else np.zeros(width * channels, dtype=np.int32)
        if kind == 0:
            cur = line
        elif kind == 2:
            cur = (line + prev) & 0xFF
        elif kind in (1, 3, 4):
            cur = np.zeros_like(line)
            for i in range(line.size):
                a = cur[i - bpp] if i >= bpp else 0
                b = prev[i]
                c = prev[i - bpp] if i >= bpp else 0
                if kind == 1:
                    pred = a
                elif kind == 3:
                    pred = (a + b) // 2
                else:
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[i] = (line[i] + pred) & 0xFF
        else:
            raise ValueError(f"PNG row {r} has an unknown filter {kind}")
        out[r] = cur
    return out.astype(np.uint8).reshape(height, width, channels)


def read_png(path: str | Path) -> np.ndarray:
    return decode_png(Path(path).read_bytes())
