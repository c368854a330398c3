"""Drawing the ablations of notebook 05 beside the paper's numbers (Table IV, Fig. 9, Table V) and
lesson 06's runs (the methods' figures beside the paper's, the runner's gallery of worst frames).

The experiments run in :mod:`zisvfm_lite.lessons.experiments`, the stored sweep in
:mod:`zisvfm_lite.reproduce.sweep` and the runs in :mod:`zisvfm_lite.lessons.experiments`; the
functions here only draw or tabulate what they are given (plain dicts included).
"""

import io
import textwrap
from pathlib import Path

import numpy as np
from PIL import Image as PILImage

from ..constants import PAPER_TAU
from ..evaluation import METRIC_KEYS
from .common import RichTable, finish, subplots, titled
from .evaluation import METRIC_TITLES

OVERLAP_KEYS = ("overlap_precision", "overlap_recall", "overlap_f")
BOUNDARY_KEYS = ("boundary_precision", "boundary_recall", "boundary_f")


def comparison_table(ours: dict, published: dict, keys=METRIC_KEYS, row_titles: dict | None = None,
                     ours_label: str = "this run", paper_label: str = "paper") -> RichTable:
    """Rows of this run and of the paper in percent, one decimal, with the source of each row first.

    Parameters
    ----------
    ours : mapping
        ``{setting: summary}``, e.g. a result of :mod:`zisvfm_lite.lessons.experiments`.
    published : mapping
        ``{setting: values}`` (:func:`zisvfm_lite.lessons.published_table`); empty rows are left out.
    keys : sequence of str, default METRIC_KEYS
        The metrics (columns).
    row_titles : dict, optional
        Display names of the settings.
    ours_label, paper_label : str, default "this run" and "paper"
        The source column's text for each block.

    Returns
    -------
    RichTable
        One row per setting and source.
    """
    row_titles = row_titles or {}
    rows = [{"source": source, "setting": row_titles.get(setting, str(setting)),
             **{METRIC_TITLES[k]: (100 * summary[k] if k in summary else "-") for k in keys}}
            for source, block in ((ours_label, ours), (paper_label, published))
            for setting, summary in block.items() if summary]
    return RichTable(rows, ["source", "setting"] + [METRIC_TITLES[k] for k in keys])


def _grouped_bars(ax, blocks, keys, title, values: bool = True) -> list:
    """Bars of ``blocks`` (``[(name, summary)]``, fractions) in percent, one group per metric; the bars' x."""
    width = 0.8 / max(len(blocks), 1)
    x = np.arange(len(keys))
    offsets = [x + (i - (len(blocks) - 1) / 2) * width for i in range(len(blocks))]
    for offset, (name, summary) in zip(offsets, blocks):
        bars = ax.bar(offset, [100 * (summary.get(k) if summary.get(k) is not None else np.nan) for k in keys],
                      width, label=name)
        if values:
            ax.bar_label(bars, fmt="%.0f", padding=1, rotation=90 if len(blocks) * len(keys) > 9 else 0)
    ax.set_xticks(x, [METRIC_TITLES[k] for k in keys])
    ax.set(ylim=(0, 108), ylabel="%", title=title)
    return offsets


