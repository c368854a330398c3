"""Lesson 06 (and 05's tables): the reproduction runner from a notebook, its runs read back as tables.

The work is done by :mod:`zisvfm_lite.reproduce` (resumable per-frame records, the paper's
table layout with the published numbers beside ours); :func:`run_methods` runs several methods
with one set of models, and the functions below read the runs (and the paper's numbers) back as
rich tables and sweeps that :mod:`zisvfm_lite.viz` draws.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from ..constants import PAPER_TAU
from ..evaluation import METRIC_KEYS
from ..pipeline import resolve_backends
from ..reproduce.published import figure_9_note, published_results, published_row
from ..reproduce.records import read_json
from ..reproduce.runner import run_reproduction
from ..reproduce.sweep import TAUS, TauSweepResult, best_tau
from ..reproduce.tables import (METRIC_HEADERS, STANDIN_NOTE, table_cells, table_for_runs, table_header,
                                uses_standin)
from ..scenes.datasets import open_dataset
from ..viz.ablations import BOUNDARY_KEYS, OVERLAP_KEYS, show_tau_sweep
from ..viz.common import RichTable
from ..viz.evaluation import METRIC_TITLES

#: The methods of Tables I and II, in the paper's row order.
PAPER_METHODS = ("sam-rgb", "sam-depth", "zisvfm-", "zisvfm")
NO_SWEEP = "no tau sweep: include 'zisvfm-' in methods"


def reproduction_folder(output_dir=None) -> Path:
    """Where a notebook's runs go.

    Parameters
    ----------
    output_dir : str or Path or None
        The notebook's output folder; None or "" for an interactive session that should
        leave nothing behind.

    Returns
    -------
    Path
        ``<output_dir>/reproduction`` (created), or a new temporary folder.
    """
    if output_dir in (None, ""):
        return Path(tempfile.mkdtemp(prefix="zisvfm-reproduction-"))
    folder = Path(output_dir) / "reproduction"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def run_methods(dataset: str, root, methods, folder, config, limit=None, taus=TAUS, backends=None) -> dict:
    """Run every method of ``methods`` over the dataset into ``folder/<method>``, quietly and resumably.

    The models are built once and shared by all methods (loading SAM ViT-H once instead of
    four times); calling this again with the same arguments skips the frames already recorded.

    Parameters
    ----------
    dataset, root : str, path
        As for :func:`zisvfm_lite.scenes.datasets.open_dataset`.
    methods : sequence of str
        Some of :data:`PAPER_METHODS`.
    folder : path
        Where the run folders go.
    config : PipelineConfig
        The pipeline configuration (``point_prompts`` is set per method).
    limit : int or None
        Only the first ``limit`` frames.
    taus : str or sequence of float or None
        The Fig. 9 sweep of the ZISVFM- run (default: the kit's one grid; None: no sweep).
    backends : Backends or None
        The model roles (default: those ``config`` names, built once here).

    Returns
    -------
    dict
        ``{method: run folder}`` in the order of ``methods``.
    """
    methods = list(methods)
    unknown = [m for m in methods if m not in PAPER_METHODS]
    if unknown:
        raise ValueError(f"methods: expected some of {PAPER_METHODS}, got {unknown}")
    reader = open_dataset(dataset, root)
    backends = backends if backends is not None else resolve_backends(config, verbose=False)
    runs = {}
    for method in methods:
        runs[method] = Path(folder) / method
        run_reproduction(dataset, root, method, runs[method], config=config, limit=limit, backends=backends,
                         progress=False, plots=True, reader=reader, verbose=False,
                         taus=taus if method == "zisvfm-" else None)
    return runs


def stored_tau_sweep(run_dir) -> TauSweepResult:
    """The Fig. 9 sweep a ZISVFM- run stored (``tau_sweep.json``).

    Parameters
    ----------
    run_dir : path
        A run folder made with ``taus=...``.

    Returns
    -------
    TauSweepResult
        ``{tau: summary}``.
    """
    path = Path(run_dir) / "tau_sweep.json"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: no tau_sweep.json; run zisvfm- with taus=... first")
    return TauSweepResult.from_stored(read_json(path))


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
    try:
        values = published_row(table, dataset, row)
    except ValueError:
        return {}
    return {k: float(v) / 100.0 for k, v in values.items() if k in METRIC_KEYS}


def tau_table(sweep, keys=OVERLAP_KEYS + BOUNDARY_KEYS + ("f_at_075",), step: float = 0.05) -> RichTable:
    """The tau sweep as a table: the taus on a ``step`` grid, the paper's 0.47 and the best tau (marked).

    Parameters
    ----------
    sweep : mapping
        ``{tau: summary}`` (a :class:`~zisvfm_lite.reproduce.sweep.TauSweepResult` or a dict).
    keys : sequence of str, default OVERLAP_KEYS + BOUNDARY_KEYS + ("f_at_075",)
        The metrics (columns), in percent.
    step : float, default 0.05
        Show the taus that are whole multiples of ``step`` (to 1e-6).

    Returns
    -------
    RichTable
        One row per tau shown; the best tau (:func:`~zisvfm_lite.reproduce.sweep.best_tau`) is
        always among them, marked "best O-F".
    """
    best = best_tau(sweep)
    shown = [t for t in sorted(sweep) if abs(t / step - round(t / step)) < 1e-6 or t in (best, PAPER_TAU)]
    rows = [{"tau": f"{t:.2f}", "": "best O-F" if t == best else ("paper" if t == PAPER_TAU else ""),
             **{METRIC_TITLES[k]: 100 * sweep[t][k] for k in keys}} for t in shown]
    return RichTable(rows, ["tau", ""] + [METRIC_TITLES[k] for k in keys],
                     notes=[f"best O-F: the largest overlap F, on a tie the smallest tau (tau = {best:.2f})"])


def results_table(runs: dict) -> RichTable:
    """The runs as the paper's table, in percent, one decimal: this run's row, then the paper's and the difference.

    The paper's row and the difference (ours minus the paper's, :func:`~zisvfm_lite.reproduce.tables.table_cells`)
    follow a run where the paper has that row; each note is shown once under the table.

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}`` (:func:`run_methods`); each folder holds a finished run's
        ``summary.json``.

    Returns
    -------
    RichTable
        Up to three rows per run.
    """
    rows = table_for_runs(list(runs.values()))
    header, body = table_header(rows), []
    for row, cells in zip(rows, table_cells(rows)):
        named = dict(zip(header, cells))
        for source, suffix in (("this run", ""), ("paper", " (paper)"), ("difference", " (diff)")):
            if suffix and not row.published:
                continue
            body.append({"method": "" if suffix else row.label, "models": "" if suffix else row.models,
                         "row": source, **{METRIC_TITLES[k]: named[METRIC_HEADERS[k] + suffix] or "-"
                                           for k in METRIC_KEYS}})
    row_notes = [[f"data: {r.dataset}, {r.n_frames} frames"] + [n for n in r.notes if n] for r in rows]
    notes = []
    for note in dict.fromkeys(n for ns in row_notes for n in ns):
        labels = [r.label for r, ns in zip(rows, row_notes) if note in ns]
        notes.append(f"{note} (all rows)" if len(labels) == len(rows) else f"{', '.join(labels)}: {note}")
    if uses_standin(rows):
        notes.append(f"Note: {STANDIN_NOTE}.")
    return RichTable(body, ["method", "models", "row"] + [METRIC_TITLES[k] for k in METRIC_KEYS], notes=notes)


def run_rows(runs: dict) -> list:
    """The :class:`~zisvfm_lite.reproduce.tables.TableRow` of every run, in ``runs`` order (for ``viz.show_runs``).

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}`` (:func:`run_methods`).

    Returns
    -------
    list of TableRow
        One per run.
    """
    return table_for_runs(list(runs.values()))


def published_reference(dataset: str) -> RichTable:
    """The paper's own table for ``dataset``, in percent.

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
    table, shown = {"ocid": ("I", "ocid"), "osd": ("I", "osd"), "hiod": ("II", "hiod")}.get(dataset, ("I", "ocid"))
    entries = published_results()["tables"][table]["entries"][shown]
    rows = [{"method": name, **{METRIC_TITLES[k]: float(v[k]) if k in v else "-" for k in METRIC_KEYS}}
            for name, v in entries.items()]
    head = (f"published, Table {table} ({shown.upper()}, SAM ViT-H + DINOv2 ViT-B/14)" if shown == dataset else
            f"the paper reports no numbers for {dataset!r}; for reference, Table {table} on {shown.upper()} "
            "(other models, other data)")
    return RichTable(rows, ["method"] + [METRIC_TITLES[k] for k in METRIC_KEYS], notes=[head])


