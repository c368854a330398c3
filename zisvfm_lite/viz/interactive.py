"""Sliders for the lessons (ipywidgets): tau over stored background scores (notebook 02) and
theta / k_max of Algorithm 1 (notebook 01).

Each widget redraws its figure when a slider moves. Its saved output also carries a PNG of the
figure at the sliders' start values, so a headless run (papermill, nbval, ``./kit site``) and a
page without the widget code show that figure. The widget's plain-text form (what nbval compares)
is one fixed sentence.
"""
from __future__ import annotations

import base64

import numpy as np

from .._lazy import import_extra
from ..constants import ALGORITHM1_K_MAX, ALGORITHM1_THETA, PAPER_TAU
from ..validation import as_mask_stack
from .stage1 import show_union_masks, union_report
from .stage2 import show_kept_removed


def figure_png(fig) -> bytes:
    """``fig`` as PNG bytes (tight bounding box, the figure's own dpi), then closed.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.

    Returns
    -------
    bytes
        The PNG file's bytes.
    """
    import matplotlib.pyplot as plt
    from IPython.core.pylabtools import print_figure

    try:
        return print_figure(fig, "png", bbox_inches="tight")
    finally:
        plt.close(fig)


def _explorer(controls, summary: str, draw):
    """A VBox of ``controls``, a one-line HTML status and an Output for the figure.

    ``draw()`` returns ``(status text, figure)`` for the sliders' current values; it runs once at
    creation (the saved PNG) and on every slider change. Its ``repr`` is ``summary``."""
    import matplotlib.pyplot as plt
    from IPython.display import display

    widgets = import_extra("ipywidgets", "lessons")
    png = base64.b64encode(figure_png(draw()[1])).decode("ascii")

    class Explorer(widgets.VBox):
        def __repr__(self) -> str:
            return summary

        def _repr_mimebundle_(self, **kwargs):
            return {**super()._repr_mimebundle_(**kwargs), "image/png": png}

    status = widgets.HTML(value="move a slider to redraw")
    out = widgets.Output()
    box = Explorer([widgets.HBox(controls), status, out])

    def on_change(_change):
        status.value, fig = draw()
        with out:
            out.clear_output(wait=True)
            display(fig)
        plt.close(fig)

    for control in controls:
        control.observe(on_change, names="value")
    return box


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
        report = union_report(m, theta_slider.value, k_slider.value)
        return (f"theta = {theta_slider.value:.2f}, k_max = {k_slider.value}: "
                f"{len(report.union_indices)} of {len(m)} masks are unions",
                show_union_masks(image, m, report, source=source))

    return _explorer([theta_slider, k_slider],
                     f"[theta / k_max sliders for Algorithm 1 on {len(m)} masks: move them in JupyterLab]", draw)
