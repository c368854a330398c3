"""A gallery figure of scenes: RGB, colorized depth and instance labels side by side."""
from __future__ import annotations

import numpy as np

from .scene import Scene

_LABEL_COLOURS = np.array([
    (230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48), (145, 30, 180),
    (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 212), (0, 128, 128), (220, 190, 255),
    (170, 110, 40), (255, 250, 200), (128, 0, 0), (170, 255, 195), (128, 128, 0), (255, 215, 180),
    (0, 0, 128), (128, 128, 128),
], dtype=np.uint8)


def label_colormap(num_labels: int):
    """A matplotlib ``ListedColormap`` for labels 0..num_labels: 0 black, objects in 20 distinct
    colours (repeating after 20)."""
    from matplotlib.colors import ListedColormap

    n = max(int(num_labels), 1)
    colours = np.zeros((n + 1, 3), np.float64)
    colours[1:] = _LABEL_COLOURS[(np.arange(n) % len(_LABEL_COLOURS))] / 255.0
    return ListedColormap(colours, name="instance_labels")


def colorize_labels(labels: np.ndarray) -> np.ndarray:
    """(H, W) labels -> (H, W, 3) uint8 picture, 0 black."""
    labels = np.asarray(labels)
    lut = np.zeros((int(labels.max(initial=0)) + 1, 3), np.uint8)
    lut[1:] = _LABEL_COLOURS[np.arange(lut.shape[0] - 1) % len(_LABEL_COLOURS)]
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


def scene_gallery(scenes, colorize=None, titles: bool = True, panel_width: float = 3.2):
    """A matplotlib Figure with one row per scene: RGB, colorized depth, labels.

    scenes: a Scene or an iterable of Scenes. colorize: ``f(depth_mm) -> (H, W, 3)`` image
    for the depth column; default ``zisvfm_lite.algorithms.depth_colormap.colorize_depth``
    with viridis (Sec. III-C-1), falling back to a plain viridis normalisation between the
    1st and 99th percentile of valid depth when that module cannot be imported. Holes are
    black. Labels use a colour map with 0 drawn black. Built on ``matplotlib.figure.Figure``
    (no pyplot), so it works under the Agg backend and in scripts.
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
    fig = Figure(figsize=(3 * panel_width, rows * panel_width * aspect + 0.35 * rows * titles))
    axes = fig.subplots(rows, 3, squeeze=False)
    for row, scene in zip(axes, scenes):
        depth_image = np.asarray(colorize(scene.depth))
        if depth_image.dtype != np.uint8:
            depth_image = np.clip(depth_image, 0.0, 1.0)
        row[0].imshow(scene.rgb)
        row[1].imshow(depth_image)
        if scene.labels is not None:
            row[2].imshow(scene.labels, cmap=label_colormap(int(scene.labels.max(initial=0))),
                          vmin=-0.5, vmax=int(scene.labels.max(initial=0)) + 0.5, interpolation="nearest")
        else:
            row[2].imshow(np.zeros(scene.shape), cmap="gray", vmin=0, vmax=1)
            row[2].text(0.5, 0.5, "no labels", color="white", ha="center", va="center", transform=row[2].transAxes)
        if titles:
            holes = 100.0 * float(np.mean(scene.depth == 0))
            objects = "unlabelled" if scene.labels is None else f"{scene.num_objects} objects"
            row[0].set_title(f"{scene.name}: RGB", fontsize=8)
            row[1].set_title(f"depth ({holes:.1f}% holes)", fontsize=8)
            row[2].set_title(f"labels ({objects})", fontsize=8)
        for ax in row:
            ax.set_axis_off()
    fig.tight_layout()
    return fig
