"""Benchmark modules, one per part of the kit, run by ``python -m zisvfm_lite bench``.

The reference oracles the benchmarks time live in the package (:mod:`zisvfm_lite.reference`).
Only the model benchmark needs the checkout: it builds the tests' tiny models
(``tests/tiny_models.py``), found through :func:`zisvfm_lite.paths.checkout_dir`.
"""
from __future__ import annotations

import importlib.util

from ..paths import checkout_dir

#: The checkout's tests folder (present only in a source checkout).
TESTS_DIR = checkout_dir() / "tests"


def load_test_module(name: str, required: bool = False):
    """Import ``tests/<name>.py`` (a tiny-model helper that lives with the tests).

    Parameters
    ----------
    name : str
        The module's name, without ``.py``.
    required : bool
        Raise FileNotFoundError instead of returning None when the file is absent.

    Returns
    -------
    module or None
        The imported module; None without a source checkout (unless ``required``).
    """
    path = TESTS_DIR / f"{name}.py"
    if not path.exists():
        if required:
            raise FileNotFoundError(f"{path} not found: this benchmark needs a source checkout (tests/{name}.py)")
        return None
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
