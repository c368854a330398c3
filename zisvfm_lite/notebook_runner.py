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
import os
import re
import sys
import time
from datetime import datetime
from pathlib import Path

from ._lazy import import_extra
from .paths import checkout_dir

#: The checkout whose notebooks run (:mod:`zisvfm_lite.paths`, the one place the kit's folders are found).
REPO_ROOT = checkout_dir()
NOTEBOOK_DIR = REPO_ROOT / "notebooks"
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


#: How a parameters cell's annotation reads a value (``Optional[...]`` also takes None).
_ANNOTATION_TYPES = {"float": (int, float), "int": (int,), "str": (str,), "bool": (bool,), "list": (list,),
                     "dict": (dict,)}


def notebook_parameters(path: Path) -> dict:
    """The parameters a notebook declares in its ``parameters`` cell, with their annotations.

    Parameters
    ----------
    path : pathlib.Path
        The notebook.

    Returns
    -------
    dict of str to str
        Parameter name -> its annotation as written (``"float"``, ``"Optional[int]"``; ``""`` when unannotated).
    """
    import nbformat

    found = {}
    for cell in nbformat.read(str(path), as_version=4).cells:
        if cell.cell_type == "code" and "parameters" in cell.get("metadata", {}).get("tags", []):
            for node in ast.parse(cell.source).body:
                if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                    found[node.target.id] = ast.unparse(node.annotation)
                elif isinstance(node, ast.Assign):
                    found.update({t.id: "" for t in node.targets if isinstance(t, ast.Name)})
    return found


