"""``python -m tests.benchmarks [algorithm1|evaluation|standins|models ...]`` (``./kit bench``).

Runs the chosen benchmark modules of :mod:`tests.benchmarks` (all by default), each on one thread.
``models --full-size [options]`` times the real architectures (:func:`tests.benchmarks.full_size.main`);
``models --option ...`` hands the options to :func:`tests.benchmarks.models.main`.
"""
from __future__ import annotations

import importlib
import sys

from . import one_thread

SUITES = ("algorithm1", "evaluation", "standins", "models")


def main(argv=None) -> int:
    """Run the chosen benchmark suites and print their figures.

    Parameters
    ----------
    argv : list of str, optional
        Suite names and options (default: ``sys.argv[1:]``; no names = all of :data:`SUITES`).

    Returns
    -------
    int
        Exit status: 0, or 2 for an unknown suite name (the full-size benchmark's own status
        with ``--full-size``).
    """
    names = list(sys.argv[1:] if argv is None else argv) or list(SUITES)
    if "--full-size" in names:
        from .full_size import main as full_size_main

        return full_size_main([n for n in names if n not in ("models", "--full-size")])
    if names[0] == "models" and len(names) > 1 and names[1].startswith("-"):
        from .models import main as models_main

        return models_main(names[1:])
    unknown = [n for n in names if n not in SUITES]
    if unknown:
        print(f"unknown benchmark(s) {unknown}; choose from {SUITES}")
        return 2
    for name in names:
        print(f"== {name} ==")
        with one_thread():
            importlib.import_module(f"tests.benchmarks.{name}").run(print_fn=print)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
