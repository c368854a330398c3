"""The kit's lazy imports: names of a package resolved on first use (PEP 562), and the optional extras.

The packages whose names need torch (:mod:`zisvfm_lite` and :mod:`zisvfm_lite.models`) list
those names with the module that defines them; :func:`lazy_getattr` makes the package's
``__getattr__``, so ``import zisvfm_lite`` stays light for the weight-free parts.
"""
from __future__ import annotations

import importlib
from typing import Callable


def lazy_getattr(package: str, names: dict[str, str], namespace: dict) -> Callable[[str], object]:
    """A module ``__getattr__`` that imports ``names[name]`` (relative to ``package``) on first use.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    names : dict
        ``{attribute: module}``, the module relative to ``package`` (".models", ".sam").
    namespace : dict
        The package's ``globals()``: a resolved name is stored there, so it is looked up once.

    Returns
    -------
    callable
        ``__getattr__(name)``; an unknown name raises AttributeError as Python's own does.
    """
    def __getattr__(name: str):
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module, package), name)
        namespace[name] = value
        return value

    return __getattr__


#: The kit's optional parts (``[project.optional-dependencies]`` in pyproject.toml): what each adds.
#: The base install runs the method, the stand-ins, the loaders, the metrics and SAM / DINOv2.
EXTRAS = {"lessons": "the notebooks (papermill, JupyterLab, ipywidgets)", "sam2": "SAM 2.1",
          "cluster": "cluster runs (submitit)", "test": "the kit's tests (pytest, nbval, ruff)"}


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the extra and the pip line that adds it."""


def import_extra(module: str, extra: str):
    """Import ``module``, part of the optional ``extra``; raise :class:`MissingExtraError` saying how to add it.

    Parameters
    ----------
    module : str
        The module to import (e.g. ``"papermill"``).
    extra : str
        The extra that installs it, a key of :data:`EXTRAS`.

    Returns
    -------
    module
        The imported module.

    Raises
    ------
    MissingExtraError
        If ``module`` cannot be imported.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(
            f"{module} is not installed: {EXTRAS[extra]} need(s) the kit's [{extra}] extra; add it with "
            f"pip install 'zisvfm-lite[{extra}]' (in a clone: pip install -e '.[{extra}]'), or use ./kit") from exc
