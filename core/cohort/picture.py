"""The atlas as one PNG: material fraction per depth band, depth extent, bull's-eyes per measure.

matplotlib is an optional dependency of the cohort tool (imported here only).
"""

import numpy as np

from ..errors import InputError
from ._segments import segment_table

__all__ = ["plot_atlas"]


def _pyplot():
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("the atlas picture (--png) needs matplotlib, an optional dependency of the "
                         "cohort tool: pip install matplotlib") from None
    return plt


def _disk(ax, atlas, values, title, vmin=None, vmax=None):
    v = np.where(atlas.in_domain, values, np.nan)
    m = ax.pcolormesh(atlas.xedges, atlas.yedges, v.T, vmin=vmin, vmax=vmax, cmap="viridis")
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
    return m


def _bullseye(ax, atlas, values, title):
    """Segments of the domain as wedges coloured by ``values`` (k,), labelled by segment."""
    from matplotlib.patches import Wedge
    from matplotlib import cm, colors
    table = segment_table(atlas.ventricle)
    cx = 0.0 if atlas.ventricle == "LV" else 1.25
    finite = values[np.isfinite(values)]
    norm = colors.Normalize(*(finite.min(), finite.max()) if len(finite) else (0, 1))
    for (lab, r0, r1, t0, t1), v in zip(table, values):
        colour = cm.viridis(norm(v)) if np.isfinite(v) else (0.8, 0.8, 0.8, 1)
        ax.add_patch(Wedge((cx, 0), r1, np.degrees(t0), np.degrees(t1), width=r1 - r0,
                           facecolor=colour, edgecolor="white", lw=0.8))
        rm, tm = 0.5 * (r0 + r1) if r0 > 0 else 0.0, 0.5 * (t0 + t1)
        ax.text(cx + rm * np.cos(tm), rm * np.sin(tm), f"{int(lab)}", ha="center", va="center",
                fontsize=5, color="white")
    ax.set_xlim(cx - 1.05 if atlas.ventricle == "LV" else cx - 0.05, cx + 1.05)
    ax.set_ylim(-1.05, 1.05)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(title, fontsize=8)
    return cm.ScalarMappable(norm=norm, cmap="viridis")


def plot_atlas(atlas, path, title=None):
    """Write the atlas picture to ``path`` (PNG)."""
    plt = _pyplot()
    nb = len(atlas.bands) - 1
    q = len(atlas.measures)
    ncol = max(nb, q, 3)
    fig, axes = plt.subplots(3, ncol, figsize=(2.1 * ncol, 6.6), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for k in range(nb):
        ax = axes[0, k]
        ax.axis("on")
        m = _disk(ax, atlas, atlas.fraction[:, :, k], f"hearts with material\n"
                  f"d in [{atlas.bands[k]:g}, {atlas.bands[k + 1]:g})", 0, 1)
    fig.colorbar(m, ax=axes[0, nb - 1], fraction=0.046)
    for ax, vals, name in ((axes[1, 0], atlas.fraction_any, "hearts with material\n(any depth)"),
                           (axes[1, 1], atlas.depth_mean, "depth extent: mean"),
                           (axes[1, 2], atlas.depth_sd, "depth extent: sd")):
        ax.axis("on")
        fig.colorbar(_disk(ax, atlas, vals, name), ax=ax, fraction=0.046)
    for j, name in enumerate(atlas.measures):
        sm = _bullseye(axes[2, j], atlas, atlas.stats[:, j, 0], f"{name}: mean")
        fig.colorbar(sm, ax=axes[2, j], fraction=0.046)
    fig.suptitle(title or f"{atlas.ventricle} atlas of {len(atlas.ids)} hearts", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
