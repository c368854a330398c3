"""Ablations for notebook 05: entropy weighting (Table IV), the tau sweep (Fig. 9) and the
prompt types (Table V), computed on in-memory scenes and drawn beside the paper's numbers.

Each ablation re-uses one full run per scene (``evaluate_scenes``): the settings it varies
only change the cheap steps after the models (stage 2's scoring, the threshold, the prompts),
so those steps are re-run with the pipeline's own methods instead of running every model
again. The rows equal what ``ZISVFM(config with that setting).segment`` gives (the tests
check this).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..algorithms.background import remove_background_masks
from ..algorithms.label_maps import masks_to_labels
from ..evaluation.metrics import METRIC_KEYS, evaluate_frame, summarize
from .common import format_table, titled
from .evaluation import METRIC_TITLES
from .stage3 import PROMPT_TITLES, prompt_variants

OVERLAP_KEYS = ("overlap_precision", "overlap_recall", "overlap_f")
BOUNDARY_KEYS = ("boundary_precision", "boundary_recall", "boundary_f")
#: The paper's operating point (Sec. IV-A).
PAPER_TAU = 0.47
#: The tau values of the sweep: 0 to 1 in steps of 0.05 (the range of Fig. 9) and the paper's 0.47.
DEFAULT_TAUS = tuple(sorted(set(np.round(np.arange(0.0, 1.0001, 0.05), 2).tolist()) | {PAPER_TAU}))


def _variant(model, **changes):
    from ..pipeline import ZISVFM

    return ZISVFM(dataclasses.replace(model.config, **changes), backends=model.backends, verbose=False)


def _no_prompt_labels(evaluation, scores, tau):
    kept, _ = remove_background_masks(evaluation["result"].independent_proposals, scores, tau)
    return masks_to_labels(kept)


def entropy_weighting_ablation(model, evaluations) -> dict:
    """Table IV: ZISVFM- (no point prompts) with the heads weighted by Eq. (2) ("w") and with
    every head weighted 1 ("w/o"). Returns ``{"w/o": summary, "w": summary}`` (data-set means)."""
    out = {}
    for name, weighting in (("w/o", False), ("w", True)):
        variant = _variant(model, entropy_weighting=weighting)
        frames = []
        for e in evaluations:
            r = e["result"]
            scores = variant.background_scores(r.features, r.independent_proposals)[4]
            frames.append(evaluate_frame(_no_prompt_labels(e, scores, variant.config.tau), e["scene"].labels))
        out[name] = summarize(frames)
    return out


def tau_sweep(model, evaluations, taus=DEFAULT_TAUS) -> dict:
    """Fig. 9: ZISVFM- (no point prompts) at every tau; ``{tau: summary}``.

    The background scores do not depend on tau, so each scene's scores are computed once
    (with the model's weighting) and only the threshold moves.
    """
    scores = [_variant(model).background_scores(e["result"].features, e["result"].independent_proposals)[4]
              for e in evaluations]
    return {float(t): summarize([evaluate_frame(_no_prompt_labels(e, s, float(t)), e["scene"].labels)
                                 for e, s in zip(evaluations, scores)]) for t in taus}


def prompt_ablation(model, evaluations, prompt_types=("box", "random", "kmedoids")) -> dict:
    """Table V: full ZISVFM with box, random-point and K-Medoids-centre prompts on the same
    object proposals M_o; ``{prompt_type: summary}``."""
    frames = {kind: [] for kind in prompt_types}
    for e in evaluations:
        r = e["result"]
        variants = prompt_variants(model, e["scene"].rgb, r.kept_proposals, prompt_types)
        for kind, v in variants.items():
            frames[kind].append(evaluate_frame(masks_to_labels(v.masks), e["scene"].labels))
    return {kind: summarize(f) for kind, f in frames.items()}


def published_table(table: str, dataset: str, row: str) -> dict:
    """A published row as fractions (the JSON holds percent), or {} when it is unknown."""
    from ..reproduce.published import published_row

    try:
        values = published_row(table, dataset, row)
    except ValueError:
        return {}
    return {k: float(v) / 100.0 for k, v in values.items() if k in METRIC_KEYS}


def comparison_table(ours: dict, published: dict, keys=METRIC_KEYS, row_titles: dict | None = None,
                     ours_label: str = "this run", paper_label: str = "paper") -> str:
    """Rows of ``ours`` ({setting: summary}) and of ``published`` ({setting: values}) in percent,
    one decimal, with the source of each row in the first column."""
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
        ax.bar_label(bars, fmt="%.1f", fontsize=6, padding=1)
    ax.set_xticks(x, [METRIC_TITLES[k] for k in keys])
    ax.set_ylim(0, 105)
    ax.set_ylabel("%")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(title, fontsize=8)


def show_comparison(ours: dict, published: dict, keys, title: str, ours_title: str, paper_title: str,
                    row_titles: dict | None = None, source=None):
    """Two panels of grouped bars: this run's rows (left) and the paper's (right), each titled
    with the models and data that produced it, so the two are never mistaken for each other."""
    import matplotlib.pyplot as plt

    row_titles = row_titles or {}
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.4), sharey=True)
    _grouped_bars(axes[0], {row_titles.get(k, k): v for k, v in ours.items()}, keys, titled(ours_title, source))
    published = {row_titles.get(k, k): v for k, v in published.items() if v}
    if published:
        _grouped_bars(axes[1], published, keys, paper_title)
    else:
        axes[1].text(0.5, 0.5, "no published numbers", ha="center", va="center", transform=axes[1].transAxes)
        axes[1].set_title(paper_title, fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def tau_table(sweep: dict, keys=OVERLAP_KEYS + BOUNDARY_KEYS + ("f_at_075",), every: int = 2) -> str:
    """The tau sweep as a table (every ``every``-th tau, plus the paper's 0.47 if present)."""
    taus = sorted(sweep)
    shown = [t for i, t in enumerate(taus) if i % every == every - 1 or abs(t - PAPER_TAU) < 1e-9]
    rows = [{"tau": f"{t:.2f}", **{METRIC_TITLES[k]: 100 * sweep[t][k] for k in keys}} for t in shown]
    return format_table(rows, [METRIC_TITLES[k] for k in keys], index="tau", digits=1)


def best_tau(sweep: dict, key: str = "overlap_f") -> float:
    """The tau with the highest ``key`` (ties: the smallest tau)."""
    taus = sorted(sweep)
    return taus[int(np.argmax([sweep[t][key] for t in taus]))]


def show_tau_sweep(sweep: dict, tau: float = PAPER_TAU, note: str | None = None, source=None):
    """Fig. 9 from this run: overlap (left) and boundary (right) P / R / F against tau, with
    the paper's tau = 0.47 marked. ``note`` (e.g. ``figure_9_note()``) is printed under the plot."""
    import matplotlib.pyplot as plt

    taus = np.array(sorted(sweep))
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.4), sharey=True)
    for ax, keys, name in ((axes[0], OVERLAP_KEYS, "overlap"), (axes[1], BOUNDARY_KEYS, "boundary")):
        for k, style in zip(keys, ("o-", "s-", "^-")):
            ax.plot(taus, [100 * sweep[t][k] for t in taus], style, ms=3, label=METRIC_TITLES[k])
        ax.axvline(tau, color="gray", ls="--", lw=1)
        ax.text(tau, 2, f" tau = {tau}", color="gray", fontsize=7)
        ax.set_xlabel("tau")
        ax.set_ylim(0, 100)
        ax.legend(fontsize=7, loc="lower right")
        ax.set_title(f"{name} metrics, no point prompts")
    axes[0].set_ylabel("%")
    fig.suptitle(titled("tau sweep (the paper's Fig. 9 setting) on this run's scenes", source))
    if note:
        fig.text(0.5, -0.02, "paper: " + note, ha="center", va="top", fontsize=7, wrap=True)
    fig.tight_layout()
    return fig

