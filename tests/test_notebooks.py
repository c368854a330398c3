"""The notebook sequence: structure (parameters cell, thin cells, committed outputs), the course
material of every lesson (time, recap, exercises with solutions, references, section numbers that
exist in the paper), and one headless papermill run with non-default parameters.

nbval (``./kit test``) re-executes every notebook, the solutions in ``notebooks/solutions``
included, and compares its text outputs; these tests check what nbval does not: that papermill
can drive each notebook, and that the notebooks keep their logic in ``zisvfm_lite``.
"""
import ast
import os
import re
from pathlib import Path

import nbformat
import pytest

from zisvfm_lite.notebook_runner import KERNEL_NAME, NOTEBOOK_DIR, SOLUTIONS_DIR, notebook_sequence

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = notebook_sequence(NOTEBOOK_DIR)
#: The lessons held to the course-material rules: all of them (07 too, since issue 28).
LESSONS = list(NOTEBOOKS)
SOLUTIONS = notebook_sequence(SOLUTIONS_DIR)
PAPER = Path("/work/shared/paper/zisvfm_paper.tex")
if not PAPER.is_file():
    PAPER = REPO.parent / "shared" / "paper" / "zisvfm_paper.tex"
#: Most non-blank, non-comment lines a code cell may have (the parameters cell excepted).
MAX_LINES = 6
#: Cells where the learner writes the method (tagged "build", or "exercise" for a coding
#: exercise's stub) may define functions and loops, in at most this many lines (issue 28).
BUILD_TAGS = {"build", "exercise"}
BUILD_MAX_LINES = 25
#: Every notebook's parameters cell defines at least these.
REQUIRED_PARAMETERS = {"backend", "seed", "device", "output_dir"}


def _read(path):
    return nbformat.read(path, as_version=4)


def _code_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def _logic_lines(source: str) -> list[str]:
    return [line for line in source.splitlines() if line.strip() and not line.strip().startswith("#")]


def _parameters(cell) -> dict:
    """The parameters cell as {name: literal value}; fails unless it is only ``NAME: type = literal``
    (or ``NAME = literal``) lines, after at most one ``from typing import ...`` for the hints."""
    values = {}
    for node in ast.parse(cell.source).body:
        if isinstance(node, ast.ImportFrom) and node.module == "typing":
            continue
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value is not None:
            values[node.target.id] = ast.literal_eval(node.value)
            continue
        assert isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name), \
            f"parameters cell: expected only NAME: type = value lines, got {ast.unparse(node)!r}"
        values[node.targets[0].id] = ast.literal_eval(node.value)
    return values


def _markdown(path) -> str:
    return "\n".join(c.source for c in _read(path).cells if c.cell_type == "markdown")


def test_the_sequence_is_numbered_from_00():
    numbers = [int(p.name[:2]) for p in NOTEBOOKS]
    assert numbers == list(range(len(numbers))) and 7 <= len(numbers) <= 8, [p.name for p in NOTEBOOKS]


def test_parameters_cells_parse_annotated_assignments():
    cell = nbformat.v4.new_code_cell('from typing import Optional\nseed: int = 3  # a seed\nname = "x"')
    assert _parameters(cell) == {"seed": 3, "name": "x"}
    with pytest.raises(AssertionError, match="NAME: type = value"):
        _parameters(nbformat.v4.new_code_cell("import os"))


@pytest.mark.parametrize("path", LESSONS + SOLUTIONS, ids=lambda p: p.parent.name[:1] + p.stem)
def test_papermill_documents_every_parameter_with_a_type_and_a_comment(path):
    """``papermill --help-notebook`` reads the type hints and comments of the parameters cell."""
    import papermill

    described = papermill.inspect_notebook(str(path))
    assert described, f"{path.name}: papermill finds no parameters"
    for name, info in described.items():
        assert info["inferred_type_name"] not in ("None", "", None), f"{path.name}: {name} has no type hint"
        assert info["help"].strip(), f"{path.name}: {name} has no comment"


