"""The paper's published figures (Tables I-V), and which of them a run should be compared with.

The numbers live in ``published_results.json`` beside this module, transcribed once from the
paper's LaTeX source; they are keyed by table number (Roman), dataset, method (the paper's
row label) and metric, in percent. Fig. 9 (the tau sweep) has no numbers in the paper: the
figure file is not part of the source, so a sweep can only be compared with the trend the
text describes (:data:`FIGURE_9_NOTE`).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

# The paper's defaults for the settings its ablations vary (Sec. IV-A), re-exported from their one home.
from ..constants import PAPER_PAIR, PAPER_PROMPT, PAPER_TAU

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
    text = resources.files(__package__).joinpath("published_results.json").read_text()
    return json.loads(text)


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
    weighting = bool(config.get("entropy_weighting", True))
    prompt = config.get("prompt_type", PAPER_PROMPT)
    uses_stage2 = method in ("zisvfm", "zisvfm-")
    main_table = {"ocid": "I", "osd": "I", "hiod": "II"}.get(dataset)
    if main_table is None:
        return PublishedMatch(None, dataset, None, None, f"the paper reports no numbers for dataset {dataset!r}")
    sam, descriptor = config.get("sam_model", PAPER_PAIR[0]), config.get("vit_model", PAPER_PAIR[1])
    if sam != PAPER_PAIR[0] or (uses_stage2 and descriptor != PAPER_PAIR[1]):
        used = f"{sam} + {descriptor}" if uses_stage2 else sam
        return PublishedMatch(None, dataset, None, None,
                              f"the paper's numbers come from SAM {PAPER_PAIR[0]} + DINOv2 {PAPER_PAIR[1]}; "
                              f"this run used {used}, so there is nothing published to compare with")
    if uses_stage2 and abs(tau - PAPER_TAU) > 1e-9:
        return PublishedMatch(None, dataset, None, None,
                              f"tau = {tau:g}: only tau = {PAPER_TAU} is tabulated; Fig. 9 has no numbers")
    if uses_stage2 and not weighting:
        if method != "zisvfm-" or dataset not in ("ocid", "osd"):
            return PublishedMatch(None, dataset, None, None,
                                  "without entropy weighting the paper reports only ZISVFM- on OCID and OSD "
                                  "(Table IV)")
        return PublishedMatch("IV", dataset, "w/o", published_row("IV", dataset, "w/o"),
                              "Table IV, without entropy weighting (overlap only)")
    if method == "zisvfm" and prompt != PAPER_PROMPT:
        if dataset != "ocid":
            return PublishedMatch(None, dataset, None, None, "the prompt ablation (Table V) is on OCID only")
        row = PROMPT_ROWS[prompt]
        return PublishedMatch("V", dataset, row, published_row("V", dataset, row), f"Table V, {row}")
    row = METHOD_ROWS[method]
    return PublishedMatch(main_table, dataset, row, published_row(main_table, dataset, row),
                          f"Table {main_table}, {row}")
