"""The atlas as one PNG: material fraction per depth band, depth extent, bull's-eyes per measure.

matplotlib is an optional dependency of the cohort tool (imported here only).
"""

import numpy as np

from ..analysis import bullseye, rv_partition
from ..errors import InputError
from ._regions import partition

__all__ = ["plot_atlas", "write_bullseyes"]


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
    """The domain coloured by each segment's value (standard partition; an LV as the bull's-eye,
    seen from the apex with the septum on the left, as :func:`core.analysis.bullseye`)."""
    part = partition(atlas.ventricle)
    x0 = -1.0 if atlas.ventricle == "LV" else 1.25
    xs, ys = np.linspace(x0, x0 + (2.0 if atlas.ventricle == "LV" else 1.0), 241), np.linspace(-1, 1, 241)
    X, Y = np.meshgrid(0.5 * (xs[1:] + xs[:-1]), 0.5 * (ys[1:] + ys[:-1]), indexing="ij")
    mirror = -1.0 if atlas.ventricle == "LV" else 1.0      # LV: bull's-eye view, septum on the left
    lab = part.labels(np.column_stack([mirror * X.ravel(), Y.ravel()])).reshape(X.shape)
    lookup = np.full(int(max(atlas.segments.max(), lab.max())) + 1, np.nan)
    lookup[atlas.segments] = values
    img = lookup[lab]
    img[lab == 0] = np.nan
    m = ax.pcolormesh(xs, ys, img.T, cmap="viridis")
    for seg in atlas.segments:
        ii, jj = np.nonzero(lab == seg)
        if len(ii):
            ax.text(X[ii, jj].mean(), Y[ii, jj].mean(), str(seg), ha="center", va="center",
                    fontsize=5, color="white")
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(title, fontsize=8)
    return m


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
        m = _bullseye(axes[2, j], atlas, atlas.stats[:, j, 0], f"{name}: mean")
        fig.colorbar(m, ax=axes[2, j], fraction=0.046)
    fig.suptitle((title or f"{atlas.ventricle} atlas of {len(atlas.ids)} hearts")
                 + ("; maps in disk coordinates (septum +x), bull's-eyes septum left"
                    if atlas.ventricle == "LV" else ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def write_bullseyes(atlas, stem):
    """One bull's-eye PNG per measure (mean across hearts), drawn by :func:`core.analysis.bullseye`
    (an RV atlas on the RV half disk, its 6 regions).

    Returns the paths written (``<stem>_bullseye_<measure>.png``).
    """
    part = rv_partition() if atlas.ventricle == "RV" else None
    out = []
    for j, name in enumerate(atlas.measures):
        path = f"{stem}_bullseye_{name}.png"
        bullseye({int(k): float(v) for k, v in zip(atlas.segments, atlas.stats[:, j, 0])}, path,
                 title=f"{name}: mean of {len(atlas.ids)} hearts", partition=part)
        out.append(path)
    return out
