"""Shared helpers of the figure functions: the figure sizes, the label palette, overlays, titles,
layout and tables.

Every figure function in :mod:`zisvfm_lite.viz` returns a matplotlib ``Figure`` and prints
nothing that can vary between runs (no timings, paths or addresses), so the notebooks'
text outputs are stable under ``pytest --nbval``. Figures are laid out at :data:`FIGURE_DPI` =
100 dots per inch: a font of :data:`MIN_FONT_PT` = 10 pt is 10 / 72 * 100 = 13.9 px high, and a
figure is at most :data:`MAX_FIGURE_WIDTH_IN` = 9.6 in (960 px) wide, so JupyterLab shows it at
its own size on a 1280 px wide screen (the style itself is set by
:func:`~zisvfm_lite.viz.interactive.setup_notebook`).
"""

import html
import math
import re
import textwrap

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from skimage.segmentation import find_boundaries

from ..validation import as_mask_stack, as_rgb_image

#: Added to the title of every figure that shows an output of the weight-free stand-ins.
STANDIN_TAG = "[STAND-IN models, not SAM/DINOv2]"
#: Added to figures from the foundation models, so a saved PNG always says which produced it.
FOUNDATION_TAG = "[SAM + DINOv2]"
#: The kit's one palette for instance labels (label k >= 1 gets entry (k - 1) mod 20; 0 is black):
#: twenty colours chosen to be told apart (after Sasha Trubetskoy's "20 distinct colours"), in an
#: order where neighbours differ in hue and lightness.
LABEL_PALETTE = np.array([
    (230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48), (145, 30, 180),
    (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 212), (0, 128, 128), (220, 190, 255),
    (170, 110, 40), (255, 250, 200), (128, 0, 0), (170, 255, 195), (128, 128, 0), (255, 215, 180),
    (0, 0, 128), (128, 128, 128),
], dtype=np.uint8)
#: Longest line of any text viz prints or tabulates (JupyterLab cuts longer ones at 1280 px).
MAX_LINE_CHARS = 100
#: A table cell of a numeric column: a number (also one formatted already, e.g. "+1.2"), "nan", or empty ("", "-").
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|[+-]?(nan|inf)|-?")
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
    text = f"{float(value) * float(scale):.{digits}f}"         # NaN prints as "nan", without a sign
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def backend_tag(source) -> str:
    """The tag for a figure title: :data:`STANDIN_TAG` or :data:`FOUNDATION_TAG`.

    Parameters
    ----------
    source : object or bool
        A ``SegmentationResult``, a ``ZISVFM``, a ``Backends``, anything with an
        ``is_standin`` attribute, or a bool (True = stand-in).

    Returns
    -------
    str
        :data:`STANDIN_TAG` for a stand-in source, else :data:`FOUNDATION_TAG`.

    Raises
    ------
    TypeError
        If ``source`` is neither a bool nor has an ``is_standin`` attribute.
    """
    if not isinstance(source, (bool, np.bool_)) and not hasattr(source, "is_standin"):
        raise TypeError(f"source: expected a result, pipeline, Backends or bool, got {type(source).__name__}")
    return STANDIN_TAG if getattr(source, "is_standin", source) else FOUNDATION_TAG


def titled(text: str, source=None) -> str:
    r"""``text`` and, on a line of its own, the backend tag of ``source``.

    Parameters
    ----------
    text : str
        The title.
    source : object or bool, optional
        Anything :func:`backend_tag` accepts; no tag when None.

    Returns
    -------
    str
        ``text``, or ``text + "\n" + backend_tag(source)``.
    """
    return text if source is None else f"{text}\n{backend_tag(source)}"


def instance_colors(n: int) -> np.ndarray:
    """(n, 3) float RGB colours in [0, 1] for instances 1..n: :data:`LABEL_PALETTE`, then the
    palette again with a small deterministic jitter (so label 21 is not label 1's colour).

    Parameters
    ----------
    n : int
        Number of colours, >= 0.

    Returns
    -------
    numpy.ndarray of float64, shape (n, 3)
        Entry i is the colour of instance i + 1.
    """
    base, rng = LABEL_PALETTE / 255.0, np.random.default_rng(0)
    jittered = [np.clip(base + rng.uniform(-0.15, 0.15, base.shape), 0, 1) for _ in range(math.ceil(n / len(base)) - 1)]
    return np.concatenate([base] + jittered)[:int(n)]


