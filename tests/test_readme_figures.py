"""The stand-in figures README.md quotes are the ones the code produces today."""
from pathlib import Path

import pytest

from tests.benchmarks import readme_figures as rf

README = Path(__file__).resolve().parents[1] / "README.md"


def test_block_markers_round_trip(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{rf.BEGIN}\nold\n{rf.END}\noutro\n")
    rf.write_block(readme, f"{rf.BEGIN}\nnew | 1 |\n{rf.END}")
    assert readme.read_text() == f"intro\n{rf.BEGIN}\nnew | 1 |\n{rf.END}\noutro\n"
    readme.write_text("no markers")
    with pytest.raises(ValueError, match="marker lines"):
        rf.write_block(readme, "x")


def test_readme_quotes_the_figures_the_code_produces():
    quoted = rf.quoted_rows(rf.quoted_block(README))
    assert quoted, "README.md has no generated stand-in figures block"
    groups = [group for group in rf.default_groups() if group[1]]
    produced = rf.quoted_rows(rf.figures_block(groups))
    for title, row in produced.items():  # rows for ../shared are checked only where it exists
        assert quoted.get(title) == row, (f"README.md quotes\n  {quoted.get(title)}\nbut the code gives\n  {row}\n"
                                          "run `python -m tests.benchmarks.readme_figures --write`")
    known = {title for title, *_ in rf.default_groups()}
    assert all(title.split(": `")[0] in known for title in quoted), f"README quotes unknown rows: {set(quoted)}"
