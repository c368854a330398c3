"""Figures of a reproduction run: per-frame F histograms and the worst frames (the tau sweep is viz's).

Drawn with matplotlib's object API on an Agg canvas (no pyplot, so a notebook's backend is
left alone) and written atomically as PNG.
"""
from __future__ import annotations

import io
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..viz.common import label_image
from .records import atomic_write_bytes, read_label_png


def _figure(width: float, height: float):
    figure = Figure(figsize=(width, height), dpi=90, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def save_png(figure, path) -> Path:
    """Write ``figure`` as a PNG, atomically, and close it (a pyplot figure is then not shown in a notebook).

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure.
    path : str or pathlib.Path
        The PNG to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    return atomic_write_bytes(path, buffer.getvalue())


def plot_f_histograms(records, path, title: str = "per-frame F") -> Path:
    """Histograms of the per-frame overlap F and boundary F (evaluated frames only).

    Parameters
    ----------
    records : list of dict
        The run's frame records; those with ``metrics`` None (failed frames) are left out.
    path : str or pathlib.Path
        The image file to write.
    title : str, default "per-frame F"
        The figure's title (the frame count is appended).

    Returns
    -------
    pathlib.Path
        The written file.
    """
    figure = _figure(8, 3.2)
    evaluated = [r for r in records if r.get("metrics") is not None]
    bins = np.linspace(0, 1, 21)
    for col, (key, name) in enumerate((("overlap_f", "Overlap F"), ("boundary_f", "Boundary F"))):
        ax = figure.add_subplot(1, 2, col + 1)
        values = [r["metrics"][key] for r in evaluated]
        ax.hist(values, bins=bins, color="C0" if col == 0 else "C1", edgecolor="white")
        if values:
            ax.axvline(float(np.mean(values)), color="k", lw=1, ls="--", label=f"mean {np.mean(values):.3f}")
            ax.legend(loc="upper left")
        ax.set(xlabel=name, ylabel="frames", xlim=(0, 1))
    figure.suptitle(f"{title} ({len(evaluated)} frames)", fontsize=9)
    return save_png(figure, path)


def plot_worst_frames(records, reader, run_dirs, path, k: int = 6, key: str = "overlap_f",
                      title: str = "worst frames") -> Path | None:
    """A gallery of the ``k`` frames with the lowest ``key``: RGB, ground truth, prediction.

    Parameters
    ----------
    records : list of dict
        The run's frame records (only evaluated ones are considered).
    reader : DatasetReader
        The run's dataset, to load each frame's RGB and ground truth.
    run_dirs : sequence of str or pathlib.Path
        The run folder(s); a record without ``run_dir`` reads its prediction from the first.
    path : str or pathlib.Path
        The image file to write.
    k : int, default 6
        The number of frames shown.
    key : str, default "overlap_f"
        The metric the frames are ranked by (ties: lower index first).
    title : str, default "worst frames"
        The figure's title.

    Returns
    -------
    pathlib.Path or None
        The written file; None (nothing written) when no frame was evaluated.
    """
    evaluated = sorted((r for r in records if r.get("metrics") is not None),
                       key=lambda r: (r["metrics"][key], r["index"]))[:k]
    if not evaluated:
        return None
    run_dirs = [Path(d) for d in run_dirs]
    figure = _figure(9, 2.6 * len(evaluated))
    for row, record in enumerate(evaluated):
        scene = reader[record["index"]]
        folder = Path(record.get("run_dir", run_dirs[0]))
        prediction = read_label_png(folder / record["prediction"])
        panels = (("RGB", scene.rgb), ("ground truth", label_image(scene.labels)),
                  (f"prediction ({key} {record['metrics'][key]:.3f})", label_image(prediction)))
        for col, (name, image) in enumerate(panels):
            ax = figure.add_subplot(len(evaluated), 3, 3 * row + col + 1)
            ax.imshow(image)
            ax.set_axis_off()
            ax.set_title(f"{record['frame_id']}: {name}" if col == 0 else name, fontsize=8)
    figure.suptitle(title, fontsize=9)
    return save_png(figure, path)
