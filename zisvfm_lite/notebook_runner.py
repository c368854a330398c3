"""The kit's main job: execute the notebook sequence headlessly with papermill.

``./kit run`` (= ``python -m zisvfm_lite run-notebooks``) executes every ``notebooks/NN_*.ipynb``
in order into a new folder ``runs/notebooks-<timestamp>/`` (never over an earlier run), passing
each notebook an ``output_dir`` parameter where it saves its figures, and prints one progress
line per notebook and where the results are.

``./kit site`` (= ``python -m zisvfm_lite site``) renders the committed lessons and their
solutions as static HTML pages with an index (nbconvert), for a course page.
"""
from __future__ import annotations

import argparse
import ast
import contextlib
import dataclasses
import html
import os
import re
import sys
import time
from datetime import datetime
from functools import partial
from pathlib import Path

from .validation import import_extra
from .config import PipelineConfig
from .constants import CHECKOUT_DIR

#: The notebooks of the checkout (:mod:`zisvfm_lite.constants`, the one place the kit's folders are found).
NOTEBOOK_DIR = CHECKOUT_DIR / "notebooks"
#: The worked solutions of the lessons' exercises, one notebook per lesson.
SOLUTIONS_DIR = NOTEBOOK_DIR / "solutions"
#: The kernel the lessons name in their metadata (``./kit`` registers it inside .venv).
KERNEL_NAME = "zisvfm-lite"
#: The kernel headless runs use: ipykernel's built-in spec, i.e. the interpreter running the
#: kit, which is .venv's, so a fresh clone runs without any registered kernel.
HEADLESS_KERNEL = "python3"


def notebook_sequence(folder: Path = NOTEBOOK_DIR) -> list[Path]:
    """The numbered notebooks (``00_...ipynb``, ``01_...``) in order.

    Parameters
    ----------
    folder : pathlib.Path, default NOTEBOOK_DIR
        Where to look.

    Returns
    -------
    list of pathlib.Path
        The ``NN_*.ipynb`` files of ``folder``, sorted by name.
    """
    return sorted(p for p in Path(folder).glob("[0-9][0-9]_*.ipynb"))


def kernel_config():
    """The kernel-manager settings of headless runs.

    IPC transport (local sockets) on POSIX, so the kernels do not warn "Kernel is running over
    TCP without encryption"; TCP elsewhere.

    Returns
    -------
    traitlets.config.Config
        Pass as ``config=`` to ``papermill.execute_notebook``.
    """
    jupyter_runtime_dir = import_extra("jupyter_core.paths", "lessons").jupyter_runtime_dir
    from traitlets.config import Config

    config = Config()
    if os.name == "posix":
        config.KernelManager.transport = "ipc"
        # The socket files go to Jupyter's runtime folder, not into the notebooks' folder.
        runtime = Path(jupyter_runtime_dir())
        runtime.mkdir(parents=True, exist_ok=True)
        config.KernelManager.ip = str(runtime / "zisvfm-kernel")
    return config


def _parse_parameter(text: str) -> tuple[str, object]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--parameter: expected NAME=VALUE, got {text!r}")
    name, value = text.split("=", 1)
    try:
        return name, ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return name, value


#: The value types (by name) a parameters cell's annotation takes (``Optional[...]`` also takes None).
_ANNOTATION_TYPES = {"float": ("int", "float"), "int": ("int",), "str": ("str",), "bool": ("bool",), "list": ("list",),
                     "dict": ("dict",)}


