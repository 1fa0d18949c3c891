"""Regenerate core/analysis/_picture_data.py: the glyph atlas and colour map of the renderer.

    python bench/make_picture_data.py      # needs matplotlib (its DejaVu Sans font and viridis)

The engine draws pictures with numpy alone (also inside Blender, which has no matplotlib); this
script is how its embedded data was made.
"""

import base64
import os
import textwrap
import zlib

import matplotlib
import numpy as np
from matplotlib import font_manager
from matplotlib.ft2font import FT2Font, LoadFlags

CHARS = "".join(chr(c) for c in range(32, 127)) + "²³±°µ"
SIZE_PX = 28
ASCENT, DESCENT = 27, 8
OUT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "core", "analysis",
                   "_picture_data.py")
HEADER = '''"""Glyph atlas and viridis colour map of the picture renderer (generated: do not edit).

Glyphs: DejaVu Sans rendered at 28 px (Bitstream Vera / DejaVu font licence, which allows
redistribution of derived glyph data); viridis: Smith & van der Walt, CC0.  Written by
bench/make_picture_data.py with matplotlib, which the engine itself never imports.
"""
'''


def glyph(font, ch):
    """(cell (HEIGHT, w) uint8 coverage with the baseline at ASCENT, advance px) of one character."""
    font.set_text(ch, 0.0, flags=LoadFlags.DEFAULT)
    font.draw_glyphs_to_bitmap(antialiased=True)
    img = np.asarray(font.get_image())
    g = font.load_char(ord(ch))
    advance = g.linearHoriAdvance / 65536
    height = ASCENT + DESCENT
    cell = np.zeros((height, int(np.ceil(advance)) + 2), np.uint8)
    if img.size:
        y0 = round(ASCENT - g.horiBearingY / 64)
        x0 = max(round(g.horiBearingX / 64), 0)
        hh = min(img.shape[0], height - max(y0, 0))
        ww = min(img.shape[1], cell.shape[1] - x0)
        cell[max(y0, 0):max(y0, 0) + hh, x0:x0 + ww] = img[max(-y0, 0):max(-y0, 0) + hh, :ww]
    return cell, advance


def packed(name, raw):
    """A Python assignment of zlib + base64 data as a tuple of short string lines."""
    data = base64.b64encode(zlib.compress(raw, 9)).decode()
    rows = [f'    "{data[i:i + 96]}"' for i in range(0, len(data), 96)]
    return [f"{name} = ("] + rows + [")"]


def wrapped(name, values):
    return textwrap.wrap(f"{name} = {values!r}", 100, subsequent_indent="    ")


def main():
    font = FT2Font(font_manager.findfont("DejaVu Sans"))
    font.set_size(SIZE_PX, 72)
    cells, adv = zip(*(glyph(font, ch) for ch in CHARS))
    atlas = np.concatenate(cells, axis=1)
    cmap = matplotlib.colormaps["viridis"](np.linspace(0, 1, 256))[:, :3]
    lines = [HEADER, f"CHARS = ({CHARS[:48]!r}", f"         {CHARS[48:]!r})",
             f"HEIGHT = {ASCENT + DESCENT}", f"ASCENT = {ASCENT}"]
    lines += wrapped("WIDTHS", [c.shape[1] for c in cells])
    lines += wrapped("ADVANCES", [round(a, 2) for a in adv])
    lines += packed("ATLAS", atlas.tobytes())
    lines += packed("VIRIDIS", (cmap * 255).round().astype(np.uint8).tobytes())
    with open(OUT, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print(f"wrote {OUT}: atlas {atlas.shape}")


if __name__ == "__main__":
    main()
