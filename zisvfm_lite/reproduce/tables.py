"""Result tables in the paper's layout: Overlap P R F, Boundary P R F, F@.75, percent, one decimal.

Each metric column is followed by the paper's published value and the difference (ours minus
the paper's, computed from the one-decimal figures as printed) when any row has a published
counterpart. The same table is written as CSV, Markdown and LaTeX; a run that used the
stand-in backend is marked in every form (:data:`STANDIN_NOTE`).
"""
from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

from ..constants import PAPER_PAIR, PAPER_PROMPT, PAPER_TAU
from ..evaluation import METRIC_KEYS
from ..models.registry import model_pair_label
from .published import published_match
from .records import SUMMARY_FILE, atomic_write_bytes, read_json

STANDIN_NOTE = ("stand-in models, not the paper's SAM/DINOv2: differences from the published numbers "
                "are expected")

METRIC_HEADERS = {"overlap_precision": "Overlap P", "overlap_recall": "Overlap R", "overlap_f": "Overlap F",
                  "boundary_precision": "Boundary P", "boundary_recall": "Boundary R", "boundary_f": "Boundary F",
                  "f_at_075": "F@.75"}
METHOD_LABELS = {"zisvfm": "ZISVFM", "zisvfm-": "ZISVFM-", "sam-rgb": "SAM (RGB)", "sam-depth": "SAM (Depth)"}
LEADING_HEADERS = ("Method", "Dataset", "Frames", "Models")
TEXT_HEADERS = ("Method", "Dataset", "Models", "Paper ref")


@dataclass
class TableRow:
    """One line of a results table.

    values: {metric: fraction in [0, 1] or None}; published: {metric: percent} or None;
    reference: where the published values come from ("Table I, ZISVFM" or "-"); coverage: how
    far the run falls short of the frames the paper used (:func:`~zisvfm_lite.scenes.datasets.paper_coverage`).
    """

    label: str
    dataset: str
    n_frames: int
    is_standin: bool
    values: dict
    published: dict | None = None
    reference: str = "-"
    notes: list = field(default_factory=list)
    model_pair: str | None = None
    coverage: str | None = None

    @property
    def models(self) -> str:
        """"stand-in", or the model pair that produced the row (e.g. "SAM vit_h + DINOv2 vitb14_reg")."""
        if self.is_standin:
            return "stand-in"
        return self.model_pair or "foundation"


def method_label(method: str, config: dict) -> str:
    """The paper's name of a method, with the ablation setting when it is not the default.

    Parameters
    ----------
    method : str
        The runner's method name.
    config : dict
        The run's configuration (``PipelineConfig.to_dict()``).

    Returns
    -------
    str
        E.g. "ZISVFM- (w/o weighting, tau=0.3)".
    """
    label = METHOD_LABELS.get(method, method)
    if method in ("zisvfm", "zisvfm-"):
        extras = []
        if not config.get("entropy_weighting", True):
            extras.append("w/o weighting")
        if method == "zisvfm" and config.get("prompt_type", PAPER_PROMPT) != PAPER_PROMPT:
            extras.append(f"{config['prompt_type']} prompts")
        if abs(float(config.get("tau", PAPER_TAU)) - PAPER_TAU) > 1e-9:
            extras.append(f"tau={float(config['tau']):g}")
        if extras:
            label += " (" + ", ".join(extras) + ")"
    return label


def row_from_summary(summary: dict) -> TableRow:
    """A table row from a run's (or a merge's) summary dict.

    Parameters
    ----------
    summary : dict
        The content of ``summary.json`` (``method``, ``dataset``, ``config``, ``n_evaluated``,
        ``is_standin``, ``metrics``).

    Returns
    -------
    TableRow
        The row, with the published values that match it (:func:`published_match`).
    """
    config = summary["config"]
    match = published_match(summary["method"], summary["dataset"], config)
    coverage = summary.get("paper_coverage")
    notes = [match.reason] + ([f"NOT COMPARABLE with the published numbers: covers {coverage}"]
                              if coverage and match.values else [])
    return TableRow(label=method_label(summary["method"], config), dataset=summary["dataset"],
                    n_frames=int(summary["n_evaluated"]), is_standin=bool(summary["is_standin"]),
                    values=dict(summary["metrics"]), published=match.values,
                    reference=match.reference, notes=notes, model_pair=run_model_pair(summary), coverage=coverage)


