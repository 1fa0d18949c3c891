"""Regenerate core/analysis/_picture_data.py: the glyph atlas and colour map of the renderer.

    python bench/make_picture_data.py      # needs matplotlib (its DejaVu Sans font and viridis)

The engine draws pictures with numpy alone (also inside Blender, which has no matplotlib); this
script is how its embedded data was made.
"""
import base64
import os
import zlib

import matplotlib
import numpy as np
from matplotlib import font_manager
from matplotlib.ft2font import FT2Font, LoadFlags

path = font_manager.findfont("DejaVu Sans")
f = FT2Font(path)
f.set_size(28, 72)
chars = [chr(c) for c in range(32, 127)] + ["²", "³", "±", "°", "µ"]
H_ASC, H_DESC = 27, 8
H = H_ASC + H_DESC
glyphs, adv = [], []
for ch in chars:
    f.set_text(ch, 0.0, flags=LoadFlags.DEFAULT)
    f.draw_glyphs_to_bitmap(antialiased=True)
    img = np.asarray(f.get_image())
    g = f.load_char(ord(ch))
    advance = g.linearHoriAdvance / 65536
    top = g.horiBearingY / 64
    left = g.horiBearingX / 64
    W = int(np.ceil(advance)) + 2
    cell = np.zeros((H, W), np.uint8)
    if img.size:
        y0 = round(H_ASC - top); x0 = max(round(left), 0)
        h, w = img.shape
        hh = min(h, H - max(y0, 0)); ww = min(w, W - x0)
        cell[max(y0,0):max(y0,0)+hh, x0:x0+ww] = img[max(-y0,0):max(-y0,0)+hh, :ww]
    glyphs.append(cell); adv.append(advance)
widths = [g.shape[1] for g in glyphs]
atlas = np.concatenate(glyphs, axis=1)
data = base64.b64encode(zlib.compress(atlas.tobytes(), 9)).decode()
cm = matplotlib.colormaps["viridis"](np.linspace(0, 1, 256))[:, :3]
lut = base64.b64encode(zlib.compress((cm * 255).round().astype(np.uint8).tobytes(), 9)).decode()
lines = ['"""Data of the picture renderer: a glyph atlas and the viridis colour map (generated, do not edit).',
 '',
 'Glyphs: DejaVu Sans rendered at 28 px (Bitstream Vera / DejaVu font licence, which allows',
 'redistribution of derived glyph data); viridis: Smith & van der Walt, CC0.  Written by',
 'bench/make_picture_data.py with matplotlib, which the engine itself never imports.',
 '"""', '',
 f'CHARS = {"".join(chars)!r}',
 f'HEIGHT = {H}', f'ASCENT = {H_ASC}',
 f'WIDTHS = {widths!r}',
 f'ADVANCES = {[round(a, 2) for a in adv]!r}',
 'ATLAS = (']
for i in range(0, len(data), 96):
    lines.append(f'    "{data[i:i+96]}"')
lines.append(')')
lines.append('VIRIDIS = (')
for i in range(0, len(lut), 96):
    lines.append(f'    "{lut[i:i+96]}"')
lines.append(')')
out = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "core", "analysis",
                   "_picture_data.py")
with open(out, "w") as fh:
    fh.write("\n".join(lines) + "\n")
print(atlas.shape, len(data), len(lut))
