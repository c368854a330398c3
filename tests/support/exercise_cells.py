"""Read the exercise cells of a lesson or of its solutions notebook and run them, for the exercise tests.

A coding exercise is a code cell tagged ``exercise`` whose first line carries ``# exercise NN.k``;
the solutions notebook holds the same cell filled in, with the same tag and comment.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

NOTEBOOKS = Path(__file__).resolve().parents[2] / "notebooks"
_ID = re.compile(r"#\s*exercise\s+(\d\d\.\d+)")


def exercise_cells(notebook: str | Path) -> dict[str, str]:
    """{exercise id: source} of the cells tagged ``exercise`` in ``notebook`` (a path, or a name in notebooks/)."""
    path = Path(notebook)
    if not path.is_absolute():
        path = NOTEBOOKS / path
    cells = {}
    for cell in json.loads(path.read_text())["cells"]:
        if cell["cell_type"] == "code" and "exercise" in cell.get("metadata", {}).get("tags", []):
            source = "".join(cell["source"])
            found = _ID.search(source)
            assert found, f"{path.name}: an exercise cell without '# exercise NN.k': {source[:80]!r}"
            cells[found.group(1)] = source
    return cells


def run_cell(source: str, namespace: dict | None = None) -> dict:
    """Execute one cell's source in ``namespace`` (a fresh one by default) and return it."""
    namespace = {} if namespace is None else namespace
    exec(compile(source, "<exercise cell>", "exec"), namespace)
    return namespace


def solution_cell(exercise_id: str) -> str:
    """The filled-in cell of ``exercise_id`` ("NN.k") in ``solutions/NN_solutions.ipynb``."""
    return exercise_cells(f"solutions/{exercise_id[:2]}_solutions.ipynb")[exercise_id]


def plant(source: str, edits) -> str:
    """``source`` with each (old, new) text edit made: a common mistake planted into a solution."""
    for old, new in edits:
        assert old in source, f"the solution no longer holds {old!r}"
        source = source.replace(old, new)
    return source
