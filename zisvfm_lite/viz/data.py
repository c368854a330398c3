"""Figures and tables for notebook 00: the scenes (RGB, depth, labels), label conventions and the
pipeline at a glance."""
from __future__ import annotations

import matplotlib
import numpy as np
from scipy import ndimage

from ..scenes import ocid_instance_labels, relabel_consecutive
from ..scenes.datasets import OCID_BACKGROUND_LABELS
from .common import (RichTable, colorbar, depth_colorbar, finish, hide_axes, instance_colors, label_image,
                     overlay_labels, overlay_masks, subplots, titled)


def scene_summary(scenes) -> RichTable:
    """A table, one row per scene: size, objects, holes, depth range (mm) and source dataset.

    Depth range is the 1st-99th percentile of the measured (non-hole) pixels, rounded to
    whole millimetres so the text is stable.

    Parameters
    ----------
    scenes : iterable of Scene
        The scenes, one row each.

    Returns
    -------
    RichTable
        One row per scene.
    """
    rows = []
    for s in scenes:
        valid = s.depth[s.depth > 0]
        near, far = (np.percentile(valid, [1, 99]) if valid.size else (0.0, 0.0))
        rows.append({"scene": s.name, "size": f"{s.shape[1]}x{s.shape[0]}", "objects": int(s.num_objects),
                     "holes %": 100.0 * float(np.mean(s.depth == 0)), "depth mm": f"{near:.0f}-{far:.0f}",
                     "dataset": getattr(s.source, "dataset", str(s.source))})
    return RichTable(rows, ["scene", "size", "objects", "holes %", "depth mm", "dataset"])


def show_depth(ax, depth, label: str = "depth (mm)"):
    """Draw a depth map in millimetres on ``ax``: viridis (the paper's colormap) between the 1st
    and 99th percentile of the measured pixels, holes (0) black, and a colour bar in mm.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw; its title gets the share of holes.
    depth : array_like, shape (H, W)
        Depth in millimetres, 0 = hole.
    label : str, default "depth (mm)"
        The colour bar's label.

    Returns
    -------
    matplotlib.image.AxesImage
        The image drawn on ``ax``.
    """
    depth = np.asarray(depth)
    valid = depth[depth > 0]
    vmin, vmax = (np.percentile(valid, [1, 99]) if valid.size else (0, 1))
    image = ax.imshow(np.ma.masked_equal(depth, 0), cmap=matplotlib.colormaps["viridis"].with_extremes(bad="black"),
                      vmin=vmin, vmax=vmax)
    ax.set_title(f"depth, {100.0 * float(np.mean(depth == 0)):.1f} % holes (black)")
    colorbar(ax, image, label)
    return image


def show_scene(scene, axes=None):
    """One scene in three panels: RGB, depth in mm (:func:`show_depth`) and the instance labels.

    Parameters
    ----------
    scene : Scene
        The scene; without labels the third panel says "no labels".
    axes : sequence of matplotlib.axes.Axes, optional
        Three axes to draw on (RGB, depth, labels); default: a new figure of one row.

    Returns
    -------
    matplotlib.figure.Figure
        The new figure, or the figure ``axes`` belong to.
    """
    fig, axes = subplots(1, 3, figsize=(9.6, 2.8)) if axes is None else (None, axes)
    axes[0].imshow(scene.rgb)
    axes[0].set_title(f"RGB: {scene.name}")
    show_depth(axes[1], scene.depth)
    if scene.labels is None:
        axes[2].text(0.5, 0.5, "no labels", ha="center", va="center", transform=axes[2].transAxes)
    else:
        axes[2].imshow(overlay_labels(scene.rgb, scene.labels, alpha=0.6))
    axes[2].set_title(f"labels: {scene.num_objects} objects")
    hide_axes(axes)
    return finish(fig) if fig is not None else axes[0].figure


def show_scenes(scenes, title: str = "the scenes: RGB, depth (mm) and instance labels"):
    """The scene gallery: every scene as one row of :func:`show_scene` (RGB | depth | labels).

    Parameters
    ----------
    scenes : Scene or iterable of Scene
        The scenes, one row each.
    title : str, default "the scenes: RGB, depth (mm) and instance labels"
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        One row of three panels per scene.

    Raises
    ------
    ValueError
        If ``scenes`` is empty.
    """
    scenes = [scenes] if hasattr(scenes, "rgb") else list(scenes)
    if not scenes:
        raise ValueError("scenes: expected at least one scene to draw, got none")
    fig, axes = subplots(len(scenes), 3, figsize=(9.6, 2.7 * len(scenes)), squeeze=False)
    for row, scene in zip(axes, scenes):
        show_scene(scene, row)
    fig.suptitle(title)
    return finish(fig)


