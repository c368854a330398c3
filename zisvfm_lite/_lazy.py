"""The kit's one lazy-import mechanism (PEP 562): names of a package resolved on first use.

The packages whose names need torch (:mod:`zisvfm_lite.models`) or would import the module a
``python -m`` command runs (:mod:`zisvfm_lite.scenes.synthetic`) list those names with the module
that defines them; :func:`lazy_getattr` makes the package's ``__getattr__``.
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
        ``{attribute: module}``, the module relative to ``package`` (".models", ".synthetic").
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
