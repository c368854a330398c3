"""Figures and tables for notebook 00: the scenes (RGB, depth, labels), label conventions and the
pipeline at a glance."""

import matplotlib
import numpy as np
from scipy import ndimage

from ..scenes import ocid_instance_labels, relabel_consecutive
from ..scenes.datasets import OCID_BACKGROUND_LABELS
from .common import (RichTable, depth_colorbar, depth_range, finish, instance_colors, label_image, overlay_labels,
                     overlay_masks, panels, titled)


def scene_summary(scenes) -> RichTable:
    """A table, one row per scene: size, objects, holes, depth range (mm) and source dataset.

    Depth range is the 1st-99th percentile of the measured (non-hole) pixels (``depth_range``),
    rounded to whole millimetres so the text is stable.

    Parameters
    ----------
    scenes : iterable of Scene
        The scenes, one row each.

    Returns
    -------
    RichTable
        One row per scene.
    """
    rows = [{"scene": s.name, "size": f"{s.shape[1]}x{s.shape[0]}", "objects": int(s.num_objects),
             "holes %": 100.0 * float(np.mean(s.depth == 0)), "depth mm": "{:.0f}-{:.0f}".format(*depth_range(s.depth)),
             "dataset": getattr(s.source, "dataset", str(s.source))} for s in scenes]
    return RichTable(rows, ["scene", "size", "objects", "holes %", "depth mm", "dataset"])


def depth_panel(depth) -> tuple:
    """A depth map in millimetres as a :func:`~zisvfm_lite.viz.common.panels` entry: viridis (the
    paper's colormap) over its ``depth_range``, holes (0) black, a colour bar in mm, the share of
    holes in the title.

    Parameters
    ----------
    depth : array_like, shape (H, W)
        Depth in millimetres, 0 = hole.

    Returns
    -------
    tuple
        ``(title, masked depth, imshow options)``.
    """
    depth = np.asarray(depth)
    near, far = depth_range(depth)
    return (f"depth, {100.0 * float(np.mean(depth == 0)):.1f} % holes (black)", np.ma.masked_equal(depth, 0),
            {"cmap": matplotlib.colormaps["viridis"].with_extremes(bad="black"), "vmin": near, "vmax": far,
             "label": "depth (mm)"})


def show_scene(scene):
    """One scene in three panels: RGB, depth in mm (:func:`depth_panel`) and the instance labels.

    Parameters
    ----------
    scene : Scene
        The scene; without labels the third panel says "no labels".

    Returns
    -------
    matplotlib.figure.Figure
        One row of three panels.
    """
    return show_scenes([scene], title=None)


def show_scenes(scenes, title: str | None = "the scenes: RGB, depth (mm) and instance labels"):
    """The scene gallery: every scene as one row of :func:`show_scene` (RGB | depth | labels).

    Parameters
    ----------
    scenes : Scene or iterable of Scene
        The scenes, one row each.
    title : str, optional
        The figure's title (default "the scenes: RGB, depth (mm) and instance labels").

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
    labels = [overlay_labels(s.rgb, s.labels, 0.6) if s.labels is not None else "no labels" for s in scenes]
    entries = [e for s, lab in zip(scenes, labels)
               for e in ((f"RGB: {s.name}", s.rgb), depth_panel(s.depth), (f"labels: {s.num_objects} objects", lab))]
    return finish(panels(entries, (len(scenes), 3), (9.6, 2.8 * len(scenes)), title)[0])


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
    fig, axes = panels([("label map: 0 = not an object (black)", label_image(scene.labels)), None], figsize=(8, 3.4),
                       title=title or f"{scene.name}: instance label convention")
    placed, gap = [], 0.08 * scene.shape[1]      # ids closer than this would print over each other: skipped
    for obj, (r, c) in zip(scene.object_ids, ndimage.center_of_mass(np.ones_like(scene.labels), scene.labels,
                                                                     scene.object_ids)):
        if all(np.hypot(r - r0, c - c0) > gap for r0, c0 in placed):
            placed.append((r, c))
            axes[0].text(c, r, str(int(obj)), color="white", ha="center", va="center", weight="bold")
    counts = np.bincount(scene.labels.ravel())
    axes[1].set_axis_on()
    axes[1].bar(np.arange(len(counts)), counts, color=np.vstack([[0, 0, 0], instance_colors(len(counts) - 1)]),
                edgecolor="0.3")
    axes[1].set(yscale="log", xlabel="label id", ylabel="pixels", title="pixels per label")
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
    rows = [("OCID", "label/*.png", f"floor sequences: {floor}; table sequences: {table}"),
            ("OSD", "annotation/*.png", "0 (no table label)"), ("HIOD", "*_label.png", "0"),
            ("bundled / folder", "*_label.png", "0")]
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
    return "\n".join(["raw OCID labels:", str(raw)] + [
        f"{support} sequence -> instance labels:\n{relabel_consecutive(ocid_instance_labels(raw, support))}"
        for support in ("floor", "table")])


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
    fig, axes = panels([
        ("RGB input", scene.rgb),
        ("stage 1 input: colorized depth", result.colorized_depth),
        (f"stage 1: {len(result.raw_proposals)} raw proposals",
         overlay_masks(result.colorized_depth, result.raw_proposals, alpha=0.35)),
        (f"Algorithm 1: {len(result.independent_proposals)} independent",
         overlay_masks(scene.rgb, result.independent_proposals, alpha=0.55)),
        (f"stage 2: {len(result.kept_proposals)} object masks", overlay_masks(scene.rgb, result.kept_proposals)),
        (f"stage 3: {len(result.final_masks)} prompted masks", overlay_labels(scene.rgb, result.labels, alpha=0.6)),
    ], (2, 3), (9.6, 5.8), titled(f"ZISVFM on {scene.name}", result))
    depth_colorbar(axes[1], scene.depth)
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