@pytest.mark.parametrize("path", NOTEBOOKS + SOLUTIONS, ids=lambda p: p.parent.name[:1] + p.stem)
def test_notebooks_name_the_kits_kernel(path):
    assert _read(path).metadata["kernelspec"]["name"] == KERNEL_NAME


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


@pytest.mark.parametrize("path", NOTEBOOKS + SOLUTIONS, ids=lambda p: p.parent.name[:1] + p.stem)
def test_code_cells_are_thin(path):
    for cell in _code_cells(_read(path))[1:]:
        lines = _logic_lines(cell.source)
        if BUILD_TAGS & set(cell.metadata.get("tags", [])):
            assert len(lines) <= BUILD_MAX_LINES, f"{path.name}: a build cell has {len(lines)} lines:\n{cell.source}"
            continue
        assert len(lines) <= MAX_LINES, f"{path.name}: a cell has {len(lines)} lines of code:\n{cell.source}"
        assert not re.search(r"^\s*(def|class|for|while|with)\b", cell.source, re.M), \
            f"{path.name}: define functions and loops in zisvfm_lite.viz, not in a cell:\n{cell.source}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_teaches_and_suggests(path):
    text = "\n".join(c.source for c in _read(path).cells if c.cell_type == "markdown")
    assert "What you will learn" in text and "## Try this" in text, f"{path.name}: missing a section"


