"""What a lesson notebook needs around its figures: the set-up (seeds, threads, the one figure
style, sharp inline pictures), the figure saver, and the sliders (ipywidgets): tau over stored
background scores (notebook 02) and theta / k_max of Algorithm 1 (notebook 01).

In a notebook, :func:`apply_style` makes the inline pictures :data:`~zisvfm_lite.viz.common.HIDPI_SCALE`
times as dense (sharp on high-DPI screens, shown at the same size) and quantizes them to 256
colours, so that the lessons' saved outputs stay small (PNG only, never JPEG: label maps keep
sharp edges).

Each slider widget redraws its figure when a slider moves. Its saved output also carries a PNG of
the figure at the sliders' start values, so a headless run (papermill, nbval, ``./kit site``) and
a page without the widget code show that figure. The widget's plain-text form (what nbval
compares) is one fixed sentence.
"""

import base64
import io
import random
import re
from pathlib import Path

import cv2
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.figure import Figure
from PIL import Image
from threadpoolctl import threadpool_limits

from ..algorithms.independent_masks import find_union_masks
from ..constants import ALGORITHM1_K_MAX, ALGORITHM1_THETA, PAPER_TAU
from ..validation import as_mask_stack, import_extra
from .common import FIGURE_DPI, HIDPI_SCALE, MIN_FONT_PT
from .stage1 import show_union_masks
from .stage2 import show_kept_removed

#: The matplotlib settings of every lesson figure: constrained layout keeps titles, the figure
#: title and colour bars apart; saved files are HIDPI_SCALE times denser than the layout.
FIGURE_STYLE = {
    "figure.dpi": FIGURE_DPI, "savefig.dpi": HIDPI_SCALE * FIGURE_DPI, "font.size": MIN_FONT_PT,
    "axes.titlesize": 11, "axes.labelsize": MIN_FONT_PT, "xtick.labelsize": MIN_FONT_PT,
    "ytick.labelsize": MIN_FONT_PT, "legend.fontsize": MIN_FONT_PT, "legend.title_fontsize": MIN_FONT_PT,
    "figure.titlesize": 12, "image.interpolation": "nearest", "figure.max_open_warning": 0, "axes.titlepad": 4.0,
    "figure.constrained_layout.use": True,
}