def check_parameters(parameters: dict, notebooks) -> None:
    """ValueError (one sentence naming the ``-p`` parameter and the fix) before any notebook runs.

    A parameter must be declared by one of ``notebooks``, its value must fit the annotation there
    (unannotated: any value), and a :class:`~zisvfm_lite.config.PipelineConfig` field (``tau``,
    ``seed``, ``backend``...) must pass that field's own check.

    Parameters
    ----------
    parameters : dict
        The ``-p NAME=VALUE`` items, parsed.
    notebooks : list of pathlib.Path
        The notebooks that will run.
    """
    declared = {}
    for path in notebooks:    # papermill reads the annotations as ``papermill --help-notebook`` shows them
        for name, found in import_extra("papermill", "lessons").inspect_notebook(str(path)).items():
            declared.setdefault(name, (found["inferred_type_name"], path.name))
    fields = {f.name for f in dataclasses.fields(PipelineConfig)}
    for name, value in parameters.items():
        if name not in declared:
            raise ValueError(f"-p {name}: no notebook to run has this parameter; they take {sorted(declared)}")
        annotation, where = declared[name]
        types = _ANNOTATION_TYPES.get(annotation.removeprefix("Optional[").removesuffix("]"), ())
        if types and type(value).__name__ not in types and not (value is None and annotation.startswith("Optional[")):
            raise ValueError(f"-p {name}={value!r}: {where} expects {annotation}, got {type(value).__name__}; "
                             f"give a value of that type (text is read as a Python literal, e.g. -p {name}=0.5)")
        if name in fields and value is not None:
            try:
                PipelineConfig(**{name: value})
            except (TypeError, ValueError) as exc:
                raise ValueError(f"-p {name}={value!r}: {exc}") from None


@contextlib.contextmanager
def stderr_to(path: Path):
    """Send this process's stderr, and so the kernels' (they inherit it), to ``path``.

    The kernel's start-up warnings belong in a log, not between the progress lines. A context
    manager: the file descriptor 2 is restored on exit.

    Parameters
    ----------
    path : pathlib.Path
        The log file, appended to.

    Yields
    ------
    None
        Control, while file descriptor 2 writes to ``path``.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with open(path, "ab") as log:
        os.dup2(log.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)


def _new_folder(parser, out, kind: str) -> Path:
    """``--out``, or a new ``runs/<kind>-<timestamp>``; argparse's error (exit 2) when it already holds files."""
    out = out or CHECKOUT_DIR / "runs" / f"{kind}-{datetime.now():%Y%m%d-%H%M%S}"
    if out.exists() and any(out.iterdir()):
        parser.error(f"--out: {out} already holds files; choose a new folder (earlier results are never overwritten)")
    return out


def main(argv=None) -> int:
    """``./kit run``: execute the notebook sequence with papermill into a new folder.

    Each notebook gets an ``output_dir`` parameter (``<out>/figures/<notebook>``) and any
    ``--parameter NAME=VALUE``; ``--only`` picks notebooks by name. Prints one progress line per
    notebook and where the results are; kernel messages go to ``<out>/kernel.log``.

    Parameters
    ----------
    argv : list of str, optional
        Command-line options (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 1 when no notebook matched or a notebook stopped with an error (argparse exits
        with 2 on bad options, a ``-p`` parameter that no notebook has or whose value does not
        fit, or an ``--out`` that already holds files).
    """
    parser = argparse.ArgumentParser(prog="./kit run", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: runs/notebooks-<timestamp>); must not exist yet")
    parser.add_argument("--only", nargs="*", default=None, help="run only notebooks whose name contains one of these")
    parser.add_argument("-p", "--parameter", action="append", type=_parse_parameter, default=[],
                        help="NAME=VALUE passed to every notebook's parameters cell (e.g. backend=standin)")
    args = parser.parse_args(argv)
    out = _new_folder(parser, args.out, "notebooks")
    notebooks = [p for p in notebook_sequence() if not args.only or any(key in p.name for key in args.only)]
    if not notebooks:
        print(f"no notebooks to run in {NOTEBOOK_DIR}")
        return 1
    try:
        check_parameters(dict(args.parameter), notebooks)  # before the first notebook, not inside it
    except ValueError as exc:
        parser.error(str(exc))
    return run_sequence(notebooks, out, dict(args.parameter))