@pytest.mark.parametrize("path", NOTEBOOKS + SOLUTIONS, ids=lambda p: p.parent.name[:1] + p.stem)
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
    from zisvfm_lite.notebook_runner import kernel_config

    papermill.execute_notebook(str(source), str(out), cwd=str(NOTEBOOK_DIR), kernel_name="python3",
                               config=kernel_config(), progress_bar=False, parameters={"seed": 1, "backend": "standin",
                                                               "scene_name": "floor_clutter",
                                                               "output_dir": str(figures)})
    nb = _read(out)
    injected = [c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", [])]
    assert len(injected) == 1 and "seed = 1" in injected[0].source
    text = "".join(o.text for c in _code_cells(nb) for o in c.outputs if o.output_type == "stream")
    assert "backend: STAND-IN" in text and "floor_clutter: masks after each step" in text
    saved = sorted(p.name for p in figures.glob("*.png"))
    assert {"pipeline_overview.png", "scene_gallery.png", "label_convention.png"} <= set(saved), saved


# ----------------------------------------------------------------------------- course material

#: Links every lesson's references give (paper, code, SAM, DINOv2, registers, OCID, OSD, UOIS-Net, K-Medoids).
REFERENCE_LINKS = ("https://doi.org/10.1109/TRO.2025.3539198", "https://github.com/Yinmlmaoliang/zisvfm",
                   "arxiv.org/abs/2304.02643", "arxiv.org/abs/2304.07193", "arxiv.org/abs/2309.16588",
                   "object-clutter-indoor-dataset", "software-tools/osd", "arxiv.org/abs/2007.08073",
                   "doi.org/10.1016/j.eswa.2008.01.039")


@pytest.mark.parametrize("path", LESSONS, ids=lambda p: p.stem)
def test_lesson_states_its_time_and_ends_with_recap_exercises_and_references(path):
    text = _markdown(path)
    first = nbformat.read(path, as_version=4).cells[0].source.splitlines()
    assert first[0].startswith("# ") and first[1] == "" and first[2] and first[3] == "", f"{path.name}: no description"
    assert re.fullmatch(r"Time: about \d+ min", first[4]) and "s to run" in first[6], f"{path.name}: no time estimate"
    heads = [line for line in text.splitlines() if line.startswith("## ")]
    assert heads[-3:] == ["## Recap", "## Exercises", "## References"], heads
    exercises = text[text.index("## Exercises"):text.index("## References")]
    numbers = [int(n) for n in re.findall(r"^(\d+)\. ", exercises, re.M)]
    assert numbers == list(range(1, len(numbers) + 1)) and 3 <= len(numbers) <= 5, numbers
    kinds = re.findall(r"^\d+\. \*\(([a-z ]+)\)\*", exercises, re.M)
    assert "concept" in kinds and "coding" in kinds, kinds
    solution = f"solutions/{path.name[:2]}_solutions.ipynb"
    assert solution in exercises and (NOTEBOOK_DIR / solution).is_file(), f"{path.name}: no {solution}"
    missing = [link for link in REFERENCE_LINKS if link not in text[text.index("## References"):]]
    assert not missing, f"{path.name}: references lack {missing}"


def test_at_least_one_exercise_uses_the_real_models():
    texts = [_markdown(p) for p in LESSONS]
    assert sum("*(real models)*" in t for t in texts) >= 1
    assert any("use_real_models" in c.source for p in SOLUTIONS for c in _read(p).cells)


@pytest.mark.parametrize("path", SOLUTIONS, ids=lambda p: p.stem)
def test_solutions_answer_every_exercise_of_their_lesson(path):
    lesson = next(p for p in LESSONS if p.name[:2] == path.name[:2])
    text = _markdown(lesson)
    n_exercises = len(re.findall(r"^\d+\. ", text[text.index("## Exercises"):text.index("## References")], re.M))
    answers = re.findall(r"^## Exercise (\d+)", _markdown(path), re.M)
    assert [int(a) for a in answers] == list(range(1, n_exercises + 1)), (path.name, answers)
    assert "parameters" in _code_cells(_read(path))[0].metadata.get("tags", [])


def _paper_sections() -> set[str]:
    """Every section number of the paper: 'III', 'III-C', 'III-C-1', ... (IEEEtran numbering)."""
    roman = ["I", "II", "III", "IV", "V", "VI", "VII"]
    numbers, s, ss = set(), -1, 0
    sub = 0
    for level, _ in re.findall(r"\\(section|subsection|subsubsection)\{([^}]*)\}", PAPER.read_text()):
        if level == "section":
            s, sub = s + 1, 0
            numbers.add(roman[s])
        elif level == "subsection":
            sub, ss = sub + 1, 0
            numbers.add(f"{roman[s]}-{chr(64 + sub)}")
        else:
            ss += 1
            numbers.add(f"{roman[s]}-{chr(64 + sub)}-{ss}")
    return numbers


@pytest.mark.skipif(not PAPER.is_file(), reason="the paper's source is not next to the checkout")
def test_every_section_reference_exists_in_the_paper_and_failure_cases_are_iv_f():
    sections = _paper_sections()
    assert {"IV-E", "IV-F", "III-C-2"} <= sections and "IV-H" not in sections
    for path in LESSONS:
        text = "\n".join(c.source for c in _read(path).cells)
        for ref in re.findall(r"Sec\. ([IVX]+(?:-[A-H](?:-\d)?)?)", text):
            assert ref in sections, f"{path.name}: Sec. {ref} is not a section of the paper"
        for sentence in re.split(r"(?<=[.:])\s", text):
            if "ailure case" in sentence and "Sec. IV-" in sentence:
                assert "Sec. IV-F" in sentence, f"{path.name}: failure cases cited as {sentence!r}"
    viz_text = "\n".join(p.read_text() for p in (REPO / "zisvfm_lite" / "viz").glob("*.py"))
    assert "IV-E" not in viz_text.replace("ablations (Sec. IV-E)", "")


@pytest.mark.parametrize("path", LESSONS, ids=lambda p: p.stem)
def test_try_this_never_points_to_the_shared_samples_without_saying_they_are_needed(path):
    for line in _markdown(path).splitlines():
        if re.search(r"shared\b", line) and ("scenes" in line or "dataset" in line):
            assert "../shared" in line, f"{path.name}: {line!r} does not say it needs ../shared"
