"""The notebook sequence: structure (parameters cell, thin cells, committed outputs) and one
headless papermill run with non-default parameters.

nbval (``./kit test``) re-executes every notebook and compares its text outputs; these tests
check what nbval does not: that papermill can drive each notebook, and that the notebooks
keep their logic in ``zisvfm_lite``.
"""
import ast
import os
import re
from pathlib import Path

import nbformat
import pytest

from zisvfm_lite.notebook_runner import NOTEBOOK_DIR, notebook_sequence

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = notebook_sequence(NOTEBOOK_DIR)
#: Most non-blank, non-comment lines a code cell may have (the parameters cell excepted).
MAX_LINES = 6
#: Every notebook's parameters cell defines at least these.
REQUIRED_PARAMETERS = {"backend", "seed", "device", "output_dir"}


def _read(path):
    return nbformat.read(path, as_version=4)


def _code_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def _logic_lines(source: str) -> list[str]:
    return [line for line in source.splitlines() if line.strip() and not line.strip().startswith("#")]


def _parameters(cell) -> dict:
    """The parameters cell as {name: literal value}; fails unless it is only NAME = literal lines."""
    values = {}
    for node in ast.parse(cell.source).body:
        assert isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name), \
            f"parameters cell: expected only NAME = value lines, got {ast.unparse(node)!r}"
        values[node.targets[0].id] = ast.literal_eval(node.value)
    return values


def test_the_sequence_is_numbered_from_00_to_06():
    numbers = [int(p.name[:2]) for p in NOTEBOOKS]
    assert numbers == list(range(7)), [p.name for p in NOTEBOOKS]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_first_code_cell_is_a_tagged_parameters_cell(path):
    cells = _code_cells(_read(path))
    first = cells[0]
    assert "parameters" in first.metadata.get("tags", []), f"{path.name}: first code cell is not tagged 'parameters'"
    values = _parameters(first)
    assert REQUIRED_PARAMETERS <= set(values), f"{path.name}: parameters lack {REQUIRED_PARAMETERS - set(values)}"
    assert values["backend"] == "auto" and values["output_dir"] is None and values["seed"] == 0
    assert "scenes" in values or "dataset" in values, f"{path.name}: no scenes / dataset parameter"
    assert not any("parameters" in c.metadata.get("tags", []) for c in cells[1:]), "more than one parameters cell"
    assert not any("injected-parameters" in c.metadata.get("tags", []) for c in cells), \
        f"{path.name}: committed with a papermill-injected parameters cell; commit the defaults"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_code_cells_are_thin(path):
    for cell in _code_cells(_read(path))[1:]:
        lines = _logic_lines(cell.source)
        assert len(lines) <= MAX_LINES, f"{path.name}: a cell has {len(lines)} lines of code:\n{cell.source}"
        assert not re.search(r"^\s*(def|class|for|while|with)\b", cell.source, re.M), \
            f"{path.name}: define functions and loops in zisvfm_lite.viz, not in a cell:\n{cell.source}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_teaches_and_suggests(path):
    text = "\n".join(c.source for c in _read(path).cells if c.cell_type == "markdown")
    assert "What you will learn" in text and "## Try this" in text, f"{path.name}: missing a section"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_committed_outputs_are_complete_clean_and_name_the_backend(path):
    cells = _code_cells(_read(path))
    counts = [c.execution_count for c in cells]
    assert counts == list(range(1, len(cells) + 1)), f"{path.name}: not executed top to bottom in one go: {counts}"
    streams = []
    for cell in cells:
        for out in cell.outputs:
            assert out.output_type != "error", f"{path.name}: committed with an error: {out.get('evalue')}"
            assert out.get("name") != "stderr", f"{path.name}: committed with stderr output: {out.text[:300]}"
            if out.output_type == "stream":
                streams.append(out.text)
    text = "".join(streams)
    # Every model-running notebook prints which backend produced its outputs; the committed
    # outputs come from the stand-ins and say so.
    if any("ZISVFM(" in c.source or "resolve_backends(" in c.source for c in cells):
        assert "backend: STAND-IN" in text, f"{path.name}: outputs do not say which backend produced them"
    assert not re.search(r"0x[0-9a-f]{6,}|/tmp/|/work/", text), f"{path.name}: outputs hold addresses or paths"


def test_papermill_runs_a_notebook_with_non_default_parameters(tmp_path, monkeypatch):
    """The headless path of ``./kit run``: papermill injects parameters (here seed=1, the
    stand-ins, another scene) and the figures are saved into output_dir."""
    import papermill

    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    source = NOTEBOOK_DIR / "00_overview_and_data.ipynb"
    figures = tmp_path / "figures"
    out = tmp_path / source.name
    papermill.execute_notebook(str(source), str(out), cwd=str(NOTEBOOK_DIR), kernel_name="python3",
                               progress_bar=False, parameters={"seed": 1, "backend": "standin",
                                                               "scene_name": "floor_clutter",
                                                               "output_dir": str(figures)})
    nb = _read(out)
    injected = [c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", [])]
    assert len(injected) == 1 and "seed = 1" in injected[0].source
    text = "".join(o.text for c in _code_cells(nb) for o in c.outputs if o.output_type == "stream")
    assert "backend: STAND-IN" in text and "floor_clutter: masks after each step" in text
    saved = sorted(p.name for p in figures.glob("*.png"))
    assert {"pipeline_overview.png", "scene_gallery.png", "label_convention.png"} <= set(saved), saved
