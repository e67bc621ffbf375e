#!/usr/bin/env python
"""Write the bundled scenes' textures (``scenes/textures/*.png``, 8-bit sRGB), deterministically.

Usage (from the repository root)::

    .venv/bin/python scenes/textures/make_textures.py

* ``wood.png`` (128 x 128): four floor planks of slightly different tints with a wavy grain and
  dark joints (the ``textured-room`` floor, tiled 4 x 3 times by the bitmap's ``to_uv``);
* ``painting.png`` (128 x 96): a landscape (sky, sun, hills, a lake) in a dark frame (the
  picture on the ``textured-room``'s back wall);
* ``paving.png`` (64 x 64): four stone slabs with mortar joints (the ``courtyard``'s ground).

Only numpy and the standard library (``zlib``): no image library needed.  The colours are
quantised a little so that the files stay a few KiB.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def write_png(path: Path, rgb: np.ndarray) -> None:
    """An (h, w, 3) array in [0, 1] -> an 8-bit RGB PNG (no filter, zlib level 9)."""
    img = np.clip(np.round(rgb * 255), 0, 255).astype(np.uint8)
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[y].tobytes() for y in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))
    path.write_bytes(png)


def quantise(rgb: np.ndarray, levels: int = 48) -> np.ndarray:
    return np.round(np.clip(rgb, 0, 1) * levels) / levels


def wood(n: int = 128, planks: int = 4) -> np.ndarray:
    """Planks along x, one ``n / planks`` rows high each, tints and grain phases per plank."""
    y, x = np.mgrid[0:n, 0:n].astype(float)
    k = (y // (n // planks)).astype(int)
    tint = np.array([[0.62, 0.42, 0.25], [0.55, 0.36, 0.20], [0.66, 0.46, 0.28],
                     [0.58, 0.39, 0.22]])[k % 4]
    phase = np.array([0.0, 1.7, 3.1, 4.6])[k % 4]
    v = y - k * (n // planks)
    grain = np.sin(2 * np.pi * (v / 7.0 + 0.35 * np.sin(2 * np.pi * x / n + phase)) + phase)
    rgb = tint * (0.88 + 0.10 * grain)[..., None]
    joint = (v == 0) | ((x + 37 * k) % n == 0)  # plank joints: dark lines
    rgb[joint] = [0.18, 0.11, 0.06]
    return quantise(rgb)


def painting(w: int = 128, h: int = 96, frame: int = 6) -> np.ndarray:
    """A landscape: sky gradient, a sun, two hill lines, a lake; a dark wooden frame."""
    y, x = np.mgrid[0:h, 0:w].astype(float)
    t = (y / h)[..., None]
    rgb = np.array([0.35, 0.55, 0.85]) * (1 - t) + np.array([0.85, 0.8, 0.7]) * t
    sun = (x - 0.72 * w) ** 2 + (y - 0.28 * h) ** 2 < (0.07 * w) ** 2
    rgb[sun] = [0.98, 0.85, 0.45]
    far = y > 0.55 * h - 0.10 * h * np.sin(2 * np.pi * x / w * 1.3 + 0.5)
    rgb[far] = [0.35, 0.45, 0.55]
    near = y > 0.68 * h - 0.08 * h * np.sin(2 * np.pi * x / w * 0.8 + 2.0)
    rgb[near] = [0.25, 0.5, 0.2]
    lake = (y > 0.8 * h) & ((x - 0.35 * w) ** 2 / (0.25 * w) ** 2
                            + (y - 0.88 * h) ** 2 / (0.08 * h) ** 2 < 1)
    rgb[lake] = [0.3, 0.5, 0.75]
    edge = (x < frame) | (x >= w - frame) | (y < frame) | (y >= h - frame)
    rgb[edge] = [0.25, 0.15, 0.08]
    return quantise(rgb)


def paving(n: int = 64, slabs: int = 2, joint: int = 2) -> np.ndarray:
    """``slabs`` x ``slabs`` stone slabs of slightly different greys, mortar joints between."""
    y, x = np.mgrid[0:n, 0:n]
    s = n // slabs
    i, j = y // s, x // s
    grey = np.array([0.58, 0.52, 0.55, 0.61])[(i * slabs + j) % 4]
    speck = 0.03 * np.sin(1.7 * x + 0.9 * y) * np.sin(1.1 * y - 0.6 * x)
    rgb = (grey + speck)[..., None] * np.array([1.0, 0.97, 0.9])
    mortar = ((y % s) < joint) | ((x % s) < joint)
    rgb[mortar] = [0.35, 0.33, 0.3]
    return quantise(rgb, 32)


def main() -> None:
    for name, img in (("wood", wood()), ("painting", painting()), ("paving", paving())):
        write_png(HERE / f"{name}.png", img)
        print(f"{name}.png: {img.shape[1]}x{img.shape[0]}, "
              f"{(HERE / f'{name}.png').stat().st_size} bytes")


if __name__ == "__main__":
    main()
