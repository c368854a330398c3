"""Shared helpers of the figure functions: notebook set-up, the label palette, overlays, titles,
layout, saving and tables.

Every figure function in :mod:`zisvfm_lite.viz` returns a matplotlib ``Figure`` and prints
nothing that can vary between runs (no timings, paths or addresses), so the notebooks'
text outputs are stable under ``pytest --nbval``.
"""
from __future__ import annotations

import html
import random
import re
import textwrap
from pathlib import Path

import cv2
import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.layout_engine import ConstrainedLayoutEngine
from skimage.segmentation import find_boundaries
from threadpoolctl import threadpool_limits

from ..validation import as_mask_stack, as_rgb_image
from .style import FIGURE_DPI, MAX_FIGURE_WIDTH_IN, MIN_FONT_PT, apply_style, stable_format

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


def setup_notebook(seed: int = 0, output_dir=None, threads: int = 1, dpi: int = FIGURE_DPI) -> "FigureSaver":
    """Make a notebook's run reproducible and return the :class:`FigureSaver` for ``output_dir``.

    Seeds Python's, NumPy's and torch's generators with ``seed``, fixes OpenCV's, torch's and
    BLAS's thread counts to ``threads`` (parallel reductions may otherwise round differently from run
    to run) and sets the kit's figure style (:func:`~zisvfm_lite.viz.style.apply_style`).

    Parameters
    ----------
    seed : int, default 0
        Seed of Python's, NumPy's and torch's random generators.
    output_dir : str or pathlib.Path, optional
        Folder the returned saver writes figures to (None or "": figures are not saved).
    threads : int, default 1
        Thread count of OpenCV, torch and BLAS.
    dpi : int, default FIGURE_DPI
        Layout resolution passed to :func:`~zisvfm_lite.viz.style.apply_style`.

    Returns
    -------
    FigureSaver
        The saver for ``output_dir``.
    """
    random.seed(int(seed))
    np.random.seed(int(seed))
    torch.manual_seed(int(seed))
    cv2.setNumThreads(int(threads))
    torch.set_num_threads(int(threads))
    threadpool_limits(int(threads))
    apply_style(dpi)
    np.set_printoptions(precision=3, suppress=True)
    return FigureSaver(output_dir)


class FigureSaver:
    """Saves figures as ``<output_dir>/<name>.png``; does nothing when ``output_dir`` is None/empty.

    The notebooks receive ``output_dir`` from their ``parameters`` cell (``./kit run`` sets
    it to ``runs/.../figures/<notebook>``). ``saved`` lists the files written so far.

    Parameters
    ----------
    output_dir : str or pathlib.Path, optional
        Where the figures go.
    """

    def __init__(self, output_dir=None):
        self.output_dir = Path(output_dir) if output_dir not in (None, "") else None
        self.saved: list[Path] = []

    def save(self, fig, name: str) -> None:
        """Write ``fig`` to ``<output_dir>/<name>.png`` (``name`` may only hold [A-Za-z0-9_.-]).

        Parameters
        ----------
        fig : matplotlib.figure.Figure
            The figure to save (``bbox_inches="tight"``, at the style's ``savefig.dpi``).
        name : str
            File stem of letters, digits, ``_``, ``.`` and ``-``.

        Raises
        ------
        ValueError
            If ``name`` holds any other character.
        """
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", str(name)):
            raise ValueError(f"name: expected a file stem of letters, digits, '_', '.', '-', got {name!r}")
        if self.output_dir is None:
            return
        self.output_dir.mkdir(parents=True, exist_ok=True)
        path = self.output_dir / f"{name}.png"
        fig.savefig(path, bbox_inches="tight")
        self.saved.append(path)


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
    if isinstance(source, (bool, np.bool_)):
        return STANDIN_TAG if source else FOUNDATION_TAG
    if hasattr(source, "is_standin"):
        return STANDIN_TAG if source.is_standin else FOUNDATION_TAG
    raise TypeError(f"source: expected a result, pipeline, Backends or bool, got {type(source).__name__}")


def titled(text: str, source=None) -> str:
    r"""``text`` and, on a line of its own, the backend tag of ``source``.

    Parameters
    ----------
    text : str
        The title.
    source : object or bool, optional
        What :func:`backend_tag` accepts; no tag when None.

    Returns
    -------
    str
        ``text``, or ``text + "\n" + backend_tag(source)``.
    """
    return text if source is None else f"{text}\n{backend_tag(source)}"


