"""Figures and printouts for notebook 00: the scenes (RGB, depth, labels) and their statistics."""
from __future__ import annotations

import numpy as np

from .common import finish, format_table, hide_axes, label_image, overlay_labels


def scene_summary(scenes) -> str:
    """A table, one row per scene: size, objects, holes, depth range (mm) and source dataset.

    Depth range is the 1st-99th percentile of the measured (non-hole) pixels, rounded to
    whole millimetres so the text is stable.

    Parameters
    ----------
    scenes : iterable of Scene
        The scenes, one row each.

    Returns
    -------
    str
        A plain-text table, or ``"(no scenes)"`` when there are none.
    """
    rows = []
    for s in scenes:
        valid = s.depth[s.depth > 0]
        near, far = (np.percentile(valid, [1, 99]) if valid.size else (0.0, 0.0))
        h, w = s.shape
        rows.append({"scene": s.name, "size": f"{w}x{h}", "objects": int(s.num_objects),
                     "holes %": round(100.0 * float(np.mean(s.depth == 0)), 1),
                     "depth mm": f"{int(round(near))}-{int(round(far))}",
                     "dataset": getattr(s.source, "dataset", str(s.source))})
    if not rows:
        return "(no scenes)"
    return format_table(rows, ["size", "objects", "holes %", "depth mm", "dataset"], index="scene", digits=1)


def show_scene(scene, axes=None, title_prefix: str = ""):
    """One scene in three panels: RGB, depth in millimetres (viridis, the paper's colormap, with a
    colour bar in mm; holes, which viridis never produces, black) and instance labels.

    Parameters
    ----------
    scene : Scene
        The scene; without labels the third panel says "no labels".
    axes : sequence of matplotlib.axes.Axes, optional
        Three axes to draw on (RGB, depth, labels); default: a new figure of one row.
    title_prefix : str, default ""
        Put before the RGB panel's title.

    Returns
    -------
    matplotlib.figure.Figure
        The new figure, or the figure ``axes`` belong to.
    """
    import matplotlib.pyplot as plt

    fig = None
    if axes is None:
        fig, axes = plt.subplots(1, 3, figsize=(9.6, 2.7))
    a_rgb, a_depth, a_lab = axes
    a_rgb.imshow(scene.rgb)
    a_rgb.set_title(f"{title_prefix}RGB: {scene.name}")
    show_depth(a_depth, scene.depth)
    if scene.labels is None:
        a_lab.text(0.5, 0.5, "no labels", ha="center", va="center", transform=a_lab.transAxes)
    else:
        a_lab.imshow(overlay_labels(scene.rgb, scene.labels, alpha=0.6))
    a_lab.set_title(f"labels: {scene.num_objects} objects")
    hide_axes(axes)
    if fig is not None:
        finish(fig)
    return fig or a_rgb.figure


def show_depth(ax, depth, label: str = "depth (mm)"):
    """Draw a depth map in millimetres on ``ax``: viridis between the 1st and 99th percentile of
    the measured pixels (near = dark purple, far = yellow), holes (0) black, and a colour bar
    in mm. Returns the image.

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
    import matplotlib

    depth = np.asarray(depth)
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="black")
    valid = depth[depth > 0]
    vmin, vmax = (np.percentile(valid, [1, 99]) if valid.size else (0, 1))
    image = ax.imshow(np.ma.masked_equal(depth, 0), cmap=cmap, vmin=vmin, vmax=vmax)
    holes = 100.0 * float(np.mean(depth == 0))
    ax.set_title(f"depth, {holes:.1f} % holes (black)")
    ax.figure.colorbar(image, ax=ax, fraction=0.046, pad=0.02, label=label)
    return image


def show_scenes(scenes, title: str = "scenes"):
    """Every scene as one row of :func:`show_scene` (RGB | depth | labels).

    Parameters
    ----------
    scenes : iterable of Scene
        The scenes, one row each.
    title : str, default "scenes"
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
    import matplotlib.pyplot as plt

    scenes = list(scenes)
    if not scenes:
        raise ValueError("scenes: expected at least one scene to draw, got none")
    fig, axes = plt.subplots(len(scenes), 3, figsize=(9.6, 2.7 * len(scenes)), squeeze=False)
    for row, scene in zip(axes, scenes):
        show_scene(scene, row)
    fig.suptitle(title)
    finish(fig)
    return fig


