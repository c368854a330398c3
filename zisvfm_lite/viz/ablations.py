"""Drawing the ablations of notebook 05: entropy weighting (Table IV), the tau sweep (Fig. 9)
and the prompt types (Table V), beside the paper's numbers.

The experiments themselves run in :mod:`zisvfm_lite.reproduce.experiments` and return named
result types (``{setting: summary}`` mappings); the functions here only draw or tabulate what
they are given (any mapping of that form, plain dicts included).
"""
from __future__ import annotations

import numpy as np

from ..constants import PAPER_TAU
from ..evaluation.metrics import METRIC_KEYS
from .common import finish, format_table, titled
from .evaluation import METRIC_TITLES

OVERLAP_KEYS = ("overlap_precision", "overlap_recall", "overlap_f")
BOUNDARY_KEYS = ("boundary_precision", "boundary_recall", "boundary_f")


def published_table(table: str, dataset: str, row: str) -> dict:
    """A published row as fractions (the JSON holds percent).

    Parameters
    ----------
    table, dataset, row : str
        The paper's table ("IV", "V", ...), data set ("ocid", ...) and row label.

    Returns
    -------
    dict
        ``{metric: fraction}``; {} when the paper has no such row.
    """
    from ..reproduce.published import published_row

    try:
        values = published_row(table, dataset, row)
    except ValueError:
        return {}
    return {k: float(v) / 100.0 for k, v in values.items() if k in METRIC_KEYS}


def comparison_table(ours: dict, published: dict, keys=METRIC_KEYS, row_titles: dict | None = None,
                     ours_label: str = "this run", paper_label: str = "paper") -> str:
    """Rows of this run and of the paper in percent, one decimal, with the source of each row first.

    Parameters
    ----------
    ours : mapping
        ``{setting: summary}``, e.g. a result of :mod:`zisvfm_lite.reproduce.experiments`.
    published : mapping
        ``{setting: values}`` (:func:`published_table`); empty rows are left out.
    keys : sequence of str, default METRIC_KEYS
        The metrics (columns).
    row_titles : dict, optional
        Display names of the settings.
    ours_label, paper_label : str, default "this run" and "paper"
        The source column's text for each block.

    Returns
    -------
    str
        The aligned table.
    """
    row_titles = row_titles or {}
    rows = []
    for source, block in ((ours_label, ours), (paper_label, published)):
        for setting, summary in block.items():
            if not summary:
                continue
            row = {"source": source, "setting": row_titles.get(setting, str(setting))}
            row.update({METRIC_TITLES[k]: (100 * summary[k] if k in summary else "-") for k in keys})
            rows.append(row)
    return format_table(rows, ["setting"] + [METRIC_TITLES[k] for k in keys], index="source", digits=1)


def _grouped_bars(ax, blocks: dict, keys, title):
    names = list(blocks)
    width = 0.8 / max(len(names), 1)
    x = np.arange(len(keys))
    for i, name in enumerate(names):
        values = [100 * blocks[name].get(k, np.nan) for k in keys]
        bars = ax.bar(x + (i - (len(names) - 1) / 2) * width, values, width, label=name)
        ax.bar_label(bars, fmt="%.0f", padding=1, rotation=90 if len(names) * len(keys) > 9 else 0)
    ax.set_xticks(x, [METRIC_TITLES[k] for k in keys])
    ax.set_ylim(0, 108)
    ax.set_ylabel("%")
    ax.set_title(title)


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
    import matplotlib.pyplot as plt

    row_titles = row_titles or {}
    fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.0), sharey=True)
    _grouped_bars(axes[0], {row_titles.get(k, k): v for k, v in ours.items()}, keys, titled(ours_title, source))
    published = {row_titles.get(k, k): v for k, v in published.items() if v}
    if published:
        _grouped_bars(axes[1], published, keys, paper_title)
    else:
        axes[1].text(0.5, 0.5, "no published numbers", ha="center", va="center", transform=axes[1].transAxes)
        axes[1].set_title(paper_title)
    fig.suptitle(title)
    handles, labels = axes[0].get_legend_handles_labels()
    finish(fig)
    # One legend for both panels (the same settings), under them: inside a panel it would cover bars.
    fig.subplots_adjust(bottom=fig.subplotpars.bottom + 0.1)
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), frameon=False)
    return fig