def check_parameters(parameters: dict, notebooks) -> None:
    """ValueError (one sentence naming the ``-p`` parameter and the fix) before any notebook runs.

    A parameter must be declared by one of ``notebooks``, its value must fit the annotation
    there, and a :class:`~zisvfm_lite.config.PipelineConfig` field (``tau``, ``seed``,
    ``backend``...) must pass that field's own check.

    Parameters
    ----------
    parameters : dict
        The ``-p NAME=VALUE`` items, parsed.
    notebooks : list of pathlib.Path
        The notebooks that will run.
    """
    import dataclasses

    from .config import PipelineConfig

    declared = {}
    for path in notebooks:
        for name, annotation in notebook_parameters(path).items():
            declared.setdefault(name, (annotation, path.name))
    fields = {f.name for f in dataclasses.fields(PipelineConfig)}
    for name, value in parameters.items():
        if name not in declared:
            raise ValueError(f"-p {name}: no notebook to run has this parameter; they take {sorted(declared)}")
        annotation, where = declared[name]
        optional = annotation.startswith("Optional[")
        types = _ANNOTATION_TYPES.get(annotation.removeprefix("Optional[").removesuffix("]"))
        if types and not (value is None and optional) and (
                not isinstance(value, types) or (isinstance(value, bool) and bool not in types)):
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

    papermill = import_extra("papermill", "lessons")

    out = args.out or REPO_ROOT / "runs" / f"notebooks-{datetime.now():%Y%m%d-%H%M%S}"
    if out.exists() and any(out.iterdir()):
        parser.error(f"--out: {out} already holds files; choose a new folder (earlier results are never overwritten)")
    notebooks = notebook_sequence()
    if args.only:
        notebooks = [p for p in notebooks if any(key in p.name for key in args.only)]
    if not notebooks:
        print(f"no notebooks to run in {NOTEBOOK_DIR}")
        return 1
    try:
        check_parameters(dict(args.parameter), notebooks)  # before the first notebook, not inside it
    except ValueError as exc:
        parser.error(str(exc))
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    for number, path in enumerate(notebooks, 1):
        figures = out / "figures" / path.stem
        figures.mkdir(parents=True, exist_ok=True)
        parameters = {"output_dir": str(figures), **dict(args.parameter)}
        t = time.perf_counter()
        print(f"[{number}/{len(notebooks)}] {path.name} ...", flush=True)
        try:
            with stderr_to(out / "kernel.log"):
                papermill.execute_notebook(str(path), str(out / path.name), parameters=parameters,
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


def solution_notebooks(folder: Path = SOLUTIONS_DIR) -> list[Path]:
    """The solution notebooks (``solutions/NN_...ipynb``) in order.

    Parameters
    ----------
    folder : pathlib.Path, default SOLUTIONS_DIR
        Where to look.

    Returns
    -------
    list of pathlib.Path
        The ``NN_*.ipynb`` files of ``folder``, sorted by name.
    """
    return notebook_sequence(folder)


def notebook_title(path: Path) -> str:
    """The first Markdown heading of a notebook (its file stem when it has none).

    Parameters
    ----------
    path : pathlib.Path
        The notebook file.

    Returns
    -------
    str
        The heading's text without the leading ``#``.
    """
    import nbformat

    for cell in nbformat.read(str(path), as_version=4).cells:
        if cell.cell_type == "markdown":
            for line in cell.source.splitlines():
                if line.startswith("#"):
                    return line.lstrip("#").strip()
    return Path(path).stem


def _page(exporter, path: Path, back: str) -> str:
    import html

    import nbformat

    body, _ = exporter.from_notebook_node(nbformat.read(str(path), as_version=4))
    # Links between lessons and solutions point at notebooks; on the site they point at their pages.
    body = re.sub(r'href="(?![a-z]+:)([^"#]+)\.ipynb(#[^"]*)?"', r'href="\1.html\2"', body)
    nav = f'<p class="kit-nav"><a href="{back}">&larr; all lessons</a></p>'
    head, sep, rest = body.partition("<body")
    if not sep:
        return nav + body
    tag_end = rest.index(">") + 1
    return head + sep + rest[:tag_end] + "\n" + nav + rest[tag_end:] + f"<!-- {html.escape(path.name)} -->"


def build_site(out: Path, lessons=None, solutions=None) -> list[Path]:
    """Render the lessons and their solutions with their saved outputs as HTML into ``out``.

    Every lesson gets a page, its solutions notebook (same two-digit number) a page under
    ``solutions/``, and ``index.html`` links them all.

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
        The pages written, ``index.html`` first. Images are embedded in the pages (data URIs),
        so the folder can be copied anywhere.

    Raises
    ------
    ValueError
        If ``out`` already holds files.
    """
    import html

    HTMLExporter = import_extra("nbconvert", "lessons").HTMLExporter

    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"out: {out} already holds files; choose a new folder")
    lessons = notebook_sequence() if lessons is None else [Path(p) for p in lessons]
    solutions = solution_notebooks() if solutions is None else [Path(p) for p in solutions]
    (out / "solutions").mkdir(parents=True, exist_ok=True)
    exporter = HTMLExporter(template_name="lab")
    answers = {p.name[:2]: p for p in solutions}
    pages, items = [], []
    for path in lessons:
        page = out / f"{path.stem}.html"
        page.write_text(_page(exporter, path, "index.html"), encoding="utf-8")
        pages.append(page)
        item = f'<li><a href="{page.name}">{html.escape(notebook_title(path))}</a>'
        if path.name[:2] in answers:
            answer = out / "solutions" / f"{answers[path.name[:2]].stem}.html"
            answer.write_text(_page(exporter, answers[path.name[:2]], "../index.html"), encoding="utf-8")
            pages.append(answer)
            item += f' &middot; <a href="solutions/{answer.name}">solutions</a>'
        items.append(item + "</li>")
    index = out / "index.html"
    index.write_text("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>zisvfm-lite lessons</title></head>\n"
                     "<body><h1>zisvfm-lite: the lessons</h1>\n<p>ZISVFM (IEEE T-RO 2025, "
                     "<a href=\"https://doi.org/10.1109/TRO.2025.3539198\">doi:10.1109/TRO.2025.3539198</a>) taken "
                     "apart stage by stage. The pages show the outputs saved in the repository (stand-in models on "
                     "the bundled scenes).</p>\n<ol start=\"0\">\n" + "\n".join(items) + "\n</ol></body></html>\n",
                     encoding="utf-8")
    return [index] + pages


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
    args = parser.parse_args(argv)
    out = args.out or REPO_ROOT / "runs" / f"site-{datetime.now():%Y%m%d-%H%M%S}"
    try:
        pages = build_site(out)
    except ValueError as exc:
        parser.error(f"--out: {exc}")
    print(f"wrote {len(pages)} pages; open {pages[0]}")
    return 0
