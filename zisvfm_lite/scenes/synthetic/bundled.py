"""The bundled scenes in ``data/``: regenerate them from their seeds, or check them bit for bit."""
from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np

from ...paths import data_dir
from ..scene import Scene, read_depth, read_label, read_rgb, save_scene
from .primitives import CX, CY, FX, FY, HEIGHT, WIDTH
from .raycast import render
from .recipes import BUNDLED, GENERATOR_VERSION, make_spec


def _default_data_dir() -> Path:
    return data_dir()                       # the one setting that says where data/ is (zisvfm_lite.paths)


def array_digest(array: np.ndarray) -> str:
    """sha256 of an array's values (little-endian, C order), independent of the PNG encoder.

    Parameters
    ----------
    array : numpy.ndarray
        Any array.

    Returns
    -------
    str
        Hex sha256 digest of the values.
    """
    array = np.ascontiguousarray(array)
    little = array.astype(array.dtype.newbyteorder("<"), copy=False)
    return hashlib.sha256(little.tobytes()).hexdigest()


def bundled_arrays(name: str) -> dict[str, np.ndarray]:
    """The exact arrays of bundled scene ``name`` as written to ``data/`` (rgb, depth uint16, label uint8).

    Parameters
    ----------
    name : str
        One of ``BUNDLED``.

    Returns
    -------
    dict
        ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) uint16 mm, ``label`` (H, W) uint8.
    """
    if name not in BUNDLED:
        raise ValueError(f"name: expected one of {sorted(BUNDLED)}, got {name!r}")
    recipe, seed = BUNDLED[name]
    out = render(make_spec(recipe, seed))
    return {"rgb": out["rgb"], "depth": out["depth"], "label": out["labels"].astype(np.uint8)}


def _manifest_entry(spec, scene: Scene, arrays: dict, paths: dict) -> dict:
    """The ``scenes.json`` entry of one written scene (seed, counts, files, array digests)."""
    return {
        "name": scene.name, "recipe": spec.recipe, "seed": spec.seed, "width": spec.width, "height": spec.height,
        "num_objects": scene.num_objects, "designed_objects": spec.designed_objects,
        "description": spec.description, "exercises": spec.exercises, "sensor": spec.sensor,
        "holes_percent": round(100.0 * float(np.mean(arrays["depth"] == 0)), 2),
        "files": {key: path.name for key, path in paths.items()},
        "bytes": {key: path.stat().st_size for key, path in paths.items()},
        "sha256": {key: array_digest(arrays[key]) for key in ("rgb", "depth", "label")},
    }


def regenerate_bundled(out_dir=None, names=None, verbose: bool = False) -> dict:
    """Render the bundled scenes and write ``<name>_{rgb,depth,label}.png`` and ``scenes.json``.

    out_dir: target folder (default: the repository's ``data/``). names: subset of
    ``BUNDLED`` (default all). Returns the manifest (also written as ``scenes.json``),
    with seeds, generator version, object counts and array digests (sha256 of the pixel
    values, so they do not depend on the PNG encoder; the file sizes do).

    Parameters
    ----------
    out_dir : path or None
        Target folder (default: the repository's ``data/``).
    names : list of str or None
        Subset of ``BUNDLED`` (default all).
    verbose : bool
        Print one line per scene.

    Returns
    -------
    dict
        The manifest written as ``scenes.json``.
    """
    out_dir = Path(out_dir) if out_dir is not None else _default_data_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(BUNDLED) if names is None else list(names)
    entries = []
    for name in names:
        recipe, seed = BUNDLED[name]
        start = time.perf_counter()
        spec = make_spec(recipe, seed)
        arrays = bundled_arrays(name)
        seconds = time.perf_counter() - start
        scene = Scene(rgb=arrays["rgb"], depth=arrays["depth"].astype(np.float32), labels=arrays["label"],
                      intrinsics=spec.intrinsics, name=name)
        entry = _manifest_entry(spec, scene, arrays, save_scene(scene, out_dir, name))
        entries.append(entry)
        if verbose:
            total = sum(entry["bytes"].values()) / 1024
            print(f"{name:28s} seed {seed}: {scene.num_objects:2d} objects, {total:7.1f} KiB, {seconds:5.2f} s")
    manifest_path = out_dir / "scenes.json"
    previous = {}
    if manifest_path.is_file() and set(names) != set(BUNDLED):
        previous = {e["name"]: e for e in json.loads(manifest_path.read_text()).get("scenes", [])}
    merged = {**previous, **{e["name"]: e for e in entries}}
    manifest = {
        "generator": "zisvfm_lite.scenes.synthetic", "generator_version": GENERATOR_VERSION,
        "regenerate": "python -m zisvfm_lite scenes --regenerate",
        "camera": {"fx": FX, "fy": FY, "cx": CX, "cy": CY, "width": WIDTH, "height": HEIGHT},
        "conventions": {"depth": "uint16 millimetres, 0 = hole", "label": "uint8, 0 = not an object, 1..K objects",
                        "rgb": "8-bit RGB"},
        "scenes": [merged[n] for n in BUNDLED if n in merged],
    }
    manifest_path.write_text(json.dumps(manifest, indent=2) + "\n")
    return manifest


def check_bundled(data_dir=None, names=None) -> list[str]:
    """Regenerate bundled scenes in memory and compare with the PNGs in ``data_dir``.

    Returns a list of problems (empty when every array matches bit for bit).

    Parameters
    ----------
    data_dir : path or None
        Folder with the PNGs (default: the repository's ``data/``).
    names : list of str or None
        Subset of ``BUNDLED`` (default all).

    Returns
    -------
    list of str
        The problems found (empty when every array matches bit for bit).
    """
    data_dir = Path(data_dir) if data_dir is not None else _default_data_dir()
    problems = []
    for name in (list(BUNDLED) if names is None else names):
        arrays = bundled_arrays(name)
        stored = {"rgb": read_rgb(data_dir / f"{name}_rgb.png"),
                  "depth": read_depth(data_dir / f"{name}_depth.png").astype(np.uint16),
                  "label": read_label(data_dir / f"{name}_label.png").astype(np.uint8)}
        for key in ("rgb", "depth", "label"):
            if stored[key].shape != arrays[key].shape or not np.array_equal(stored[key], arrays[key]):
                differing = (int(np.sum(np.any(stored[key] != arrays[key], axis=-1) if key == "rgb"
                                        else stored[key] != arrays[key]))
                             if stored[key].shape == arrays[key].shape else "shape")
                problems.append(f"{name}: {key} differs from the regenerated array ({differing} pixels)")
    return problems
