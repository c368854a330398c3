"""One figure style for every lesson: sizes, fonts, layout and sharp inline pictures, and the one
helper that formats printed numbers.

Figures are laid out at :data:`FIGURE_DPI` = 100 dots per inch: a font of :data:`MIN_FONT_PT` =
10 pt is 10 / 72 * 100 = 13.9 px high, and a figure is at most :data:`MAX_FIGURE_WIDTH_IN` =
9.6 in (960 px) wide, so JupyterLab shows it at its own size on a 1280 px wide screen. In a
notebook, :func:`apply_style` makes the inline pictures :data:`HIDPI_SCALE` times as dense
(sharp on high-DPI screens, shown at the same size) and quantizes them to 256 colours, so that
the lessons' saved outputs stay small (PNG only, never JPEG: label maps keep sharp edges).
"""
from __future__ import annotations

import base64
import io
import math

import matplotlib
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

#: Layout resolution of every figure, dots per inch.
FIGURE_DPI = 100
#: Pixel density of the inline and saved pictures, relative to FIGURE_DPI.
HIDPI_SCALE = 2
#: The smallest font any figure of the kit uses, in points (ticks, legends, footnotes).
MIN_FONT_PT = 10
#: The widest figure, in inches (960 px at FIGURE_DPI).
MAX_FIGURE_WIDTH_IN = 9.6
#: The smallest text height the style guarantees, in pixels at 100 % zoom.
MIN_TEXT_PX = 10


def figure_style(dpi: int = FIGURE_DPI) -> dict:
    """The matplotlib settings of every lesson figure (``matplotlib.rcParams`` keys).

    Constrained layout keeps titles, the figure title and colour bars apart; saved files are
    :data:`HIDPI_SCALE` times denser than the layout.

    Parameters
    ----------
    dpi : int, default FIGURE_DPI
        Layout resolution, >= 72.

    Returns
    -------
    dict
        rcParams to ``matplotlib.rcParams.update`` with.

    Raises
    ------
    TypeError
        If ``dpi`` is not a number.
    ValueError
        If ``dpi`` is below 72.
    """
    if isinstance(dpi, bool) or not isinstance(dpi, (int, float)):
        raise TypeError(f"dpi: expected a number, got {type(dpi).__name__}")
    if dpi < 72:
        raise ValueError(f"dpi: expected a resolution >= 72, got {dpi!r}")
    return {
        "figure.dpi": dpi, "savefig.dpi": HIDPI_SCALE * dpi, "font.size": MIN_FONT_PT, "axes.titlesize": 11,
        "axes.labelsize": MIN_FONT_PT, "xtick.labelsize": MIN_FONT_PT, "ytick.labelsize": MIN_FONT_PT,
        "legend.fontsize": MIN_FONT_PT, "legend.title_fontsize": MIN_FONT_PT, "figure.titlesize": 12,
        "image.interpolation": "nearest", "figure.max_open_warning": 0, "axes.titlepad": 4.0,
        "figure.constrained_layout.use": True,
    }


def apply_style(dpi: int = FIGURE_DPI) -> None:
    """Set :func:`figure_style` in ``matplotlib.rcParams`` and, in IPython, draw figures with :func:`hidpi_png`.

    The notebooks call it through ``setup_notebook``.

    Parameters
    ----------
    dpi : int, default FIGURE_DPI
        Layout resolution, >= 72.
    """
    matplotlib.rcParams.update(figure_style(dpi))
    try:
        from IPython import get_ipython    # optional: only a notebook has a display to format for
    except ImportError:                     # pragma: no cover - IPython comes with the lessons' extra
        return
    shell = get_ipython()
    if shell is not None and hasattr(shell, "display_formatter"):
        plt.switch_backend(plt.get_backend())   # loads the inline backend, which sets its own formatter, first
        shell.display_formatter.formatters["image/png"].for_type(Figure, hidpi_png)


def hidpi_png(fig, scale: int = HIDPI_SCALE, colours: int = 256):
    """A figure as a dense, palette-compressed PNG with its display size, for IPython's ``image/png``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    scale : int, default HIDPI_SCALE
        Pixels per layout pixel.
    colours : int, default 256
        Palette size (fast octree, no dithering: deterministic; at 2x it is smaller than a plain
        100 dpi PNG).

    Returns
    -------
    tuple of (str, dict)
        The base64 PNG and ``{"width", "height"}`` in layout pixels.
    """
    from PIL import Image

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=scale * fig.dpi, bbox_inches="tight", facecolor=fig.get_facecolor())
    image = Image.open(buffer).convert("RGB").quantize(colours, Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    out = io.BytesIO()
    image.save(out, format="png", optimize=True)
    return (base64.b64encode(out.getvalue()).decode("ascii"),
            {"width": image.width // scale, "height": image.height // scale})


def stable_format(value, digits: int = 1, scale: float = 1.0) -> str:
    """``value * scale`` rounded to ``digits`` decimals, the one way the lessons print numbers.

    Round half to even on the decimal value, and never ``-0.0``. Choose ``digits`` so that the
    printed digits cannot move with the CPU's SIMD kernels: metrics from pixel counts to one
    decimal of a percent, values from float32 model outputs (entropies, weights, similarities,
    scores) to two decimals at most, and check their exact values in pytest with a tolerance.

    Parameters
    ----------
    value : float or int
        The number (NaN prints as ``nan``).
    digits : int, default 1
        Decimals to keep, >= 0.
    scale : float, default 1.0
        Factor applied first (100 for a fraction printed as a percentage).

    Returns
    -------
    str
        The formatted number.

    Raises
    ------
    ValueError
        If ``digits`` is not a whole number >= 0.
    """
    if not isinstance(digits, int) or digits < 0:
        raise ValueError(f"digits: expected a whole number >= 0, got {digits!r}")
    number = float(value) * float(scale)
    if math.isnan(number):
        return "nan"
    text = f"{number:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text
