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

#: Added to the title of every figure that shows an output of the weight-free stand-ins.
STANDIN_TAG = "[STAND-IN models, not SAM/DINOv2]"
#: Added to figures from the foundation models, so a saved PNG always says which produced it.
FOUNDATION_TAG = "[SAM + DINOv2]"

#: Default figure resolution: small PNGs keep the committed notebooks light.
DEFAULT_DPI = 72


def setup_notebook(seed: int = 0, output_dir=None, threads: int = 1, dpi: int = DEFAULT_DPI) -> "FigureSaver":
    """Make a notebook's run reproducible and return the :class:`FigureSaver` for ``output_dir``.

    Seeds Python's, NumPy's and (when installed) torch's generators with ``seed``, fixes
    OpenCV's, torch's and (with threadpoolctl) BLAS's thread counts to ``threads`` (parallel
    reductions may otherwise round differently from run to run), and sets matplotlib defaults (``dpi``, fonts) so
    figures look the same headless and interactive. Prints nothing.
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
    import matplotlib

    matplotlib.rcParams.update({
        "figure.dpi": dpi, "savefig.dpi": 2 * dpi, "font.size": 9, "axes.titlesize": 9,
        "figure.titlesize": 11, "image.interpolation": "nearest", "figure.max_open_warning": 0,
    })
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
        """Write ``fig`` to ``<output_dir>/<name>.png`` (``name`` may only hold [A-Za-z0-9_.-])."""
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

    ``source`` is a ``SegmentationResult``, a ``ZISVFM``, a ``Backends``, anything with an
    ``is_standin`` attribute, or a bool (True = stand-in).
    """
    if isinstance(source, (bool, np.bool_)):
        standin = bool(source)
    elif hasattr(source, "is_standin"):
        standin = bool(source.is_standin)
    else:
        raise ValueError(f"source: expected a result, pipeline, Backends or bool, got {type(source).__name__}")
    return STANDIN_TAG if standin else FOUNDATION_TAG


def titled(text: str, source=None) -> str:
    """``text`` followed by the backend tag of ``source`` (no tag when ``source`` is None)."""
    return text if source is None else f"{text}  {backend_tag(source)}"


def instance_colors(n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) float RGB colours in [0, 1] for n instances, distinct for the first 20.

    tab20 in an interleaved order (dark and light shades alternate, so neighbours in the
    list differ), repeated with a small deterministic jitter beyond 20.
    """
    import matplotlib

    base = matplotlib.colormaps["tab20"](np.r_[0:20:2, 1:20:2])[:, :3]
    if n <= len(base):
        return base[:n].copy()
    rng = np.random.default_rng(seed)
    reps = [base] + [np.clip(base + rng.uniform(-0.15, 0.15, base.shape), 0, 1)
                     for _ in range(int(np.ceil(n / len(base))) - 1)]
    return np.concatenate(reps)[:n]


def overlay_masks(image, masks, alpha: float = 0.55, colors=None, outline: bool = True,
                  dim: float = 0.0) -> np.ndarray:
    """RGB image (H, W, 3) uint8 with every mask of (M, H, W) tinted in its colour.

    Overlapping masks are painted in order (later on top). ``outline`` draws each mask's
    border (``skimage.segmentation.find_boundaries``) in its full colour; ``dim`` darkens
    the image first (0 = not at all, 1 = black) so the masks stand out.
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


def overlay_labels(image, labels, alpha: float = 0.55, outline: bool = True) -> np.ndarray:
    """Overlay an instance label map (0 = background) on an image, one colour per label."""
    labels = np.asarray(labels)
    ids = np.unique(labels)
    ids = ids[ids > 0]
    return overlay_masks(image, labels[None] == ids[:, None, None], alpha=alpha, outline=outline)


def label_image(labels) -> np.ndarray:
    """Colour picture (H, W, 3) uint8 of a label map: black background, one colour per object."""
    labels = np.asarray(labels)
    return overlay_labels(np.zeros(labels.shape + (3,), np.uint8), labels, alpha=1.0, outline=False)


def _as_display_image(image) -> np.ndarray:
    array = np.asarray(image)
    if array.ndim == 2:
        array = np.repeat(array[..., None], 3, axis=2)
        if array.dtype != np.uint8:
            lo, hi = float(array.min()), float(array.max())
            array = ((array - lo) / (hi - lo if hi > lo else 1.0) * 255).astype(np.uint8)
    return as_rgb_image(array, "image")


def hide_axes(axes) -> None:
    """Switch off ticks and frames of one axis or an array of axes."""
    for ax in np.atleast_1d(axes).ravel():
        ax.set_axis_off()


def image_grid(n: int, ncols: int, cell: float = 2.4, aspect: float = 0.75, squeeze_title: bool = True):
    """A figure with ``n`` image axes in ``ncols`` columns (unused cells hidden)."""
    import matplotlib.pyplot as plt

    ncols = max(1, min(int(ncols), max(n, 1)))
    nrows = max(1, int(np.ceil(n / ncols)))
    fig, axes = plt.subplots(nrows, ncols, figsize=(cell * ncols, cell * aspect * nrows + (0.5 if squeeze_title else 0)),
                             squeeze=False)
    hide_axes(axes)
    return fig, axes.ravel()[:n] if n else axes.ravel()[:0]


def format_table(rows, columns, header=None, digits: int = 3, index: str | None = None) -> str:
    """A plain-text table: ``rows`` are dicts (or sequences), ``columns`` the keys to show.

    Floats are rounded to ``digits`` decimals (stable text for ``nbval``); ``header`` gives
    column titles (default: the keys); ``index`` is the key printed first. Numeric columns
    are right-aligned, text columns left-aligned.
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
        if np.isnan(value):
            return "nan"
        text = f"{float(value):.{digits}f}"
        return "0." + "0" * digits if text == "-0." + "0" * digits else text
    return str(value)
