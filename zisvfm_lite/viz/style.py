"""One figure style for every lesson: resolution, font sizes and widths chosen so that every text
is readable at 100 % zoom in JupyterLab, and the one helper that formats printed numbers.

At :data:`FIGURE_DPI` = 100 dots per inch a font of :data:`MIN_FONT_PT` = 10 pt is
10 / 72 * 100 = 13.9 px high (capitals about 10 px); figures are at most
:data:`MAX_FIGURE_WIDTH_IN` = 9.6 in (960 px) wide so that JupyterLab's output area, which scales
wider images down, shows them at their own size on a 1280 px wide screen.
"""
from __future__ import annotations

import math

#: Inline (and saved) figure resolution, dots per inch.
FIGURE_DPI = 100
#: The smallest font any figure of the kit uses, in points (ticks, legends, footnotes).
MIN_FONT_PT = 10
#: The widest figure, in inches (960 px at FIGURE_DPI).
MAX_FIGURE_WIDTH_IN = 9.6
#: The smallest text height the style guarantees, in pixels at 100 % zoom: the font size in pixels.
MIN_TEXT_PX = 10


def figure_style(dpi: int = FIGURE_DPI) -> dict:
    """The matplotlib settings of every lesson figure (``matplotlib.rcParams`` keys).

    Parameters
    ----------
    dpi : int, default FIGURE_DPI
        Figure resolution; fonts are chosen so that ``MIN_FONT_PT`` at this resolution is at
        least ``MIN_TEXT_PX`` pixels.

    Returns
    -------
    dict
        rcParams to ``matplotlib.rcParams.update`` with.
    """
    if not isinstance(dpi, (int, float)) or dpi < 72:
        raise ValueError(f"dpi: expected a resolution >= 72, got {dpi!r}")
    return {
        "figure.dpi": dpi, "savefig.dpi": dpi, "font.size": MIN_FONT_PT, "axes.titlesize": 11,
        "axes.labelsize": MIN_FONT_PT, "xtick.labelsize": MIN_FONT_PT, "ytick.labelsize": MIN_FONT_PT,
        "legend.fontsize": MIN_FONT_PT, "legend.title_fontsize": MIN_FONT_PT, "figure.titlesize": 12,
        "image.interpolation": "nearest", "figure.max_open_warning": 0, "axes.titlepad": 4.0,
    }


def apply_style(dpi: int = FIGURE_DPI) -> None:
    """Set :func:`figure_style` in ``matplotlib.rcParams``.

    The notebooks call it through ``setup_notebook``.

    Parameters
    ----------
    dpi : int, default FIGURE_DPI
        Figure resolution, >= 72.

    Raises
    ------
    ValueError
        If ``dpi`` is not a number >= 72.
    """
    import matplotlib

    matplotlib.rcParams.update(figure_style(dpi))


def text_sizes_px(fig) -> list[tuple[str, float]]:
    """Every visible, non-empty text of ``fig`` with its font size in pixels at the figure's dpi.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A drawn figure (titles, labels, tick labels, legends and annotations are all found).

    Returns
    -------
    list of (str, float)
        ``(text, font size in px)`` pairs.
    """
    from matplotlib.text import Text

    fig.canvas.draw()
    return [(t.get_text(), t.get_fontsize() * fig.dpi / 72.0) for t in fig.findobj(Text)
            if t.get_visible() and t.get_text().strip() and _axes_visible(t)]


def _axes_visible(text) -> bool:
    axes = text.axes
    return axes is None or axes.get_visible() and (axes.axison or text in axes.texts or text in
                                                   (axes.title, axes._left_title, axes._right_title))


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
    """
    if not isinstance(digits, int) or digits < 0:
        raise ValueError(f"digits: expected a whole number >= 0, got {digits!r}")
    number = float(value) * float(scale)
    if math.isnan(number):
        return "nan"
    text = f"{number:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def rounding_margin(value, digits: int = 1, scale: float = 1.0) -> float:
    """How far ``value * scale`` lies from the nearest rounding boundary of :func:`stable_format`.

    The margin is in units of its last printed digit (0 = on a boundary, 0.5 = as far as
    possible). A printed digit is stable against a numerical change ``e`` when the margin exceeds
    ``e / 10**-digits``; the tests use this to check that the lessons' printed values do not sit
    on a knife edge.

    Parameters
    ----------
    value : float or int
        The number.
    digits : int, default 1
        Decimals that :func:`stable_format` keeps.
    scale : float, default 1.0
        Factor applied first (100 for a fraction printed as a percentage).

    Returns
    -------
    float
        The margin, in [0, 0.5].
    """
    number = float(value) * float(scale) * 10 ** int(digits)
    return abs(abs(number - math.floor(number)) - 0.5)
