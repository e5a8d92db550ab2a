"""What every report figure shares: the :class:`Drawn` result, axes set-up, thinning, panels.

A figure function of a report section draws from plain arrays or run data frames into the
caller's axes (``axes=``) or a figure of its own, and returns a :class:`Drawn`: the figure, the
axes in panel order, the artists and the *plotted arrays* by name, so that a test can check
that what was drawn is the run data. No figure function saves a file or shows a window; the
report's renderer saves PNG and PDF (:func:`save`).

Long runs are thinned to at most :data:`MAX_POINTS` points per line (every k-th sample, or a
min/max envelope for fast signals) so the vector PDFs stay small; metrics are always computed
on every sample, never from the plotted points.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Drawn", "MAX_POINTS", "MARGINS", "pyplot", "new_axes", "thin", "envelope",
           "panel", "legend_above", "save"]

#: most points drawn per line (longer runs are thinned by an integer stride)
MAX_POINTS = 5000

#: default figure margins in inches: (left, right, bottom, top, column gap, row gap); fixed
#: margins instead of matplotlib's constrained layout, which cost about a third of the
#: report's drawing time and is not needed for figures whose contents are known
MARGINS = (0.8, 0.2, 0.55, 0.35, 0.85, 0.85)


@dataclass
class Drawn:
    """What a figure function drew.

    Attributes
    ----------
    figure : matplotlib.figure.Figure
    axes : list of Axes
        In panel order (A, B, ...).
    artists : dict
        Named artists (lines), e.g. ``{"y_0.1": Line2D}``.
    data : dict
        The plotted arrays by name: ``{name: {"x": ndarray, "y": ndarray}}``, exactly as
        handed to matplotlib (after thinning), in the axes' units.
    info : dict
        What the function chose from its input (e.g. ``{"frequency": 0.1}``), for captions.
    """

    figure: object
    axes: list = field(default_factory=list)
    artists: dict = field(default_factory=dict)
    data: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    def line(self, name: str, ax, x, y, **kw):
        """``ax.plot(x, y, **kw)``, recorded under ``name`` (artist and arrays)."""
        x, y = np.asarray(x), np.asarray(y)
        (artist,) = ax.plot(x, y, **kw)
        self.artists[name] = artist
        self.data[name] = {"x": x, "y": y}
        return artist


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (unless the caller set pyplot up already)."""
    import matplotlib

    # Agg: no display needed, byte-stable PNGs
    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def new_axes(axes, n: int, *, layout=None, figsize=(7.0, 4.5), margins=MARGINS):
    """The caller's axes (one Axes or a sequence), or a new figure with ``n`` panels.

    Parameters
    ----------
    axes : Axes, sequence of Axes or None
        Where to draw; ``None`` makes a figure.
    n : int
        Panels needed.
    layout : list of lists of str, optional
        A ``subplot_mosaic`` layout (default: ``n`` rows).
    figsize : (float, float)
        Figure size in inches.
    margins : tuple of 6 float
        As :data:`MARGINS`, in inches.

    Returns
    -------
    figure, list of Axes
    """
    if axes is not None:
        axes = list(np.ravel(axes)) if not hasattr(axes, "plot") else [axes]
        if len(axes) < n:
            raise ValueError(f"expected {n} axes, got {len(axes)}")
        return axes[0].figure, axes[:n]
    plt = pyplot()
    layout = [[str(k)] for k in range(n)] if layout is None else layout
    nrows, ncols = len(layout), len(layout[0])
    w, h = figsize
    left, right, bottom, top, gap_w, gap_h = margins
    ax_w = (w - left - right - (ncols - 1) * gap_w) / ncols
    ax_h = (h - bottom - top - (nrows - 1) * gap_h) / nrows
    grid = dict(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                wspace=gap_w / ax_w, hspace=gap_h / ax_h)
    # titles at a fixed height: matplotlib's automatic title placement re-measures every tick
    # label at each draw
    with plt.rc_context({"axes.titley": 1.0, "axes.titlepad": 4.0}):
        fig = plt.figure(figsize=figsize)
        mosaic = fig.subplot_mosaic(layout, gridspec_kw=grid)
    names = sorted(mosaic, key=lambda k: (len(k), k)) if layout[0][0].isdigit() else sorted(mosaic)
    return fig, [mosaic[k] for k in names]


def thin(*arrays, max_points: int = MAX_POINTS) -> list[np.ndarray]:
    """Every k-th sample of each array, k the smallest stride leaving ``<= max_points``."""
    n = len(arrays[0])
    step = max(1, int(np.ceil(n / max_points)))
    return [np.asarray(a)[::step] for a in arrays]


def envelope(t: np.ndarray, x: np.ndarray, max_points: int = MAX_POINTS):
    """Min/max decimation: per bin of samples the minimum and the maximum, in time order.

    A plain stride aliases a signal faster than the stride (the sweep's last decades); the
    envelope keeps every extreme, so the drawn band is the true amplitude.

    Returns
    -------
    tt, xx : ndarray
        At most ``max_points`` points (unchanged input when it is short enough).
    """
    n = t.size
    step = max(1, int(np.ceil(2 * n / max_points)))
    if step == 1:
        return t, x
    m = n // step
    tb = t[: m * step].reshape(m, step)
    xb = x[: m * step].reshape(m, step)
    lo, hi = xb.min(axis=1), xb.max(axis=1)
    tt = np.column_stack([tb[:, 0], tb[:, step // 2]]).ravel()
    xx = np.column_stack([lo, hi]).ravel()
    return tt, xx


def panel(ax, letter: str, text: str = "") -> None:
    """Panel letter (bold) and an optional short description, at the top left."""
    ax.set_title(f"({letter})", loc="left", fontsize="medium", fontweight="bold")
    if text:
        # a second left title, offset past the letter, in normal weight
        ax.annotate(text, xy=(0, 1), xycoords="axes fraction", xytext=(26, 5),
                    textcoords="offset points", fontsize="small", va="bottom", ha="left")


def legend_above(ax) -> None:
    """Legend in one row above the axes' right corner, off the data."""
    ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=3, fontsize="small",
              frameon=False, borderaxespad=0.1)


def save(drawn: Drawn, dest: str | Path, stem: str, *, dpi: int = 110) -> dict[str, Path]:
    """Write ``dest/stem.png`` and ``dest/stem.pdf`` byte-stably and close the figure.

    Returns
    -------
    dict
        ``{"png": path, "pdf": path}``.
    """
    plt = pyplot()
    dest = Path(dest)
    fig = drawn.figure
    png, pdf = dest / f"{stem}.png", dest / f"{stem}.pdf"
    fig.savefig(png, dpi=dpi, metadata={"Software": None})
    # the layout is solved once (for the PNG); re-solving it for the PDF doubles the cost
    fig.set_layout_engine("none")
    # no creation date: the same data give the same bytes
    fig.savefig(pdf, metadata={"CreationDate": None, "Producer": None})
    plt.close(fig)
    return {"png": png, "pdf": pdf}
