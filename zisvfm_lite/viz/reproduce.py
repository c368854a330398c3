"""Notebook 06: the reproduction runner driven from a notebook, its tables and figures.

The work is done by :mod:`zisvfm_lite.reproduce` (resumable per-frame records, the paper's
table layout with the published numbers beside ours); these helpers run several methods in
one go, re-use one set of models for all of them, and draw the results.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ..evaluation.metrics import METRIC_KEYS
from .common import format_table, titled
from .evaluation import METRIC_TITLES

#: The methods of Tables I and II, in the paper's row order.
PAPER_METHODS = ("sam-rgb", "sam-depth", "zisvfm-", "zisvfm")


def reproduction_folder(output_dir=None) -> Path:
    """Where the runs go: ``<output_dir>/reproduction``, or a new temporary folder when
    ``output_dir`` is None (an interactive session that should leave nothing behind)."""
    if output_dir in (None, ""):
        return Path(tempfile.mkdtemp(prefix="zisvfm-reproduction-"))
    folder = Path(output_dir) / "reproduction"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def run_methods(dataset: str, root, methods, folder, config, limit=None, taus=None, backends=None) -> dict:
    """Run every method of ``methods`` over the dataset into ``folder/<method>``.

    The models (``backends``, default: those ``config.backend`` names) are built once and
    shared by all methods (loading SAM ViT-H once instead of four times). Runs are resumable: calling this again with the same
    arguments skips the frames already recorded. With ``taus``, the ZISVFM- run also stores
    the Fig. 9 sweep. Returns ``{method: run folder}``. Prints nothing (progress off).
    """
    from ..pipeline import resolve_backends
    from ..reproduce import run_reproduction
    from ..scenes.datasets import open_dataset

    _quiet_tqdm_import()
    methods = list(methods)
    unknown = [m for m in methods if m not in PAPER_METHODS]
    if unknown:
        raise ValueError(f"methods: expected some of {PAPER_METHODS}, got {unknown}")
    reader = open_dataset(dataset, root)
    backends = backends if backends is not None else resolve_backends(config, verbose=False)
    runs = {}
    for method in methods:
        out = Path(folder) / method
        run_reproduction(dataset, root, method, out, config=config, limit=limit, backends=backends,
                         progress=False, plots=True, reader=reader, verbose=False,
                         tau_sweep=taus if method == "zisvfm-" else None)
        runs[method] = out
    return runs


def _quiet_tqdm_import() -> None:
    """Import ``tqdm.auto`` (the runner's progress bar) without its "IProgress not found"
    warning, which it prints in a kernel without ipywidgets even when the bar is disabled."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import tqdm.auto  # noqa: F401


def results_table(runs: dict) -> str:
    """The runs as the paper's table (Markdown: ours, the paper's value and the difference per
    metric where the paper has one), the stand-in note and each row's published reference."""
    from ..reproduce.tables import format_console, table_for_runs

    return format_console(table_for_runs(list(runs.values())))


def run_rows(runs: dict):
    """The :class:`~zisvfm_lite.reproduce.tables.TableRow` of every run, in ``runs`` order."""
    from ..reproduce.tables import table_for_runs

    return table_for_runs(list(runs.values()))


def published_reference(dataset: str) -> str:
    """The paper's own table for ``dataset`` (Table I for OCID / OSD, II for HIOD), in percent;
    for a dataset the paper did not use, Table I on OCID, labelled as such."""
    from ..reproduce.published import published_results

    tables = published_results()["tables"]
    table, shown = {"ocid": ("I", "ocid"), "osd": ("I", "osd"), "hiod": ("II", "hiod")}.get(dataset, ("I", "ocid"))
    entries = tables[table]["entries"][shown]
    rows = [{"method": name, **{METRIC_TITLES[k]: float(v[k]) if k in v else "-" for k in METRIC_KEYS}}
            for name, v in entries.items()]
    head = (f"published, Table {table} ({shown.upper()}, SAM ViT-H + DINOv2 ViT-B/14):" if shown == dataset else
            f"the paper reports no numbers for {dataset!r}; for reference, Table {table} on {shown.upper()} "
            "(other models, other data):")
    return head + "\n" + format_table(rows, [METRIC_TITLES[k] for k in METRIC_KEYS], index="method", digits=1)


def show_runs(runs: dict, title: str | None = None):
    """Grouped bars of every run's seven figures, with the paper's value of the same row as a
    black tick where the paper has one."""
    import matplotlib.pyplot as plt

    rows = run_rows(runs)
    if not rows:
        raise ValueError("runs: expected at least one finished run, got none")
    fig, ax = plt.subplots(figsize=(11, 3.6))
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
    ax.legend(fontsize=7, ncol=len(rows) + 1, loc="upper center", bbox_to_anchor=(0.5, -0.1))
    dataset = rows[0].dataset
    ax.set_title(titled(title or f"the paper's methods on {dataset} ({rows[0].n_frames} frames)",
                        any(r.is_standin for r in rows)))
    fig.tight_layout()
    return fig


def sweep_from_run(run_dir) -> dict:
    """The Fig. 9 sweep stored by a ZISVFM- run (``tau_sweep.json``) as ``{tau: {metric: value}}``,
    the form :func:`zisvfm_lite.viz.ablations.show_tau_sweep` draws."""
    from ..reproduce.records import read_json

    path = Path(run_dir) / "tau_sweep.json"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: no tau_sweep.json; run zisvfm- with taus=... first")
    data = read_json(path)
    return {float(t): {k: float(data["metrics"][k][i]) for k in METRIC_KEYS} for i, t in enumerate(data["taus"])}


def show_worst_frames(run_dir, width: int = 960):
    """The runner's own gallery of the run's worst frames (``worst_frames.png``), for display,
    scaled to ``width`` pixels and JPEG-compressed so the notebook stays small."""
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
    """The Fig. 9 sweep of the ZISVFM- run in ``runs`` (a note figure when there is none)."""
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
    """Where the stored sweep's overlap F peaks, and its value at the paper's tau = 0.47."""
    from .ablations import PAPER_TAU, best_tau

    if "zisvfm-" not in runs or not (Path(runs["zisvfm-"]) / "tau_sweep.json").is_file():
        return "no tau sweep: include 'zisvfm-' in methods"
    sweep = sweep_from_run(runs["zisvfm-"])
    best = best_tau(sweep)
    nearest = min(sweep, key=lambda t: abs(t - PAPER_TAU))
    return (f"overlap F peaks at tau = {best:.2f} ({100 * sweep[best]['overlap_f']:.1f} %); "
            f"at tau = {nearest:.2f}: {100 * sweep[nearest]['overlap_f']:.1f} % (paper: the peak is near 0.47 on OCID)")
