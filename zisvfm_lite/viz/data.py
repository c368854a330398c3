"""Figures and printouts for notebook 00: the scenes (RGB, depth, labels) and their statistics."""
from __future__ import annotations

import numpy as np

from .common import finish, format_table, hide_axes, label_image, overlay_labels


def scene_summary(scenes) -> str:
    """A table, one row per scene: size, objects, holes, depth range (mm) and source dataset.

    Depth range is the 1st-99th percentile of the measured (non-hole) pixels, rounded to
    whole millimetres so the text is stable.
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
    colour bar in mm; holes, which viridis never produces, black) and instance labels."""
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
    in mm. Returns the image."""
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
    """Every scene as one row of :func:`show_scene` (RGB | depth | labels)."""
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
    the ids written on the objects."""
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


# ----------------------------------------------------------------------------- loading

def load_scenes(which="bundled") -> list:
    """The scenes a notebook works on.

    which: ``"bundled"`` (the repository's synthetic scenes, always present), ``"shared"``
    (the real samples in ``../shared/samples``; an empty list when that folder is absent),
    ``"bundled+shared"``, or the path of a folder of ``*_rgb.png`` / ``*_depth.png`` /
    ``*_label.png`` files.
    """
    from ..scenes import bundled_scenes, open_dataset, shared_sample_scenes

    if which == "bundled":
        return bundled_scenes()
    if which == "shared":
        return shared_sample_scenes()
    if which == "bundled+shared":
        return bundled_scenes() + shared_sample_scenes()
    from pathlib import Path

    if not Path(str(which)).is_dir():
        raise ValueError(f"scenes: expected 'bundled', 'shared', 'bundled+shared' or a folder, got {which!r}")
    return list(open_dataset("folder", which))


def pick_scene(scenes, name: str | None = None):
    """The scene called ``name`` (default: the first); ValueError listing the names otherwise."""
    scenes = list(scenes)
    if not scenes:
        raise ValueError("scenes: expected at least one scene, got none (is ../shared/samples absent?)")
    if name is None:
        return scenes[0]
    for s in scenes:
        if s.name == name:
            return s
    raise ValueError(f"scene_name: expected one of {[s.name for s in scenes]}, got {name!r}")


# ----------------------------------------------------------------------------- label conventions

def label_conventions() -> str:
    """How each dataset reader turns the published label images into 0 = not an object,
    1..K = objects (the UOIS evaluation protocol, see ``zisvfm_lite.scenes.datasets``)."""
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
    """The OCID rule on a 3 x 6 raw label image: 0 unlabelled, 1 floor, 2 table, 3 and 5 objects."""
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
    (Algorithm 1), object masks after stage 2, and the final prompted masks (stage 3)."""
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


# ----------------------------------------------------------------------------- exercises

def compare_backends(scene, use_real_models: bool = False, device=None, seed: int = 0) -> str:
    """The masks after each step from the stand-ins and, when ``use_real_models`` and the
    checkpoints are present, from SAM + DINOv2 on the same scene (an exercise of notebook 00).

    Off by default, so a headless run prints the same sentence on every machine; set
    ``use_real_models=True`` after ``python -m zisvfm_lite fetch-models``.
    """
    from ..pipeline import PipelineConfig, ZISVFM

    skipped = real_models_skipped(use_real_models)
    if skipped:
        return skipped
    rows = []
    for backend in ("standin", "foundation"):
        model = ZISVFM(PipelineConfig(backend=backend, seed=seed, device=device), verbose=False)
        rows.append({"backend": backend, **model.segment(scene.rgb, scene.depth).counts()})
    return format_table(rows, ["raw", "independent", "kept", "final"], index="backend")


def real_models_skipped(use_real_models: bool) -> str | None:
    """Why an exercise on the real models is not run (``None`` when it can run): the lesson's
    ``use_real_models`` switch is off, or the checkpoints are not in the cache."""
    from ..models.checkpoints import checkpoints_available

    if not use_real_models:
        return ("real models not run: set use_real_models = True "
                "(needs the checkpoints: python -m zisvfm_lite fetch-models)")
    if not checkpoints_available():
        return "real models not run: the SAM / DINOv2 checkpoints are absent (python -m zisvfm_lite fetch-models)"
    return None
