"""The one place that says where the kit's folders outside the package are.

The kit's layout keeps the bundled scenes in the checkout's ``data/`` folder and, in the
development workspace only, real sample frames in ``../shared/samples`` next to the checkout.
Both are found here, each through one environment variable:

==========================  ====================================  ===========================================
variable                    default                               what
==========================  ====================================  ===========================================
``ZISVFM_DATA_DIR``         ``<checkout>/data``                   the bundled synthetic scenes (``data/``)
``ZISVFM_SHARED_SAMPLES``   ``<checkout>/../shared/samples``      the real sample RGB-D frames (optional)
==========================  ====================================  ===========================================

``<checkout>`` is the folder that holds the ``zisvfm_lite`` package (the repository root of a
source checkout, where ``./kit`` installs the package in editable mode). The variables are read
when :mod:`zisvfm_lite.scenes.datasets` is first imported (``BUNDLED_DIR``,
``SHARED_SAMPLES_DIR``); set them before importing the kit.
"""
from __future__ import annotations

import os
from pathlib import Path

#: The ``zisvfm_lite`` package itself (its source files are fingerprinted by reproduction runs).
PACKAGE_DIR = Path(__file__).resolve().parent
#: The folder holding the ``zisvfm_lite`` package: the repository root of a source checkout.
CHECKOUT_DIR = PACKAGE_DIR.parent
#: The environment variable naming the bundled-scenes folder.
DATA_DIR_ENV = "ZISVFM_DATA_DIR"
#: The environment variable naming the shared real samples folder.
SHARED_SAMPLES_ENV = "ZISVFM_SHARED_SAMPLES"


def _from_env(name: str, default: Path) -> Path:
    value = os.environ.get(name, "").strip()
    return Path(value).expanduser() if value else default


def data_dir() -> Path:
    """The bundled scenes' folder.

    Returns
    -------
    Path
        ``$ZISVFM_DATA_DIR`` when set (and not empty), otherwise the checkout's ``data/``.
    """
    return _from_env(DATA_DIR_ENV, CHECKOUT_DIR / "data")


def shared_samples_dir() -> Path:
    """The real sample frames' folder (it may not exist: a user's clone has none).

    Returns
    -------
    Path
        ``$ZISVFM_SHARED_SAMPLES`` when set (and not empty), otherwise ``../shared/samples``
        next to the checkout.
    """
    return _from_env(SHARED_SAMPLES_ENV, CHECKOUT_DIR.parent / "shared" / "samples")
