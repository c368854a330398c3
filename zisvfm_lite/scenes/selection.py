"""Choosing the scenes a lesson works on: the bundled ones, the shared real samples, or a folder."""
from __future__ import annotations

from pathlib import Path

from .datasets import bundled_scenes, open_dataset, shared_sample_scenes

#: The names :func:`load_scenes` accepts besides a folder path.
SCENE_SETS = ("bundled", "shared", "bundled+shared")


def load_scenes(which="bundled") -> list:
    """The scenes a notebook works on.

    Parameters
    ----------
    which : str or path, default "bundled"
        ``"bundled"`` (the repository's synthetic scenes, always present), ``"shared"`` (the
        real samples, :func:`zisvfm_lite.paths.shared_samples_dir`; an empty list when that
        folder is absent), ``"bundled+shared"``, or the path of a folder of ``*_rgb.png`` /
        ``*_depth.png`` / ``*_label.png`` files.

    Returns
    -------
    list of Scene
        The scenes, in the readers' order.

    Raises
    ------
    ValueError
        If ``which`` is neither one of :data:`SCENE_SETS` nor an existing folder.
    """
    if which == "bundled":
        return bundled_scenes()
    if which == "shared":
        return shared_sample_scenes()
    if which == "bundled+shared":
        return bundled_scenes() + shared_sample_scenes()
    if not Path(str(which)).is_dir():
        raise ValueError(f"scenes: expected 'bundled', 'shared', 'bundled+shared' or a folder, got {which!r}")
    return list(open_dataset("folder", which))


def pick_scene(scenes, name: str | None = None):
    """The scene called ``name`` among ``scenes``.

    Parameters
    ----------
    scenes : iterable of Scene
        The scenes to choose from.
    name : str or None, optional
        The scene's name; None picks the first.

    Returns
    -------
    Scene
        The scene.

    Raises
    ------
    ValueError
        If ``scenes`` is empty, or no scene is called ``name`` (the names are listed).
    """
    scenes = list(scenes)
    if not scenes:
        raise ValueError("scenes: expected at least one scene, got none (is ../shared/samples absent?)")
    if name is None:
        return scenes[0]
    for s in scenes:
        if s.name == name:
            return s
    raise ValueError(f"scene_name: expected one of {[s.name for s in scenes]}, got {name!r}")
