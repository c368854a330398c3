"""The paper's published figures (Tables I-V), and which of them a run should be compared with.

The numbers live in ``published_results.json`` beside this module, transcribed once from the
paper's LaTeX source; they are keyed by table number (Roman), dataset, method (the paper's
row label) and metric, in percent. Fig. 9 (the tau sweep) has no numbers in the paper: the
figure file is not part of the source, so a sweep can only be compared with the trend the
text describes (:func:`figure_9_note`).

The result tables are in the paper's layout: Overlap P R F, Boundary P R F, F@.75, percent, one
decimal. Each metric column is followed by the paper's published value and the difference (ours
minus the paper's, computed from the one-decimal figures as printed) when any row has a published
counterpart. The same table is written as CSV, Markdown and LaTeX; a run that used the stand-in
backend is marked in every form (:data:`STANDIN_NOTE`).
"""
from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

# The paper's defaults for the settings its ablations vary (Sec. IV-A), re-exported from their one home.
from ..constants import PAPER_PAIR, PAPER_PROMPT, PAPER_TAU
from ..evaluation import METRIC_KEYS
from ..models.checkpoints import model_pair_label
from .records import SUMMARY_FILE, atomic_write_bytes, read_json

#: Method names of the runner -> the row label of Tables I and II.
METHOD_ROWS = {"sam-rgb": "SAM (RGB)", "sam-depth": "SAM (Depth)", "zisvfm-": "ZISVFM-", "zisvfm": "ZISVFM"}
#: Table V's row per prompt type.
PROMPT_ROWS = {"box": "Boxes", "random": "Random points", "kmedoids": "Cluster centers"}


@lru_cache(maxsize=1)
def published_results() -> dict:
    """The whole data file (``tables`` and ``figures``), parsed once.

    Returns
    -------
    dict
        The parsed ``published_results.json`` (cached: do not modify it).
    """
    return json.loads(resources.files(__package__).joinpath("published_results.json").read_text())


def published_row(table: str, dataset: str, method: str) -> dict:
    """One row of a published table: {metric: percent} (plus ``input`` where the table has it).

    Parameters
    ----------
    table : str
        The table number in Roman numerals ("I" to "V").
    dataset : str
        The dataset as the data file keys it (e.g. "ocid").
    method : str
        The paper's row label (e.g. "ZISVFM", "w/o", "Cluster centers").

    Returns
    -------
    dict
        A copy of the row.

    Raises
    ------
    ValueError
        Naming what is available when the table, dataset or row is unknown.
    """
    tables = published_results()["tables"]
    if table not in tables:
        raise ValueError(f"table: expected one of {sorted(tables)}, got {table!r}")
    entries = tables[table]["entries"]
    if dataset not in entries:
        raise ValueError(f"dataset: Table {table} has {sorted(entries)}, not {dataset!r}")
    if method not in entries[dataset]:
        raise ValueError(f"method: Table {table} ({dataset}) has rows {list(entries[dataset])}, not {method!r}")
    return dict(entries[dataset][method])


def figure_9_note() -> str:
    """Why a tau sweep has no published numbers to compare with.

    Returns
    -------
    str
        The note stored for Fig. 9.
    """
    return published_results()["figures"]["9"]["note"]


@dataclass(frozen=True)
class PublishedMatch:
    """The published row a run corresponds to, or why there is none."""

    table: str | None
    dataset: str
    row: str | None
    values: dict | None
    reason: str

    @property
    def reference(self) -> str:
        return f"Table {self.table}, {self.row}" if self.table else "-"


def published_match(method: str, dataset: str, config: dict) -> PublishedMatch:
    """Which published row a run of ``method`` on ``dataset`` with ``config`` reproduces.

    * tau other than 0.47: no numbers (Fig. 9 has none);
    * ZISVFM- without entropy weighting: Table IV "w/o" (overlap only); with it, Table I/II;
    * ZISVFM with box / random prompts: Table V (OCID only); with cluster centres, Table I/II;
    * SAM on RGB / depth: Table I (OCID, OSD) or Table II (HIOD).
    Other datasets (folder, bundled) have no published numbers, and neither has a model pair
    other than the paper's.

    Parameters
    ----------
    method : str
        The runner's method name ("zisvfm", "zisvfm-", "sam-rgb" or "sam-depth").
    dataset : str
        The dataset kind (e.g. "ocid").
    config : dict
        The run's configuration (``PipelineConfig.to_dict()``); missing keys take the paper's values.

    Returns
    -------
    PublishedMatch
        The table, row and values, or None for them and the reason in words.
    """
    tau = float(config.get("tau", PAPER_TAU))
    prompt = config.get("prompt_type", PAPER_PROMPT)
    uses_stage2 = method in ("zisvfm", "zisvfm-")
    main_table = {"ocid": "I", "osd": "I", "hiod": "II"}.get(dataset)
    sam, descriptor = config.get("sam_model", PAPER_PAIR[0]), config.get("vit_model", PAPER_PAIR[1])
    table, row, reason = None, None, None
    if main_table is None:
        reason = f"the paper reports no numbers for dataset {dataset!r}"
    elif sam != PAPER_PAIR[0] or (uses_stage2 and descriptor != PAPER_PAIR[1]):
        reason = (f"the paper's numbers come from SAM {PAPER_PAIR[0]} + DINOv2 {PAPER_PAIR[1]}; this run used "
                  f"{f'{sam} + {descriptor}' if uses_stage2 else sam}, so there is nothing published to compare with")
    elif uses_stage2 and abs(tau - PAPER_TAU) > 1e-9:
        reason = f"tau = {tau:g}: only tau = {PAPER_TAU} is tabulated; Fig. 9 has no numbers"
    elif uses_stage2 and not config.get("entropy_weighting", True):
        if method == "zisvfm-" and dataset in ("ocid", "osd"):
            table, row, reason = "IV", "w/o", "Table IV, without entropy weighting (overlap only)"
        else:
            reason = "without entropy weighting the paper reports only ZISVFM- on OCID and OSD (Table IV)"
    elif method == "zisvfm" and prompt != PAPER_PROMPT:
        if dataset == "ocid":
            table, row = "V", PROMPT_ROWS[prompt]
        else:
            reason = "the prompt ablation (Table V) is on OCID only"
    else:
        table, row = main_table, METHOD_ROWS[method]
    values = None if table is None else published_row(table, dataset, row)
    return PublishedMatch(table, dataset, row, values, reason or f"Table {table}, {row}")


