"""Figures drawn the same way wherever the package draws one (the subject report, the robot-run
figure of ``waistmodel track``): matplotlib on the Agg canvas with a fixed layout, a few
automatic ticks, curves through about :data:`LINE_SAMPLES` samples, and deterministic PNG bytes.
"""

from __future__ import annotations

import io

import numpy as np

__all__ = ["LINE_SAMPLES", "MAX_TICKS", "new_figure", "png_bytes", "thinned"]


def new_figure(
    width_in: float = 9.0,
    height_in: float = 4.0,
    margins_in: tuple[float, float, float, float] = (0.8, 0.6, 0.2, 0.25),
    wspace: float | None = None,
    hspace: float | None = None,
    **kwargs,
):
    """A matplotlib figure on the Agg canvas (no display needed) with a fixed layout:
    ``margins_in`` = (left, bottom, right, top) in inches around the axes grid, ``wspace`` and
    ``hspace`` between axes (fractions of the mean axes size). A fixed layout draws in a fraction
    of the time a constrained layout takes (it measures every label twice)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=100, **kwargs)
    left, bottom, right, top = margins_in
    fig.subplots_adjust(
        left=left / width_in,
        bottom=bottom / height_in,
        right=1 - right / width_in,
        top=1 - top / height_in,
        wspace=wspace,
        hspace=hspace,
    )
    return fig


MAX_TICKS = 5
LINE_SAMPLES = 1000
"""Samples a smooth curve of a report figure is drawn with: over one axes at most ~900 pixels
wide, more than one per pixel column, so the curve looks the same as from every sample."""


def thinned(n_samples: int, keep: int = LINE_SAMPLES) -> np.ndarray:
    """Indices of about ``keep`` of ``n_samples`` samples, evenly spread, both ends included (all
    of them when there are fewer).

    >>> thinned(5).tolist(), thinned(11, keep=3).tolist()
    ([0, 1, 2, 3, 4], [0, 5, 10])
    """
    if n_samples <= keep:
        return np.arange(n_samples)
    return np.linspace(0, n_samples - 1, keep).round().astype(np.int64)


def png_bytes(fig) -> bytes:
    """A figure as PNG bytes, byte-for-byte deterministic (no dates or software versions).
    zlib level 1: the same pixels in a tenth of the default level's encoding time, ~10 % larger.
    Axes that place their ticks automatically get at most about ``MAX_TICKS`` per axis: matplotlib
    builds each tick from five artists, the largest part of drawing a figure, and a long axis
    otherwise gets up to ten."""
    from matplotlib.ticker import AutoLocator

    for ax in fig.axes:
        if ax.name == "rectilinear":
            for axis in (ax.xaxis, ax.yaxis):
                if type(axis.get_major_locator()) is AutoLocator:
                    axis.get_major_locator().set_params(nbins=MAX_TICKS)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", metadata={"Software": None}, pil_kwargs={"compress_level": 1})
    return buffer.getvalue()
