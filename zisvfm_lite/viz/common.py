"""Shared helpers of the figure functions: notebook set-up, colours, overlays, titles, saving.

Every figure function in :mod:`zisvfm_lite.viz` returns a matplotlib ``Figure`` and prints
nothing that can vary between runs (no timings, paths or addresses), so the notebooks'
text outputs are stable under ``pytest --nbval``.
"""
from __future__ import annotations

import random
import re
from pathlib import Path

import numpy as np

from ..validation import as_mask_stack, as_rgb_image
from .style import FIGURE_DPI, apply_style, stable_format

#: Added to the title of every figure that shows an output of the weight-free stand-ins.
STANDIN_TAG = "[STAND-IN models, not SAM/DINOv2]"
#: Added to figures from the foundation models, so a saved PNG always says which produced it.
FOUNDATION_TAG = "[SAM + DINOv2]"

#: Default figure resolution (see :mod:`zisvfm_lite.viz.style`: every text >= 10 px at 100 % zoom).
DEFAULT_DPI = FIGURE_DPI


def setup_notebook(seed: int = 0, output_dir=None, threads: int = 1, dpi: int = DEFAULT_DPI) -> "FigureSaver":
    """Make a notebook's run reproducible and return the :class:`FigureSaver` for ``output_dir``.

    Seeds Python's, NumPy's and (when installed) torch's generators with ``seed``, fixes
    OpenCV's, torch's and (with threadpoolctl) BLAS's thread counts to ``threads`` (parallel
    reductions may otherwise round differently from run to run), and sets the kit's figure style
    (:func:`zisvfm_lite.viz.style.apply_style`: ``dpi``, fonts) so figures look the same headless
    and interactive. Prints nothing.

    Parameters
    ----------
    seed : int, default 0
        Seed of Python's, NumPy's and torch's random generators.
    output_dir : str or pathlib.Path, optional
        Folder the returned saver writes figures to (None or "": figures are not saved).
    threads : int, default 1
        Thread count of OpenCV, torch and BLAS.
    dpi : int, default DEFAULT_DPI
        Figure resolution passed to :func:`~zisvfm_lite.viz.style.apply_style`.

    Returns
    -------
    FigureSaver
        The saver for ``output_dir``.
    """
    seed = int(seed)
    random.seed(seed)
    np.random.seed(seed)
    import cv2

    cv2.setNumThreads(int(threads))
    try:
        import torch

        torch.manual_seed(seed)
        torch.set_num_threads(int(threads))
    except ImportError:  # pragma: no cover - torch is a dependency, but the figures do not need it
        pass
    try:  # BLAS threads too, where threadpoolctl is installed (it is not a requirement)
        from threadpoolctl import threadpool_limits

        threadpool_limits(int(threads))
    except ImportError:  # pragma: no cover
        pass
    apply_style(dpi)
    np.set_printoptions(precision=3, suppress=True)
    return FigureSaver(output_dir)


class FigureSaver:
    """Saves figures as ``<output_dir>/<name>.png``; does nothing when ``output_dir`` is None/empty.

    The notebooks receive ``output_dir`` from their ``parameters`` cell (``./kit run`` sets
    it to ``runs/.../figures/<notebook>``). ``saved`` lists the files written so far.
    """

    def __init__(self, output_dir=None):
        self.output_dir = Path(output_dir) if output_dir not in (None, "") else None
        self.saved: list[Path] = []

    def save(self, fig, name: str) -> None:
        """Write ``fig`` to ``<output_dir>/<name>.png`` (``name`` may only hold [A-Za-z0-9_.-]).

        Does nothing (after checking ``name``) when the saver has no ``output_dir``; the path
        written is appended to ``saved``.

        Parameters
        ----------
        fig : matplotlib.figure.Figure
            The figure to save (``bbox_inches="tight"``).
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
    ValueError
        If ``source`` is neither a bool nor has an ``is_standin`` attribute.
    """
    if isinstance(source, (bool, np.bool_)):
        standin = bool(source)
    elif hasattr(source, "is_standin"):
        standin = bool(source.is_standin)
    else:
        raise ValueError(f"source: expected a result, pipeline, Backends or bool, got {type(source).__name__}")
    return STANDIN_TAG if standin else FOUNDATION_TAG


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
    """(n, 3) float RGB colours in [0, 1] for n instances, distinct for the first 20.

    The kit's one label palette (``zisvfm_lite.scenes.gallery.LABEL_PALETTE``, also used by the
    scene gallery and ``colorize_labels``), repeated with a small deterministic jitter beyond 20.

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
    """
    from ..scenes.gallery import label_palette

    return label_palette(n, seed)