# ----------------------------------------------------------------------------------------------
# Result tables in the paper's layout, the published values beside ours
# ----------------------------------------------------------------------------------------------

STANDIN_NOTE = ("stand-in models, not the paper's SAM/DINOv2: differences from the published numbers "
                "are expected")

METRIC_HEADERS = {"overlap_precision": "Overlap P", "overlap_recall": "Overlap R", "overlap_f": "Overlap F",
                  "boundary_precision": "Boundary P", "boundary_recall": "Boundary R", "boundary_f": "Boundary F",
                  "f_at_075": "F@.75"}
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
        return "stand-in" if self.is_standin else self.model_pair or "foundation"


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
    label = METHOD_ROWS.get(method, method)
    tau = float(config.get("tau", PAPER_TAU))
    prompt = config.get("prompt_type", PAPER_PROMPT)
    extras = [text for text, applies in (("w/o weighting", not config.get("entropy_weighting", True)),
                                         (f"{prompt} prompts", method == "zisvfm" and prompt != PAPER_PROMPT),
                                         (f"tau={tau:g}", abs(tau - PAPER_TAU) > 1e-9))
              if applies and method in ("zisvfm", "zisvfm-")]
    return f"{label} ({', '.join(extras)})" if extras else label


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
    # the models as tables name them: only the SAM model for the SAM baselines
    pair = model_pair_label(config.get("sam_model", PAPER_PAIR[0]), config.get("vit_model", PAPER_PAIR[1]))
    notes = [match.reason] + ([f"NOT COMPARABLE with the published numbers: covers {coverage}"]
                              if coverage and match.values else [])
    return TableRow(label=method_label(summary["method"], config), dataset=summary["dataset"],
                    n_frames=int(summary["n_evaluated"]), is_standin=bool(summary["is_standin"]),
                    values=dict(summary["metrics"]), published=match.values,
                    reference=match.reference, notes=notes,
                    model_pair=pair.split(" + ")[0] if summary["method"] in ("sam-rgb", "sam-depth") else pair,
                    coverage=coverage)


def _difference(ours: str | None, paper) -> str | None:
    """Ours minus the paper's, from the one-decimal figures as printed ("0.0", never "-0.0")."""
    diff = None if ours is None or paper is None else round(float(ours) - float(paper), 1)
    return None if diff is None else "0.0" if diff == 0 else f"{diff:+.1f}"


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
    wide = any(r.published for r in rows)
    header = list(LEADING_HEADERS)
    for name in (METRIC_HEADERS[k] for k in METRIC_KEYS):
        header += [name, f"{name} (paper)", f"{name} (diff)"] if wide else [name]
    return header + (["Paper ref"] if wide else [])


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
    published_columns = any(r.published for r in rows)
    for row in rows:
        cells = [row.label, row.dataset, str(row.n_frames), row.models]
        for key in METRIC_KEYS:
            ours = None if row.values.get(key) is None else f"{100.0 * float(row.values[key]):.1f}"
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
    writer.writerows([["" if c is None else c for c in cells] for cells in table_cells(rows)])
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
    wide = any(r.published for r in rows)
    spec = "llrl" + "|".join("ccc" if wide else "c" for _ in METRIC_KEYS) + ("|l" if wide else "")
    lines = ["% generated by zisvfm_lite.reproduce.published; values in percent"]
    if uses_standin(rows):
        lines.append(f"% NOTE: {STANDIN_NOTE}")
    lines += [f"% {note}" for note in coverage_notes(rows)]
    lines += [f"\\begin{{tabular}}{{{spec}}}", "\\hline"]
    if wide:
        groups = " & ".join(f"\\multicolumn{{3}}{{c}}{{{latex_escape(METRIC_HEADERS[k])}}}" for k in METRIC_KEYS)
        lines.append(" & " * (len(LEADING_HEADERS) - 1) + " & " + groups + " & \\\\")
        sub = " & ".join("ours & paper & $\\Delta$" for _ in METRIC_KEYS)
        lines.append(" & ".join(LEADING_HEADERS) + " & " + sub + " & Paper ref \\\\")
    else:
        lines.append(" & ".join(LEADING_HEADERS) + " & "
                     + " & ".join(latex_escape(METRIC_HEADERS[k]) for k in METRIC_KEYS) + " \\\\")
    lines.append("\\hline")
    lines += [" & ".join("--" if c is None else latex_escape(c) for c in cells) + " \\\\"
              for cells in table_cells(rows)]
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
    return {ext: atomic_write_bytes(prefix.with_name(f"{prefix.name}.{ext}"), render(rows).encode())
            for ext, render in (("csv", to_csv), ("md", to_markdown), ("tex", to_latex))}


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