def overlay_masks(image, masks, alpha: float = 0.55, colors=None, outline: bool = True,
                  dim: float = 0.0) -> np.ndarray:
    """RGB image (H, W, 3) uint8 with every mask of (M, H, W) tinted in its colour.

    Overlapping masks are painted in order (later on top).

    Parameters
    ----------
    image : array_like of uint8, shape (H, W, 3)
        The picture (RGB or colorized depth).
    masks : array_like of bool, shape (M, H, W)
        The masks (M may be 0).
    alpha : float, default 0.55
        Opacity of the tint.
    colors : array_like, shape (M, 3), optional
        RGB colours in [0, 1], one per mask (default: :func:`instance_colors`).
    outline : bool, default True
        Draw each mask's border in its full colour.
    dim : float, default 0.0
        How much to darken the image first (0 = not at all, 1 = black).

    Returns
    -------
    numpy.ndarray of uint8, shape (H, W, 3)
        The overlay.
    """
    rgb = as_rgb_image(image, "image")
    m = as_mask_stack(masks, "masks", image_shape=rgb.shape[:2])
    colors = instance_colors(len(m)) if colors is None else np.asarray(colors, float).reshape(-1, 3)
    out = rgb.astype(np.float64) / 255.0 * (1.0 - float(dim))
    for mask, color in zip(m, colors):
        out[mask] = (1 - alpha) * out[mask] + alpha * color
        if outline:
            out[find_boundaries(mask, mode="inner")] = color
    return (np.clip(out, 0, 1) * 255 + 0.5).astype(np.uint8)


def label_colors(labels, colors: dict | None = None) -> dict:
    """``{label id: RGB}`` for the objects of a label map: label k gets palette entry k - 1 (the
    same id has the same colour in every figure), unless ``colors`` gives it one.

    Parameters
    ----------
    labels : array_like of int
        Instance label map (0 = background).
    colors : dict, optional
        ``{label id: RGB}`` overrides; ids not in ``labels`` are ignored.

    Returns
    -------
    dict of int to numpy.ndarray
        RGB colour in [0, 1], shape (3,), of every non-zero label.
    """
    ids = [int(i) for i in np.unique(labels) if i > 0]
    palette = instance_colors(max(ids, default=0))
    out = {i: palette[i - 1] for i in ids}
    out.update({int(k): np.asarray(v, float) for k, v in (colors or {}).items() if int(k) in out})
    return out


def overlay_labels(image, labels, alpha: float = 0.55, outline: bool = True, colors: dict | None = None) -> np.ndarray:
    """Overlay an instance label map (0 = background) on an image, one colour per label.

    Parameters
    ----------
    image : array_like of uint8, shape (H, W, 3)
        The picture.
    labels : array_like of int, shape (H, W)
        Instance label map, 0 = background.
    alpha : float, default 0.55
        Opacity of the tint.
    outline : bool, default True
        Draw each object's border in its full colour.
    colors : dict, optional
        ``{label id: RGB}`` overrides of the palette (see :func:`label_colors`), e.g. from
        ``matched_colors``.

    Returns
    -------
    numpy.ndarray of uint8, shape (H, W, 3)
        The overlay.
    """
    table = label_colors(labels, colors)                  # ids in increasing order
    return overlay_masks(image, np.asarray(labels)[None] == np.array(list(table), int)[:, None, None], alpha=alpha,
                         outline=outline, colors=list(table.values()) or None)


def label_image(labels, colors: dict | None = None) -> np.ndarray:
    """Colour picture (H, W, 3) uint8 of a label map: black background, one colour per object.

    Parameters
    ----------
    labels : array_like of int, shape (H, W)
        Instance label map, 0 = background.
    colors : dict, optional
        ``{label id: RGB}`` overrides of the palette (see :func:`label_colors`).

    Returns
    -------
    numpy.ndarray of uint8, shape (H, W, 3)
        The picture.
    """
    black = np.zeros(np.shape(labels) + (3,), np.uint8)
    return overlay_labels(black, labels, alpha=1.0, outline=False, colors=colors)


def colorbar(ax, image, label: str):
    """A slim colour bar with units beside an image-valued panel.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    image : matplotlib.cm.ScalarMappable
        What it shows (an ``AxesImage``).
    label : str
        The quantity and its unit, e.g. ``"depth (mm)"``.

    Returns
    -------
    matplotlib.colorbar.Colorbar
        The colour bar.
    """
    return ax.figure.colorbar(image, ax=ax, fraction=0.046, pad=0.02, label=label)