def show_label_convention(scene, title: str | None = None):
    """What a label map means: background (0) in black and each object id in its colour, with
    the ids written on the objects.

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
    import matplotlib.pyplot as plt
    from scipy import ndimage

    if scene.labels is None:
        raise ValueError(f"scene: {scene.name!r} has no labels to draw")
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
    axes[0].imshow(label_image(scene.labels))
    ids = scene.object_ids
    centres = ndimage.center_of_mass(np.ones_like(scene.labels), scene.labels, ids)
    for obj, (r, c) in zip(ids, centres):
        axes[0].text(c, r, str(int(obj)), color="white", ha="center", va="center", weight="bold")
    axes[0].set_title("label map: 0 = not an object (black)")
    counts = np.bincount(scene.labels.ravel())
    axes[1].bar(np.arange(len(counts)), counts, color=["black"] + ["tab:blue"] * (len(counts) - 1))
    axes[1].set_yscale("log")
    axes[1].set_xlabel("label id")
    axes[1].set_ylabel("pixels")
    axes[1].set_title("pixels per label")
    hide_axes(axes[0])
    fig.suptitle(title or f"{scene.name}: instance label convention")
    finish(fig)
    return fig


# ----------------------------------------------------------------------------- label conventions

def label_conventions() -> str:
    """How each dataset reader turns the published label images into 0 = not an object,
    1..K = objects (the UOIS evaluation protocol, see ``zisvfm_lite.scenes.datasets``).

    Returns
    -------
    str
        A plain-text table, one row per dataset, and a line on the renumbering.
    """
    from ..scenes.datasets import OCID_BACKGROUND_LABELS

    floor = ", ".join(str(v) for v in OCID_BACKGROUND_LABELS["floor"])
    table = ", ".join(str(v) for v in OCID_BACKGROUND_LABELS["table"])
    rows = [
        {"dataset": "OCID", "label files": "label/*.png",
         "set to 0 (not an object)": f"floor sequences: {floor}; table sequences: {table}"},
        {"dataset": "OSD", "label files": "annotation/*.png", "set to 0 (not an object)": "0 (no table label)"},
        {"dataset": "HIOD", "label files": "*_label.png", "set to 0 (not an object)": "0"},
        {"dataset": "bundled / folder", "label files": "*_label.png", "set to 0 (not an object)": "0"},
    ]
    return (format_table(rows, ["label files", "set to 0 (not an object)"], index="dataset")
            + "\nevery reader then renumbers the remaining labels to 1..K in increasing order")


def ocid_label_demo() -> str:
    """The OCID rule on a 3 x 6 raw label image: 0 unlabelled, 1 floor, 2 table, 3 and 5 objects.

    Returns
    -------
    str
        The raw labels, then the instance labels of a floor and of a table sequence.
    """
    from ..scenes import ocid_instance_labels, relabel_consecutive

    raw = np.array([[0, 1, 1, 2, 2, 2], [1, 1, 3, 3, 2, 5], [1, 1, 3, 3, 2, 5]], np.int32)
    lines = ["raw OCID labels:", str(raw)]
    for support in ("floor", "table"):
        lines += [f"{support} sequence -> instance labels:",
                  str(relabel_consecutive(ocid_instance_labels(raw, support)))]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- overview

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
    import matplotlib.pyplot as plt

    from .common import overlay_masks, titled

    panels = [
        ("RGB input", scene.rgb),
        ("stage 1 input: colorized depth", result.colorized_depth),
        (f"stage 1: {len(result.raw_proposals)} raw proposals",
         overlay_masks(result.colorized_depth, result.raw_proposals, alpha=0.35)),
        (f"Algorithm 1: {len(result.independent_proposals)} independent",
         overlay_masks(scene.rgb, result.independent_proposals, alpha=0.55)),
        (f"stage 2: {len(result.kept_proposals)} object masks",
         overlay_masks(scene.rgb, result.kept_proposals, alpha=0.55)),
        (f"stage 3: {len(result.final_masks)} prompted masks", overlay_labels(scene.rgb, result.labels, alpha=0.6)),
    ]
    fig, axes = plt.subplots(2, 3, figsize=(9.6, 5.6))
    for ax, (name, image) in zip(axes.ravel(), panels):
        ax.imshow(image)
        ax.set_title(name)
    hide_axes(axes)
    fig.suptitle(titled(f"ZISVFM on {scene.name}", result))
    finish(fig)
    return fig


def backend_table(comparison) -> str:
    """The mask counts after each step per backend, or why the real models were not run.

    Parameters
    ----------
    comparison : BackendComparison
        What :func:`~zisvfm_lite.reproduce.exercises.compare_backends` returned.

    Returns
    -------
    str
        A plain-text table (one row per backend), or the reason it is empty.
    """
    if comparison.skipped:
        return comparison.skipped
    rows = [{"backend": backend, **counts} for backend, counts in comparison.counts.items()]
    return format_table(rows, ["raw", "independent", "kept", "final"], index="backend")
