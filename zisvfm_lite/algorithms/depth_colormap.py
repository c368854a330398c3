"""Stage 1 pre-processing: depth to a colour image for SAM (Sec. III-C-1)."""
from __future__ import annotations

import numpy as np

from ..validation import as_depth_image, check_probability

#: Colour given to holes (depth 0, no measurement). Black lies outside viridis (whose darkest
#: entry is (68, 1, 84)), so with the paper's colormap a hole never looks like a real depth.
HOLE_COLOR = (0, 0, 0)

#: Keyword arguments that reproduce the authors' released code instead of the paper:
#: inverse depth (1 / d), min-max normalised over all pixels (holes included, as 0), through 'inferno'.
RELEASED_COLORIZATION = {"colormap": "inferno", "inverse": True, "percentiles": None, "holes_in_range": True}


def _lookup_table(colormap: str) -> np.ndarray:
    import matplotlib

    try:
        cmap = matplotlib.colormaps[colormap]
    except KeyError as exc:
        raise ValueError(f"colormap: expected a matplotlib colormap name such as 'viridis', got {colormap!r}") from exc
    return (cmap(np.linspace(0.0, 1.0, 256))[:, :3] * 255.0 + 0.5).astype(np.uint8)


def colorize_depth(depth, colormap: str = "viridis", *, inverse: bool = False,
                   percentiles: tuple[float, float] | None = (1.0, 99.0),
                   depth_range: tuple[float, float] | None = None,
                   hole_color: tuple[int, int, int] = HOLE_COLOR,
                   holes_in_range: bool = False) -> np.ndarray:
    """Map a depth image to an RGB image through a colormap (Sec. III-C-1, "viridis").

    The paper converts depth "to the RGB color space using the viridis color map" so that
    SAM, trained on colour images, sees geometry instead of texture.

    depth: (H, W) depth in millimetres, 0 = hole (no measurement); numpy or torch.
    colormap: any matplotlib colormap; the paper uses 'viridis' (near = dark purple,
        far = yellow).
    inverse: map 1 / depth instead of depth (the released code does, with 'inferno').
    percentiles: the robust range: values are normalised between these percentiles of
        the *valid* pixels and clipped, so a few far outliers or flying pixels do not
        squeeze the whole scene into one colour. ``None`` uses the plain min and max.
    depth_range: an explicit (near, far) range in millimetres; overrides percentiles, e.g.
        to colour a sequence of frames consistently.
    hole_color: the one colour every hole gets (default black); holes never enter the
        normalisation unless ``holes_in_range`` (released-code behaviour: holes count as 0).
    Returns (H, W, 3) uint8. A frame with no valid pixel is all ``hole_color``.
    """
    d = as_depth_image(depth, "depth")
    valid = d > 0
    if percentiles is not None:
        low_p, high_p = percentiles
        check_probability(low_p, "percentiles[0]", 0.0, 100.0)
        check_probability(high_p, "percentiles[1]", 0.0, 100.0)
        if low_p >= high_p:
            raise ValueError(f"percentiles: expected (low, high) with low < high, got {percentiles}")
    lut = _lookup_table(colormap)
    out = np.empty(d.shape + (3,), np.uint8)
    out[...] = np.asarray(hole_color, np.uint8)
    if not valid.any():
        return out

    values = np.zeros_like(d)
    values[valid] = 1.0 / d[valid] if inverse else d[valid]
    if depth_range is not None:
        near, far = (float(v) for v in depth_range)
        if not (0 < near < far):
            raise ValueError(f"depth_range: expected (near, far) millimetres with 0 < near < far, got {depth_range}")
        low, high = (1.0 / far, 1.0 / near) if inverse else (near, far)
    else:
        sample = values if holes_in_range else values[valid]
        low, high = ((np.percentile(sample, percentiles[0]), np.percentile(sample, percentiles[1]))
                     if percentiles is not None else (sample.min(), sample.max()))
    span = high - low
    scaled = np.clip((values - low) / span, 0.0, 1.0) if span > 0 else np.zeros_like(values)
    index = np.rint(scaled * 255.0).astype(np.intp)
    colored = lut[index]
    region = np.ones_like(valid) if holes_in_range else valid
    out[region] = colored[region]
    return out
