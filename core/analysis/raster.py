"""A small numpy raster canvas: filled masks, lines, anti-aliased text, colour maps, PNG files.

The pictures of :mod:`core.analysis.pictures` are drawn with it, so they come out the same from
plain Python and inside Blender (which has no matplotlib).  Everything is drawn at ``ss`` times
the final size and averaged down (anti-aliasing); PNG files are written with zlib.
"""

import base64
import struct
import zlib

import numpy as np
from scipy import ndimage

from ..errors import InputError
from . import _picture_data as D

__all__ = ["SEGMENT_COLOURS", "Canvas", "colormap", "read_png", "write_png"]

_ATLAS = np.frombuffer(zlib.decompress(base64.b64decode("".join(D.ATLAS))), np.uint8).reshape(D.HEIGHT, -1)
_OFFSETS = np.concatenate([[0], np.cumsum(D.WIDTHS)])
_INDEX = {ch: i for i, ch in enumerate(D.CHARS)}
_VIRIDIS = np.frombuffer(zlib.decompress(base64.b64decode("".join(D.VIRIDIS))),
                         np.uint8).reshape(256, 3) / 255.0

# 17 clearly distinct colours (labels 1..17; 0 = light grey), for label pictures and materials
SEGMENT_COLOURS = np.array([
    [0.85, 0.85, 0.85], [0.90, 0.10, 0.10], [0.98, 0.55, 0.00], [1.00, 0.88, 0.10], [0.55, 0.80, 0.10],
    [0.10, 0.60, 0.20], [0.00, 0.75, 0.70], [0.10, 0.45, 0.90], [0.25, 0.20, 0.75], [0.60, 0.25, 0.80],
    [0.95, 0.45, 0.75], [0.55, 0.30, 0.15], [0.50, 0.50, 0.50], [0.70, 0.95, 0.55], [0.55, 0.85, 1.00],
    [1.00, 0.75, 0.55], [0.50, 0.05, 0.25], [0.10, 0.10, 0.35]])


def colormap(values, vmin, vmax, name="viridis"):
    """Colours (n, 3) in [0, 1] of values through a colour map; NaN -> light grey.

    ``name``: "viridis" (perceptually uniform) or "segments" (the label palette; values are labels).
    """
    v = np.asarray(values, float)
    if name == "segments":
        idx = np.where(np.isfinite(v), v, 0).astype(np.int64) % len(SEGMENT_COLOURS)
        return SEGMENT_COLOURS[idx]
    if name != "viridis":
        raise InputError(f"colour map must be 'viridis' or 'segments', got {name!r}")
    span = vmax - vmin if vmax > vmin else 1.0
    t = np.clip((v - vmin) / span, 0, 1)
    out = _VIRIDIS[np.round(np.nan_to_num(t) * 255).astype(np.int64)]
    out[~np.isfinite(v)] = SEGMENT_COLOURS[0]
    return out