def _run_sweep(runs: dict):
    run = runs.get("zisvfm-")
    if run is None or not (Path(run) / "tau_sweep.json").is_file():
        return None, False
    return stored_tau_sweep(run), bool(read_json(Path(run) / "tau_sweep.json").get("is_standin"))


def show_run_sweep(runs: dict):
    """The Fig. 9 sweep of the ZISVFM- run in ``runs`` (``viz.show_tau_sweep``).

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}`` (:func:`run_methods`).

    Returns
    -------
    matplotlib.figure.Figure
        The sweep, or a note figure when there is no stored sweep.
    """
    sweep, is_standin = _run_sweep(runs)
    if sweep is not None:
        return show_tau_sweep(sweep, note=figure_9_note(), source=is_standin)
    fig, ax = plt.subplots(figsize=(5, 1.2))
    ax.text(0.5, 0.5, NO_SWEEP, ha="center", va="center")
    ax.set_axis_off()
    return fig


def sweep_summary(runs: dict):
    """The stored sweep's table (:func:`tau_table`, the best tau's row included).

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}``.

    Returns
    -------
    RichTable or str
        The table, whose notes name the best tau and the paper's; a note when there is no stored sweep.
    """
    sweep, _ = _run_sweep(runs)
    if sweep is None:
        return NO_SWEEP
    table = tau_table(sweep)
    table.notes.append("paper: overlap F peaks near tau = 0.47 on OCID (Fig. 9's text)")
    return table
