"""Drawing lesson 06's runs: the methods' figures beside the paper's, and the runner's gallery of worst frames.

:mod:`zisvfm_lite.lessons.reproduction` runs the methods and reads the runs back; these
functions only draw what they are given.
"""
from __future__ import annotations

import io
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from PIL import Image as PILImage

from ..evaluation import METRIC_KEYS
from .common import finish, titled
from .evaluation import METRIC_TITLES


def show_runs(rows, title: str | None = None):
    """Grouped bars of every run's seven figures.

    The paper's value of the same row is drawn as a black tick where the paper has one.

    Parameters
    ----------
    rows : list of TableRow
        One per finished run (:func:`zisvfm_lite.lessons.run_rows`).
    title : str, optional
        The axes title (default: the methods, the dataset and the frame count).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    Raises
    ------
    ValueError
        If ``rows`` is empty.
    """
    if not rows:
        raise ValueError("rows: expected at least one finished run, got none")
    fig, ax = plt.subplots(figsize=(9.6, 4.2))
    width = 0.8 / len(rows)
    x = np.arange(len(METRIC_KEYS))
    for i, row in enumerate(rows):
        offset = x + (i - (len(rows) - 1) / 2) * width
        values = [100 * row.values[k] if row.values.get(k) is not None else np.nan for k in METRIC_KEYS]
        ax.bar(offset, values, width, label=row.label)
        if row.published:
            paper = [float(row.published.get(k, np.nan)) for k in METRIC_KEYS]
            ax.scatter(offset, paper, marker="_", s=120, color="black", zorder=3,
                       label="paper (same row)" if i == next(j for j, r in enumerate(rows) if r.published) else None)
    ax.set_xticks(x, [METRIC_TITLES[k] for k in METRIC_KEYS])
    ax.set_ylim(0, 105)
    ax.set_ylabel("%")
    ax.legend(ncol=min(len(rows) + 1, 5), loc="upper center", bbox_to_anchor=(0.5, -0.1))
    dataset = rows[0].dataset
    ax.set_title(titled(title or f"the paper's methods on {dataset} ({rows[0].n_frames} frames)",
                        any(r.is_standin for r in rows)))
    finish(fig)
    return fig


def show_worst_frames(run_dir, width: int = 960):
    """The runner's own gallery of the run's worst frames (``worst_frames.png``), for display.

    Scaled to ``width`` pixels and JPEG-compressed so the notebook stays small.

    Parameters
    ----------
    run_dir : str or pathlib.Path
        The run folder.
    width : int, default 960
        Largest width in pixels (narrower pictures are not enlarged).

    Returns
    -------
    IPython.display.Image
        The JPEG picture.

    Raises
    ------
    FileNotFoundError
        If the folder has no ``worst_frames.png``.
    """
    from IPython.display import Image  # the lessons extra: a core install draws no notebook output

    path = Path(run_dir) / "worst_frames.png"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: no worst_frames.png (was the run made with plots=False?)")
    with PILImage.open(path) as picture:
        picture = picture.convert("RGB")
        if picture.width > width:
            picture = picture.resize((width, round(picture.height * width / picture.width)), PILImage.LANCZOS)
        buffer = io.BytesIO()
        picture.save(buffer, format="JPEG", quality=85)
    return Image(data=buffer.getvalue(), format="jpeg")