def run_sequence(notebooks, out: Path, parameters: dict) -> int:
    """Execute ``notebooks`` in order with papermill into ``out``, printing one line per notebook.

    Parameters
    ----------
    notebooks : list of pathlib.Path
        The notebooks, in the order they run.
    out : pathlib.Path
        The results folder (created): the executed notebooks, ``figures/<notebook>`` and ``kernel.log``.
    parameters : dict
        Passed to every notebook's parameters cell, with its ``output_dir``.

    Returns
    -------
    int
        0, or 1 when a notebook stopped with an error (the message names the cell and the executed notebook).
    """
    papermill = import_extra("papermill", "lessons")
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    for number, path in enumerate(notebooks, 1):
        figures = out / "figures" / path.stem
        figures.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        print(f"[{number}/{len(notebooks)}] {path.name} ...", flush=True)
        try:
            with stderr_to(out / "kernel.log"):
                papermill.execute_notebook(str(path), str(out / path.name),
                                           parameters={"output_dir": str(figures), **parameters},
                                           cwd=str(path.parent), kernel_name=HEADLESS_KERNEL, progress_bar=False,
                                           config=kernel_config())
        except papermill.PapermillExecutionError as exc:
            print(f"error: {path.name} stopped at cell {exc.exec_count} with {exc.ename}: {exc.evalue}; the executed "
                  f"notebook with the whole traceback is {out / path.name}", file=sys.stderr)
            return 1
        print(f"[{number}/{len(notebooks)}] {path.name} done in {time.perf_counter() - t:.1f} s", flush=True)
    print(f"executed {len(notebooks)} notebooks in {time.perf_counter() - start:.1f} s")
    print(f"results: {out} (executed notebooks), {out / 'figures'} (figures), {out / 'kernel.log'} (kernel log)")
    return 0


#: The site's style: the navigation bar, the index's cards, the equations (MathML) a little larger.
_STYLE = ("<style>.kit-nav { font: 15px sans-serif; margin: 12px 24px; padding: 8px 12px; background: #f3f5f8; "
          "border-radius: 6px; } .kit-nav a { margin-right: 18px; color: #0b57d0; } math { font-size: 1.15em; } "
          "math[display=block] { font-size: 1.3em; margin: 0.5em 0; } body.kit-index { font: 16px/1.5 sans-serif; "
          "max-width: 860px; margin: 32px auto; padding: 0 16px; } .kit-index ol { padding: 0; } .kit-index li { "
          "list-style: none; border: 1px solid #d5dae3; border-radius: 8px; padding: 12px 16px; margin: 12px 0; } "
          ".kit-index li > a:first-child { "
          "font-size: 18px; font-weight: 600; } .meta { color: #556; font-size: 14px; margin-right: 12px; }</style>")
#: The pages' nbconvert template: JupyterLab's, less every script it loads from another host
#: (require.js, MathJax, mermaid, the widget manager), with the navigation above and below;
#: a LaTeX output becomes MathML too.
_PAGE_TEMPLATE = ("{%- extends 'index.html.j2' -%}{% block html_head_js %}{% endblock %}{% block jupyter_widgets %}"
                  "{% endblock %}{% block html_head_js_mathjax %}{% endblock %}{% block html_head_js_mermaidjs %}"
                  "{% endblock %}{% block extra_css %}" + _STYLE + "{% endblock %}{% block body_header %}{{ super() }}"
                  "{{ resources.kit_nav }}{% endblock %}{% block body_footer %}{{ resources.kit_nav }}{{ super() }}"
                  "{% endblock %}{% block data_latex scoped %}<div class=\"jp-RenderedLatex jp-OutputArea-output\">"
                  "{{ output.data['text/latex'] | markdown2html }}</div>{% endblock %}")


