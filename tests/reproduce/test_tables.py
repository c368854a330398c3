"""The results tables (CSV / Markdown / LaTeX) and the transcription of the paper's numbers."""
from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import pytest

from zisvfm_lite.evaluation import METRIC_KEYS
from zisvfm_lite.reproduce.published import published_match, published_results, published_row
from zisvfm_lite.reproduce.published import (STANDIN_NOTE, TableRow, format_console, latex_escape, method_label,
                                          row_from_summary, to_csv, to_latex, to_markdown, write_tables)

PAPER = Path(__file__).resolve().parents[2].parent / "shared" / "paper" / "zisvfm_paper.tex"


def known_rows():
    a = TableRow("ZISVFM", "ocid", 10, True,
                 values=dict(zip(METRIC_KEYS, [0.9251, 0.8, 0.85449, 0.7, 0.71234, 0.0, 1.0])),
                 published=published_row("I", "ocid", "ZISVFM"), reference="Table I, ZISVFM")
    b = TableRow("ZISVFM- (w/o weighting)", "osd", 3, False,
                 values=dict(zip(METRIC_KEYS, [0.75, 0.7, 0.72, 0.5, 0.5, 0.5, None])),
                 published=published_row("IV", "osd", "w/o"), reference="Table IV, w/o")
    c = TableRow("SAM (RGB)", "bundled", 5, True, values=dict(zip(METRIC_KEYS, [0.3] * 7)))
    return [a, b, c]


HEADER = (["Method", "Dataset", "Frames", "Models"]
          + sum([[n, f"{n} (paper)", f"{n} (diff)"] for n in
                 ("Overlap P", "Overlap R", "Overlap F", "Boundary P", "Boundary R", "Boundary F", "F@.75")], [])
          + ["Paper ref"])
# Hand-computed: ours in percent to one decimal, the paper's value, ours (as printed) minus the paper's.
ROW_A = ["ZISVFM", "ocid", "10", "stand-in",
         "92.5", "92.5", "0.0", "80.0", "86.1", "-6.1", "85.4", "89.2", "-3.8",
         "70.0", "84.5", "-14.5", "71.2", "82.4", "-11.2", "0.0", "83.5", "-83.5", "100.0", "87.0", "+13.0",
         "Table I, ZISVFM"]
ROW_B = ["ZISVFM- (w/o weighting)", "osd", "3", "foundation",
         "75.0", "71.8", "+3.2", "70.0", "72.1", "-2.1", "72.0", "71.9", "+0.1",
         "50.0", "", "", "50.0", "", "", "50.0", "", "", "", "", "", "Table IV, w/o"]
ROW_C = ["SAM (RGB)", "bundled", "5", "stand-in"] + sum([["30.0", "", ""] for _ in range(7)], []) + ["-"]


def test_csv_cell_by_cell():
    rows = list(csv.reader(io.StringIO(to_csv(known_rows()))))
    assert rows == [HEADER, ROW_A, ROW_B, ROW_C]


def test_markdown_cell_by_cell():
    lines = to_markdown(known_rows()).splitlines()
    assert lines[0] == f"**Note:** {STANDIN_NOTE}." and lines[1] == ""
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]
    assert cells[0] == HEADER
    assert cells[1][:4] == ["---", "---", "---:", "---"] and cells[1][-1] == "---"
    assert set(cells[1][4:-1]) == {"---:"}
    expected = [[c if c else "-" for c in row] for row in (ROW_A, ROW_B, ROW_C)]
    assert cells[2:] == expected


def test_latex_cells():
    text = to_latex(known_rows())
    lines = text.splitlines()
    assert lines[1] == f"% NOTE: {STANDIN_NOTE}"
    assert "\\multicolumn{3}{c}{Overlap P}" in text and "\\multicolumn{3}{c}{F@.75}" in text
    body = [line for line in lines if line.startswith(("ZISVFM", "SAM"))]
    first = [c.strip() for c in body[0].removesuffix("\\\\").split("&")]
    assert first[:10] == ["ZISVFM", "ocid", "10", "stand-in", "92.5", "92.5", "0.0", "80.0", "86.1", "-6.1"]
    second = [c.strip() for c in body[1].removesuffix("\\\\").split("&")]
    assert second[13:16] == ["50.0", "--", "--"] and second[-1] == "Table IV, w/o"
    assert len(first) == len(HEADER) == len(second)
    assert latex_escape("a_b&c%#$") == r"a\_b\&c\%\#\$"


def test_without_published_values_the_paper_columns_are_left_out(tmp_path):
    rows = [known_rows()[2]]
    assert list(csv.reader(io.StringIO(to_csv(rows))))[0] == ["Method", "Dataset", "Frames", "Models", "Overlap P",
                                                                "Overlap R", "Overlap F", "Boundary P",
                                                                "Boundary R", "Boundary F", "F@.75"]
    paths = write_tables(rows, tmp_path / "t")
    assert sorted(p.name for p in paths.values()) == ["t.csv", "t.md", "t.tex"]
    assert "stand-in models" in format_console(rows)
    foundation = [TableRow("SAM (RGB)", "ocid", 1, False, values=rows[0].values)]
    assert "stand-in" not in to_markdown(foundation) and "NOTE" not in to_latex(foundation)


