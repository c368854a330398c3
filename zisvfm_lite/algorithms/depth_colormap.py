"""Stage 1 pre-processing: depth to a colour image for SAM (Sec. III-C-1)."""
from __future__ import annotations

import numpy as np

from ..validation import as_depth_image, check_percentiles

#: Colour given to holes (depth 0, no measurement). Black lies outside viridis (whose darkest
#: entry is (68, 1, 84)), so with the paper's colormap a hole never looks like a real depth.
HOLE_COLOR = (0, 0, 0)

#: What the released code adds to the depth before inverting it: 1 / (d + 1e-6)
#: (Yinmlmaoliang/zisvfm ``model/zisvfm.py``, ``_depth_to_colored_image``).
INVERSE_DEPTH_OFFSET = 1e-6

#: Keyword arguments of :func:`colorize_depth` that reproduce the authors' released code
#: instead of the paper: valid pixels -> 1 / (d + 1e-6), holes -> 0, min-max normalised over
#: all pixels (holes included), then matplotlib's 'inferno' as ``(cmap(x) * 255).astype(uint8)``.
RELEASED_COLORIZATION = {"colormap": "inferno", "inverse": True, "percentiles": None, "holes_in_range": True}


def _colormap(colormap: str):
    import matplotlib

    try:
        return matplotlib.colormaps[colormap]
    except KeyError as exc:
        raise ValueError(f"colormap: expected a matplotlib colormap name such as 'viridis', got {colormap!r}") from exc


def _value_range(values, valid, inverse, percentiles, depth_range, holes_in_range) -> tuple[float, float]:
    """(low, high) of the normalisation: explicit, percentiles or min-max of the sample."""
    if depth_range is not None:
        near, far = (float(v) for v in depth_range)
        if not (0 < near < far):
            raise ValueError(f"depth_range: expected (near, far) millimetres with 0 < near < far, got {depth_range}")
        if inverse:
            return 1.0 / (far + INVERSE_DEPTH_OFFSET), 1.0 / (near + INVERSE_DEPTH_OFFSET)
        return near, far
    sample = values if holes_in_range else values[valid]
    if percentiles is None:
        return float(sample.min()), float(sample.max())
    return float(np.percentile(sample, percentiles[0])), float(np.percentile(sample, percentiles[1]))


def colorize_depth(depth, colormap: str = "viridis", *, inverse: bool = False,
                   percentiles: tuple[float, float] | None = (1.0, 99.0),
                   depth_range: tuple[float, float] | None = None,
                   hole_color: tuple[int, int, int] = HOLE_COLOR,
                   holes_in_range: bool = False) -> np.ndarray:
    """Map a depth image to an RGB image through a colormap (Sec. III-C-1, "viridis").

    The paper converts depth "to the RGB color space using the viridis color map" so that
    SAM, trained on colour images, sees geometry instead of texture; it says nothing about
    the value range or holes. The defaults here (1-99 percentile range of the valid pixels,
    holes black) are the kit's own choices; :data:`RELEASED_COLORIZATION` gives the
    authors' released code exactly. The normalised value x in [0, 1] is coloured by
    matplotlib itself, ``cmap(x, bytes=True)``, which is what the released code's
    ``(cmap(x) * 255).astype(uint8)`` gives.

    Parameters
    ----------
    depth : numpy.ndarray or torch.Tensor, shape (H, W)
        Depth in millimetres, 0 = hole (no measurement).
    colormap : str, default 'viridis'
        Any matplotlib colormap name; the paper uses 'viridis' (near = dark purple, far = yellow).
    inverse : bool, default False
        Map 1 / (depth + 1e-6) instead of depth (the released code does, with 'inferno').
    percentiles : (float, float) or None, default (1.0, 99.0)
        The kit's robust range: values are normalised between these percentiles of the
        *valid* pixels and clipped, so a few far outliers or flying pixels do not squeeze the
        whole scene into one colour. ``None`` uses the plain min and max (the released code).
    depth_range : (float, float) or None, optional
        An explicit (near, far) range in millimetres, 0 < near < far; overrides
        ``percentiles``, e.g. to colour a sequence of frames consistently.
    hole_color : (int, int, int), default (0, 0, 0)
        The one RGB colour every hole gets (:data:`HOLE_COLOR`, black).
    holes_in_range : bool, default False
        Let holes enter the normalisation (the released code: a hole counts as the value 0
        inside the range and is coloured like it).

    Returns
    -------
    numpy.ndarray of uint8, shape (H, W, 3)
        The coloured depth. A frame with no valid pixel is all ``hole_color`` (all the
        colormap's first colour with ``holes_in_range``); a constant frame gets the first colour.
    """
    d = as_depth_image(depth, "depth")
    valid = d > 0
    percentiles = check_percentiles(percentiles, "percentiles")
    cmap = _colormap(colormap)
    out = np.full(d.shape + (3,), hole_color, np.uint8)
    values = np.zeros_like(d)
    values[valid] = 1.0 / (d[valid] + INVERSE_DEPTH_OFFSET) if inverse else d[valid]
    if not (valid.any() or holes_in_range):
        return out
    low, high = _value_range(values, valid, inverse, percentiles, depth_range, holes_in_range)
    # values mapped linearly from [low, high] to [0, 1] and clipped; all 0 when the range is empty
    x = np.clip((values - low) / (high - low), 0.0, 1.0) if high > low else np.zeros_like(values)
    colored = cmap(x, bytes=True)[..., :3]
    region = np.ones_like(valid) if holes_in_range else valid
    out[region] = colored[region]
    return out
