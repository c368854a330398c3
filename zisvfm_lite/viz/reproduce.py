"""Notebook 06: the reproduction runner driven from a notebook, its tables and figures.

The work is done by :mod:`zisvfm_lite.reproduce` (resumable per-frame records, the paper's
table layout with the published numbers beside ours; running several methods in one go with
one set of models is :func:`zisvfm_lite.reproduce.experiments.run_methods`, re-exported here
for the lesson); these helpers draw the results.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..evaluation.metrics import METRIC_KEYS
from ..reproduce.experiments import (PAPER_METHODS, reproduction_folder, run_methods,  # noqa: F401 - re-exported
                                     stored_tau_sweep)
from .common import RichTable, finish, titled
from .evaluation import METRIC_TITLES


def results_table(runs: dict):
    """The runs as the paper's table, in percent, one decimal.

    A :class:`~zisvfm_lite.viz.common.RichTable` (rendered Markdown in JupyterLab, aligned text
    for nbval) with the paper's value and the difference (ours minus the paper's) after each
    metric where the paper has the row, and each note once under the table.

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}`` (:func:`~zisvfm_lite.reproduce.experiments.run_methods`); each
        folder holds a finished run's ``summary.json``.

    Returns
    -------
    RichTable
        One row per run.
    """
    from ..reproduce.tables import STANDIN_NOTE, table_cells, table_header, uses_standin

    rows = run_rows(runs)
    header = table_header(rows)
    body = [dict(zip(header, ["-" if c is None else c for c in cells])) for cells in table_cells(rows)]
    notes = []
    for note in dict.fromkeys(n for r in rows for n in r.notes if n):
        labels = [r.label for r in rows if note in r.notes]
        notes.append(f"{note} (all rows)" if len(labels) == len(rows) else f"{', '.join(labels)}: {note}")
    if uses_standin(rows):
        notes.append(f"Note: {STANDIN_NOTE}.")
    return RichTable(body, header, notes=notes)


def run_rows(runs: dict):
    """The :class:`~zisvfm_lite.reproduce.tables.TableRow` of every run, in ``runs`` order.

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}`` (:func:`~zisvfm_lite.reproduce.experiments.run_methods`); each
        folder holds a finished run's ``summary.json``.

    Returns
    -------
    list of TableRow
        One per run.

    Raises
    ------
    FileNotFoundError
        If a run folder has no ``summary.json``.
    """
    from ..reproduce.tables import table_for_runs

    return table_for_runs(list(runs.values()))


def published_reference(dataset: str):
    """The paper's own table for ``dataset``, in percent, as a :class:`~zisvfm_lite.viz.common.RichTable`.

    Table I for OCID / OSD, II for HIOD; for a dataset the paper did not use, Table I on OCID,
    labelled as such.

    Parameters
    ----------
    dataset : str
        ``"ocid"``, ``"osd"``, ``"hiod"`` or any other name.

    Returns
    -------
    RichTable
        One row per published method; the note under it says which table it is.
    """
    from ..reproduce.published import published_results

    tables = published_results()["tables"]
    table, shown = {"ocid": ("I", "ocid"), "osd": ("I", "osd"), "hiod": ("II", "hiod")}.get(dataset, ("I", "ocid"))
    entries = tables[table]["entries"][shown]
    rows = [{"method": name, **{METRIC_TITLES[k]: float(v[k]) if k in v else "-" for k in METRIC_KEYS}}
            for name, v in entries.items()]
    head = (f"published, Table {table} ({shown.upper()}, SAM ViT-H + DINOv2 ViT-B/14)" if shown == dataset else
            f"the paper reports no numbers for {dataset!r}; for reference, Table {table} on {shown.upper()} "
            "(other models, other data)")
    return RichTable(rows, ["method"] + [METRIC_TITLES[k] for k in METRIC_KEYS], notes=[head])


def show_runs(runs: dict, title: str | None = None):
    """Grouped bars of every run's seven figures.

    The paper's value of the same row is drawn as a black tick where the paper has one.

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}`` (:func:`~zisvfm_lite.reproduce.experiments.run_methods`); each
        folder holds a finished run's ``summary.json``.
    title : str, optional
        The axes title (default: the methods, the dataset and the frame count).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    Raises
    ------
    ValueError
        If ``runs`` is empty.
    """
    import matplotlib.pyplot as plt

    rows = run_rows(runs)
    if not rows:
        raise ValueError("runs: expected at least one finished run, got none")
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


def sweep_from_run(run_dir):
    """The Fig. 9 sweep stored by a ZISVFM- run (``tau_sweep.json``).

    The form :func:`zisvfm_lite.viz.ablations.show_tau_sweep` draws.

    Parameters
    ----------
    run_dir : str or pathlib.Path
        A ZISVFM- run folder made with ``taus=...``.

    Returns
    -------
    zisvfm_lite.reproduce.experiments.TauSweepResult
        ``{tau: {metric: value}}``.
    """
    return stored_tau_sweep(run_dir)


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
    import io

    from IPython.display import Image
    from PIL import Image as PILImage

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

def show_run_sweep(runs: dict):
    """The Fig. 9 sweep of the ZISVFM- run in ``runs``.

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}`` (:func:`~zisvfm_lite.reproduce.experiments.run_methods`).

    Returns
    -------
    matplotlib.figure.Figure
        The sweep, or a note figure when there is no stored sweep.
    """
    import matplotlib.pyplot as plt

    from ..reproduce.published import figure_9_note
    from ..reproduce.records import read_json
    from .ablations import show_tau_sweep

    run = runs.get("zisvfm-")
    if run is None or not (Path(run) / "tau_sweep.json").is_file():
        fig, ax = plt.subplots(figsize=(5, 1.2))
        ax.text(0.5, 0.5, "no tau sweep: include 'zisvfm-' in methods", ha="center", va="center")
        ax.set_axis_off()
        return fig
    is_standin = bool(read_json(Path(run) / "tau_sweep.json").get("is_standin"))
    return show_tau_sweep(sweep_from_run(run), note=figure_9_note(), source=is_standin)


def sweep_summary(runs: dict) -> str:
    """Where the stored sweep's overlap F peaks, and its value at the paper's tau = 0.47.

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}``.

    Returns
    -------
    str
        One line (or a note when there is no stored sweep).
    """
    from ..constants import PAPER_TAU
    from .ablations import best_tau

    if "zisvfm-" not in runs or not (Path(runs["zisvfm-"]) / "tau_sweep.json").is_file():
        return "no tau sweep: include 'zisvfm-' in methods"
    sweep = sweep_from_run(runs["zisvfm-"])
    best = best_tau(sweep)
    nearest = min(sweep, key=lambda t: abs(t - PAPER_TAU))
    return (f"overlap F peaks at tau = {best:.2f} ({100 * sweep[best]['overlap_f']:.1f} %); "
            f"at tau = {nearest:.2f}: {100 * sweep[nearest]['overlap_f']:.1f} % (paper: the peak is near 0.47 on OCID)")