def test_published_values_spot_checks():
    # Read off the paper by eye (Tables I-V).
    assert published_row("I", "osd", "ZISVFM")["boundary_precision"] == 61.7
    assert published_row("I", "ocid", "SAM (Depth)")["overlap_recall"] == 86.4
    assert published_row("II", "hiod", "MSMFormer+")["f_at_075"] == 78.7
    assert published_row("III", "ocid", "UOAIS-Net*")["boundary_f"] == 84.7
    assert published_row("IV", "ocid", "w/o") == {"overlap_precision": 88.9, "overlap_recall": 87.4,
                                                  "overlap_f": 87.9}
    assert published_row("V", "ocid", "Random points")["boundary_f"] == 82.8
    # ZISVFM- with weighting is Table I's ZISVFM- row; cluster centres are Table I's ZISVFM row.
    assert published_row("IV", "osd", "w")["overlap_f"] == published_row("I", "osd", "ZISVFM-")["overlap_f"]
    for key in METRIC_KEYS[:6]:
        assert published_row("V", "ocid", "Cluster centers")[key] == published_row("I", "ocid", "ZISVFM")[key]
    assert published_results()["figures"]["9"]["numbers"] is None
    with pytest.raises(ValueError, match="rows"):
        published_row("I", "ocid", "SAM")


def test_published_values_match_the_paper_source():
    """Every number of every table, in order, against the decimals in the paper's tabular."""
    if not PAPER.is_file():
        pytest.skip("the paper's source (../shared/paper) is not here")
    tex = PAPER.read_text()
    for table, info in published_results()["tables"].items():
        end = tex.index(f"\\label{{{info['label']}}}")
        body = tex[tex.rfind("\\begin{tabular}", 0, end):end]
        in_tex = [float(x) for x in re.findall(r"(?<![\w.])\d+\.\d(?![\w.])", body)]
        datasets = list(info["entries"])
        methods = list(info["entries"][datasets[0]])
        ours = [info["entries"][d][m][k] for m in methods for d in datasets for k in info["metrics"]]
        assert ours == in_tex, table


def test_which_published_row_a_run_compares_with():
    default = {"tau": 0.47, "entropy_weighting": True, "prompt_type": "kmedoids"}
    assert published_match("zisvfm", "ocid", default).reference == "Table I, ZISVFM"
    assert published_match("sam-depth", "hiod", default).reference == "Table II, SAM (Depth)"
    assert published_match("zisvfm-", "osd", dict(default, entropy_weighting=False)).reference == "Table IV, w/o"
    assert published_match("zisvfm", "ocid", dict(default, prompt_type="box")).reference == "Table V, Boxes"
    assert published_match("zisvfm", "hiod", dict(default, prompt_type="random")).values is None
    no_fig9 = published_match("zisvfm-", "ocid", dict(default, tau=0.3))
    assert no_fig9.values is None and "Fig. 9 has no numbers" in no_fig9.reason
    assert published_match("sam-rgb", "bundled", default).values is None
    # The SAM baselines do not use tau, so a changed tau does not hide their published row.
    assert published_match("sam-rgb", "osd", dict(default, tau=0.3)).reference == "Table I, SAM (RGB)"


def test_row_from_summary_and_labels():
    summary = {"method": "zisvfm-", "dataset": "osd", "config": {"tau": 0.47, "entropy_weighting": False},
               "n_evaluated": 4, "is_standin": True, "metrics": dict.fromkeys(METRIC_KEYS, 0.5)}
    row = row_from_summary(summary)
    assert row.label == "ZISVFM- (w/o weighting)" and row.reference == "Table IV, w/o"
    assert row.published["overlap_f"] == 71.9
    assert method_label("zisvfm", {"prompt_type": "box", "tau": 0.5}) == "ZISVFM (box prompts, tau=0.5)"


def test_rows_name_their_model_pair_and_only_the_papers_pair_meets_published_numbers():
    from zisvfm_lite.reproduce.published import published_match
    from zisvfm_lite.reproduce.published import row_from_summary

    metrics = {k: 0.5 for k in ("overlap_precision", "overlap_recall", "overlap_f", "boundary_precision",
                                "boundary_recall", "boundary_f", "f_at_075")}
    paper = {"tau": 0.47, "sam_model": "vit_h", "vit_model": "vitb14_reg"}
    newer = dict(paper, sam_model="sam2.1_hiera_large", vit_model="dinov3_vitb16")
    assert published_match("zisvfm", "ocid", paper).values is not None
    for method, config in (("zisvfm", newer), ("zisvfm", dict(paper, vit_model="dinov3_vitb16")),
                           ("sam-rgb", dict(paper, sam_model="sam2.1_hiera_tiny"))):
        match = published_match(method, "ocid", config)
        assert match.values is None and "nothing published" in match.reason, (method, config)
    # The SAM baselines use no descriptor: another DINO does not matter for them.
    assert published_match("sam-rgb", "ocid", dict(paper, vit_model="dinov3_vitb16")).values is not None

    summary = {"method": "zisvfm", "dataset": "ocid", "config": newer, "n_evaluated": 3, "is_standin": False,
               "metrics": metrics}
    assert row_from_summary(summary).models == "SAM 2.1 hiera_large + DINOv3 vitb16"
    assert row_from_summary(dict(summary, method="sam-rgb")).models == "SAM 2.1 hiera_large"
    assert row_from_summary(dict(summary, is_standin=True)).models == "stand-in"