def show_comparison(ours: dict, published: dict, keys, title: str, ours_title: str, paper_title: str,
                    row_titles: dict | None = None, source=None):
    """Two panels of grouped bars: this run's rows (left) and the paper's (right).

    Each panel is titled with the models and data that produced it, so the two are never
    mistaken for each other.

    Parameters
    ----------
    ours, published : mapping
        As for :func:`comparison_table`.
    keys : sequence of str
        The metrics (bar groups).
    title, ours_title, paper_title : str
        The figure's and the panels' titles.
    row_titles : dict, optional
        Display names of the settings.
    source : object or bool, optional
        What made ``ours`` (a model, a result or a bool "is stand-in"), for the title's tag.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    row_titles = row_titles or {}
    fig, axes = subplots(1, 2, figsize=(9.6, 4.0), sharey=True)
    _grouped_bars(axes[0], [(row_titles.get(k, k), v) for k, v in ours.items()], keys, titled(ours_title, source))
    published = [(row_titles.get(k, k), v) for k, v in published.items() if v]
    _grouped_bars(axes[1], published, keys, paper_title)
    if not published:
        axes[1].text(0.5, 0.5, "no published numbers", ha="center", va="center", transform=axes[1].transAxes)
    fig.suptitle(title)
    handles, labels = axes[0].get_legend_handles_labels()
    # One legend for both panels (the same settings), under them: inside a panel it would cover bars.
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), frameon=False)
    return finish(fig)


def show_tau_sweep(sweep, tau: float = PAPER_TAU, note: str | None = None, source=None, title: str | None = None):
    """Fig. 9: overlap (left) and boundary (right) P / R / F against tau, the legend under the panels.

    Parameters
    ----------
    sweep : mapping
        ``{tau: summary}`` (:class:`~zisvfm_lite.reproduce.sweep.TauSweepResult` or a dict).
    tau : float, default PAPER_TAU
        The tau marked (the paper's 0.47, or a run's own).
    note : str, optional
        Printed under the legend (e.g. ``figure_9_note()``).
    source : object or bool, optional
        What made the sweep, for the title's tag.
    title : str, optional
        The figure's title (default: the paper's Fig. 9 setting on this run's scenes).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    taus = np.array(sorted(sweep))
    fig, axes = subplots(1, 2, figsize=(9.6, 4.4), sharey=True)
    for ax, keys, name in ((axes[0], OVERLAP_KEYS, "overlap"), (axes[1], BOUNDARY_KEYS, "boundary")):
        for k, style, label in zip(keys, ("o-", "s-", "^-"), ("precision", "recall", "F")):
            ax.plot(taus, [100 * sweep[t][k] for t in taus], style, ms=3, markevery=5, label=label)
        ax.axvline(tau, color="gray", ls="--", lw=1, label=f"tau = {tau:g}")
        ax.set(xlabel="tau", ylim=(0, 100), title=f"{name} metrics, no point prompts")
    axes[0].set_ylabel("%")
    fig.suptitle(titled(title or "tau sweep (the paper's Fig. 9 setting) on this run's scenes", source))
    handles, labels = axes[0].get_legend_handles_labels()
    legend = fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), frameon=False)
    if note:
        legend.set_title(textwrap.fill("paper: " + note, 110), prop={"size": "small"})
    return finish(fig)


def model_pairs_table(facts) -> RichTable:
    """What swapping the models changes (:func:`zisvfm_lite.models.checkpoints.model_pair_facts` rows) as a table.

    Parameters
    ----------
    facts : iterable of ModelPairFacts
        One per pair (``in_cache`` is left out, so the text does not depend on the machine).

    Returns
    -------
    RichTable
        One row per pair, with a note that the published numbers and tau = 0.47 hold for the
        paper's pair only.
    """
    rows = [(f.pair + (" (paper)" if f.is_paper_pair else ""), f.patch_size, f"{f.patch_grid[0]} x {f.patch_grid[1]}",
             f.licences, f.weights) for f in facts]
    return RichTable(rows, ["model pair", "patch px", "patch grid at 480 x 640", "licences", "weights"],
                     notes=["The published numbers apply to the paper's pair only; tau = 0.47 was chosen on "
                            "DINOv2 ViT-B/14 keys (rerun the Fig. 9 sweep for another descriptor)."])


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
    fig, ax = subplots(figsize=(9.6, 4.2))
    title = title or f"the paper's methods on {rows[0].dataset} ({rows[0].n_frames} frames)"
    offsets = _grouped_bars(ax, [(row.label, row.values) for row in rows], METRIC_KEYS,
                            titled(title, any(r.is_standin for r in rows)), values=False)
    papers = [(offset, row.published) for offset, row in zip(offsets, rows) if row.published]
    for i, (offset, paper) in enumerate(papers):
        ax.scatter(offset, [float(paper.get(k, np.nan)) for k in METRIC_KEYS], marker="_", s=120, color="black",
                   zorder=3, label=None if i else "paper (same row)")
    ax.legend(ncol=min(len(rows) + 1, 5), loc="upper center", bbox_to_anchor=(0.5, -0.1))
    return finish(fig)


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
    picture = PILImage.open(path).convert("RGB")     # loading closes the file
    picture.thumbnail((width, picture.height), PILImage.LANCZOS)
    buffer = io.BytesIO()
    picture.save(buffer, format="JPEG", quality=85)
    return Image(data=buffer.getvalue(), format="jpeg")