def overlay_masks(image, masks, alpha: float = 0.55, colors=None, outline: bool = True,
                  dim: float = 0.0) -> np.ndarray:
    """RGB image (H, W, 3) uint8 with every mask of (M, H, W) tinted in its colour.

    Overlapping masks are painted in order (later on top). ``outline`` draws each mask's
    border (``skimage.segmentation.find_boundaries``) in its full colour; ``dim`` darkens
    the image first (0 = not at all, 1 = black) so the masks stand out.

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
    from skimage.segmentation import find_boundaries

    rgb = _as_display_image(image)
    m = as_mask_stack(masks, "masks", image_shape=rgb.shape[:2])
    colors = instance_colors(len(m)) if colors is None else np.asarray(colors, float).reshape(-1, 3)
    out = rgb.astype(np.float64) / 255.0 * (1.0 - float(dim))
    for mask, color in zip(m, colors):
        out[mask] = (1 - alpha) * out[mask] + alpha * color
        if outline:
            out[find_boundaries(mask, mode="inner")] = color
    return (np.clip(out, 0, 1) * 255 + 0.5).astype(np.uint8)


def label_colors(labels, colors: dict | None = None) -> dict:
    """``{label id: RGB}`` for the objects of a label map.

    Label k gets palette entry k - 1 (so the same id has the same colour in every figure),
    unless ``colors`` gives it one.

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

    Colours come from :func:`label_colors`; ``colors`` maps label ids to RGB, e.g. from
    ``matched_colors``.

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
        ``{label id: RGB}`` overrides of the palette.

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
    return overlay_labels(np.zeros(labels.shape + (3,), np.uint8), labels, alpha=1.0, outline=False, colors=colors)


def _as_display_image(image) -> np.ndarray:
    array = np.asarray(image)
    if array.ndim == 2:
        array = np.repeat(array[..., None], 3, axis=2)
        if array.dtype != np.uint8:
            lo, hi = float(array.min()), float(array.max())
            array = ((array - lo) / (hi - lo if hi > lo else 1.0) * 255).astype(np.uint8)
    return as_rgb_image(array, "image")


def hide_axes(axes) -> None:
    """Switch off ticks and frames of one axis or an array of axes.

    Parameters
    ----------
    axes : matplotlib.axes.Axes or array_like of Axes
        The axes to switch off.
    """
    for ax in np.atleast_1d(axes).ravel():
        ax.set_axis_off()


def image_grid(n: int, ncols: int, cell: float = 2.4, aspect: float = 0.75, squeeze_title: bool = True,
               title_lines: int = 1):
    """A figure with ``n`` image axes in ``ncols`` columns (unused cells hidden).

    The figure is no wider than ``MAX_FIGURE_WIDTH_IN``; each row leaves room for
    ``title_lines`` lines of axes title.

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
    squeeze_title : bool, default True
        Add 0.8 in of height for a figure title.
    title_lines : int, default 1
        Lines of axes title each row leaves room for.

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure; all axes are switched off.
    axes : numpy.ndarray of matplotlib.axes.Axes, shape (n,)
        The first ``n`` axes, row by row.
    """
    import matplotlib.pyplot as plt

    from .style import MAX_FIGURE_WIDTH_IN, MIN_FONT_PT

    ncols = max(1, min(int(ncols), max(n, 1)))
    nrows = max(1, int(np.ceil(n / ncols)))
    cell = min(float(cell), MAX_FIGURE_WIDTH_IN / ncols)
    title_in = title_lines * 1.5 * (MIN_FONT_PT + 1) / 72.0
    fig, axes = plt.subplots(nrows, ncols, figsize=(cell * ncols, (cell * aspect + title_in) * nrows
                                                    + (0.8 if squeeze_title else 0)), squeeze=False)
    hide_axes(axes)
    return fig, axes.ravel()[:n] if n else axes.ravel()[:0]