def markdown_to_html(source: str) -> str:
    """Markdown as the lesson pages render it, every equation turned into MathML at build time.

    The pages then need no MathJax, so they show the equations offline.

    Parameters
    ----------
    source : str
        A Markdown cell's text (``$...$`` inline and ``$$...$$`` display equations).

    Returns
    -------
    str
        HTML with ``<math>`` elements.
    """
    mistune = import_extra("nbconvert.filters.markdown_mistune", "lessons")
    convert = import_extra("latex2mathml.converter", "lessons").convert

    class MathML(mistune.IPythonRenderer):
        block_math = staticmethod(partial(convert, display="block"))
        inline_math = staticmethod(convert)

        def latex_environment(self, name: str, body: str) -> str:
            return convert(f"\\begin{{{name}}}{body}\\end{{{name}}}", display="block")

    return mistune.MarkdownWithMath(renderer=MathML(escape=False)).render(source)


def lesson_summary(path: Path) -> dict:
    """What the site says of a notebook, read from its first Markdown cell.

    Parameters
    ----------
    path : pathlib.Path
        The notebook file.

    Returns
    -------
    dict
        ``title`` (the first heading, or the file stem), ``description`` (the first paragraph after
        it, as HTML; ``""`` when none) and ``minutes`` (from its "Time: about N min" line; None when absent).
    """
    cells = import_extra("nbformat", "lessons").read(str(path), as_version=4).cells
    text = next((c.source for c in cells if c.cell_type == "markdown"), "")
    heading = re.search(r"^#+\s*(.+)$", text, re.M)
    minutes = re.search(r"^Time:\s*about\s*(\d+)\s*min", text, re.M | re.I)
    paragraphs = [p.strip() for p in text[heading.end() if heading else 0:].split("\n\n")]
    first = next((p for p in paragraphs if p and not p.startswith(("Time:", "*", ">", "#"))), "")
    return {"title": heading.group(1).strip() if heading else Path(path).stem,
            "description": markdown_to_html(first).strip().removeprefix("<p>").removesuffix("</p>"),
            "minutes": int(minutes.group(1)) if minutes else None}


def _nav(up: str, sequence: list, i: int, extra: str) -> str:
    """The bar of page ``i`` of ``sequence`` (``(href, title)`` pairs): the index, prev, next and ``extra``."""
    links = [f'<a href="{up}index.html">&uarr; all lessons</a>']
    if i > 0:
        links.append(f'<a rel="prev" href="{sequence[i - 1][0]}">&larr; {html.escape(sequence[i - 1][1])}</a>')
    if i + 1 < len(sequence):
        links.append(f'<a rel="next" href="{sequence[i + 1][0]}">{html.escape(sequence[i + 1][1])} &rarr;</a>')
    return '<nav class="kit-nav">' + "".join(links) + extra + "</nav>\n"


def _write_page(exporter, path: Path, page: Path, title: str, nav: str) -> Path:
    """Render notebook ``path`` into ``page`` with ``nav``; a widget's view gives way to its saved image."""
    nb = import_extra("nbformat", "lessons").read(str(path), as_version=4)
    nb.metadata.pop("widgets", None)
    for output in (output for cell in nb.cells for output in cell.get("outputs", [])):
        output.get("data", {}).pop("application/vnd.jupyter.widget-view+json", None)
    body, _ = exporter.from_notebook_node(nb, resources={"kit_nav": nav, "metadata": {"name": title}})
    # Links between lessons and solutions point at notebooks; on the site they point at their pages.
    page.write_text(re.sub(r'href="(?![a-z]+:)([^"#]+)\.ipynb(#[^"]*)?"', r'href="\1.html\2"', body), encoding="utf-8")
    return page