def tau_table(sweep: dict, keys=OVERLAP_KEYS + BOUNDARY_KEYS + ("f_at_075",), every: int = 2) -> str:
    """The tau sweep as a table (every ``every``-th tau, plus the paper's 0.47 if present).

    Parameters
    ----------
    sweep : mapping
        ``{tau: summary}`` (a :class:`~zisvfm_lite.reproduce.experiments.TauSweepResult` or a dict).
    keys : sequence of str, default OVERLAP_KEYS + BOUNDARY_KEYS + ("f_at_075",)
        The metrics (columns).
    every : int, default 2
        Show every ``every``-th tau.

    Returns
    -------
    str
        The aligned table, in percent.
    """
    taus = sorted(sweep)
    shown = [t for i, t in enumerate(taus) if i % every == every - 1 or abs(t - PAPER_TAU) < 1e-9]
    rows = [{"tau": f"{t:.2f}", **{METRIC_TITLES[k]: 100 * sweep[t][k] for k in keys}} for t in shown]
    return format_table(rows, [METRIC_TITLES[k] for k in keys], index="tau", digits=1)


def best_tau(sweep: dict, key: str = "overlap_f") -> float:
    """The tau with the highest ``key`` (ties: the smallest tau).

    Parameters
    ----------
    sweep : mapping
        ``{tau: summary}``.
    key : str, default "overlap_f"
        The metric.

    Returns
    -------
    float
        The best tau.
    """
    taus = sorted(sweep)
    return taus[int(np.argmax([sweep[t][key] for t in taus]))]


def show_tau_sweep(sweep: dict, tau: float = PAPER_TAU, note: str | None = None, source=None):
    """Fig. 9 from this run: overlap (left) and boundary (right) P / R / F against tau.

    Parameters
    ----------
    sweep : mapping
        ``{tau: summary}``.
    tau : float, default PAPER_TAU
        The tau marked (the paper's 0.47).
    note : str, optional
        Printed under the plot (e.g. ``figure_9_note()``).
    source : object or bool, optional
        What made the sweep, for the title's tag.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib.pyplot as plt

    taus = np.array(sorted(sweep))
    fig, axes = plt.subplots(1, 2, figsize=(9.6, 3.8), sharey=True)
    for ax, keys, name in ((axes[0], OVERLAP_KEYS, "overlap"), (axes[1], BOUNDARY_KEYS, "boundary")):
        for k, style in zip(keys, ("o-", "s-", "^-")):
            ax.plot(taus, [100 * sweep[t][k] for t in taus], style, ms=3, label=METRIC_TITLES[k])
        ax.axvline(tau, color="gray", ls="--", lw=1)
        ax.text(tau, 2, f" tau = {tau}", color="dimgray")
        ax.set_xlabel("tau")
        ax.set_ylim(0, 100)
        ax.legend(loc="lower right")
        ax.set_title(f"{name} metrics, no point prompts")
    axes[0].set_ylabel("%")
    fig.suptitle(titled("tau sweep (the paper's Fig. 9 setting) on this run's scenes", source))
    if note:
        import textwrap

        fig.text(0.5, 0.0, textwrap.fill("paper: " + note, 110), ha="center", va="bottom")
        finish(fig)
        top = fig.subplotpars.top
        fig.subplots_adjust(bottom=fig.subplotpars.bottom + 0.045 * (1 + textwrap.fill(note, 110).count("\n")))
        fig.subplots_adjust(top=top)
        return fig
    finish(fig)
    return fig



def model_pairs_table(facts):
    """What swapping the models changes (:func:`zisvfm_lite.models.pairs.model_pair_facts` rows) as a table.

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
    from .common import RichTable

    rows = [{"model pair": f.pair + (" (paper)" if f.is_paper_pair else ""), "patch px": f.patch_size,
             "patch grid at 480 x 640": f"{f.patch_grid[0]} x {f.patch_grid[1]}", "licences": f.licences,
             "weights": f.weights} for f in facts]
    return RichTable(rows, ["model pair", "patch px", "patch grid at 480 x 640", "licences", "weights"],
                     notes=["The published numbers apply to the paper's pair only; tau = 0.47 was chosen on "
                            "DINOv2 ViT-B/14 keys (rerun the Fig. 9 sweep for another descriptor)."])