def show_label_convention(scene, title: str | None = None):
    """What a label map means: background (0) in black and each object id in its colour, with
    the ids written on the objects, and the pixels per label.

    Parameters
    ----------
    scene : Scene
        A labelled scene.
    title : str, optional
        The figure's title; default ``"<scene name>: instance label convention"``.

    Returns
    -------
    matplotlib.figure.Figure
        Two panels: the label map with the ids, and the pixels per label (log scale).

    Raises
    ------
    ValueError
        If ``scene`` has no labels.
    """
    if scene.labels is None:
        raise ValueError(f"scene: {scene.name!r} has no labels to draw")
    fig, axes = subplots(1, 2, figsize=(8, 3.4))
    axes[0].imshow(label_image(scene.labels))
    placed, gap = [], 0.08 * scene.shape[1]      # ids closer than this would print over each other: skipped
    for obj, (r, c) in zip(scene.object_ids, ndimage.center_of_mass(np.ones_like(scene.labels), scene.labels,
                                                                     scene.object_ids)):
        if all(np.hypot(r - r0, c - c0) > gap for r0, c0 in placed):
            placed.append((r, c))
            axes[0].text(c, r, str(int(obj)), color="white", ha="center", va="center", weight="bold")
    axes[0].set_title("label map: 0 = not an object (black)")
    hide_axes(axes[0])
    counts = np.bincount(scene.labels.ravel())
    axes[1].bar(np.arange(len(counts)), counts, color=np.vstack([[0, 0, 0], instance_colors(len(counts) - 1)]),
                edgecolor="0.3")
    axes[1].set(yscale="log", xlabel="label id", ylabel="pixels", title="pixels per label")
    fig.suptitle(title or f"{scene.name}: instance label convention")
    return finish(fig)


def label_conventions() -> RichTable:
    """How each dataset reader turns the published label images into 0 = not an object,
    1..K = objects (the UOIS evaluation protocol, see ``zisvfm_lite.scenes.datasets``).

    Returns
    -------
    RichTable
        One row per dataset, and a note on the renumbering.
    """
    floor, table = (", ".join(map(str, OCID_BACKGROUND_LABELS[k])) for k in ("floor", "table"))
    rows = [{"dataset": "OCID", "label files": "label/*.png",
             "set to 0 (not an object)": f"floor sequences: {floor}; table sequences: {table}"},
            {"dataset": "OSD", "label files": "annotation/*.png", "set to 0 (not an object)": "0 (no table label)"},
            {"dataset": "HIOD", "label files": "*_label.png", "set to 0 (not an object)": "0"},
            {"dataset": "bundled / folder", "label files": "*_label.png", "set to 0 (not an object)": "0"}]
    return RichTable(rows, ["dataset", "label files", "set to 0 (not an object)"],
                     notes=["every reader then renumbers the remaining labels to 1..K in increasing order"])


def ocid_label_demo() -> str:
    """The OCID rule on a 3 x 6 raw label image: 0 unlabelled, 1 floor, 2 table, 3 and 5 objects.

    Returns
    -------
    str
        The raw labels, then the instance labels of a floor and of a table sequence.
    """
    raw = np.array([[0, 1, 1, 2, 2, 2], [1, 1, 3, 3, 2, 5], [1, 1, 3, 3, 2, 5]], np.int32)
    lines = ["raw OCID labels:", str(raw)]
    for support in ("floor", "table"):
        lines += [f"{support} sequence -> instance labels:",
                  str(relabel_consecutive(ocid_instance_labels(raw, support)))]
    return "\n".join(lines)


def show_pipeline_overview(scene, result):
    """The three stages on one scene: input, colorized depth, raw proposals, independent masks
    (Algorithm 1), object masks after stage 2, and the final prompted masks (stage 3).

    Parameters
    ----------
    scene : Scene
        The scene segmented.
    result : SegmentationResult
        What ``ZISVFM.segment`` returned for ``scene`` (it also tags the title's backend).

    Returns
    -------
    matplotlib.figure.Figure
        Six panels in two rows, one per step.
    """
    panels = [
        ("RGB input", scene.rgb),
        ("stage 1 input: colorized depth", result.colorized_depth),
        (f"stage 1: {len(result.raw_proposals)} raw proposals",
         overlay_masks(result.colorized_depth, result.raw_proposals, alpha=0.35)),
        (f"Algorithm 1: {len(result.independent_proposals)} independent",
         overlay_masks(scene.rgb, result.independent_proposals, alpha=0.55)),
        (f"stage 2: {len(result.kept_proposals)} object masks", overlay_masks(scene.rgb, result.kept_proposals)),
        (f"stage 3: {len(result.final_masks)} prompted masks", overlay_labels(scene.rgb, result.labels, alpha=0.6)),
    ]
    fig, axes = subplots(2, 3, figsize=(9.6, 5.8))
    for ax, (name, image) in zip(axes.ravel(), panels):
        ax.imshow(image)
        ax.set_title(name)
    depth_colorbar(axes[0, 1], scene.depth)
    hide_axes(axes)
    fig.suptitle(titled(f"ZISVFM on {scene.name}", result))
    return finish(fig)


def backend_table(comparison):
    """The mask counts after each step per backend, or why the real models were not run.

    Parameters
    ----------
    comparison : BackendComparison
        What ``compare_backends`` returned (``counts``, ``skipped``).

    Returns
    -------
    RichTable
        One row per backend, or no row and the reason as its note.
    """
    rows = [{"backend": backend, **counts} for backend, counts in comparison.counts.items()]
    return RichTable(rows, ["backend", "raw", "independent", "kept", "final"], notes=[comparison.skipped])
