"""Benchmark modules, one per part of the kit, run by ``python -m zisvfm_lite bench``."""
from __future__ import annotations

import importlib.util
from pathlib import Path

TESTS_DIR = Path(__file__).resolve().parents[2] / "tests"


def load_test_module(name: str, required: bool = False):
    """Import ``tests/<name>.py`` (an oracle or tiny-model helper that lives with the tests).

    Only a source checkout has ``tests/``; without it this returns None, or raises when
    ``required``."""
    path = TESTS_DIR / f"{name}.py"
    if not path.exists():
        if required:
            raise FileNotFoundError(f"{path} not found: this benchmark needs a source checkout (tests/{name}.py)")
        return None
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