def depth_range(depth) -> tuple[float, float]:
    """The 1st and 99th percentile of a depth map's measured pixels (``colorize_depth``'s default range).

    Parameters
    ----------
    depth : array_like, shape (H, W)
        Depth in millimetres, 0 = hole.

    Returns
    -------
    tuple of float
        ``(near, far)``, far > near; (0, 1) when every pixel is a hole.
    """
    valid = np.asarray(depth, np.float64)[np.asarray(depth) > 0]
    near, far = np.percentile(valid, (1, 99)) if valid.size else (0.0, 1.0)
    return float(near), max(float(far), float(near) + 1e-6)


def depth_colorbar(ax, depth, cmap: str = "viridis", label: str = "depth (mm)"):
    """The colour bar of a depth map coloured over its :func:`depth_range`.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel showing the coloured depth.
    depth : array_like, shape (H, W)
        Depth in millimetres, 0 = hole.
    cmap : str, default "viridis"
        The colormap the depth was coloured with.
    label : str, default "depth (mm)"
        The colour bar's label.

    Returns
    -------
    matplotlib.colorbar.Colorbar
        The colour bar.
    """
    return colorbar(ax, ScalarMappable(Normalize(*depth_range(depth)), cmap), label)


def subplots(*args, **kwargs):
    """``matplotlib.pyplot.subplots`` with constrained layout, the lessons' layout (also outside
    :func:`setup_notebook`: colour bars made without it cannot be laid out later).

    Parameters
    ----------
    *args, **kwargs
        As ``matplotlib.pyplot.subplots`` takes them.

    Returns
    -------
    tuple
        ``(figure, axes)``.
    """
    return plt.subplots(*args, layout="constrained", **kwargs)


def grid_size(n: int, ncols: int, cell: float = 2.4, title_lines: int = 1):
    """The grid and figure size of ``n`` 4:3 image panels in ``ncols`` columns, at most
    ``MAX_FIGURE_WIDTH_IN`` wide; each row leaves room for ``title_lines`` lines of title.

    Parameters
    ----------
    n : int
        Number of panels, >= 1.
    ncols : int
        Number of columns (clipped to 1..n).
    cell : float, default 2.4
        Width of one cell in inches (reduced to fit ``MAX_FIGURE_WIDTH_IN``).
    title_lines : int, default 1
        Lines of axes title each row leaves room for.

    Returns
    -------
    grid : tuple of int
        ``(rows, columns)``.
    figsize : tuple of float
        Width and height in inches.
    """
    ncols = max(1, min(int(ncols), n))
    cell = min(float(cell), MAX_FIGURE_WIDTH_IN / ncols)
    title_in = title_lines * 1.5 * (MIN_FONT_PT + 1) / 72.0
    return (math.ceil(n / ncols), ncols), (cell * ncols, (cell * 0.75 + title_in) * math.ceil(n / ncols) + 0.8)