class Canvas:
    """RGB float image of ``width`` x ``height`` final pixels, drawn at ``ss`` x supersampling."""

    def __init__(self, width, height, ss=2, background=(1.0, 1.0, 1.0)):
        self.width, self.height, self.ss = int(width), int(height), int(ss)
        self.img = np.empty((self.height * self.ss, self.width * self.ss, 3))
        self.img[:] = background

    def grid(self):
        """Centres of the supersampled pixels in final-pixel units -> (X, Y) arrays, y downwards."""
        h, w = self.img.shape[:2]
        y, x = np.mgrid[0:h, 0:w]
        return (x + 0.5) / self.ss, (y + 0.5) / self.ss

    def paint(self, mask, colours):
        """Set the pixels of ``mask`` (supersampled shape) to one colour or per-pixel colours."""
        self.img[mask] = colours

    def boundaries(self, labels, colour=(0.1, 0.1, 0.1), width=1.0):
        """Draw lines where an integer label image (supersampled shape) changes."""
        edge = np.zeros(labels.shape, bool)
        edge[:, 1:] |= labels[:, 1:] != labels[:, :-1]
        edge[1:, :] |= labels[1:, :] != labels[:-1, :]
        k = max(round(width * self.ss / 2), 0)
        if k:
            edge = ndimage.binary_dilation(edge, iterations=k)
        self.img[edge] = colour

    def rectangle(self, x0, y0, x1, y1, colour, fill=True, width=1.0):
        s = self.ss
        a, b, c, d = (round(v * s) for v in (x0, y0, x1, y1))
        if fill:
            self.img[b:d, a:c] = colour
        else:
            t = max(round(width * s), 1)
            self.img[b:b + t, a:c] = colour
            self.img[d - t:d, a:c] = colour
            self.img[b:d, a:a + t] = colour
            self.img[b:d, c - t:c] = colour

    def text(self, x, y, s, size=12.0, colour=(0.0, 0.0, 0.0), anchor="left", valign="baseline"):
        """Draw a string with its anchor point at (x, y) final pixels; ``size`` = em height, px."""
        glyphs = [_INDEX.get(ch, _INDEX["?"]) for ch in str(s)]
        if not glyphs:
            return
        scale = size * self.ss / 28.0
        adv = np.array([D.ADVANCES[g] for g in glyphs])
        pos = np.concatenate([[0.0], np.cumsum(adv)])
        W = int(np.ceil(pos[-1] + max(D.WIDTHS))) + 1
        strip = np.zeros((D.HEIGHT, W))
        for g, p in zip(glyphs, pos):
            cell = _ATLAS[:, _OFFSETS[g]:_OFFSETS[g + 1]] / 255.0
            x0 = round(p)
            strip[:, x0:x0 + cell.shape[1]] = np.maximum(strip[:, x0:x0 + cell.shape[1]], cell)
        strip = strip[:, :int(np.ceil(pos[-1])) + 2]
        alpha = np.clip(ndimage.zoom(strip, scale, order=1), 0, 1)
        _h, w = alpha.shape
        px = x * self.ss - {"left": 0, "center": w / 2, "right": w}[anchor]
        base = D.ASCENT * scale
        py = y * self.ss - {"baseline": base, "middle": base * 0.62, "top": 0}[valign]
        self._blend(round(px), round(py), alpha, colour)

    def _blend(self, px, py, alpha, colour):
        H, W = self.img.shape[:2]
        h, w = alpha.shape
        x0, y0, x1, y1 = max(px, 0), max(py, 0), min(px + w, W), min(py + h, H)
        if x1 <= x0 or y1 <= y0:
            return
        a = alpha[y0 - py:y1 - py, x0 - px:x1 - px, None]
        region = self.img[y0:y1, x0:x1]
        region[:] = region * (1 - a) + np.asarray(colour, float) * a

    def colourbar(self, x0, y0, x1, y1, vmin, vmax, units="", cmap="viridis", size=11.0):
        """A vertical colour bar in the box (x0, y0)-(x1, y1) px with 5 ticks and a units label."""
        X, Y = self.grid()
        inside = (X >= x0) & (X < x1) & (Y >= y0) & (Y < y1)
        t = (y1 - Y[inside]) / (y1 - y0)
        self.img[inside] = colormap(vmin + t * (vmax - vmin), vmin, vmax, cmap)
        self.rectangle(x0, y0, x1, y1, (0.2, 0.2, 0.2), fill=False)
        for v in np.linspace(vmin, vmax, 5):
            yy = y1 - (v - vmin) / ((vmax - vmin) or 1.0) * (y1 - y0)
            self.rectangle(x1, yy - 0.5, x1 + 4, yy + 0.5, (0.2, 0.2, 0.2))
            self.text(x1 + 6, yy, _fmt(v), size, valign="middle")
        if units:
            self.text((x0 + x1) / 2, y0 - 8, units, size, anchor="center")

    def triangles(self, P, F):
        """Rasterize triangles -> (mask, triangle, barycentrics) per supersampled pixel.

        ``P`` (n, 2) vertex positions in final pixels, ``F`` (m, 3).  ``triangle`` is -1 and
        ``barycentrics`` NaN where no triangle covers the pixel.
        """
        s = self.ss
        Q = np.asarray(P, float) * s - 0.5                 # supersampled pixel-centre coordinates
        T = Q[F]
        lo = np.floor(T.min(axis=1)).astype(np.int64)
        hi = np.ceil(T.max(axis=1)).astype(np.int64)
        H, W = self.img.shape[:2]
        lo = np.clip(lo, 0, [W - 1, H - 1])
        hi = np.clip(hi, 0, [W - 1, H - 1])
        nx, ny = hi[:, 0] - lo[:, 0] + 1, hi[:, 1] - lo[:, 1] + 1
        count = nx * ny
        t = np.repeat(np.arange(len(F)), count)
        k = np.arange(len(t)) - np.repeat(np.cumsum(count) - count, count)
        x = lo[t, 0] + k % nx[t]
        y = lo[t, 1] + k // nx[t]
        a, b, c = T[t, 0], T[t, 1], T[t, 2]
        det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            l1 = ((x - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (y - a[:, 1])) / det
            l2 = ((b[:, 0] - a[:, 0]) * (y - a[:, 1]) - (x - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
        l0 = 1 - l1 - l2
        eps = -1e-9
        ok = (l0 >= eps) & (l1 >= eps) & (l2 >= eps) & np.isfinite(l1)
        tri = np.full((H, W), -1, np.int64)
        bary = np.full((H, W, 3), np.nan)
        tri[y[ok], x[ok]] = t[ok]
        bary[y[ok], x[ok]] = np.column_stack([l0[ok], l1[ok], l2[ok]])
        return tri >= 0, tri, bary

    def pixels(self):
        """The final image (height, width, 3) uint8 (supersampled pixels averaged)."""
        s = self.ss
        h, w = self.height, self.width
        img = self.img[: h * s, : w * s].reshape(h, s, w, s, 3).mean(axis=(1, 3))
        return np.round(np.clip(img, 0, 1) * 255).astype(np.uint8)

    def save(self, path):
        write_png(path, self.pixels())
        return path


def _fmt(v):
    a = abs(v)
    if a != 0 and (a >= 1e4 or a < 1e-2):
        return f"{v:.1e}"
    return f"{v:.3g}"


def write_png(path, rgb):
    """Write an (h, w, 3) uint8 image as an 8-bit RGB PNG file."""
    rgb = np.ascontiguousarray(rgb, np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise InputError(f"an image must be (height, width, 3) uint8, got shape {rgb.shape}")
    h, w, _ = rgb.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rgb.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(tag, data):
        crc = zlib.crc32(tag + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", crc)

    with open(path, "wb") as fh:
        fh.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                 + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def read_png(path):
    """Read an 8-bit RGB PNG written by :func:`write_png` (filter type 0) -> (h, w, 3) uint8."""
    with open(path, "rb") as fh:
        data = fh.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise InputError(f"{path} is not a PNG file")
    pos, idat, w, h = 8, b"", 0, 0
    while pos < len(data):
        n, tag = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if tag == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", body[:10])
            if (depth, ctype) != (8, 2):
                raise InputError(f"{path}: only 8-bit RGB PNG files are read here")
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 3 * w)
    if np.any(raw[:, 0]):
        raise InputError(f"{path}: filtered PNG rows are not supported by this reader")
    return raw[:, 1:].reshape(h, w, 3).copy()