def build_site(out: Path, lessons=None, solutions=None) -> list[Path]:
    """Render the lessons and their solutions with their saved outputs as HTML into ``out``.

    A page per lesson, one per solutions notebook (same two-digit number) under ``solutions/``
    and ``index.html`` with each lesson's description, time and links. Each page links to the index
    and its neighbours; equations are MathML, widgets show their saved image, images are data URIs:
    no page loads anything from another host, and the folder can be copied anywhere.

    Parameters
    ----------
    out : pathlib.Path
        A folder that does not exist yet or is empty.
    lessons : list of pathlib.Path, optional
        The notebooks to render (default: the numbered notebooks).
    solutions : list of pathlib.Path, optional
        Their solutions (default: those in ``notebooks/solutions``).

    Returns
    -------
    list of pathlib.Path
        The pages written, ``index.html`` first.

    Raises
    ------
    ValueError
        If ``out`` already holds files.
    """
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"out: {out} already holds files; choose a new folder")
    lessons = notebook_sequence() if lessons is None else [Path(p) for p in lessons]
    answers = {p.name[:2]: p for p in (notebook_sequence(SOLUTIONS_DIR) if solutions is None else map(Path, solutions))}
    pairs = [(lesson, answers.get(lesson.name[:2])) for lesson in lessons]
    exporter = import_extra("nbconvert", "lessons").HTMLExporter(  # before any folder is made
        template_name="lab", raw_template=_PAGE_TEMPLATE, filters={"markdown2html": markdown_to_html})
    (out / "solutions").mkdir(parents=True, exist_ok=True)
    summaries = [lesson_summary(p) for p in lessons]
    sequence = [(f"{p.stem}.html", s["title"]) for p, s in zip(lessons, summaries)]
    answered = [(lesson, answer, (f"{answer.stem}.html", lesson_summary(answer)["title"]))
                for lesson, answer in pairs if answer]
    pages, cards = [], []
    for i, ((path, answer), summary) in enumerate(zip(pairs, summaries)):
        link = f'<a href="solutions/{answer.stem}.html">solutions</a>' if answer else ""
        pages.append(_write_page(exporter, path, out / sequence[i][0], summary["title"], _nav("", sequence, i, link)))
        minutes = f"about {summary['minutes']} min" if summary["minutes"] else "time not given"
        cards.append(f'<li><a href="{sequence[i][0]}">{html.escape(summary["title"])}</a><div>{summary["description"]}'
                     f'</div><span class="meta">{minutes}</span>{link}</li>')
    for i, (lesson, answer, (href, title)) in enumerate(answered):
        nav = _nav("../", [a[2] for a in answered], i, f'<a href="../{lesson.stem}.html">the lesson</a>')
        pages.append(_write_page(exporter, answer, out / "solutions" / href, title, nav))
    (out / "index.html").write_text(
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>zisvfm-lite lessons</title>{_STYLE}'
        '</head>\n<body class="kit-index"><h1>zisvfm-lite: the lessons</h1>\n<p>ZISVFM (IEEE T-RO 2025, <a href="'
        'https://doi.org/10.1109/TRO.2025.3539198">doi:10.1109/TRO.2025.3539198</a>) taken apart stage by stage, in '
        f"{len(lessons)} lessons of about {sum(s['minutes'] or 0 for s in summaries)} min in all. The pages show the "
        "outputs saved in the repository (stand-in models on the bundled scenes) and need no network.</p>\n<ol>\n"
        + "\n".join(cards)
        + "\n</ol></body></html>\n", encoding="utf-8")
    return [out / "index.html"] + pages


def site_main(argv=None) -> int:
    """``./kit site [--out DIR]``: build the static pages; prints where they are.

    Parameters
    ----------
    argv : list of str, optional
        Command-line options (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 (argparse exits with 2 when ``--out`` already holds files).
    """
    parser = argparse.ArgumentParser(prog="./kit site", description="build the lessons as static HTML with an index")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: runs/site-<timestamp>); must not hold files yet")
    pages = build_site(_new_folder(parser, parser.parse_args(argv).out, "site"))
    print(f"wrote {len(pages)} pages; open {pages[0]}")
    return 0