def instance_colors(n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) float RGB colours in [0, 1] for instances 1..n: :data:`LABEL_PALETTE`, then the
    palette again with a small deterministic jitter (so label 21 is not label 1's colour).

    Parameters
    ----------
    n : int
        Number of colours, >= 0.
    seed : int, default 0
        Seed of the jitter of the repeats.

    Returns
    -------
    numpy.ndarray of float64, shape (n, 3)
        Entry i is the colour of instance i + 1.

    Raises
    ------
    ValueError
        If ``n`` is not a whole number >= 0.
    """
    if int(n) != n or n < 0:
        raise ValueError(f"n: expected a whole number >= 0, got {n!r}")
    base = LABEL_PALETTE / 255.0
    rng = np.random.default_rng(seed)
    reps = [base] + [np.clip(base + rng.uniform(-0.15, 0.15, base.shape), 0, 1)
                     for _ in range(int(np.ceil(int(n) / len(base))) - 1)]
    return np.concatenate(reps)[:int(n)]


def overlay_masks(image, masks, alpha: float = 0.55, colors=None, outline: bool = True,
                  dim: float = 0.0) -> np.ndarray:
    """RGB image (H, W, 3) uint8 with every mask of (M, H, W) tinted in its colour.

    Overlapping masks are painted in order (later on top).

    Parameters
    ----------
    image : array_like, shape (H, W, 3) uint8 or (H, W)
        The picture; a 2-D image (e.g. depth) is shown as grey, stretched to 0..255 unless uint8.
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
    rgb = np.asarray(image)
    if rgb.ndim == 2:
        if rgb.dtype != np.uint8:
            lo, hi = float(rgb.min()), float(rgb.max())
            rgb = ((rgb - lo) / (hi - lo if hi > lo else 1.0) * 255).astype(np.uint8)
        rgb = np.repeat(rgb[..., None], 3, axis=2)
    rgb = as_rgb_image(rgb, "image")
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
    ids = np.unique(np.asarray(labels))
    ids = ids[ids > 0]
    palette = instance_colors(int(ids.max(initial=0)))
    out = {int(i): palette[int(i) - 1] for i in ids}
    out.update({int(k): np.asarray(v, float) for k, v in (colors or {}).items() if int(k) in out})
    return out


def overlay_labels(image, labels, alpha: float = 0.55, outline: bool = True, colors: dict | None = None) -> np.ndarray:
    """Overlay an instance label map (0 = background) on an image, one colour per label.

    Parameters
    ----------
    image : array_like, shape (H, W, 3) uint8 or (H, W)
        The picture (see :func:`overlay_masks`).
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
    labels = np.asarray(labels)
    table = label_colors(labels, colors)
    ids = np.array(sorted(table), dtype=labels.dtype)
    return overlay_masks(image, labels[None] == ids[:, None, None], alpha=alpha, outline=outline,
                         colors=[table[int(i)] for i in ids] or None)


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
    labels = np.asarray(labels)
    lut = np.zeros((int(labels.max(initial=0)) + 1, 3))
    lut[1:] = instance_colors(len(lut) - 1)
    for label, colour in label_colors(labels, colors).items():
        lut[label] = colour
    return (lut * 255 + 0.5).astype(np.uint8)[labels]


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


def depth_colorbar(ax, depth, cmap: str = "viridis", label: str = "depth (mm)"):
    """The colour bar of a depth map coloured between the 1st and 99th percentile of its measured
    pixels (``colorize_depth``'s default range).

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
    depth = np.asarray(depth, np.float64)
    near, far = np.percentile(depth[depth > 0], (1, 99)) if (depth > 0).any() else (0.0, 1.0)
    return colorbar(ax, ScalarMappable(Normalize(near, max(far, near + 1e-6)), cmap), label)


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


def image_grid(n: int, ncols: int, cell: float = 2.4, aspect: float = 0.75, title_lines: int = 1):
    """A figure with ``n`` image axes in ``ncols`` columns (unused cells hidden), at most
    ``MAX_FIGURE_WIDTH_IN`` wide; each row leaves room for ``title_lines`` lines of title.

    Parameters
    ----------
    n : int
        Number of image axes.
    ncols : int
        Number of columns (clipped to 1..n).
    cell : float, default 2.4
        Width of one cell in inches (reduced to fit ``MAX_FIGURE_WIDTH_IN``).
    aspect : float, default 0.75
        Height / width of an image cell.
    title_lines : int, default 1
        Lines of axes title each row leaves room for.

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure; all axes are switched off.
    axes : numpy.ndarray of matplotlib.axes.Axes, shape (n,)
        The first ``n`` axes, row by row.
    """
    ncols = max(1, min(int(ncols), max(n, 1)))
    nrows = max(1, int(np.ceil(n / ncols)))
    cell = min(float(cell), MAX_FIGURE_WIDTH_IN / ncols)
    title_in = title_lines * 1.5 * (MIN_FONT_PT + 1) / 72.0
    fig, axes = subplots(nrows, ncols, figsize=(cell * ncols, (cell * aspect + title_in) * nrows + 0.8),
                             squeeze=False)
    hide_axes(axes)
    return fig, axes.ravel()[:n]


def hide_axes(axes) -> None:
    """Switch off ticks and frames of one axis or an array of axes.

    Parameters
    ----------
    axes : matplotlib.axes.Axes or array_like of Axes
        The axes to switch off.
    """
    for ax in np.atleast_1d(axes).ravel():
        ax.set_axis_off()


def finish(fig, pad: float = 0.04):
    """Lay out ``fig`` for the lessons: constrained layout, with every title wrapped to its width.

    Constrained layout keeps the figure title, the panel titles and the colour bars apart; the
    titles are wrapped to the widths of a first layout pass, so none runs into its neighbour.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure, changed in place.
    pad : float, default 0.04
        Padding around each panel, in inches.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig`` itself.
    """
    if not isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine):
        fig.set_layout_engine("constrained")
    fig.get_layout_engine().set(w_pad=pad, h_pad=pad)
    fig.get_layout_engine().execute(fig)
    for ax in fig.axes:
        width = ax.get_position().width * fig.get_figwidth() * fig.dpi
        for loc, text in (("center", ax.title), ("left", ax._left_title), ("right", ax._right_title)):
            if text.get_text():
                ax.set_title(_wrap(text.get_text(), width, text.get_fontsize() * fig.dpi / 72.0), loc=loc)
    if fig._suptitle is not None and fig._suptitle.get_text():
        fig._suptitle.set_text(_wrap(fig._suptitle.get_text(), 0.96 * fig.get_figwidth() * fig.dpi,
                                     fig._suptitle.get_fontsize() * fig.dpi / 72.0))
    return fig


def _wrap(text: str, width_px: float, font_px: float) -> str:
    chars = max(12, int(width_px / (0.56 * font_px)))   # 0.56 em: a generous mean glyph width of DejaVu Sans
    return "\n".join(textwrap.fill(line, chars) if len(line) > chars else line for line in text.split("\n"))


def format_table(rows, columns, header=None, digits: int = 3, index: str | None = None) -> str:
    """A plain-text table: ``rows`` are dicts (or sequences), ``columns`` the keys to show.

    Floats are rounded to ``digits`` decimals (stable text for ``nbval``); numeric columns are
    right-aligned, text columns left-aligned.

    Parameters
    ----------
    rows : iterable of dict or sequence
        One entry per row; a sequence holds the cells in column order (``index`` first).
    columns : sequence of str
        The keys to show.
    header : sequence of str, optional
        Column titles (default: ``columns``).
    digits : int, default 3
        Decimals of float cells.
    index : str, optional
        Key of a first column (titled by the key itself).

    Returns
    -------
    str
        The table: a header line, a rule of dashes, one line per row.
    """
    cols = ([index] if index else []) + list(columns)
    heads = [str(h) for h in ([index] if index else []) + list(header or columns)]
    cells, numeric = _cells(rows, cols, digits)
    widths = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(heads)]
    lines = [heads, ["-" * w for w in widths]] + cells
    return "\n".join("  ".join(v.rjust(w) if num else v.ljust(w) for v, w, num in zip(line, widths, numeric)).rstrip()
                     for line in lines)


def _cells(rows, columns, digits: int):
    """The formatted cells of ``rows`` and, per column, whether it holds numbers only."""
    raw = [[row.get(c, "-") for c in columns] if isinstance(row, dict) else list(row) for row in rows]
    numeric = [bool(raw) and all(_is_number(r[i]) or r[i] in ("", "-", None) for r in raw) for i in range(len(columns))]
    return [[_fmt(v, digits) for v in values] for values in raw], numeric


def _fmt(value, digits: int) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return stable_format(value, digits)
    return "-" if value is None else str(value)


def _is_number(value) -> bool:
    try:                                        # a cell formatted already, e.g. "90.4" or "+1.2", counts
        float(value)
    except (TypeError, ValueError):
        return False
    return not isinstance(value, (bool, np.bool_))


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
        Decimals of float cells (:func:`~zisvfm_lite.viz.style.stable_format`).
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
        text = format_table(self.rows, self.columns[1:], index=self.columns[0], digits=self.digits)
        return "\n".join([text] + [textwrap.fill(n, MAX_LINE_CHARS, break_on_hyphens=False) for n in self.notes])

    __str__ = __repr__