def setup_notebook(seed: int = 0, output_dir=None, threads: int = 1) -> "FigureSaver":
    """Make a notebook's run reproducible and return the :class:`FigureSaver` for ``output_dir``.

    Seeds Python's, NumPy's and torch's generators with ``seed``, fixes OpenCV's, torch's and
    BLAS's thread counts to ``threads`` (parallel reductions may otherwise round differently from run
    to run) and sets the kit's figure style (:func:`apply_style`).

    Parameters
    ----------
    seed : int, default 0
        Seed of Python's, NumPy's and torch's random generators.
    output_dir : str or pathlib.Path, optional
        Folder the returned saver writes figures to (None or "": figures are not saved).
    threads : int, default 1
        Thread count of OpenCV, torch and BLAS.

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
    apply_style()
    np.set_printoptions(precision=3, suppress=True)
    return FigureSaver(output_dir)


def apply_style() -> None:
    """Set :data:`FIGURE_STYLE` in ``matplotlib.rcParams`` and, in IPython, draw figures with :func:`hidpi_png`.

    The notebooks call it through :func:`setup_notebook`.
    """
    matplotlib.rcParams.update(FIGURE_STYLE)
    try:
        from IPython import get_ipython    # optional: only a notebook has a display to format for
    except ImportError:                     # pragma: no cover - IPython comes with the lessons' extra
        return
    shell = get_ipython()
    if shell is not None and hasattr(shell, "display_formatter"):
        plt.switch_backend(plt.get_backend())   # loads the inline backend, which sets its own formatter, first
        shell.display_formatter.formatters["image/png"].for_type(Figure, hidpi_png)


def hidpi_png(fig):
    """A figure as a :data:`HIDPI_SCALE` times dense PNG of 256 colours with its display size, for IPython.

    The palette comes from a fast octree without dithering (deterministic; at 2x the file is
    smaller than a plain 100 dpi PNG).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.

    Returns
    -------
    tuple of (str, dict)
        The base64 PNG and ``{"width", "height"}`` in layout pixels.
    """
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=HIDPI_SCALE * fig.dpi, bbox_inches="tight", facecolor=fig.get_facecolor())
    image = Image.open(buffer).convert("RGB").quantize(256, Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    out = io.BytesIO()
    image.save(out, format="png", optimize=True)
    return (base64.b64encode(out.getvalue()).decode("ascii"),
            {"width": image.width // HIDPI_SCALE, "height": image.height // HIDPI_SCALE})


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


def _explorer(controls, summary: str, draw):
    """A VBox of ``controls``, a one-line HTML status and an Output for the figure.

    ``draw()`` returns ``(status text, figure)`` for the sliders' current values; it runs once at
    creation (the saved PNG) and on every slider change. Its ``repr`` is ``summary``."""
    from IPython.display import display

    widgets = import_extra("ipywidgets", "lessons")
    start = draw()[1]
    png = hidpi_png(start)[0]
    plt.close(start)

    class Explorer(widgets.VBox):
        def __repr__(self) -> str:
            return summary

        def _repr_mimebundle_(self, **kwargs):
            return {**super()._repr_mimebundle_(**kwargs), "image/png": png}

    status = widgets.HTML(value="move a slider to redraw")
    out = widgets.Output()

    def on_change(_change):
        status.value, fig = draw()
        with out:
            out.clear_output(wait=True)
            display(fig)
        plt.close(fig)

    for control in controls:
        control.observe(on_change, names="value")
    return Explorer([widgets.HBox(controls), status, out])


def tau_slider(rgb, masks, scores, tau: float = PAPER_TAU, source=None):
    """A tau slider over stored background scores (Sec. III-D).

    Moving it redraws which masks are kept (score <= tau) and which are removed, without
    running any model.

    Parameters
    ----------
    rgb : numpy.ndarray of uint8, shape (H, W, 3)
        The image the masks are drawn on.
    masks : numpy.ndarray of bool, shape (M, H, W)
        The independent masks M'.
    scores : numpy.ndarray, shape (M,)
        Background scores of the masks (NaN counts as removed).
    tau : float, default PAPER_TAU
        The slider's start value (0.47).
    source : object or bool, optional
        What produced the scores, for the figure tag (see ``backend_tag``).

    Returns
    -------
    ipywidgets.VBox
        The widget (display it as a cell's last expression).

    Raises
    ------
    ValueError
        If ``scores`` does not hold one score per mask.
    """
    widgets = import_extra("ipywidgets", "lessons")
    m = as_mask_stack(masks)
    s = np.asarray(scores, float)
    if s.shape != (len(m),):
        raise ValueError(f"scores: expected one score per mask ({len(m)}), got shape {s.shape}")
    slider = widgets.FloatSlider(value=float(tau), min=0.0, max=1.0, step=0.01, description="tau",
                                 continuous_update=False, readout_format=".2f")

    def draw():
        keep = np.nan_to_num(s, nan=np.inf) <= slider.value
        return (f"tau = {slider.value:.2f}: kept {int(keep.sum())}, removed {int((~keep).sum())}",
                show_kept_removed(rgb, m, keep, source=source))

    return _explorer([slider], f"[tau slider over {len(s)} stored scores: move it in JupyterLab]", draw)


def algorithm1_slider(image, masks, theta: float = ALGORITHM1_THETA, k_max: int = ALGORITHM1_K_MAX, source=None):
    """Sliders for theta and k_max of Algorithm 1, Part 1 (Sec. III-C-2).

    Moving one re-runs ``find_union_masks`` on the same masks and redraws the union masks it
    removes.

    Parameters
    ----------
    image : numpy.ndarray of uint8, shape (H, W, 3)
        The image the masks are drawn on.
    masks : numpy.ndarray of bool, shape (M, H, W)
        The proposals.
    theta : float, default ALGORITHM1_THETA
        Start value of the IoU threshold (0.8).
    k_max : int, default ALGORITHM1_K_MAX
        Start value of the largest combination size (3).
    source : object or bool, optional
        What produced the masks, for the figure tag.

    Returns
    -------
    ipywidgets.VBox
        The widget.
    """
    widgets = import_extra("ipywidgets", "lessons")
    m = as_mask_stack(masks)
    theta_slider = widgets.FloatSlider(value=float(theta), min=0.5, max=1.0, step=0.02, description="theta",
                                       continuous_update=False, readout_format=".2f")
    k_slider = widgets.IntSlider(value=int(k_max), min=2, max=4, description="k_max", continuous_update=False)

    def draw():
        report = find_union_masks(m, theta_slider.value, k_slider.value)
        return (f"theta = {theta_slider.value:.2f}, k_max = {k_slider.value}: "
                f"{len(report.union_indices)} of {len(m)} masks are unions",
                show_union_masks(image, m, report, source=source))

    return _explorer([theta_slider, k_slider],
                     f"[theta / k_max sliders for Algorithm 1 on {len(m)} masks: move them in JupyterLab]", draw)