def run_model_pair(summary: dict) -> str:
    """The models a run used, as tables name them: only the SAM model for the SAM baselines.

    Parameters
    ----------
    summary : dict
        The run's summary (``method`` and ``config``).

    Returns
    -------
    str
        E.g. "SAM vit_h + DINOv2 vitb14_reg".
    """
    config = summary["config"]
    pair = model_pair_label(config.get("sam_model", PAPER_PAIR[0]), config.get("vit_model", PAPER_PAIR[1]))
    return pair.split(" + ")[0] if summary["method"] in ("sam-rgb", "sam-depth") else pair


def _percent(value) -> str | None:
    return None if value is None else f"{100.0 * float(value):.1f}"


def _difference(ours: str | None, paper) -> str | None:
    if ours is None or paper is None:
        return None
    diff = round(float(ours) - float(paper), 1)
    return "0.0" if diff == 0 else f"{diff:+.1f}"


def _with_published(rows) -> bool:
    return any(r.published for r in rows)


def table_header(rows) -> list[str]:
    """The column names; the paper and difference columns only when a row has published values.

    Parameters
    ----------
    rows : list of TableRow
        The table's rows.

    Returns
    -------
    list of str
        The header row.
    """
    header = list(LEADING_HEADERS)
    for key in METRIC_KEYS:
        name = METRIC_HEADERS[key]
        header.append(name)
        if _with_published(rows):
            header += [f"{name} (paper)", f"{name} (diff)"]
    if _with_published(rows):
        header.append("Paper ref")
    return header


def table_cells(rows) -> list[list[str | None]]:
    """The body of the table, one list per row; None marks an empty cell (no value).

    Parameters
    ----------
    rows : list of TableRow
        The table's rows.

    Returns
    -------
    list of list of str or None
        The cells, in :func:`table_header`'s order (values in percent, one decimal).
    """
    body = []
    published_columns = _with_published(rows)
    for row in rows:
        cells = [row.label, row.dataset, str(row.n_frames), row.models]
        for key in METRIC_KEYS:
            ours = _percent(row.values.get(key))
            cells.append(ours)
            if published_columns:
                paper = (row.published or {}).get(key)
                cells += [None if paper is None else f"{float(paper):.1f}", _difference(ours, paper)]
        if published_columns:
            cells.append(row.reference + (f"; NOT COMPARABLE: {row.coverage}" if row.coverage and row.published
                                          else ""))
        body.append(cells)
    return body


def coverage_notes(rows) -> list[str]:
    """The rows shown beside published numbers that cover fewer frames than the paper used.

    Parameters
    ----------
    rows : list of TableRow
        The table's rows.

    Returns
    -------
    list of str
        One sentence per such row.
    """
    return [f"NOT COMPARABLE with the published numbers: {r.label} on {r.dataset} covers {r.coverage}"
            for r in rows if r.coverage and r.published]


def uses_standin(rows) -> bool:
    """Whether any row comes from the stand-in models.

    Parameters
    ----------
    rows : list of TableRow
        The table's rows.

    Returns
    -------
    bool
        True when a row has ``is_standin``.
    """
    return any(r.is_standin for r in rows)


def to_csv(rows) -> str:
    """CSV: the header row, then one line per run; empty cells where there is no value.

    Parameters
    ----------
    rows : list of TableRow
        The table's rows.

    Returns
    -------
    str
        The CSV text.
    """
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(table_header(rows))
    for cells in table_cells(rows):
        writer.writerow(["" if c is None else c for c in cells])
    return out.getvalue()


