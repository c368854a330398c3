"""Benchmarks that print figures (speed targets live here, not in timed tests).

``python -m zisvfm_lite.bench [algorithm1|evaluation|standins|models ...]`` runs the chosen
benchmark modules of ``zisvfm_lite.benchmarks`` (all by default), each on one thread.
"""
from __future__ import annotations

import importlib
import os
import sys

SUITES = ("algorithm1", "evaluation", "standins", "models")


def single_thread() -> None:
    """Pin numeric libraries to one thread so figures read as 'on one core'."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:  # pragma: no cover
        pass
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass


def main(argv=None) -> int:
    """Run the chosen benchmark suites and print their figures.

    ``--full-size`` (with ``models``) hands the remaining options to
    :func:`zisvfm_lite.benchmarks.full_size.main` (the real architectures); ``models`` followed by
    other options hands them to :func:`zisvfm_lite.benchmarks.models.main` (official vs kit
    generator, at the thread counts it is given); otherwise every name must be one of
    :data:`SUITES`, each suite runs on one thread (:func:`single_thread`).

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
    if "--full-size" in names:  # `bench models --full-size [options]`: real architectures (issue 15)
        from .benchmarks.full_size import main as full_size_main

        return full_size_main([n for n in names if n not in ("models", "--full-size")])
    if names[0] == "models" and len(names) > 1 and names[1].startswith("-"):  # `bench models --amg-only ...`
        from .benchmarks.models import main as models_main

        return models_main(names[1:])
    unknown = [n for n in names if n not in SUITES]
    if unknown:
        print(f"unknown benchmark(s) {unknown}; choose from {SUITES}")
        return 2
    single_thread()
    for name in names:
        print(f"== {name} ==")
        importlib.import_module(f"zisvfm_lite.benchmarks.{name}").run(print_fn=print)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
