"""The kit's main job: execute the notebook sequence headlessly with papermill.

``./kit run`` (= ``python -m zisvfm_lite run-notebooks``) executes every ``notebooks/NN_*.ipynb``
in order into a new folder ``runs/notebooks-<timestamp>/`` (never over an earlier run), passing
each notebook an ``output_dir`` parameter where it saves its figures, and prints one progress
line per notebook and where the results are.
"""
from __future__ import annotations

import argparse
import ast
import contextlib
import os
import sys
import time
from datetime import datetime
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = REPO_ROOT / "notebooks"


def notebook_sequence(folder: Path = NOTEBOOK_DIR) -> list[Path]:
    """The numbered notebooks (``00_...ipynb``, ``01_...``) in order."""
    return sorted(p for p in Path(folder).glob("[0-9][0-9]_*.ipynb"))


def _parse_parameter(text: str) -> tuple[str, object]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--parameter: expected NAME=VALUE, got {text!r}")
    name, value = text.split("=", 1)
    try:
        return name, ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return name, value


@contextlib.contextmanager
def stderr_to(path: Path):
    """Send this process's stderr, and so the kernels' (they inherit it), to ``path``: the
    kernel's start-up warnings belong in a log, not between the progress lines."""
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
    parser = argparse.ArgumentParser(prog="./kit run", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: runs/notebooks-<timestamp>); must not exist yet")
    parser.add_argument("--only", nargs="*", default=None, help="run only notebooks whose name contains one of these")
    parser.add_argument("-p", "--parameter", action="append", type=_parse_parameter, default=[],
                        help="NAME=VALUE passed to every notebook's parameters cell (e.g. backend=standin)")
    args = parser.parse_args(argv)

    import papermill

    out = args.out or REPO_ROOT / "runs" / f"notebooks-{datetime.now():%Y%m%d-%H%M%S}"
    if out.exists() and any(out.iterdir()):
        parser.error(f"--out: {out} already holds files; choose a new folder (earlier results are never overwritten)")
    notebooks = notebook_sequence()
    if args.only:
        notebooks = [p for p in notebooks if any(key in p.name for key in args.only)]
    if not notebooks:
        print(f"no notebooks to run in {NOTEBOOK_DIR}")
        return 1
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    for number, path in enumerate(notebooks, 1):
        figures = out / "figures" / path.stem
        figures.mkdir(parents=True, exist_ok=True)
        parameters = {"output_dir": str(figures), **dict(args.parameter)}
        t = time.perf_counter()
        print(f"[{number}/{len(notebooks)}] {path.name} ...", flush=True)
        with stderr_to(out / "kernel.log"):
            papermill.execute_notebook(str(path), str(out / path.name), parameters=parameters,
                                       cwd=str(path.parent), kernel_name="python3", progress_bar=False)
        print(f"[{number}/{len(notebooks)}] {path.name} done in {time.perf_counter() - t:.1f} s", flush=True)
    print(f"executed {len(notebooks)} notebooks in {time.perf_counter() - start:.1f} s")
    print(f"results: {out} (executed notebooks), {out / 'figures'} (figures), {out / 'kernel.log'} (kernel log)")
    return 0
