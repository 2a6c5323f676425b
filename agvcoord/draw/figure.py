"""What every picture shares: the Agg figure, its layout and saving, colours, labels, limits.

Figures are made with ``Figure`` and an Agg canvas directly, never through matplotlib's
state machine: nothing is registered in its list of open figures and the process's backend
is left as it was, so the pictures draw headless and in a notebook alike, and a figure is
freed when it is no longer referenced. :func:`save_figure` is the one function that writes a
figure to a file.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerTuple

from agvcoord.io.disk import write_atomic

#: Above this many segments the roadmap's lines are rasterised inside an SVG.
RASTER_LIMIT = 5000
#: Characters of an id that a picture shows; a longer one is cut. matplotlib lays out every
#: character, and a 100,000-character AGV id took minutes to draw.
MAX_LABEL = 40

#: Qualitative sector colours: tab10 without its red (kept for centres and collision sets)
#: and its grey (kept for segments outside every sector).
SECTOR_COLOURS = tuple(matplotlib.colormaps["tab10"](k) for k in range(10) if k not in (3, 7))
#: AGV colours, in snapshot order.
AGV_COLOURS = tuple(matplotlib.colormaps["tab10"](k) for k in range(10))
SPEED_CMAP = "viridis"
GREY = "0.6"
LIGHT_GREY = "0.85"

_SUFFIXES = {".png": "png", ".svg": "svg"}


def new_figure(
    size: tuple[float, float], dpi: float, layout: Literal["constrained"] | None = "constrained"
) -> Figure:
    """A figure of ``size`` [in] with its own Agg canvas, laid out by ``layout``."""
    fig = Figure(figsize=size, dpi=dpi, layout=layout)
    FigureCanvasAgg(fig)
    return fig


@contextlib.contextmanager
def missing_glyphs_unsaid() -> Iterator[None]:
    """Silence matplotlib's "Glyph N missing from font(s)" warnings meanwhile.

    An id in a script the bundled font lacks (Japanese, Fraktur) is drawn as boxes; the
    warning, one per character and draw, told the person on stderr nothing they could act on.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", r"Glyph \d+ .*missing from font", UserWarning)
        yield


def settled(fig: Figure) -> Figure:
    """Lay the figure out once and keep that layout.

    Constrained layout starts from the positions of the last draw and, with equal-aspect
    axes, does not settle: left on, every save would move the axes a little, and the same
    figure would not give the same SVG twice.
    """
    with missing_glyphs_unsaid():
        fig.draw_without_rendering()
    fig.set_layout_engine("none")
    return fig


def save_figure(fig: Figure, path: Path) -> Path:
    """Write a figure as PNG or SVG, by the suffix of ``path``, atomically.

    The same figure gives the same bytes: SVG is written without a date and with a fixed
    hash salt for its element ids.

    Raises
    ------
    ValueError
        When the suffix is neither ``.png`` nor ``.svg``.
    agvcoord.errors.AgvcoordError
        When the file cannot be written.
    """
    path = Path(path)
    fmt = _SUFFIXES.get(path.suffix.lower())
    if fmt is None:
        raise ValueError(
            f"{path}: cannot tell the picture format from {path.suffix or 'no suffix'!r}; "
            "name the file .png or .svg"
        )
    buffer = io.BytesIO()
    metadata = {"Date": None} if fmt == "svg" else None
    with matplotlib.rc_context({"svg.hashsalt": "agvcoord"}), missing_glyphs_unsaid():
        fig.savefig(buffer, format=fmt, metadata=metadata)
    write_atomic(path, buffer.getvalue())
    return path


def line_width(n: int) -> float:
    """Line width [pt] for a map of ``n`` segments: thinner as the map fills up."""
    return float(np.clip(1.6 * np.sqrt(200.0 / max(n, 1)), 0.15, 1.6))


def map_figure(lines: Sequence[np.ndarray], extra_width: float = 0.0) -> tuple[Figure, Axes]:
    """A figure sized to the map's aspect, larger for larger maps."""
    lo, hi = bounds(lines)
    w, h = max(hi[0] - lo[0], 1e-9), max(hi[1] - lo[1], 1e-9)
    width = float(np.clip(6.0 + np.sqrt(len(lines)) / 10.0, 7.0, 16.0))
    height = float(np.clip(width * h / w, 4.0, 16.0)) + 0.8
    fig = new_figure((width + extra_width, height), dpi=120 if len(lines) <= RASTER_LIMIT else 150)
    ax = fig.add_subplot()
    pad = 0.03 * max(w, h)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    return fig, ax


def bounds(lines: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The lower-left and upper-right corners of the points of ``lines`` [m]."""
    pts = np.concatenate(list(lines)) if lines else np.zeros((1, 2))
    return pts.min(axis=0), pts.max(axis=0)


def map_axes(ax: Axes) -> None:
    """Axes of a map: equal scales, in metres."""
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def count(n: int, word: str) -> str:
    """``n`` and ``word``, in the plural unless ``n`` is 1."""
    return f"{n} {word}" + ("" if n == 1 else "s")


def label(text: str) -> str:
    """An id as a picture shows it: cut to :data:`MAX_LABEL` characters, and its dollar signs
    escaped, so that matplotlib never reads part of an id as mathtext (``a$b$`` or ``\\b``
    made the label unparsable)."""
    if len(text) > MAX_LABEL:
        text = text[: MAX_LABEL - 1] + "…"
    return text.replace("$", r"\$")


def figure_legend(
    fig: Figure, handles: list[Any], labels: Mapping[int, str], **kwargs: Any
) -> None:
    """A figure legend whose tuple entries (several swatches in one) are labelled from ``labels``."""
    texts = [labels.get(i) or h.get_label() for i, h in enumerate(handles)]
    fig.legend(handles, texts, handler_map={tuple: HandlerTuple(ndivide=None)}, **kwargs)