def format_table(rows, columns, header=None, digits: int = 3, index: str | None = None) -> str:
    """A plain-text table: ``rows`` are dicts (or sequences), ``columns`` the keys to show.

    Floats are rounded to ``digits`` decimals (stable text for ``nbval``); ``header`` gives
    column titles (default: the keys); ``index`` is the key printed first. Numeric columns
    are right-aligned, text columns left-aligned.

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
    header = list(header or columns)
    cols = ([index] if index else []) + list(columns)
    heads = ([index] if index else []) + header
    raw = [[row[c] for c in cols] if isinstance(row, dict) else list(row) for row in rows]
    cells = [[_fmt(v, digits) for v in values] for values in raw]
    numeric = [all(isinstance(r[i], (int, float, np.integer, np.floating)) and not isinstance(r[i], bool)
                   or r[i] in ("", "-") for r in raw) and bool(raw) for i in range(len(heads))]
    widths = [max([len(str(h))] + [len(r[i]) for r in cells]) for i, h in enumerate(heads)]

    def line(values):
        return "  ".join(v.rjust(w) if num else v.ljust(w)
                         for v, w, num in zip(values, widths, numeric)).rstrip()

    out = [line([str(h) for h in heads]), "  ".join("-" * w for w in widths)]
    out += [line(r) for r in cells]
    return "\n".join(out)


def _fmt(value, digits: int) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return stable_format(value, digits)
    return str(value)


def finish(fig, pad: float = 0.6):
    """Lay out ``fig`` for the lessons: wrap titles to their width, then ``tight_layout``.

    Every axes title and the figure title are wrapped to the width they have (so no title
    runs into its neighbour at 10 pt and up).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure, changed in place.
    pad : float, default 0.6
        Padding passed to ``Figure.tight_layout``.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig`` itself.
    """
    for ax in fig.axes:
        for loc in ("center", "left", "right"):
            text = ax.get_title(loc)
            if text:
                size = ax.title.get_fontsize() if loc == "center" else ax._left_title.get_fontsize()
                width = ax.get_position().width * fig.get_figwidth() * fig.dpi
                ax.set_title(_wrap(text, width, size * fig.dpi / 72.0), loc=loc)
    suptitle = getattr(fig, "_suptitle", None)
    if suptitle is not None and suptitle.get_text():
        suptitle.set_text(_wrap(suptitle.get_text(), 0.96 * fig.get_figwidth() * fig.dpi,
                                suptitle.get_fontsize() * fig.dpi / 72.0))
    fig.tight_layout(pad=pad)
    return fig


def _wrap(text: str, width_px: float, font_px: float) -> str:
    import textwrap

    chars = max(12, int(width_px / (0.56 * font_px)))   # 0.56 em: a generous mean glyph width of DejaVu Sans
    return "\n".join(textwrap.fill(line, chars) if len(line) > chars else line for line in text.split("\n"))


class RichTable:
    """A table that JupyterLab renders as Markdown (``_repr_markdown_``) and whose plain text
    (``repr``, the ``text/plain`` that nbval compares) is the same table as aligned text, so the
    numbers stay under nbval's check.

    Parameters
    ----------
    rows : list of dict
        One dict per row.
    columns : list of str
        The keys to show, in order; the first is the row label.
    digits : int
        Decimals of float cells (:func:`~zisvfm_lite.viz.style.stable_format`).
    notes : list of str
        Lines printed once under the table.
    """

    def __init__(self, rows, columns, digits: int = 1, notes=()):
        self.rows, self.columns, self.digits = list(rows), list(columns), int(digits)
        self.notes = list(dict.fromkeys(n for n in notes if n))   # each note once, in order

    def _cells(self):
        return [[_fmt(row.get(c, "-"), self.digits) for c in self.columns] for row in self.rows]

    def _repr_markdown_(self) -> str:
        numeric = [i > 0 and all(_is_number(r.get(c)) or r.get(c) in (None, "", "-") for r in self.rows)
                   for i, c in enumerate(self.columns)]
        lines = ["| " + " | ".join(self.columns) + " |",
                 "|" + "|".join("---:" if n else "---" for n in numeric) + "|"]
        lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |" for cells in self._cells()]
        if self.notes:
            lines += [""] + [f"*{note}*  " for note in self.notes]
        return "\n".join(lines)

    def __repr__(self) -> str:
        text = format_table(self.rows, self.columns[1:], index=self.columns[0], digits=self.digits)
        return "\n".join([text] + self.notes)


def _is_number(value) -> bool:
    if isinstance(value, str):                     # a cell formatted already, e.g. "90.4" or "+1.2"
        try:
            float(value)
        except ValueError:
            return False
        return True
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
