"""A gallery figure of scenes: RGB, colorized depth and instance labels side by side, and the
kit's one palette for instance label maps (used by :mod:`zisvfm_lite.viz` too)."""
from __future__ import annotations

import numpy as np

from .scene import Scene

#: The kit's one palette for instance labels (label k >= 1 gets entry (k - 1) mod 20; 0 is black):
#: twenty colours chosen to be told apart (after Sasha Trubetskoy's "20 distinct colours"), in an
#: order where neighbours differ in hue and lightness. ``viz`` and ``scenes`` both draw with it.
LABEL_PALETTE = np.array([
    (230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48), (145, 30, 180),
    (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 212), (0, 128, 128), (220, 190, 255),
    (170, 110, 40), (255, 250, 200), (128, 0, 0), (170, 255, 195), (128, 128, 0), (255, 215, 180),
    (0, 0, 128), (128, 128, 128),
], dtype=np.uint8)
#: Colour of label 0 (not an object).
BACKGROUND_COLOUR = (0, 0, 0)


def label_palette(n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) float RGB colours in [0, 1] for objects 1..n: :data:`LABEL_PALETTE`, and beyond 20
    the palette again with a small deterministic jitter (so label 21 is not label 1's colour).

    Parameters
    ----------
    n : int
        Number of colours, >= 0.
    seed : int
        Seed of the jitter of the repeats.

    Returns
    -------
    numpy.ndarray
        (n, 3) float64 colours; entry i is the colour of object i + 1.
    """
    if int(n) != n or n < 0:
        raise ValueError(f"n: expected a whole number >= 0, got {n!r}")
    base = LABEL_PALETTE / 255.0
    rng = np.random.default_rng(seed)
    reps = [base] + [np.clip(base + rng.uniform(-0.15, 0.15, base.shape), 0, 1)
                     for _ in range(int(np.ceil(int(n) / len(base))) - 1)]
    return np.concatenate(reps)[:int(n)]


def label_colormap(num_labels: int):
    """A matplotlib ``ListedColormap`` for labels 0..num_labels: 0 black, objects in
    :data:`LABEL_PALETTE` (repeating after 20).

    Parameters
    ----------
    num_labels : int
        The largest label; values below 1 count as 1.

    Returns
    -------
    matplotlib.colors.ListedColormap
        ``num_labels + 1`` colours, named ``"instance_labels"``.
    """
    from matplotlib.colors import ListedColormap

    n = max(int(num_labels), 1)
    colours = np.zeros((n + 1, 3), np.float64)
    colours[1:] = label_palette(n)
    return ListedColormap(colours, name="instance_labels")


def colorize_labels(labels: np.ndarray, colours: dict | None = None) -> np.ndarray:
    """(H, W) labels -> (H, W, 3) uint8 picture, 0 black.

    Parameters
    ----------
    labels : numpy.ndarray
        (H, W) instance labels, 0 = not an object.
    colours : dict, optional
        ``{label: (r, g, b) floats in [0, 1]}`` overriding the palette for some labels (e.g. a
        prediction coloured like the ground-truth objects it was matched to).

    Returns
    -------
    numpy.ndarray
        (H, W, 3) uint8 picture.
    """
    labels = np.asarray(labels)
    lut = np.zeros((int(labels.max(initial=0)) + 1, 3), np.uint8)
    lut[1:] = (label_palette(lut.shape[0] - 1) * 255 + 0.5).astype(np.uint8)
    for label, colour in (colours or {}).items():
        if 0 < int(label) < len(lut):
            lut[int(label)] = np.clip(np.rint(np.asarray(colour, float) * 255), 0, 255).astype(np.uint8)
    return lut[labels]


def _fallback_colorize(depth: np.ndarray) -> np.ndarray:
    import matplotlib

    valid = depth > 0
    out = np.zeros(depth.shape + (3,), np.uint8)
    if not valid.any():
        return out
    low, high = np.percentile(depth[valid], (1.0, 99.0))
    scaled = np.clip((depth - low) / max(high - low, 1e-9), 0.0, 1.0)
    rgba = matplotlib.colormaps["viridis"](scaled)
    out[valid] = (rgba[valid, :3] * 255.0 + 0.5).astype(np.uint8)
    return out


def _default_colorize():
    try:
        from ..algorithms.depth_colormap import colorize_depth
    except Exception:  # the lead's module may be missing in a partial checkout
        return _fallback_colorize
    return lambda depth: colorize_depth(depth, colormap="viridis")


def scene_gallery(scenes, colorize=None, titles: bool = True, panel_width: float = 2.8, colorbars: bool = False):
    """A matplotlib Figure with one row per scene: RGB, colorized depth, labels.

    Holes are black. Labels use a colour map with 0 drawn black. Built on
    ``matplotlib.figure.Figure`` (no pyplot), so it works under the Agg backend and in scripts.

    Parameters
    ----------
    scenes : Scene or iterable of Scene
        The scenes, at least one.
    colorize : callable, optional
        ``f(depth_mm) -> (H, W, 3)`` image for the depth column (uint8, or floats clipped to
        [0, 1]); default ``zisvfm_lite.algorithms.depth_colormap.colorize_depth`` with viridis
        (Sec. III-C-1), falling back to a plain viridis normalisation between the 1st and 99th
        percentile of valid depth when that module cannot be imported.
    titles : bool, default True
        Title every panel (scene name, hole share, object count).
    panel_width : float, default 2.8
        The width of one panel, in inches.
    colorbars : bool, default False
        Add a colour bar to each depth panel (viridis between the 1st and 99th percentile, in
        mm) and each label panel (object id), as notebook 00 draws it.

    Returns
    -------
    matplotlib.figure.Figure
        The gallery, ``len(scenes)`` rows of three panels.

    Raises
    ------
    ValueError
        If ``scenes`` is empty or holds something that is not a Scene.
    """
    from matplotlib.figure import Figure

    if isinstance(scenes, Scene):
        scenes = [scenes]
    scenes = list(scenes)
    if not scenes:
        raise ValueError("scenes: expected at least one Scene, got an empty list")
    for i, scene in enumerate(scenes):
        if not isinstance(scene, Scene):
            raise ValueError(f"scenes[{i}]: expected a Scene, got {type(scene).__name__}")
    colorize = colorize or _default_colorize()
    rows = len(scenes)
    aspect = scenes[0].shape[0] / scenes[0].shape[1]
    fig = Figure(figsize=(3 * panel_width + 1.1 * colorbars, rows * panel_width * aspect + 0.45 * rows * titles))
    axes = fig.subplots(rows, 3, squeeze=False)
    for row, scene in zip(axes, scenes):
        depth_image = np.asarray(colorize(scene.depth))
        if depth_image.dtype != np.uint8:
            depth_image = np.clip(depth_image, 0.0, 1.0)
        row[0].imshow(scene.rgb)
        row[1].imshow(depth_image)
        if colorbars:
            fig.colorbar(_depth_scale(scene.depth), ax=row[1], fraction=0.046, pad=0.02, label="depth (mm)")
        if scene.labels is not None:
            top = max(int(scene.labels.max(initial=0)), 1)
            image = row[2].imshow(scene.labels, cmap=label_colormap(top), vmin=-0.5, vmax=top + 0.5,
                                  interpolation="nearest")
            if colorbars:
                bar = fig.colorbar(image, ax=row[2], fraction=0.046, pad=0.02, label="object id")
                bar.set_ticks(_label_ticks(top))
        else:
            row[2].imshow(np.zeros(scene.shape), cmap="gray", vmin=0, vmax=1)
            row[2].text(0.5, 0.5, "no labels", color="white", ha="center", va="center", transform=row[2].transAxes)
        if titles:
            holes = 100.0 * float(np.mean(scene.depth == 0))
            objects = "unlabelled" if scene.labels is None else f"{scene.num_objects} objects"
            row[0].set_title(f"{scene.name}: RGB")
            row[1].set_title(f"depth, {holes:.1f} % holes (black)")
            row[2].set_title(f"labels: {objects}, 0 black")
        for ax in row:
            ax.set_axis_off()
    fig.tight_layout()
    return fig


def _depth_scale(depth):
    """A colour-bar mapping for the gallery's depth column: viridis between the 1st and 99th
    percentile of the measured pixels, the range ``colorize_depth`` uses by default."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    valid = np.asarray(depth)[np.asarray(depth) > 0]
    low, high = (np.percentile(valid, (1.0, 99.0)) if valid.size else (0.0, 1.0))
    return ScalarMappable(Normalize(float(low), float(max(high, low + 1.0))), "viridis")


def _label_ticks(top: int) -> list[int]:
    """At most about eight integer ticks 0..top for the label colour bar."""
    step = max(1, int(np.ceil((top + 1) / 8)))
    return list(range(0, top + 1, step))