def panels(entries, grid=None, figsize=(9.6, 3.4), title: str | None = None):
    """A figure of image panels with their axes off, filled row by row: the lessons' usual figure.

    Parameters
    ----------
    entries : list
        One per cell: ``(title, image)``, ``(title, image, options)`` or None (an empty cell).
        ``options`` go to ``imshow``, except ``label``, which adds a colour bar with that label;
        an ``image`` that is a string is written in the middle of the panel instead.
    grid : tuple of int, optional
        ``(rows, columns)``; default one row.
    figsize : tuple of float, default (9.6, 3.4)
        Width and height in inches.
    title : str, optional
        The figure title.

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure (not yet laid out: draw on it, then :func:`finish` it).
    axes : numpy.ndarray of matplotlib.axes.Axes
        The axes of the entries, row by row.
    """
    fig, axes = subplots(*(grid or (1, len(entries))), figsize=figsize, squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    for ax, (name, image, *options) in ((ax, e) for ax, e in zip(axes.ravel(), entries) if e is not None):
        ax.set_title(name)
        if isinstance(image, str):
            ax.text(0.5, 0.5, image, ha="center", va="center", transform=ax.transAxes)
            continue
        options = dict(*options)
        label = options.pop("label", None)
        drawn = ax.imshow(image, **options)
        if label:
            colorbar(ax, drawn, label)
    if title:
        fig.suptitle(title)
    return fig, axes.ravel()[:len(entries)]


def note_figure(text: str):
    """A small figure that only says ``text`` (what a figure shows when it has nothing to draw).

    Parameters
    ----------
    text : str
        The sentence.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    return panels([("", text)], figsize=(5, 1.2))[0]


def finish(fig):
    """Lay out ``fig`` for the lessons: constrained layout, with every title wrapped to its width.

    Constrained layout keeps the figure title, the panel titles and the colour bars apart; the
    titles are wrapped to the widths of a first layout pass, so none runs into its neighbour.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure, changed in place.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig`` itself.
    """
    fig.set_layout_engine("constrained", w_pad=0.04, h_pad=0.04)
    fig.get_layout_engine().execute(fig)
    for ax in fig.axes:
        _wrap(ax.title, ax.get_position().width * fig.get_figwidth() * fig.dpi, fig.dpi)
    if fig._suptitle is not None:
        _wrap(fig._suptitle, 0.96 * fig.get_figwidth() * fig.dpi, fig.dpi)
    return fig


def _wrap(text, width_px: float, dpi: float) -> None:
    """Wrap a matplotlib ``Text`` in place to lines that fit ``width_px``."""
    chars = max(12, int(width_px / (0.56 * text.get_fontsize() * dpi / 72.0)))  # 0.56 em: DejaVu's mean glyph width
    text.set_text("\n".join(textwrap.fill(line, chars) for line in text.get_text().split("\n")))


def format_table(rows, columns, digits: int = 3, index: str | None = None) -> str:
    """A plain-text table: ``rows`` are dicts (or sequences), ``columns`` the keys to show.

    Floats are rounded to ``digits`` decimals (stable text for ``nbval``); numeric columns are
    right-aligned, text columns left-aligned.

    Parameters
    ----------
    rows : iterable of dict or sequence
        One entry per row; a sequence holds the cells in column order (``index`` first).
    columns : sequence of str
        The keys to show.
    digits : int, default 3
        Decimals of float cells.
    index : str, optional
        Key of a first column (titled by the key itself).

    Returns
    -------
    str
        The table: a header line, a rule of dashes, one line per row.
    """
    heads = ([index] if index else []) + list(columns)
    cells, numeric = _cells(rows, heads, digits)
    widths = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(heads)]
    return "\n".join("  ".join(v.rjust(w) if num else v.ljust(w) for v, w, num in zip(line, widths, numeric)).rstrip()
                     for line in [heads, ["-" * w for w in widths]] + cells)


def _cells(rows, columns, digits: int):
    """The formatted cells of ``rows`` and, per column, whether it holds numbers only."""
    cells = [[_fmt(v, digits) for v in ([row.get(c, "-") for c in columns] if isinstance(row, dict) else row)]
             for row in rows]
    numeric = [bool(cells) and all(_NUMBER.fullmatch(r[i]) for r in cells) for i in range(len(columns))]
    return cells, numeric


def _fmt(value, digits: int) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (float, np.floating)):
        return stable_format(value, digits)
    return "-" if value is None else str(value)


class RichTable:
    """A table that JupyterLab renders as HTML (``_repr_html_``) and whose plain text (``str``,
    ``repr`` and the ``text/plain`` that nbval compares) is the same table as aligned text.

    Parameters
    ----------
    rows : list of dict
        One dict per row (a missing cell prints as ``-``).
    columns : list of str
        The keys to show, in order; the first is the row label.
    digits : int, default 1
        Decimals of float cells (:func:`stable_format`).
    notes : list of str
        Lines shown once under the table.
    """

    def __init__(self, rows, columns, digits: int = 1, notes=()):
        self.rows, self.columns, self.digits = list(rows), list(columns), int(digits)
        self.notes = list(dict.fromkeys(n for n in notes if n))   # each note once, in order

    def _repr_html_(self) -> str:
        cells, numeric = _cells(self.rows, self.columns, self.digits)
        numeric[0] = False

        def row(values, tag):
            return "<tr>" + "".join(f'<{tag} style="text-align:{"right" if n else "left"}">{html.escape(v)}</{tag}>'
                                    for v, n in zip(values, numeric)) + "</tr>"

        notes = "".join(f"<p><em>{html.escape(n)}</em></p>" for n in self.notes)
        return "<table>" + row(self.columns, "th") + "".join(row(c, "td") for c in cells) + "</table>" + notes

    def __repr__(self) -> str:
        text = format_table(self.rows, self.columns, digits=self.digits)
        return "\n".join([text] + [textwrap.fill(n, MAX_LINE_CHARS, break_on_hyphens=False) for n in self.notes])

    __str__ = __repr__