def to_markdown(rows) -> str:
    """A GitHub Markdown table ('-' in empty cells), preceded by the stand-in note when it applies.

    Parameters
    ----------
    rows : list of TableRow
        The table's rows.

    Returns
    -------
    str
        The Markdown text.
    """
    header = table_header(rows)
    lines = []
    if uses_standin(rows):
        lines += [f"**Note:** {STANDIN_NOTE}.", ""]
    lines += [line for note in coverage_notes(rows) for line in (f"**{note}.**", "")]
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|" + "|".join("---" if h in TEXT_HEADERS else "---:" for h in header) + "|")
    for cells in table_cells(rows):
        lines.append("| " + " | ".join("-" if c is None else c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines) + "\n"


_LATEX_SPECIALS = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                   "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def latex_escape(text: str) -> str:
    """Escape LaTeX's special characters.

    Parameters
    ----------
    text : str
        Any text (converted with ``str``).

    Returns
    -------
    str
        The text with ``\\ & % $ # _ { } ~ ^`` escaped.
    """
    return "".join(_LATEX_SPECIALS.get(ch, ch) for ch in str(text))


def to_latex(rows) -> str:
    """A ``tabular`` in the paper's layout: metric groups over (ours, paper, $\\Delta$) columns.

    Parameters
    ----------
    rows : list of TableRow
        The table's rows.

    Returns
    -------
    str
        The LaTeX text (with the stand-in note when it applies).
    """
    published_columns = _with_published(rows)
    per_metric = 3 if published_columns else 1
    n_cols = len(LEADING_HEADERS) + per_metric * len(METRIC_KEYS) + (1 if published_columns else 0)
    spec = "llrl" + "|".join("c" * per_metric for _ in METRIC_KEYS) + ("|l" if published_columns else "")
    lines = ["% generated by zisvfm_lite.reproduce.tables; values in percent"]
    if uses_standin(rows):
        lines.append(f"% NOTE: {STANDIN_NOTE}")
    lines += [f"% {note}" for note in coverage_notes(rows)]
    lines += [f"\\begin{{tabular}}{{{spec}}}", "\\hline"]
    if published_columns:
        groups = " & ".join(f"\\multicolumn{{3}}{{c}}{{{latex_escape(METRIC_HEADERS[k])}}}" for k in METRIC_KEYS)
        lines.append(" & " * (len(LEADING_HEADERS) - 1) + " & " + groups + " & \\\\")
        sub = " & ".join("ours & paper & $\\Delta$" for _ in METRIC_KEYS)
        lines.append(" & ".join(LEADING_HEADERS) + " & " + sub + " & Paper ref \\\\")
    else:
        lines.append(" & ".join(LEADING_HEADERS) + " & "
                     + " & ".join(latex_escape(METRIC_HEADERS[k]) for k in METRIC_KEYS) + " \\\\")
    lines.append("\\hline")
    for cells in table_cells(rows):
        assert len(cells) == n_cols
        lines.append(" & ".join("--" if c is None else latex_escape(c) for c in cells) + " \\\\")
    lines += ["\\hline", "\\end{tabular}"]
    if uses_standin(rows):
        lines.append(f"\\\\[2pt]\\footnotesize{{Note: {latex_escape(STANDIN_NOTE)}.}}")
    lines += [f"\\\\[2pt]\\footnotesize{{{latex_escape(note)}.}}" for note in coverage_notes(rows)]
    return "\n".join(lines) + "\n"


def format_console(rows) -> str:
    """What the runner prints: the Markdown table (with its notes), then each row's published reference.

    Parameters
    ----------
    rows : list of TableRow
        The table's rows.

    Returns
    -------
    str
        The text.
    """
    return to_markdown(rows) + "".join(f"  {r.label} on {r.dataset}: {n}\n" for r in rows for n in r.notes)


def write_tables(rows, prefix) -> dict[str, Path]:
    """Write ``PREFIX.csv``, ``PREFIX.md`` and ``PREFIX.tex`` (atomically).

    Parameters
    ----------
    rows : list of TableRow
        The table's rows.
    prefix : str or pathlib.Path
        The files' path without extension (its folder is created when missing).

    Returns
    -------
    dict of str to pathlib.Path
        The written files under ``"csv"``, ``"md"`` and ``"tex"``.
    """
    prefix = Path(prefix)
    prefix.parent.mkdir(parents=True, exist_ok=True)
    paths = {}
    for ext, render in (("csv", to_csv), ("md", to_markdown), ("tex", to_latex)):
        paths[ext] = atomic_write_bytes(prefix.with_name(prefix.name + f".{ext}"), render(rows).encode())
    return paths


def table_for_runs(run_dirs, prefix=None) -> list[TableRow]:
    """One row per run (or merged) folder, read from each folder's ``summary.json``.

    Parameters
    ----------
    run_dirs : iterable of str or pathlib.Path
        The run or merged folders.
    prefix : str or pathlib.Path, optional
        Also write the table there (:func:`write_tables`).

    Returns
    -------
    list of TableRow
        One row per folder, in order.

    Raises
    ------
    FileNotFoundError
        If a folder has no ``summary.json`` (the run is not finished or merged).
    """
    rows = []
    for folder in run_dirs:
        path = Path(folder) / SUMMARY_FILE
        if not path.exists():
            raise FileNotFoundError(f"{folder}: no {SUMMARY_FILE}; finish (or merge) that run first")
        rows.append(row_from_summary(read_json(path)))
    if prefix is not None:
        write_tables(rows, prefix)
    return rows
